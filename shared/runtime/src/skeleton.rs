//! The one loop every process of the stack runs — PX4's module `Run()` written once (style.md
//! §4–§5):
//!
//! ```text
//! wait → drain → choose the step → step → wake the consumers → bookkeeping
//! ```
//!
//! What sets a loop's pace is its [`Pacer`], and the pacer is the only difference between a
//! stage and a source: a stage is paced by its trigger input (`crate::stage`), a source by a
//! deadline, an outside clock or the lockstep barrier (`crate::source`). The skeleton owns
//! what they share: the step's outputs sent in their publish order
//! ([`Topic::publish_rank`](rtflight_laws::schedule::Topic::publish_rank): a consumer woken by
//! its trigger finds the rest of the step there), lockstep progress before the wake-ups (the
//! plant's barrier relies on that order), the wake-ups themselves (highest priority first,
//! each consumer once), and the bookkeeping that runs only after them, off the chain's path —
//! heartbeat, status, telemetry.

use crate::clock::{max_rss_kib, monotonic_ns, process_cpu_time_ns};
use crate::error::RunError;
use crate::loop_ports::{LockstepPorts, LoopPorts};
use crate::ports::{Flushed, InputPort, Origin, Output, OutputPort, Ports, WakeTarget};
use crate::process::{Mode, Process};
use crate::signals;
use crate::supervision::{CheckpointWriter, SupervisionPorts};
use crate::telemetry::{LoopMetrics, TelemetryOutput};
use rtflight_laws::faults::StackHealth;
use rtflight_laws::schedule::{Role, Schedule};
use rtflight_msg::{Header, ProcessState, ProcessStatus, StartupPhase};
use std::rc::Rc;
use std::time::Duration;

/// Status publication period (wall) [ns].
pub const STATUS_PERIOD_NS: u64 = 100_000_000;

/// How long a stopping process keeps its services up after its final status and telemetry,
/// so its supervisor can take them.
pub const FINAL_LINGER: Duration = Duration::from_millis(100);

/// Go on, or leave the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Flow {
    /// Next phase.
    Continue,
    /// Leave the loop (the flight is over, or the pacer's source ended).
    Stop,
}

/// The step a pacer chose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Chosen {
    /// Physics step.
    pub step: u64,
    /// Where its outputs come from (their header).
    pub origin: Origin,
    /// The loop's clock now [ns]: the step's time in lockstep, CLOCK_MONOTONIC in real time.
    pub now_ns: u64,
    /// Clocked by the pacer's idle rule, not by a new trigger sample.
    pub idle: bool,
}

/// A chaos run's silent fault ([`rtflight_msg::FaultSignal::Corrupt`]), taken at the next
/// step: where the bit is flipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Corruption {
    /// A stateful stage: its state, at its checkpoint call (it persists).
    State,
    /// A stateless stage: its next output (once).
    Output,
}

/// What a pacer makes of a pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Choice {
    /// Run this step.
    Step(Chosen),
    /// Nothing to run this pass.
    Nothing,
    /// Leave the loop.
    Stop,
}

/// What sets a loop's pace: the phases of the skeleton a stage and a source fill in
/// differently.
pub(crate) trait Pacer {
    /// Blocks until something may be due.
    fn wait(&mut self, core: &mut LoopCore) -> Result<Flow, RunError>;
    /// Takes what arrived.
    fn drain(&mut self, core: &mut LoopCore) -> Flow;
    /// The step to run now, if any.
    fn choose(&mut self, core: &mut LoopCore) -> Result<Choice, RunError>;
    /// Runs it: its outputs are held in `core`'s outputs until the skeleton sends them.
    fn step(&mut self, core: &mut LoopCore, chosen: &Chosen) -> Result<Flow, RunError>;
    /// After its consumers were woken: what the pacer measures of the step that started at
    /// `started_ns` and whose outputs were out at `outputs_done_ns`.
    fn measure(
        &mut self,
        core: &mut LoopCore,
        chosen: &Chosen,
        started_ns: u64,
        outputs_done_ns: u64,
    );
    /// Once per pass, after everything else: the pacer's own bookkeeping.
    fn bookkeeping(&mut self, core: &mut LoopCore) -> Flow;
}

/// Runs `pacer`'s loop until a stop request, or until the pacer ends it.
pub(crate) fn run_loop<P: Pacer>(core: &mut LoopCore, pacer: &mut P) -> Result<(), RunError> {
    while !signals::stop_requested() {
        if pacer.wait(core)? == Flow::Stop || pacer.drain(core) == Flow::Stop {
            break;
        }
        match pacer.choose(core)? {
            Choice::Stop => break,
            Choice::Nothing => {}
            Choice::Step(chosen) => {
                let started_ns = monotonic_ns();
                core.chosen = Some(chosen);
                if pacer.step(core, &chosen)? == Flow::Stop {
                    break;
                }
                // The step may have learnt where it really is (a source's skipped steps).
                let chosen = core.chosen.unwrap_or(chosen);
                core.flush_outputs();
                let outputs_done_ns = core.outputs_done_ns.take().unwrap_or_else(monotonic_ns);
                core.wake_consumers(&chosen);
                pacer.measure(core, &chosen, started_ns, outputs_done_ns);
            }
        }
        if pacer.bookkeeping(core) == Flow::Stop {
            break;
        }
    }
    Ok(())
}

/// What every loop keeps, whatever paces it.
pub(crate) struct LoopCore {
    /// The process's role.
    pub role: Role,
    /// Lockstep or real time.
    pub lockstep: bool,
    /// The step schedule.
    pub schedule: Schedule,
    /// The loop's histograms and counters.
    pub metrics: LoopMetrics,
    /// The process's status (published at [`STATUS_PERIOD_NS`] and on changes).
    pub status: ProcessStatus,
    /// Supervision: heartbeat, supervisor state, stack health, failsafe events.
    pub supervision: SupervisionPorts,
    /// A stateful stage's checkpoints.
    pub checkpoint: Option<CheckpointWriter>,
    /// The stack health this pass runs under (lockstep: the plant's; else every role up).
    pub health: StackHealth,
    /// The step being run.
    pub chosen: Option<Chosen>,
    /// When the step's outputs were complete, if its consumers were woken inside the step
    /// (real time: they then preempt it, and their run time is not its compute).
    pub outputs_done_ns: Option<u64>,
    /// The last output the step sent.
    pub last_sent: Option<Header>,
    /// A silent fault to inflict on this step.
    pub corrupt: Option<Corruption>,
    status_out: Output<ProcessStatus>,
    telemetry: TelemetryOutput,
    lockstep_ports: Option<LockstepPorts>,
    outputs: Vec<Rc<dyn OutputPort>>,
    priorities: [u8; Role::COUNT],
    wake: Vec<WakeTarget>,
    phases: [u64; StartupPhase::COUNT],
    last_status_ns: u64,
    rejected_said: u64,
}

impl LoopCore {
    /// The core of `p`'s loop on its `ports`, measuring into `metrics`. It takes the
    /// process's core and priority (the end of start-up) and publishes its ready status.
    pub fn new(p: &Process, ports: LoopPorts, metrics: LoopMetrics) -> Self {
        let lockstep = p.mode == Mode::Lockstep;
        p.become_ready();
        let mut status = ProcessStatus::new(ProcessState::Ready);
        status.rt_applied = p.rt().bits();
        status.lockstep = lockstep;
        let mut core = Self {
            role: p.role,
            lockstep,
            schedule: p.schedule,
            metrics,
            status,
            supervision: ports.supervision,
            checkpoint: ports.checkpoint,
            health: StackHealth::all_up(),
            chosen: None,
            outputs_done_ns: None,
            last_sent: None,
            corrupt: None,
            status_out: ports.status,
            telemetry: ports.telemetry,
            lockstep_ports: ports.lockstep,
            outputs: p.ports.stage_outputs_in_publish_order(),
            priorities: Role::ALL.map(|r| p.config.placement(r).priority),
            wake: Vec::with_capacity(Role::COUNT),
            phases: p.phases.get(),
            last_status_ns: monotonic_ns(),
            rejected_said: 0,
        };
        core.publish_status(0);
        core
    }

    /// Sends the step's held outputs in their publish order and gathers their consumers.
    pub fn flush_outputs(&mut self) {
        for output in &self.outputs {
            let corrupt = self.corrupt == Some(Corruption::Output) && output.holds();
            if corrupt {
                self.corrupt = None;
                eprintln!("rtflight-{}: chaos: flipped a bit of an output", self.role);
            }
            match output.flush(corrupt) {
                Flushed::Nothing => continue,
                Flushed::Sent(h) => self.last_sent = Some(h),
                Flushed::Failed => self.metrics.failed_sends += 1,
            }
            for (role, n) in output.wake_targets() {
                add_wake_target(&mut self.wake, *role, n, Rc::ptr_eq, |r| {
                    self.priorities[r as usize]
                });
            }
        }
    }

    /// Wakes the step's consumers, highest priority first. Lockstep: a stage's progress
    /// goes out first, so that when the last role of the step runs every role before it has
    /// reported, and only that last role wakes the plant (one wake-up per step instead of
    /// one per role).
    pub fn wake_consumers(&mut self, chosen: &Chosen) {
        let k = chosen.step;
        if self.lockstep
            && let Some(l) = &self.lockstep_ports
        {
            l.progress.send(chosen.origin, &());
        }
        for (consumer, n) in self.wake.drain(..) {
            if wakes_consumer(
                &self.schedule,
                self.lockstep,
                self.role,
                consumer,
                k,
                &self.health,
            ) {
                let _ = n.notify();
            }
        }
        if self.lockstep
            && let Some(l) = &self.lockstep_ports
            && (self.health.any_down()
                || self.schedule.last_role_with(k, &self.health) == self.role)
        {
            let _ = l.plant_wake.notify();
        }
    }

    /// Real time, inside a step: sends what the step has held so far and wakes its
    /// consumers now (before a checkpoint's serialisation, which then never delays the
    /// chain).
    pub fn deliver_now(&mut self) {
        if self.lockstep {
            self.flush_outputs();
            return;
        }
        self.flush_outputs();
        self.outputs_done_ns = Some(monotonic_ns());
        if let Some(chosen) = self.chosen {
            self.wake_consumers(&chosen);
        }
    }

    /// The heartbeat, if due.
    pub fn heartbeat(&mut self, now_ns: u64, last_step: u64) {
        self.supervision
            .heartbeat(now_ns, last_step, self.status.steps_run);
    }

    /// Publishes the status now (`step`: the last one run).
    pub fn publish_status(&mut self, step: u64) {
        let s = &mut self.status;
        s.cpu_time_ns = process_cpu_time_ns();
        s.max_rss_kib = max_rss_kib();
        s.overruns = self.metrics.overruns;
        s.stale_inputs = self.metrics.stale_inputs;
        s.missed_deadlines = self.metrics.missed_deadlines;
        s.phases_ns = self.phases;
        s.failsafe_events = self.supervision.failsafe_events;
        s.tuning_revision = self.metrics.tuning_revision;
        self.status_out.send(
            Origin {
                step,
                ..Origin::default()
            },
            &self.status,
        );
        self.last_status_ns = monotonic_ns();
    }

    /// Publishes the status if a period has passed since the last one, or `now` says so.
    pub fn status_if_due(&mut self, now_ns: u64, step: u64, now: bool) {
        if now || now_ns.saturating_sub(self.last_status_ns) >= STATUS_PERIOD_NS {
            self.publish_status(step);
        }
    }

    /// Counts the samples `inputs` rejected (they did not decode) into the status, and says
    /// so on stderr the first time each new batch shows up (off the step path).
    pub fn count_rejected<I: std::ops::Deref<Target = dyn InputPort>>(
        &mut self,
        name: &str,
        inputs: &[I],
    ) {
        let mut total = 0;
        let mut last = None;
        for input in inputs {
            let (n, why) = input.rejected();
            total += n;
            if n > 0 {
                last = why.map(|w| (input.name(), w));
            }
        }
        self.status.rejected_samples = total;
        if total > self.rejected_said
            && let Some((input, why)) = last
        {
            eprintln!(
                "{name}: rejected {} sample(s) of {input}: {why}",
                total - self.rejected_said
            );
            self.rejected_said = total;
        }
    }

    /// A bounded piece of a telemetry snapshot (after the step and its wake-ups).
    pub fn advance_telemetry(&mut self, now_ns: u64) {
        if !self.supervision.is_standby() {
            self.telemetry.advance(&self.metrics, now_ns);
        }
    }

    /// The end of the loop: the final status in `state` and a whole snapshot.
    pub fn final_report(&mut self, state: ProcessState, step: u64) {
        self.status.state = state as u8;
        self.publish_status(step);
        self.telemetry.publish(&self.metrics);
    }

    /// Drains the supervision ports of `ports`' process.
    pub fn drain_supervision(&mut self, ports: &Ports) {
        self.supervision.drain(ports);
    }
}

/// Gives a stopping process's supervisor a moment to take its final samples before the node
/// (and its shared memory) goes away.
pub(crate) fn linger() {
    signals::linger_for_supervisor(FINAL_LINGER);
}

/// Adds `target` (the notifier of `role`) to the step's wake-ups unless it is there: highest
/// `priority` first. A consumer above this loop preempts it at its notification, so the
/// chain's next stage (the attitude loop, behind the estimator) is not held behind the
/// wake-ups of loops it outranks (the position loop and the commander, which run after the
/// chain whatever the order).
pub(crate) fn add_wake_target<T: Clone>(
    wake: &mut Vec<(Role, T)>,
    role: Role,
    target: &T,
    same: impl Fn(&T, &T) -> bool,
    priority: impl Fn(Role) -> u8,
) {
    if wake.iter().any(|(_, w)| same(w, target)) {
        return;
    }
    let at = wake
        .iter()
        .position(|(r, _)| priority(*r) < priority(role))
        .unwrap_or(wake.len());
    wake.insert(at, (role, target.clone()));
}

/// Whether `consumer` is woken by what `producer` published at step `k`. Lockstep: only at
/// the steps its schedule runs it, and only by the last of the producers it waits for there
/// ([`Schedule::waking_producer`]) — any other wake-up only costs it a futile pass (the
/// 400 Hz actuator behind the 800 Hz mixer, the 20 Hz commander behind the 100 Hz position
/// estimate, the attitude loop woken by the angular velocity before the position loop's
/// setpoint); with a role down, every consumer, as the restart and idle-clocking paths
/// expect. Real time: every consumer (it decides itself which sample it runs on).
pub(crate) fn wakes_consumer(
    schedule: &Schedule,
    lockstep: bool,
    producer: Role,
    consumer: Role,
    k: u64,
    health: &StackHealth,
) -> bool {
    !lockstep
        || health.any_down()
        || (schedule.runs_with(consumer, k, health)
            && schedule.waking_producer(consumer, k, health) == Some(producer))
}

#[cfg(test)]
mod tests {
    use super::{add_wake_target, wakes_consumer};
    use rtflight_laws::faults::StackHealth;
    use rtflight_laws::schedule::{Rates, Role, Schedule};

    #[test]
    fn in_lockstep_a_consumer_is_woken_only_at_the_steps_it_runs() {
        let s = Schedule::new(Rates::default()).unwrap_or_else(|e| unreachable(&e.to_string()));
        let up = StackHealth::all_up();
        let wakes = |producer, consumer, k, health: &StackHealth, lockstep| {
            wakes_consumer(&s, lockstep, producer, consumer, k, health)
        };
        // The 400 Hz actuator behind the 800 Hz mixer: every other step.
        assert!(wakes(Role::Mixer, Role::Actuator, 2, &up, true));
        assert!(!wakes(Role::Mixer, Role::Actuator, 3, &up, true));
        // The 800 Hz attitude loop: every step; the 20 Hz commander: every 40th.
        assert!(wakes(Role::Estimator, Role::Attitude, 3, &up, true));
        assert!(!wakes(Role::Estimator, Role::Commander, 8, &up, true));
        assert!(wakes(Role::Estimator, Role::Commander, 40, &up, true));
        // At the position loop's steps the attitude loop waits for its setpoint: the
        // estimator's angular velocity does not wake it, the position loop does. The
        // commander's status never wakes the actuator: the mixer comes after it.
        assert!(!wakes(Role::Estimator, Role::Attitude, 8, &up, true));
        assert!(wakes(Role::Position, Role::Attitude, 8, &up, true));
        assert!(!wakes(Role::Commander, Role::Actuator, 40, &up, true));
        assert!(wakes(Role::Mixer, Role::Actuator, 40, &up, true));
        // The plant's sensors wake the estimator at every step.
        assert!(wakes(Role::Plant, Role::Estimator, 7, &up, true));
        // With a role down, and in real time: always.
        let mut down = up;
        down.mark_down(Role::Position, 1);
        assert!(wakes(Role::Mixer, Role::Actuator, 3, &down, true));
        assert!(wakes(Role::Estimator, Role::Attitude, 8, &down, true));
        assert!(wakes(Role::Mixer, Role::Actuator, 3, &up, false));
        assert!(wakes(Role::Estimator, Role::Attitude, 8, &up, false));
    }

    #[test]
    fn a_step_wakes_its_highest_priority_consumer_first_and_each_once() {
        let config = rtflight_config::Config::embedded_default()
            .unwrap_or_else(|e| unreachable(&e.to_string()));
        let priority = |r: Role| config.placement(r).priority;
        let same = |a: &&str, b: &&str| a == b;
        let mut wake = Vec::new();
        // The estimator's step: local position (position loop, commander), then the angular
        // velocity and the attitude (both the attitude loop's, one notifier).
        add_wake_target(&mut wake, Role::Commander, &"commander", same, priority);
        add_wake_target(&mut wake, Role::Position, &"position", same, priority);
        add_wake_target(&mut wake, Role::Attitude, &"attitude", same, priority);
        add_wake_target(&mut wake, Role::Attitude, &"attitude", same, priority);
        let order: Vec<&str> = wake.iter().map(|(_, n)| *n).collect();
        assert_eq!(order, ["attitude", "position", "commander"]);
        // Equal priorities keep the order of publication.
        let mut wake = Vec::new();
        add_wake_target(&mut wake, Role::Mixer, &"first", same, |_| 5);
        add_wake_target(&mut wake, Role::Actuator, &"second", same, |_| 5);
        let order: Vec<&str> = wake.iter().map(|(_, n)| *n).collect();
        assert_eq!(order, ["first", "second"]);
    }

    #[allow(clippy::panic, reason = "a test's set-up failed")]
    fn unreachable(why: &str) -> ! {
        panic!("{why}")
    }
}
