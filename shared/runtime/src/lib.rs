//! The harness every rtflight process runs in (architecture.md §4–§6): start-up (command line,
//! configuration, real-time set-up, iceoryx2 node, signals), typed ports, the data-triggered
//! stage loop with lockstep and deadlines, the source harness (plant or simulator bridge), and the trajectory writer.
//! Process shells in `processes/` are a few lines around one stage of `rtflight_laws::stages`.

pub mod args;
pub mod clock;
pub mod harness;
pub mod lockstep_faults;
pub mod logger_gate;
pub mod process;
pub mod realtime;
pub mod signals;
pub mod source_loop;
pub mod supervision;
pub mod telemetry;
pub mod trajectory;

pub use args::{ProcessArgs, StackArgs};
pub use harness::{RunOptions, StepContext};
pub use process::{
    Input, InputPort, Mode, Origin, Output, Process, Restored, StartError, main_with,
};
