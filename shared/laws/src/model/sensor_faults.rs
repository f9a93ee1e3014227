//! Sensor faults the plant injects: PX4's `failure` taxonomy (`msg/VehicleCommand.msg`
//! FAILURE_UNIT_SENSOR_* and FAILURE_TYPE_*, `docs/en/debug/failure_injection.md`), every type
//! doing what its name says on every sensor (in PX4 most are accepted and do nothing).
//!
//! | failure        | what the sensor then reports                                                  |
//! |----------------|-------------------------------------------------------------------------------|
//! | `ok`           | the truth again (ends a fault)                                                |
//! | `off`          | no valid sample: NaN values (the GPS: no fix), the IMU's half too               |
//! | `stuck`        | the last value before the fault, at its usual rate                             |
//! | `garbage`      | uniform random values over the sensor's range ([`GARBAGE_RANGE`])               |
//! | `wrong`        | plausible, consistently wrong values ([`wrong`]: an offset or a rotation)       |
//! | `slow`         | one sample of every [`SLOW_DIVISOR`]; the others as `off`                       |
//! | `delayed`      | each sample [`DELAY_SAMPLES`] samples late (at its rate: IMU 10 ms, GPS 0.8 s)  |
//! | `intermittent` | each sample lost with probability [`INTERMITTENT_LOSS`], as `off`               |
//!
//! A sensor that gives nothing still publishes at its instants, an invalid sample (NaN, or a
//! GPS without a fix, [`GpsSample::no_fix`]): in lockstep every scheduled sample is waited for.
//!
//! Random choices draw from a generator of their own, seeded from the plant's seed, so that a
//! faulted run's sensor noise is the fault-free run's and a seed gives the same bytes.

use super::rng::Rng;
use super::sensors::{GpsSample, MAX_IMUS, SensorReadings};
use crate::math::Vec3;
use serde::{Deserialize, Serialize};

crate::named_enum! {
    /// A sensor that can fail (PX4's FAILURE_UNIT_SENSOR_*, MAV_CMD_INJECT_FAILURE param1).
    #[derive(Debug, PartialOrd, Ord, Serialize, Deserialize)]
    pub enum FaultySensor: "sensor" as u8 {
        /// The gyroscope half of the IMU.
        Gyro = 0 => "gyro",
        /// The accelerometer half of the IMU.
        Accel = 1 => "accel",
        /// The magnetometer.
        Mag = 2 => "mag",
        /// The barometer.
        Baro = 3 => "baro",
        /// The GPS receiver.
        Gps = 4 => "gps",
    }
}

crate::named_enum! {
    /// How a sensor fails (PX4's FAILURE_TYPE_*, MAV_CMD_INJECT_FAILURE param2).
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum Failure: "failure type" as u8 {
        /// Healthy (ends a fault).
        #[default]
        Ok = 0 => "ok",
        /// No samples.
        Off = 1 => "off",
        /// The last value, repeated.
        Stuck = 2 => "stuck",
        /// Random values.
        Garbage = 3 => "garbage",
        /// Plausible but wrong values.
        Wrong = 4 => "wrong",
        /// A fraction of the rate.
        Slow = 5 => "slow",
        /// Late samples.
        Delayed = 6 => "delayed",
        /// Samples lost at random.
        Intermittent = 7 => "intermittent",
    }
}

/// `slow`: one sample of this many is published.
pub const SLOW_DIVISOR: u32 = 10;
/// `delayed`: each sample is published this many samples late.
pub const DELAY_SAMPLES: usize = 8;
/// `intermittent`: the probability that a sample is lost.
pub const INTERMITTENT_LOSS: f64 = 0.5;
/// Planned faults one plan holds.
pub const MAX_PLANNED_FAULTS: usize = 128;

/// `garbage`'s range per sensor: gyro ±35 rad/s (2000 °/s), accel ±157 m/s² (16 g), mag
/// ±4 gauss, baro −500 … 9000 m, GPS ±1° about home, −500 … 9000 m, ±50 m/s.
pub const GARBAGE_RANGE: [f64; 5] = [35.0, 157.0, 4.0, 9000.0, 1.0];

/// What `wrong` does: gyro +(0.3, −0.2, 0.1) rad/s, accel +(1.5, −1.0, 2.0) m/s², the mag field
/// rotated 90° about the body z axis (a compass mounted wrong), baro +30 m, GPS 50 m north and
/// 30 m east of the truth (a spoofer), its velocity true.
pub mod wrong {
    /// Gyro offset [rad/s].
    pub const GYRO: [f32; 3] = [0.3, -0.2, 0.1];
    /// Accelerometer offset [m/s²].
    pub const ACCEL: [f32; 3] = [1.5, -1.0, 2.0];
    /// Barometric altitude offset [m].
    pub const BARO: f32 = 30.0;
    /// GPS position offset, north and east [m].
    pub const GPS_NE: [f64; 2] = [50.0, 30.0];
}

/// One fault of a plan: `sensor` (its `instance`) fails as `failure` from `start_step` for
/// `duration_steps` physics steps (0: to the end of the flight).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlannedFault {
    /// The sensor.
    pub sensor: FaultySensor,
    /// Which of the sensor's instances, from 1; 0 every one (PX4's `failure -i`,
    /// MAV_CMD_INJECT_FAILURE param3). Only the IMU has more than one ([`MAX_IMUS`]).
    #[serde(default)]
    pub instance: u8,
    /// How it fails.
    pub failure: Failure,
    /// First physics step of the fault.
    pub start_step: u64,
    /// Its length in physics steps; 0 lasts to the end.
    pub duration_steps: u64,
}

impl Default for PlannedFault {
    fn default() -> Self {
        Self {
            sensor: FaultySensor::Gyro,
            instance: 0,
            failure: Failure::Ok,
            start_step: 0,
            duration_steps: 0,
        }
    }
}

/// The faults planned for a flight (configuration, mission or `rtflight chaos`), at most
/// [`MAX_PLANNED_FAULTS`], started in the order of their start steps. Serialised as the
/// faults it holds, no more (a checkpoint carries what is planned, not the room).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultPlan {
    faults: [PlannedFault; MAX_PLANNED_FAULTS],
    len: usize,
}

impl Default for FaultPlan {
    fn default() -> Self {
        Self {
            faults: [PlannedFault::default(); MAX_PLANNED_FAULTS],
            len: 0,
        }
    }
}

impl Serialize for FaultPlan {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.faults().serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for FaultPlan {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Faults;
        impl<'de> serde::de::Visitor<'de> for Faults {
            type Value = FaultPlan;
            fn expecting(&self, f: &mut core::fmt::Formatter) -> core::fmt::Result {
                write!(f, "at most {MAX_PLANNED_FAULTS} planned faults")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<FaultPlan, A::Error> {
                let mut plan = FaultPlan::default();
                while let Some(fault) = seq.next_element::<PlannedFault>()? {
                    if plan.len == MAX_PLANNED_FAULTS {
                        return Err(serde::de::Error::invalid_length(plan.len + 1, &self));
                    }
                    plan.faults[plan.len] = fault;
                    plan.len += 1;
                }
                Ok(plan)
            }
        }
        deserializer.deserialize_seq(Faults)
    }
}

/// A plan longer than [`MAX_PLANNED_FAULTS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultPlanFull;

impl FaultPlan {
    /// The plan of `faults`, sorted by start step (stable: equal starts keep their order).
    pub fn new(faults: &[PlannedFault]) -> Result<Self, FaultPlanFull> {
        if faults.len() > MAX_PLANNED_FAULTS {
            return Err(FaultPlanFull);
        }
        let mut plan = Self::default();
        plan.faults[..faults.len()].copy_from_slice(faults);
        plan.len = faults.len();
        plan.faults[..plan.len].sort_by_key(|f| f.start_step);
        Ok(plan)
    }

    /// The planned faults, by start step.
    pub fn faults(&self) -> &[PlannedFault] {
        &self.faults[..self.len]
    }
}

/// One sensor's fault state. `T` is the sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Channel<T> {
    failure: Failure,
    /// The step the fault ends at (`None`: never).
    until_step: Option<u64>,
    /// The last sample published before the fault (`stuck`).
    last_good: Option<T>,
    /// Samples held back (`delayed`), oldest first.
    held: [Option<T>; DELAY_SAMPLES],
    /// Samples seen during the fault (`slow`).
    seen: u32,
}

impl<T: Copy> Channel<T> {
    fn new() -> Self {
        Self {
            failure: Failure::Ok,
            until_step: None,
            last_good: None,
            held: [None; DELAY_SAMPLES],
            seen: 0,
        }
    }

    fn start(&mut self, failure: Failure, until_step: Option<u64>) {
        self.failure = failure;
        self.until_step = if failure == Failure::Ok {
            None
        } else {
            until_step
        };
        self.held = [None; DELAY_SAMPLES];
        self.seen = 0;
    }

    /// The sample published in place of `sample` (`None`: none). `garbage` and `wrong` make
    /// their own values.
    fn apply(
        &mut self,
        sample: Option<T>,
        rng: &mut Rng,
        garbage: impl FnOnce(&mut Rng) -> T,
        wrong: impl FnOnce(T) -> T,
    ) -> Option<T> {
        let sample = sample?;
        let out = match self.failure {
            Failure::Ok => Some(sample),
            Failure::Off => None,
            Failure::Stuck => Some(self.last_good.unwrap_or(sample)),
            Failure::Garbage => Some(garbage(rng)),
            Failure::Wrong => Some(wrong(sample)),
            Failure::Slow => {
                self.seen = self.seen.wrapping_add(1);
                (self.seen % SLOW_DIVISOR == 1).then_some(sample)
            }
            Failure::Delayed => {
                let oldest = self.held[0];
                self.held.copy_within(1.., 0);
                self.held[DELAY_SAMPLES - 1] = Some(sample);
                oldest
            }
            Failure::Intermittent => (rng.uniform() >= INTERMITTENT_LOSS).then_some(sample),
        };
        if self.failure == Failure::Ok {
            self.last_good = Some(sample);
        }
        out
    }
}

/// The faults in force on each sensor (for the events topic and the summary).
pub type ActiveFaults = [Failure; FaultySensor::COUNT];

/// The plant's fault injector: the plan, live injections, and each sensor's state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SensorFaults {
    plan: FaultPlan,
    /// Index of the next planned fault to start.
    next: usize,
    rng: Rng,
    /// One channel per IMU.
    gyro: [Channel<Vec3>; MAX_IMUS],
    accel: [Channel<Vec3>; MAX_IMUS],
    mag: Channel<Vec3>,
    baro: Channel<f32>,
    gps: Channel<GpsSample>,
    home: (f64, f64),
}

/// Keeps the fault generator's sequence apart from the sensor noise's.
const FAULT_SEED_SALT: u64 = 0x5e45_f4a1_7000_0001;

impl SensorFaults {
    /// An injector running `plan`, drawing from a generator seeded by `seed`; `home` (lat,
    /// lon [deg]) centres GPS garbage.
    pub fn new(plan: FaultPlan, seed: u64, home: (f64, f64)) -> Self {
        Self {
            plan,
            next: 0,
            rng: Rng::new(seed ^ FAULT_SEED_SALT),
            gyro: [Channel::new(); MAX_IMUS],
            accel: [Channel::new(); MAX_IMUS],
            mag: Channel::new(),
            baro: Channel::new(),
            gps: Channel::new(),
            home,
        }
    }

    /// Starts `failure` on `sensor`'s `instance` (from 1; 0 every one) now (`step`) for
    /// `duration_steps` (0: until ended by another injection, `ok` among them). An instance
    /// the vehicle does not have changes nothing.
    pub fn inject(
        &mut self,
        sensor: FaultySensor,
        instance: u8,
        failure: Failure,
        step: u64,
        duration_steps: u64,
    ) {
        let until = (duration_steps > 0).then(|| step.saturating_add(duration_steps));
        let pick = |n: usize| instance == 0 || usize::from(instance) == n + 1;
        let imu = |channels: &mut [Channel<Vec3>; MAX_IMUS]| {
            for (n, c) in channels.iter_mut().enumerate() {
                if pick(n) {
                    c.start(failure, until);
                }
            }
        };
        match sensor {
            FaultySensor::Gyro => imu(&mut self.gyro),
            FaultySensor::Accel => imu(&mut self.accel),
            FaultySensor::Mag if pick(0) => self.mag.start(failure, until),
            FaultySensor::Baro if pick(0) => self.baro.start(failure, until),
            FaultySensor::Gps if pick(0) => self.gps.start(failure, until),
            FaultySensor::Mag | FaultySensor::Baro | FaultySensor::Gps => {}
        }
    }

    /// The fault in force on each sensor, in [`FaultySensor::ALL`] order (an IMU's: that of
    /// its first failing instance).
    pub fn active(&self) -> ActiveFaults {
        let first = |channels: &[Channel<Vec3>; MAX_IMUS]| {
            channels
                .iter()
                .map(|c| c.failure)
                .find(|f| *f != Failure::Ok)
                .unwrap_or_default()
        };
        [
            first(&self.gyro),
            first(&self.accel),
            self.mag.failure,
            self.baro.failure,
            self.gps.failure,
        ]
    }

    /// Starts the planned faults due at `step`, ends those whose time is up, and turns the
    /// readings of `step` into what the failing sensors report.
    pub fn apply(&mut self, step: u64, readings: &mut SensorReadings) {
        while let Some(f) = self.plan.faults().get(self.next).copied() {
            if f.start_step > step {
                break;
            }
            self.inject(
                f.sensor,
                f.instance,
                f.failure,
                f.start_step,
                f.duration_steps,
            );
            self.next += 1;
        }
        let ended = |until: Option<u64>| until.is_some_and(|until| step >= until);
        for n in 0..MAX_IMUS {
            let instance = n as u8 + 1;
            if ended(self.gyro[n].until_step) {
                self.inject(FaultySensor::Gyro, instance, Failure::Ok, step, 0);
            }
            if ended(self.accel[n].until_step) {
                self.inject(FaultySensor::Accel, instance, Failure::Ok, step, 0);
            }
        }
        for (sensor, done) in [
            (FaultySensor::Mag, ended(self.mag.until_step)),
            (FaultySensor::Baro, ended(self.baro.until_step)),
            (FaultySensor::Gps, ended(self.gps.until_step)),
        ] {
            if done {
                self.inject(sensor, 1, Failure::Ok, step, 0);
            }
        }
        let rng = &mut self.rng;
        let nan = Vec3::repeat(f32::NAN);
        for ((imu, gyro), accel) in readings
            .imu
            .samples_mut()
            .iter_mut()
            .zip(&mut self.gyro)
            .zip(&mut self.accel)
        {
            imu.gyro = gyro
                .apply(
                    Some(imu.gyro),
                    rng,
                    |r| uniform3(r, GARBAGE_RANGE[0]),
                    |g| g + Vec3::from(wrong::GYRO),
                )
                .unwrap_or(nan);
            imu.accel = accel
                .apply(
                    Some(imu.accel),
                    rng,
                    |r| uniform3(r, GARBAGE_RANGE[1]),
                    |a| a + Vec3::from(wrong::ACCEL),
                )
                .unwrap_or(nan);
        }
        let mag = readings.mag.map(|m| m.field);
        readings.mag = self
            .mag
            .apply(
                mag,
                rng,
                |r| uniform3(r, GARBAGE_RANGE[2]),
                |m| Vec3::new(m.y, -m.x, m.z),
            )
            .map(|field| super::sensors::MagSample { field })
            .or(mag.map(|_| super::sensors::MagSample { field: nan }));
        let baro = readings.baro.map(|b| b.altitude);
        readings.baro = self
            .baro
            .apply(
                baro,
                rng,
                |r| (-500.0 + r.uniform() * (GARBAGE_RANGE[3] + 500.0)) as f32,
                |a| a + wrong::BARO,
            )
            .map(|altitude| super::sensors::BaroSample { altitude })
            .or(baro.map(|_| super::sensors::BaroSample { altitude: f32::NAN }));
        let home = self.home;
        let gps = readings.gps;
        readings.gps = self
            .gps
            .apply(
                gps,
                rng,
                |r| garbage_fix(r, home),
                |mut fix| {
                    let projection = crate::geo::MapProjection::new(home.0, home.1);
                    let (north, east) = projection.project(fix.lat, fix.lon);
                    let (lat, lon) =
                        projection.reproject(north + wrong::GPS_NE[0], east + wrong::GPS_NE[1]);
                    fix.lat = lat;
                    fix.lon = lon;
                    fix
                },
            )
            .or(gps.map(|_| GpsSample::no_fix()));
    }
}

/// Uniform in ±`range` on each axis.
fn uniform3(rng: &mut Rng, range: f64) -> Vec3 {
    let mut u = || ((rng.uniform() * 2.0 - 1.0) * range) as f32;
    Vec3::new(u(), u(), u())
}

/// A fix of random numbers that still claims a good 3-D fix (the worst kind).
fn garbage_fix(rng: &mut Rng, home: (f64, f64)) -> GpsSample {
    let range = GARBAGE_RANGE[4];
    let lat = home.0 + (rng.uniform() * 2.0 - 1.0) * range;
    let lon = home.1 + (rng.uniform() * 2.0 - 1.0) * range;
    let alt = (-500.0 + rng.uniform() * 9500.0) as f32;
    let vel_ned = uniform3(rng, 50.0);
    GpsSample {
        lat,
        lon,
        alt,
        vel_ned,
        eph: 0.5,
        epv: 0.8,
        s_variance: 0.2,
        fix_3d: true,
    }
}

#[cfg(test)]
mod tests;
