//! The loop every stage process runs — PX4's module `Run()` written once (style.md §5): block
//! on its iceoryx2 wake-up listener, notified by upstream publishers, drain the inputs (the
//! trigger first), decide the step to run (the trigger input's step, decimated by the
//! schedule), and in lockstep wait until every scheduled input of that step has arrived; then
//! run the stage, wake the consumers of what it published, and only then do the loop's own
//! work — lockstep progress (before the wake-ups there, for the plant's barrier),
//! measurement, supervision, status and telemetry — so none of it sits on the chain's path.
//! In real-time mode an input older than its deadline is
//! withheld from the stage (its failsafe takes over) and counted; in lockstep, while a role is
//! down, the same happens by simulated time (faults.md §5). Every loop is measured
//! ([`crate::telemetry`]): hop latency and age of each input, compute time, period jitter,
//! and at the actuator the end-to-end chain. Every loop beats a heartbeat for its supervisor
//! and reports failsafe transitions ([`crate::supervision`]).

use crate::clock::{max_rss_kib, monotonic_ns, process_cpu_time_ns};
use crate::process::{InputPort, Mode, Origin, Output, Process, StartError, WakeTarget};
use crate::signals;
use crate::supervision::{CheckpointWriter, SupervisionPorts, SupervisionView, is_stateful};
use crate::telemetry::{LoopMetrics, TelemetryOutput};
use iceoryx2::port::notifier::Notifier;
use rtflight_laws::faults::StackHealth;
use rtflight_laws::schedule::Role;
use rtflight_msg::{FailsafeKind, Header, ProcessState, ProcessStatus, Progress, Wire};
use std::rc::Rc;
use std::time::Duration;

/// Longest a wait blocks before the loop checks for a stop request [ns].
const POLL_NS: u64 = 50_000_000;
/// Status publication period (wall) [ns].
pub const STATUS_PERIOD_NS: u64 = 100_000_000;
/// Stage failsafe kinds a step may report.
const STAGE_FAILSAFES: usize = FailsafeKind::COUNT;

/// What the stage sees of the step it runs.
pub struct StepContext<'a> {
    /// Physics step being run.
    pub step: u64,
    /// Where the trigger sample came from (copied into every header published).
    pub origin: Origin,
    /// The stage's clock now [ns]: the step's time in lockstep, CLOCK_MONOTONIC in real time.
    pub now_ns: u64,
    /// `true` when called because the trigger went quiet (real time: no trigger for a while;
    /// lockstep: clocked by the step while the trigger's producer is down), not because a new
    /// trigger sample arrived.
    pub idle: bool,
    /// What the stage may know of supervision.
    pub supervision: SupervisionView,
    /// Consumers to wake once the step has published everything, highest priority first.
    wake: &'a mut Vec<WakeTarget>,
    lockstep: bool,
    last_sent: &'a mut Option<Header>,
    checkpoint: Option<&'a mut CheckpointWriter>,
    process: &'a Process,
    failsafes: &'a mut [Option<bool>; STAGE_FAILSAFES],
    extra: &'a mut LoopMetrics,
    /// Real time: when the step's outputs were complete, if its consumers were woken inside
    /// the step (they then preempt it, and their run time is not its compute).
    outputs_done_ns: &'a mut Option<u64>,
}

impl StepContext<'_> {
    /// Publishes `value` on `output`; its consumers are woken when the step returns, before
    /// any of the loop's own work (real time: so a consumer never runs on a step's first
    /// output without the rest — the attitude loop woken by the angular velocity must see the
    /// attitude of the same step), in lockstep once the step's progress is out (the plant's
    /// barrier relies on that order).
    pub fn publish<T: Wire>(&mut self, output: &Output<T>, value: &T::Value) {
        match output.send(self.origin, value) {
            Some(h) => *self.last_sent = Some(h),
            None => self.extra.failed_sends += 1,
        }
        let placement = |r: Role| self.process.config.placement(r).priority;
        for (role, n) in output.wake_targets() {
            add_wake_target(self.wake, *role, n, Rc::ptr_eq, placement);
        }
    }

    /// Publishes `stage`'s state as a checkpoint if one is due (stateful stages call it after
    /// every step, after their outputs). In real time the step's outputs are complete here, so
    /// their consumers are woken first: a checkpoint's serialisation never delays the chain.
    pub fn checkpoint<S: serde::Serialize>(&mut self, stage: &S) {
        if !self.lockstep {
            *self.outputs_done_ns = Some(monotonic_ns());
            for (_, n) in self.wake.drain(..) {
                let _ = n.notify();
            }
        }
        if let Some(writer) = self.checkpoint.as_deref_mut() {
            let hash = writer.hash_for::<S>(self.process);
            writer.maybe_write(stage, hash, self.origin, monotonic_ns());
        }
    }

    /// Records `value_ns` in the stage's own histogram `index` (of
    /// [`RunOptions::histograms`]).
    pub fn record(&mut self, index: usize, value_ns: u64) {
        self.extra.record_extra(index, value_ns);
    }

    /// Reports that the stage applied the ground station's gain change `revision`.
    pub fn applied_tuning(&mut self, revision: u32) {
        self.extra.tuning_revision = revision;
    }

    /// Reports whether the stage's `kind` failsafe is active after this step; the harness
    /// publishes each transition as an event.
    pub fn failsafe(&mut self, kind: FailsafeKind, active: bool) {
        if let Some(slot) = self.failsafes.get_mut(kind as usize) {
            *slot = Some(active);
        }
    }
}

/// Adds `target` (the notifier of `role`) to the step's wake-ups unless it is there: highest
/// `priority` first. A consumer above this loop preempts it at its notification, so the
/// chain's next stage (the attitude loop, behind the estimator) is not held behind the
/// wake-ups of loops it outranks (the position loop and the commander, which run after the
/// chain whatever the order).
fn add_wake_target<T: Clone>(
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

/// Options of the stage loop.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Real-time mode: call the stage with `idle = true` when no trigger arrived for this long
    /// (the actuator uses it to fail safe on stale motor commands). The role's own timer
    /// ([`Role::has_own_timer`]); in lockstep the step clocks it while its trigger is down.
    pub idle_after: Option<Duration>,
    /// The stage's own histograms (telemetry names), recorded with [`StepContext::record`].
    pub histograms: &'static [&'static str],
}

/// Marks every scheduled input whose latest sample is older than its limit as stale (its
/// samples are then withheld from the stage) and returns how many became stale now. One-shot
/// inputs without a schedule (operator commands) never go stale.
pub fn mark_stale(inputs: &[&dyn InputPort], limits_ns: &[u64], now_ns: u64) -> u64 {
    let mut newly = 0;
    for (input, limit) in inputs.iter().zip(limits_ns) {
        if input.topic().is_none() {
            continue;
        }
        let stale = input
            .latest_received_wall_ns()
            .is_some_and(|t| now_ns.saturating_sub(t) > *limit);
        if input.set_stale(stale) {
            newly += 1;
        }
    }
    newly
}

/// Lockstep: marks every scheduled input whose latest sample is more than `stale_periods`
/// of its periods older than `step` as stale (only while its producer is down can that
/// happen); returns how many became stale now.
fn mark_stale_by_step(
    process: &Process,
    inputs: &[&dyn InputPort],
    step: u64,
    stale_periods: u32,
) -> u64 {
    let mut newly = 0;
    for input in inputs {
        let Some(topic) = input.topic() else {
            continue;
        };
        let stale = input
            .latest_step()
            .is_some_and(|s| process.schedule.stale_at(topic, s, step, stale_periods));
        if input.set_stale(stale) {
            newly += 1;
        }
    }
    newly
}

/// The first input the schedule gives `role` that is not among the `declared` topics: a
/// stage that forgot one would read `None` from it for ever.
fn undeclared_input(
    role: Role,
    declared: &[Option<rtflight_laws::schedule::Topic>],
) -> Option<rtflight_laws::schedule::Topic> {
    role.inputs()
        .iter()
        .map(|s| s.topic)
        .find(|t| !declared.contains(&Some(*t)))
}

/// The step a lockstep loop may run next, and whether it is clocked by the step (idle).
fn lockstep_candidate(
    process: &Process,
    trigger: &dyn InputPort,
    health: &StackHealth,
    health_step: Option<u64>,
    last_run: Option<u64>,
) -> Option<(u64, bool, Origin)> {
    let role = process.role;
    let schedule = &process.schedule;
    if let (Some(k), Some(header)) = (trigger.latest_step(), trigger.latest_header())
        && last_run.is_none_or(|last| k > last)
        && schedule.runs_with(role, k, health)
    {
        return Some((k, false, Origin::from_header(k, &header)));
    }
    // A role with a timer of its own, whose trigger's producer is down: the plant's stack
    // health, published every step while a role is down, is its clock.
    let trigger_topic = role.trigger()?;
    let k = health_step?;
    (role.has_own_timer()
        && health.any_down()
        && last_run.is_none_or(|last| k > last)
        && schedule.runs_with(role, k, health)
        && !schedule.published_with(trigger_topic, k, health))
    .then(|| {
        (
            k,
            true,
            Origin {
                step: k,
                timestamp_ns: schedule.time_ns(k),
                ..Origin::default()
            },
        )
    })
}

/// The ports the harness opens for every stage process besides the stage's own (a spare
/// opens them before it waits for its activation; its wake-up listener only afterwards, so
/// a waiting spare costs the stack's notifications nothing).
pub(crate) struct HarnessPorts {
    progress: Output<Progress>,
    plant_wake: Rc<Notifier<rtflight_msg::Ipc>>,
    status_out: Output<ProcessStatus>,
    telemetry: TelemetryOutput,
    supervision: SupervisionPorts,
    checkpoint: Option<CheckpointWriter>,
}

impl HarnessPorts {
    pub(crate) fn new(p: &Process) -> Result<Self, StartError> {
        let period_ns = p.schedule.role_period(p.role) * p.schedule.step_period_ns();
        Ok(Self {
            progress: p.output_on::<Progress>(&rtflight_msg::progress_suffix(p.role))?,
            plant_wake: p.notifier(Role::Plant)?,
            status_out: p.output_on::<ProcessStatus>(&rtflight_msg::status_suffix(p.role))?,
            telemetry: TelemetryOutput::new(p.node(), p.vehicle(), p.role)?,
            supervision: SupervisionPorts::new(p, period_ns)?,
            checkpoint: if is_stateful(p.role) {
                Some(CheckpointWriter::new(p)?)
            } else {
                None
            },
        })
    }
}

impl Process {
    /// Runs the stage loop until SIGTERM/SIGINT (or its supervisor's death ends the flight)
    /// over the inputs the stage declared ([`Process::input`]; every input the schedule
    /// gives the role among them); `step` runs the stage.
    pub fn run(
        self,
        options: RunOptions,
        mut step: impl FnMut(&mut StepContext),
    ) -> Result<(), StartError> {
        let role = self.role;
        let declared = self.stage_inputs.borrow().clone();
        let inputs: Vec<&dyn InputPort> = declared.iter().map(|i| i.as_ref()).collect();
        let inputs = inputs.as_slice();
        let declared_topics: Vec<_> = inputs.iter().map(|i| i.topic()).collect();
        if let Some(missing) = undeclared_input(role, &declared_topics) {
            return Err(StartError::Other(format!(
                "{role}: its scheduled input {missing} is not declared (Process::input)"
            )));
        }
        let trigger_topic = role
            .trigger()
            .ok_or_else(|| StartError::Other(format!("{role} has no trigger topic")))?;
        let trigger_index = inputs
            .iter()
            .position(|i| i.topic() == Some(trigger_topic))
            .ok_or_else(|| {
                StartError::Other(format!(
                    "{role}: the trigger input {trigger_topic} is not among the inputs"
                ))
            })?;
        self.activate()?;
        let prepared = self.harness.borrow_mut().take();
        let HarnessPorts {
            progress,
            plant_wake,
            status_out,
            mut telemetry,
            mut supervision,
            mut checkpoint,
        } = match prepared {
            Some(ports) => ports,
            None => HarnessPorts::new(&self)?,
        };
        let wake_up = rtflight_msg::wake(&self.node, self.vehicle(), role)?;

        let lockstep = self.mode == Mode::Lockstep;
        let period_ns = self.schedule.role_period(role) * self.schedule.step_period_ns();
        let names: Vec<&str> = inputs.iter().map(|i| i.name()).collect();
        let mut metrics = LoopMetrics::new(period_ns, &names, role == Role::Actuator, !lockstep)
            .with_extra(options.histograms);
        let stale_periods = self.config.runtime.stale_periods;
        let stale_limits: Vec<u64> = inputs
            .iter()
            .map(|i| {
                let topic_period = i.topic().map_or(1, |t| self.schedule.topic_period(t));
                u64::from(stale_periods) * topic_period * self.schedule.step_period_ns()
            })
            .collect();
        let mut reported_stale = vec![false; inputs.len()];
        // (publish, receive) wall times of the samples drained this wake-up, recorded once the
        // step's consumers are woken.
        let mut drained: Vec<Option<(u64, u64)>> = vec![None; inputs.len()];
        let mut failsafes = [None; STAGE_FAILSAFES];
        let lockstep_timeout_ns = u64::from(self.config.runtime.lockstep_timeout_ms) * 1_000_000;
        let busy_poll = self.config.placement(role).busy_poll;

        self.become_ready();
        if let Err(e) = wake_up.follow_caller_scheduling() {
            eprintln!(
                "{}: warning: the wake-up alarm keeps its scheduling: {e}",
                self.name()
            );
        }
        let mut status = ProcessStatus::new(ProcessState::Ready);
        status.rt_applied = self.rt().bits();
        status.lockstep = lockstep;
        let phases = self.phases.get();
        let publish_status = |status: &mut ProcessStatus, metrics: &LoopMetrics, last_step: u64| {
            status.cpu_time_ns = process_cpu_time_ns();
            status.max_rss_kib = max_rss_kib();
            status.overruns = metrics.overruns;
            status.stale_inputs = metrics.stale_inputs;
            status.phases_ns = phases;
            status_out.send(
                Origin {
                    step: last_step,
                    ..Origin::default()
                },
                status,
            );
        };
        publish_status(&mut status, &metrics, 0);
        let mut last_status_ns = monotonic_ns();
        let mut last_run: Option<u64> = None;
        let mut last_run_wall = monotonic_ns();
        let mut waiting_since: Option<u64> = None;
        let mut stall_reported = false;
        let mut wake: Vec<WakeTarget> = Vec::with_capacity(8);
        let mut last_sent: Option<Header> = None;
        let mut outputs_done_ns: Option<u64> = None;
        status.state = ProcessState::Running as u8;
        let wait_ns = POLL_NS.min(supervision.tick_ns());
        let waking_inputs: Vec<usize> = (0..inputs.len())
            .filter(|&i| inputs[i].topic().is_some_and(|t| t.wakes(role)))
            .collect();

        while !signals::stop_requested() {
            if busy_poll {
                let _ = wake_up.listener().try_wait(|_| {});
            } else {
                let timeout = options
                    .idle_after
                    .filter(|_| !lockstep)
                    .map_or(wait_ns, |d| (d.as_nanos() as u64).min(wait_ns));
                // Every pass drains the inputs and the supervision ports. It looks for those
                // whose publishers wake it: a fed-back input waits for the next wake-up.
                wake_up.wait(Duration::from_nanos(timeout), || {
                    waking_inputs.iter().any(|&i| inputs[i].has_unread())
                        || supervision.has_unread()
                });
            }
            // The trigger first (the hop it ends is the chain's): it decides the step.
            drained[trigger_index] = inputs[trigger_index]
                .drain()
                .map(|(h, received)| (h.publish_wall_ns, received));
            // Lockstep decides the step from the stack health; real time reads supervision
            // after the step, off the chain's path (one wake-up later is soon enough there).
            if lockstep {
                supervision.drain(&self);
                if supervision.flight_over() {
                    break;
                }
            }
            let health = supervision.health();
            let needs = |step| StepNeeds {
                role,
                schedule: &self.schedule,
                health: &health,
                step,
            };
            let trigger = inputs[trigger_index];
            let mut ran = false;
            let candidate = if lockstep {
                lockstep_candidate(&self, trigger, &health, supervision.health_step(), last_run)
            } else {
                match (trigger.latest_step(), trigger.latest_header()) {
                    (Some(k), Some(header)) => {
                        let p = self.schedule.role_period(role);
                        last_run.is_none_or(|last| k / p > last / p).then_some((
                            k,
                            false,
                            Origin::from_header(k, &header),
                        ))
                    }
                    _ => None,
                }
            };
            // Then the other inputs. In lockstep with every role up, an input that holds the
            // sample the candidate step needs has nothing newer waiting: its producer's next
            // sample comes after this role has run the step (the barrier and the causal
            // order), so it is left undrained, an empty receive saved.
            let holds_for = candidate
                .filter(|_| lockstep && !health.any_down())
                .map(|(k, _, _)| k);
            for (index, input) in inputs.iter().enumerate() {
                if index == trigger_index {
                    continue;
                }
                drained[index] = if holds_for.is_some_and(|step| needs(step).holds(*input)) {
                    None
                } else {
                    input
                        .drain()
                        .map(|(h, received)| (h.publish_wall_ns, received))
                };
            }
            let now_wall = monotonic_ns();
            if !lockstep {
                metrics.stale_inputs += mark_stale(inputs, &stale_limits, now_wall);
            }
            if let Some((k, idle, origin)) = candidate {
                if !lockstep || needs(k).ready(inputs) {
                    waiting_since = None;
                    stall_reported = false;
                    let now_ns = if lockstep {
                        origin.timestamp_ns
                    } else {
                        now_wall
                    };
                    if lockstep {
                        metrics.stale_inputs += mark_stale_by_step(&self, inputs, k, stale_periods);
                    }
                    supervision.input_transitions(inputs, &mut reported_stale, k, now_ns);
                    let start = monotonic_ns();
                    {
                        let mut ctx = StepContext {
                            step: k,
                            origin,
                            now_ns,
                            idle,
                            supervision: supervision.view(),
                            wake: &mut wake,
                            lockstep,
                            last_sent: &mut last_sent,
                            checkpoint: checkpoint.as_mut(),
                            process: &self,
                            failsafes: &mut failsafes,
                            extra: &mut metrics,
                            outputs_done_ns: &mut outputs_done_ns,
                        };
                        step(&mut ctx);
                    }
                    // Compute ends when the outputs are complete, not after the consumers
                    // that preempted a checkpoint.
                    let end = outputs_done_ns.take().unwrap_or_else(monotonic_ns);
                    // Lockstep: progress goes out before the consumers are woken, so when the
                    // last role of the step runs, every role before it has reported; only that
                    // last role wakes the plant (one wake-up per step instead of one per role).
                    if lockstep {
                        progress.send(origin, &());
                    }
                    for (consumer, n) in wake.drain(..) {
                        if wakes_consumer(&self.schedule, lockstep, role, consumer, k, &health) {
                            let _ = n.notify();
                        }
                    }
                    if lockstep
                        && (health.any_down() || self.schedule.last_role_with(k, &health) == role)
                    {
                        let _ = plant_wake.notify();
                    }
                    // Measurement after the wake-ups: it is not on the chain's path.
                    metrics.record_step(start, end);
                    for (index, input) in inputs.iter().enumerate() {
                        if let Some(h) = input.latest_header() {
                            metrics.record_age(index, h.publish_wall_ns, start);
                        }
                    }
                    if let Some(h) = last_sent {
                        supervision.output_published(h.publish_wall_ns);
                    }
                    if role == Role::Actuator
                        && let Some(h) = last_sent.take()
                    {
                        if !idle {
                            metrics.record_chain(&h.chain_ns);
                        }
                    } else {
                        last_sent = None;
                    }
                    for (kind, slot) in FailsafeKind::ALL.into_iter().zip(failsafes.iter_mut()) {
                        if let Some(active) = slot.take() {
                            supervision.stage_failsafe(kind, active, k, now_ns);
                        }
                    }
                    last_run = Some(k);
                    last_run_wall = monotonic_ns();
                    status.steps_run += 1;
                    ran = true;
                } else {
                    let since = *waiting_since.get_or_insert(now_wall);
                    if now_wall.saturating_sub(since) > lockstep_timeout_ns && !stall_reported {
                        stall_reported = true;
                        status.lockstep_stalls += 1;
                        eprintln!(
                            "{}: lockstep: step {k} has waited {} ms for its inputs: {}",
                            self.name(),
                            (now_wall - since) / 1_000_000,
                            needs(k).missing(inputs)
                        );
                    }
                }
            }
            if !ran
                && !lockstep
                && let Some(idle) = options.idle_after
                && now_wall.saturating_sub(last_run_wall) >= idle.as_nanos() as u64
            {
                let k = last_run.unwrap_or(0);
                supervision.input_transitions(inputs, &mut reported_stale, k, now_wall);
                let mut ctx = StepContext {
                    step: k,
                    // No sensor sample originates an idle step's outputs: they carry the
                    // time they are made (a log shows them where they happened).
                    origin: Origin {
                        step: k,
                        timestamp_ns: now_wall,
                        ..Origin::default()
                    },
                    now_ns: now_wall,
                    idle: true,
                    supervision: supervision.view(),
                    wake: &mut wake,
                    lockstep,
                    last_sent: &mut last_sent,
                    checkpoint: checkpoint.as_mut(),
                    process: &self,
                    failsafes: &mut failsafes,
                    extra: &mut metrics,
                    outputs_done_ns: &mut outputs_done_ns,
                };
                step(&mut ctx);
                // An idle step's compute is not measured.
                outputs_done_ns = None;
                for (_, n) in wake.drain(..) {
                    let _ = n.notify();
                }
                if let Some(h) = last_sent.take() {
                    supervision.output_published(h.publish_wall_ns);
                }
                for (kind, slot) in FailsafeKind::ALL.into_iter().zip(failsafes.iter_mut()) {
                    if let Some(active) = slot.take() {
                        supervision.stage_failsafe(kind, active, k, now_wall);
                    }
                }
                last_run_wall = now_wall;
            }
            for (index, d) in drained.iter_mut().enumerate() {
                if let Some((published, received)) = d.take() {
                    metrics.record_hop(index, published, received);
                }
            }
            if !lockstep {
                supervision.drain(&self);
                if supervision.flight_over() {
                    break;
                }
            }
            supervision.heartbeat(now_wall, last_run.unwrap_or(0), status.steps_run);
            let tuned = metrics.tuning_revision != status.tuning_revision;
            if tuned || now_wall.saturating_sub(last_status_ns) >= STATUS_PERIOD_NS {
                last_status_ns = now_wall;
                status.tuning_revision = metrics.tuning_revision;
                status.failsafe_events = supervision.failsafe_events;
                publish_status(&mut status, &metrics, last_run.unwrap_or(0));
            }
            // After the step and its notifications: a bounded piece of a snapshot.
            telemetry.advance(&metrics, now_wall);
        }
        status.state = ProcessState::Stopping as u8;
        status.failsafe_events = supervision.failsafe_events;
        publish_status(&mut status, &metrics, last_run.unwrap_or(0));
        telemetry.publish(&metrics);
        // Give the launcher a moment to take the final samples before the node (and its
        // shared memory) goes away.
        signals::linger_for_supervisor(crate::source_loop::FINAL_LINGER);
        Ok(())
    }
}

/// What lockstep step `step` of `role` needs of its inputs under `health`.
struct StepNeeds<'a> {
    role: Role,
    schedule: &'a rtflight_laws::schedule::Schedule,
    health: &'a StackHealth,
    step: u64,
}

impl StepNeeds<'_> {
    /// The step whose sample `input` must carry: `None` if it need not wait for one (an
    /// unscheduled input, or a sample its producer did not publish: down, or silenced by a
    /// down trigger chain).
    fn required(&self, input: &dyn InputPort) -> Option<u64> {
        let topic = input.topic()?;
        let lag = match self.role.inputs().iter().find(|i| i.topic == topic) {
            Some(i) => i.lag,
            // Unscheduled topic of the same step (debug ground truth): the step itself.
            None if topic == rtflight_laws::schedule::Topic::GroundTruth => 0,
            None => return None,
        };
        self.schedule
            .required_step_with(topic, self.step, lag, self.health)
    }

    /// `true` if `input` carries the sample the step requires, and one is required.
    fn holds(&self, input: &dyn InputPort) -> bool {
        self.required(input)
            .is_some_and(|required| input.latest_step().is_some_and(|s| s >= required))
    }

    /// Readiness: every input carries (at least) the sample the schedule assigns to the
    /// step, unless it needs none.
    fn ready(&self, inputs: &[&dyn InputPort]) -> bool {
        inputs.iter().all(|input| {
            self.required(*input)
                .is_none_or(|required| input.latest_step().is_some_and(|s| s >= required))
        })
    }

    /// The inputs that keep the step waiting, each with the step it has and the one it needs.
    fn missing(&self, inputs: &[&dyn InputPort]) -> String {
        let missing: Vec<String> = inputs
            .iter()
            .filter(|input| !self.holds(**input))
            .filter_map(|input| {
                let required = self.required(*input)?;
                let has = input
                    .latest_step()
                    .map_or("none".to_owned(), |s| s.to_string());
                Some(format!(
                    "{} (has step {has}, needs {required})",
                    input.name()
                ))
            })
            .collect();
        missing.join(", ")
    }
}

/// Whether `consumer` is woken by what `producer` published at step `k`. Lockstep: only at
/// the steps its schedule runs it, and only by the last of the producers it waits for there
/// ([`Schedule::waking_producer`](rtflight_laws::schedule::Schedule::waking_producer)) — any
/// other wake-up only costs it a futile pass (the 400 Hz actuator behind the 800 Hz mixer, the
/// 20 Hz commander behind the 100 Hz position estimate, the attitude loop woken by the angular
/// velocity before the position loop's setpoint); with a role down, every consumer, as the
/// restart and idle-clocking paths expect. Real time: every consumer (it decides itself which
/// sample it runs on).
fn wakes_consumer(
    schedule: &rtflight_laws::schedule::Schedule,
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
    use super::{StepNeeds, add_wake_target, undeclared_input, wakes_consumer};
    use crate::process::InputPort;
    use rtflight_laws::faults::StackHealth;
    use rtflight_laws::schedule::{Rates, Role, Schedule, Topic};
    use rtflight_msg::Header;

    /// An input that holds the sample of `latest` (a step), if any.
    struct Held {
        topic: Option<Topic>,
        latest: Option<u64>,
    }

    impl InputPort for Held {
        fn drain(&self) -> Option<(Header, u64)> {
            None
        }
        fn has_unread(&self) -> bool {
            false
        }
        fn latest_step(&self) -> Option<u64> {
            self.latest
        }
        fn latest_header(&self) -> Option<Header> {
            None
        }
        fn latest_received_wall_ns(&self) -> Option<u64> {
            None
        }
        fn set_stale(&self, _: bool) -> bool {
            false
        }
        fn topic(&self) -> Option<Topic> {
            self.topic
        }
        fn name(&self) -> &'static str {
            self.topic.map_or("operator_command", Topic::name)
        }
        fn stale_events(&self) -> u64 {
            0
        }
        fn is_stale(&self) -> bool {
            false
        }
        fn rejected(&self) -> (u64, Option<rtflight_msg::UnknownByte>) {
            (0, None)
        }
    }

    fn held(topic: Topic, latest: Option<u64>) -> Held {
        Held {
            topic: Some(topic),
            latest,
        }
    }

    #[test]
    fn a_lockstep_step_knows_which_inputs_hold_what_it_needs_and_names_the_missing() {
        let s = Schedule::new(Rates::default()).unwrap();
        let up = StackHealth::all_up();
        let needs = |step| StepNeeds {
            role: Role::Attitude,
            schedule: &s,
            health: &up,
            step,
        };
        // At step 9 the commander's status of step 0 is current (20 Hz), the position
        // loop's setpoint of step 8 is needed (100 Hz), and the mixer's status of step 8
        // (lag 1).
        let status = held(Topic::VehicleStatus, Some(0));
        let old_setpoint = held(Topic::AttitudeSetpoint, Some(0));
        let setpoint = held(Topic::AttitudeSetpoint, Some(8));
        let allocator = held(Topic::AllocatorStatus, Some(8));
        let old_allocator = held(Topic::AllocatorStatus, Some(7));
        assert!(needs(9).holds(&status));
        assert!(!needs(9).holds(&old_setpoint));
        assert!(needs(9).holds(&setpoint));
        assert!(needs(9).holds(&allocator));
        assert!(!needs(9).holds(&old_allocator));
        // An input without a schedule is never held: it is always drained.
        let operator = Held {
            topic: None,
            latest: Some(9),
        };
        assert!(!needs(9).holds(&operator));
        assert!(needs(9).ready(&[&status, &setpoint, &allocator, &operator]));
        let waiting: [&dyn InputPort; 4] = [&status, &old_setpoint, &old_allocator, &operator];
        assert!(!needs(9).ready(&waiting));
        assert_eq!(
            needs(9).missing(&waiting),
            "attitude_setpoint (has step 0, needs 8), allocator_status (has step 7, needs 8)"
        );
        // Nothing received yet: named too.
        let none = held(Topic::AngularVelocity, None);
        assert_eq!(
            needs(9).missing(&[&none]),
            "angular_velocity (has step none, needs 9)"
        );
        // A sample its down producer never published is not waited for.
        let mut down = up;
        down.mark_down(Role::Position, 8);
        let degraded = StepNeeds {
            health: &down,
            ..needs(9)
        };
        assert!(degraded.ready(&[&old_setpoint]));
        assert_eq!(degraded.missing(&[&old_setpoint]), "");
    }

    #[test]
    fn in_lockstep_a_consumer_is_woken_only_at_the_steps_it_runs() {
        let s = Schedule::new(Rates::default()).unwrap();
        let up = StackHealth::all_up();
        // The 400 Hz actuator behind the 800 Hz mixer: every other step.
        assert!(wakes_consumer(
            &s,
            true,
            Role::Mixer,
            Role::Actuator,
            2,
            &up
        ));
        assert!(!wakes_consumer(
            &s,
            true,
            Role::Mixer,
            Role::Actuator,
            3,
            &up
        ));
        // The 800 Hz attitude loop: every step; the 20 Hz commander: every 40th.
        assert!(wakes_consumer(
            &s,
            true,
            Role::Estimator,
            Role::Attitude,
            3,
            &up
        ));
        assert!(!wakes_consumer(
            &s,
            true,
            Role::Estimator,
            Role::Commander,
            8,
            &up
        ));
        assert!(wakes_consumer(
            &s,
            true,
            Role::Estimator,
            Role::Commander,
            40,
            &up
        ));
        // At the position loop's steps the attitude loop waits for its setpoint: the
        // estimator's angular velocity does not wake it, the position loop does. The
        // commander's status never wakes the actuator: the mixer comes after it.
        assert!(!wakes_consumer(
            &s,
            true,
            Role::Estimator,
            Role::Attitude,
            8,
            &up
        ));
        assert!(wakes_consumer(
            &s,
            true,
            Role::Position,
            Role::Attitude,
            8,
            &up
        ));
        assert!(!wakes_consumer(
            &s,
            true,
            Role::Commander,
            Role::Actuator,
            40,
            &up
        ));
        assert!(wakes_consumer(
            &s,
            true,
            Role::Mixer,
            Role::Actuator,
            40,
            &up
        ));
        // With a role down, and in real time: always.
        let mut down = up;
        down.mark_down(Role::Position, 1);
        assert!(wakes_consumer(
            &s,
            true,
            Role::Mixer,
            Role::Actuator,
            3,
            &down
        ));
        assert!(wakes_consumer(
            &s,
            true,
            Role::Estimator,
            Role::Attitude,
            8,
            &down
        ));
        assert!(wakes_consumer(
            &s,
            false,
            Role::Mixer,
            Role::Actuator,
            3,
            &up
        ));
        assert!(wakes_consumer(
            &s,
            false,
            Role::Estimator,
            Role::Attitude,
            8,
            &up
        ));
    }

    #[test]
    fn a_stage_must_declare_every_input_the_schedule_gives_it() {
        let all =
            |r: Role| -> Vec<Option<Topic>> { r.inputs().iter().map(|i| Some(i.topic)).collect() };
        for role in Role::ALL {
            assert_eq!(undeclared_input(role, &all(role)), None, "{role}");
        }
        // The actuator without its vehicle status: named.
        assert_eq!(
            undeclared_input(Role::Actuator, &[Some(Topic::MotorCommands)]),
            Some(Topic::VehicleStatus)
        );
        // Extra inputs without a schedule (operator commands, tuning) are fine.
        let mut extra = all(Role::Attitude);
        extra.push(None);
        assert_eq!(undeclared_input(Role::Attitude, &extra), None);
    }

    #[test]
    fn a_step_wakes_its_highest_priority_consumer_first_and_each_once() {
        let config = rtflight_config::Config::embedded_default().expect("embedded config");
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
}
