//! The loop every stage process runs — PX4's module `Run()` written once (style.md §5): block
//! on one iceoryx2 WaitSet woken by upstream publishers, drain the inputs, decide the step to
//! run (the trigger input's step, decimated by sample time), and in lockstep wait until every
//! scheduled input of that step has arrived; then run the stage, publish, wake the consumers
//! and report lockstep progress. In real-time mode an input older than its deadline is
//! withheld from the stage (its failsafe takes over) and counted. Every loop is measured
//! ([`crate::telemetry`]): hop latency and age of each input, compute time, period jitter,
//! and at the actuator the end-to-end chain.

use crate::clock::{max_rss_kib, monotonic_ns, process_cpu_time_ns};
use crate::process::{InputPort, Mode, Origin, Output, Process, StartError};
use crate::signals;
use crate::telemetry::{LoopMetrics, TelemetryOutput};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use rtflight_laws::schedule::Role;
use rtflight_msg::{Header, ProcessState, ProcessStatus, Progress, Wire};
use std::rc::Rc;
use std::time::Duration;

/// Longest a wait blocks before the loop checks for a stop request [ns].
const POLL_NS: u64 = 50_000_000;
/// Status publication period (wall) [ns].
pub const STATUS_PERIOD_NS: u64 = 100_000_000;

/// What the stage sees of the step it runs.
pub struct StepContext<'a> {
    /// Physics step being run.
    pub step: u64,
    /// Where the trigger sample came from (copied into every header published).
    pub origin: Origin,
    /// The stage's clock now [ns]: the step's time in lockstep, CLOCK_MONOTONIC in real time.
    pub now_ns: u64,
    /// `true` when called because the trigger went quiet (real-time mode only), not because a
    /// new trigger sample arrived.
    pub idle: bool,
    wake: &'a mut Vec<Rc<Notifier<ipc::Service>>>,
    failed_sends: &'a mut u64,
    last_sent: &'a mut Option<Header>,
}

impl StepContext<'_> {
    /// Publishes `value` on `output`; its consumers are woken after the step.
    pub fn publish<T: Wire>(&mut self, output: &Output<T>, value: &T::Value) {
        match output.send(self.origin, value) {
            Some(h) => *self.last_sent = Some(h),
            None => *self.failed_sends += 1,
        }
        for n in output.wake_targets() {
            if !self.wake.iter().any(|w| Rc::ptr_eq(w, n)) {
                self.wake.push(n.clone());
            }
        }
    }
}

/// Options of the stage loop.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Real-time mode: call the stage with `idle = true` when no trigger arrived for this long
    /// (the actuator uses it to fail safe on stale motor commands).
    pub idle_after: Option<Duration>,
}

/// Marks every input whose latest sample is older than its limit as stale (its samples are
/// then withheld from the stage) and returns how many became stale now.
pub fn mark_stale(inputs: &[&dyn InputPort], limits_ns: &[u64], now_ns: u64) -> u64 {
    let mut newly = 0;
    for (input, limit) in inputs.iter().zip(limits_ns) {
        let stale = input
            .latest_received_wall_ns()
            .is_some_and(|t| now_ns.saturating_sub(t) > *limit);
        if input.set_stale(stale) {
            newly += 1;
        }
    }
    newly
}

impl Process {
    /// Runs the stage loop until SIGTERM/SIGINT. `inputs` are every subscription the stage
    /// reads (the trigger among them); `step` runs the stage.
    pub fn run(
        self,
        inputs: &[&dyn InputPort],
        options: RunOptions,
        mut step: impl FnMut(&mut StepContext),
    ) -> Result<(), StartError> {
        let role = self.role;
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
        let listener = rtflight_msg::wake_listener(&self.node, self.vehicle(), role)?;
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| StartError::Other(format!("create WaitSet: {e:?}")))?;
        let _guard = waitset
            .attach_notification(&listener)
            .map_err(|e| StartError::Other(format!("attach listener to WaitSet: {e:?}")))?;
        let progress = self.output_on::<Progress>(&rtflight_msg::progress_suffix(role))?;
        let plant_wake = self.notifier(Role::Plant)?;
        let status_out = self.output_on::<ProcessStatus>(&rtflight_msg::status_suffix(role))?;
        let mut telemetry = TelemetryOutput::new(&self)?;

        let lockstep = self.mode == Mode::Lockstep;
        let period_ns = self.schedule.role_period(role) * self.schedule.step_period_ns();
        let names: Vec<&str> = inputs.iter().map(|i| i.name()).collect();
        let mut metrics = LoopMetrics::new(period_ns, &names, role == Role::Actuator, !lockstep);
        let stale_limits: Vec<u64> = inputs
            .iter()
            .map(|i| {
                let topic_period = i.topic().map_or(1, |t| self.schedule.topic_period(t));
                u64::from(self.config.runtime.stale_periods)
                    * topic_period
                    * self.schedule.step_period_ns()
            })
            .collect();
        let lockstep_timeout_ns = u64::from(self.config.runtime.lockstep_timeout_ms) * 1_000_000;
        let busy_poll = self.config.placement(role).busy_poll;

        let mut status = ProcessStatus::new(ProcessState::Ready);
        status.rt_applied = self.rt.bits();
        status.lockstep = lockstep;
        let publish_status = |status: &mut ProcessStatus, metrics: &LoopMetrics, last_step: u64| {
            status.cpu_time_ns = process_cpu_time_ns();
            status.max_rss_kib = max_rss_kib();
            status.overruns = metrics.overruns;
            status.stale_inputs = metrics.stale_inputs;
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
        let mut wake: Vec<Rc<Notifier<ipc::Service>>> = Vec::with_capacity(8);
        let mut failed_sends = 0u64;
        let mut last_sent: Option<Header> = None;
        status.state = ProcessState::Running as u8;

        while !signals::stop_requested() {
            if busy_poll {
                let _ = listener.try_wait(|_| {});
            } else {
                let timeout = options
                    .idle_after
                    .filter(|_| !lockstep)
                    .map_or(POLL_NS, |d| (d.as_nanos() as u64).min(POLL_NS));
                let _ = waitset.wait_and_process_once_with_timeout(
                    |_| {
                        // Consume the event, or the WaitSet wakes again at once (iceoryx2 #1680).
                        let _ = listener.try_wait(|_| {});
                        CallbackProgression::Continue
                    },
                    Duration::from_nanos(timeout),
                );
            }
            for (index, input) in inputs.iter().enumerate() {
                if let Some((header, received)) = input.drain() {
                    metrics.record_hop(index, header.publish_wall_ns, received);
                }
            }
            let now_wall = monotonic_ns();
            if !lockstep {
                metrics.stale_inputs += mark_stale(inputs, &stale_limits, now_wall);
            }

            let trigger = inputs[trigger_index];
            let mut ran = false;
            if let (Some(k), Some(header)) = (trigger.latest_step(), trigger.latest_header()) {
                let p = self.schedule.role_period(role);
                let due = last_run.is_none_or(|last| k / p > last / p);
                if due && (!lockstep || self.inputs_ready(inputs, k)) {
                    waiting_since = None;
                    stall_reported = false;
                    let origin = Origin {
                        step: k,
                        timestamp_ns: header.origin_timestamp_ns,
                        wall_ns: header.origin_wall_ns,
                        chain_ns: header.chain_ns,
                    };
                    let now_ns = if lockstep {
                        header.origin_timestamp_ns
                    } else {
                        now_wall
                    };
                    let start = monotonic_ns();
                    for (index, input) in inputs.iter().enumerate() {
                        if let Some(h) = input.latest_header() {
                            metrics.record_age(index, h.publish_wall_ns, start);
                        }
                    }
                    {
                        let mut ctx = StepContext {
                            step: k,
                            origin,
                            now_ns,
                            idle: false,
                            wake: &mut wake,
                            failed_sends: &mut failed_sends,
                            last_sent: &mut last_sent,
                        };
                        step(&mut ctx);
                    }
                    metrics.record_step(start, monotonic_ns());
                    if role == Role::Actuator
                        && let Some(h) = last_sent.take()
                    {
                        metrics.record_chain(&h.chain_ns);
                    }
                    // Lockstep: progress goes out before the consumers are woken, so when the
                    // last role of the step runs, every role before it has reported; only that
                    // last role wakes the plant (one wake-up per step instead of one per role).
                    if lockstep {
                        progress.send(origin, &());
                    }
                    for n in wake.drain(..) {
                        let _ = n.notify();
                    }
                    if lockstep && self.last_role_of_step(k) {
                        let _ = plant_wake.notify();
                    }
                    last_run = Some(k);
                    last_run_wall = monotonic_ns();
                    status.steps_run += 1;
                    ran = true;
                } else if due && lockstep {
                    let since = *waiting_since.get_or_insert(now_wall);
                    if now_wall.saturating_sub(since) > lockstep_timeout_ns && !stall_reported {
                        stall_reported = true;
                        status.lockstep_stalls += 1;
                        eprintln!(
                            "{}: lockstep: step {k} has waited {} ms for its inputs",
                            self.name(),
                            (now_wall - since) / 1_000_000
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
                let mut ctx = StepContext {
                    step: k,
                    origin: Origin {
                        step: k,
                        ..Origin::default()
                    },
                    now_ns: now_wall,
                    idle: true,
                    wake: &mut wake,
                    failed_sends: &mut failed_sends,
                    last_sent: &mut last_sent,
                };
                step(&mut ctx);
                last_sent = None;
                for n in wake.drain(..) {
                    let _ = n.notify();
                }
                last_run_wall = now_wall;
            }
            if now_wall.saturating_sub(last_status_ns) >= STATUS_PERIOD_NS {
                last_status_ns = now_wall;
                publish_status(&mut status, &metrics, last_run.unwrap_or(0));
                telemetry.maybe_publish(&metrics, now_wall);
            }
        }
        status.state = ProcessState::Stopping as u8;
        publish_status(&mut status, &metrics, last_run.unwrap_or(0));
        telemetry.publish(&metrics);
        // Give the launcher a moment to take the final samples before the node (and its
        // shared memory) goes away.
        std::thread::sleep(crate::plant_loop::FINAL_LINGER);
        Ok(())
    }

    /// `true` if this role is the last, in causal order, that the schedule runs at step `k`.
    /// Every other role running at `k` feeds it (directly or through others), so its progress
    /// implies theirs.
    fn last_role_of_step(&self, k: u64) -> bool {
        Role::CAUSAL_ORDER
            .iter()
            .rev()
            .find(|r| self.schedule.runs(**r, k))
            == Some(&self.role)
    }

    /// Lockstep readiness: every scheduled input carries (at least) the sample the schedule
    /// assigns to step `k`.
    fn inputs_ready(&self, inputs: &[&dyn InputPort], k: u64) -> bool {
        let role_inputs = self.role.inputs();
        inputs.iter().all(|input| {
            let Some(topic) = input.topic() else {
                return true;
            };
            let lag = match role_inputs.iter().find(|i| i.topic == topic) {
                Some(i) => i.lag,
                // Unscheduled topic of the same step (debug ground truth): the step itself.
                None if topic == rtflight_laws::schedule::Topic::GroundTruth => 0,
                None => return true,
            };
            match self.schedule.required_step(topic, k, lag) {
                None => true,
                Some(required) => input.latest_step().is_some_and(|s| s >= required),
            }
        })
    }
}
