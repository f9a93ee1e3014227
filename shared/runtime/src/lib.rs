//! The harness every rtflight process runs in (architecture.md §4–§6). A process starts
//! through [`main_with`] (a stage or the source) or [`auxiliary_main`] (the ground-station
//! endpoint, the flight logger): signal handlers, parent check, log level, the flight's
//! configuration with every override applied, its node; then runs the one loop skeleton
//! ([`skeleton`]: wait → drain → choose the step → step → wake the consumers → bookkeeping)
//! with one of two pacers, a stage's trigger input ([`Process::run`]) or a source's deadline,
//! outside clock or lockstep barrier ([`source::run_source`]).
//!
//! The modules, each depending only on those above it:
//!
//! | module | what it holds |
//! |---|---|
//! | [`clock`], [`signals`], [`realtime`] | time, signals, pinning and SCHED_FIFO |
//! | [`args`] | the command line every process shares |
//! | [`trajectory`], [`telemetry`] | the ground-truth CSV; histograms and their snapshots |
//! | [`ports`] | typed inputs and outputs, the node and its registries |
//! | [`restore`] | restore envelope, checkpoint hash, safety registers |
//! | [`supervision`] | heartbeat, supervisor state, failsafe events, checkpoints |
//! | [`loop_ports`] | the ports the harness opens for every loop |
//! | [`error`] | one error enum per operation |
//! | [`process`] | a started process |
//! | [`lockstep_faults`], [`logger_gate`] | the plant's lockstep fault injection and logger gate |
//! | [`skeleton`] | the one loop body and what it keeps |
//! | [`stage`], [`source`] | the two pacers |
//! | [`startup`], [`entry`] | what every process does first; how it starts and ends |
//!
//! Process shells in `processes/` are a few lines around one stage of `rtflight_laws::stages`.

pub mod args;
pub mod clock;
pub mod disk;
pub mod entry;
pub mod error;
pub mod lockstep_faults;
pub mod logger_gate;
pub(crate) mod loop_ports;
pub mod ports;
pub mod process;
pub mod realtime;
pub mod restore;
pub mod signals;
pub mod skeleton;
pub mod source;
pub mod stage;
pub mod startup;
pub mod supervision;
pub mod telemetry;
pub mod trajectory;
pub mod tuning;

pub use args::{ProcessArgs, StackArgs};
pub use disk::free_space_bytes;
pub use entry::{Auxiliary, AuxiliaryArgs, auxiliary_main, main_with};
pub use error::{ProcessError, RunError, SourceError, StartError, TrajectoryError};
pub use ports::{Input, InputPort, Origin, Output, Received, subscribe_standalone};
pub use process::{Mode, Process};
pub use restore::Restored;
pub use stage::{RunOptions, StepContext};
