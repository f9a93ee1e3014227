//! What every loop does for its supervisor (faults.md): a liveness heartbeat from the loop
//! itself, the supervisor's state (a peer restarted: connect its new subscribers and hand
//! them the history; a role given up; the disarm order), the plant's lockstep stack health,
//! failsafe transition events, stage checkpoints, and the end of a flight whose supervisor
//! died (lockstep: stop at once; real time: land, and stop once disarmed).

use crate::ports::{Input, InputPort, Origin, Output, Ports};
use crate::restore::checkpoint_hash;
use crate::signals;
use rtflight_laws::faults::StackHealth;
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::ArmingCheck;
use rtflight_msg as msg;
use rtflight_msg::{Checkpoint, FailsafeEvent, FailsafeKind, Heartbeat, IpcError};

/// What a stage may know of supervision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SupervisionView {
    /// The supervisor died (real time: the flight must end safely).
    pub supervisor_lost: bool,
    /// The supervisor gave up on some role.
    pub role_given_up: bool,
    /// SAFETY-CRITICAL: output disarmed values (nobody is left to land and disarm).
    pub disarm: bool,
    /// The first role whose arming check fails, as the supervisor last said (the commander
    /// refuses to arm on it).
    pub failing_arming_check: Option<(Role, ArmingCheck)>,
    /// Which instance of its role this process is, as the supervisor last said.
    pub instance: Instance,
}

/// Which instance of its role a process is (`[runtime.<role>] standby = "active"` runs two).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Instance {
    /// The current one (also: a process started by hand, without a supervisor).
    Current,
    /// The active standby: it runs every step, but what must stay single (the actuator's
    /// link to a board or peer) it leaves to the current one until it takes over.
    Standby,
    /// Not known yet (the supervisor's state does not name this process yet).
    #[default]
    Unknown,
}

/// The supervision ports of one process.
pub struct SupervisionPorts {
    role: Role,
    lockstep: bool,
    supervised: bool,
    supervisor: Input<msg::SupervisorState>,
    health: Option<Input<msg::StackHealthMsg>>,
    vehicle_status: Option<Input<msg::VehicleStatus>>,
    heartbeat: Output<Heartbeat>,
    events: Output<FailsafeEvent>,
    tick_ns: u64,
    last_heartbeat_ns: u64,
    connections_generation: u64,
    publishers_generation_pending: bool,
    first_output_wall_ns: u64,
    failsafe_active: [bool; FailsafeKind::COUNT],
    /// Failsafe transitions published.
    pub failsafe_events: u64,
    arming_check: ArmingCheck,
    arming_check_pending: bool,
    divergences_said: u64,
}

impl SupervisionPorts {
    /// Opens the ports of `ports`' role; `hang_timeout_ns` is the role's hang timeout (the
    /// heartbeat goes out five times per timeout, so one late wake-up is not a hang).
    pub fn new(ports: &Ports, lockstep: bool, hang_timeout_ns: u64) -> Result<Self, IpcError> {
        let role = ports.role();
        let supervised = signals::supervisor_pid().is_some();
        Ok(Self {
            role,
            lockstep,
            supervised,
            supervisor: ports.subscribe()?,
            health: if lockstep {
                Some(ports.subscribe()?)
            } else {
                None
            },
            vehicle_status: if supervised && !lockstep {
                Some(ports.subscribe()?)
            } else {
                None
            },
            heartbeat: ports.output_on(&msg::heartbeat_suffix(role), false)?,
            events: ports.output_on(&msg::events_suffix(role), false)?,
            tick_ns: (hang_timeout_ns / 5).max(1_000_000),
            last_heartbeat_ns: 0,
            connections_generation: 0,
            publishers_generation_pending: false,
            first_output_wall_ns: 0,
            failsafe_active: [false; FailsafeKind::COUNT],
            failsafe_events: 0,
            arming_check: ArmingCheck::Pass,
            arming_check_pending: false,
            divergences_said: 0,
        })
    }

    /// Longest the loop may block without a heartbeat [ns].
    pub fn tick_ns(&self) -> u64 {
        self.tick_ns
    }

    /// Takes the latest supervisor state, stack health and vehicle status. When the
    /// supervisor reports a new generation (a peer restarted and is ready), every publisher
    /// of `ports` connects to the new subscribers, delivering them its last sample, and the
    /// next heartbeat says so.
    pub fn drain(&mut self, ports: &Ports) {
        self.supervisor.drain();
        if let Some(h) = &self.health {
            h.drain();
        }
        if let Some(v) = &self.vehicle_status {
            v.drain();
        }
        if let Some(s) = self.supervisor.latest_received()
            && s.value.generation > self.connections_generation
        {
            ports.update_connections();
            self.connections_generation = s.value.generation;
            self.publishers_generation_pending = true;
        }
    }

    /// `true` if [`Self::drain`] has a sample to take (a wait looks before it blocks).
    pub fn has_unread(&self) -> bool {
        self.supervisor.has_unread()
            || self.health.as_ref().is_some_and(|h| h.has_unread())
            || self.vehicle_status.as_ref().is_some_and(|v| v.has_unread())
    }

    /// The lockstep stack health (every role up when the plant published none).
    pub fn health(&self) -> StackHealth {
        self.health
            .as_ref()
            .and_then(|h| h.latest_received())
            .map_or_else(StackHealth::all_up, |h| h.value.health)
    }

    /// The step the latest stack health holds for (lockstep), if any was published.
    pub fn health_step(&self) -> Option<u64> {
        self.health.as_ref().and_then(|h| h.latest_step())
    }

    /// The supervisor's latest state.
    pub fn supervisor_state(&self) -> Option<msg::SupervisorState> {
        self.supervisor.latest_received().map(|s| s.value)
    }

    /// `true` while this process is its role's active standby (not the current instance):
    /// it runs every step and publishes, but its telemetry stays home, so the launcher
    /// reads one stream of histograms per role. Promoted, it reports.
    pub fn is_standby(&self) -> bool {
        self.supervisor_state()
            .is_some_and(|s| s.role(self.role).standby_pid == std::process::id())
    }

    /// What the stage may know.
    pub fn view(&self) -> SupervisionView {
        let state = self.supervisor_state();
        let pid = std::process::id();
        let instance = match state.map(|s| *s.role(self.role)) {
            _ if !self.supervised => Instance::Current,
            Some(r) if r.pid == pid => Instance::Current,
            Some(r) if r.standby_pid == pid => Instance::Standby,
            _ => Instance::Unknown,
        };
        SupervisionView {
            instance,
            supervisor_lost: signals::orphaned(),
            role_given_up: state.is_some_and(|s| s.any_given_up()),
            disarm: state.is_some_and(|s| s.disarm),
            failing_arming_check: state.and_then(|s| s.failing_arming_check()),
        }
    }

    /// Sets the arming check the heartbeat reports; a change is sent with the next one, at
    /// once.
    pub fn set_arming_check(&mut self, check: ArmingCheck) {
        if check != self.arming_check {
            self.arming_check = check;
            self.arming_check_pending = true;
        }
    }

    /// `true` when the process should end its loop: its supervisor died and either this is
    /// lockstep (a simulation nobody watches) or the vehicle is disarmed (the flight is over;
    /// the commander lands it first).
    pub fn flight_over(&self) -> bool {
        if !self.supervised || !signals::orphaned() {
            return false;
        }
        if self.lockstep {
            return true;
        }
        !self
            .vehicle_status
            .as_ref()
            .and_then(|v| v.latest_received())
            .is_some_and(|s| s.value.armed)
    }

    /// Publishes the heartbeat if it is due (or the connections generation or the arming
    /// check changed).
    pub fn heartbeat(&mut self, now_ns: u64, last_step: u64, steps_run: u64) {
        if now_ns.saturating_sub(self.last_heartbeat_ns) < self.tick_ns
            && !self.publishers_generation_pending
            && !self.arming_check_pending
        {
            return;
        }
        self.last_heartbeat_ns = now_ns;
        self.publishers_generation_pending = false;
        self.arming_check_pending = false;
        let beat = Heartbeat {
            header: msg::Header::default(),
            steps_run,
            first_output_wall_ns: self.first_output_wall_ns,
            connections_generation: self.connections_generation,
            arming_check: self.arming_check as u8,
            reserved: [0; 7],
        };
        self.heartbeat.send(
            Origin {
                step: last_step,
                ..Origin::default()
            },
            &beat,
        );
    }

    /// Notes that the process published an output at `wall_ns`.
    pub fn output_published(&mut self, wall_ns: u64) {
        if self.first_output_wall_ns == 0 {
            self.first_output_wall_ns = wall_ns;
        }
    }

    /// Publishes a failsafe transition.
    fn event(&mut self, kind: FailsafeKind, topic: u8, engaged: bool, step: u64, time_ns: u64) {
        self.failsafe_events += 1;
        let event = FailsafeEvent {
            header: msg::Header::default(),
            time_ns,
            kind: kind as u8,
            topic,
            engaged,
            reserved: [0; 5],
        };
        self.events.send(
            Origin {
                step,
                timestamp_ns: time_ns,
                ..Origin::default()
            },
            &event,
        );
    }

    /// Publishes a transition of a stage failsafe (`kind` other than `InputStale`).
    pub fn stage_failsafe(&mut self, kind: FailsafeKind, active: bool, step: u64, time_ns: u64) {
        let i = kind as usize;
        if self.failsafe_active[i] != active {
            self.failsafe_active[i] = active;
            self.event(kind, u8::MAX, active, step, time_ns);
        }
    }

    /// Publishes the stale/fresh transitions of `inputs` since the last call (`reported`
    /// holds what was said of each).
    pub fn input_transitions<I: std::ops::Deref<Target = dyn InputPort>>(
        &mut self,
        inputs: &[I],
        reported: &mut [bool],
        step: u64,
        time_ns: u64,
    ) {
        for (input, said) in inputs.iter().zip(reported.iter_mut()) {
            let stale = input.is_stale();
            if stale != *said {
                *said = stale;
                let topic = input.topic().map_or(u8::MAX, |t| t as u8);
                self.event(FailsafeKind::InputStale, topic, stale, step, time_ns);
            }
        }
    }

    /// Publishes the changes of the replicas' agreement `inputs` saw since the last call
    /// (an active standby's divergence check, lockstep): a `replica divergence` event at the
    /// step whose copies differed, with the input's topic.
    pub fn replica_transitions<I: std::ops::Deref<Target = dyn InputPort>>(
        &mut self,
        inputs: &[I],
        time_ns: u64,
    ) {
        for input in inputs {
            if let Some((step, diverged)) = input.take_divergence() {
                let topic = input.topic().map_or(u8::MAX, |t| t as u8);
                if diverged {
                    self.divergences_said += 1;
                    match self.divergences_said {
                        1..=3 => eprintln!(
                            "rtflight-{}: replica divergence: the two instances' {} of step {step} differ",
                            self.role,
                            input.name()
                        ),
                        4 => eprintln!(
                            "rtflight-{}: replica divergence: more follow (counted, not printed)",
                            self.role
                        ),
                        _ => {}
                    }
                }
                self.event(
                    FailsafeKind::ReplicaDivergence,
                    topic,
                    diverged,
                    step,
                    time_ns,
                );
            }
        }
    }

    /// The role.
    pub fn role(&self) -> Role {
        self.role
    }
}

/// When a stage's checkpoints are taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CheckpointSchedule {
    /// `[runtime] checkpoint_hz`.
    pub hz: u32,
    /// The physics rate [Hz] (lockstep takes checkpoints by step).
    pub physics_hz: u32,
    /// Lockstep: by step; real time: by wall time.
    pub lockstep: bool,
}

/// Flips the lowest bit of one byte of a postcard `encoding` of `S` — the middle one, or the
/// next after it (then from the start) whose flip still decodes — and returns the byte's
/// offset and the state it decodes to.
pub fn flip_a_bit<S: serde::de::DeserializeOwned>(encoding: &mut [u8]) -> Option<(usize, S)> {
    let len = encoding.len();
    for i in (len / 2..len).chain(0..len / 2) {
        encoding[i] ^= 1;
        if let Ok(changed) = postcard::from_bytes::<S>(encoding) {
            return Some((i, changed));
        }
        encoding[i] ^= 1;
    }
    None
}

/// Publishes a stage's state as a checkpoint at `checkpoint_hz` (faults.md §4). In lockstep
/// checkpoints are taken at the first step the stage runs in each checkpoint period, so a
/// restore is a function of the fault's step and the run stays deterministic.
pub struct CheckpointWriter {
    output: Output<Checkpoint>,
    buffer: Box<Checkpoint>,
    role: Role,
    params_hash: u64,
    period_steps: u64,
    period_ns: u64,
    lockstep: bool,
    last: Option<(u64, u64)>,
    hash: Option<u64>,
    /// Checkpoints that did not fit or encode.
    pub failures: u64,
}

impl CheckpointWriter {
    /// The writer of `ports`' role; `params_hash` binds its checkpoints to the configuration,
    /// mission and build.
    pub fn new(
        ports: &Ports,
        schedule: CheckpointSchedule,
        params_hash: u64,
    ) -> Result<Self, IpcError> {
        let hz = u64::from(schedule.hz.max(1));
        let role = ports.role();
        Ok(Self {
            output: ports.output_on(&msg::checkpoint_suffix(role), false)?,
            buffer: Box::new(Checkpoint {
                header: msg::Header::default(),
                params_hash: 0,
                role: role as u8,
                reserved: [0; 3],
                len: 0,
                state: [0; msg::MAX_CHECKPOINT_BYTES],
            }),
            role,
            params_hash,
            period_steps: (u64::from(schedule.physics_hz) / hz).max(1),
            period_ns: 1_000_000_000 / hz,
            lockstep: schedule.lockstep,
            last: None,
            hash: None,
            failures: 0,
        })
    }

    /// A silent fault (chaos): flips one bit of `stage`'s state through its encoding — the
    /// lowest bit of the byte in the middle of the encoding (where a stage's numeric state
    /// lies, past its leading parameters), walking on towards the end and then from the start,
    /// whose flip still decodes — and returns that byte's offset (`None`: no byte would
    /// do).
    pub fn corrupt<S: serde::Serialize + serde::de::DeserializeOwned>(
        &mut self,
        stage: &mut S,
    ) -> Option<usize> {
        let len = postcard::to_slice(stage, &mut self.buffer.state)
            .ok()?
            .len();
        let (byte, changed) = flip_a_bit::<S>(&mut self.buffer.state[..len])?;
        *stage = changed;
        Some(byte)
    }

    /// Publishes `stage`'s state after the step of `origin` (wall time `wall_ns`) if a
    /// checkpoint is due.
    pub fn maybe_write<S: serde::Serialize>(&mut self, stage: &S, origin: Origin, wall_ns: u64) {
        let due = match self.last {
            None => true,
            Some((step, _)) if self.lockstep => {
                origin.step / self.period_steps > step / self.period_steps
            }
            Some((_, wall)) => wall_ns.saturating_sub(wall) >= self.period_ns,
        };
        if !due {
            return;
        }
        self.last = Some((origin.step, wall_ns));
        // Computed once: it formats a string.
        let (role, params_hash) = (self.role, self.params_hash);
        let hash = *self
            .hash
            .get_or_insert_with(|| checkpoint_hash::<S>(role, params_hash));
        match postcard::to_slice(stage, &mut self.buffer.state) {
            Ok(used) => {
                self.buffer.len = used.len() as u32;
                self.buffer.params_hash = hash;
                if self.output.send(origin, &self.buffer).is_none() {
                    self.failures += 1;
                }
            }
            Err(_) => self.failures += 1,
        }
    }
}

#[cfg(test)]
mod corruption_tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap is its assertion"
    )]
    use super::flip_a_bit;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct State {
        armed: bool,
        count: u32,
        integrator: [f32; 3],
    }

    #[test]
    fn one_bit_of_the_state_is_flipped_and_it_still_decodes() {
        let state = State {
            armed: true,
            count: 7,
            integrator: [0.5, -0.25, 1.0],
        };
        let mut bytes = [0u8; 64];
        let encoding = postcard::to_slice(&state, &mut bytes).unwrap();
        let before = encoding.to_vec();
        let (byte, changed) = flip_a_bit::<State>(encoding).unwrap();
        assert_ne!(changed, state);
        // Exactly one bit differs, at the byte said: in the middle, among the floats.
        let differing: Vec<usize> = (0..before.len())
            .filter(|&i| before[i] != encoding[i])
            .collect();
        assert_eq!(differing, [byte]);
        assert_eq!((before[byte] ^ encoding[byte]).count_ones(), 1);
        assert!(byte >= before.len() / 2);
        let bits = |v: &[f32; 3]| v.map(f32::to_bits);
        assert_ne!(bits(&changed.integrator), bits(&state.integrator));
        assert_eq!((changed.armed, changed.count), (true, 7));
    }

    #[test]
    fn a_state_no_flip_would_decode_is_left_alone() {
        // A lone bool: flipping its lowest bit gives 0 (false) or 1 — still a bool; a
        // byte no flip can decode: the encoding of an empty unit is empty.
        let mut empty: [u8; 0] = [];
        assert!(flip_a_bit::<()>(&mut empty).is_none());
    }
}
