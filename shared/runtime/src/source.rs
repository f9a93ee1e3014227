//! A source's pacer: whatever feeds the stack its sensors — the built-in plant, or the
//! simulator bridge that takes the plant's place. Lockstep: the source takes step k once
//! every role the schedule ran at k − 1 has reported progress for it (the barrier, PX4's
//! `lockstep_wait_for_components`). Real time: a source with its own clock (the plant) takes
//! step k on its absolute deadline (`clock_nanosleep` TIMER_ABSTIME) with whatever actuator
//! output has arrived, as hardware would; a source on an outside clock (a simulator) steps
//! when the outside world does, and hands on the actuator's answer to each step as soon as it
//! is there (at most a period later). A step of a source is: the world advances past step
//! k − 1 with the latest actuator outputs, then its sensors are sampled at k.
//!
//! A source implements [`Source`]; ports, readiness, the start, the barrier, status,
//! telemetry, supervision and shutdown are the harness's, as they are for a stage.

use crate::clock::{monotonic_ns, sleep_until_ns};
use crate::error::{RunError, SourceError};
use crate::lockstep_faults::{LockstepFaults, StandbyPlan};
use crate::logger_gate::LoggerGate;
use crate::ports::{Input, InputPort, Origin, Output};
use crate::process::{Mode, Process};
use crate::signals;
use crate::skeleton::{Choice, Chosen, Flow, LoopCore, Pacer, linger, run_loop};
use crate::telemetry::LoopMetrics;
use crate::trajectory::TrajectoryWriter;
use rtflight_laws::model::SensorReadings;
use rtflight_laws::model::sensor_faults::{ActiveFaults, Failure, FaultySensor};
use rtflight_laws::schedule::Role;
use rtflight_laws::sim::FlightRecorder;
use rtflight_laws::stages::{ActuatorOutputs, ArmingCheck, GroundTruth};
use rtflight_msg as msg;
use rtflight_msg::{FailsafeKind, GoCommand, ProcessState, ProcessStatus};
use std::time::Duration;

/// Longest one wait blocks before the loop looks at its supervision [ns].
const POLL: Duration = Duration::from_millis(50);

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
    /// When the sensors sampled, on CLOCK_MONOTONIC, if the source knows (a board's sample
    /// time mapped onto ours): real-time headers then carry it as the origin, so latencies
    /// are measured from the moment the sensor sampled. `None`: when the source read it.
    pub sampled_wall_ns: Option<u64>,
    /// The sensor faults the source injects at this step (the built-in plant's; none for
    /// the others).
    pub faults: ActiveFaults,
}

/// What feeds the stack: it samples a step, and advances past it with the actuator's
/// outputs. Errors end the run with the message.
pub trait Source {
    /// `true` when the source steps on an outside clock (a simulator's): the harness never
    /// sleeps to a deadline, [`sample`](Self::sample) waits for the outside world instead.
    fn external_clock(&self) -> bool;

    /// The readings of step `k`; `None` when the source has ended (its simulator went away).
    /// A source that waits calls `alive` at least every 50 ms with its current arming check
    /// (a board that went quiet fails one), and gives up waiting when it returns `false` (a
    /// stop was requested).
    fn sample(
        &mut self,
        k: u64,
        alive: &mut dyn FnMut(ArmingCheck) -> bool,
    ) -> Result<Option<SourceStep>, SourceError>;

    /// The source's arming check after a step (the sensors' rates, clock and GPS; the
    /// output board it drives). The plant and a simulator have none to fail.
    fn arming_check(&mut self) -> ArmingCheck {
        ArmingCheck::Pass
    }

    /// Advances past step `k` with the latest actuator outputs, `age_steps` old.
    fn advance(
        &mut self,
        k: u64,
        actuator: Option<&ActuatorOutputs>,
        age_steps: u64,
    ) -> Result<(), SourceError>;

    /// Starts `failure` on `sensor`'s `instance` (from 1; 0 every one) at step `k` for
    /// `duration_steps` (0: until ended): a live injection (`rtflight inject`,
    /// MAV_CMD_INJECT_FAILURE). `false` when the source cannot fail its sensors (only the
    /// built-in plant can).
    fn inject(
        &mut self,
        _k: u64,
        _sensor: FaultySensor,
        _instance: u8,
        _failure: Failure,
        _duration_steps: u64,
    ) -> bool {
        false
    }

    /// Called once the run is over (to report).
    fn finish(&mut self) {}
}

/// The source's sensor outputs; what they publish goes out in the step's publish order (the
/// IMU last: its wake-up tells the estimator the whole step is there).
struct SensorOutputs {
    imu: Output<msg::Imu>,
    baro: Output<msg::Baro>,
    mag: Output<msg::Mag>,
    gps: Output<msg::Gps>,
    truth: Output<msg::GroundTruth>,
}

impl SensorOutputs {
    fn open(p: &Process) -> Result<Self, msg::IpcError> {
        Ok(Self {
            imu: p.output()?,
            baro: p.output()?,
            mag: p.output()?,
            gps: p.output()?,
            truth: p.output()?,
        })
    }

    /// Holds the step's samples for the harness to send.
    fn hold(&self, origin: Origin, out: &SourceStep) {
        if let Some(t) = &out.truth {
            self.truth.hold(origin, t);
        }
        if let Some(b) = &out.sensors.baro {
            self.baro.hold(origin, b);
        }
        if let Some(m) = &out.sensors.mag {
            self.mag.hold(origin, m);
        }
        if let Some(g) = &out.sensors.gps {
            self.gps.hold(origin, g);
        }
        self.imu.hold(origin, &out.sensors.imu);
    }
}

/// How the source is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pace {
    /// Lockstep: the barrier of the previous step.
    Barrier,
    /// Real time on the source's own clock: absolute deadlines.
    Deadline,
    /// Real time on an outside clock: the simulator's steps.
    OutsideClock,
}

/// Runs `source` until the mission completes (or the step limit, or the source ends), then
/// reports and waits for the stop signal.
pub fn run_source(process: Process, source: &mut dyn Source) -> Result<(), crate::ProcessError> {
    let p = &process;
    let sensors = SensorOutputs::open(p)?;
    let actuator: Input<msg::ActuatorOutputs> = p.ports.subscribe()?;
    let vehicle_status: Input<msg::VehicleStatus> = p.ports.subscribe()?;
    let go: Input<msg::Go> = p.ports.subscribe()?;
    let fault_requests = msg::subscriber::<msg::SensorFaultRequest>(
        p.node(),
        p.vehicle(),
        <msg::SensorFaultRequest as msg::Wire>::NAME,
    )?;
    let faults_applied = msg::publisher::<msg::SensorFaultRequest>(
        p.node(),
        p.vehicle(),
        msg::SENSOR_FAULT_APPLIED,
    )?;
    let progress = Role::CAUSAL_ORDER
        .iter()
        .map(|r| Ok((*r, p.ports.subscribe_on(&msg::progress_suffix(*r))?)))
        .collect::<Result<Vec<_>, msg::IpcError>>()?;
    let peers = Role::CAUSAL_ORDER
        .iter()
        .map(|r| p.ports.subscribe_on(&msg::status_suffix(*r)))
        .collect::<Result<Vec<Input<ProcessStatus>>, _>>()?;
    let wake_up = msg::wake(p.node(), p.vehicle(), Role::Plant)?;
    let writer = match p.args.stack.truth_csv() {
        Some(path) => Some(TrajectoryWriter::create_with_period(
            path,
            p.mode == Mode::Lockstep,
            p.schedule.step_period_ns(),
        )?),
        None => None,
    };
    let realtime = p.mode == Mode::Realtime;
    let metrics = LoopMetrics::new(
        p.schedule.step_period_ns(),
        &["actuator_outputs"],
        false,
        realtime,
    );
    let mut core = LoopCore::new(p, p.loop_ports()?, metrics);
    if let Err(e) = wake_up.follow_caller_scheduling() {
        eprintln!(
            "{}: warning: the wake-up alarm keeps its scheduling: {e}",
            p.name()
        );
    }
    // Every port is opened before the plant says it is ready.
    let faults = if realtime {
        None
    } else {
        Some(LockstepFaults::new(&p.ports, standby_plan(p))?)
    };
    let logger_gate = if realtime {
        None
    } else {
        Some(LoggerGate::new(
            &p.ports,
            u64::from(p.config.runtime.lockstep_timeout_ms) * 1_000_000,
        )?)
    };
    let pace = match (realtime, source.external_clock()) {
        (false, _) => Pace::Barrier,
        (true, false) => Pace::Deadline,
        (true, true) => Pace::OutsideClock,
    };
    let mut pacer = SourcePacer {
        p,
        source,
        pace,
        sensors,
        actuator,
        vehicle_status,
        fault_requests,
        faults_applied,
        progress,
        wake_up,
        writer,
        faults,
        logger_gate,
        recorder: FlightRecorder::default(),
        wait_timeout: heartbeat_wait(p),
        max_steps: 0,
        k: 0,
        t0: 0,
        waited_ns: 0,
        woke_ns: 0,
        finished: false,
        truth: None,
        last_step: 0,
    };
    let Some(plan) = pacer.wait_for_go(&mut core, &go, &peers) else {
        return Ok(());
    };
    pacer.start(&mut core, plan)?;
    run_loop(&mut core, &mut pacer)?;
    pacer.finish(&mut core)?;
    Ok(())
}

/// How long a wait of the plant may block: at least once per heartbeat interval (its
/// liveness), 10 ms by default.
fn heartbeat_wait(p: &Process) -> Duration {
    POLL.min(Duration::from_nanos(
        (p.config
            .supervision(Role::Plant)
            .hang_timeout_ns(p.schedule.step_period_ns())
            / 5)
        .max(1_000_000),
    ))
}

/// The source's loop state.
struct SourcePacer<'p, 's> {
    p: &'p Process,
    source: &'s mut dyn Source,
    pace: Pace,
    sensors: SensorOutputs,
    actuator: Input<msg::ActuatorOutputs>,
    vehicle_status: Input<msg::VehicleStatus>,
    /// Live sensor-fault requests (a queue).
    fault_requests: msg::Sub<msg::SensorFaultRequest>,
    /// Each request applied, given back to whoever asked.
    faults_applied: msg::Pub<msg::SensorFaultRequest>,
    progress: Vec<(Role, Input<msg::Progress>)>,
    wake_up: msg::Wake,
    writer: Option<TrajectoryWriter>,
    faults: Option<LockstepFaults>,
    logger_gate: Option<LoggerGate>,
    recorder: FlightRecorder,
    wait_timeout: Duration,
    max_steps: u64,
    /// The step about to be taken.
    k: u64,
    /// The first step's wall time [ns] (deadlines count from it).
    t0: u64,
    /// Wall time the step spent waiting for an outside clock (not compute) [ns].
    waited_ns: u64,
    /// When the pacer woke for the step [ns].
    woke_ns: u64,
    /// The flight is over (mission completed, step limit, the source ended).
    finished: bool,
    /// The ground truth of the step taken, for its bookkeeping after the wake-ups.
    truth: Option<GroundTruth>,
    /// The step the status names: the last one taken (or the one the source ended at).
    last_step: u64,
}

impl SourcePacer<'_, '_> {
    /// Hands the live sensor-fault requests that arrived to the source, from step `k` on; a
    /// request with an unknown byte, or one the source cannot serve, is said and dropped.
    fn take_fault_requests(&mut self, k: u64) {
        while let Ok(Some(sample)) = self.fault_requests.receive() {
            let request: &msg::SensorFaultRequest = &sample;
            let (Ok(sensor), Ok(failure)) = (request.faulty_sensor(), request.failure_type())
            else {
                eprintln!(
                    "{}: a sensor-fault request names no sensor or failure: dropped",
                    self.p.name()
                );
                continue;
            };
            let steps = (u64::from(request.duration_ms) * 1_000_000)
                .div_ceil(self.p.schedule.step_period_ns().max(1));
            if self
                .source
                .inject(k, sensor, request.instance, failure, steps)
            {
                let header = msg::Header {
                    step: k,
                    origin_timestamp_ns: self.p.schedule.time_ns(k),
                    ..msg::Header::default()
                };
                let applied = *request;
                if let Err(e) = msg::send(&self.faults_applied, header, &applied) {
                    eprintln!(
                        "{}: cannot acknowledge a sensor fault: {e:?}",
                        self.p.name()
                    );
                }
            } else {
                eprintln!(
                    "{}: this source cannot fail its {sensor}: only the built-in plant injects sensor faults",
                    self.p.name()
                );
            }
        }
    }

    /// Before the flight: the status goes out every 100 ms (so late subscribers, `rtflight
    /// top`, see the plant) until the launcher's go, or (by hand, `--autostart`) until every
    /// other role is ready. `None`: stopped meanwhile.
    fn wait_for_go(
        &mut self,
        core: &mut LoopCore,
        go: &Input<msg::Go>,
        peers: &[Input<ProcessStatus>],
    ) -> Option<GoCommand> {
        loop {
            core.drain_supervision(&self.p.ports);
            if signals::stop_requested() || core.supervision.flight_over() {
                return None;
            }
            let now = monotonic_ns();
            core.heartbeat(now, 0);
            core.status_if_due(now, 0, false);
            go.drain();
            if let Some(g) = go.latest_received() {
                self.max_steps = if g.value.max_steps == 0 {
                    u64::MAX
                } else {
                    g.value.max_steps
                };
                return Some(g.value);
            }
            if self.p.args.autostart {
                peers.iter().for_each(|s| {
                    s.drain();
                });
                if peers.iter().all(|s| s.latest_received().is_some()) {
                    self.max_steps = self.p.args.duration.map_or(u64::MAX, |d| {
                        (d * f64::from(self.p.schedule.rates().physics_hz)) as u64
                    });
                    return Some(GoCommand::new(0));
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The flight starts with `plan` (a lockstep fault plan, if any).
    fn start(&mut self, core: &mut LoopCore, plan: GoCommand) -> Result<(), RunError> {
        core.status.state = ProcessState::Running as u8;
        match self.faults.as_mut() {
            Some(f) => f.set_plan(plan),
            None if plan.fault_count > 0 => return Err(RunError::FaultPlanInRealTime),
            None => {}
        }
        self.t0 = monotonic_ns();
        Ok(())
    }

    /// Lockstep: waits until every role due at `k` has finished `k`.
    fn barrier(&mut self, core: &mut LoopCore, k: u64) {
        let lockstep_timeout_ns = u64::from(self.p.config.runtime.lockstep_timeout_ms) * 1_000_000;
        let mut waited_since = None;
        // Which roles run two replicas is the supervisor's latest word: taken before every
        // look, or the barrier could let a step go on behind a replica it does not know of.
        let replicas = self.p.config.any_active_standby();
        while !signals::stop_requested() {
            if replicas {
                core.drain_supervision(&self.p.ports);
            }
            let health = self
                .faults
                .as_ref()
                .map(|f| *f.health())
                .unwrap_or_default();
            let schedule = &self.p.schedule;
            let supervisor = core.supervision.supervisor_state();
            let done = self.progress.iter().all(|(role, input)| {
                input.drain();
                !schedule.runs_with(*role, k, &health)
                    || replicas_done(supervisor.as_ref(), *role, input, k)
            });
            if done {
                return;
            }
            let now = monotonic_ns();
            core.drain_supervision(&self.p.ports);
            core.heartbeat(now, k);
            if let Some(f) = self.faults.as_mut()
                && f.during_barrier(k)
            {
                continue;
            }
            let since = *waited_since.get_or_insert(now);
            if now - since > lockstep_timeout_ns {
                let missing: Vec<&str> = self
                    .progress
                    .iter()
                    .filter(|(r, i)| {
                        schedule.runs_with(*r, k, &health) && i.latest_step().is_none_or(|s| s < k)
                    })
                    .map(|(r, _)| r.name())
                    .collect();
                eprintln!(
                    "rtflight-plant: lockstep: step {k} still waits for {}",
                    missing.join(", ")
                );
                core.status.lockstep_stalls += 1;
                waited_since = Some(now);
            }
            let (progress, supervision) = (&self.progress, &core.supervision);
            self.wake_up.wait(self.wait_timeout, || {
                progress.iter().any(|(_, input)| input.has_unread()) || supervision.has_unread()
            });
        }
    }

    /// Real time, an outside clock: hands on the actuator's answer to step `k` as soon as it
    /// is there (at most a period later; at once on a step the actuator does not run at).
    fn await_answer(&mut self, core: &mut LoopCore, k: u64) {
        let until = monotonic_ns() + self.p.schedule.step_period_ns();
        while self.p.schedule.runs(Role::Actuator, k)
            && self.actuator.latest_step().is_none_or(|s| s < k)
            && monotonic_ns() < until
            && !signals::stop_requested()
        {
            let left = Duration::from_nanos(until.saturating_sub(monotonic_ns()));
            let actuator = &self.actuator;
            self.wake_up
                .wait(left.min(self.wait_timeout), || actuator.has_unread());
            if let Some((header, received)) = self.actuator.drain() {
                core.metrics.record_hop(0, header.publish_wall_ns, received);
            }
        }
    }

    /// Real time, the source's own clock: sleeps to the deadline of step `k`. Woken a whole
    /// period (or more) late, time went on without us, as it does for hardware: the physics
    /// of the missed periods is integrated (their sensor samples are lost, as an IMU's would
    /// be) and the loop resumes on the current deadline, instead of a burst of catch-up
    /// steps (cyclictest also skips missed cycles).
    fn deadline(&mut self, core: &mut LoopCore) -> Result<(), RunError> {
        let period = self.p.schedule.step_period_ns();
        let deadline = self.t0 + self.k * period;
        while !sleep_until_ns(deadline) && !signals::stop_requested() {}
        let woke = monotonic_ns();
        core.metrics.record_wake(deadline, woke);
        let missed = woke.saturating_sub(deadline) / period;
        for _ in 0..missed {
            self.actuator.drain();
            self.advance(self.k - 1)?;
            let lost = self
                .source
                .sample(self.k, &mut |_| !signals::stop_requested())?;
            if let Some(truth) = lost.and_then(|l| l.truth) {
                self.recorder.observe(&truth);
                if let Some(w) = self.writer.as_mut() {
                    w.push(self.k, &truth);
                }
            }
            self.k += 1;
        }
        Ok(())
    }

    /// The world advances past step `k` with the latest actuator outputs.
    fn advance(&mut self, k: u64) -> Result<(), SourceError> {
        let age = self
            .actuator
            .latest_step()
            .map_or(0, |s| k.saturating_sub(s));
        let outputs = self.actuator.latest_received().map(|a| a.value);
        self.source.advance(k, outputs.as_ref(), age)
    }

    /// The plant's figures in its status.
    fn fill_status(&self, core: &mut LoopCore) {
        let s = &mut core.status;
        s.sim_time_ns = self.p.schedule.time_ns(self.last_step);
        s.max_tilt_rad = self.recorder.max_tilt;
        s.max_altitude_m = self.recorder.max_altitude;
        if let Some(t) = self.recorder.last {
            s.position = [t.position.x, t.position.y, t.position.z];
            s.on_ground = t.on_ground;
        }
        if let Some(w) = &self.writer {
            core.metrics.dropped_rows = w.dropped();
        }
    }

    /// The end of the run: the source's report, the CSV closed, the final status; then the
    /// plant stays up (publishing its final status) until told to stop, or until the flight
    /// is over without a supervisor to say so.
    fn finish(&mut self, core: &mut LoopCore) -> Result<(), RunError> {
        self.source.finish();
        if let Some(line) = self.logger_gate.as_ref().and_then(LoggerGate::summary) {
            eprintln!("{}: {line}", self.p.name());
        }
        if let Some(w) = self.writer.take() {
            core.metrics.dropped_rows = w.dropped();
            w.finish()?;
        }
        self.fill_status(core);
        let last = self.last_step;
        let state = if self.finished {
            ProcessState::Finished
        } else {
            ProcessState::Running
        };
        core.final_report(state, last);
        while !signals::stop_requested() {
            core.drain_supervision(&self.p.ports);
            core.heartbeat(monotonic_ns(), last);
            if signals::orphaned() {
                break;
            }
            std::thread::sleep(POLL.min(Duration::from_nanos(core.supervision.tick_ns())));
        }
        core.final_report(ProcessState::Stopping, last);
        linger();
        Ok(())
    }
}

impl Pacer for SourcePacer<'_, '_> {
    fn wait(&mut self, core: &mut LoopCore) -> Result<Flow, RunError> {
        let k = self.k;
        core.heartbeat(monotonic_ns(), k);
        if k == 0 {
            self.woke_ns = monotonic_ns();
            return Ok(Flow::Continue);
        }
        match self.pace {
            Pace::Barrier => self.barrier(core, k - 1),
            Pace::OutsideClock => self.await_answer(core, k - 1),
            Pace::Deadline => self.deadline(core)?,
        }
        self.woke_ns = monotonic_ns();
        if self.pace != Pace::Barrier {
            // Supervision after the deadline: between the IMU sample and the sleep it would
            // delay the chain, which runs below the plant's priority and so starts only once
            // the plant sleeps.
            core.drain_supervision(&self.p.ports);
            core.heartbeat(monotonic_ns(), k);
            if core.supervision.flight_over() {
                self.finished = true;
                return Ok(Flow::Stop);
            }
        }
        Ok(Flow::Continue)
    }

    fn drain(&mut self, core: &mut LoopCore) -> Flow {
        if let Some((header, received)) = self.actuator.drain() {
            core.metrics.record_hop(0, header.publish_wall_ns, received);
        }
        self.vehicle_status.drain();
        if let Some(h) = self.actuator.latest_header() {
            core.metrics.record_age(0, h.publish_wall_ns, self.woke_ns);
        }
        Flow::Continue
    }

    fn choose(&mut self, core: &mut LoopCore) -> Result<Choice, RunError> {
        // A repeated mission is flown again after each landing: only the step limit ends it.
        let completed = !self.p.args.stack.repeat_mission
            && self
                .vehicle_status
                .latest_received()
                .is_some_and(|s| s.value.mission_completed);
        if completed || self.k >= self.max_steps {
            self.finished = true;
            return Ok(Choice::Stop);
        }
        let k = self.k;
        if let Some(f) = self.faults.as_mut() {
            core.drain_supervision(&self.p.ports);
            if !f.before_step(&self.p.ports, k, &mut core.supervision) {
                return Ok(Choice::Stop);
            }
            core.health = *f.health();
        }
        if let Some(gate) = self.logger_gate.as_mut() {
            let steps_run = core.status.steps_run;
            gate.hold(&self.p.ports, k, &mut core.supervision, |s| {
                s.heartbeat(monotonic_ns(), k, steps_run);
            });
        }
        Ok(Choice::Step(Chosen {
            step: k,
            origin: Origin::default(),
            now_ns: 0,
            idle: false,
        }))
    }

    fn step(&mut self, core: &mut LoopCore, chosen: &Chosen) -> Result<Flow, RunError> {
        let k = chosen.step;
        if k > 0 {
            self.advance(k - 1)?;
        }
        self.take_fault_requests(k);
        let steps_run = core.status.steps_run;
        let before = monotonic_ns();
        let supervision = &mut core.supervision;
        let sampled = self.source.sample(k, &mut |check| {
            supervision.set_arming_check(check);
            supervision.heartbeat(monotonic_ns(), k, steps_run);
            !signals::stop_requested()
        })?;
        core.supervision
            .set_arming_check(self.source.arming_check());
        if self.pace == Pace::OutsideClock {
            // Waiting for the simulator is not compute.
            self.waited_ns = monotonic_ns().saturating_sub(before);
        }
        let Some(out) = sampled else {
            if !signals::stop_requested() {
                eprintln!("{}: the source ended at step {k}", self.p.name());
            }
            self.finished = true;
            self.last_step = k;
            return Ok(Flow::Stop);
        };
        self.k = k + out.skipped_steps;
        for (sensor, failure) in FaultySensor::ALL.into_iter().zip(out.faults) {
            core.supervision.stage_failsafe(
                FailsafeKind::sensor_fault(sensor),
                failure != Failure::Ok,
                self.k,
                self.p.schedule.time_ns(self.k),
            );
        }
        let wall = out.sampled_wall_ns.unwrap_or_else(monotonic_ns);
        let origin = Origin {
            step: self.k,
            timestamp_ns: if core.lockstep {
                self.p.schedule.time_ns(self.k)
            } else {
                wall
            },
            wall_ns: wall,
            chain_ns: [0; 4],
        };
        core.chosen = Some(Chosen {
            step: self.k,
            origin,
            ..*chosen
        });
        self.sensors.hold(origin, &out);
        self.truth = out.truth;
        Ok(Flow::Continue)
    }

    fn measure(&mut self, core: &mut LoopCore, _: &Chosen, started: u64, done: u64) {
        let compute = done.saturating_sub(started).saturating_sub(self.waited_ns);
        core.metrics.record_compute(0, compute);
        self.waited_ns = 0;
        // After the estimator was woken: the ground truth's bookkeeping and its CSV row.
        if let Some(truth) = self.truth.take() {
            self.recorder.observe(&truth);
            if let Some(w) = self.writer.as_mut() {
                let (k, steps_run) = (self.k, core.status.steps_run);
                let supervision = &mut core.supervision;
                w.push_waiting(k, &truth, || {
                    supervision.heartbeat(monotonic_ns(), k, steps_run);
                });
            }
        }
        core.status.steps_run += 1;
        self.last_step = self.k;
        self.k += 1;
    }

    fn bookkeeping(&mut self, core: &mut LoopCore) -> Flow {
        let now = monotonic_ns();
        let inputs: [&dyn InputPort; 2] = [&self.actuator, &self.vehicle_status];
        core.count_rejected(self.p.name(), &inputs);
        self.fill_status(core);
        core.status_if_due(now, self.last_step, false);
        core.advance_telemetry(now);
        Flow::Continue
    }
}

/// Lockstep: `true` when `role` has finished step `k`: each of its instances that runs every
/// step — the current one, and an active standby once it is up — has reported it, so the
/// two replicas stay on the same step (one that fell behind would skip a step its state
/// needs). Without a standby, or before the supervisor's state is known, the role's latest
/// progress.
fn replicas_done(
    supervisor: Option<&msg::SupervisorState>,
    role: Role,
    progress: &Input<msg::Progress>,
    k: u64,
) -> bool {
    let entry = supervisor.map(|s| *s.role(role));
    match entry.map(|e| e.running_pids()) {
        Some([Some(current), Some(standby)]) => [current, standby].iter().all(|pid| {
            entry.is_some_and(|e| !e.owes(*pid, k))
                || progress.newest_step_of(*pid).is_some_and(|s| s >= k)
        }),
        _ => progress.latest_step().is_some_and(|s| s >= k),
    }
}

/// The roles with an active standby, for the lockstep plant's joins.
fn standby_plan(p: &Process) -> StandbyPlan {
    let physics_hz = u64::from(p.schedule.rates().physics_hz);
    let checkpoint_hz = u64::from(p.config.runtime.checkpoint_hz).max(1);
    StandbyPlan {
        active: Role::ALL
            .map(|r| p.config.supervision(r).standby == rtflight_config::Standby::Active),
        checkpoint_period: Role::ALL.map(|r| {
            r.keeps_state()
                .then_some((physics_hz / checkpoint_hz).max(1))
        }),
        schedule: p.schedule,
    }
}
