//! Typed errors. Input errors (exit code 2) always name the file, the key, the value
//! and what was expected; everything else is a run failure (exit code 1).

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: a sweep file, a command-line value.
    #[error("{0}")]
    Input(#[from] InputError),
    /// A file that does not parse (syntax, unknown key, wrong type): the parser's message
    /// shows the line, the key and what was expected.
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    /// Reading or writing a file of the run failed (outputs, chunks, manifest).
    #[error("{}: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The run itself failed (the GPU, a thread pool, …).
    #[error("{0}")]
    Run(String),
    /// Stopped by Ctrl-C between chunks; the message says how to resume.
    #[error("{0}")]
    Interrupted(String),
    /// The reader of stdout went away (`vbisweep modes … | head`): not a failure.
    #[error("broken pipe")]
    BrokenPipe,
}

impl Error {
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) | Error::Parse { .. } => 2,
            Error::Run(_) | Error::Io { .. } => 1,
            // The shell's convention for SIGINT.
            Error::Interrupted(_) => 130,
            Error::BrokenPipe => 0,
        }
    }
}

/// One bad input value, located.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}: key `{key}` = {value}: expected {expected}")]
pub struct InputError {
    pub file: String,
    pub key: String,
    pub value: String,
    pub expected: String,
}

impl InputError {
    pub fn new(
        file: impl Into<String>,
        key: impl Into<String>,
        value: impl std::fmt::Display,
        expected: impl Into<String>,
    ) -> Self {
        InputError {
            file: file.into(),
            key: key.into(),
            value: value.to_string(),
            expected: expected.into(),
        }
    }
}

impl Error {
    /// An I/O failure on `path` (csv errors carry their I/O error or their message).
    pub fn io(path: &std::path::Path, source: impl Into<std::io::Error>) -> Error {
        Error::Io {
            path: path.to_path_buf(),
            source: source.into(),
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// The largest input file read (a sweep, a model, a modes, train or profile file, a run's
/// manifest or summary): far above any real one, and a bound on the memory a wrong path
/// (`/dev/zero`, a binary) can take.
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// Reads a text file of at most [`MAX_INPUT_BYTES`].
pub fn read_text(path: &std::path::Path) -> std::io::Result<String> {
    use std::io::Read as _;
    let file = std::fs::File::open(path)?;
    if file.metadata()?.is_dir() {
        return Err(std::io::Error::other("it is a folder"));
    }
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(std::io::Error::other(format!(
            "it is larger than the {} MiB an input file may be",
            MAX_INPUT_BYTES >> 20
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "it is not UTF-8 text (byte {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// Reads an input file; an unreadable one is an input error naming it.
pub fn read_input(path: &std::path::Path, what: &str) -> Result<String> {
    let file = path.display().to_string();
    read_text(path).map_err(|e| {
        Error::Input(InputError::new(
            &file,
            "(file)",
            &file,
            format!("a readable {what} ({e})"),
        ))
    })
}

/// Parses TOML text; the parser's message (line, key, expected) becomes the error.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| Error::Parse {
        file: file.to_string(),
        message: in_users_words(e.to_string().trim_end()),
    })
}

/// The parser's words for what a key takes, in the sweep file's terms instead of the
/// program's types (`f64`, `struct RawStructure`, `untagged enum RawModes`).
pub fn in_users_words(message: &str) -> String {
    const FORMS: [(&str, &str); 5] = [
        (
            "RawModes",
            "a mode count (e.g. 8) or { up_to_hz = 30 } (a frequency, or \"en1991\")",
        ),
        ("RawCutoff", "a frequency in Hz or \"en1991\""),
        (
            "RawDamping",
            "a damping ratio (e.g. 0.02) or { en1991 = \"DECK_TYPE\", span = L, additional = true }",
        ),
        ("RawDt", "a time in seconds (e.g. 5e-4) or \"auto\""),
        (
            "RawRoughness",
            "a roughness class name (e.g. \"C\") or { gd_n0 = …, waviness = … }",
        ),
    ];
    // A line end after the message, so that a type name is matched only as a whole word at
    // the end of a line; removed again at the end.
    let mut m = format!("{message}\n");
    for (name, form) in FORMS {
        m = m.replace(
            &format!("data did not match any variant of untagged enum {name}"),
            &format!("expected {form}"),
        );
    }
    for (ty, words) in [
        ("f64", "a number"),
        ("f32", "a number"),
        ("usize", "a whole number, 0 or more"),
        ("u64", "a whole number, 0 or more"),
        ("u32", "a whole number, 0 or more"),
        ("u16", "a whole number, 0 or more"),
        ("u8", "a whole number, 0 or more"),
        ("i64", "a whole number"),
        ("i32", "a whole number"),
    ] {
        m = m.replace(&format!("expected {ty}\n"), &format!("expected {words}\n"));
    }
    // `struct RawX` / `struct X`: a table of keys.
    while let Some(k) = m.find("expected struct ") {
        let rest = &m[k + "expected struct ".len()..];
        let len = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        m.replace_range(
            k..k + "expected struct ".len() + len,
            "expected a table of keys ([section] or { key = value, … })",
        );
    }
    m.pop();
    m.replace("untagged enum Raw", "the forms of ")
}
