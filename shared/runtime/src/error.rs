//! What can end a process of the stack, one enum per operation (style.md §8): starting it
//! ([`StartError`]), running its loop ([`RunError`]), a source's sampling and advancing
//! ([`SourceError`]), and writing the ground-truth CSV ([`TrajectoryError`]). [`ProcessError`]
//! is what a process's `main` reports: one line on stderr, exit status 2.

use crate::restore::RestoreError;
use rtflight_config::ConfigError;
use rtflight_laws::schedule::{Role, Topic};
use rtflight_msg::IpcError;
use std::fmt;
use std::path::PathBuf;

/// Why a process could not start.
#[derive(Debug)]
pub enum StartError {
    /// Configuration or mission rejected.
    Config(ConfigError),
    /// iceoryx2 set-up failed.
    Ipc(IpcError),
    /// The restore envelope could not be read.
    Restore(RestoreError),
    /// The stage did not declare an input its schedule gives it (it would read `None`
    /// from it for ever).
    UndeclaredInput {
        /// The role.
        role: Role,
        /// The input.
        topic: Topic,
    },
    /// A law refused its parameters (`what`: the section, as the file names it).
    Law {
        /// Where: `"<file>: [mixer]"`.
        what: String,
        /// The law's reason.
        reason: String,
    },
    /// A link to the outside world (a serial port, a simulator, a board) did not open.
    Link {
        /// What the link is for.
        what: &'static str,
        /// The transport's reason.
        reason: String,
    },
    /// The ground-truth CSV could not be created.
    TruthCsv(TrajectoryError),
    /// A file or thread the process needs could not be made.
    File {
        /// What failed: `"cannot create the log logs/a.ulg"`.
        what: String,
        /// Why.
        error: std::io::Error,
    },
    /// Something the process writes first does not fit its format.
    Format {
        /// What.
        what: &'static str,
        /// The format's reason.
        reason: String,
    },
    /// A spare the supervisor let go without activating it (not an error).
    Released,
}

impl fmt::Display for StartError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(e) => write!(f, "{e}"),
            Self::Ipc(e) => write!(f, "{e}"),
            Self::Restore(e) => write!(f, "{e}"),
            Self::UndeclaredInput { role, topic } => write!(
                f,
                "{role}: its scheduled input {topic} is not declared (Process::input)"
            ),
            Self::Law { what, reason } => write!(f, "{what} {reason}"),
            Self::Link { what, reason } => write!(f, "{what}: {reason}"),
            Self::TruthCsv(e) => write!(f, "{e}"),
            Self::File { what, error } => write!(f, "{what}: {error}"),
            Self::Format { what, reason } => write!(f, "{what}: {reason}"),
            Self::Released => f.write_str("released by the supervisor"),
        }
    }
}

impl std::error::Error for StartError {}

impl From<ConfigError> for StartError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

impl From<IpcError> for StartError {
    fn from(e: IpcError) -> Self {
        Self::Ipc(e)
    }
}

impl From<RestoreError> for StartError {
    fn from(e: RestoreError) -> Self {
        match e {
            // Interrupted while a spare waited: the supervisor let it go, or the run ended.
            RestoreError::Interrupted => Self::Released,
            e => Self::Restore(e),
        }
    }
}

impl From<TrajectoryError> for StartError {
    fn from(e: TrajectoryError) -> Self {
        Self::TruthCsv(e)
    }
}

/// Why a source failed (a simulator's link, most of all).
#[derive(Debug)]
pub enum SourceError {
    /// The link to the world failed: the transport's words.
    Link(String),
}

impl fmt::Display for SourceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Link(e) => f.write_str(e),
        }
    }
}

impl std::error::Error for SourceError {}

/// Why a loop ended with an error.
#[derive(Debug)]
pub enum RunError {
    /// What the loop needed before its first step failed (a spare's activation, its ports).
    Start(StartError),
    /// The source failed.
    Source(SourceError),
    /// The ground-truth CSV could not be written.
    TruthCsv(TrajectoryError),
    /// A lockstep fault plan handed to a real-time run (the supervisor injects real-time
    /// faults itself).
    FaultPlanInRealTime,
    /// What the process wrote is incomplete (the write errors were said as they happened).
    Incomplete(String),
    /// Something the process writes does not fit its format.
    Format {
        /// What.
        what: &'static str,
        /// The format's reason.
        reason: String,
    },
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Start(e) => write!(f, "{e}"),
            Self::Source(e) => write!(f, "{e}"),
            Self::TruthCsv(e) => write!(f, "{e}"),
            Self::FaultPlanInRealTime => f.write_str(
                "a fault plan is for lockstep runs; real-time faults are injected by the supervisor",
            ),
            Self::Incomplete(what) => write!(f, "{what} is incomplete"),
            Self::Format { what, reason } => write!(f, "{what}: {reason}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<StartError> for RunError {
    fn from(e: StartError) -> Self {
        Self::Start(e)
    }
}

impl From<IpcError> for RunError {
    fn from(e: IpcError) -> Self {
        Self::Start(e.into())
    }
}

impl From<SourceError> for RunError {
    fn from(e: SourceError) -> Self {
        Self::Source(e)
    }
}

impl From<TrajectoryError> for RunError {
    fn from(e: TrajectoryError) -> Self {
        Self::TruthCsv(e)
    }
}

impl From<SourceError> for ProcessError {
    fn from(e: SourceError) -> Self {
        Self::Run(RunError::Source(e))
    }
}

/// Why the ground-truth CSV failed.
#[derive(Debug)]
pub enum TrajectoryError {
    /// The file could not be created.
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A row could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The writer thread could not start, or ended abnormally.
    Writer(String),
}

impl fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Create { path, error } => write!(f, "{}: cannot create: {error}", path.display()),
            Self::Write { path, error } => write!(f, "{}: write failed: {error}", path.display()),
            Self::Writer(why) => write!(f, "the trajectory writer {why}"),
        }
    }
}

impl std::error::Error for TrajectoryError {}

/// What ends a process of the stack with an error: its `main` prints it (one line, named
/// after the process) and exits with status 2.
#[derive(Debug)]
pub enum ProcessError {
    /// Start-up failed.
    Start(StartError),
    /// The loop failed.
    Run(RunError),
}

impl ProcessError {
    /// `true` when the process did nothing wrong: a spare let go unactivated.
    pub fn is_release(&self) -> bool {
        matches!(
            self,
            Self::Start(StartError::Released) | Self::Run(RunError::Start(StartError::Released))
        )
    }
}

impl fmt::Display for ProcessError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Start(e) => write!(f, "{e}"),
            Self::Run(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ProcessError {}

impl From<StartError> for ProcessError {
    fn from(e: StartError) -> Self {
        Self::Start(e)
    }
}

impl From<RunError> for ProcessError {
    fn from(e: RunError) -> Self {
        Self::Run(e)
    }
}

impl From<ConfigError> for ProcessError {
    fn from(e: ConfigError) -> Self {
        Self::Start(e.into())
    }
}

impl From<IpcError> for ProcessError {
    fn from(e: IpcError) -> Self {
        Self::Start(e.into())
    }
}

impl From<TrajectoryError> for ProcessError {
    fn from(e: TrajectoryError) -> Self {
        Self::Start(e.into())
    }
}

impl From<RestoreError> for ProcessError {
    fn from(e: RestoreError) -> Self {
        Self::Start(e.into())
    }
}
