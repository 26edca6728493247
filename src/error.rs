//! The one error type of the pure-Rust core.
//!
//! Every fallible core function returns [`Result<T>`]. The bindings convert
//! an [`Error`] into a Python exception in exactly one place
//! (`bindings::to_py_err`): `InvalidArgument` becomes `ValueError`,
//! `Type` becomes `TypeError`, `Interrupted` becomes `KeyboardInterrupt`.

use thiserror::Error as ThisError;

/// Errors of the nurbsray core.
#[derive(Debug, Clone, PartialEq, ThisError)]
pub enum Error {
    /// An argument had an invalid value. `arg` names the argument.
    #[error("{arg}: {msg}")]
    InvalidArgument { arg: String, msg: String },
    /// An argument had the wrong type.
    #[error("{arg}: {msg}")]
    Type { arg: String, msg: String },
    /// A long computation was interrupted (e.g. by Ctrl-C).
    #[error("interrupted")]
    Interrupted,
}

impl Error {
    /// Shorthand for [`Error::InvalidArgument`].
    pub fn invalid(arg: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::InvalidArgument {
            arg: arg.into(),
            msg: msg.into(),
        }
    }
}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, Error>;
