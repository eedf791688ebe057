//! Errors the user sees: bad input (exit code 2) and failed runs (exit code 1).

use std::fmt;
use std::path::{Path, PathBuf};

/// Bad input: names the file, line, column and field. Exit code 2.
#[derive(Debug, Clone, thiserror::Error)]
pub struct InputError {
    /// The file the problem is in.
    pub file: PathBuf,
    /// 1-based line, 0 when unknown.
    pub line: usize,
    /// 1-based column, 0 when unknown.
    pub column: usize,
    /// Dotted path of the field (`powder.radius.min`), empty when none applies.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl InputError {
    /// A new input error.
    pub fn new(file: &Path, line: usize, column: usize, field: &str, message: String) -> Self {
        InputError {
            file: file.to_path_buf(),
            line,
            column,
            field: field.to_string(),
            message,
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        write!(f, ": ")?;
        if !self.field.is_empty() {
            write!(f, "field `{}`: ", self.field)?;
        }
        write!(f, "{}", self.message)
    }
}

/// A run that failed (numerical instability, I/O during the run). Exit code 1.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{message}")]
pub struct RunError {
    /// What happened, with step, time and particle where they apply.
    pub message: String,
}

/// Either kind of failure, with its exit code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input.
    #[error(transparent)]
    Input(#[from] InputError),
    /// A failed run.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The run was stopped by a signal (SIGINT, SIGTERM); recordings are closed.
    #[error("{message}")]
    Interrupted {
        /// The signal number.
        signal: i32,
        /// Where the run stopped.
        message: String,
    },
}

impl Error {
    /// The process exit code (`docs/model.md`, Command line).
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            Error::Run(_) => 1,
            Error::Interrupted { signal, .. } => 128 + signal,
        }
    }
}

/// 1-based line and column of byte offset `offset` in `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Line and column of a dotted field path in RON source (`powder.radius.min`, `phases.2.duration`).
/// Falls back to the deepest part of the path that was found, and to (1, 1).
pub fn locate_field(source: &str, path: &str) -> (usize, usize) {
    match crate::ron_edit::find_path(source, path) {
        Some(loc) => line_col(source, loc),
        None => (1, 1),
    }
}

/// The field named in a RON/serde error message (`unknown field `x``, `missing field `y``).
pub fn field_from_ron_message(msg: &str) -> String {
    for key in [
        "field `",
        "field named `",
        "Unexpected field named `",
        "Unexpected missing field named `",
    ] {
        if let Some(pos) = msg.find(key) {
            let rest = &msg[pos + key.len()..];
            if let Some(end) = rest.find('`') {
                return rest[..end].to_string();
            }
        }
    }
    // ron spells some names with quotes instead of back-ticks
    for key in ["field named \"", "field \""] {
        if let Some(pos) = msg.find(key) {
            let rest = &msg[pos + key.len()..];
            if let Some(end) = rest.find('"') {
                return rest[..end].to_string();
            }
        }
    }
    String::new()
}

/// The name of the field whose value sits at (`line`, `col`) (1-based): the last `name:` before
/// that position on the line or the lines above it.
pub fn field_before(source: &str, line: usize, col: usize) -> String {
    let lines: Vec<&str> = source.lines().collect();
    let mut l = line.min(lines.len());
    let mut limit = col.saturating_sub(1);
    while l >= 1 {
        let text: String = lines[l - 1].chars().take(limit).collect();
        let text = text.split("//").next().unwrap_or("");
        if let Some(colon) = text.rfind(':') {
            let before = text[..colon].trim_end();
            let name: String = before
                .chars()
                .rev()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect();
            if !name.is_empty() {
                return name;
            }
        }
        l -= 1;
        limit = usize::MAX;
    }
    String::new()
}
