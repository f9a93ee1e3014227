//! The iio source (`[sensors] source = "iio"`): the companion's own sensors in the plant's
//! seat — the IMU by buffered capture (every scan a step, its origin the kernel's
//! timestamp on CLOCK_MONOTONIC), the barometer and magnetometer read from sysfs on a
//! thread at `[sensors.iio] baro_hz`/`mag_hz`, the GPS from gpsd. Each sample is corrected
//! by `[sensors.calibration]`; the arming checks are the stream checks (rates, gaps, the
//! GPS's EKF2_REQ_*) and the at-rest ones (still, accelerometer magnitude, field
//! strength). While disarmed and still, the gyro offsets are re-estimated when the rate at
//! rest drifts past [`GYRO_RECAL_THRESHOLD`] (PX4's `gyro_calibration` module). The motor
//! outputs are the actuator's own (its MAVLink backend): this source drives nothing.

use crate::feeds::{GpsdFeed, Judge, check_params};
use rtflight_config::{Config, IioDevices};
use rtflight_devices::iio::{BufferedImu, ImuScan, SysfsBarometer, SysfsMagnetometer, find_device};
use rtflight_laws::calibration::{AtRest, AtRestLimits, SensorCalibration};
use rtflight_laws::math::Vec3;
use rtflight_laws::model::{BaroSample, ImuSample, ImuSet, MagSample, SensorReadings};
use rtflight_laws::stages::{ActuatorOutputs, ArmingCheck};
use rtflight_link::sensor_checks::SensorChecks;
use rtflight_link::sensor_stream::Stream;
use rtflight_runtime::SourceError;
use rtflight_runtime::clock::monotonic_ns;
use rtflight_runtime::source::{Source, SourceStep};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

/// How long one wait for the IMU lasts before the harness's liveness check [ms].
const READ_SLICE_MS: i32 = 20;
/// The arming checks are judged this often [ns].
const JUDGE_PERIOD_NS: u64 = 50_000_000;
/// A mean rate at rest this far from zero re-estimates the gyro offsets [rad/s] (PX4's
/// `gyro_calibration` updates offsets that moved by more than about 0.01 rad/s).
pub const GYRO_RECAL_THRESHOLD: f32 = 0.01;
/// Still windows in a row before the offsets are re-estimated (PX4 waits for a vehicle at
/// rest for seconds, not one window).
const RECAL_AFTER_STILL_WINDOWS: u32 = 3;
/// A kernel timestamp this far from the arrival time is on the wrong clock [ns].
const TIMESTAMP_TOLERANCE_NS: u64 = 1_000_000_000;

/// The slow sensors' newest samples (raw, sensor axes), with their times.
#[derive(Debug, Default)]
struct Slow {
    baro: Option<(BaroSample, u64)>,
    mag: Option<(MagSample, u64)>,
    baro_reads: u64,
    mag_reads: u64,
    errors: u64,
    last_error: Option<String>,
}

/// The thread that reads the barometer and the magnetometer from sysfs.
struct SlowReader {
    shared: Arc<Mutex<Slow>>,
    /// Bumped after each new sample: the step looks here before it takes the lock
    /// (150 samples a second, 800 steps).
    updates: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl SlowReader {
    fn spawn(
        baro: SysfsBarometer,
        mag: SysfsMagnetometer,
        baro_hz: u32,
        mag_hz: u32,
    ) -> Result<Self, String> {
        let shared = Arc::new(Mutex::new(Slow::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let updates = Arc::new(AtomicU64::new(0));
        let (s, st, up) = (shared.clone(), stop.clone(), updates.clone());
        let thread = std::thread::Builder::new()
            .name("iio-slow".to_owned())
            .spawn(move || {
                let baro_period = 1_000_000_000 / u64::from(baro_hz.max(1));
                let mag_period = 1_000_000_000 / u64::from(mag_hz.max(1));
                let start = monotonic_ns();
                let (mut next_baro, mut next_mag) = (start, start);
                while !st.load(Ordering::Relaxed) {
                    let now = monotonic_ns();
                    if now >= next_baro {
                        next_baro += baro_period;
                        let read = baro.read_kpa();
                        let mut g = s.lock().unwrap_or_else(PoisonError::into_inner);
                        match read {
                            Ok(kpa) if kpa.is_finite() && kpa > 1.0 && kpa < 120.0 => {
                                g.baro_reads += 1;
                                let altitude =
                                    rtflight_link::hil::pressure_altitude_m(kpa * 10.0) as f32;
                                g.baro = Some((BaroSample { altitude }, now));
                                up.fetch_add(1, Ordering::Release);
                            }
                            Ok(kpa) => {
                                g.errors += 1;
                                g.last_error = Some(format!("pressure {kpa} kPa is out of range"));
                            }
                            Err(e) => {
                                g.errors += 1;
                                g.last_error = Some(e.to_string());
                            }
                        }
                    }
                    if now >= next_mag {
                        next_mag += mag_period;
                        let read = mag.read_gauss();
                        let mut g = s.lock().unwrap_or_else(PoisonError::into_inner);
                        match read {
                            Ok(f) if f.iter().all(|v| v.is_finite() && v.abs() < 16.0) => {
                                g.mag_reads += 1;
                                let field = Vec3::new(f[0] as f32, f[1] as f32, f[2] as f32);
                                g.mag = Some((MagSample { field }, now));
                                up.fetch_add(1, Ordering::Release);
                            }
                            Ok(f) => {
                                g.errors += 1;
                                g.last_error = Some(format!("field {f:?} gauss is out of range"));
                            }
                            Err(e) => {
                                g.errors += 1;
                                g.last_error = Some(e.to_string());
                            }
                        }
                    }
                    let next = next_baro.min(next_mag);
                    std::thread::sleep(Duration::from_nanos(
                        next.saturating_sub(monotonic_ns()).min(100_000_000),
                    ));
                }
            })
            .map_err(|e| format!("cannot start the sysfs reader thread: {e}"))?;
        Ok(Self {
            shared,
            updates,
            stop,
            thread: Some(thread),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Slow> {
        self.shared.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Drop for SlowReader {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// What the source counted.
#[derive(Debug, Default)]
struct Counts {
    steps: u64,
    skipped: u64,
    non_finite: u64,
    off_clock_timestamps: u64,
    timestamps_back: u64,
    gyro_recalibrations: u64,
}

/// The iio source.
pub struct IioSource {
    imu: BufferedImu,
    slow: SlowReader,
    gps: GpsdFeed,
    calibration: SensorCalibration,
    at_rest: AtRest,
    checks: SensorChecks,
    armed: bool,
    judge: Judge,
    last_baro_ns: u64,
    last_mag_ns: u64,
    last_stamp_ns: u64,
    slow_updates_seen: u64,
    counts: Counts,
}

impl IioSource {
    /// Finds the devices of `[sensors.iio]`, sets the IMU up for buffered capture, starts
    /// the sysfs and gpsd readers.
    pub fn open(config: &Config, devices: &IioDevices, physics_hz: u32) -> Result<Self, String> {
        let e = |e: rtflight_devices::iio::IioError| e.to_string();
        let imu_dir = find_device(&devices.sysfs, &devices.imu).map_err(e)?;
        let imu = BufferedImu::open(&imu_dir, &devices.dev, &devices.trigger).map_err(e)?;
        if let Some(hz) = imu.sampling_hz
            && (hz - f64::from(physics_hz)).abs() > 0.5
        {
            return Err(format!(
                "{}: the IMU samples at {hz} Hz and the stack steps at {physics_hz} Hz: set [schedule] physics_hz = {hz} (and rates that divide it), or the device's sampling_frequency to {physics_hz}",
                imu_dir.display()
            ));
        }
        let baro = SysfsBarometer::open(&find_device(&devices.sysfs, &devices.baro).map_err(e)?)
            .map_err(e)?;
        let mag = SysfsMagnetometer::open(&find_device(&devices.sysfs, &devices.mag).map_err(e)?)
            .map_err(e)?;
        eprintln!(
            "rtflight-bridge: iio: IMU {} ({}, {} bytes a scan), barometer {}, magnetometer {}",
            devices.imu,
            imu_dir.display(),
            imu.scan_bytes(),
            devices.baro,
            devices.mag
        );
        let calibration = config.sensor_calibration().map_err(|e| e.to_string())?;
        let now = monotonic_ns();
        Ok(Self {
            imu,
            slow: SlowReader::spawn(baro, mag, devices.baro_hz, devices.mag_hz)?,
            gps: GpsdFeed::open(config)?,
            calibration,
            at_rest: AtRest::new(AtRestLimits::default()),
            checks: SensorChecks::new(check_params(config, physics_hz), now),
            armed: false,
            judge: Judge::new(
                JUDGE_PERIOD_NS,
                now,
                "the IIO sensors and the GPS pass every arming check",
            ),
            last_baro_ns: 0,
            last_mag_ns: 0,
            last_stamp_ns: 0,
            slow_updates_seen: 0,
            counts: Counts::default(),
        })
    }

    /// Judges the checks, at most every [`JUDGE_PERIOD_NS`]; a change is printed.
    fn judge(&mut self, now: u64) -> ArmingCheck {
        let (checks, at_rest, armed) = (&mut self.checks, &self.at_rest, self.armed);
        self.judge.check(now, || match checks.failing(now, true) {
            Some(f) => (f.check, f.detail),
            // The at-rest checks hold before arming only.
            None => match at_rest.failing().filter(|_| !armed) {
                Some((check, s, why)) => (
                    check,
                    format!(
                        "{why}: gyro σ {:.3} rad/s, accelerometer σ {:.2} m/s², |a| {:.2} m/s², field {}",
                        s.gyro_std,
                        s.accel_std,
                        s.accel_mean.norm(),
                        at_rest
                            .mag_strength()
                            .map_or("unknown".to_owned(), |m| format!("{m:.3} gauss"))
                    ),
                ),
                None => (ArmingCheck::Pass, String::new()),
            },
        })
    }

    /// The step of the newest scan, with what the slow sensors and gpsd brought since.
    fn step_of(&mut self, scan: &ImuScan, skipped: u64, now: u64) -> Option<SourceStep> {
        let f = |v: [f64; 3]| Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
        let raw = ImuSample {
            gyro: f(scan.gyro),
            accel: f(scan.accel),
        };
        if !(raw.gyro.iter().all(|v| v.is_finite()) && raw.accel.iter().all(|v| v.is_finite())) {
            self.counts.non_finite += 1;
            return None;
        }
        let imu = self.calibration.imu(&raw);
        self.checks.arrived(Stream::Imu, now);
        if let Some(window) = self.at_rest.imu(&imu, now)
            && !self.armed
            && window.still
            && self.at_rest.still_windows() >= RECAL_AFTER_STILL_WINDOWS
            && window.gyro_mean.norm() > GYRO_RECAL_THRESHOLD
        {
            self.calibration = self
                .calibration
                .with_gyro_residual_removed(window.gyro_mean);
            self.counts.gyro_recalibrations += 1;
            let o = self.calibration.gyro_offset;
            eprintln!(
                "rtflight-bridge: the gyro read {:.4} rad/s at rest: offsets re-estimated to CAL_GYRO0_XOFF = {:.5}, CAL_GYRO0_YOFF = {:.5}, CAL_GYRO0_ZOFF = {:.5}",
                window.gyro_mean.norm(),
                o.x,
                o.y,
                o.z
            );
        }
        let mut sensors = SensorReadings {
            imu: ImuSet::single(imu),
            ..SensorReadings::default()
        };
        let updates = self.slow.updates.load(Ordering::Acquire);
        if updates != self.slow_updates_seen {
            self.slow_updates_seen = updates;
            let slow = self.slow.lock();
            if let Some((b, t)) = slow.baro
                && t != self.last_baro_ns
            {
                self.last_baro_ns = t;
                sensors.baro = Some(b);
            }
            if let Some((m, t)) = slow.mag
                && t != self.last_mag_ns
            {
                self.last_mag_ns = t;
                sensors.mag = Some(m);
            }
        }
        if sensors.baro.is_some() {
            self.checks.arrived(Stream::Baro, now);
        }
        if let Some(m) = sensors.mag.as_mut() {
            *m = self.calibration.mag(m);
            self.at_rest.mag(m);
            self.checks.arrived(Stream::Mag, now);
        }
        sensors.gps = self.gps.take(&mut self.checks);
        // The kernel's timestamp is the sample's origin, when it is on our clock.
        let stamp = u64::try_from(scan.timestamp_ns).unwrap_or(0);
        let sampled = if stamp <= self.last_stamp_ns {
            // A clock that went back (or a repeated scan): the arrival time instead.
            self.counts.timestamps_back += 1;
            now
        } else if stamp <= now && now - stamp < TIMESTAMP_TOLERANCE_NS {
            self.last_stamp_ns = stamp;
            stamp
        } else {
            self.counts.off_clock_timestamps += 1;
            now
        };
        self.counts.steps += 1;
        Some(SourceStep {
            sensors,
            truth: None,
            skipped_steps: skipped,
            sampled_wall_ns: Some(sampled),
            faults: Default::default(),
        })
    }
}

impl Source for IioSource {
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
            if now.saturating_sub(asked) >= JUDGE_PERIOD_NS / 2 {
                asked = now;
                let check = self.judge(now);
                if !alive(check) {
                    return Ok(None);
                }
            }
            // Real time: scans that waited are history; the newest is the step.
            let mut newest: Option<ImuScan> = None;
            let mut read = 0u64;
            let open = self
                .imu
                .read(READ_SLICE_MS, |s| {
                    read += 1;
                    newest = Some(s);
                })
                .map_err(|e| SourceError::Link(format!("{}: {e}", self.imu.device().display())))?;
            if let Some(scan) = newest
                && let Some(step) = self.step_of(&scan, read.saturating_sub(1), monotonic_ns())
            {
                self.counts.skipped += read.saturating_sub(1);
                return Ok(Some(step));
            }
            if !open {
                eprintln!(
                    "rtflight-bridge: {}: the IMU's node closed",
                    self.imu.device().display()
                );
                return Ok(None);
            }
            if newest.is_none() {
                let check = self.judge(monotonic_ns());
                if !alive(check) {
                    return Ok(None);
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
        _age_steps: u64,
    ) -> Result<(), SourceError> {
        self.armed = actuator.is_some_and(|a| a.armed);
        Ok(())
    }

    fn finish(&mut self) {
        let c = &self.counts;
        let slow = self.slow.lock();
        eprintln!(
            "rtflight-bridge: iio {}: {} steps ({} IMU scans read past), {} scans, {} short reads, {} non-finite, {} timestamps off our clock, {} going back; {} barometer and {} magnetometer reads, {} sysfs errors{}; {}; gyro offsets re-estimated {} times",
            self.imu.device().display(),
            c.steps,
            c.skipped,
            self.imu.scans,
            self.imu.short_reads,
            c.non_finite,
            c.off_clock_timestamps,
            c.timestamps_back,
            slow.baro_reads,
            slow.mag_reads,
            slow.errors,
            slow.last_error
                .as_ref()
                .map_or(String::new(), |e| format!(" (last: {e})")),
            self.gps.describe(),
            c.gyro_recalibrations,
        );
    }
}
