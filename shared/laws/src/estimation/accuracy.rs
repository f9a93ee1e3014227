//! How well an estimator did against the simulator's ground truth: RMS errors of position,
//! velocity, attitude and heading over every estimate that claimed to be valid, the bias
//! estimates' errors, the filter's consistency (NEES over position and velocity, against its
//! χ² band) and its innovation test ratios (what `rtflight sim --json` and `fly --json`
//! report as `estimation`).

use super::status::{EstimatorStatus, NEES_BAND_95};
use super::{AttitudeEstimate, LocalPosition};
use crate::geo::MapProjection;
use crate::math::{Euler321, Quat, Vec3, Vec3d, wrap_pi};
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
    nees: f64,
    nees_samples: u64,
    nees_in_band: u64,
    nees_above_band: u64,
    ratios: [RatioSums; 5],
    gyro_bias: f64,
    accel_bias: f64,
    gyro_bias_axes: u64,
    accel_bias_axes: u64,
}

/// One sensor's test ratios over a flight.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct RatioSums {
    sum: f64,
    max: f64,
    samples: u64,
    over_gate: u64,
}

/// One sensor's innovation test ratios over a flight (1 = at the gate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatioReport {
    /// The observation's name (`gps_pos`, `gps_vel`, `gps_hgt`, `baro`, `mag`).
    pub name: &'static str,
    /// Mean over the reports [-].
    pub mean: f64,
    /// The largest [-].
    pub max: f64,
    /// Share of the reports above the gate (rejected) [-].
    pub over_gate_fraction: f64,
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
    /// Mean NEES over position and velocity (6 for a consistent filter).
    pub nees_mean: f64,
    /// Share of the NEES samples inside the χ² 95 % band (0.95 for a consistent filter).
    pub nees_in_band_fraction: f64,
    /// Share above it: the filter surer than its errors allow (0.025 for a consistent
    /// filter; below the band it is only the more cautious).
    pub nees_above_band_fraction: f64,
    /// NEES samples.
    pub nees_samples: u64,
    /// Gyro bias estimate against the sensor's, RMS per axis [rad/s].
    pub gyro_bias_rmse_radps: f64,
    /// Accelerometer bias estimate against the sensor's, RMS per axis estimated [m/s²].
    pub accel_bias_rmse_mps2: f64,
    /// Each sensor's test ratios (NaN where never tested).
    pub test_ratios: [RatioReport; 5],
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

    /// Judges `status` (published with `local`) against `truth`: the NEES of its position
    /// and velocity error (see [`position_error`]) and its test ratios.
    pub fn observe_status(
        &mut self,
        truth: &GroundTruth,
        local: &LocalPosition,
        status: &EstimatorStatus,
        home: (f64, f64, f64),
    ) {
        for (sums, (_, ratio)) in self.ratios.iter_mut().zip(status.test_ratios.named()) {
            if ratio.is_finite() {
                let r = f64::from(ratio);
                sums.sum += r;
                sums.max = sums.max.max(r);
                sums.samples += 1;
                sums.over_gate += u64::from(r > 1.0);
            }
        }
        let Some(p) = position_error(truth, local, home) else {
            return;
        };
        let v = &local.velocity;
        let error = [
            p[0],
            p[1],
            p[2],
            f64::from(v.x) - truth.velocity.x,
            f64::from(v.y) - truth.velocity.y,
            f64::from(v.z) - truth.velocity.z,
        ];
        if let Some(n) = status.nees(&error) {
            self.nees += n;
            self.nees_samples += 1;
            self.nees_in_band += u64::from((NEES_BAND_95.0..=NEES_BAND_95.1).contains(&n));
            self.nees_above_band += u64::from(n > NEES_BAND_95.1);
        }
    }

    /// Compares `status`'s gyro and accelerometer bias estimates with the sensors' `gyro`
    /// and `accel` biases (the axes the filter estimates).
    pub fn observe_biases(&mut self, status: &EstimatorStatus, gyro: &Vec3d, accel: &Vec3d) {
        for i in 0..3 {
            let g = f64::from(status.states[10 + i]);
            if g.is_finite() {
                self.gyro_bias += (g - gyro[i]).powi(2);
                self.gyro_bias_axes += 1;
            }
            let a = f64::from(status.states[13 + i]);
            if a.is_finite() {
                self.accel_bias += (a - accel[i]).powi(2);
                self.accel_bias_axes += 1;
            }
        }
    }

    /// Pools `other`'s samples into these (several flights judged as one: the RMS over all
    /// their samples, the worst of their worst errors).
    pub fn merge(&mut self, other: &Self) {
        self.position += other.position;
        self.vertical += other.vertical;
        self.velocity += other.velocity;
        self.attitude += other.attitude;
        self.yaw += other.yaw;
        self.position_samples += other.position_samples;
        self.attitude_samples += other.attitude_samples;
        self.max_position = self.max_position.max(other.max_position);
        self.nees += other.nees;
        self.nees_samples += other.nees_samples;
        self.nees_in_band += other.nees_in_band;
        self.nees_above_band += other.nees_above_band;
        for (mine, theirs) in self.ratios.iter_mut().zip(&other.ratios) {
            mine.sum += theirs.sum;
            mine.max = mine.max.max(theirs.max);
            mine.samples += theirs.samples;
            mine.over_gate += theirs.over_gate;
        }
        self.gyro_bias += other.gyro_bias;
        self.accel_bias += other.accel_bias;
        self.gyro_bias_axes += other.gyro_bias_axes;
        self.accel_bias_axes += other.accel_bias_axes;
    }

    /// The RMS errors (NaN without samples).
    pub fn report(&self) -> AccuracyReport {
        let rms = |sum: f64, n: u64| (sum / n as f64).sqrt();
        let names = EstimatorStatus::default().test_ratios.named();
        let test_ratios = core::array::from_fn(|i| {
            let s = &self.ratios[i];
            let n = s.samples as f64;
            RatioReport {
                name: names[i].0,
                mean: s.sum / n,
                max: if s.samples > 0 { s.max } else { f64::NAN },
                over_gate_fraction: s.over_gate as f64 / n,
            }
        });
        AccuracyReport {
            position_rmse_m: rms(self.position, self.position_samples),
            vertical_rmse_m: rms(self.vertical, self.position_samples),
            velocity_rmse_mps: rms(self.velocity, self.position_samples),
            attitude_rmse_deg: rms(self.attitude, self.attitude_samples).to_degrees(),
            yaw_rmse_deg: rms(self.yaw, self.attitude_samples).to_degrees(),
            max_position_error_m: self.max_position,
            position_samples: self.position_samples,
            nees_mean: self.nees / self.nees_samples as f64,
            nees_in_band_fraction: self.nees_in_band as f64 / self.nees_samples as f64,
            nees_above_band_fraction: self.nees_above_band as f64 / self.nees_samples as f64,
            nees_samples: self.nees_samples,
            gyro_bias_rmse_radps: rms(self.gyro_bias, self.gyro_bias_axes),
            accel_bias_rmse_mps2: rms(self.accel_bias, self.accel_bias_axes),
            test_ratios,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::quat_from_euler321;

    /// The truth at rest, level, at `position`.
    fn truth_at(position: Vec3d) -> GroundTruth {
        GroundTruth {
            position,
            velocity: Vec3d::zeros(),
            attitude: crate::math::Quatd::identity(),
            angular_velocity: Vec3d::zeros(),
            acceleration: Vec3d::zeros(),
            on_ground: false,
            motor_command: [0.0; crate::model::MAX_ROTORS],
            motor_count: 4,
        }
    }

    #[test]
    fn errors_are_measured_in_the_truths_frame_through_the_estimates_origin() {
        let home = (47.0, 8.0, 500.0);
        let truth = truth_at(Vec3d::new(10.0, 0.0, -5.0));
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

    #[test]
    fn nees_test_ratios_and_bias_errors_are_gathered_over_the_flight() {
        use crate::estimation::status::upper_triangle;
        let home = (47.0, 8.0, 500.0);
        let truth = truth_at(Vec3d::zeros());
        // 1 m north of the truth with σ = 1 m everywhere: NEES 1 (outside the 6-degree
        // band's lower end); then 3 m: NEES 9 (inside); then 4 m: NEES 16 (above).
        let local = |north: f32| LocalPosition {
            position: Vec3::new(north, 0.0, 0.0),
            velocity: Vec3::zeros(),
            xy_valid: true,
            z_valid: true,
            ref_lat: home.0,
            ref_lon: home.1,
            ref_alt: home.2 as f32,
            ..LocalPosition::default()
        };
        let mut status = EstimatorStatus {
            pos_vel_covariance: upper_triangle(&nalgebra::SMatrix::<f32, 6, 6>::identity()),
            ..EstimatorStatus::default()
        };
        status.test_ratios.gps_pos = 0.5;
        status.test_ratios.baro = 2.0;
        status.states[10..16].copy_from_slice(&[0.01, 0.0, 0.0, f32::NAN, f32::NAN, 0.1]);
        let mut a = EstimationAccuracy::default();
        a.observe_status(&truth, &local(1.0), &status, home);
        status.test_ratios.gps_pos = 1.5;
        a.observe_status(&truth, &local(3.0), &status, home);
        status.test_ratios.gps_pos = 1.0;
        a.observe_status(&truth, &local(4.0), &status, home);
        a.observe_biases(&status, &Vec3d::zeros(), &Vec3d::new(0.0, 0.0, 0.1));
        let r = a.report();
        assert_eq!(r.nees_samples, 3);
        assert!((r.nees_mean - 26.0 / 3.0).abs() < 1e-3, "{r:?}");
        assert!((r.nees_in_band_fraction - 1.0 / 3.0).abs() < 1e-9);
        assert!((r.nees_above_band_fraction - 1.0 / 3.0).abs() < 1e-9);
        let gps = r.test_ratios[0];
        assert_eq!(gps.name, "gps_pos");
        assert!((gps.mean - 1.0).abs() < 1e-6 && (gps.max - 1.5).abs() < 1e-6);
        assert!((gps.over_gate_fraction - 1.0 / 3.0).abs() < 1e-9);
        assert!((r.test_ratios[3].over_gate_fraction - 1.0).abs() < 1e-12);
        assert!(r.test_ratios[4].mean.is_nan(), "mag never tested");
        // Gyro: one axis off by 0.01 of three; accelerometer: only the estimated axis, exact.
        assert!((r.gyro_bias_rmse_radps - (0.0001f64 / 3.0).sqrt()).abs() < 1e-6);
        assert!(r.accel_bias_rmse_mps2 < 1e-6, "{r:?}");
    }
}
