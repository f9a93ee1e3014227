//! The ports the harness opens for every loop besides its stage's or source's own: status,
//! telemetry, supervision and, for a stage, lockstep progress, the plant's wake-up and its
//! checkpoints. A spare opens them before it waits for its activation (its wake-up listener
//! only afterwards, so a waiting spare costs the stack's notifications nothing).

use crate::ports::{Output, Ports};
use crate::supervision::{CheckpointSchedule, CheckpointWriter, SupervisionPorts};
use crate::telemetry::TelemetryOutput;
use iceoryx2::port::notifier::Notifier;
use rtflight_laws::schedule::Role;
use rtflight_msg as msg;
use rtflight_msg::{IpcError, ProcessStatus, Progress};
use std::rc::Rc;

/// What a loop's ports depend on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct LoopSettings {
    /// Lockstep (progress and the stack health matter) or real time.
    pub lockstep: bool,
    /// The role's hang timeout [ns]: the heartbeat goes out five times per timeout.
    pub hang_timeout_ns: u64,
    /// A stage (it reports lockstep progress and wakes the plant) rather than a source.
    pub stage: bool,
    /// The stage keeps state: when its checkpoints are taken, and the hash binding them to
    /// the configuration, mission and build.
    pub checkpoints: Option<(CheckpointSchedule, u64)>,
}

/// A stage's share of the lockstep barrier: its progress, and the plant's wake-up.
pub(crate) struct LockstepPorts {
    /// "Done with step k".
    pub progress: Output<Progress>,
    /// The plant's wake-up (the last role of a step wakes it).
    pub plant_wake: Rc<Notifier<rtflight_msg::Ipc>>,
}

/// The loop's own ports.
pub(crate) struct LoopPorts {
    /// The process's status.
    pub status: Output<ProcessStatus>,
    /// Histogram snapshots for the launcher.
    pub telemetry: TelemetryOutput,
    /// Heartbeat, supervisor state, stack health, failsafe events.
    pub supervision: SupervisionPorts,
    /// A stage's progress and the plant's wake-up.
    pub lockstep: Option<LockstepPorts>,
    /// A stateful stage's checkpoints.
    pub checkpoint: Option<CheckpointWriter>,
}

impl LoopPorts {
    /// Opens them on `ports`.
    pub fn open(ports: &Ports, settings: &LoopSettings) -> Result<Self, IpcError> {
        let role = ports.role();
        Ok(Self {
            status: ports.output_on(&msg::status_suffix(role), false)?,
            telemetry: TelemetryOutput::new(ports.node(), ports.vehicle(), role)?,
            supervision: SupervisionPorts::new(ports, settings.lockstep, settings.hang_timeout_ns)?,
            lockstep: if settings.stage {
                Some(LockstepPorts {
                    progress: ports.output_on(&msg::progress_suffix(role), false)?,
                    plant_wake: ports.notifier(Role::Plant)?,
                })
            } else {
                None
            },
            checkpoint: match settings.checkpoints {
                Some((schedule, hash)) => Some(CheckpointWriter::new(ports, schedule, hash)?),
                None => None,
            },
        })
    }
}
