//! Errors a user can act on: which file, which field, what is wrong, how to fix it.

use std::fmt;
use std::path::{Path, PathBuf};

/// An input error (exit code 2) or a design that cannot be made (exit code 2 as well:
/// the input asks for something impossible).
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    /// File the error is in, if any.
    pub file: Option<PathBuf>,
    /// Field or element, e.g. `motors.direction` or `joint "j2"`.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
    /// What to do about it.
    pub fix: Option<String>,
}

impl InputError {
    /// An error with a message only.
    pub fn new(message: impl Into<String>) -> Self {
        InputError {
            file: None,
            field: None,
            message: message.into(),
            fix: None,
        }
    }
    /// Names the file.
    #[must_use]
    pub fn in_file(mut self, file: &Path) -> Self {
        self.file.get_or_insert_with(|| file.to_path_buf());
        self
    }
    /// Names the field or element.
    #[must_use]
    pub fn field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }
    /// Says how to fix it.
    #[must_use]
    pub fn fix(mut self, fix: impl Into<String>) -> Self {
        self.fix = Some(fix.into());
        self
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(file) = &self.file {
            write!(f, "{}: ", file.display())?;
        }
        if let Some(field) = &self.field {
            write!(f, "{field}: ")?;
        }
        write!(f, "{}", self.message)?;
        if let Some(fix) = &self.fix {
            write!(f, "\n  fix: {fix}")?;
        }
        Ok(())
    }
}

impl std::error::Error for InputError {}

/// Result with an [`InputError`].
pub type Result<T> = std::result::Result<T, InputError>;
