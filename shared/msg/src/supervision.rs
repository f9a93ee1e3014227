//! Supervision and fault-injection messages (faults.md): each process's liveness heartbeat,
//! the supervisor's view of every role, the plant's lockstep stack health (which roles are
//! down at which step, and its kill/respawn requests in deterministic fault injection),
//! failsafe transition events, and stage checkpoints for warm restarts.

use super::{Header, Shape, UnknownByte, Wire, self_valued_wire};
use iceoryx2::prelude::ZeroCopySend;
use rtflight_laws::faults::{RoleHealth, StackHealth as LawStackHealth};
use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
use rtflight_laws::schedule::{Role, Topic};
use rtflight_laws::stages::ArmingCheck;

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
    /// `ArmingCheck as u8`: the process's failing arming check, or pass.
    pub arming_check: u8,
    /// Reserved, zero.
    pub reserved: [u8; 7],
}

impl Heartbeat {
    /// The process's arming check.
    pub fn arming_check(&self) -> Result<ArmingCheck, UnknownByte> {
        ArmingCheck::try_from(self.arming_check)
    }

    /// Every enumeration byte names a value.
    pub fn check(&self) -> Result<(), UnknownByte> {
        self.arming_check().map(|_| ())
    }
}

self_valued_wire!(Heartbeat, "heartbeat", Shape::LATEST_VALUE, checked);

/// Service suffix of the per-role heartbeat.
pub fn heartbeat_suffix(role: Role) -> String {
    format!("heartbeat/{}", role.name())
}

rtflight_laws::named_enum! {
    /// Where a role stands, as the supervisor sees it.
    #[derive(Debug, Default)]
    pub enum Supervised: "supervision state" as u8 {
        /// Spawned, not ready yet.
        #[default]
        Starting = 0 => "starting",
        /// Ready or running.
        Up = 1 => "up",
        /// A fault was injected (the signal is sent; a stopped process is still alive).
        Faulted = 2 => "faulted",
        /// Dead, reaped and cleaned up; waiting to be respawned.
        Down = 3 => "down",
        /// Past its restart limit (or policy `never`): it stays down.
        GivenUp = 4 => "given up",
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
    /// `ArmingCheck as u8`: the role's failing arming check (from its heartbeat), or pass.
    pub arming_check: u8,
    /// `Supervised as u8` of the active standby (`[runtime.<role>] standby = "active"`):
    /// `Down` when the role has none.
    pub standby_state: u8,
    /// Silent faults injected into the role so far (wrapping): what the lockstep plant
    /// waits for after it asked for one.
    pub faults_injected: u8,
    /// Pid of the active standby, the second instance that runs every step beside the
    /// current one (0: none).
    pub standby_pid: u32,
    /// Lockstep: the first step the active standby runs (it joined before it): it has sent
    /// no sample of an earlier step, and nobody waits for one.
    pub standby_join_step: u64,
}

impl RoleSupervision {
    /// The state (a received [`SupervisorState`] has been [checked](SupervisorState::check)).
    pub fn supervised(&self) -> Result<Supervised, UnknownByte> {
        Supervised::try_from(self.state)
    }

    /// The state of the active standby (`Down` when there is none).
    pub fn standby(&self) -> Result<Supervised, UnknownByte> {
        Supervised::try_from(self.standby_state)
    }

    /// `true` if instance `pid` of the role owes a sample of step `step`: the current one
    /// always, the active standby from the step it joined at.
    pub fn owes(&self, pid: u32, step: u64) -> bool {
        pid != self.standby_pid || step >= self.standby_join_step
    }

    /// The pids of the instances that run every step and must each report it: the current
    /// one, and the active standby once it is up.
    pub fn running_pids(&self) -> [Option<u32>; 2] {
        let current =
            (self.pid != 0 && self.supervised() == Ok(Supervised::Up)).then_some(self.pid);
        let standby = (self.standby_pid != 0 && self.standby() == Ok(Supervised::Up))
            .then_some(self.standby_pid);
        [current, standby]
    }

    /// The role's arming check.
    pub fn arming_check(&self) -> Result<ArmingCheck, UnknownByte> {
        ArmingCheck::try_from(self.arming_check)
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
    pub roles: [RoleSupervision; Role::COUNT],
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

    /// The state of `role` (a received state has been [checked](Self::check)).
    pub fn supervised(&self, role: Role) -> Result<Supervised, UnknownByte> {
        self.role(role).supervised()
    }

    /// `true` if the supervisor has given up on any role.
    pub fn any_given_up(&self) -> bool {
        self.roles
            .iter()
            .any(|r| r.supervised() == Ok(Supervised::GivenUp))
    }

    /// The first role (in [`Role::ALL`] order) whose arming check fails, and the check.
    pub fn failing_arming_check(&self) -> Option<(Role, ArmingCheck)> {
        Role::ALL.into_iter().find_map(|role| {
            let check = self.role(role).arming_check().ok()?;
            (check != ArmingCheck::Pass).then_some((role, check))
        })
    }

    /// Every enumeration byte names a value.
    pub fn check(&self) -> Result<(), UnknownByte> {
        self.roles.iter().try_for_each(|r| {
            r.supervised()
                .and(r.standby())
                .and(r.arming_check())
                .map(|_| ())
        })
    }
}

self_valued_wire!(SupervisorState, "supervisor", Shape::LATEST_VALUE, checked);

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

impl PlannedFault {
    /// The role to fault.
    pub fn target(&self) -> Result<Role, UnknownByte> {
        Role::try_from(self.role)
    }

    /// How.
    pub fn fault_signal(&self) -> Result<FaultSignal, UnknownByte> {
        FaultSignal::try_from(self.signal)
    }
}

rtflight_laws::named_enum! {
    /// How a fault is injected (`rtflight chaos --signal`).
    #[derive(Debug, Default)]
    pub enum FaultSignal: "fault signal" as u8 {
        /// SIGKILL: a crash.
        #[default]
        Kill = 0 => "kill",
        /// SIGSTOP: a hang, found by the liveness deadline.
        Stop = 1 => "stop",
        /// SIGSEGV: a crash by a fault.
        Segv = 2 => "segv",
        /// A silent fault: the process flips one bit of its stage's state (a stateless
        /// stage: of its next output) and flies on; only an active standby's replica
        /// divergence check can see it (SIGUSR2 asks for it).
        Corrupt = 3 => "corrupt",
    }
}

impl FaultSignal {
    /// The POSIX signal number.
    pub fn number(self) -> i32 {
        match self {
            Self::Kill => libc::SIGKILL,
            Self::Stop => libc::SIGSTOP,
            Self::Segv => libc::SIGSEGV,
            Self::Corrupt => CORRUPT_SIGNAL,
        }
    }
}

/// The signal that asks a process to corrupt its stage's state ([`FaultSignal::Corrupt`]).
pub const CORRUPT_SIGNAL: i32 = libc::SIGUSR2;

impl FaultSignal {
    /// `true` if the fault ends the process (a kill, a fault, a hang found by the liveness
    /// deadline); `false` for a silent fault that leaves it running.
    pub fn ends_process(self) -> bool {
        self != Self::Corrupt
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
    fn decode(&self) -> Result<GoCommand, UnknownByte> {
        let go = GoCommand {
            max_steps: self.max_steps,
            downtime_steps: self.downtime_steps,
            fault_count: (self.fault_count as usize).min(MAX_PLANNED_FAULTS),
            faults: self.faults,
        };
        for f in go.faults() {
            f.target()?;
            f.fault_signal()?;
        }
        Ok(go)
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
    pub roles: [RoleHealthWire; Role::COUNT],
}

/// What [`StackHealthMsg`] carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StackHealthValue {
    /// Which roles are up.
    pub health: LawStackHealth,
    /// Roles the plant asks to fault now, with the signal.
    pub kill_requests: [Option<FaultSignal>; Role::COUNT],
    /// Roles the plant asks to respawn now.
    pub respawn_requests: [bool; Role::COUNT],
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
        let mut roles = [RoleHealthWire::default(); Role::COUNT];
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
    fn decode(&self) -> Result<StackHealthValue, UnknownByte> {
        let step = |s: u64| (s != NEVER).then_some(s);
        let mut v = StackHealthValue::default();
        for (i, r) in self.roles.iter().enumerate() {
            v.health.roles[i] = RoleHealth {
                up: r.up,
                down_step: step(r.down_step),
                up_step: step(r.up_step),
            };
            v.kill_requests[i] = if r.kill_request {
                Some(FaultSignal::try_from(r.signal)?)
            } else {
                None
            };
            v.respawn_requests[i] = r.respawn_request;
        }
        Ok(v)
    }
}

rtflight_laws::named_enum! {
    /// What went into or out of a failsafe.
    #[derive(Debug)]
    pub enum FailsafeKind: "failsafe kind" as u8 {
        /// An input went stale (its samples are withheld, the stage's failsafe for it applies);
        /// `FailsafeEvent::topic` names it.
        InputStale = 0 => "input stale",
        /// Actuator: outputs the disarmed values because the motor commands stopped.
        OutputsDisarmed = 1 => "outputs disarmed",
        /// Attitude: level at the current heading, slow descent (no attitude setpoint).
        LevelDescent = 2 => "level descent",
        /// Position: the law rejected its input; last valid or failsafe setpoint.
        PositionFallback = 3 => "position fallback",
        /// Commander: a failsafe forced the flight mode (land).
        FailsafeMode = 4 => "failsafe mode",
        /// Estimator: the gyro is unhealthy (`sensor_health`: no data, stale, out of range…).
        GyroUnhealthy = 5 => "gyro unhealthy",
        /// Estimator: the accelerometer is unhealthy.
        AccelUnhealthy = 6 => "accel unhealthy",
        /// Estimator: the magnetometer is unhealthy.
        MagUnhealthy = 7 => "mag unhealthy",
        /// Estimator: the barometer is unhealthy.
        BaroUnhealthy = 8 => "baro unhealthy",
        /// Estimator: the GPS is unhealthy.
        GpsUnhealthy = 9 => "gps unhealthy",
        /// Plant: a gyro fault is injected.
        GyroFault = 10 => "gyro fault",
        /// Plant: an accelerometer fault is injected.
        AccelFault = 11 => "accel fault",
        /// Plant: a magnetometer fault is injected.
        MagFault = 12 => "mag fault",
        /// Plant: a barometer fault is injected.
        BaroFault = 13 => "baro fault",
        /// Plant: a GPS fault is injected.
        GpsFault = 14 => "gps fault",
        /// Estimator: a gyro of several is unhealthy or inconsistent; the vote flies on another
        /// (`imu_voting`).
        GyroFailover = 15 => "gyro failover",
        /// Estimator: an accelerometer of several is unhealthy; the vote flies on another.
        AccelFailover = 16 => "accel failover",
        /// A consumer received the two instances' samples of one step of `topic` (an active
        /// standby's replicas, lockstep) and they differ: a silent fault in one of them
        /// (engaged at the first differing step, cleared when they agree again).
        ReplicaDivergence = 17 => "replica divergence",
    }
}

impl FailsafeKind {
    /// The estimator's "`sensor` unhealthy".
    pub fn sensor_unhealthy(sensor: FaultySensor) -> Self {
        [
            Self::GyroUnhealthy,
            Self::AccelUnhealthy,
            Self::MagUnhealthy,
            Self::BaroUnhealthy,
            Self::GpsUnhealthy,
        ][sensor as usize]
    }

    /// The plant's "`sensor` fault injected".
    pub fn sensor_fault(sensor: FaultySensor) -> Self {
        [
            Self::GyroFault,
            Self::AccelFault,
            Self::MagFault,
            Self::BaroFault,
            Self::GpsFault,
        ][sensor as usize]
    }

    /// The estimator's "an instance of `sensor` failed, flying on another" (the IMU's only).
    pub fn sensor_failover(sensor: FaultySensor) -> Option<Self> {
        match sensor {
            FaultySensor::Gyro => Some(Self::GyroFailover),
            FaultySensor::Accel => Some(Self::AccelFailover),
            FaultySensor::Mag | FaultySensor::Baro | FaultySensor::Gps => None,
        }
    }

    /// The sensor an unhealthy, fault or failover event is about.
    pub fn sensor(self) -> Option<FaultySensor> {
        let byte = self as u8;
        match byte {
            5..=9 => FaultySensor::try_from(byte - 5).ok(),
            10..=14 => FaultySensor::try_from(byte - 10).ok(),
            15..=16 => FaultySensor::try_from(byte - 15).ok(),
            _ => None,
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

impl FailsafeEvent {
    /// What went into or out of a failsafe (a received event has been [checked](Self::check)).
    pub fn failsafe_kind(&self) -> Result<FailsafeKind, UnknownByte> {
        FailsafeKind::try_from(self.kind)
    }

    /// The stale input, for [`FailsafeKind::InputStale`] (255: none).
    pub fn stale_topic(&self) -> Result<Option<Topic>, UnknownByte> {
        match self.topic {
            u8::MAX => Ok(None),
            byte => Topic::try_from(byte).map(Some),
        }
    }

    /// Every enumeration byte names a value.
    pub fn check(&self) -> Result<(), UnknownByte> {
        self.failsafe_kind()?;
        self.stale_topic().map(|_| ())
    }
}

self_valued_wire!(FailsafeEvent, "events", Shape::QUEUE, checked);

/// A live sensor fault for the plant to inject (`rtflight inject`, a ground station's
/// MAV_CMD_INJECT_FAILURE): `sensor` fails as `failure` for `duration_ms` (0: until another
/// request, `ok` among them, ends it). A queue: no request is lost between two steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.SensorFaultRequest")]
pub struct SensorFaultRequest {
    /// Header.
    pub header: Header,
    /// How long [ms]; 0 until ended.
    pub duration_ms: u32,
    /// `FaultySensor as u8`.
    pub sensor: u8,
    /// `Failure as u8`.
    pub failure: u8,
    /// The sensor's instance, from 1; 0 every one (MAV_CMD_INJECT_FAILURE param3).
    pub instance: u8,
    /// Reserved, zero.
    pub reserved: u8,
}

impl SensorFaultRequest {
    /// `sensor`'s `instance` (0: every one) failing as `failure` for `duration_ms`.
    pub fn new(sensor: FaultySensor, instance: u8, failure: Failure, duration_ms: u32) -> Self {
        Self {
            header: Header::default(),
            duration_ms,
            sensor: sensor as u8,
            failure: failure as u8,
            instance,
            reserved: 0,
        }
    }

    /// The sensor (a received request has been [checked](Self::check)).
    pub fn faulty_sensor(&self) -> Result<FaultySensor, UnknownByte> {
        FaultySensor::try_from(self.sensor)
    }

    /// The failure type.
    pub fn failure_type(&self) -> Result<Failure, UnknownByte> {
        Failure::try_from(self.failure)
    }

    /// Every enumeration byte names a value.
    pub fn check(&self) -> Result<(), UnknownByte> {
        self.faulty_sensor()?;
        self.failure_type().map(|_| ())
    }
}

self_valued_wire!(SensorFaultRequest, "sensor_fault", Shape::QUEUE, checked);

/// Service suffix on which the plant gives back each [`SensorFaultRequest`] it applied
/// (its header: the step and the time it took effect), whether or not it changed the
/// sensor's state — the requester's answer (`rtflight inject`).
pub const SENSOR_FAULT_APPLIED: &str = "sensor_fault_applied";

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

self_valued_wire!(Checkpoint, "checkpoint", Shape::FEW_READERS, checked);

impl Checkpoint {
    /// The role whose stage state this is.
    pub fn stage_role(&self) -> Result<Role, UnknownByte> {
        Role::try_from(self.role)
    }

    /// Every enumeration byte names a value.
    pub fn check(&self) -> Result<(), UnknownByte> {
        self.stage_role().map(|_| ())
    }

    /// The encoded state.
    pub fn bytes(&self) -> &[u8] {
        &self.state[..(self.len as usize).min(MAX_CHECKPOINT_BYTES)]
    }
}

/// Service suffix of the per-role checkpoint.
pub fn checkpoint_suffix(role: Role) -> String {
    format!("checkpoint/{}", role.name())
}
