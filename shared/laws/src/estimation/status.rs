//! What the estimator says about itself, for logs and tools (PX4 `estimator_status`,
//! `estimator_innovations`, `estimator_states`): the innovation test ratios and innovations
//! of each sensor's last fusion, the filter's states and variances, and the position–velocity
//! covariance by which its consistency is judged against a simulator's truth (NEES, the
//! normalised estimation error squared: eᵀ P⁻¹ e, whose mean is the dimension, 6, for a
//! consistent filter).
//!
//! No control stage reads it: it goes out beside the local position, at its rate.

use super::EstimatorFilter;
use super::imu_voting::ImuVoteReport;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// States in [`EstimatorStatus::states`]: PX4's `estimator_states` order less the wind —
/// quaternion (4), velocity NED (3), position NED (3), gyro bias (3, delta angle per second),
/// accelerometer bias (3), earth field NED (3), body field (3).
pub const STATE_COUNT: usize = 22;
/// Error-state variances in [`EstimatorStatus::variances`]: attitude (3, rad²), then the
/// states above after the quaternion.
pub const VARIANCE_COUNT: usize = 21;
/// The NEES dimension: position and velocity.
pub const NEES_DIMENSION: usize = 6;
/// The two-sided 95 % band of a 6-degree χ² variable: a consistent filter's NEES lies in it
/// 95 % of the time.
pub const NEES_BAND_95: (f64, f64) = (1.237, 14.449);

/// Innovation test ratios of each sensor's last fusion: innovation² / (gate² · S), so 1 is
/// at the gate and above it the observation is rejected (PX4 `estimator_status`'s
/// `*_test_ratio`). NaN where the filter has not tested that sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TestRatios {
    /// GPS horizontal position (the larger axis).
    pub gps_pos: f32,
    /// GPS velocity.
    pub gps_vel: f32,
    /// GPS height.
    pub gps_hgt: f32,
    /// Barometric height.
    pub baro: f32,
    /// Magnetometer (the EKF's three axes; the legacy filter's heading).
    pub mag: f32,
}

impl Default for TestRatios {
    fn default() -> Self {
        Self {
            gps_pos: f32::NAN,
            gps_vel: f32::NAN,
            gps_hgt: f32::NAN,
            baro: f32::NAN,
            mag: f32::NAN,
        }
    }
}

impl TestRatios {
    /// In [`crate::model::sensor_faults::FaultySensor`]'s order of the aiding sensors
    /// (position, velocity, GPS height, baro, mag), with their names.
    pub fn named(&self) -> [(&'static str, f32); 5] {
        [
            ("gps_pos", self.gps_pos),
            ("gps_vel", self.gps_vel),
            ("gps_hgt", self.gps_hgt),
            ("baro", self.baro),
            ("mag", self.mag),
        ]
    }
}

/// Innovations of each sensor's last fusion, measurement less prediction (PX4
/// `estimator_innovations`). NaN where the filter did not fuse that observation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Innovations {
    /// GPS north/east position [m].
    pub gps_hpos: [f32; 2],
    /// GPS height, down [m].
    pub gps_vpos: f32,
    /// GPS north/east velocity [m/s].
    pub gps_hvel: [f32; 2],
    /// GPS down velocity [m/s].
    pub gps_vvel: f32,
    /// Barometric height, down [m].
    pub baro_vpos: f32,
    /// Magnetic field, body [gauss].
    pub mag_field: [f32; 3],
    /// Heading [rad] (the legacy filter's magnetometer observation).
    pub heading: f32,
}

impl Default for Innovations {
    fn default() -> Self {
        Self {
            gps_hpos: [f32::NAN; 2],
            gps_vpos: f32::NAN,
            gps_hvel: [f32::NAN; 2],
            gps_vvel: f32::NAN,
            baro_vpos: f32::NAN,
            mag_field: [f32::NAN; 3],
            heading: f32::NAN,
        }
    }
}

/// The estimator's report of itself at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatorStatus {
    /// The filter that runs.
    pub filter: EstimatorFilter,
    /// Test ratios of the last fusions.
    pub test_ratios: TestRatios,
    /// Innovations of the last fusions.
    pub innovations: Innovations,
    /// States (see [`STATE_COUNT`]); NaN where the filter has no such state.
    pub states: [f32; STATE_COUNT],
    /// Variances (see [`VARIANCE_COUNT`]); NaN where the filter has none.
    pub variances: [f32; VARIANCE_COUNT],
    /// Covariance of [position; velocity] (NED), the upper triangle row by row.
    pub pos_vel_covariance: [f32; 21],
    /// GPS is being fused.
    pub gps_fusing: bool,
    /// The IMU vote (PX4 `sensors_status_imu`).
    pub imu_vote: ImuVoteReport,
}

impl Default for EstimatorStatus {
    fn default() -> Self {
        Self {
            filter: EstimatorFilter::default(),
            test_ratios: TestRatios::default(),
            innovations: Innovations::default(),
            states: [f32::NAN; STATE_COUNT],
            variances: [f32::NAN; VARIANCE_COUNT],
            pos_vel_covariance: [f32::NAN; 21],
            gps_fusing: false,
            imu_vote: ImuVoteReport::default(),
        }
    }
}

/// The upper triangle of a symmetric 6×6 matrix, row by row.
pub fn upper_triangle(m: &SMatrix<f32, 6, 6>) -> [f32; 21] {
    let mut out = [0.0; 21];
    let mut k = 0;
    for i in 0..6 {
        for j in i..6 {
            out[k] = m[(i, j)];
            k += 1;
        }
    }
    out
}

impl EstimatorStatus {
    /// The position–velocity covariance as a matrix.
    pub fn pos_vel_matrix(&self) -> SMatrix<f64, 6, 6> {
        let mut m = SMatrix::<f64, 6, 6>::zeros();
        let mut k = 0;
        for i in 0..6 {
            for j in i..6 {
                let v = f64::from(self.pos_vel_covariance[k]);
                m[(i, j)] = v;
                m[(j, i)] = v;
                k += 1;
            }
        }
        m
    }

    /// NEES of `error` = [position; velocity] estimate less truth (NED): eᵀ P⁻¹ e; `None`
    /// when the covariance is missing or not positive definite.
    pub fn nees(&self, error: &[f64; NEES_DIMENSION]) -> Option<f64> {
        let cholesky = self.pos_vel_matrix().cholesky()?;
        let e = SVector::<f64, 6>::from_column_slice(error);
        let x = cholesky.solve(&e);
        let n = e.dot(&x);
        n.is_finite().then_some(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nees_is_the_error_weighed_by_the_inverse_covariance() {
        let mut m = SMatrix::<f32, 6, 6>::identity() * 4.0;
        // Position north and velocity north correlated.
        m[(0, 3)] = 1.0;
        m[(3, 0)] = 1.0;
        let status = EstimatorStatus {
            pos_vel_covariance: upper_triangle(&m),
            ..EstimatorStatus::default()
        };
        assert_eq!(status.pos_vel_matrix().map(|x| x as f32), m);
        // Uncorrelated axes: (2 / 2σ)² = 1 each.
        let n = status.nees(&[0.0, 2.0, 2.0, 0.0, 0.0, 0.0]).unwrap();
        assert!((n - 2.0).abs() < 1e-9, "{n}");
        // Correlated pair: eᵀ P⁻¹ e with P = [[4, 1], [1, 4]] and e = (1, 1): 2 / 5.
        let n = status.nees(&[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]).unwrap();
        assert!((n - 0.4).abs() < 1e-9, "{n}");
        // No covariance, or one that is not positive definite: no NEES.
        assert!(EstimatorStatus::default().nees(&[0.0; 6]).is_none());
        let negative = EstimatorStatus {
            pos_vel_covariance: upper_triangle(&(SMatrix::<f32, 6, 6>::identity() * -1.0)),
            ..EstimatorStatus::default()
        };
        assert!(negative.nees(&[1.0; 6]).is_none());
    }
}
