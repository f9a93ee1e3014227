//! The supervisor (faults.md): one slot per role. It notices a death the moment it happens
//! (each child's pidfd is in the poll set), reaps it, cleans up the dead node's iceoryx2
//! resources and restarts the role per its policy — same arguments, core and priority, with
//! the last checkpoint of its stage for a warm start. It finds hangs from each process's own
//! heartbeat, gives up on a role past its restart limit (the commander then takes the vehicle
//! failsafe), injects the faults of a chaos run, and measures every phase of every recovery.

use crate::children::{ChildProcess, Exit, SpawnOptions, wait_any};
use crate::error::SpawnError;
use crate::policy::{self, ExitCase, ExitDecision, GiveUp, MAX_SPARE_FAILURES, RestartWindow};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use rtflight_config::{RestartPolicy, Supervision};
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::ArmingCheck;
use rtflight_msg as msg;
use rtflight_msg::{
    Checkpoint, FailsafeKind, FaultSignal, Heartbeat, IpcError, ProcessStatus, RestoreEnvelope,
    SafetyRegisters, Supervised, SupervisorState, Wire,
};
use rtflight_runtime::clock::monotonic_ns;
use rtflight_runtime::{Input, InputPort};
use std::path::PathBuf;
use std::time::Duration;

/// How long a restarted process may take to report ready before the restart counts as
/// failed (it is killed and the policy decides again) [ns].
const RESTART_READY_TIMEOUT_NS: u64 = 10_000_000_000;
/// A consumer failsafe this long after a fault (simulated time in lockstep, wall in real time)
/// is not counted as that fault's [ns].
const FAILSAFE_WINDOW_NS: u64 = 2_000_000_000;
/// Supervisor state is republished at least this often [ns].
const STATE_PERIOD_NS: u64 = 100_000_000;

/// One recovery, measured (faults.md §6). Times are CLOCK_MONOTONIC [ns].
#[derive(Debug, Clone, PartialEq)]
pub struct FaultRecord {
    /// The role.
    pub role: Role,
    /// "kill", "stop", "segv" (injected), or how an unplanned end looked ("crash", "hang").
    pub signal: String,
    /// Injected by a chaos run (exempt from the restart limit).
    pub injected: bool,
    /// The lockstep step of the fault, if planned.
    pub step: Option<u64>,
    /// Simulated time of the fault [s].
    pub sim_time_s: f64,
    /// When the signal was sent (injected) or the death was noticed (unplanned).
    pub signal_ns: u64,
    /// When the supervisor noticed (pidfd readable, or the hang deadline passed).
    pub detected_ns: Option<u64>,
    /// When the process was reaped.
    pub reaped_ns: Option<u64>,
    /// When its node's resources were cleaned up (after the replacement's spawn when that
    /// starts at once: the cleanup then overlaps the replacement's start).
    pub cleaned_ns: Option<u64>,
    /// When the replacement was spawned.
    pub spawned_ns: Option<u64>,
    /// The replacement's start-up phases (see [`msg::StartupPhase`]).
    pub phases_ns: [u64; msg::STARTUP_PHASES],
    /// When the supervisor saw the replacement ready.
    pub ready_ns: Option<u64>,
    /// When the replacement published its first output.
    pub first_output_ns: Option<u64>,
    /// When the first consumer failsafe engaged after the fault (wall).
    pub failsafe_ns: Option<u64>,
    /// The same in simulated time from the fault [ns] (the event's stack clock).
    pub failsafe_sim_ns: Option<u64>,
    /// The first failsafe: which role, what.
    pub failsafe_what: Option<String>,
    /// The replacement got a checkpoint (warm restart).
    pub warm: bool,
    /// How the process ended.
    pub exit: String,
    /// Largest position deviation during the recovery [m] (filled in by `rtflight chaos`).
    pub max_deviation_m: Option<f64>,
    /// How much of it the recovery added: the largest deviation minus the deviation at the
    /// fault [m] (after many faults the run lags the fault-free one; this is the fault's own).
    pub deviation_added_m: Option<f64>,
    /// Largest tilt during the recovery [deg] (filled in by `rtflight chaos`).
    pub max_tilt_deg: Option<f64>,
    /// The longest interval without the role's output around the fault, and the outputs a
    /// consumer missed in it (filled in by the launcher's [`crate::output_gap`]).
    pub output_gap: Option<(crate::output_gap::Gap, u64)>,
    /// The longest interval of the same output in a fault-free window of the same length
    /// just before: the output's ordinary jitter, like for like.
    pub output_gap_baseline: Option<crate::output_gap::Gap>,
    /// The role's active standby flew on when the instance died (no restart was waited for).
    pub standby_took_over: bool,
    /// A silent fault: the first replica divergence a consumer reported after it — (step,
    /// topic, wall time).
    pub divergence: Option<(u64, String, u64)>,
}

impl FaultRecord {
    pub(crate) fn new(role: Role, signal: &str, injected: bool, signal_ns: u64) -> Self {
        Self {
            role,
            signal: signal.to_owned(),
            injected,
            step: None,
            sim_time_s: 0.0,
            signal_ns,
            detected_ns: None,
            reaped_ns: None,
            cleaned_ns: None,
            spawned_ns: None,
            phases_ns: [0; msg::STARTUP_PHASES],
            ready_ns: None,
            first_output_ns: None,
            failsafe_ns: None,
            failsafe_sim_ns: None,
            failsafe_what: None,
            warm: false,
            exit: String::new(),
            max_deviation_m: None,
            deviation_added_m: None,
            max_tilt_deg: None,
            output_gap: None,
            output_gap_baseline: None,
            standby_took_over: false,
            divergence: None,
        }
    }

    /// `true` if the fault did what it was meant to: the process ended, or (a silent fault)
    /// a replica divergence was reported after it.
    pub fn took_effect(&self) -> bool {
        !self.exit.is_empty() || self.divergence.is_some()
    }

    /// The output gap [ms].
    pub fn output_gap_ms(&self) -> Option<f64> {
        self.output_gap.map(|(g, _)| g.ms)
    }

    /// Signal → noticed [µs].
    pub fn detected_after_us(&self) -> Option<f64> {
        self.detected_ns
            .map(|t| t.saturating_sub(self.signal_ns) as f64 / 1e3)
    }

    /// Signal → first consumer failsafe [µs]: wall time in real time, simulated time in
    /// lockstep (`lockstep` says which).
    pub fn failsafe_after_us(&self, lockstep: bool) -> Option<f64> {
        if lockstep {
            self.failsafe_sim_ns.map(|t| t as f64 / 1e3)
        } else {
            self.failsafe_ns
                .map(|t| t.saturating_sub(self.signal_ns) as f64 / 1e3)
        }
    }

    /// Signal → the replacement's first output [ms].
    pub fn first_output_after_ms(&self) -> Option<f64> {
        self.first_output_ns
            .map(|t| t.saturating_sub(self.signal_ns) as f64 / 1e6)
    }

    /// The restart's phases as (name, duration [ms]) from the signal on.
    pub fn phases_ms(&self) -> Vec<(&'static str, f64)> {
        let mut out = Vec::new();
        let mut prev = self.signal_ns;
        let mut push = |name: &'static str, t: Option<u64>| {
            if let Some(t) = t.filter(|t| *t > 0) {
                out.push((name, t.saturating_sub(prev) as f64 / 1e6));
                prev = t.max(prev);
            }
        };
        push("detect", self.detected_ns);
        push("reap", self.reaped_ns);
        push("spawn", self.spawned_ns);
        for phase in msg::StartupPhase::ALL {
            push(phase.name(), Some(self.phases_ns[phase as usize]));
        }
        push("seen ready", self.ready_ns);
        push("first output", self.first_output_ns);
        out
    }

    /// The JSON object of the chaos report.
    pub fn to_json(&self, lockstep: bool) -> serde_json::Value {
        let phases: serde_json::Map<String, serde_json::Value> = self
            .phases_ms()
            .into_iter()
            .map(|(n, ms)| (n.to_owned(), ms.into()))
            .collect();
        serde_json::json!({
            "role": self.role.name(),
            "signal": self.signal,
            "injected": self.injected,
            "step": self.step,
            "sim_time_s": self.sim_time_s,
            "detected_after_us": self.detected_after_us(),
            "failsafe_after_us": self.failsafe_after_us(lockstep),
            "failsafe_clock": if lockstep { "simulated" } else { "wall" },
            "failsafe": self.failsafe_what,
            "first_output_after_ms": self.first_output_after_ms(),
            "output_gap_ms": self.output_gap_ms(),
            "output_gap_steps": self.output_gap.map(|(g, _)| g.steps),
            "output_gap_baseline_ms": self.output_gap_baseline.map(|g| g.ms),
            "missed_outputs": self.output_gap.map(|(_, missed)| missed),
            "max_deviation_m": self.max_deviation_m,
            "deviation_added_m": self.deviation_added_m,
            "max_tilt_deg": self.max_tilt_deg,
            "warm": self.warm,
            "standby_took_over": self.standby_took_over,
            "divergence": self.divergence.as_ref().map(|(step, topic, wall)| serde_json::json!({
                "step": step,
                "topic": topic,
                "after_us": wall.saturating_sub(self.signal_ns) as f64 / 1e3,
            })),
            "exit": self.exit,
            "phases_ms": phases,
            "cleanup_ms": match (self.reaped_ns, self.cleaned_ns) {
                (Some(r), Some(c)) => Some(c.saturating_sub(r) as f64 / 1e6),
                _ => None,
            },
        })
    }
}

/// A failsafe transition seen by the supervisor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventRecord {
    /// Who.
    pub role: Role,
    /// What.
    pub kind: FailsafeKind,
    /// The input, for stale inputs.
    pub topic: Option<rtflight_laws::schedule::Topic>,
    /// Engaged or recovered.
    pub engaged: bool,
    /// The stack clock at the transition [ns].
    pub time_ns: u64,
    /// Wall time [ns].
    pub wall_ns: u64,
}

impl EventRecord {
    /// "attitude: input stale (attitude_setpoint)".
    pub fn describe(&self) -> String {
        match self.topic {
            Some(t) => format!("{}: {} ({t})", self.role, self.kind.name()),
            None => format!("{}: {}", self.role, self.kind.name()),
        }
    }
}

/// Whether the silent process of `slot` is hung ([`policy::hang_verdict`] on its `/proc`
/// figures): why, or `None` (not, or not yet decided).
fn hang_verdict(slot: &mut Slot, now: u64) -> Option<&'static str> {
    let (state, on_cpu_ns) = proc_sched(slot.child.pid)?;
    let (verdict, silence) = policy::hang_verdict(
        state,
        on_cpu_ns,
        now,
        slot.silent_since,
        slot.hang_timeout_ns,
    );
    slot.silent_since = silence;
    verdict.why()
}

/// The scheduler state letter and on-CPU time [ns] of `pid`, from `/proc`.
fn proc_sched(pid: i32) -> Option<(char, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let state = stat.rsplit_once(')')?.1.trim_start().chars().next()?;
    let schedstat = std::fs::read_to_string(format!("/proc/{pid}/schedstat")).ok()?;
    let on_cpu = schedstat.split_whitespace().next()?.parse().ok()?;
    Some((state, on_cpu))
}

/// Removes dead nodes' iceoryx2 resources on a thread of its own (with its own node), so the
/// supervision loop stays responsive: a sweep takes tens of milliseconds on this VM. Each
/// request is answered with the time the sweep that covered it ended.
struct Cleaner {
    requests: Option<std::sync::mpsc::Sender<usize>>,
    done: std::sync::mpsc::Receiver<(usize, u64)>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Cleaner {
    fn new(vehicle: &str) -> Result<Self, IpcError> {
        let (requests, incoming) = std::sync::mpsc::channel::<usize>();
        let (report, done) = std::sync::mpsc::channel();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let vehicle = vehicle.to_owned();
        let thread = std::thread::Builder::new()
            .name("cleanup".into())
            .spawn(move || {
                let node = match msg::create_node(&vehicle, "rtflight-cleanup") {
                    Ok(node) => {
                        let _ = ready_tx.send(Ok(()));
                        node
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                while let Ok(first) = incoming.recv() {
                    // One sweep serves every request queued meanwhile.
                    let mut covered = vec![first];
                    covered.extend(incoming.try_iter());
                    node.try_cleanup_dead_nodes();
                    let at = monotonic_ns();
                    for c in covered {
                        let _ = report.send((c, at));
                    }
                }
            })
            .map_err(|e| IpcError {
                service: "rtflight-cleanup".to_owned(),
                reason: format!("cannot start the cleanup thread: {e}"),
            })?;
        ready_rx.recv().map_err(|_| IpcError {
            service: "rtflight-cleanup".to_owned(),
            reason: "the cleanup thread ended".to_owned(),
        })??;
        Ok(Self {
            requests: Some(requests),
            done,
            thread: Some(thread),
        })
    }

    /// Asks for a sweep on behalf of fault `tag` (`usize::MAX`: none).
    fn request(&self, tag: usize) {
        if let Some(r) = &self.requests {
            let _ = r.send(tag);
        }
    }

    /// Sweeps done since the last call: (tag, when).
    fn finished(&self) -> Vec<(usize, u64)> {
        self.done.try_iter().collect()
    }

    /// Waits for every request to be served, then stops the thread.
    fn finish(&mut self) {
        self.requests.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Cleaner {
    fn drop(&mut self) {
        self.finish();
    }
}

/// One role under supervision.
pub struct Slot {
    /// The role.
    pub role: Role,
    path: PathBuf,
    args: Vec<String>,
    /// Its policy.
    pub policy: Supervision,
    hang_timeout_ns: u64,
    /// The current (or last) instance.
    pub child: ChildProcess,
    /// Instances that ended, in order.
    pub ended: Vec<ChildProcess>,
    /// The spare standing by (real time), its ports open, waiting to be activated.
    pub spare: Option<ChildProcess>,
    spare_failures: u32,
    /// What the supervisor makes of it.
    pub state: Supervised,
    /// Restarts so far.
    pub restarts: u32,
    recent: RestartWindow,
    respawn_at: Option<u64>,
    cleanup_after_respawn: bool,
    await_respawn_request: bool,
    respawn_requested: bool,
    ready_generation: u64,
    last_beat_ns: Option<u64>,
    hung: bool,
    /// Since when (wall) and with how much CPU time the process has been silent.
    silent_since: Option<(u64, u64)>,
    fault: Option<usize>,
    checkpoint: Option<Box<Checkpoint>>,
    /// The role's failing arming check, from its latest heartbeat (kept across a restart
    /// until the new instance reports).
    pub arming_check: ArmingCheck,
    /// The active standby (`standby = "active"`): a second instance running every step.
    pub standby: Option<ChildProcess>,
    /// What the supervisor makes of the standby (`Down`: none at the moment).
    pub standby_state: Supervised,
    standby_beat_ns: Option<u64>,
    standby_hung: bool,
    /// Real time: when to start the next standby.
    standby_spawn_at: Option<u64>,
    /// Lockstep: the next standby waits for the plant's request (it joins at a step boundary).
    await_standby_request: bool,
    /// Silent faults injected so far (wrapping).
    faults_injected: u8,
    /// Lockstep: the first step the standby runs.
    standby_join_step: u64,
    /// The current instance's latest status.
    child_status: Option<ProcessStatus>,
}

impl Slot {
    fn has_active_standby(&self) -> bool {
        self.policy.standby == rtflight_config::Standby::Active
    }

    fn standby_pid(&self) -> Option<u32> {
        self.standby
            .as_ref()
            .filter(|c| c.exit.is_none())
            .map(|c| c.pid as u32)
    }
}

/// Why the run must end because of supervision.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// A role is gone for good; `stop_now` when the policy says so (restart = never): stop
    /// everything at once, as without supervision.
    GaveUp {
        /// The role.
        role: Role,
        /// Why.
        reason: String,
        /// Stop at once instead of letting the vehicle failsafe run.
        stop_now: bool,
    },
}

/// What the supervisor needs to know of the run.
#[derive(Debug, Clone)]
pub struct SupervisorOptions {
    /// Lockstep (planned faults are respawned when the plant asks).
    pub lockstep: bool,
    /// Restart policy override for every role but the plant.
    pub restart: Option<RestartPolicy>,
    /// Physics step [ns], for simulated times.
    pub step_ns: u64,
}

/// The supervisor.
pub struct Supervisor {
    /// Slots, in spawn order.
    pub slots: Vec<Slot>,
    node: Node<rtflight_msg::Ipc>,
    cleaner: Cleaner,
    options: SupervisorOptions,
    generation: u64,
    disarm: bool,
    logger_pid: u32,
    state_out: msg::Pub<SupervisorState>,
    last_state_ns: u64,
    state_dirty: bool,
    /// Republish now without a new generation (an arming check changed: nothing to
    /// reconnect).
    state_changed: bool,
    heartbeats: Vec<Input<Heartbeat>>,
    statuses: Vec<Input<ProcessStatus>>,
    checkpoints: Vec<Option<Input<Checkpoint>>>,
    events: Vec<msg::Sub<msg::FailsafeEvent>>,
    health: Input<msg::StackHealthMsg>,
    vehicle: Input<msg::VehicleStatus>,
    wakes: Vec<Notifier<rtflight_msg::Ipc>>,
    executed_kills: Vec<(u64, Role)>,
    /// Every recovery, in order.
    pub faults: Vec<FaultRecord>,
    /// Every failsafe transition seen.
    pub events_seen: Vec<EventRecord>,
    /// Why the run must end, once decided.
    pub verdict: Option<Verdict>,
    /// Failsafe events that did not decode (dropped).
    pub rejected_events: u64,
    last_poll_ns: u64,
    ready_buf: Vec<usize>,
}

impl Supervisor {
    /// Opens the supervisor's ports on `node` for `vehicle`.
    pub fn new(
        node: &Node<rtflight_msg::Ipc>,
        vehicle: &str,
        options: SupervisorOptions,
    ) -> Result<Self, IpcError> {
        fn sub<T: Wire>(
            node: &Node<rtflight_msg::Ipc>,
            vehicle: &str,
            suffix: &str,
        ) -> Result<Input<T>, IpcError> {
            rtflight_runtime::ports::subscribe_standalone(node, vehicle, suffix)
        }
        let mut heartbeats = Vec::new();
        let mut statuses = Vec::new();
        let mut checkpoints = Vec::new();
        let mut events = Vec::new();
        let mut wakes = Vec::new();
        for role in Role::ALL {
            heartbeats.push(sub(node, vehicle, &msg::heartbeat_suffix(role))?);
            statuses.push(sub(node, vehicle, &msg::status_suffix(role))?);
            checkpoints.push(if role.keeps_state() {
                Some(sub(node, vehicle, &msg::checkpoint_suffix(role))?)
            } else {
                None
            });
            let events_sub =
                msg::subscriber::<msg::FailsafeEvent>(node, vehicle, &msg::events_suffix(role))?;
            let _ = events_sub.receive();
            events.push(events_sub);
            wakes.push(msg::wake_notifier(node, vehicle, role)?);
        }
        Ok(Self {
            slots: Vec::new(),
            node: msg::create_node(vehicle, "rtflight-supervisor")?,
            cleaner: Cleaner::new(vehicle)?,
            options,
            generation: 1,
            disarm: false,
            logger_pid: 0,
            state_out: msg::publisher(node, vehicle, SupervisorState::NAME)?,
            last_state_ns: 0,
            state_dirty: true,
            state_changed: false,
            heartbeats,
            statuses,
            checkpoints,
            events,
            health: sub(node, vehicle, msg::StackHealthMsg::NAME)?,
            vehicle: sub(node, vehicle, msg::VehicleStatus::NAME)?,
            wakes,
            executed_kills: Vec::new(),
            faults: Vec::new(),
            events_seen: Vec::new(),
            verdict: None,
            rejected_events: 0,
            last_poll_ns: monotonic_ns(),
            ready_buf: Vec::new(),
        })
    }

    fn spawn_options(&self, restore: Option<Vec<u8>>) -> SpawnOptions {
        SpawnOptions {
            supervisor_pid: std::process::id(),
            parent_death_signal: if self.options.lockstep {
                libc::SIGTERM
            } else {
                rtflight_runtime::signals::ORPHAN_SIGNAL
            },
            restore,
            spare: false,
        }
    }

    /// Starts `role` for the first time.
    pub fn spawn(
        &mut self,
        role: Role,
        path: PathBuf,
        args: Vec<String>,
        policy: Supervision,
        hang_timeout_ns: u64,
    ) -> Result<(), SpawnError> {
        let policy = policy::effective_policy(role, policy, self.options.restart);
        let child = ChildProcess::spawn(role, &path, &args, &self.spawn_options(None))?;
        self.slots.push(Slot {
            role,
            path,
            args,
            policy,
            hang_timeout_ns,
            child,
            ended: Vec::new(),
            spare: None,
            spare_failures: 0,
            state: Supervised::Starting,
            restarts: 0,
            recent: RestartWindow::default(),
            respawn_at: None,
            cleanup_after_respawn: false,
            await_respawn_request: false,
            respawn_requested: false,
            ready_generation: 0,
            last_beat_ns: None,
            hung: false,
            silent_since: None,
            fault: None,
            checkpoint: None,
            arming_check: ArmingCheck::Pass,
            standby: None,
            standby_state: Supervised::Down,
            standby_beat_ns: None,
            standby_hung: false,
            standby_spawn_at: None,
            await_standby_request: false,
            faults_injected: 0,
            standby_join_step: 0,
            child_status: None,
        });
        let i = self.slots.len() - 1;
        if self.slots[i].has_active_standby() {
            let options = self.spawn_options(None);
            let slot = &mut self.slots[i];
            slot.standby = Some(ChildProcess::spawn(role, &slot.path, &slot.args, &options)?);
            slot.standby_state = Supervised::Starting;
        }
        self.state_dirty = true;
        Ok(())
    }

    /// The slot of `role`.
    pub fn slot(&self, role: Role) -> Option<&Slot> {
        self.slots.iter().find(|s| s.role == role)
    }

    /// `true` once every role has reported ready at least once.
    pub fn all_ready(&self) -> bool {
        self.slots
            .iter()
            .all(|s| s.state != Supervised::Starting && s.standby_state != Supervised::Starting)
    }

    /// Roles not ready yet (a standby that is not: "<role> standby").
    pub fn not_ready(&self) -> Vec<String> {
        let mut out = Vec::new();
        for s in &self.slots {
            if s.state == Supervised::Starting {
                out.push(s.role.name().to_owned());
            }
            if s.standby_state == Supervised::Starting {
                out.push(format!("{} standby", s.role.name()));
            }
        }
        out
    }

    /// Restarts per role.
    pub fn restarts(&self) -> Vec<(Role, u32)> {
        self.slots.iter().map(|s| (s.role, s.restarts)).collect()
    }

    /// The latest vehicle status the supervisor saw.
    pub fn vehicle_status(&self) -> Option<rtflight_laws::stages::VehicleStatus> {
        self.vehicle.latest_received().map(|v| v.value)
    }

    /// The latest status of `role`'s current instance.
    pub fn status(&self, role: Role) -> Option<ProcessStatus> {
        self.slot(role).and_then(|s| s.child_status).or_else(|| {
            self.statuses[role as usize]
                .latest_received()
                .map(|s| s.value)
        })
    }

    /// Simulated time now, from the plant's status [s].
    pub fn sim_time_s(&self) -> f64 {
        self.statuses[Role::Plant as usize]
            .latest_received()
            .map_or(0.0, |s| {
                let late = if self.options.lockstep {
                    0
                } else {
                    monotonic_ns().saturating_sub(s.header.publish_wall_ns)
                };
                (s.value.sim_time_ns + late) as f64 * 1e-9
            })
    }

    /// Waits up to `timeout` for a child to end, then does every supervision duty once.
    pub fn poll(&mut self, timeout: Duration) {
        #[derive(Clone, Copy)]
        enum Which {
            Current,
            Spare,
            Standby,
        }
        let mut fds: Vec<(usize, Which, i32)> = Vec::with_capacity(3 * self.slots.len());
        for (i, s) in self.slots.iter().enumerate() {
            if let Some(fd) = s.child.pidfd() {
                fds.push((i, Which::Current, fd));
            }
            if let Some(fd) = s.spare.as_ref().and_then(ChildProcess::pidfd) {
                fds.push((i, Which::Spare, fd));
            }
            if let Some(fd) = s.standby.as_ref().and_then(ChildProcess::pidfd) {
                fds.push((i, Which::Standby, fd));
            }
        }
        let raw: Vec<i32> = fds.iter().map(|(_, _, fd)| *fd).collect();
        let mut ready = std::mem::take(&mut self.ready_buf);
        wait_any(&raw, timeout, &mut ready);
        let now = monotonic_ns();
        // The standby's death first: a current instance that died at the same moment must
        // not hand over to it.
        for r in &ready {
            if let (i, Which::Standby, _) = fds[*r] {
                self.on_standby_exit(i, now);
            }
        }
        for r in &ready {
            match fds[*r] {
                (i, Which::Current, _) => self.on_exit(i, now),
                (i, Which::Spare, _) => self.on_spare_exit(i),
                (_, Which::Standby, _) => {}
            }
        }
        self.ready_buf = ready;
        // A child without a pidfd (old kernel) is still reaped here.
        for i in 0..self.slots.len() {
            if self.slots[i].child.exit.is_none() && self.slots[i].child.pidfd().is_none() {
                self.on_exit(i, now);
            }
        }
        for (tag, at) in self.cleaner.finished() {
            if let Some(f) = self.faults.get_mut(tag) {
                f.cleaned_ns = Some(at);
            }
        }
        self.drain_checkpoints();
        self.drain_statuses(now);
        self.keep_spares();
        self.standbys_due(now);
        self.drain_heartbeats(now);
        self.drain_events();
        self.plant_requests();
        self.respawn_due(now);
        self.publish_state(now);
        self.last_poll_ns = now;
    }

    /// Real time: every restartable role that is up keeps a spare started.
    fn keep_spares(&mut self) {
        if self.options.lockstep {
            return;
        }
        let options = SpawnOptions {
            spare: true,
            ..self.spawn_options(None)
        };
        for slot in &mut self.slots {
            let wanted = policy::wants_spare(&policy::SpareCase {
                role: slot.role,
                policy: slot.policy,
                state: slot.state,
                has_spare: slot.spare.is_some(),
                spare_failures: slot.spare_failures,
                lockstep: false,
            });
            if !wanted {
                continue;
            }
            match ChildProcess::spawn(slot.role, &slot.path, &slot.args, &options) {
                Ok(spare) => slot.spare = Some(spare),
                Err(e) => {
                    slot.spare_failures = MAX_SPARE_FAILURES;
                    eprintln!("rtflight: no spare for rtflight-{}: {e}", slot.role);
                }
            }
        }
    }

    fn on_spare_exit(&mut self, i: usize) {
        let slot = &mut self.slots[i];
        let Some(mut spare) = slot.spare.take() else {
            return;
        };
        if let Some(exit) = spare.poll() {
            slot.spare_failures += 1;
            eprintln!(
                "rtflight: the spare of rtflight-{} (pid {}) {} before it was needed{}",
                slot.role,
                spare.pid,
                exit.describe(),
                if slot.spare_failures >= MAX_SPARE_FAILURES {
                    "; no more spares for it"
                } else {
                    ""
                }
            );
        }
        slot.ended.push(spare);
        self.cleaner.request(usize::MAX);
    }

    /// Keeps each role's newest checkpoint from a live instance (its current one, or its
    /// active standby: both run the same steps).
    fn drain_checkpoints(&mut self) {
        for slot in &mut self.slots {
            let Some(input) = &self.checkpoints[slot.role as usize] else {
                continue;
            };
            let (current, standby) = (slot.child.pid as u32, slot.standby_pid());
            input.drain_each(|c| {
                let pid = c.header.publisher_pid;
                let newer = slot
                    .checkpoint
                    .as_ref()
                    .is_none_or(|k| c.header.step >= k.header.step);
                if (pid == current || Some(pid) == standby) && newer {
                    slot.checkpoint = Some(Box::new(c.value));
                }
            });
        }
    }

    fn drain_statuses(&mut self, now: u64) {
        self.vehicle.drain();
        let mut ready: Vec<(usize, bool, [u64; msg::STARTUP_PHASES])> = Vec::new();
        for (i, slot) in self.slots.iter_mut().enumerate() {
            let (current, standby) = (slot.child.pid as u32, slot.standby_pid());
            self.statuses[slot.role as usize].drain_each(|status| {
                let pid = status.header.publisher_pid;
                if pid == current {
                    slot.child_status = Some(status.value);
                    if slot.state == Supervised::Starting && slot.child.exit.is_none() {
                        ready.push((i, false, status.value.phases_ns));
                    }
                } else if Some(pid) == standby && slot.standby_state == Supervised::Starting {
                    ready.push((i, true, status.value.phases_ns));
                }
            });
        }
        for (i, standby, phases) in ready {
            let slot = &mut self.slots[i];
            if standby {
                if slot.standby_state != Supervised::Starting {
                    continue;
                }
                slot.standby_state = Supervised::Up;
                slot.standby_beat_ns = Some(now + slot.hang_timeout_ns);
            } else {
                if slot.state != Supervised::Starting {
                    continue;
                }
                slot.state = Supervised::Up;
                // The first heartbeat follows the ready status at once; one hang timeout of
                // grace.
                slot.last_beat_ns = Some(now + slot.hang_timeout_ns);
                if let Some(f) = slot.fault.and_then(|f| self.faults.get_mut(f)) {
                    f.ready_ns = Some(now);
                    f.phases_ns = phases;
                }
            }
            self.generation += 1;
            slot.ready_generation = self.generation;
            self.state_dirty = true;
            // Every live process connects the newcomer's subscriptions now (its heartbeat
            // then carries the new generation).
            self.publish_state(now);
            for w in &self.wakes {
                let _ = w.notify();
            }
        }
    }

    fn drain_heartbeats(&mut self, now: u64) {
        // If the supervisor itself did not run for a hang timeout, nobody's silence can be
        // judged this time (a stalled VM stalls everyone).
        let own_gap = now.saturating_sub(self.last_poll_ns);
        let sim_now = self.sim_time_s();
        for i in 0..self.slots.len() {
            let role = self.slots[i].role;
            let beat = &self.heartbeats[role as usize];
            let slot = &mut self.slots[i];
            // Each instance's newest beat: the current one's, and an active standby's.
            let (current, standby) = (slot.child.pid as u32, slot.standby_pid());
            let mut newest: Option<rtflight_runtime::Received<Heartbeat>> = None;
            beat.drain_each(|b| {
                if b.header.publisher_pid == current {
                    newest = Some(*b);
                } else if Some(b.header.publisher_pid) == standby {
                    slot.standby_beat_ns = Some(
                        b.header
                            .publish_wall_ns
                            .max(slot.standby_beat_ns.unwrap_or(0)),
                    );
                }
            });
            if own_gap <= slot.hang_timeout_ns
                && slot.standby_state == Supervised::Up
                && !slot.standby_hung
                && slot
                    .standby_beat_ns
                    .is_some_and(|t| now.saturating_sub(t) > slot.hang_timeout_ns)
                && let Some(standby) = slot.standby.as_ref()
            {
                slot.standby_hung = true;
                eprintln!(
                    "rtflight: the active standby of rtflight-{role} (pid {}) sent no heartbeat for {} ms: hung; killing it",
                    standby.pid,
                    slot.hang_timeout_ns / 1_000_000
                );
                standby.signal(libc::SIGKILL);
            }
            if let Some(b) = newest {
                slot.last_beat_ns =
                    Some(b.header.publish_wall_ns.max(slot.last_beat_ns.unwrap_or(0)));
                // A received heartbeat was checked: its arming check names a value.
                let check = b.value.arming_check().unwrap_or(ArmingCheck::Pass);
                if check != slot.arming_check {
                    eprintln!(
                        "rtflight: rtflight-{role} arming check: {}{}",
                        check.name(),
                        if check == ArmingCheck::Pass {
                            String::new()
                        } else {
                            format!(" ({})", check.reason())
                        }
                    );
                    slot.arming_check = check;
                    self.state_changed = true;
                }
                if b.value.first_output_wall_ns > 0
                    && let Some(f) = slot.fault.and_then(|f| self.faults.get_mut(f))
                    && f.first_output_ns.is_none()
                    && f.spawned_ns.is_some()
                {
                    f.first_output_ns = Some(b.value.first_output_wall_ns);
                }
            }
            if own_gap > slot.hang_timeout_ns {
                slot.last_beat_ns = slot
                    .last_beat_ns
                    .map(|t| t.max(now - slot.hang_timeout_ns / 2));
                continue;
            }
            let silent = slot
                .last_beat_ns
                .is_some_and(|t| now.saturating_sub(t) > slot.hang_timeout_ns);
            if !silent {
                slot.silent_since = None;
            }
            let verdict = if matches!(slot.state, Supervised::Up | Supervised::Faulted)
                && slot.child.exit.is_none()
                && silent
                && !slot.hung
            {
                hang_verdict(slot, now)
            } else {
                None
            };
            if let Some(why) = verdict {
                slot.hung = true;
                eprintln!(
                    "rtflight: rtflight-{} (pid {}) sent no heartbeat for {} ms and {why}: hung; killing it",
                    role,
                    slot.child.pid,
                    now.saturating_sub(slot.last_beat_ns.unwrap_or(now)) / 1_000_000
                );
                match slot.fault.and_then(|f| self.faults.get_mut(f)) {
                    Some(f) if f.detected_ns.is_none() => f.detected_ns = Some(now),
                    _ => {
                        let mut f = FaultRecord::new(role, "hang", false, now);
                        f.detected_ns = Some(now);
                        f.sim_time_s = sim_now;
                        self.faults.push(f);
                        slot.fault = Some(self.faults.len() - 1);
                    }
                }
                slot.child.signal(libc::SIGKILL);
            }
            // A restart that never gets ready is a failed restart.
            if slot.state == Supervised::Starting
                && slot.restarts > 0
                && slot.child.exit.is_none()
                && now.saturating_sub(slot.child.spawned_ns) > RESTART_READY_TIMEOUT_NS
                && !slot.hung
            {
                slot.hung = true;
                eprintln!(
                    "rtflight: rtflight-{role} (pid {}) not ready {} s after its restart; killing it",
                    slot.child.pid,
                    RESTART_READY_TIMEOUT_NS / 1_000_000_000
                );
                slot.child.signal(libc::SIGKILL);
            }
        }
    }

    fn drain_events(&mut self) {
        for (role, sub) in Role::ALL.into_iter().zip(&self.events) {
            while let Ok(Some(sample)) = sub.receive() {
                let payload: &msg::FailsafeEvent = &sample;
                let (Ok(e), Ok(kind), Ok(topic)) = (
                    payload.decode(),
                    payload.failsafe_kind(),
                    payload.stale_topic(),
                ) else {
                    self.rejected_events += 1;
                    continue;
                };
                let record = EventRecord {
                    role,
                    kind,
                    topic,
                    engaged: e.engaged,
                    time_ns: e.time_ns,
                    wall_ns: e.header.publish_wall_ns,
                };
                // A replica divergence shows the latest silent fault not yet seen.
                if record.engaged
                    && kind == FailsafeKind::ReplicaDivergence
                    && let Some(f) = self
                        .faults
                        .iter_mut()
                        .rev()
                        .find(|f| f.signal == FaultSignal::Corrupt.name())
                    && f.divergence.is_none()
                {
                    f.divergence = Some((
                        e.header.step,
                        topic.map_or_else(|| "?".to_owned(), |t| t.name().to_owned()),
                        record.wall_ns,
                    ));
                }
                // The first consumer failsafe after the latest fault is that fault's (the
                // faulted role's own transitions are not a consumer's).
                if record.engaged
                    && let Some(f) = self.faults.last_mut()
                    && f.failsafe_ns.is_none()
                    && f.role != role
                {
                    let fault_time_ns = (f.sim_time_s * 1e9).round() as u64;
                    // Within the recovery: a failsafe seconds later belongs to something else.
                    let within = |t: u64, from: u64| t >= from && t - from <= FAILSAFE_WINDOW_NS;
                    let after = if self.options.lockstep {
                        within(record.time_ns, fault_time_ns)
                    } else {
                        within(record.wall_ns, f.signal_ns)
                    };
                    if after {
                        f.failsafe_ns = Some(record.wall_ns);
                        f.failsafe_sim_ns = Some(record.time_ns.saturating_sub(fault_time_ns));
                        f.failsafe_what = Some(record.describe());
                    }
                }
                self.events_seen.push(record);
            }
        }
    }

    /// Lockstep: the plant's kill and respawn requests.
    fn plant_requests(&mut self) {
        if !self.options.lockstep || self.health.drain().is_none() {
            return;
        }
        let Some(h) = self.health.latest_received() else {
            return;
        };
        let step = h.header.step;
        for role in Role::CAUSAL_ORDER {
            if let Some(signal) = h.value.kill_requests[role as usize]
                && !self.executed_kills.contains(&(step, role))
            {
                self.executed_kills.push((step, role));
                self.inject(role, signal, Some(step));
            }
            if h.value.respawn_requests[role as usize]
                && let Some(i) = self.slots.iter().position(|s| s.role == role)
                && self.slots[i].await_standby_request
            {
                self.slots[i].standby_join_step = step;
                self.start_standby(i);
                continue;
            }
            if h.value.respawn_requests[role as usize]
                && let Some(slot) = self.slots.iter_mut().find(|s| s.role == role)
                && slot.await_respawn_request
            {
                slot.await_respawn_request = false;
                slot.respawn_requested = true;
                if slot.state == Supervised::Down {
                    slot.respawn_at = Some(0);
                }
            }
        }
    }

    /// Injects a fault into `role` now (`step`: the lockstep step it is planned at).
    pub fn inject(&mut self, role: Role, signal: FaultSignal, step: Option<u64>) {
        self.drain_checkpoints();
        let sim_time_s = match step {
            Some(k) => k as f64 * self.options.step_ns as f64 * 1e-9,
            None => self.sim_time_s(),
        };
        let Some(i) = self.slots.iter().position(|s| s.role == role) else {
            return;
        };
        let slot = &mut self.slots[i];
        if slot.child.exit.is_some() || slot.state != Supervised::Up {
            return;
        }
        let mut f = FaultRecord::new(role, signal.name(), true, monotonic_ns());
        f.step = step;
        f.sim_time_s = sim_time_s;
        self.faults.push(f);
        if !signal.ends_process() {
            // A silent fault: the process flies on; only a divergence shows it.
            slot.faults_injected = slot.faults_injected.wrapping_add(1);
            slot.child.signal(signal.number());
            self.state_dirty = true;
            self.publish_state(monotonic_ns());
            return;
        }
        slot.fault = Some(self.faults.len() - 1);
        if slot.standby_state == Supervised::Up && slot.standby_pid().is_some() {
            // Its standby flies on: the role stays up, the exit hands over.
            slot.child.signal(signal.number());
            return;
        }
        slot.await_respawn_request = self.options.lockstep;
        slot.respawn_requested = false;
        slot.state = Supervised::Faulted;
        slot.child.signal(signal.number());
        self.state_dirty = true;
        self.publish_state(monotonic_ns());
    }

    /// An instance of slot `i` ended: reap it, record the fault, decide per the exit table
    /// ([`policy::EXIT_TABLE`]) and act.
    fn on_exit(&mut self, i: usize, now: u64) {
        let Some(exit) = self.slots[i].child.poll() else {
            return;
        };
        let (role, pid) = (self.slots[i].role, self.slots[i].child.pid);
        let hung = std::mem::take(&mut self.slots[i].hung);
        let how = if hung {
            format!("was hung and killed ({})", exit.describe())
        } else {
            exit.describe()
        };
        let fault_index = self.fault_of_exit(i, hung, now);
        if self.slots[i].standby_state == Supervised::Up && self.slots[i].standby_pid().is_some() {
            self.standby_takes_over(i, fault_index, how, now);
            return;
        }
        let injected = self.faults[fault_index].injected;
        self.faults[fault_index].exit = how.clone();
        let slot = &mut self.slots[i];
        let window = slot.policy.restart_window_ms;
        let case = ExitCase {
            restartable: role.restartable(),
            policy: slot.policy.restart,
            failed: hung || !exit.clean(),
            injected,
            limit_reached: slot.recent.count(now, window) >= slot.policy.max_restarts,
            awaits_plant: slot.await_respawn_request && !slot.respawn_requested,
        };
        let decision = policy::on_exit(&case);
        // The dead node's shared memory and port slots must go. When a replacement starts at
        // once they go right after its spawn, while it starts on the other core (a publisher
        // slot is free for it meanwhile); otherwise now.
        let at_once = decision == ExitDecision::Restart && slot.policy.restart_backoff_ms == 0;
        slot.cleanup_after_respawn = at_once;
        if !at_once {
            self.cleaner.request(fault_index);
        }
        let prev = std::mem::replace(&mut self.slots[i].state, Supervised::Down);
        self.state_dirty = true;
        if prev != Supervised::Faulted && !injected {
            eprintln!("rtflight: rtflight-{role} (pid {pid}) {how}");
        }
        match decision {
            ExitDecision::GiveUp { why, stop_now } => {
                let slot = &mut self.slots[i];
                slot.state = Supervised::GivenUp;
                let reason = match why {
                    GiveUp::LimitUsedUp => format!(
                        "rtflight-{role} (pid {pid}) {how}, its restart limit ({} in {} s) is used up",
                        slot.policy.max_restarts,
                        f64::from(window) / 1000.0
                    ),
                    GiveUp::NotRestartable | GiveUp::PolicyNever | GiveUp::EndedCleanly => {
                        format!("rtflight-{role} (pid {pid}) {how}")
                    }
                };
                self.give_up(i, reason, stop_now);
            }
            ExitDecision::AwaitPlant => {
                if !injected {
                    self.slots[i].recent.push(now);
                }
            }
            ExitDecision::Restart => {
                let slot = &mut self.slots[i];
                if !injected {
                    slot.recent.push(now);
                }
                let n = slot.recent.count(now, window);
                slot.respawn_at = Some(now + policy::backoff_ns(slot.policy.restart_backoff_ms, n));
            }
        }
    }

    /// The current instance of slot `i` died beside a live active standby: the standby,
    /// which ran every step too, becomes the current instance — its outputs never stopped —
    /// and a new standby is started (real time: now, warm from the latest checkpoint;
    /// lockstep: when the plant asks, at a step boundary where it joins exactly).
    fn standby_takes_over(&mut self, i: usize, fault_index: usize, how: String, now: u64) {
        let injected = self.faults[fault_index].injected;
        let slot = &mut self.slots[i];
        let Some(survivor) = slot.standby.take() else {
            return;
        };
        let dead = std::mem::replace(&mut slot.child, survivor);
        let role = slot.role;
        if !injected {
            eprintln!(
                "rtflight: rtflight-{role} (pid {}) {how}; its active standby (pid {}) flies on",
                dead.pid, slot.child.pid
            );
            slot.recent.push(now);
        }
        slot.ended.push(dead);
        slot.restarts += 1;
        slot.standby_state = Supervised::Down;
        slot.last_beat_ns = slot.standby_beat_ns.take().or(Some(now));
        slot.silent_since = None;
        slot.child_status = None;
        slot.state = Supervised::Up;
        slot.fault = None;
        let f = &mut self.faults[fault_index];
        f.exit = how;
        f.standby_took_over = true;
        f.spawned_ns = Some(now);
        f.ready_ns = Some(now);
        f.first_output_ns = Some(now);
        self.cleaner.request(fault_index);
        self.plan_standby(i, now);
        self.state_dirty = true;
        self.publish_state(now);
    }

    /// Plans slot `i`'s next active standby: real time at once, lockstep on the plant's
    /// request; none once the role's restart limit is used up (the role flies on alone).
    fn plan_standby(&mut self, i: usize, now: u64) {
        let slot = &mut self.slots[i];
        let window = slot.policy.restart_window_ms;
        if slot.recent.count(now, window) >= slot.policy.max_restarts {
            eprintln!(
                "rtflight: rtflight-{}: its restart limit ({} in {} s) is used up: no new standby; it flies on alone",
                slot.role,
                slot.policy.max_restarts,
                f64::from(window) / 1000.0
            );
            slot.standby_state = Supervised::GivenUp;
            return;
        }
        if self.options.lockstep {
            slot.await_standby_request = true;
        } else {
            slot.standby_spawn_at = Some(now);
        }
    }

    /// The active standby of slot `i` ended (crashed, or was found hung): recorded as a
    /// fault of the role, which flies on; a new standby is planned.
    fn on_standby_exit(&mut self, i: usize, now: u64) {
        let slot = &mut self.slots[i];
        let Some(mut standby) = slot.standby.take() else {
            return;
        };
        let Some(exit) = standby.poll() else {
            slot.standby = Some(standby);
            return;
        };
        let hung = std::mem::take(&mut slot.standby_hung);
        let how = if hung {
            format!("was hung and killed ({})", exit.describe())
        } else {
            exit.describe()
        };
        eprintln!(
            "rtflight: the active standby of rtflight-{} (pid {}) {how}",
            slot.role, standby.pid
        );
        let role = slot.role;
        slot.ended.push(standby);
        slot.standby_state = Supervised::Down;
        slot.standby_beat_ns = None;
        slot.recent.push(now);
        let mut f = FaultRecord::new(role, if hung { "hang" } else { "crash" }, false, now);
        f.detected_ns = Some(now);
        f.reaped_ns = Some(now);
        f.exit = format!("standby {how}");
        f.standby_took_over = true;
        f.sim_time_s = self.sim_time_s();
        self.faults.push(f);
        self.cleaner.request(self.faults.len() - 1);
        self.plan_standby(i, now);
        self.state_dirty = true;
    }

    /// Real time: starts the standbys that are due.
    fn standbys_due(&mut self, now: u64) {
        for i in 0..self.slots.len() {
            let slot = &self.slots[i];
            if slot.state == Supervised::Up
                && slot.standby.is_none()
                && slot.standby_spawn_at.is_some_and(|t| t <= now)
            {
                self.start_standby(i);
            }
        }
    }

    /// Starts slot `i`'s new active standby, warm from the role's latest checkpoint.
    fn start_standby(&mut self, i: usize) {
        let bytes = self.restore_envelope(i).encode();
        let options = self.spawn_options(Some(bytes));
        let slot = &mut self.slots[i];
        slot.standby_spawn_at = None;
        slot.await_standby_request = false;
        match ChildProcess::spawn(slot.role, &slot.path, &slot.args, &options) {
            Ok(child) => {
                slot.standby = Some(child);
                slot.standby_state = Supervised::Starting;
                slot.standby_beat_ns = None;
            }
            Err(e) => {
                eprintln!(
                    "rtflight: cannot start a standby of rtflight-{}: {e}; it flies on alone",
                    slot.role
                );
                slot.standby_state = Supervised::GivenUp;
            }
        }
        self.state_dirty = true;
    }

    /// What a new instance of slot `i` is handed: the latest checkpoint (a warm restart, if
    /// the policy says so) and the vehicle's safety registers.
    fn restore_envelope(&self, i: usize) -> RestoreEnvelope {
        let registers = self.vehicle.latest_received().map(|v| SafetyRegisters {
            armed: v.value.armed,
            mode: v.value.mode,
            failsafe: v.value.failsafe,
            mission_current: v.value.mission.current,
            mission_reached: v.value.mission.reached,
        });
        let slot = &self.slots[i];
        RestoreEnvelope {
            role: slot.role,
            checkpoint: if slot.policy.warm_restart {
                slot.checkpoint.clone()
            } else {
                None
            },
            registers,
        }
    }

    /// The fault record an exit of slot `i` belongs to: the injected fault it answers, or a
    /// new record of an unplanned crash or hang. It is detected and reaped now.
    fn fault_of_exit(&mut self, i: usize, hung: bool, now: u64) -> usize {
        let role = self.slots[i].role;
        let index = match self.slots[i].fault {
            Some(f) if self.faults.get(f).is_some_and(|r| r.reaped_ns.is_none()) => f,
            _ => {
                let mut f = FaultRecord::new(role, if hung { "hang" } else { "crash" }, false, now);
                f.sim_time_s = self.statuses[Role::Plant as usize]
                    .latest_received()
                    .map_or(0.0, |s| s.value.sim_time_ns as f64 * 1e-9);
                self.faults.push(f);
                self.faults.len() - 1
            }
        };
        self.slots[i].fault = Some(index);
        let f = &mut self.faults[index];
        f.detected_ns.get_or_insert(now);
        f.reaped_ns = Some(now);
        index
    }

    fn give_up(&mut self, i: usize, reason: String, stop_now: bool) {
        let role = self.slots[i].role;
        if std::mem::take(&mut self.slots[i].cleanup_after_respawn) {
            self.cleaner
                .request(self.slots[i].fault.unwrap_or(usize::MAX));
        }
        eprintln!("rtflight: giving up on rtflight-{role}: {reason}");
        if role == Role::Commander {
            // SAFETY-CRITICAL: nobody can land and disarm the vehicle any more.
            self.disarm = true;
        }
        self.state_dirty = true;
        if self.verdict.is_none() {
            self.verdict = Some(Verdict::GaveUp {
                role,
                reason,
                stop_now,
            });
        }
    }

    fn respawn_due(&mut self, now: u64) {
        for i in 0..self.slots.len() {
            let due = self.slots[i].state == Supervised::Down
                && self.slots[i].respawn_at.is_some_and(|t| t <= now);
            if due {
                self.respawn(i);
                if std::mem::take(&mut self.slots[i].cleanup_after_respawn) {
                    self.cleaner
                        .request(self.slots[i].fault.unwrap_or(usize::MAX));
                }
            }
        }
    }

    fn respawn(&mut self, i: usize) {
        let envelope = self.restore_envelope(i);
        let warm = envelope.checkpoint.is_some();
        let bytes = envelope.encode();
        let options = self.spawn_options(Some(bytes.clone()));
        let slot = &mut self.slots[i];
        slot.respawn_at = None;
        slot.respawn_requested = false;
        // A spare standing by takes over: it only has to restore and connect.
        let activated = match slot.spare.take() {
            Some(mut spare) => match spare.activate(&bytes) {
                Ok(()) => {
                    spare.spawned_ns = monotonic_ns();
                    Ok(spare)
                }
                Err(e) => {
                    eprintln!("rtflight: {e}; starting rtflight-{} afresh", slot.role);
                    spare.signal(libc::SIGKILL);
                    slot.ended.push(spare);
                    ChildProcess::spawn(slot.role, &slot.path, &slot.args, &options)
                }
            },
            None => ChildProcess::spawn(slot.role, &slot.path, &slot.args, &options),
        };
        match activated {
            Ok(child) => {
                let old = std::mem::replace(&mut slot.child, child);
                slot.ended.push(old);
                slot.restarts += 1;
                slot.state = Supervised::Starting;
                slot.last_beat_ns = None;
                if let Some(f) = slot.fault.and_then(|f| self.faults.get_mut(f)) {
                    f.spawned_ns = Some(slot.child.spawned_ns);
                    f.warm = warm;
                }
            }
            Err(e) => {
                slot.state = Supervised::GivenUp;
                self.give_up(i, format!("cannot restart it: {e}"), false);
            }
        }
        self.state_dirty = true;
    }

    fn publish_state(&mut self, now: u64) {
        if !self.state_dirty
            && !self.state_changed
            && now.saturating_sub(self.last_state_ns) < STATE_PERIOD_NS
        {
            return;
        }
        if self.state_dirty {
            self.generation += 1;
        }
        self.state_dirty = false;
        self.state_changed = false;
        self.last_state_ns = now;
        let mut state = SupervisorState {
            generation: self.generation,
            disarm: self.disarm,
            logger_pid: self.logger_pid,
            ..SupervisorState::default()
        };
        for slot in &self.slots {
            state.roles[slot.role as usize] = msg::RoleSupervision {
                ready_generation: slot.ready_generation,
                pid: if slot.child.exit.is_none() {
                    slot.child.pid as u32
                } else {
                    0
                },
                restarts: slot.restarts,
                state: slot.state as u8,
                arming_check: slot.arming_check as u8,
                standby_state: slot.standby_state as u8,
                faults_injected: slot.faults_injected,
                standby_pid: slot.standby_pid().unwrap_or(0),
                standby_join_step: slot.standby_join_step,
            };
        }
        let header = msg::Header {
            publish_wall_ns: now,
            publisher_pid: std::process::id(),
            ..msg::Header::default()
        };
        let _ = msg::send(&self.state_out, header, &state);
    }

    /// The flight logger's pid while it runs (`None`: none, or it died): the lockstep plant
    /// waits for a live logger only.
    pub fn set_logger(&mut self, pid: Option<i32>) {
        let pid = pid.map_or(0, |p| p as u32);
        if pid != self.logger_pid {
            self.logger_pid = pid;
            self.state_dirty = true;
        }
    }

    /// Stops every child: the plant first (no more steps), then the rest; reaps them all.
    pub fn stop_all(&mut self, grace: Duration, mut meanwhile: impl FnMut()) {
        for s in self.slots.iter().filter(|s| s.role == Role::Plant) {
            s.child.signal(libc::SIGTERM);
        }
        for s in &mut self.slots {
            s.child.signal(libc::SIGTERM);
            // A stopped child must be continued to act on SIGTERM.
            s.child.signal(libc::SIGCONT);
            if let Some(spare) = s.spare.as_mut() {
                spare.release();
                spare.signal(libc::SIGTERM);
            }
            if let Some(standby) = s.standby.as_mut() {
                standby.signal(libc::SIGTERM);
                standby.signal(libc::SIGCONT);
            }
        }
        let deadline = monotonic_ns() + grace.as_nanos() as u64;
        let running = |s: &Slot| {
            s.child.exit.is_none()
                || s.spare.as_ref().is_some_and(|c| c.exit.is_none())
                || s.standby.as_ref().is_some_and(|c| c.exit.is_none())
        };
        while monotonic_ns() < deadline && self.slots.iter().any(running) {
            meanwhile();
            for s in &mut self.slots {
                s.child.poll();
                if let Some(spare) = s.spare.as_mut() {
                    spare.poll();
                }
                if let Some(standby) = s.standby.as_mut() {
                    standby.poll();
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        for s in &mut self.slots {
            s.child.stop(Duration::ZERO);
            if let Some(mut spare) = s.spare.take() {
                spare.stop(Duration::ZERO);
                s.ended.push(spare);
            }
            if let Some(mut standby) = s.standby.take() {
                standby.stop(Duration::ZERO);
                s.ended.push(standby);
            }
        }
        self.cleaner.finish();
        self.node.try_cleanup_dead_nodes();
    }

    /// Every instance of every role, in order, with how it ended.
    pub fn instances(&self) -> Vec<(Role, i32, Option<Exit>)> {
        let mut out = Vec::new();
        for s in &self.slots {
            for c in s
                .ended
                .iter()
                .chain(std::iter::once(&s.child))
                .chain(s.standby.iter())
                .chain(s.spare.iter())
            {
                out.push((s.role, c.pid, c.exit));
            }
        }
        out
    }

    /// Failsafe transitions per (role, kind), engaged ones only.
    pub fn failsafe_counts(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for e in self.events_seen.iter().filter(|e| e.engaged) {
            let key = e.describe();
            let n = m.get(&key).and_then(serde_json::Value::as_u64).unwrap_or(0);
            m.insert(key, (n + 1).into());
        }
        serde_json::Value::Object(m)
    }
}
