//! Supervision and fault-injection messages (faults.md): each process's liveness heartbeat,
//! the supervisor's view of every role, the plant's lockstep stack health (which roles are
//! down at which step, and its kill/respawn requests in deterministic fault injection),
//! failsafe transition events, and stage checkpoints for warm restarts.

use super::{Header, Shape, Wire, self_valued_wire};
use iceoryx2::prelude::ZeroCopySend;
use rtflight_laws::faults::{RoleHealth, StackHealth as LawStackHealth};
use rtflight_laws::schedule::{Role, Topic};

/// Liveness of one process, published from its own loop (never from a side thread: a hung
/// step must stop it) at least every fifth of its hang timeout, on `heartbeat/<role>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.Heartbeat")]
pub struct Heartbeat {
    /// Header (`publish_wall_ns` is the liveness time, `step` the last step run).
    pub header: Header,
    /// Steps run so far.
    pub steps_run: u64,
    /// CLOCK_MONOTONIC of this process's first published output (0: none yet) [ns].
    pub first_output_wall_ns: u64,
    /// The supervisor generation whose new subscribers this process's publishers have been
    /// connected to (their history delivered), see [`SupervisorState::generation`].
    pub connections_generation: u64,
}

self_valued_wire!(Heartbeat, "heartbeat", Shape::LATEST_VALUE);

/// Service suffix of the per-role heartbeat.
pub fn heartbeat_suffix(role: Role) -> String {
    format!("heartbeat/{}", role.name())
}

/// Where a role stands, as the supervisor sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum Supervised {
    /// Spawned, not ready yet.
    #[default]
    Starting = 0,
    /// Ready or running.
    Up = 1,
    /// A fault was injected (the signal is sent; a stopped process is still alive).
    Faulted = 2,
    /// Dead, reaped and cleaned up; waiting to be respawned.
    Down = 3,
    /// Past its restart limit (or policy `never`): it stays down.
    GivenUp = 4,
}

impl Supervised {
    /// From the wire byte.
    pub fn from_u8(v: u8) -> Self {
        match v {
            1 => Self::Up,
            2 => Self::Faulted,
            3 => Self::Down,
            4 => Self::GivenUp,
            _ => Self::Starting,
        }
    }

    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Starting => "starting",
            Self::Up => "up",
            Self::Faulted => "faulted",
            Self::Down => "down",
            Self::GivenUp => "given up",
        }
    }
}

/// One role in [`SupervisorState`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
pub struct RoleSupervision {
    /// Supervisor generation at which the current instance became ready.
    pub ready_generation: u64,
    /// Pid of the current instance (0: none).
    pub pid: u32,
    /// Restarts so far.
    pub restarts: u32,
    /// `Supervised as u8`.
    pub state: u8,
    /// Reserved, zero.
    pub reserved: [u8; 7],
}

impl RoleSupervision {
    /// The state.
    pub fn supervised(&self) -> Supervised {
        Supervised::from_u8(self.state)
    }
}

/// The supervisor's view of the stack (`supervisor`, history 1), republished on every change
/// with a new generation, and at 10 Hz.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.SupervisorState")]
pub struct SupervisorState {
    /// Header.
    pub header: Header,
    /// Increments with every change of any role's state.
    pub generation: u64,
    /// Per role, indexed by `Role as usize`.
    pub roles: [RoleSupervision; 7],
    /// SAFETY-CRITICAL: the supervisor has given up on the commander, so nobody can land and
    /// disarm the vehicle: the actuator must output disarmed values.
    pub disarm: bool,
    /// Reserved, zero.
    pub reserved: [u8; 3],
    /// The flight logger's pid while it runs (0: no logger, or it died). In lockstep the
    /// plant holds the flight while a live logger trails ([`crate::LOG_LAG_STEPS`]).
    pub logger_pid: u32,
}

impl SupervisorState {
    /// The entry of `role`.
    pub fn role(&self, role: Role) -> &RoleSupervision {
        &self.roles[role as usize]
    }

    /// `true` if the supervisor has given up on any role.
    pub fn any_given_up(&self) -> bool {
        self.roles
            .iter()
            .any(|r| r.supervised() == Supervised::GivenUp)
    }
}

self_valued_wire!(SupervisorState, "supervisor", Shape::LATEST_VALUE);

/// A fault injected at a step: what the plant asks the supervisor to do before it publishes
/// the step (lockstep fault injection, faults.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
pub struct PlannedFault {
    /// The step before whose sensors the fault happens.
    pub step: u64,
    /// `Role as u8`.
    pub role: u8,
    /// `FaultSignal as u8`.
    pub signal: u8,
    /// Reserved, zero.
    pub reserved: [u8; 6],
}

/// How a fault is injected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum FaultSignal {
    /// SIGKILL: a crash.
    #[default]
    Kill = 0,
    /// SIGSTOP: a hang, found by the liveness deadline.
    Stop = 1,
    /// SIGSEGV: a crash by a fault.
    Segv = 2,
}

impl FaultSignal {
    /// Every signal.
    pub const ALL: [FaultSignal; 3] = [Self::Kill, Self::Stop, Self::Segv];

    /// From the wire byte.
    pub fn from_u8(v: u8) -> Self {
        match v {
            1 => Self::Stop,
            2 => Self::Segv,
            _ => Self::Kill,
        }
    }

    /// The command-line spelling.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Kill => "kill",
            Self::Stop => "stop",
            Self::Segv => "segv",
        }
    }

    /// From the command-line spelling.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The POSIX signal number.
    pub fn number(self) -> i32 {
        match self {
            Self::Kill => libc::SIGKILL,
            Self::Stop => libc::SIGSTOP,
            Self::Segv => libc::SIGSEGV,
        }
    }
}

/// Most faults one lockstep run can plan.
pub const MAX_PLANNED_FAULTS: usize = 512;

/// The launcher's "go" to the plant: lockstep starts stepping (the operator command is
/// already published by then, so the commander sees it at step 0), with the fault plan of a
/// deterministic chaos run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v2.Go")]
pub struct Go {
    /// Header.
    pub header: Header,
    /// Stop after this many steps (0 = until the mission completes).
    pub max_steps: u64,
    /// Steps a faulted role stays down before it is respawned.
    pub downtime_steps: u64,
    /// Faults planned, in step order.
    pub fault_count: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// The plan (the first `fault_count` entries).
    pub faults: [PlannedFault; MAX_PLANNED_FAULTS],
}

/// What [`Go`] carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GoCommand {
    /// Stop after this many steps (0 = until the mission completes).
    pub max_steps: u64,
    /// Steps a faulted role stays down before it is respawned.
    pub downtime_steps: u64,
    /// Faults planned, in step order.
    pub fault_count: usize,
    /// The plan.
    pub faults: [PlannedFault; MAX_PLANNED_FAULTS],
}

impl GoCommand {
    /// A run without faults.
    pub fn new(max_steps: u64) -> Self {
        Self {
            max_steps,
            downtime_steps: 0,
            fault_count: 0,
            faults: [PlannedFault::default(); MAX_PLANNED_FAULTS],
        }
    }

    /// The planned faults.
    pub fn faults(&self) -> &[PlannedFault] {
        &self.faults[..self.fault_count.min(MAX_PLANNED_FAULTS)]
    }
}

impl Wire for Go {
    type Value = GoCommand;
    const TOPIC: Option<Topic> = None;
    const NAME: &'static str = "go";
    const SHAPE: Shape = Shape::FEW_READERS;
    fn header(&self) -> &Header {
        &self.header
    }
    fn encode(header: Header, value: &GoCommand) -> Self {
        Self {
            header,
            max_steps: value.max_steps,
            downtime_steps: value.downtime_steps,
            fault_count: value.fault_count.min(MAX_PLANNED_FAULTS) as u32,
            reserved: 0,
            faults: value.faults,
        }
    }
    fn decode(&self) -> GoCommand {
        GoCommand {
            max_steps: self.max_steps,
            downtime_steps: self.downtime_steps,
            fault_count: (self.fault_count as usize).min(MAX_PLANNED_FAULTS),
            faults: self.faults,
        }
    }
}

/// One role in [`StackHealthMsg`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
pub struct RoleHealthWire {
    /// Step of the last time the role went down (`u64::MAX`: never).
    pub down_step: u64,
    /// Step of the last time it rejoined (`u64::MAX`: never).
    pub up_step: u64,
    /// Up now.
    pub up: bool,
    /// The plant asks the supervisor to inject the planned fault into this role now.
    pub kill_request: bool,
    /// The plant asks the supervisor to respawn this (down) role now.
    pub respawn_request: bool,
    /// `FaultSignal as u8` of the kill request.
    pub signal: u8,
    /// Reserved, zero.
    pub reserved: [u8; 4],
}

/// What the plant publishes on `stack_health` in lockstep: which roles are down at step
/// `header.step` (so every role's harness runs the same schedule, faults.md §5), and its
/// requests to the supervisor. Published on every change and at every step while a role is
/// down: it is then the clock of the roles whose trigger is silent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.StackHealth")]
pub struct StackHealthMsg {
    /// Header (`step`: the step this health holds for).
    pub header: Header,
    /// Per role, indexed by `Role as usize`.
    pub roles: [RoleHealthWire; 7],
}

/// What [`StackHealthMsg`] carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StackHealthValue {
    /// Which roles are up.
    pub health: LawStackHealth,
    /// Roles the plant asks to fault now, with the signal.
    pub kill_requests: [Option<FaultSignal>; 7],
    /// Roles the plant asks to respawn now.
    pub respawn_requests: [bool; 7],
}

const NEVER: u64 = u64::MAX;

impl Wire for StackHealthMsg {
    type Value = StackHealthValue;
    const TOPIC: Option<Topic> = None;
    const NAME: &'static str = "stack_health";
    fn header(&self) -> &Header {
        &self.header
    }
    fn encode(header: Header, v: &StackHealthValue) -> Self {
        let mut roles = [RoleHealthWire::default(); 7];
        for (i, r) in roles.iter_mut().enumerate() {
            let h = v.health.roles[i];
            *r = RoleHealthWire {
                down_step: h.down_step.unwrap_or(NEVER),
                up_step: h.up_step.unwrap_or(NEVER),
                up: h.up,
                kill_request: v.kill_requests[i].is_some(),
                respawn_request: v.respawn_requests[i],
                signal: v.kill_requests[i].map_or(0, |s| s as u8),
                reserved: [0; 4],
            };
        }
        Self { header, roles }
    }
    fn decode(&self) -> StackHealthValue {
        let step = |s: u64| (s != NEVER).then_some(s);
        let mut v = StackHealthValue::default();
        for (i, r) in self.roles.iter().enumerate() {
            v.health.roles[i] = RoleHealth {
                up: r.up,
                down_step: step(r.down_step),
                up_step: step(r.up_step),
            };
            v.kill_requests[i] = r.kill_request.then(|| FaultSignal::from_u8(r.signal));
            v.respawn_requests[i] = r.respawn_request;
        }
        v
    }
}

/// What went into or out of a failsafe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum FailsafeKind {
    /// An input went stale (its samples are withheld, the stage's failsafe for it applies);
    /// `FailsafeEvent::topic` names it.
    InputStale = 0,
    /// Actuator: outputs the disarmed values because the motor commands stopped.
    OutputsDisarmed = 1,
    /// Attitude: level at the current heading, slow descent (no attitude setpoint).
    LevelDescent = 2,
    /// Position: the law rejected its input; last valid or failsafe setpoint.
    PositionFallback = 3,
    /// Commander: a failsafe forced the flight mode (land).
    FailsafeMode = 4,
}

impl FailsafeKind {
    /// From the wire byte.
    pub fn from_u8(v: u8) -> Option<Self> {
        Some(match v {
            0 => Self::InputStale,
            1 => Self::OutputsDisarmed,
            2 => Self::LevelDescent,
            3 => Self::PositionFallback,
            4 => Self::FailsafeMode,
            _ => return None,
        })
    }

    /// Short name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::InputStale => "input stale",
            Self::OutputsDisarmed => "outputs disarmed",
            Self::LevelDescent => "level descent",
            Self::PositionFallback => "position fallback",
            Self::FailsafeMode => "failsafe mode",
        }
    }
}

/// A failsafe transition of one process (`events/<role>`, a queue, not latest-value).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.FailsafeEvent")]
pub struct FailsafeEvent {
    /// Header (`step`: the step it happened at; `publish_wall_ns`: when).
    pub header: Header,
    /// The stack clock at the transition (simulated time in lockstep) [ns].
    pub time_ns: u64,
    /// `FailsafeKind as u8`.
    pub kind: u8,
    /// `Topic as u8` of the input for `InputStale` (255 otherwise).
    pub topic: u8,
    /// Engaged (true) or recovered (false).
    pub engaged: bool,
    /// Reserved, zero.
    pub reserved: [u8; 5],
}

self_valued_wire!(FailsafeEvent, "events", Shape::QUEUE);

/// Service suffix of the per-role failsafe events.
pub fn events_suffix(role: Role) -> String {
    format!("events/{}", role.name())
}

/// Largest encoded stage state a checkpoint carries [bytes].
pub const MAX_CHECKPOINT_BYTES: usize = 8192;

/// A stage's state for a warm restart (`checkpoint/<role>`, history 1): fixed size,
/// versioned, and bound to the parameters it was taken with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.Checkpoint")]
pub struct Checkpoint {
    /// Header (`step`: the step after which it was taken).
    pub header: Header,
    /// Hash of the configuration, mission, wire version and stage layout it depends on; a
    /// checkpoint with another hash is refused.
    pub params_hash: u64,
    /// `Role as u8`.
    pub role: u8,
    /// Reserved, zero.
    pub reserved: [u8; 3],
    /// Bytes of `state` in use.
    pub len: u32,
    /// The stage state (postcard encoding).
    pub state: [u8; MAX_CHECKPOINT_BYTES],
}

self_valued_wire!(Checkpoint, "checkpoint", Shape::FEW_READERS);

impl Checkpoint {
    /// The encoded state.
    pub fn bytes(&self) -> &[u8] {
        &self.state[..(self.len as usize).min(MAX_CHECKPOINT_BYTES)]
    }
}

/// Service suffix of the per-role checkpoint.
pub fn checkpoint_suffix(role: Role) -> String {
    format!("checkpoint/{}", role.name())
}
