//! The board source (`[sensors] source = "board"`): an autopilot board's sensor stream in
//! the plant's seat. It owns the one link to the board and carries the actuator's MAVLink
//! output frames on it too (one owner per serial port):
//!
//! - asks the board for its sensor messages at the physics rate (MAV_CMD_SET_MESSAGE_INTERVAL,
//!   repeated until they arrive) and for TIMESYNC answers at 10 Hz;
//! - decodes them ([`rtflight_link::sensor_stream`]); every IMU sample is a step, whose
//!   origin time is the board's sample time mapped onto CLOCK_MONOTONIC
//!   ([`rtflight_link::timesync`]), with the barometer, magnetometer and GPS samples that
//!   came since;
//! - corrects the samples by `[sensors.calibration]` (identity by default: a PX4 or
//!   ArduPilot board streams its own corrected samples);
//! - judges the arming checks ([`rtflight_link::sensor_checks`], the at-rest ones while
//!   disarmed, then the output board's);
//! - after each step sends the actuator's latest outputs as the output protocol's frame —
//!   the disarmed values once they are older than `[actuator] command_timeout_ms`
//!   (SAFETY-CRITICAL: a dead actuator does not leave the motors at their last command).

use crate::feeds::{GpsdFeed, Judge, check_params};
use rtflight_config::{
    BoardAutopilot, BoardLink, Config, GpsSource, ONBOARD_COMPUTER_COMPONENT, OutputProtocol,
};
use rtflight_laws::calibration::{AtRest, AtRestLimits, SensorCalibration};
use rtflight_laws::control::output_mapping::OutputMappingParams;
use rtflight_laws::model::{ImuSet, MAX_ROTORS, SensorReadings};
use rtflight_laws::stages::{ActuatorOutputs, ArmingCheck};
use rtflight_link::MavMessage;
use rtflight_link::mavlink::MessageData;
use rtflight_link::mavlink::dialects::common::{
    GPS_RAW_INT_DATA, HIGHRES_IMU_DATA, MavType, SCALED_IMU_DATA, SCALED_PRESSURE_DATA,
};
use rtflight_link::outputs::MavlinkOutputs;
use rtflight_link::sensor_checks::SensorChecks;
use rtflight_link::sensor_stream::{BoardSample, Rejected, SensorStreamDecoder, Stream};
use rtflight_link::timesync::{TimeSync, TimesyncEvent};
use rtflight_runtime::SourceError;
use rtflight_runtime::clock::monotonic_ns;
use rtflight_runtime::source::{Source, SourceStep};
use std::time::Duration;

/// How long one read waits before the harness's liveness check.
const READ_SLICE: Duration = Duration::from_millis(20);
/// TIMESYNC request period [ns].
const TIMESYNC_PERIOD_NS: u64 = 100_000_000;
/// Stream requests are repeated this often until every stream arrives [ns].
const REQUEST_PERIOD_NS: u64 = 1_000_000_000;
/// The arming checks are judged this often [ns].
const JUDGE_PERIOD_NS: u64 = 50_000_000;
/// A board sample time this far before the last one is a board that rebooted [ns].
const REBOOT_JUMP_NS: u64 = 1_000_000_000;

/// What the board source counted.
#[derive(Debug, Default)]
struct Counts {
    steps: u64,
    skipped: u64,
    rejected: u64,
    last_rejection: Option<Rejected>,
    reboots: u64,
    timesync_samples: u64,
    max_rtt_ns: u64,
    max_deviation_ns: u64,
    frames_disarmed_for_age: u64,
}

/// The board source.
pub struct BoardSource {
    outputs: MavlinkOutputs,
    board: (u8, u8),
    autopilot: BoardAutopilot,
    physics_hz: u32,
    decoder: SensorStreamDecoder,
    /// The GPS from gpsd instead of the board's GPS_RAW_INT (`[sensors.gps] source`).
    gpsd: Option<GpsdFeed>,
    sync: TimeSync,
    checks: SensorChecks,
    /// Samples since the last step's IMU.
    pending: SensorReadings,
    pending_imu: Option<(BoardSample, u64)>,
    last_imu_board_ns: Option<u64>,
    next_timesync_ns: u64,
    next_request_ns: u64,
    step_ns: u64,
    command_timeout_ns: u64,
    disarmed_pwm: u16,
    motors: usize,
    judge: Judge,
    calibration: SensorCalibration,
    at_rest: AtRest,
    /// The actuator's last outputs said armed (the at-rest checks hold before arming).
    armed: bool,
    counts: Counts,
}

impl BoardSource {
    /// Opens the board link of `config` (it connects in the background).
    pub fn open(
        config: &Config,
        board: &BoardLink,
        mapping: OutputMappingParams,
        physics_hz: u32,
        motors: usize,
    ) -> Result<Self, String> {
        let (system_id, component_id) = (board.system_id, board.component_id);
        // rc-override speaks as the board's ground station (its SYSID_MYGCS: the only id
        // whose overrides it obeys); otherwise we are a component of the vehicle, the
        // onboard computer.
        let as_gcs = matches!(board.outputs.protocol, OutputProtocol::RcOverride { .. });
        let outputs =
            MavlinkOutputs::open_with(&board.outputs, mapping, false, "rtflight-bridge", |o| {
                if !as_gcs {
                    o.system_id = system_id;
                    o.component_id = ONBOARD_COMPUTER_COMPONENT;
                    o.mav_type = MavType::MAV_TYPE_ONBOARD_CONTROLLER;
                }
                // A whole second of the board's stream fits.
                o.inbox = 4096;
            })?;
        let calibration = config.sensor_calibration().map_err(|e| e.to_string())?;
        let gpsd = match config.gps_source().map_err(|e| e.to_string())? {
            GpsSource::Gpsd => Some(GpsdFeed::open(config)?),
            _ => None,
        };
        let now = monotonic_ns();
        Ok(Self {
            outputs,
            board: (system_id, component_id),
            autopilot: board.autopilot,
            physics_hz,
            decoder: SensorStreamDecoder::new(),
            gpsd,
            sync: TimeSync::new(),
            checks: SensorChecks::new(check_params(config, physics_hz), now),
            pending: SensorReadings::default(),
            pending_imu: None,
            last_imu_board_ns: None,
            next_timesync_ns: now,
            next_request_ns: now,
            step_ns: 1_000_000_000 / u64::from(physics_hz.max(1)),
            command_timeout_ns: u64::from(config.actuator.command_timeout_ms) * 1_000_000,
            disarmed_pwm: mapping.pwm_disarmed,
            motors,
            judge: Judge::new(
                JUDGE_PERIOD_NS,
                now,
                "the board's sensors and outputs pass every arming check",
            ),
            calibration,
            at_rest: AtRest::new(AtRestLimits::default()),
            armed: false,
            counts: Counts::default(),
        })
    }

    /// The stream requests of the board's autopilot, at the physics rate for the IMU.
    fn request_streams(&self) {
        let (sys, comp) = self.board;
        let imu_us = 1e6 / self.physics_hz as f32;
        let gps = self.gpsd.is_none();
        let ids: &[(u32, f32)] = match self.autopilot {
            BoardAutopilot::Px4 => &[
                (HIGHRES_IMU_DATA::ID, imu_us),
                (GPS_RAW_INT_DATA::ID, 100_000.0),
            ],
            BoardAutopilot::ArduPilot => &[
                (SCALED_IMU_DATA::ID, imu_us),
                (SCALED_PRESSURE_DATA::ID, 20_000.0),
                (GPS_RAW_INT_DATA::ID, 100_000.0),
            ],
        };
        for (id, interval_us) in ids {
            if *id == GPS_RAW_INT_DATA::ID && !gps {
                // The GPS is gpsd's: the board's is not asked for.
                continue;
            }
            self.outputs
                .link()
                .send(&rtflight_link::messages::set_message_interval(
                    sys,
                    comp,
                    *id,
                    *interval_us,
                ));
        }
    }

    /// Periodic work: TIMESYNC requests, stream requests until the IMU arrives at its rate.
    fn duties(&mut self, now: u64) {
        if now >= self.next_timesync_ns {
            self.next_timesync_ns = now + TIMESYNC_PERIOD_NS;
            let (sys, comp) = self.board;
            self.outputs.link().send(&TimeSync::request(now, sys, comp));
        }
        if now >= self.next_request_ns
            && matches!(
                self.judge.failing(),
                ArmingCheck::SensorMissing | ArmingCheck::SensorRateLow
            )
        {
            self.next_request_ns = now + REQUEST_PERIOD_NS;
            self.request_streams();
        }
    }

    /// Judges the checks, at most every [`JUDGE_PERIOD_NS`] (not on every step: a failing
    /// check formats its detail); a change is printed with its detail.
    fn judge(&mut self, now: u64) -> ArmingCheck {
        let (checks, outputs, synced) = (&mut self.checks, &self.outputs, self.sync.converged());
        let at_rest = self.at_rest.failing().filter(|_| !self.armed);
        self.judge
            .check(now, || match (checks.failing(now, synced), at_rest) {
                (Some(f), _) => (f.check, f.detail),
                (None, Some((check, s, why))) => (
                    check,
                    format!(
                        "{why}: gyro σ {:.3} rad/s, accelerometer σ {:.2} m/s², |a| {:.2} m/s²",
                        s.gyro_std,
                        s.accel_std,
                        s.accel_mean.norm()
                    ),
                ),
                (None, None) => (outputs.arming_check(), String::new()),
            })
    }

    /// Takes one message from the board at `now`.
    fn dispatch(
        &mut self,
        header: &rtflight_link::mavlink::MavHeader,
        message: &MavMessage,
        now: u64,
    ) {
        if header.system_id != u32::from(self.board.0) {
            return;
        }
        if let MavMessage::TIMESYNC(t) = message {
            match self.sync.accept(t, now) {
                TimesyncEvent::Answer(reply) => {
                    self.outputs.link().send(&reply);
                }
                TimesyncEvent::Sample {
                    rtt_ns,
                    deviation_ns,
                } => {
                    self.counts.timesync_samples += 1;
                    self.counts.max_rtt_ns = self.counts.max_rtt_ns.max(rtt_ns);
                    if self.sync.converged() {
                        self.counts.max_deviation_ns =
                            self.counts.max_deviation_ns.max(deviation_ns);
                    }
                }
                TimesyncEvent::Reset => {
                    eprintln!(
                        "rtflight-bridge: the board's clock jumped (it rebooted?): synchronising again"
                    );
                }
                _ => {}
            }
            return;
        }
        match self.decoder.accept(message) {
            Ok(Some(sample)) => self.take(sample, now),
            Ok(None) => {
                self.outputs.accept(header, message, now);
            }
            Err(Rejected::TimeWentBack(what)) => {
                // Far back: the board rebooted and its clock started again.
                let back = self.last_imu_board_ns.is_some_and(|last| {
                    board_time(message).is_some_and(|t| last.saturating_sub(t) > REBOOT_JUMP_NS)
                });
                if back {
                    self.counts.reboots += 1;
                    eprintln!(
                        "rtflight-bridge: the board's sample time went back: it rebooted; resynchronising"
                    );
                    self.decoder.restart();
                    self.sync.restart();
                    self.at_rest.restart();
                    self.last_imu_board_ns = None;
                } else {
                    self.reject(Rejected::TimeWentBack(what));
                }
            }
            Err(e) => self.reject(e),
        }
    }

    fn reject(&mut self, why: Rejected) {
        self.counts.rejected += 1;
        if self.counts.rejected == 1 {
            eprintln!(
                "rtflight-bridge: a board message was not used: {why} (counted, reported at the end)"
            );
        }
        self.counts.last_rejection = Some(why);
    }

    fn take(&mut self, s: BoardSample, now: u64) {
        if let Some(b) = s.baro {
            self.checks.arrived(Stream::Baro, now);
            self.pending.baro = Some(b);
        }
        if let Some(m) = s.mag {
            self.checks.arrived(Stream::Mag, now);
            let m = self.calibration.mag(&m);
            self.at_rest.mag(&m);
            self.pending.mag = Some(m);
        }
        if let Some(g) = s.gps
            && self.gpsd.is_none()
        {
            self.checks.gps_fix(g, now);
            self.pending.gps = Some(g.sample);
        }
        if let Some(imu) = s.imu {
            self.checks.arrived(Stream::Imu, now);
            // Corrected once, here: the at-rest judge and the step take the same sample.
            let imu = self.calibration.imu(&imu);
            // On the board's clock: the windows are the board's seconds.
            self.at_rest.imu(&imu, s.time_ns);
            self.last_imu_board_ns = Some(s.time_ns);
            let s = BoardSample {
                imu: Some(imu),
                ..s
            };
            if self.pending_imu.replace((s, now)).is_some() {
                self.counts.skipped += 1;
            }
        }
    }

    /// The step made of the pending IMU sample and what came with it.
    fn step_of(&mut self, imu: BoardSample, arrived: u64, skipped: u64) -> SourceStep {
        self.counts.steps += 1;
        let mut sensors = std::mem::take(&mut self.pending);
        // Corrected when it arrived (`take`).
        sensors.imu = ImuSet::single(imu.imu.unwrap_or_default());
        if let Some(gpsd) = &self.gpsd {
            sensors.gps = gpsd.take(&mut self.checks);
        }
        // Before the clock is synchronised the sample's time is when it arrived (the arming
        // checks refuse until it is).
        let sampled = if self.sync.converged() {
            self.sync.to_local(imu.time_ns).map(|t| t.min(arrived))
        } else {
            None
        };
        SourceStep {
            sensors,
            truth: None,
            skipped_steps: skipped,
            sampled_wall_ns: sampled.or(Some(arrived)),
            faults: Default::default(),
        }
    }
}

/// The board time a sensor message carries [ns].
fn board_time(message: &MavMessage) -> Option<u64> {
    match message {
        MavMessage::HIGHRES_IMU(m) => Some(m.time_usec.saturating_mul(1000)),
        MavMessage::SCALED_IMU(m) => Some(u64::from(m.time_boot_ms) * 1_000_000),
        MavMessage::RAW_IMU(m) => Some(m.time_usec.saturating_mul(1000)),
        _ => None,
    }
}

impl Source for BoardSource {
    fn external_clock(&self) -> bool {
        true
    }

    fn sample(
        &mut self,
        _k: u64,
        alive: &mut dyn FnMut(ArmingCheck) -> bool,
    ) -> Result<Option<SourceStep>, SourceError> {
        let mut asked = monotonic_ns();
        loop {
            let now = monotonic_ns();
            self.duties(now);
            // A board that streams everything but the IMU must not keep the loop from its
            // liveness checks.
            if now.saturating_sub(asked) >= READ_SLICE.as_nanos() as u64 {
                asked = now;
                let check = self.judge(now);
                if !alive(check) {
                    return Ok(None);
                }
            }
            match self.outputs.link().recv_timeout(READ_SLICE) {
                Some((header, message)) => {
                    let now = monotonic_ns();
                    self.dispatch(&header, &message, now);
                    // Real time: an IMU sample that waited in the inbox is history; take
                    // everything there, the newest IMU sample last.
                    let skipped_before = self.counts.skipped;
                    while let Some((h, m)) = self.outputs.link().try_recv() {
                        self.dispatch(&h, &m, monotonic_ns());
                    }
                    if let Some((imu, arrived)) = self.pending_imu.take() {
                        let skipped = self.counts.skipped - skipped_before;
                        return Ok(Some(self.step_of(imu, arrived, skipped)));
                    }
                }
                None => {
                    let check = self.judge(monotonic_ns());
                    if !alive(check) {
                        return Ok(None);
                    }
                }
            }
        }
    }

    fn arming_check(&mut self) -> ArmingCheck {
        self.judge(monotonic_ns())
    }

    fn advance(
        &mut self,
        _k: u64,
        actuator: Option<&ActuatorOutputs>,
        age_steps: u64,
    ) -> Result<(), SourceError> {
        let now = monotonic_ns();
        let disarmed = ActuatorOutputs {
            armed: false,
            failsafe: true,
            pwm_us: [self.disarmed_pwm; MAX_ROTORS],
            count: self.motors as u8,
        };
        // SAFETY-CRITICAL: outputs older than the actuator's own command timeout (the
        // actuator is gone or stalled) go out as the disarmed values.
        self.armed = actuator.is_some_and(|a| a.armed);
        let out = match actuator {
            Some(a) if age_steps.saturating_mul(self.step_ns) <= self.command_timeout_ns => a,
            Some(_) => {
                self.counts.frames_disarmed_for_age += 1;
                &disarmed
            }
            None => &disarmed,
        };
        self.outputs.send(out, now, now);
        Ok(())
    }

    fn finish(&mut self) {
        let now = monotonic_ns();
        self.outputs.send_disarmed(now);
        let c = &self.counts;
        let st = self.outputs.link().stats();
        eprintln!(
            "rtflight-bridge: board {}: {} steps ({} IMU samples read past), {} messages received, {} undecodable, {} not used{}; TIMESYNC: {} answers, offset {}, max round trip {:.2} ms, max deviation once converged {:.3} ms, {} resets; {} board reboots; {} frames sent, {} disarmed for stale outputs",
            self.outputs.describe(),
            c.steps,
            c.skipped,
            st.received,
            st.parse_errors,
            c.rejected,
            c.last_rejection
                .map_or(String::new(), |r| format!(" (last: {r})")),
            c.timesync_samples,
            self.sync
                .offset_ns()
                .map_or("unknown".to_owned(), |o| format!("{:.3} ms", o * 1e-6)),
            c.max_rtt_ns as f64 * 1e-6,
            c.max_deviation_ns as f64 * 1e-6,
            self.sync.resets,
            c.reboots,
            st.sent,
            c.frames_disarmed_for_age,
        );
        if let Some(g) = &self.gpsd {
            eprintln!("rtflight-bridge: {}", g.describe());
        }
    }
}
