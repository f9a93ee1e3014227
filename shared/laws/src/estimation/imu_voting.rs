//! IMU voting: with more than one IMU, every gyro and every accelerometer is judged on its
//! own and the filter is fed from one healthy instance of each (PX4's
//! `src/modules/sensors/voted_sensors_update.cpp` with
//! `src/lib/sensors/data_validator/DataValidatorGroup.cpp`: a validator per instance, the
//! primary kept while it is healthy, a failover to the healthy instance first in priority, no
//! switch back once the old one recovers, so that the filter's bias estimate meets a new
//! sensor only when it must).
//!
//! Each instance is judged by the same [`SensorMonitor`] as a lone sensor (no data, low rate,
//! stale, out of range; a non-finite sample is no sample) and, with three or more instances,
//! by its **inconsistency**: the distance of its sample from the per-axis median of every
//! instance's sample, low-passed with [`INCONSISTENCY_TAU_S`]. Past PX4's IMU consistency
//! limits (`COM_ARM_IMU_GYR` 0.25 rad/s, `COM_ARM_IMU_ACC` 0.7 m/s², which PX4 checks before
//! arming and ArduPilot's INS checks in flight), or [`SPIKE_FACTOR`] times them in one sample,
//! the instance is inconsistent until its filtered distance is back under half the limit.
//! Two instances that disagree cannot say which is wrong: their inconsistency is reported and
//! not acted on (a stuck, dead or out-of-range one is still dropped). A non-finite sample is
//! no data at once. An instance is healthy again only after [`RECOVERY_S`] without a fault,
//! so that one that fails on and off (`slow`, `intermittent`) is one failover, not hundreds.
//!
//! Voting happens before the sample is used: the instance that fails at a sample is not the
//! one whose sample goes on at that sample.

use super::sensor_health::{SensorMonitor, SensorRates, Unhealthy};
use crate::math::{Vec3, all_finite};
use crate::model::sensor_faults::FaultySensor;
use crate::model::sensors::{ImuSample, ImuSet, MAX_IMUS};
use serde::{Deserialize, Serialize};

/// PX4's `COM_ARM_IMU_GYR`: gyros further apart than this are inconsistent [rad/s].
pub const COM_ARM_IMU_GYR: f32 = 0.25;
/// PX4's `COM_ARM_IMU_ACC`: accelerometers further apart than this are inconsistent [m/s²].
pub const COM_ARM_IMU_ACC: f32 = 0.7;
/// The inconsistency's low-pass time constant [s] (a wrong offset of 1.5 limits is caught in
/// about one).
pub const INCONSISTENCY_TAU_S: f32 = 0.05;
/// One sample this many limits from the median is inconsistent at once (garbage).
pub const SPIKE_FACTOR: f32 = 4.0;
/// An instance is healthy again after this long without a fault [s].
pub const RECOVERY_S: f64 = 1.0;

/// One kind of inertial sensor (gyro or accelerometer) over every instance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorVote {
    sensor: FaultySensor,
    limit: f32,
    alpha: f32,
    monitors: [SensorMonitor; MAX_IMUS],
    inconsistency: [f32; MAX_IMUS],
    inconsistent: [bool; MAX_IMUS],
    /// Each instance's last fault and when [ns].
    last_fault: [Option<(u64, Unhealthy)>; MAX_IMUS],
    /// The time of the last vote [ns].
    now_ns: u64,
    selected: usize,
    switches: u32,
    count: usize,
}

impl SensorVote {
    fn new(sensor: FaultySensor, limit: f32, rates: SensorRates, stale_check: bool) -> Self {
        let dt = 1.0 / rates.imu_hz.max(1.0);
        Self {
            sensor,
            limit,
            alpha: dt / (INCONSISTENCY_TAU_S + dt),
            monitors: [SensorMonitor::new(sensor, rates.imu_hz, stale_check); MAX_IMUS],
            inconsistency: [0.0; MAX_IMUS],
            inconsistent: [false; MAX_IMUS],
            last_fault: [None; MAX_IMUS],
            now_ns: 0,
            selected: 0,
            switches: 0,
            count: 1,
        }
    }

    /// Judges the samples `values` (one per instance) at `time_ns` and returns the index of
    /// the instance to use.
    fn vote(&mut self, time_ns: u64, values: &[Vec3]) -> usize {
        let n = values.len().min(MAX_IMUS);
        self.count = n;
        self.now_ns = time_ns;
        let mut usable = [false; MAX_IMUS];
        let mut fault = [None; MAX_IMUS];
        for (i, v) in values.iter().enumerate().take(n) {
            let monitor = &mut self.monitors[i];
            let finite = all_finite(v);
            let fusable = finite && monitor.sample(time_ns, v);
            fault[i] = monitor
                .update(time_ns)
                .or((!finite).then_some(Unhealthy::NoData));
            usable[i] = fusable && fault[i].is_none();
        }
        if n >= 3 {
            let median = median(&values[..n], &usable[..n]);
            for i in 0..n {
                let distance = if all_finite(&values[i]) {
                    (values[i] - median).norm()
                } else {
                    0.0
                };
                if !distance.is_finite() {
                    continue;
                }
                let filtered = &mut self.inconsistency[i];
                *filtered += self.alpha * (distance - *filtered);
                if *filtered > self.limit || distance > SPIKE_FACTOR * self.limit {
                    self.inconsistent[i] = true;
                } else if *filtered < 0.5 * self.limit {
                    self.inconsistent[i] = false;
                }
                if self.inconsistent[i] {
                    usable[i] = false;
                    fault[i] = fault[i].or(Some(Unhealthy::Inconsistent));
                }
            }
        } else if n == 2 {
            let d = if all_finite(&values[0]) && all_finite(&values[1]) {
                (values[0] - values[1]).norm()
            } else {
                0.0
            };
            for f in &mut self.inconsistency[..2] {
                *f += self.alpha * (d - *f);
            }
        }
        for i in 0..n {
            if let Some(why) = fault[i] {
                self.last_fault[i] = Some((time_ns, why));
            }
            usable[i] &= self.recovering(i).is_none();
        }
        if self.selected >= n || !usable[self.selected] {
            // The healthy instance first in priority; none healthy: stay (the filter's own
            // monitor then declares the sensor unhealthy).
            if let Some(next) = (0..n).find(|i| usable[*i]) {
                self.selected = next;
                self.switches += 1;
            }
        }
        self.selected.min(n.saturating_sub(1))
    }

    /// The last fault of instance `i` while it is not yet [`RECOVERY_S`] old.
    fn recovering(&self, i: usize) -> Option<Unhealthy> {
        self.last_fault[i]
            .filter(|(at, _)| (self.now_ns.saturating_sub(*at) as f64) < RECOVERY_S * 1e9)
            .map(|(_, why)| why)
    }

    /// Each instance's state (`None`: healthy): its fault, or its last one until it has
    /// been healthy for [`RECOVERY_S`]; past the vehicle's count, `None`.
    pub fn health(&self) -> [Option<Unhealthy>; MAX_IMUS] {
        core::array::from_fn(|i| {
            if i < self.count {
                self.recovering(i)
            } else {
                None
            }
        })
    }

    /// Each instance's filtered distance from the others [rad/s or m/s²] (PX4's
    /// `sensors_status_imu.*_inconsistency_*`).
    pub fn inconsistency(&self) -> [f32; MAX_IMUS] {
        self.inconsistency
    }

    /// The instance in use (from 0).
    pub fn selected(&self) -> usize {
        self.selected
    }

    /// How many times the vote moved to another instance.
    pub fn switches(&self) -> u32 {
        self.switches
    }

    /// An instance is unhealthy while the vehicle has more than one.
    pub fn failover(&self) -> bool {
        self.count > 1 && self.health().iter().any(Option::is_some)
    }

    /// The sensor voted on.
    pub fn sensor(&self) -> FaultySensor {
        self.sensor
    }
}

/// The per-axis median of the usable samples, or of every finite one when fewer than three
/// are usable (so that one healthy instance's distance can still be measured).
fn median(values: &[Vec3], usable: &[bool]) -> Vec3 {
    let pick = |want_usable: bool| {
        let mut chosen = [Vec3::zeros(); MAX_IMUS];
        let mut len = 0;
        for (v, u) in values.iter().zip(usable) {
            if all_finite(v) && (*u || !want_usable) {
                chosen[len] = *v;
                len += 1;
            }
        }
        (chosen, len)
    };
    let (chosen, len) = match pick(true) {
        (c, l) if l >= 3 => (c, l),
        _ => pick(false),
    };
    if len == 0 {
        return Vec3::repeat(f32::NAN);
    }
    let mut m = Vec3::zeros();
    for axis in 0..3 {
        let mut x = [0.0f32; MAX_IMUS];
        for (k, v) in chosen[..len].iter().enumerate() {
            x[k] = v[axis];
        }
        let x = &mut x[..len];
        x.sort_unstable_by(f32::total_cmp);
        m[axis] = if len % 2 == 1 {
            x[len / 2]
        } else {
            0.5 * (x[len / 2 - 1] + x[len / 2])
        };
    }
    m
}

/// The IMU vote's state at one step (PX4 `sensors_status_imu`), instances from 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ImuVoteReport {
    /// IMUs on the vehicle.
    pub count: u8,
    /// The gyro in use.
    pub gyro_selected: u8,
    /// The accelerometer in use.
    pub accel_selected: u8,
    /// Each gyro's state (`None`: healthy).
    pub gyro_health: [Option<Unhealthy>; MAX_IMUS],
    /// Each accelerometer's state.
    pub accel_health: [Option<Unhealthy>; MAX_IMUS],
    /// Each gyro's filtered distance from the others [rad/s].
    pub gyro_inconsistency: [f32; MAX_IMUS],
    /// Each accelerometer's [m/s²].
    pub accel_inconsistency: [f32; MAX_IMUS],
    /// Failovers of the gyro and of the accelerometer so far.
    pub switches: [u32; 2],
}

impl ImuVoteReport {
    /// An instance of `sensor` (gyro or accel) is unhealthy on a vehicle with more than one:
    /// the estimator flies on another (the "failover" events).
    pub fn failover(&self, sensor: FaultySensor) -> bool {
        let health = match sensor {
            FaultySensor::Gyro => &self.gyro_health,
            FaultySensor::Accel => &self.accel_health,
            FaultySensor::Mag | FaultySensor::Baro | FaultySensor::Gps => return false,
        };
        self.count > 1 && health.iter().any(Option::is_some)
    }
}

/// The vote over every gyro and every accelerometer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuVote {
    /// The gyros.
    pub gyro: SensorVote,
    /// The accelerometers.
    pub accel: SensorVote,
}

impl ImuVote {
    /// Votes for IMUs at `rates`; `stale_check` off for ideal sensors.
    pub fn new(rates: SensorRates, stale_check: bool) -> Self {
        Self {
            gyro: SensorVote::new(FaultySensor::Gyro, COM_ARM_IMU_GYR, rates, stale_check),
            accel: SensorVote::new(FaultySensor::Accel, COM_ARM_IMU_ACC, rates, stale_check),
        }
    }

    /// The sample to use from `imus` at `time_ns`: the voted gyro's rate and the voted
    /// accelerometer's specific force (with one IMU, its sample, untouched).
    pub fn select(&mut self, time_ns: u64, imus: &ImuSet) -> ImuSample {
        let samples = imus.samples();
        if samples.len() <= 1 {
            return imus.primary();
        }
        let mut gyros = [Vec3::zeros(); MAX_IMUS];
        let mut accels = [Vec3::zeros(); MAX_IMUS];
        for (i, s) in samples.iter().enumerate() {
            gyros[i] = s.gyro;
            accels[i] = s.accel;
        }
        let n = samples.len();
        let g = self.gyro.vote(time_ns, &gyros[..n]);
        let a = self.accel.vote(time_ns, &accels[..n]);
        ImuSample {
            gyro: samples[g].gyro,
            accel: samples[a].accel,
        }
    }
}

#[cfg(test)]
mod tests;
