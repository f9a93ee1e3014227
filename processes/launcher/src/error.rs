//! The launcher's errors, one enum per operation: starting a child ([`SpawnError`]), handing
//! a spare its envelope ([`ActivateError`]), writing a report or a plot ([`OutputError`]),
//! a flight ([`LaunchError`]) and a chaos run ([`ChaosError`]). Each message names what
//! failed, the file or process it concerns, and what to do where there is something to do.

use rtflight_config::ConfigError;
use rtflight_laws::control::allocation::GeometryError;
use rtflight_laws::schedule::Role;
use rtflight_msg::IpcError;
use std::fmt;
use std::path::PathBuf;

/// Why a child process (a role, the world, the ground-station endpoint, the logger) could not
/// be started.
#[derive(Debug)]
pub enum SpawnError {
    /// The binary is not there.
    Missing {
        /// The role it would run.
        role: Role,
        /// Where it was looked for.
        path: PathBuf,
    },
    /// The path is not an executable file.
    NotExecutable {
        /// The role it would run.
        role: Role,
        /// The path.
        path: PathBuf,
    },
    /// `fork`/`exec` failed.
    Start {
        /// The binary.
        path: PathBuf,
        /// What the kernel said.
        source: std::io::Error,
    },
    /// The launcher's own subscription to the child's status could not be made.
    Subscribe(IpcError),
}

impl fmt::Display for SpawnError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Missing { role, path } => write!(
                f,
                "cannot start the {role} process: {} does not exist (build every binary with `cargo build --release --workspace`, or set RTFLIGHT_BIN_DIR)",
                path.display()
            ),
            Self::NotExecutable { role, path } => write!(
                f,
                "cannot start the {role} process: {} is not an executable file",
                path.display()
            ),
            Self::Start { path, source } => write!(f, "cannot start {}: {source}", path.display()),
            Self::Subscribe(e) => write!(f, "cannot subscribe to the child's status: {e}"),
        }
    }
}

impl std::error::Error for SpawnError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Start { source, .. } => Some(source),
            Self::Subscribe(e) => Some(e),
            Self::Missing { .. } | Self::NotExecutable { .. } => None,
        }
    }
}

/// Why a spare could not take over.
#[derive(Debug)]
pub enum ActivateError {
    /// The child was not started as a spare (it has no standard input to write).
    NotSpare,
    /// Writing the envelope failed (the spare has died).
    Write {
        /// The spare.
        pid: i32,
        /// What the pipe said.
        source: std::io::Error,
    },
}

impl fmt::Display for ActivateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotSpare => f.write_str("not a spare (no standard input to write)"),
            Self::Write { pid, source } => {
                write!(f, "cannot activate the spare (pid {pid}): {source}")
            }
        }
    }
}

impl std::error::Error for ActivateError {}

/// Why a report file or a plot could not be written.
#[derive(Debug)]
pub enum OutputError {
    /// Creating the file or its directory failed.
    Create {
        /// The file or directory.
        path: PathBuf,
        /// What the file system said.
        source: std::io::Error,
    },
    /// Writing the file failed.
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the file system said.
        source: std::io::Error,
    },
    /// The plotting library refused (its errors are not `std::error::Error`s we could keep).
    Plot {
        /// The SVG file.
        path: PathBuf,
        /// Its message.
        detail: String,
    },
    /// A chart was asked for with no finite point in it.
    NothingToPlot {
        /// The SVG file that was not written.
        path: PathBuf,
    },
}

impl OutputError {
    /// An [`OutputError::Create`] of `path`.
    pub fn create(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Create { path, source }
    }

    /// An [`OutputError::Io`] on `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }

    /// An [`OutputError::Plot`] on `path`.
    pub fn plot<E: fmt::Debug>(path: impl Into<PathBuf>) -> impl FnOnce(E) -> Self {
        let path = path.into();
        move |e| Self::Plot {
            path,
            detail: format!("{e:?}"),
        }
    }
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Create { path, source } => {
                write!(f, "{}: cannot create: {source}", path.display())
            }
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Plot { path, detail } => write!(f, "{}: {detail}", path.display()),
            Self::NothingToPlot { path } => write!(f, "{}: nothing to plot", path.display()),
        }
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Create { source, .. } | Self::Io { source, .. } => Some(source),
            Self::Plot { .. } | Self::NothingToPlot { .. } => None,
        }
    }
}

/// Why a flight could not start (or its report could not be written).
#[derive(Debug)]
pub enum LaunchError {
    /// The configuration, the mission or an override is invalid.
    Config(ConfigError),
    /// The airframe's geometry cannot be allocated (the in-process reference of a chaos run).
    Geometry(GeometryError),
    /// `--operator gcs` without `--realtime`.
    GcsNeedsRealtime,
    /// `--simulator board` without `[sensors] source = "board"`.
    BoardNeedsBoardSource,
    /// `--simulator board` without `--realtime`.
    BoardNeedsRealtime,
    /// `--simulator iio` without `[sensors] source = "iio"`.
    IioNeedsIioSource,
    /// `--simulator iio` without `--realtime`.
    IioNeedsRealtime,
    /// `--simulator iio`: the actuator's MAVLink link has no other end the world can take.
    IioNeedsOutputLink(String),
    /// The world's GPS is read by gpsd, and there is no gpsd to run.
    GpsdNotInstalled,
    /// A lockstep fault plan with `--realtime`.
    LockstepPlanInRealtime,
    /// Another stack already runs for this vehicle.
    AlreadyRunning {
        /// The `[vehicle] name`.
        vehicle: String,
        /// The other launcher.
        pid: u32,
    },
    /// The flight log's file or directory cannot be written.
    LogFile {
        /// The file or directory.
        path: PathBuf,
        /// Whether it was the directory that could not be created.
        directory: bool,
        /// What the file system said.
        source: std::io::Error,
    },
    /// A child could not be started.
    Spawn(SpawnError),
    /// The launcher's own iceoryx2 ports could not be made.
    Ipc(IpcError),
    /// The latency report could not be written.
    Output(OutputError),
}

impl fmt::Display for LaunchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(e) => e.fmt(f),
            Self::Geometry(e) => e.fmt(f),
            Self::GcsNeedsRealtime => {
                f.write_str("a ground station flies the vehicle in real time: add --realtime")
            }
            Self::BoardNeedsBoardSource => f.write_str(
                "--simulator board plays the board that [sensors] source = \"board\" reads: set it (with [stack] profile = \"companion\")",
            ),
            Self::BoardNeedsRealtime => {
                f.write_str("--simulator board runs in real time (a board has its own clock): add --realtime")
            }
            Self::IioNeedsIioSource => f.write_str(
                "--simulator iio plays the devices that [sensors] source = \"iio\" reads: set it (with [stack] profile = \"companion\")",
            ),
            Self::IioNeedsRealtime => {
                f.write_str("--simulator iio runs in real time (the devices have their own clock): add --realtime")
            }
            Self::IioNeedsOutputLink(why) => write!(
                f,
                "--simulator iio takes the motor frames at the other end of [actuator.mavlink] url: {why}"
            ),
            Self::GpsdNotInstalled => f.write_str(
                "the world's GPS is read through gpsd ([sensors.gps] source = \"gpsd\"), and gpsd is not installed: apt-get install gpsd",
            ),
            Self::LockstepPlanInRealtime => {
                f.write_str("a lockstep fault plan cannot be flown in real time")
            }
            Self::AlreadyRunning { vehicle, pid } => write!(
                f,
                "a stack for vehicle {vehicle:?} is already running (pid {pid}); give this one another [vehicle] name"
            ),
            Self::LogFile {
                path,
                directory: true,
                source,
            } => write!(f, "cannot create {} for the log: {source}", path.display()),
            Self::LogFile { path, source, .. } => {
                write!(f, "cannot write the log {}: {source}", path.display())
            }
            Self::Spawn(e) => e.fmt(f),
            Self::Ipc(e) => e.fmt(f),
            Self::Output(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for LaunchError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Config(e) => Some(e),
            Self::Spawn(e) => Some(e),
            Self::Ipc(e) => Some(e),
            Self::Output(e) => Some(e),
            Self::LogFile { source, .. } => Some(source),
            Self::Geometry(_)
            | Self::GcsNeedsRealtime
            | Self::BoardNeedsBoardSource
            | Self::BoardNeedsRealtime
            | Self::IioNeedsIioSource
            | Self::IioNeedsRealtime
            | Self::IioNeedsOutputLink(_)
            | Self::GpsdNotInstalled
            | Self::LockstepPlanInRealtime
            | Self::AlreadyRunning { .. } => None,
        }
    }
}

impl From<ConfigError> for LaunchError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

impl From<SpawnError> for LaunchError {
    fn from(e: SpawnError) -> Self {
        Self::Spawn(e)
    }
}

impl From<IpcError> for LaunchError {
    fn from(e: IpcError) -> Self {
        Self::Ipc(e)
    }
}

impl From<OutputError> for LaunchError {
    fn from(e: OutputError) -> Self {
        Self::Output(e)
    }
}

/// Why a chaos run could not be planned, flown or scored.
#[derive(Debug)]
pub enum ChaosError {
    /// `--roles` is empty.
    NoRoles,
    /// `--roles` names the simulated world.
    WorldRole(Role),
    /// More kills than a lockstep plan holds.
    TooManyFaults {
        /// The most a plan holds.
        max: usize,
    },
    /// `--downtime-ms` is negative or not a number.
    BadDowntime(f64),
    /// `--signal corrupt` where no divergence check can see it: in real time, or on a role
    /// without an active standby.
    CorruptUnseen {
        /// The role without an active standby (`None`: real time).
        role: Option<Role>,
    },
    /// The faults do not fit between take-off and landing.
    DoNotFit {
        /// Kills asked for.
        kills: usize,
        /// Flight time between take-off and the approach [s].
        flight_s: f64,
        /// What each needs (downtime plus settling) [s].
        needs_s: f64,
    },
    /// `--sensor-faults` with no sensor or no failure type to use.
    NoSensorFaults,
    /// `--sensor-fault-duration` is not a positive number of seconds.
    BadSensorFaultDuration(f64),
    /// The flight (or its fault-free reference) could not be run.
    Launch(LaunchError),
    /// The ground-truth CSV the flight wrote cannot be read.
    Truth(TruthCsvError),
    /// `chaos.json` or the plot could not be written.
    Output(OutputError),
}

impl fmt::Display for ChaosError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoRoles => f.write_str("--roles names no role"),
            Self::WorldRole(role) => write!(
                f,
                "the {role} is the simulated world: it is never faulted (--roles takes the control roles)"
            ),
            Self::TooManyFaults { max } => write!(f, "at most {max} faults per run"),
            Self::BadDowntime(ms) => {
                write!(f, "--downtime-ms {ms} must be a duration of 0 ms or more")
            }
            Self::CorruptUnseen { role: None } => f.write_str(
                "--signal corrupt is a silent fault that only the replica divergence check sees, and that check runs in lockstep (in real time two replicas may read different samples): drop --realtime",
            ),
            Self::CorruptUnseen { role: Some(role) } => write!(
                f,
                "--signal corrupt is a silent fault that only the replica divergence check sees: the {role} has no active standby to compare with (set [runtime.{role}] standby = \"active\", or leave it out of --roles)"
            ),
            Self::DoNotFit {
                kills,
                flight_s,
                needs_s,
            } => write!(
                f,
                "{kills} faults do not fit the {flight_s:.1} s of flight between take-off and landing (each needs {:.0} ms of downtime and settling); fly a longer mission (config/missions/long.toml) or fewer kills",
                needs_s * 1e3
            ),
            Self::NoSensorFaults => f.write_str(
                "--sensor-faults needs a sensor (--sensors) and a failure type other than ok (--failures)",
            ),
            Self::BadSensorFaultDuration(s) => {
                write!(f, "--sensor-fault-duration {s} must be more than 0 s")
            }
            Self::Launch(e) => e.fmt(f),
            Self::Truth(e) => e.fmt(f),
            Self::Output(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ChaosError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Launch(e) => Some(e),
            Self::Truth(e) => Some(e),
            Self::Output(e) => Some(e),
            _ => None,
        }
    }
}

impl From<LaunchError> for ChaosError {
    fn from(e: LaunchError) -> Self {
        Self::Launch(e)
    }
}

/// Why a ground-truth CSV (`--truth-csv`) cannot be read.
#[derive(Debug)]
pub enum TruthCsvError {
    /// The file cannot be read.
    Read {
        /// The file.
        path: PathBuf,
        /// What the file system said.
        source: std::io::Error,
    },
    /// A row is not eleven numbers.
    Row {
        /// The file.
        path: PathBuf,
        /// Its line number (1-based).
        line: usize,
        /// What is wrong with it.
        what: String,
    },
}

impl fmt::Display for TruthCsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Row { path, line, what } => {
                write!(f, "{} line {line}: {what}", path.display())
            }
        }
    }
}

impl std::error::Error for TruthCsvError {}

/// Why `rtflight bench soak` cannot run or finish.
#[derive(Debug)]
pub enum SoakError {
    /// `--duration` is not a positive number of seconds.
    BadDuration(f64),
    /// `--kills-per-minute` is negative, not a number, or more than the stack can recover from.
    BadKillRate(f64),
    /// `--sample-every` is not a positive number of seconds.
    BadSampleInterval(f64),
    /// The mission does not end on the ground (a land or return item), so it cannot be
    /// flown again.
    MissionDoesNotLand(String),
    /// The flight could not be run.
    Launch(LaunchError),
    /// The ground-truth CSV the flight wrote cannot be read.
    Truth(TruthCsvError),
    /// The report could not be written.
    Output(OutputError),
}

impl fmt::Display for SoakError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadDuration(s) => write!(f, "--duration {s} must be more than 0 s"),
            Self::BadKillRate(n) => write!(
                f,
                "--kills-per-minute {n} must be between 0 and {} (a kill needs its recovery and settling before the next)",
                crate::soak::MAX_KILLS_PER_MINUTE
            ),
            Self::BadSampleInterval(s) => {
                write!(f, "--sample-every {s} must be more than 0 s")
            }
            Self::MissionDoesNotLand(name) => write!(
                f,
                "mission {name:?} does not end on the ground (a land or return-to-launch item): a soak lands, re-arms and flies it again"
            ),
            Self::Launch(e) => e.fmt(f),
            Self::Truth(e) => e.fmt(f),
            Self::Output(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for SoakError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Launch(e) => Some(e),
            Self::Truth(e) => Some(e),
            Self::Output(e) => Some(e),
            _ => None,
        }
    }
}

impl From<LaunchError> for SoakError {
    fn from(e: LaunchError) -> Self {
        Self::Launch(e)
    }
}
