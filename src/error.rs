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
    /// The run itself failed (I/O on outputs, …).
    #[error("{0}")]
    Run(String),
}

impl Error {
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) | Error::Parse { .. } => 2,
            Error::Run(_) => 1,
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

pub type Result<T> = std::result::Result<T, Error>;
