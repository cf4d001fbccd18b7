//! Error types of the library. Everything that reads a file says which file and which line.

use std::path::PathBuf;

/// An error while reading a data file: the file, the 1-based line (0 when the error is not
/// about one line) and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{}:{line}: {msg}", file.display())]
pub struct ParseError {
    pub file: PathBuf,
    pub line: usize,
    pub msg: String,
}

impl ParseError {
    pub fn new(file: impl Into<PathBuf>, line: usize, msg: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            line,
            msg: msg.into(),
        }
    }
}

/// A configuration (tracker parameters, a rig, a simulated scene) that does not parse or holds
/// a value out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The TOML does not parse or does not fit the schema (an unknown or a missing field).
    #[error("{0}")]
    Syntax(String),
    /// A value out of its range: the field (`classes.car.max_age`) and what is wrong with it.
    #[error("{field} {problem}")]
    Invalid { field: String, problem: String },
}

impl ConfigError {
    /// The value of `field` is out of range: `problem` says how (`must be ≥ 1, is 0`).
    pub fn invalid(field: impl Into<String>, problem: impl Into<String>) -> Self {
        ConfigError::Invalid {
            field: field.into(),
            problem: problem.into(),
        }
    }

    /// A TOML parse or schema error.
    pub fn syntax(e: impl std::fmt::Display) -> Self {
        ConfigError::Syntax(e.to_string())
    }
}

/// Errors of the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Parse(#[from] ParseError),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A configuration file or value that does not parse or is out of range (names the field).
    #[error("configuration: {0}")]
    Config(String),
    /// A data set that is incomplete or whose files disagree (a sequence without its image
    /// size, no detection file, a scene without its sensor models).
    #[error("{0}")]
    Data(String),
    /// An argument or a call that cannot be served as given (a malformed `--min-score`, a
    /// frame written out of order, a class a protocol does not evaluate).
    #[error("{0}")]
    Usage(String),
    /// Zenoh refused an operation (opening a session, declaring, publishing, querying).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A peer did not answer or do what was waited for in time.
    #[error("{0}")]
    Timeout(String),
    /// A background task ended abnormally.
    #[error("{task} task: {msg}")]
    Task { task: &'static str, msg: String },
    #[error("binding a loopback port: {0}")]
    Socket(#[source] std::io::Error),
    #[error("assignment: {0}")]
    Assignment(#[from] crate::tracking::assignment::AssignmentError),
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
    /// The recorder's database (a SQLite error, a file of another schema version).
    #[error("recorder database: {0}")]
    Store(#[from] crate::net::recorder::StoreError),
}

impl Error {
    /// A Zenoh error.
    pub fn zenoh(e: impl std::fmt::Display) -> Self {
        Error::Zenoh(e.to_string())
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// Reads a configuration file and parses it with `parse`; the error names the file.
pub fn read_config<T>(
    path: &std::path::Path,
    parse: impl FnOnce(&str) -> std::result::Result<T, ConfigError>,
) -> Result<T> {
    let text = read_to_string(path)?;
    parse(&text).map_err(|e| Error::Config(format!("{}: {e}", path.display())))
}

/// Writes `value` as JSON to `path`, buffered and flushed; a write error names the file.
pub fn write_json<T: serde::Serialize + ?Sized>(path: &std::path::Path, value: &T) -> Result<()> {
    use std::io::Write as _;
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    serde_json::to_writer(&mut w, value).map_err(|e| Error::io(path, e.into()))?;
    w.flush().map_err(|e| Error::io(path, e))
}

/// Reads a whole text file, mapping the I/O error to one that names the file.
pub fn read_to_string(path: &std::path::Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// Reads a whole text file; a missing file is `None`, any other I/O error names the file.
pub fn read_optional(path: &std::path::Path) -> Result<Option<String>> {
    match std::fs::read_to_string(path) {
        Ok(s) => Ok(Some(s)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Error::io(path, e)),
    }
}
