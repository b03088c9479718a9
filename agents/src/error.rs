//! The error type of the agents library: each variant says what failed and where.

/// Errors of the agents library (the `virl` binary adds context with `anyhow`).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scene error.
    #[error(transparent)]
    Scene(#[from] virl_scenes::Error),
    /// A scene spec error.
    #[error(transparent)]
    Spec(#[from] virl_scenes::SpecError),
    /// An environment error.
    #[error(transparent)]
    Env(#[from] virl_env::EnvError),
    /// A demonstration file error.
    #[error(transparent)]
    Demo(#[from] virl_env::demos::DemoError),
    /// A robot error.
    #[error(transparent)]
    Robot(#[from] virl_robots::Error),
    /// A planner error.
    #[error(transparent)]
    Plan(#[from] crate::planning::PlanError),
    /// Writing a Rerun recording failed.
    #[error("recording: {0}")]
    Rerun(#[from] rerun::RecordingStreamError),
    /// A file that cannot be read, written or decoded.
    #[error("{file}: {message}")]
    File {
        /// The file.
        file: String,
        /// What is wrong, and where in it.
        message: String,
    },
    /// A bad argument or setting.
    #[error("{what}: {message}")]
    Invalid {
        /// The argument or setting, e.g. `--time-limit`.
        what: String,
        /// What is wrong.
        message: String,
    },
}

impl From<virl_robots::files::FileError> for Error {
    fn from(e: virl_robots::files::FileError) -> Error {
        Error::File { file: e.path, message: e.message }
    }
}

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A file error.
    pub fn file(file: &std::path::Path, message: impl std::fmt::Display) -> Error {
        Error::File { file: file.display().to_string(), message: message.to_string() }
    }

    /// A bad argument or setting.
    pub fn invalid(what: impl Into<String>, message: impl std::fmt::Display) -> Error {
        Error::Invalid { what: what.into(), message: message.to_string() }
    }
}
