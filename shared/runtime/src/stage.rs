//! A stage's pacer: its trigger input. The loop blocks on the stage's iceoryx2 wake-up
//! listener, notified by upstream publishers, drains the inputs (the trigger first), decides
//! the step to run (the trigger input's step, decimated by the schedule), and in lockstep
//! waits until every scheduled input of that step has arrived. In real-time mode an input
//! older than its deadline is withheld from the stage (its failsafe takes over) and counted;
//! in lockstep, while a role is down, the same happens by simulated time (faults.md §5). A
//! role with a timer of its own (the actuator) is also run when its trigger goes quiet.
//! Everything else — the order the step's outputs go out in, the wake-ups, progress,
//! heartbeat, status, telemetry — is the skeleton's (`crate::skeleton`).

use crate::clock::monotonic_ns;
use crate::error::{ProcessError, RunError, StartError};
use crate::ports::{Input, InputPort, Origin, Output};
use crate::process::{Mode, Process};
use crate::skeleton::{Choice, Chosen, Corruption, Flow, LoopCore, Pacer, linger, run_loop};
use crate::supervision::SupervisionView;
use crate::telemetry::LoopMetrics;
use rtflight_laws::faults::StackHealth;
use rtflight_laws::schedule::{Role, Schedule, Topic};
use rtflight_laws::stages::ArmingCheck;
use rtflight_msg::{FailsafeKind, ProcessState, Wake, Wire};
use std::ops::Deref;
use std::rc::Rc;
use std::time::Duration;

/// Longest a wait blocks before the loop checks for a stop request [ns].
const POLL_NS: u64 = 50_000_000;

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
    core: &'a mut LoopCore,
    failsafes: &'a mut [Option<bool>; FailsafeKind::COUNT],
}

impl StepContext<'_> {
    /// Publishes `value` on `output`. The step's outputs go out when it returns, in the
    /// step's publish order ([`Topic::publish_rank`]), and their consumers are woken then,
    /// before any of the loop's own work: a consumer never runs on a step's first output
    /// without the rest (the attitude loop woken by the angular velocity sees the attitude of
    /// the same step).
    pub fn publish<T: Wire>(&mut self, output: &Output<T>, value: &T::Value) {
        output.hold(self.origin, value);
    }

    /// Publishes `stage`'s state as a checkpoint if one is due (stateful stages call it after
    /// every step, after their outputs). In real time the step's outputs go out and their
    /// consumers are woken first: a checkpoint's serialisation never delays the chain.
    ///
    /// A chaos run's silent fault ([`rtflight_msg::FaultSignal::Corrupt`]) lands here: one
    /// bit of the state is flipped (through its checkpoint encoding) and the stage flies on.
    pub fn checkpoint<S: serde::Serialize + serde::de::DeserializeOwned>(&mut self, stage: &mut S) {
        self.core.deliver_now();
        let origin = self.origin;
        if let Some(writer) = self.core.checkpoint.as_mut() {
            if self.core.corrupt == Some(Corruption::State) {
                self.core.corrupt = None;
                match writer.corrupt(stage) {
                    Some(byte) => eprintln!(
                        "rtflight-{}: chaos: flipped a bit of byte {byte} of the state at step {}",
                        self.core.role, origin.step
                    ),
                    None => eprintln!(
                        "rtflight-{}: chaos: no bit of the state could be flipped",
                        self.core.role
                    ),
                }
            }
            writer.maybe_write(stage, origin, monotonic_ns());
        }
    }

    /// Records `value_ns` in the stage's own histogram `index` (of
    /// [`RunOptions::histograms`]).
    pub fn record(&mut self, index: usize, value_ns: u64) {
        self.core.metrics.record_extra(index, value_ns);
    }

    /// Reports that the stage applied the ground station's gain change `revision`.
    pub fn applied_tuning(&mut self, revision: u32) {
        self.core.metrics.tuning_revision = revision;
    }

    /// Reports whether the stage's `kind` failsafe is active after this step; the harness
    /// publishes each transition as an event.
    pub fn failsafe(&mut self, kind: FailsafeKind, active: bool) {
        self.failsafes[kind as usize] = Some(active);
    }

    /// Reports the process's failing arming check (or `Pass`): the heartbeat carries it to
    /// the supervisor, which hands it to the commander; a change goes out at once. It holds
    /// until reported otherwise.
    pub fn arming_check(&mut self, check: ArmingCheck) {
        self.core.supervision.set_arming_check(check);
    }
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

impl Process {
    /// Runs the stage loop until SIGTERM/SIGINT (or its supervisor's death ends the flight)
    /// over the inputs the stage declared ([`Process::input`]; every input the schedule
    /// gives the role among them); `step` runs the stage.
    pub fn run(
        self,
        options: RunOptions,
        step: impl FnMut(&mut StepContext),
    ) -> Result<(), ProcessError> {
        let inputs = self.ports.stage_inputs();
        let trigger = trigger_index(self.role, &inputs)?;
        self.activate()?;
        let ports = self.loop_ports()?;
        let wake_up = rtflight_msg::wake(self.node(), self.vehicle(), self.role)?;
        let names: Vec<&str> = inputs.iter().map(|i| i.name()).collect();
        let period_ns = self.schedule.role_period(self.role) * self.schedule.step_period_ns();
        let lockstep = self.mode == Mode::Lockstep;
        let metrics = LoopMetrics::new(period_ns, &names, self.role == Role::Actuator, !lockstep)
            .with_extra(options.histograms);
        let mut core = LoopCore::new(&self, ports, metrics);
        if let Err(e) = wake_up.follow_caller_scheduling() {
            eprintln!(
                "{}: warning: the wake-up alarm keeps its scheduling: {e}",
                self.name()
            );
        }
        core.status.state = ProcessState::Running as u8;
        let mut pacer = TriggerPacer::new(&self, &core, inputs, trigger, wake_up, options, step);
        run_loop(&mut core, &mut pacer)?;
        let step = pacer.last_run.unwrap_or(0);
        core.final_report(ProcessState::Stopping, step);
        linger();
        Ok(())
    }
}

/// The index of `role`'s trigger among the declared `inputs`; an error when the stage did
/// not declare an input its schedule gives it.
fn trigger_index(role: Role, inputs: &[Rc<dyn InputPort>]) -> Result<usize, StartError> {
    let declared: Vec<Option<Topic>> = inputs.iter().map(|i| i.topic()).collect();
    if let Some(topic) = undeclared_input(role, &declared) {
        return Err(StartError::UndeclaredInput { role, topic });
    }
    // Every role but the plant has a trigger among its scheduled inputs.
    let topic = role.trigger().ok_or(StartError::UndeclaredInput {
        role,
        topic: Topic::Imu,
    })?;
    declared
        .iter()
        .position(|t| *t == Some(topic))
        .ok_or(StartError::UndeclaredInput { role, topic })
}

/// The first input the schedule gives `role` that is not among the `declared` topics: a
/// stage that forgot one would read `None` from it for ever.
fn undeclared_input(role: Role, declared: &[Option<Topic>]) -> Option<Topic> {
    role.inputs()
        .iter()
        .map(|s| s.topic)
        .find(|t| !declared.contains(&Some(*t)))
}

/// A stage's pacer: its trigger input, decimated by the schedule.
struct TriggerPacer<'p, F> {
    p: &'p Process,
    step: F,
    options: RunOptions,
    inputs: Vec<Rc<dyn InputPort>>,
    trigger: usize,
    /// The inputs whose publishers wake this stage (a fed-back input waits for the next
    /// wake-up).
    waking: Vec<usize>,
    wake_up: Wake,
    busy_poll: bool,
    wait_ns: u64,
    lockstep_timeout_ns: u64,
    stale_periods: u32,
    /// Real time: an input older than this is stale [ns], per input.
    stale_limits: Vec<u64>,
    /// What was said of each input's staleness.
    reported_stale: Vec<bool>,
    /// (publish, receive) wall times of the samples drained this pass, recorded after the
    /// step's wake-ups.
    drained: Vec<Option<(u64, u64)>>,
    failsafes: [Option<bool>; FailsafeKind::COUNT],
    /// Lockstep with an active standby in the stack: readiness counts replicas.
    replicas_in_stack: bool,
    /// Then, the progress of each role it takes an input from: a replica that finished a
    /// step without a sample will not send it.
    producer_progress: Vec<(Role, Input<rtflight_msg::Progress>)>,
    candidate: Option<(u64, bool, Origin)>,
    last_run: Option<u64>,
    last_run_wall: u64,
    waiting_since: Option<u64>,
    stall_reported: bool,
    now_wall: u64,
}

impl<'p, F: FnMut(&mut StepContext)> TriggerPacer<'p, F> {
    fn new(
        p: &'p Process,
        core: &LoopCore,
        inputs: Vec<Rc<dyn InputPort>>,
        trigger: usize,
        wake_up: Wake,
        options: RunOptions,
        step: F,
    ) -> Self {
        let schedule = &p.schedule;
        let stale_periods = p.config.runtime.stale_periods;
        let stale_limits = inputs
            .iter()
            .map(|i| {
                let topic_period = i.topic().map_or(1, |t| schedule.topic_period(t));
                u64::from(stale_periods) * topic_period * schedule.step_period_ns()
            })
            .collect();
        let waking = (0..inputs.len())
            .filter(|&i| inputs[i].topic().is_some_and(|t| t.wakes(p.role)))
            .collect();
        let lockstep = p.mode == Mode::Lockstep;
        let replicas_in_stack = lockstep && p.config.any_active_standby();
        let mut producer_progress: Vec<(Role, Input<rtflight_msg::Progress>)> = Vec::new();
        if replicas_in_stack {
            for input in &inputs {
                input.check_replicas();
                let Some(producer) = input.topic().map(Topic::producer) else {
                    continue;
                };
                if producer == Role::Plant || producer_progress.iter().any(|(r, _)| *r == producer)
                {
                    continue;
                }
                match p
                    .ports
                    .subscribe_on(&rtflight_msg::progress_suffix(producer))
                {
                    Ok(sub) => producer_progress.push((producer, sub)),
                    Err(e) => eprintln!(
                        "{}: warning: no progress of rtflight-{producer}: a replica's skipped sample would stall the step: {e}",
                        p.name()
                    ),
                }
            }
        }
        Self {
            p,
            step,
            options,
            trigger,
            waking,
            wake_up,
            busy_poll: p.config.placement(p.role).busy_poll,
            wait_ns: POLL_NS.min(core.supervision.tick_ns()),
            lockstep_timeout_ns: u64::from(p.config.runtime.lockstep_timeout_ms) * 1_000_000,
            stale_periods,
            stale_limits,
            reported_stale: vec![false; inputs.len()],
            drained: vec![None; inputs.len()],
            inputs,
            failsafes: [None; FailsafeKind::COUNT],
            replicas_in_stack,
            producer_progress,
            candidate: None,
            // Lockstep: a warm restart (an active standby joining) runs from the step after
            // its checkpoint's; the trigger's last sample, handed over on connection, is
            // that step's or older.
            last_run: if lockstep {
                p.restored_step.get()
            } else {
                None
            },
            last_run_wall: monotonic_ns(),
            waiting_since: None,
            stall_reported: false,
            now_wall: 0,
        }
    }

    /// The step a real-time loop may run: its trigger's, when it starts a new period of the
    /// role.
    fn realtime_candidate(&self) -> Option<(u64, bool, Origin)> {
        let trigger = &self.inputs[self.trigger];
        let (k, header) = (trigger.latest_step()?, trigger.latest_header()?);
        let period = self.p.schedule.role_period(self.p.role);
        self.last_run
            .is_none_or(|last| k / period > last / period)
            .then_some((k, false, Origin::from_header(k, &header)))
    }

    /// Lockstep: `true` when every input holds what step `k` needs; after the lockstep
    /// timeout of waiting, says once which inputs keep it waiting.
    fn lockstep_ready(&mut self, core: &mut LoopCore, k: u64) -> bool {
        let supervisor = self.replicated_producers(core);
        let needs = StepNeeds {
            role: self.p.role,
            schedule: &self.p.schedule,
            health: &core.health,
            step: k,
            supervisor: supervisor.as_ref(),
            progress: &self.producer_progress,
        };
        for (_, p) in &self.producer_progress {
            p.drain();
        }
        if needs.ready(&self.inputs) {
            return true;
        }
        let since = *self.waiting_since.get_or_insert(self.now_wall);
        if self.now_wall.saturating_sub(since) > self.lockstep_timeout_ns && !self.stall_reported {
            self.stall_reported = true;
            core.status.lockstep_stalls += 1;
            eprintln!(
                "{}: lockstep: step {k} has waited {} ms for its inputs: {}",
                self.p.name(),
                (self.now_wall - since) / 1_000_000,
                needs.missing(&self.inputs)
            );
        }
        false
    }

    /// Lockstep, with an active standby in the stack: the supervisor's state, which says
    /// which producers run two replicas.
    fn replicated_producers(&self, core: &LoopCore) -> Option<rtflight_msg::SupervisorState> {
        self.replicas_in_stack
            .then(|| core.supervision.supervisor_state())
            .flatten()
    }

    /// Real time: the idle step of a role with a timer of its own whose trigger went quiet.
    fn idle_step(&self, lockstep: bool) -> Option<Chosen> {
        let idle = self.options.idle_after?;
        (!lockstep && self.now_wall.saturating_sub(self.last_run_wall) >= idle.as_nanos() as u64)
            .then(|| {
                let k = self.last_run.unwrap_or(0);
                Chosen {
                    step: k,
                    // No sensor sample originates an idle step's outputs: they carry the
                    // time they are made (a log shows them where they happened).
                    origin: Origin {
                        step: k,
                        timestamp_ns: self.now_wall,
                        ..Origin::default()
                    },
                    now_ns: self.now_wall,
                    idle: true,
                }
            })
    }
}

impl<F: FnMut(&mut StepContext)> Pacer for TriggerPacer<'_, F> {
    fn wait(&mut self, core: &mut LoopCore) -> Result<Flow, RunError> {
        if self.busy_poll {
            let _ = self.wake_up.listener().try_wait(|_| {});
            return Ok(Flow::Continue);
        }
        let timeout = self
            .options
            .idle_after
            .filter(|_| !core.lockstep)
            .map_or(self.wait_ns, |d| (d.as_nanos() as u64).min(self.wait_ns));
        // Every pass drains the inputs and the supervision ports. It looks for those whose
        // publishers wake it: a fed-back input waits for the next wake-up.
        let (inputs, waking, supervision) = (&self.inputs, &self.waking, &core.supervision);
        self.wake_up.wait(Duration::from_nanos(timeout), || {
            waking.iter().any(|&i| inputs[i].has_unread()) || supervision.has_unread()
        });
        Ok(Flow::Continue)
    }

    fn drain(&mut self, core: &mut LoopCore) -> Flow {
        // The trigger first (the hop it ends is the chain's): it decides the step.
        self.drained[self.trigger] = self.inputs[self.trigger]
            .drain()
            .map(|(h, received)| (h.publish_wall_ns, received));
        // Lockstep decides the step from the stack health; real time reads supervision
        // after the step, off the chain's path (one wake-up later is soon enough there).
        if core.lockstep {
            core.drain_supervision(&self.p.ports);
            if core.supervision.flight_over() {
                return Flow::Stop;
            }
        }
        core.health = core.supervision.health();
        self.candidate = if core.lockstep {
            lockstep_candidate(
                self.p.role,
                &self.p.schedule,
                self.inputs[self.trigger].as_ref(),
                &core.health,
                core.supervision.health_step(),
                self.last_run,
            )
        } else {
            self.realtime_candidate()
        };
        // Then the other inputs. In lockstep with every role up, an input that holds the
        // sample the candidate step needs has nothing newer waiting: its producer's next
        // sample comes after this role has run the step (the barrier and the causal order),
        // so it is left undrained, an empty receive saved.
        let holds_for = self
            .candidate
            .filter(|_| core.lockstep && !core.health.any_down())
            .map(|(k, _, _)| k);
        let supervisor = self.replicated_producers(core);
        for (index, input) in self.inputs.iter().enumerate() {
            if index == self.trigger {
                continue;
            }
            let held = holds_for.is_some_and(|step| {
                StepNeeds {
                    role: self.p.role,
                    schedule: &self.p.schedule,
                    health: &core.health,
                    step,
                    supervisor: supervisor.as_ref(),
                    progress: &self.producer_progress,
                }
                .holds(input.as_ref())
            });
            self.drained[index] = if held {
                None
            } else {
                input
                    .drain()
                    .map(|(h, received)| (h.publish_wall_ns, received))
            };
        }
        self.now_wall = monotonic_ns();
        if !core.lockstep {
            core.metrics.stale_inputs +=
                mark_stale(&self.inputs, &self.stale_limits, self.now_wall);
        }
        Flow::Continue
    }

    fn choose(&mut self, core: &mut LoopCore) -> Result<Choice, RunError> {
        if let Some((k, idle, origin)) = self.candidate
            && (!core.lockstep || self.lockstep_ready(core, k))
        {
            self.waiting_since = None;
            self.stall_reported = false;
            return Ok(Choice::Step(Chosen {
                step: k,
                origin,
                now_ns: if core.lockstep {
                    origin.timestamp_ns
                } else {
                    self.now_wall
                },
                idle,
            }));
        }
        Ok(self
            .idle_step(core.lockstep)
            .map_or(Choice::Nothing, Choice::Step))
    }

    fn step(&mut self, core: &mut LoopCore, chosen: &Chosen) -> Result<Flow, RunError> {
        if core.lockstep {
            core.metrics.stale_inputs += mark_stale_by_step(
                &self.p.schedule,
                &self.inputs,
                chosen.step,
                self.stale_periods,
            );
        }
        core.supervision.input_transitions(
            &self.inputs,
            &mut self.reported_stale,
            chosen.step,
            chosen.now_ns,
        );
        core.supervision
            .replica_transitions(&self.inputs, chosen.now_ns);
        if crate::signals::take_corrupt_request() {
            core.corrupt = Some(if self.p.role.keeps_state() {
                Corruption::State
            } else {
                Corruption::Output
            });
        }
        let mut ctx = StepContext {
            step: chosen.step,
            origin: chosen.origin,
            now_ns: chosen.now_ns,
            idle: chosen.idle,
            supervision: core.supervision.view(),
            core,
            failsafes: &mut self.failsafes,
        };
        (self.step)(&mut ctx);
        Ok(Flow::Continue)
    }

    fn measure(&mut self, core: &mut LoopCore, chosen: &Chosen, started: u64, done: u64) {
        let sent = core.last_sent.take();
        if let Some(h) = sent {
            core.supervision.output_published(h.publish_wall_ns);
        }
        for (kind, slot) in FailsafeKind::ALL.into_iter().zip(self.failsafes.iter_mut()) {
            if let Some(active) = slot.take() {
                core.supervision
                    .stage_failsafe(kind, active, chosen.step, chosen.now_ns);
            }
        }
        let woken_by_timer = chosen.idle && !core.lockstep;
        if woken_by_timer {
            // An idle step's compute is not measured, nor is it a step of the schedule.
            self.last_run_wall = self.now_wall;
            return;
        }
        // Measurement after the wake-ups: it is not on the chain's path.
        core.metrics.record_step(started, done);
        for (index, input) in self.inputs.iter().enumerate() {
            if let Some(h) = input.latest_header() {
                core.metrics.record_age(index, h.publish_wall_ns, started);
            }
        }
        if self.p.role == Role::Actuator
            && !chosen.idle
            && let Some(h) = sent
        {
            core.metrics.record_chain(&h.chain_ns);
        }
        self.last_run = Some(chosen.step);
        self.last_run_wall = monotonic_ns();
        core.status.steps_run += 1;
    }

    fn bookkeeping(&mut self, core: &mut LoopCore) -> Flow {
        for (index, d) in self.drained.iter_mut().enumerate() {
            if let Some((published, received)) = d.take() {
                core.metrics.record_hop(index, published, received);
            }
        }
        if !core.lockstep {
            core.drain_supervision(&self.p.ports);
            if core.supervision.flight_over() {
                return Flow::Stop;
            }
        }
        let last = self.last_run.unwrap_or(0);
        core.heartbeat(self.now_wall, last);
        core.count_rejected(self.p.name(), &self.inputs);
        let tuned = core.metrics.tuning_revision != core.status.tuning_revision;
        core.status_if_due(self.now_wall, last, tuned);
        // After the step and its notifications: a bounded piece of a snapshot.
        core.advance_telemetry(self.now_wall);
        Flow::Continue
    }
}

/// Marks every scheduled input whose latest sample is older than its limit as stale (its
/// samples are then withheld from the stage) and returns how many became stale now. One-shot
/// inputs without a schedule (operator commands) never go stale.
pub fn mark_stale<I: Deref<Target = dyn InputPort>>(
    inputs: &[I],
    limits_ns: &[u64],
    now_ns: u64,
) -> u64 {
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
fn mark_stale_by_step<I: Deref<Target = dyn InputPort>>(
    schedule: &Schedule,
    inputs: &[I],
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
            .is_some_and(|s| schedule.stale_at(topic, s, step, stale_periods));
        if input.set_stale(stale) {
            newly += 1;
        }
    }
    newly
}

/// The step a lockstep loop may run next, and whether it is clocked by the step (idle).
fn lockstep_candidate(
    role: Role,
    schedule: &Schedule,
    trigger: &dyn InputPort,
    health: &StackHealth,
    health_step: Option<u64>,
    last_run: Option<u64>,
) -> Option<(u64, bool, Origin)> {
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

/// What lockstep step `step` of `role` needs of its inputs under `health`.
struct StepNeeds<'a> {
    role: Role,
    schedule: &'a Schedule,
    health: &'a StackHealth,
    step: u64,
    /// The supervisor's state: a producer with an active standby up must have sent the
    /// step's sample from both replicas.
    supervisor: Option<&'a rtflight_msg::SupervisorState>,
    /// The lockstep progress of each producer (with an active standby in the stack).
    progress: &'a [(Role, Input<rtflight_msg::Progress>)],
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
            None if topic == Topic::GroundTruth => 0,
            None => return None,
        };
        self.schedule
            .required_step_with(topic, self.step, lag, self.health)
    }

    /// `true` if `input` has the sample of step `required`: from each replica of its producer
    /// when that has an active standby up. Lockstep then runs a consumer only once both
    /// replicas have run the step, so neither can meet a sample of a step it has not run
    /// (a fed-back input read one step late: the consumer's output of the step, woken by the
    /// faster replica, would be there for the slower one).
    fn carries(&self, input: &dyn InputPort, required: u64) -> bool {
        if input.latest_step().is_none_or(|s| s < required) {
            return false;
        }
        let entry = match (self.supervisor, input.topic()) {
            (Some(state), Some(topic)) => *state.role(topic.producer()),
            _ => return true,
        };
        let progress = self
            .progress
            .iter()
            .find(|(r, _)| Some(*r) == input.topic().map(Topic::producer))
            .map(|(_, p)| p);
        match entry.running_pids() {
            [Some(current), Some(standby)] => [current, standby].iter().all(|pid| {
                if !entry.owes(*pid, required)
                    || input.newest_step_of(*pid).is_some_and(|s| s >= required)
                {
                    return true;
                }
                // Done with the step and no copy: it will not come (a silent fault made the
                // replica skip it). A divergence; the step goes on with the other's. The
                // progress went out after the step's samples: one sent meanwhile is in the
                // input's queue now.
                let done = progress
                    .and_then(|p| p.newest_step_of(*pid))
                    .is_some_and(|s| s >= required);
                if !done {
                    return false;
                }
                input.drain();
                if input.newest_step_of(*pid).is_some_and(|s| s >= required) {
                    return true;
                }
                input.note_missing_copy(required);
                true
            }),
            _ => true,
        }
    }

    /// `true` if `input` carries the sample the step requires, and one is required.
    fn holds(&self, input: &dyn InputPort) -> bool {
        self.required(input)
            .is_some_and(|required| self.carries(input, required))
    }

    /// Readiness: every input carries (at least) the sample the schedule assigns to the
    /// step, unless it needs none.
    fn ready<I: Deref<Target = dyn InputPort>>(&self, inputs: &[I]) -> bool {
        inputs.iter().all(|input| {
            self.required(&**input)
                .is_none_or(|required| self.carries(&**input, required))
        })
    }

    /// The inputs that keep the step waiting, each with the step it has and the one it needs.
    fn missing<I: Deref<Target = dyn InputPort>>(&self, inputs: &[I]) -> String {
        let missing: Vec<String> = inputs
            .iter()
            .filter(|input| !self.holds(&***input))
            .filter_map(|input| {
                let required = self.required(&**input)?;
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
