//! Hover thrust estimation after PX4's `mc_hover_thrust_estimator`
//! (`ZeroOrderHoverThrustEkf`): a one-state Kalman filter on the hover thrust h with the
//! measurement model a_z = g − g·T/h (NED, T = collective thrust), innovation gating, and a
//! validity flag once the estimate has settled. Its output feeds
//! [`PositionControl::update_hover_thrust`](crate::control::position_control::PositionControl::update_hover_thrust).

use crate::math::ONE_G;
use serde::{Deserialize, Serialize};

/// Hover thrust estimator tuning (HTE_* parameters).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoverThrustEstimatorParams {
    /// Process noise of the hover thrust [1/s^½] (HTE_HT_NOISE).
    pub hover_thrust_noise: f32,
    /// Vertical acceleration measurement noise [m/s²].
    pub accel_noise: f32,
    /// Innovation gate [σ] (HTE_ACC_GATE).
    pub accel_gate: f32,
    /// Initial 1σ uncertainty of the hover thrust (HTE_HT_ERR_INIT).
    pub initial_error: f32,
    /// No update above this vertical speed [m/s] (HTE_VZ_THR).
    pub max_vertical_speed: f32,
    /// No update above this horizontal speed [m/s] (HTE_VXY_THR).
    pub max_horizontal_speed: f32,
    /// The estimate is valid once its 1σ is below this.
    pub valid_sigma: f32,
}

impl Default for HoverThrustEstimatorParams {
    fn default() -> Self {
        Self {
            hover_thrust_noise: 0.0036,
            accel_noise: 0.5,
            accel_gate: 3.0,
            initial_error: 0.1,
            max_vertical_speed: 2.0,
            max_horizontal_speed: 10.0,
            valid_sigma: 0.03,
        }
    }
}

/// One-state hover thrust filter.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HoverThrustEstimator {
    params: HoverThrustEstimatorParams,
    hover_thrust: f32,
    variance: f32,
    rejected: u32,
}

impl HoverThrustEstimator {
    /// Starts at `initial` (MPC_THR_HOVER).
    pub fn new(params: HoverThrustEstimatorParams, initial: f32) -> Self {
        let mut s = Self {
            params,
            hover_thrust: initial,
            variance: 0.0,
            rejected: 0,
        };
        s.reset(initial);
        s
    }

    /// Back to `initial` with the initial uncertainty (on the ground).
    pub fn reset(&mut self, initial: f32) {
        self.hover_thrust = initial.clamp(0.1, 0.9);
        self.variance = self.params.initial_error * self.params.initial_error;
    }

    /// Current estimate.
    pub fn hover_thrust(&self) -> f32 {
        self.hover_thrust
    }

    /// `true` once the estimate is confident.
    pub fn valid(&self) -> bool {
        self.variance.sqrt() < self.params.valid_sigma
    }

    /// Measurements rejected by the gate (telemetry).
    pub fn rejected(&self) -> u32 {
        self.rejected
    }

    /// One update with collective thrust `thrust` ∈ (0, 1], measured vertical acceleration
    /// `accel_z` (NED) [m/s²], vertical and horizontal speed [m/s] and `dt` [s].
    pub fn update(&mut self, thrust: f32, accel_z: f32, vz: f32, vxy: f32, dt: f32) {
        let p = &self.params;
        self.variance += p.hover_thrust_noise * p.hover_thrust_noise * dt.max(0.0);
        let inputs_ok = thrust.is_finite() && thrust > 0.05 && accel_z.is_finite() && dt > 0.0;
        let slow = vz.abs() < p.max_vertical_speed && vxy < p.max_horizontal_speed;
        if !inputs_ok || !slow {
            return;
        }
        let h = self.hover_thrust;
        let predicted = ONE_G - ONE_G * thrust / h;
        let innovation = accel_z - predicted;
        let jacobian = ONE_G * thrust / (h * h);
        let s = jacobian * self.variance * jacobian + p.accel_noise * p.accel_noise;
        if innovation * innovation > p.accel_gate * p.accel_gate * s {
            self.rejected += 1;
            return;
        }
        let gain = self.variance * jacobian / s;
        self.hover_thrust = (h + gain * innovation).clamp(0.1, 0.9);
        self.variance = ((1.0 - gain * jacobian) * self.variance).max(1e-8);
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
    fn converges_to_the_thrust_that_holds_altitude() {
        let mut hte = HoverThrustEstimator::new(HoverThrustEstimatorParams::default(), 0.6);
        assert!(!hte.valid());
        // True hover thrust 0.73: at T = 0.73 the vehicle does not accelerate.
        for _ in 0..1000 {
            hte.update(0.73, 0.0, 0.0, 0.0, 0.01);
        }
        assert!(
            (hte.hover_thrust() - 0.73).abs() < 0.005,
            "{}",
            hte.hover_thrust()
        );
        assert!(hte.valid());
    }

    #[test]
    fn acceleration_changes_the_estimate_consistently() {
        // T = 0.6 and accelerating down at 1 m/s² ⇒ h = T·g/(g − a) > 0.6.
        let mut hte = HoverThrustEstimator::new(HoverThrustEstimatorParams::default(), 0.5);
        for _ in 0..3000 {
            hte.update(0.6, 1.0, 0.0, 0.0, 0.01);
        }
        let expected = 0.6 * ONE_G / (ONE_G - 1.0);
        assert!(
            (hte.hover_thrust() - expected).abs() < 0.01,
            "{}",
            hte.hover_thrust()
        );
    }

    #[test]
    fn outliers_fast_motion_and_nan_are_ignored() {
        let mut hte = HoverThrustEstimator::new(HoverThrustEstimatorParams::default(), 0.6);
        for _ in 0..500 {
            hte.update(0.6, 0.0, 0.0, 0.0, 0.01);
        }
        let settled = hte.hover_thrust();
        hte.update(0.6, 50.0, 0.0, 0.0, 0.01);
        assert_eq!(hte.rejected(), 1);
        hte.update(0.6, f32::NAN, 0.0, 0.0, 0.01);
        hte.update(f32::NAN, 0.0, 0.0, 0.0, 0.01);
        hte.update(0.9, 0.0, 3.0, 0.0, 0.01);
        assert_eq!(hte.hover_thrust(), settled);
    }
}
