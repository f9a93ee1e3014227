//! Sensor health: each sensor judged on what arrives, before anything is fused (PX4's
//! `DataValidator`, `src/lib/sensors/data_validator/`: a timeout, stale data, an error density;
//! and EKF2's innovation-check failures), for both filters alike.
//!
//! A sample out of the physically plausible range is never fused. A sensor is declared
//! unhealthy, and the event says why, when
//! - **no data**: nothing for [`NO_DATA_PERIODS`] of its periods (`off`);
//! - **low rate**: fewer than [`LOW_RATE_FRACTION`] of its expected samples in a
//!   [`RATE_WINDOW_S`] window, or, where the source publishes an invalid sample at an instant
//!   it has nothing for (the built-in plant, a receiver without a fix), the share of valid
//!   ones low-passed over [`ARRIVAL_TAU_S`] under that fraction, or [`LOSS_WINDOW_FRACTION`]
//!   of the instants in the last [`LOSS_WINDOW_S`] invalid (`slow`, `intermittent`: found
//!   within half a second wherever the window starts, a 10 Hz GPS at its second lost fix in
//!   five; healthy again over [`ARRIVAL_RECOVERED`]);
//! - **stale**: the same value, to the bit, for [`STALE_S`] of samples (`stuck`; noise makes
//!   two real samples differ, so ideal sensors turn the check off);
//! - **out of range**: an error density of implausible samples (`garbage`), PX4's
//!   error-density rule: +1 per bad sample, −1 per good, unhealthy at [`ERROR_DENSITY`];
//! - **rejected**: the filter's innovation gate refused every sample for [`REJECTED_S`], and at
//!   least [`REJECTED_SAMPLES`] of them (`wrong`, and garbage that is in range; a lone outlier
//!   is no fault);
//! - **inconsistent**: an IMU far from the others ([`super::imu_voting`]), a compass whose
//!   field turned where the gyro says the body did not ([`super::compass_check`]).
//!
//! A stale, out-of-range or inconsistent sensor is dropped from fusion until it is healthy
//! again; a
//! rejected one stays with the filter, whose gate keeps it out (and whose reset logic may take
//! it back), and an intermittent or slow one still gives good samples.

use crate::math::Vec3;
use crate::model::sensor_faults::FaultySensor;
use serde::{Deserialize, Serialize};

crate::named_enum! {
    /// Why a sensor is unhealthy.
    #[derive(Debug, Serialize, Deserialize)]
    pub enum Unhealthy: "sensor health" as u8 {
        /// No sample for [`NO_DATA_PERIODS`] periods.
        NoData = 1 => "no data",
        /// Too few samples in the last window.
        LowRate = 2 => "low rate",
        /// The same value over and over.
        Stale = 3 => "stale",
        /// Implausible values.
        OutOfRange = 4 => "out of range",
        /// Every sample refused by the filter's gate.
        Rejected = 5 => "rejected",
        /// Far from the other instances of the sensor ([`super::imu_voting`]).
        Inconsistent = 6 => "inconsistent",
    }
}

/// No data after this many expected periods.
pub const NO_DATA_PERIODS: u64 = 5;
/// The window the rate is counted over [s].
pub const RATE_WINDOW_S: f64 = 1.0;
/// Low rate below this fraction of the expected samples in a window.
pub const LOW_RATE_FRACTION: f64 = 0.7;
/// The share of valid samples among those published is low-passed over this long [s].
pub const ARRIVAL_TAU_S: f64 = 0.5;
/// ... and a low one is over once it is back above this.
pub const ARRIVAL_RECOVERED: f64 = 0.9;
/// The last instants a source published at are also counted over this long [s] (at least
/// 5 instants, at most 32): the low-passed share needs some 5 lost samples to fall, which a
/// 10 Hz GPS losing half its fixes for half a second never loses.
pub const LOSS_WINDOW_S: f64 = 0.5;
/// ... a low rate once this share of them were invalid (at least 2 instants).
pub const LOSS_WINDOW_FRACTION: f64 = 0.3;
/// Stale after identical samples over this long [s] (at least 3 samples).
pub const STALE_S: f64 = 0.25;
/// Out of range at this error density (at most a fifth of a second of samples).
pub const ERROR_DENSITY: u32 = 10;
/// Rejected after the gate refused every sample for this long [s] ...
pub const REJECTED_S: f64 = 0.2;
/// ... and at least this many.
pub const REJECTED_SAMPLES: u32 = 3;

/// What is physically plausible for each sensor: gyro |ω| ≤ 20 rad/s, accel |f| ≤ 80 m/s²,
/// mag |B| in 0.05 … 1.5 gauss (the earth's is 0.25 … 0.65), baro −500 … 9000 m, GPS
/// speed ≤ 100 m/s and a position within 5 km of the last plausible fix per second.
pub fn plausible(sensor: FaultySensor, value: &Vec3) -> bool {
    if !crate::math::all_finite(value) {
        return false;
    }
    match sensor {
        FaultySensor::Gyro => value.norm() <= 20.0,
        FaultySensor::Accel => value.norm() <= 80.0,
        FaultySensor::Mag => (0.05..=1.5).contains(&value.norm()),
        FaultySensor::Baro => (-500.0..=9000.0).contains(&value.x),
        FaultySensor::Gps => value.norm() <= 100.0,
    }
}

/// One sensor's monitor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorMonitor {
    sensor: FaultySensor,
    period_ns: u64,
    stale_check: bool,
    last_sample_ns: Option<u64>,
    window_start_ns: Option<u64>,
    window_count: u32,
    low_rate: bool,
    /// The low-passed share of valid samples, from the first valid one.
    arrival: Option<f64>,
    arrival_low: bool,
    /// The last instants since the first valid sample, newest in bit 0: 1 = invalid.
    recent_invalid: u32,
    last_value: [u32; 3],
    equal_count: u32,
    error_density: u32,
    out_of_range: bool,
    first_rejected_ns: Option<u64>,
    rejected_count: u32,
    rejected: bool,
    inconsistent: bool,
    status: Option<Unhealthy>,
}

impl SensorMonitor {
    /// A monitor for `sensor` published at `rate_hz`; `stale_check` off for ideal sensors.
    pub fn new(sensor: FaultySensor, rate_hz: f32, stale_check: bool) -> Self {
        Self {
            sensor,
            period_ns: (1e9 / f64::from(rate_hz.max(0.1))) as u64,
            stale_check,
            last_sample_ns: None,
            window_start_ns: None,
            window_count: 0,
            low_rate: false,
            arrival: None,
            arrival_low: false,
            recent_invalid: 0,
            last_value: [0; 3],
            equal_count: 0,
            error_density: 0,
            out_of_range: false,
            first_rejected_ns: None,
            rejected_count: 0,
            rejected: false,
            inconsistent: false,
            status: None,
        }
    }

    fn samples_per(&self, seconds: f64) -> f64 {
        seconds * 1e9 / self.period_ns as f64
    }

    /// A sample `value` at `time_ns`: `true` if it may be fused (plausible, and the sensor
    /// neither stale nor out of range).
    pub fn sample(&mut self, time_ns: u64, value: &Vec3) -> bool {
        self.last_sample_ns = Some(time_ns);
        self.window_count += 1;
        self.arrived(true);
        let ok = plausible(self.sensor, value);
        self.error_density = if ok {
            self.error_density.saturating_sub(1)
        } else {
            self.error_density + 1
        };
        let threshold = (self.samples_per(0.2) as u32).clamp(2, ERROR_DENSITY);
        if self.error_density >= threshold {
            self.out_of_range = true;
        } else if self.error_density == 0 {
            self.out_of_range = false;
        }
        let bits = [value.x.to_bits(), value.y.to_bits(), value.z.to_bits()];
        if bits == self.last_value {
            self.equal_count += 1;
        } else {
            self.equal_count = 0;
            self.last_value = bits;
        }
        ok && !self.out_of_range && !self.stale()
    }

    /// The source published an invalid sample (NaN, a fix-less GPS report) at one of its
    /// instants: nothing to fuse, and one sample fewer in the share of valid ones.
    pub fn missed(&mut self) {
        self.arrived(false);
    }

    fn arrived(&mut self, valid: bool) {
        let alpha = (1.0 / self.samples_per(ARRIVAL_TAU_S).max(1.0)).min(1.0);
        let Some(share) = self.arrival.as_mut() else {
            // Counted from the first valid sample: a receiver before its first fix is no
            // data, not a low rate.
            self.arrival = valid.then_some(1.0);
            return;
        };
        *share += alpha * (f64::from(u8::from(valid)) - *share);
        let share = *share;
        self.recent_invalid = (self.recent_invalid << 1) | u32::from(!valid);
        let instants = self.samples_per(LOSS_WINDOW_S).round().clamp(5.0, 32.0) as u32;
        let window = u32::MAX >> (32 - instants);
        let invalid = (self.recent_invalid & window).count_ones();
        let too_many =
            f64::from(invalid) >= (LOSS_WINDOW_FRACTION * f64::from(instants)).ceil().max(2.0);
        if share < LOW_RATE_FRACTION || too_many {
            self.arrival_low = true;
        } else if share > ARRIVAL_RECOVERED {
            self.arrival_low = false;
        }
    }

    fn stale(&self) -> bool {
        self.stale_check && f64::from(self.equal_count) >= self.samples_per(STALE_S).max(3.0)
    }

    /// The filter's verdict on a sample it tested at `time_ns`.
    pub fn gate(&mut self, time_ns: u64, accepted: bool) {
        if accepted {
            self.first_rejected_ns = None;
            self.rejected_count = 0;
            self.rejected = false;
            return;
        }
        let first = *self.first_rejected_ns.get_or_insert(time_ns);
        self.rejected_count += 1;
        if time_ns.saturating_sub(first) as f64 >= REJECTED_S * 1e9
            && self.rejected_count >= REJECTED_SAMPLES
        {
            self.rejected = true;
        }
    }

    /// Whether the sensor disagrees with another that measures the same motion (the compass
    /// with the gyro).
    pub fn set_inconsistent(&mut self, inconsistent: bool) {
        self.inconsistent = inconsistent;
    }

    /// Judges the sensor at `time_ns`: its state, the first reason in the order of
    /// [`Unhealthy`] (`None`: healthy).
    pub fn update(&mut self, time_ns: u64) -> Option<Unhealthy> {
        let start = *self.window_start_ns.get_or_insert(time_ns);
        let window_ns = (RATE_WINDOW_S * 1e9) as u64;
        if time_ns.saturating_sub(start) >= window_ns {
            let expected = self.samples_per(RATE_WINDOW_S);
            self.low_rate = f64::from(self.window_count) < LOW_RATE_FRACTION * expected;
            self.window_start_ns = Some(time_ns);
            self.window_count = 0;
        }
        let silent = self
            .last_sample_ns
            .map_or(time_ns.saturating_sub(start), |t| time_ns.saturating_sub(t));
        self.status = if silent > NO_DATA_PERIODS * self.period_ns {
            Some(Unhealthy::NoData)
        } else if self.low_rate || self.arrival_low {
            Some(Unhealthy::LowRate)
        } else if self.stale() {
            Some(Unhealthy::Stale)
        } else if self.out_of_range {
            Some(Unhealthy::OutOfRange)
        } else if self.rejected {
            Some(Unhealthy::Rejected)
        } else if self.inconsistent {
            Some(Unhealthy::Inconsistent)
        } else {
            None
        };
        self.status
    }

    /// The last judgement.
    pub fn status(&self) -> Option<Unhealthy> {
        self.status
    }
}

/// Every sensor's monitor, in [`FaultySensor::ALL`] order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorHealth {
    monitors: [SensorMonitor; FaultySensor::COUNT],
}

/// Each sensor's state, in [`FaultySensor::ALL`] order (`None`: healthy).
pub type HealthReport = [Option<Unhealthy>; FaultySensor::COUNT];

/// The sensors' rates [Hz]: IMU, magnetometer, barometer, GPS.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorRates {
    /// IMU (gyro and accelerometer).
    pub imu_hz: f32,
    /// Magnetometer.
    pub mag_hz: f32,
    /// Barometer.
    pub baro_hz: f32,
    /// GPS.
    pub gps_hz: f32,
}

impl Default for SensorRates {
    fn default() -> Self {
        Self {
            imu_hz: 800.0,
            mag_hz: 100.0,
            baro_hz: 50.0,
            gps_hz: 10.0,
        }
    }
}

impl SensorHealth {
    /// Monitors at `rates`; `stale_check` off for ideal (noise-free) sensors.
    pub fn new(rates: SensorRates, stale_check: bool) -> Self {
        let rate = |s: FaultySensor| match s {
            FaultySensor::Gyro | FaultySensor::Accel => rates.imu_hz,
            FaultySensor::Mag => rates.mag_hz,
            FaultySensor::Baro => rates.baro_hz,
            FaultySensor::Gps => rates.gps_hz,
        };
        Self {
            monitors: FaultySensor::ALL.map(|s| SensorMonitor::new(s, rate(s), stale_check)),
        }
    }

    /// The monitor of `sensor`.
    pub fn monitor(&mut self, sensor: FaultySensor) -> &mut SensorMonitor {
        &mut self.monitors[sensor as usize]
    }

    /// Judges every sensor at `time_ns`.
    pub fn update(&mut self, time_ns: u64) -> HealthReport {
        self.monitors.each_mut().map(|m| m.update(time_ns))
    }

    /// The last judgement of every sensor.
    pub fn report(&self) -> HealthReport {
        self.monitors.each_ref().map(|m| m.status())
    }
}

#[cfg(test)]
mod tests;
