//! The source harness: the loop of whatever feeds the stack its sensors — the built-in plant,
//! or the simulator bridge that takes the plant's place. Lockstep: publish the sensors of
//! step k, wait until every role the schedule runs at k has reported progress for k (PX4's
//! `lockstep_wait_for_components`), then advance with the latest actuator outputs. Real time:
//! a source with its own clock (the plant) steps on absolute deadlines (`clock_nanosleep`
//! TIMER_ABSTIME) with whatever actuator output has arrived, as hardware would; a source on
//! an outside clock (a simulator) steps when the outside world does, and hands on the
//! actuator's answer to each step as soon as it is there (at most a period later).
//!
//! A source implements [`Source`]; ports, readiness, the start, the barrier, status,
//! telemetry, supervision and shutdown are all here, as the stage harness has them for a
//! stage.

use crate::clock::{max_rss_kib, monotonic_ns, process_cpu_time_ns, sleep_until_ns};
use crate::lockstep_faults::LockstepFaults;
use crate::logger_gate::LoggerGate;
use crate::process::{Input, InputPort, Mode, Origin, Output, Process, StartError};
use crate::signals;
use crate::supervision::SupervisionPorts;
use crate::telemetry::{LoopMetrics, TelemetryOutput};
use crate::trajectory::TrajectoryWriter;
use rtflight_laws::model::SensorReadings;
use rtflight_laws::schedule::Role;
use rtflight_laws::sim::FlightRecorder;
use rtflight_laws::stages::{ActuatorOutputs, GroundTruth};
use rtflight_msg as msg;
use rtflight_msg::{Header, ProcessState, ProcessStatus};
use std::time::Duration;

const POLL: Duration = Duration::from_millis(50);
const STATUS_PERIOD_NS: u64 = 100_000_000;

struct Ports {
    imu: Output<msg::Imu>,
    baro: Output<msg::Baro>,
    mag: Output<msg::Mag>,
    gps: Output<msg::Gps>,
    truth: Output<msg::GroundTruth>,
    status: Output<ProcessStatus>,
}

/// One step of a source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceStep {
    /// The sensor readings of the step.
    pub sensors: SensorReadings,
    /// Ground truth, when the source knows it.
    pub truth: Option<GroundTruth>,
    /// Steps of the source's clock that passed unread before this one (real time, an outside
    /// clock): the step number moves on by as many, as the plant's does for missed deadlines.
    pub skipped_steps: u64,
}

/// What feeds the stack: it samples a step, and advances past it with the actuator's
/// outputs. Errors end the run with the message.
pub trait Source {
    /// `true` when the source steps on an outside clock (a simulator's): the harness never
    /// sleeps to a deadline, [`sample`](Self::sample) waits for the outside world instead.
    fn external_clock(&self) -> bool;

    /// The readings of step `k`; `None` when the source has ended (its simulator went away).
    /// A source that waits calls `alive` at least every 50 ms and gives up waiting when it
    /// returns `false` (a stop was requested).
    fn sample(
        &mut self,
        k: u64,
        alive: &mut dyn FnMut() -> bool,
    ) -> Result<Option<SourceStep>, String>;

    /// Advances past step `k` with the latest actuator outputs, `age_steps` old.
    fn advance(
        &mut self,
        k: u64,
        actuator: Option<&ActuatorOutputs>,
        age_steps: u64,
    ) -> Result<(), String>;

    /// Called once the run is over (to report).
    fn finish(&mut self) {}
}

impl Ports {
    /// Publishes the step's samples; returns how many could not be sent.
    fn publish(&self, origin: Origin, out: &SourceStep) -> u64 {
        let mut failed = 0;
        let mut count = |sent: Option<Header>| failed += u64::from(sent.is_none());
        if let Some(t) = &out.truth {
            count(self.truth.send(origin, t));
        }
        if let Some(b) = &out.sensors.baro {
            count(self.baro.send(origin, b));
        }
        if let Some(m) = &out.sensors.mag {
            count(self.mag.send(origin, m));
        }
        if let Some(g) = &out.sensors.gps {
            count(self.gps.send(origin, g));
        }
        // The IMU last: its wake-up tells the estimator the whole step is there.
        count(self.imu.send(origin, &out.sensors.imu));
        self.imu.notify();
        failed
    }
}

/// Runs `source` until the mission completes (or the step limit, or the source ends), then
/// reports and waits for the stop signal.
pub fn run_source(process: Process, source: &mut dyn Source) -> Result<(), StartError> {
    let p = &process;
    let ports = Ports {
        imu: p.output()?,
        baro: p.output()?,
        mag: p.output()?,
        gps: p.output()?,
        truth: p.output()?,
        status: p.output_on(&msg::status_suffix(Role::Plant))?,
    };
    let actuator: Input<msg::ActuatorOutputs> = p.subscribe()?;
    let vehicle_status: Input<msg::VehicleStatus> = p.subscribe()?;
    let go: Input<msg::Go> = p.subscribe()?;
    let progress: Vec<(Role, Input<msg::Progress>)> = Role::CAUSAL_ORDER
        .iter()
        .map(|r| {
            Ok((
                *r,
                p.subscribe_on::<msg::Progress>(&msg::progress_suffix(*r))?,
            ))
        })
        .collect::<Result<_, msg::IpcError>>()?;
    let peers: Vec<Input<ProcessStatus>> = Role::CAUSAL_ORDER
        .iter()
        .map(|r| p.subscribe_on::<ProcessStatus>(&msg::status_suffix(*r)))
        .collect::<Result<_, _>>()?;
    let wake_up = msg::wake(p.node(), p.vehicle(), Role::Plant)?;
    // Wakes at least once per heartbeat interval (the plant's liveness), 10 ms by default.
    let wait_timeout = POLL.min(Duration::from_nanos(
        (p.config
            .supervision(Role::Plant)
            .hang_timeout_ns(p.schedule.step_period_ns())
            / 5)
        .max(1_000_000),
    ));
    // Each wait looks first for what its loop takes (see `Wake::wait`).
    let wait = |timeout: Duration, pending: &dyn Fn() -> bool| {
        wake_up.wait(timeout.min(wait_timeout), pending);
    };
    let mut writer = match p.args.stack.truth_csv() {
        Some(path) => Some(
            TrajectoryWriter::create_with_period(
                path,
                p.mode == Mode::Lockstep,
                p.schedule.step_period_ns(),
            )
            .map_err(StartError::Other)?,
        ),
        None => None,
    };

    let realtime = p.mode == Mode::Realtime;
    let mut supervision = SupervisionPorts::new(p, p.schedule.step_period_ns())?;
    let mut metrics = LoopMetrics::new(
        p.schedule.step_period_ns(),
        &["actuator_outputs"],
        false,
        realtime,
    );
    let mut telemetry = TelemetryOutput::new(p.node(), p.vehicle(), p.role)?;
    let mut status = ProcessStatus::new(ProcessState::Ready);
    p.become_ready();
    if let Err(e) = wake_up.follow_caller_scheduling() {
        eprintln!(
            "{}: warning: the wake-up alarm keeps its scheduling: {e}",
            p.name()
        );
    }
    status.rt_applied = p.rt().bits();
    status.lockstep = p.mode == Mode::Lockstep;
    let mut recorder = FlightRecorder::default();
    // Every port is opened before the plant says it is ready.
    let mut faults = if realtime {
        None
    } else {
        Some(LockstepFaults::new(p)?)
    };
    let mut logger_gate = if realtime {
        None
    } else {
        Some(LoggerGate::new(
            p,
            u64::from(p.config.runtime.lockstep_timeout_ms) * 1_000_000,
        )?)
    };
    let publish_status = |status: &mut ProcessStatus, recorder: &FlightRecorder, step: u64| {
        status.cpu_time_ns = process_cpu_time_ns();
        status.max_rss_kib = max_rss_kib();
        status.sim_time_ns = p.schedule.time_ns(step);
        status.max_tilt_rad = recorder.max_tilt;
        status.max_altitude_m = recorder.max_altitude;
        if let Some(t) = recorder.last {
            status.position = [t.position.x, t.position.y, t.position.z];
            status.on_ground = t.on_ground;
        }
        ports.status.send(
            Origin {
                step,
                ..Origin::default()
            },
            status,
        );
    };
    publish_status(&mut status, &recorder, 0);

    // Start: on the launcher's go, or (by hand) once every other role is ready. The status
    // goes out every 100 ms meanwhile, so late subscribers (rtflight top) see the plant.
    let mut last_ready_ns = monotonic_ns();
    status.phases_ns = p.phases.get();
    let (max_steps, plan) = loop {
        supervision.drain(p);
        if signals::stop_requested() || supervision.flight_over() {
            return Ok(());
        }
        let now = monotonic_ns();
        supervision.heartbeat(now, 0, 0);
        if now - last_ready_ns >= STATUS_PERIOD_NS {
            last_ready_ns = now;
            publish_status(&mut status, &recorder, 0);
        }
        go.drain();
        if let Some(g) = go.latest_received() {
            let max = if g.value.max_steps == 0 {
                u64::MAX
            } else {
                g.value.max_steps
            };
            break (max, g.value);
        }
        if p.args.autostart {
            peers.iter().for_each(|s| {
                s.drain();
            });
            if peers.iter().all(|s| s.latest_received().is_some()) {
                let limit = p.args.duration.map_or(u64::MAX, |d| {
                    (d * f64::from(p.schedule.rates().physics_hz)) as u64
                });
                break (limit, msg::GoCommand::new(0));
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    status.state = ProcessState::Running as u8;
    if realtime && plan.fault_count > 0 {
        return Err(StartError::Other(
            "a fault plan is for lockstep runs; real-time faults are injected by the supervisor"
                .to_owned(),
        ));
    }
    if let Some(f) = faults.as_mut() {
        f.set_plan(plan);
    }

    let period = p.schedule.step_period_ns();
    let lockstep_timeout_ns = u64::from(p.config.runtime.lockstep_timeout_ms) * 1_000_000;
    let mut last_status_ns = monotonic_ns();
    let t0 = monotonic_ns();
    let mut k = 0u64;
    let mut compute_before_wait = 0u64;
    loop {
        supervision.heartbeat(monotonic_ns(), k, status.steps_run);
        if let Some(f) = faults.as_mut() {
            supervision.drain(p);
            if !f.before_step(p, k, &mut supervision) {
                break;
            }
        }
        if let Some(gate) = logger_gate.as_mut() {
            let steps_run = status.steps_run;
            gate.hold(p, k, &mut supervision, |s| {
                s.heartbeat(monotonic_ns(), k, steps_run);
            });
        }
        // Sample and publish step k.
        let step_start = monotonic_ns();
        let steps_run = status.steps_run;
        let sampled = source
            .sample(k, &mut || {
                supervision.heartbeat(monotonic_ns(), k, steps_run);
                !signals::stop_requested()
            })
            .map_err(StartError::Other)?;
        let Some(out) = sampled else {
            if !signals::stop_requested() {
                eprintln!("{}: the source ended at step {k}", p.name());
            }
            status.state = ProcessState::Finished as u8;
            break;
        };
        k += out.skipped_steps;
        let wall = monotonic_ns();
        let stamp = if p.mode == Mode::Lockstep {
            p.schedule.time_ns(k)
        } else {
            wall
        };
        metrics.failed_sends += ports.publish(
            Origin {
                step: k,
                timestamp_ns: stamp,
                wall_ns: wall,
                chain_ns: [0; 4],
            },
            &out,
        );
        // An outside clock: the time spent waiting for the simulator is not compute.
        if !source.external_clock() {
            compute_before_wait += monotonic_ns().saturating_sub(step_start);
        }
        if let Some(truth) = &out.truth {
            recorder.observe(truth);
            if let Some(w) = writer.as_mut() {
                w.push_waiting(k, truth, || {
                    supervision.heartbeat(monotonic_ns(), k, status.steps_run);
                });
            }
        }
        status.steps_run += 1;

        match p.mode {
            Mode::Lockstep => {
                // Barrier: every role due at k has finished k.
                let mut waited_since = None;
                loop {
                    if signals::stop_requested() {
                        break;
                    }
                    let health = faults.as_ref().map(|f| *f.health()).unwrap_or_default();
                    let done = progress.iter().all(|(role, input)| {
                        input.drain();
                        !p.schedule.runs_with(*role, k, &health)
                            || input.latest_step().is_some_and(|s| s >= k)
                    });
                    if done {
                        break;
                    }
                    let now = monotonic_ns();
                    supervision.drain(p);
                    supervision.heartbeat(now, k, status.steps_run);
                    if let Some(f) = faults.as_mut()
                        && f.during_barrier(k)
                    {
                        continue;
                    }
                    let since = *waited_since.get_or_insert(now);
                    if now - since > lockstep_timeout_ns && status.lockstep_stalls < u64::MAX {
                        let missing: Vec<&str> = progress
                            .iter()
                            .filter(|(r, i)| {
                                p.schedule.runs_with(*r, k, &health)
                                    && i.latest_step().is_none_or(|s| s < k)
                            })
                            .map(|(r, _)| r.name())
                            .collect();
                        eprintln!(
                            "rtflight-plant: lockstep: step {k} still waits for {}",
                            missing.join(", ")
                        );
                        status.lockstep_stalls += 1;
                        waited_since = Some(now);
                    }
                    wait(wait_timeout, &|| {
                        progress.iter().any(|(_, input)| input.has_unread())
                            || supervision.has_unread()
                    });
                }
            }
            Mode::Realtime => {
                if source.external_clock() {
                    supervision.drain(p);
                    supervision.heartbeat(monotonic_ns(), k, status.steps_run);
                    if supervision.flight_over() {
                        status.state = ProcessState::Finished as u8;
                        break;
                    }
                    // The simulator paces the run: hand on the actuator's answer to step k as
                    // soon as it is there (at most a period later; at once on a step the
                    // actuator does not run at), then wait for its next step in `sample`.
                    let until = monotonic_ns() + period;
                    while p.schedule.runs(Role::Actuator, k)
                        && actuator.latest_step().is_none_or(|s| s < k)
                        && monotonic_ns() < until
                        && !signals::stop_requested()
                    {
                        let left = until.saturating_sub(monotonic_ns());
                        wait(Duration::from_nanos(left), &|| actuator.has_unread());
                        if let Some((header, received)) = actuator.drain() {
                            metrics.record_hop(0, header.publish_wall_ns, received);
                        }
                    }
                    status.missed_deadlines = metrics.missed_deadlines;
                } else {
                    let deadline = t0 + (k + 1) * period;
                    while !sleep_until_ns(deadline) && !signals::stop_requested() {}
                    let woke = monotonic_ns();
                    metrics.record_wake(deadline, woke);
                    // Woken a whole period (or more) late: time went on without us, as it does for
                    // hardware. Integrate the physics of the missed periods (their sensor samples
                    // are lost, as an IMU's would be) and resume on the current deadline, instead
                    // of a burst of catch-up steps (cyclictest also skips missed cycles).
                    let missed = woke.saturating_sub(deadline) / period;
                    for _ in 0..missed {
                        actuator.drain();
                        let age = actuator.latest_step().map_or(0, |s| k.saturating_sub(s));
                        source
                            .advance(k, actuator.latest_received().map(|a| a.value).as_ref(), age)
                            .map_err(StartError::Other)?;
                        k += 1;
                        let lost = source
                            .sample(k, &mut || !signals::stop_requested())
                            .map_err(StartError::Other)?;
                        if let Some(truth) = lost.and_then(|l| l.truth) {
                            recorder.observe(&truth);
                            if let Some(w) = writer.as_mut() {
                                w.push(k, &truth);
                            }
                        }
                    }
                    status.missed_deadlines = metrics.missed_deadlines;
                    // Supervision after the deadline: between the IMU sample and the sleep it
                    // would delay the chain, which runs below the plant's priority and so
                    // starts only once the plant sleeps.
                    supervision.drain(p);
                    supervision.heartbeat(monotonic_ns(), k, status.steps_run);
                    if supervision.flight_over() {
                        status.state = ProcessState::Finished as u8;
                        break;
                    }
                }
            }
        }
        if signals::stop_requested() {
            break;
        }
        let woke = monotonic_ns();
        if let Some((header, received)) = actuator.drain() {
            metrics.record_hop(0, header.publish_wall_ns, received);
        }
        vehicle_status.drain();
        if woke - last_status_ns >= STATUS_PERIOD_NS {
            last_status_ns = woke;
            status.overruns = metrics.overruns;
            publish_status(&mut status, &recorder, k);
            if let Some(w) = &writer {
                metrics.dropped_rows = w.dropped();
            }
        }
        let completed = vehicle_status
            .latest_received()
            .is_some_and(|s| s.value.mission_completed);
        if completed || k + 1 >= max_steps {
            status.state = ProcessState::Finished as u8;
            break;
        }
        if let Some(h) = actuator.latest_header() {
            metrics.record_age(0, h.publish_wall_ns, woke);
        }
        let age = actuator.latest_step().map_or(0, |s| k.saturating_sub(s));
        source
            .advance(k, actuator.latest_received().map(|a| a.value).as_ref(), age)
            .map_err(StartError::Other)?;
        let compute = compute_before_wait + monotonic_ns().saturating_sub(woke);
        metrics.record_compute(0, compute);
        compute_before_wait = 0;
        // After the step: a bounded piece of a telemetry snapshot.
        telemetry.advance(&metrics, woke);
        k += 1;
    }
    source.finish();
    if let Some(line) = logger_gate.as_ref().and_then(LoggerGate::summary) {
        eprintln!("{}: {line}", p.name());
    }
    if let Some(w) = writer.take() {
        metrics.dropped_rows = w.dropped();
        w.finish().map_err(StartError::Other)?;
    }
    status.overruns = metrics.overruns;
    publish_status(&mut status, &recorder, k);
    telemetry.publish(&metrics);
    // Stay up (publishing the final status) until told to stop, or until the flight is over
    // without a supervisor to say so.
    while !signals::stop_requested() {
        supervision.drain(p);
        supervision.heartbeat(monotonic_ns(), k, status.steps_run);
        if signals::orphaned() {
            break;
        }
        std::thread::sleep(POLL.min(Duration::from_nanos(supervision.tick_ns())));
    }
    status.state = ProcessState::Stopping as u8;
    publish_status(&mut status, &recorder, k);
    telemetry.publish(&metrics);
    // Give the launcher a moment to take the final samples before the node (and its
    // shared memory) goes away.
    signals::linger_for_supervisor(FINAL_LINGER);
    Ok(())
}

/// How long a stopping process keeps its services up after its final status and telemetry.
pub const FINAL_LINGER: Duration = Duration::from_millis(100);
