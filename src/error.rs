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

/// Reads an input file; an unreadable one is an input error naming it.
pub fn read_input(path: &std::path::Path, what: &str) -> Result<String> {
    let file = path.display().to_string();
    std::fs::read_to_string(path).map_err(|e| {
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
        message: e.to_string().trim_end().to_string(),
    })
}
