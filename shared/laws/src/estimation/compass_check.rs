//! The compass against the gyro: the earth's field, seen from the body, turns only as the
//! body turns. A field direction that jumps where the gyro says the body did not is a compass
//! fault — a compass knocked or mounted wrong, a magnet brought near — that the filter's gate
//! may not see: with the field states as uncertain as they are in flight, a compass turned 90°
//! about the body z axis passes EKF2_MAG_GATE (3σ of EKF2_MAG_NOISE and the field states'
//! variance, per axis) and is absorbed as hard iron and yaw error.
//!
//! Each magnetometer sample is compared with the previous consistent one rotated by the gyro
//! since (the field is fixed in NED: `m_now = Rᵀ m_then`, R the body's rotation in between).
//! The check looks at the change between samples only, so a slowly varying error — the hard
//! iron as the body turns, a current through the wiring — does not add up. No PX4 counterpart
//! (PX4 and ArduPilot compare compasses with each other, and PX4's yaw estimator recovers
//! afterwards); the gyro is the one sensor that sees every compass step.
//!
//! What it cannot tell: whether the compass or the gyro is wrong. So the compass is kept out of
//! fusion on this check alone for at most [`INCONSISTENT_HOLD_S`]; then the check takes the
//! compass's direction as the new reference and the filter's gate decides.

use crate::math::{Quat, Vec3, quat_normalized, rotate_vector_inverse};
use serde::{Deserialize, Serialize};

use super::ekf::output_predictor::quat_from_rotation_vector;

/// A field direction this far from the gyro's prediction is inconsistent [rad] (15°: a
/// magnetometer's noise turns it well under a degree between samples, a 90° yaw error of the
/// compass about 37° at the field's 63° inclination).
pub const COMPASS_GYRO_LIMIT_RAD: f32 = 0.26;
/// Inconsistent samples in a row before the compass is (a lone outlier is no fault).
pub const INCONSISTENT_SAMPLES: u32 = 2;
/// The longest the check alone keeps the compass out [s].
pub const INCONSISTENT_HOLD_S: f64 = 2.0;

/// The check's state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompassGyroCheck {
    /// The last consistent field direction, body frame (unit).
    reference: Option<Vec3>,
    /// The body's rotation since that sample.
    rotation: Quat,
    inconsistent_run: u32,
    inconsistent_since_ns: Option<u64>,
    inconsistent: bool,
}

impl Default for CompassGyroCheck {
    fn default() -> Self {
        Self {
            reference: None,
            rotation: Quat::identity(),
            inconsistent_run: 0,
            inconsistent_since_ns: None,
            inconsistent: false,
        }
    }
}

impl CompassGyroCheck {
    /// The body turned at `gyro` [rad/s] for `dt` [s]; a non-finite rate forgets the reference
    /// (nothing to predict with).
    pub fn rotate(&mut self, gyro: &Vec3, dt: f32) {
        if !crate::math::all_finite(gyro) {
            self.reset();
            return;
        }
        let step = quat_from_rotation_vector(&(gyro * dt));
        self.rotation = quat_normalized(&(self.rotation * step));
    }

    /// Forgets the reference (the gyro changed: its rotation since is not the body's).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Judges the field `field` [gauss, body] sampled at `time_ns`: `true` if it may be fused.
    pub fn sample(&mut self, time_ns: u64, field: &Vec3) -> bool {
        let norm = field.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return true;
        }
        let measured = field / norm;
        let Some(reference) = self.reference else {
            self.take(measured);
            return true;
        };
        let predicted = rotate_vector_inverse(&self.rotation, &reference);
        let angle = predicted
            .cross(&measured)
            .norm()
            .atan2(predicted.dot(&measured));
        if angle <= COMPASS_GYRO_LIMIT_RAD {
            self.take(measured);
            return true;
        }
        self.inconsistent_run += 1;
        if self.inconsistent_run >= INCONSISTENT_SAMPLES {
            let since = *self.inconsistent_since_ns.get_or_insert(time_ns);
            if time_ns.saturating_sub(since) as f64 >= INCONSISTENT_HOLD_S * 1e9 {
                // Either may be wrong: the filter's gate decides from here.
                self.take(measured);
                return true;
            }
            self.inconsistent = true;
        }
        !self.inconsistent
    }

    /// `true` while the compass disagrees with the gyro.
    pub fn inconsistent(&self) -> bool {
        self.inconsistent
    }

    fn take(&mut self, measured: Vec3) {
        *self = Self {
            reference: Some(measured),
            ..Self::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::quat_from_euler321;

    const DT: f32 = 0.00125;
    /// 0.5 gauss at 63° inclination, 3° declination, NED.
    fn earth() -> Vec3 {
        let f = crate::model::SensorParams::field_from(0.05, 1.1, 0.5);
        Vec3::new(f.x as f32, f.y as f32, f.z as f32)
    }

    /// Flies a yaw rate of `rate` for `seconds`, a compass sample every 8th IMU step, its
    /// heading off by `compass_yaw(t)`; the times the check refused a sample.
    fn fly(rate: f32, seconds: f32, compass_yaw: impl Fn(f32) -> f32) -> Vec<f32> {
        let mut check = CompassGyroCheck::default();
        let mut refused = Vec::new();
        let steps = (seconds / DT) as u32;
        for k in 0..steps {
            let t = k as f32 * DT;
            check.rotate(&Vec3::new(0.0, 0.0, rate), DT);
            if k % 8 == 0 {
                let attitude = quat_from_euler321(0.1, -0.05, rate * t);
                let body = rotate_vector_inverse(&attitude, &earth());
                let wrong =
                    rotate_vector_inverse(&quat_from_euler321(0.0, 0.0, compass_yaw(t)), &body);
                if !check.sample((f64::from(t) * 1e9) as u64, &wrong) {
                    refused.push(t);
                }
            }
        }
        refused
    }

    #[test]
    fn a_compass_that_turns_with_the_body_is_consistent() {
        assert!(fly(2.0, 5.0, |_| 0.0).is_empty());
        // A slow error (hard iron seen turning, a current) is not a step.
        assert!(fly(1.0, 5.0, |t| 0.2 * t).is_empty());
    }

    #[test]
    fn a_compass_turned_90_degrees_is_refused_from_its_second_sample_until_it_is_back() {
        let refused = fly(0.5, 3.0, |t| {
            if (1.0..1.5).contains(&t) {
                core::f32::consts::FRAC_PI_2
            } else {
                0.0
            }
        });
        let first = refused.first().copied().unwrap_or(f32::NAN);
        let last = refused.last().copied().unwrap_or(f32::NAN);
        // The second inconsistent sample (10 ms later) until the compass is back.
        assert!((first - 1.01).abs() < 0.005, "{refused:?}");
        assert!(last < 1.5 && last > 1.48, "{refused:?}");
        // A lone outlier is no fault.
        let lone = fly(
            0.5,
            2.0,
            |t| if (1.0..1.005).contains(&t) { 1.5 } else { 0.0 },
        );
        assert!(lone.is_empty(), "{lone:?}");
    }

    #[test]
    fn a_compass_turned_for_good_is_refused_for_the_hold_then_the_filter_decides() {
        // Turned for good: refused for INCONSISTENT_HOLD_S, then taken as the new reference.
        let refused = fly(0.0, 5.0, |t| if t >= 1.0 { 1.2 } else { 0.0 });
        let last = refused.last().copied().unwrap_or(f32::NAN);
        assert!(
            (last - (1.01 + INCONSISTENT_HOLD_S as f32)).abs() < 0.02,
            "{last}"
        );
        // A gyro failover forgets the reference: the next sample is taken as it is.
        let mut check = CompassGyroCheck::default();
        assert!(check.sample(0, &earth()));
        check.reset();
        assert!(check.sample(1, &(-earth())));
        assert!(!check.inconsistent());
    }
}
