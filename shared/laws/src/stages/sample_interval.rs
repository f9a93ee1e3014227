//! A stage's `dt`, computed in one place for every stage: the interval between the sensor
//! times of consecutive trigger samples, clamped to the window the stage's PX4 module
//! documents, so a gap (a lost sample, a restart) is never integrated as one long step and a
//! duplicate never divides by zero (PX4 computes it the same way in each module's `Run()`:
//! `MulticopterPositionControl`, `MulticopterRateControl`, the sensors' IMU integration).

use serde::{Deserialize, Serialize};

/// The window a stage's `dt` is clamped to, and the `dt` of its first sample [s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DtWindow {
    /// Shortest `dt` [s].
    pub min_s: f32,
    /// Longest `dt` [s].
    pub max_s: f32,
    /// The first sample's `dt` (no earlier sample to measure from) [s].
    pub first_s: f32,
}

impl DtWindow {
    /// `MulticopterPositionControl`: 2–40 ms, 10 ms for the first sample.
    pub const POSITION: Self = Self {
        min_s: 0.002,
        max_s: 0.04,
        first_s: 0.01,
    };

    /// `MulticopterRateControl`: 0.125–20 ms, 1.25 ms for the first sample.
    pub const RATE: Self = Self {
        min_s: 0.000_125,
        max_s: 0.02,
        first_s: 0.001_25,
    };

    /// The IMU of period `period_ns`: a quarter to twenty periods, one period for the first
    /// sample (a gap of more than twenty periods is not integrated as one).
    pub fn imu(period_ns: u64) -> Self {
        Self {
            min_s: seconds(period_ns / 4),
            max_s: seconds(period_ns * 20),
            first_s: seconds(period_ns),
        }
    }
}

/// `ns` in seconds, as every stage converts a sample interval.
fn seconds(ns: u64) -> f32 {
    ns as f32 * 1e-9
}

/// The sensor time of the last trigger sample, and the window its successors' `dt` is
/// clamped to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampleInterval {
    window: DtWindow,
    last_ns: Option<u64>,
}

impl SampleInterval {
    /// No sample yet.
    pub const fn new(window: DtWindow) -> Self {
        Self {
            window,
            last_ns: None,
        }
    }

    /// The `dt` up to the sample of sensor time `t_ns` [s], which becomes the last one.
    pub fn next(&mut self, t_ns: u64) -> f32 {
        let w = self.window;
        let dt = match self.last_ns {
            None => w.first_s,
            Some(last) => seconds(t_ns.saturating_sub(last)).clamp(w.min_s, w.max_s),
        };
        self.last_ns = Some(t_ns);
        dt
    }

    /// The sensor time of the last sample [ns], if any.
    pub fn last_ns(&self) -> Option<u64> {
        self.last_ns
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
    )]
    use super::*;

    #[test]
    fn dt_is_the_interval_of_sample_times_clamped_to_the_window() {
        let mut rate = SampleInterval::new(DtWindow::RATE);
        assert_eq!(rate.next(5_000_000), 0.001_25, "the first sample");
        assert_eq!(rate.next(6_250_000), seconds(1_250_000));
        assert_eq!(rate.last_ns(), Some(6_250_000));
        // A duplicate (or a sample from the past) is the shortest dt, never zero.
        assert_eq!(rate.next(6_250_000), 0.000_125);
        assert_eq!(rate.next(1_000), 0.000_125);
        // A gap is the longest dt, not integrated as one long step.
        assert_eq!(rate.next(1_000_000_000), 0.02);
        let mut position = SampleInterval::new(DtWindow::POSITION);
        position.next(0);
        assert_eq!(position.next(10_000_000), seconds(10_000_000));
        assert_eq!(position.next(10_500_000), 0.002);
        assert_eq!(position.next(900_000_000), 0.04);
    }

    #[test]
    fn the_imu_window_spans_a_quarter_to_twenty_periods() {
        let w = DtWindow::imu(1_250_000);
        assert_eq!(w.first_s, seconds(1_250_000));
        let mut imu = SampleInterval::new(w);
        assert_eq!(imu.next(0), w.first_s);
        assert_eq!(imu.next(1_250_000), w.first_s);
        assert_eq!(imu.next(1_300_000), seconds(312_500));
        assert_eq!(imu.next(1_000_000_000), seconds(25_000_000));
    }
}
