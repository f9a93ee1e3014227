//! How well an estimator did against the simulator's ground truth: RMS errors of position,
//! velocity, attitude and heading over every estimate that claimed to be valid (what
//! `rtflight sim --json` reports as `estimation`).

use super::{AttitudeEstimate, LocalPosition};
use crate::geo::MapProjection;
use crate::math::{Euler321, Quat, Vec3, wrap_pi};
use crate::stages::types::GroundTruth;

/// Sums of squared errors; [`EstimationAccuracy::report`] gives the RMS.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimationAccuracy {
    position: f64,
    vertical: f64,
    velocity: f64,
    attitude: f64,
    yaw: f64,
    position_samples: u64,
    attitude_samples: u64,
    max_position: f64,
}

/// RMS errors of an estimator's flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccuracyReport {
    /// Position [m].
    pub position_rmse_m: f64,
    /// Of which vertical [m].
    pub vertical_rmse_m: f64,
    /// Velocity [m/s].
    pub velocity_rmse_mps: f64,
    /// Attitude (the angle of the rotation between estimate and truth) [deg].
    pub attitude_rmse_deg: f64,
    /// Heading [deg].
    pub yaw_rmse_deg: f64,
    /// The largest position error [m].
    pub max_position_error_m: f64,
    /// Valid position estimates compared.
    pub position_samples: u64,
}

/// The error of `local`'s position against `truth`, NED [m] (`None` while the estimate is
/// not valid). The truth's origin is home at (`home_lat`, `home_lon`, `home_alt`): the
/// estimate is taken to the truth's frame through its own origin, so an origin set at a noisy
/// first fix counts as the error it is.
pub fn position_error(
    truth: &GroundTruth,
    local: &LocalPosition,
    (home_lat, home_lon, home_alt): (f64, f64, f64),
) -> Option<[f64; 3]> {
    if !(local.xy_valid && local.z_valid && local.ref_lat.is_finite()) {
        return None;
    }
    let (lat, lon) = MapProjection::new(local.ref_lat, local.ref_lon)
        .reproject(f64::from(local.position.x), f64::from(local.position.y));
    let (north, east) = MapProjection::new(home_lat, home_lon).project(lat, lon);
    let down = home_alt - (f64::from(local.ref_alt) - f64::from(local.position.z));
    Some([
        north - truth.position.x,
        east - truth.position.y,
        down - truth.position.z,
    ])
}

impl EstimationAccuracy {
    /// Compares `local` (when its position is valid) with `truth` (see [`position_error`]).
    pub fn observe_position(
        &mut self,
        truth: &GroundTruth,
        local: &LocalPosition,
        home: (f64, f64, f64),
    ) {
        let Some(e) = position_error(truth, local, home) else {
            return;
        };
        let e2 = e.iter().map(|x| x * x).sum::<f64>();
        self.position += e2;
        self.vertical += e[2] * e[2];
        self.max_position = self.max_position.max(e2.sqrt());
        let v = &local.velocity;
        let ev = [
            f64::from(v.x) - truth.velocity.x,
            f64::from(v.y) - truth.velocity.y,
            f64::from(v.z) - truth.velocity.z,
        ];
        self.velocity += ev.iter().map(|x| x * x).sum::<f64>();
        self.position_samples += 1;
    }

    /// Compares `attitude` with `truth`'s.
    pub fn observe_attitude(&mut self, truth: &GroundTruth, attitude: &AttitudeEstimate) {
        let t = &truth.attitude;
        let truth_q = Quat::new(t.w as f32, t.i as f32, t.j as f32, t.k as f32);
        let e = crate::math::quat_inverse(&truth_q) * attitude.q;
        let angle = 2.0 * Vec3::new(e.i, e.j, e.k).norm().atan2(e.w.abs());
        let yaw = wrap_pi(Euler321::from_quat(&attitude.q).yaw - Euler321::from_quat(&truth_q).yaw);
        self.attitude += f64::from(angle).powi(2);
        self.yaw += f64::from(yaw).powi(2);
        self.attitude_samples += 1;
    }

    /// The RMS errors (NaN without samples).
    pub fn report(&self) -> AccuracyReport {
        let rms = |sum: f64, n: u64| (sum / n as f64).sqrt();
        AccuracyReport {
            position_rmse_m: rms(self.position, self.position_samples),
            vertical_rmse_m: rms(self.vertical, self.position_samples),
            velocity_rmse_mps: rms(self.velocity, self.position_samples),
            attitude_rmse_deg: rms(self.attitude, self.attitude_samples).to_degrees(),
            yaw_rmse_deg: rms(self.yaw, self.attitude_samples).to_degrees(),
            max_position_error_m: self.max_position,
            position_samples: self.position_samples,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Vec3d, quat_from_euler321};

    #[test]
    fn errors_are_measured_in_the_truths_frame_through_the_estimates_origin() {
        let home = (47.0, 8.0, 500.0);
        let truth = GroundTruth {
            position: Vec3d::new(10.0, 0.0, -5.0),
            velocity: Vec3d::zeros(),
            attitude: crate::math::Quatd::identity(),
            angular_velocity: Vec3d::zeros(),
            acceleration: Vec3d::zeros(),
            on_ground: false,
            motor_command: [0.0; crate::model::MAX_ROTORS],
            motor_count: 4,
        };
        // An origin 1 m north of home, an estimate 9 m north of it and 0.5 m high: exact.
        let (lat, lon) = MapProjection::new(47.0, 8.0).reproject(1.0, 0.0);
        let mut local = LocalPosition {
            position: Vec3::new(9.0, 0.0, -5.5),
            velocity: Vec3::new(0.0, 0.3, 0.0),
            xy_valid: true,
            z_valid: true,
            ref_lat: lat,
            ref_lon: lon,
            ref_alt: 499.5,
            ..LocalPosition::default()
        };
        let mut a = EstimationAccuracy::default();
        a.observe_position(&truth, &local, home);
        local.xy_valid = false;
        a.observe_position(&truth, &local, home);
        let yawed = AttitudeEstimate {
            q: quat_from_euler321(0.0, 0.0, 0.1),
        };
        a.observe_attitude(&truth, &yawed);
        let r = a.report();
        assert!(r.position_rmse_m < 1e-3, "{r:?}");
        assert!((r.velocity_rmse_mps - 0.3).abs() < 1e-6);
        assert_eq!(r.position_samples, 1, "an invalid estimate is not compared");
        assert!((r.yaw_rmse_deg - 0.1f64.to_degrees()).abs() < 1e-3);
        assert!((r.attitude_rmse_deg - 0.1f64.to_degrees()).abs() < 1e-3);
        assert!(
            EstimationAccuracy::default()
                .report()
                .position_rmse_m
                .is_nan()
        );
    }
}
