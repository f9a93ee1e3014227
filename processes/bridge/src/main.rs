//! rtflight-bridge: the stack's source when the sensors are outside the stack: an autopilot
//! board's sensor stream (`[sensors] source = "board"`, see `board.rs`), the companion's
//! own Linux IIO sensors (`"iio"`, see `iio.rs`; both may take the GPS from gpsd,
//! `feeds.rs`), or a MAVLink simulator (or a HIL rig), below.
//! It takes the plant's place — the same topics, the same lockstep barrier — and speaks PX4's
//! simulator MAVLink API over one TCP connection, as PX4 SITL does: HIL_SENSOR (honouring
//! `fields_updated`), HIL_GPS and HIL_STATE_QUATERNION in, published as the imu, baro, mag,
//! gps and ground-truth samples; HIL_ACTUATOR_CONTROLS out, built from the actuator's
//! outputs — in lockstep exactly one per HIL_SENSOR, after every role due at that step ran.
//! Its pacer is `rtflight_runtime::source`, as the plant's is.

mod board;
mod feeds;
mod iio;

use rtflight_config::{SensorSource, SimulatorEnd};
use rtflight_laws::control::output_mapping::OutputMappingParams;
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::{ActuatorOutputs, ArmingCheck};
use rtflight_link::mavlink::dialects::common::{MavAutopilot, MavState, MavType};
use rtflight_link::messages;
use rtflight_link::{Received, SimConnection, hil};
use rtflight_runtime::source::{Source, SourceStep, run_source};
use rtflight_runtime::{Mode, SourceError, StartError};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// How long one read waits before the harness's liveness check.
const READ_SLICE: Duration = Duration::from_millis(20);

struct Bridge {
    link: Option<SimConnection>,
    assembler: hil::SensorAssembler,
    mapping: OutputMappingParams,
    channels: Vec<usize>,
    lockstep: bool,
    step_us: u64,
    /// The simulator's time of the step being run [µs].
    time_usec: u64,
    last_time_usec: Option<u64>,
    uneven_steps: u64,
    heartbeat_at: Instant,
    replies: u64,
    /// Real time: steps read past because a newer one was already there.
    skipped: u64,
}

impl Bridge {
    fn heartbeat(&mut self, armed: bool) -> Result<(), SourceError> {
        if let Some(link) = self.link.as_mut() {
            link.queue(&messages::heartbeat(
                MavType::MAV_TYPE_QUADROTOR,
                MavAutopilot::MAV_AUTOPILOT_GENERIC,
                armed,
                0,
                MavState::MAV_STATE_ACTIVE,
            ))
            .map_err(SourceError::Link)?;
        }
        self.heartbeat_at = Instant::now();
        Ok(())
    }
}

impl Bridge {
    /// `step`, or a newer one already waiting in the socket (real time).
    fn newest(&mut self, mut step: hil::SimulatorStep) -> hil::SimulatorStep {
        while let Some(link) = self.link.as_mut() {
            match link.try_recv() {
                Received::Message(_, m) => {
                    if let Some(newer) = self.assembler.accept(&m)
                        && newer.time_usec > step.time_usec
                    {
                        // The skipped step's GPS fix, if any, is not lost: keep it.
                        let gps = newer.sensors.gps.or(step.sensors.gps);
                        step = newer;
                        step.sensors.gps = gps;
                        self.skipped += 1;
                    }
                }
                Received::Timeout => break,
                Received::Closed(_) => break,
            }
        }
        step
    }
}

impl Source for Bridge {
    fn external_clock(&self) -> bool {
        true
    }

    fn sample(
        &mut self,
        _k: u64,
        alive: &mut dyn FnMut(ArmingCheck) -> bool,
    ) -> Result<Option<SourceStep>, SourceError> {
        loop {
            let Some(link) = self.link.as_mut() else {
                return Ok(None);
            };
            match link.recv(READ_SLICE) {
                Received::Message(_, m) => {
                    if let Some(step) = self.assembler.accept(&m) {
                        if let Some(last) = self.last_time_usec {
                            if step.time_usec <= last {
                                // Repeated or out of order: not a new step.
                                continue;
                            }
                            if step.time_usec - last != self.step_us {
                                self.uneven_steps += 1;
                                if self.uneven_steps == 1 {
                                    eprintln!(
                                        "rtflight-bridge: the simulator stepped {} µs, the stack's physics period is {} µs: set [schedule] physics_hz to the simulator's HIL_SENSOR rate",
                                        step.time_usec - last,
                                        self.step_us
                                    );
                                }
                            }
                        }
                        // Real time: a step that waited in the socket is history (as a sensor's
                        // unread sample is); take the newest one there.
                        let skipped_before = self.skipped;
                        let step = if self.lockstep {
                            step
                        } else {
                            self.newest(step)
                        };
                        self.last_time_usec = Some(step.time_usec);
                        self.time_usec = step.time_usec;
                        return Ok(Some(SourceStep {
                            sensors: step.sensors,
                            truth: step.truth,
                            skipped_steps: self.skipped - skipped_before,
                            // A simulator's time is its own: the step is when it arrived.
                            sampled_wall_ns: None,
                            faults: Default::default(),
                        }));
                    }
                }
                Received::Timeout => {
                    if !alive(ArmingCheck::Pass) {
                        return Ok(None);
                    }
                }
                Received::Closed(e) => {
                    eprintln!("rtflight-bridge: the simulator closed the connection: {e}");
                    self.link = None;
                    return Ok(None);
                }
            }
        }
    }

    fn advance(
        &mut self,
        _k: u64,
        actuator: Option<&ActuatorOutputs>,
        _age_steps: u64,
    ) -> Result<(), SourceError> {
        // No actuator output yet: the disarmed frame (all zero, ARMED clear).
        let disarmed = ActuatorOutputs::default();
        let out = actuator.unwrap_or(&disarmed);
        if self.heartbeat_at.elapsed() >= Duration::from_secs(1) {
            self.heartbeat(out.armed)?;
        }
        let frame = hil::actuator_controls(
            self.time_usec,
            out,
            &self.mapping,
            &self.channels,
            self.lockstep,
        );
        if let Some(link) = self.link.as_mut() {
            link.queue(&frame).map_err(SourceError::Link)?;
            if let Err(e) = link.flush() {
                eprintln!("rtflight-bridge: {e}");
                self.link = None;
            }
            self.replies += 1;
        }
        Ok(())
    }

    fn finish(&mut self) {
        if let Some(link) = self.link.take() {
            eprintln!(
                "rtflight-bridge: {} HIL_ACTUATOR_CONTROLS sent to {}, {} messages received, {} undecodable{}",
                self.replies,
                link.peer(),
                link.received,
                link.parse_errors,
                match (self.uneven_steps, self.skipped) {
                    (0, 0) => String::new(),
                    (u, 0) => format!(", {u} uneven steps"),
                    (u, s) => format!(", {u} uneven steps, {s} stale steps read past"),
                }
            );
        }
    }
}

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Plant, |p| {
        if p.config.sensor_source()? == SensorSource::Board {
            let board = p.config.board_link()?;
            let mut source = board::BoardSource::open(
                &p.config,
                &board,
                p.params.actuator.mapping,
                p.schedule.rates().physics_hz,
                p.params.geometry.rotors().len(),
            )
            .map_err(|reason| StartError::Link {
                what: "the sensor board link",
                reason,
            })?;
            return run_source(p, &mut source);
        }
        if p.config.sensor_source()? == SensorSource::Iio {
            let devices = p.config.iio_devices()?;
            let mut source =
                iio::IioSource::open(&p.config, &devices, p.schedule.rates().physics_hz).map_err(
                    |reason| StartError::Link {
                        what: "the IIO sensors",
                        reason,
                    },
                )?;
            return run_source(p, &mut source);
        }
        let endpoint = p.config.simulator_link(SimulatorEnd::Bridge)?;
        let timeout = Duration::from_secs(u64::from(p.config.simulator_mavlink.connect_timeout_s));
        let link = SimConnection::open(&endpoint, 1, 1, timeout, || {
            !rtflight_runtime::signals::stop_requested()
        })
        .map_err(|reason| StartError::Link {
            what: "the simulator link",
            reason,
        })?;
        let home = hil::Home::new(
            p.config.plant.home_lat,
            p.config.plant.home_lon,
            p.config.plant.home_alt,
        );
        let mut bridge = Bridge {
            link: Some(link),
            assembler: hil::SensorAssembler::new(home),
            mapping: p.params.actuator.mapping,
            channels: (0..p.params.geometry.rotors().len()).collect(),
            lockstep: p.mode == Mode::Lockstep,
            step_us: p.schedule.step_period_ns() / 1000,
            time_usec: 0,
            last_time_usec: None,
            uneven_steps: 0,
            heartbeat_at: Instant::now(),
            replies: 0,
            skipped: 0,
        };
        // The simulator starts stepping once we have spoken.
        bridge.heartbeat(false)?;
        if let Some(l) = bridge.link.as_mut() {
            l.flush().map_err(SourceError::Link)?;
        }
        run_source(p, &mut bridge)
    })
}
