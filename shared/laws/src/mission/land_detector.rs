//! Multicopter land detection, simplified from PX4 `MulticopterLandDetector`
//! (`src/modules/land_detector/`): ground contact = low vertical and horizontal speed with low
//! thrust; maybe-landed = ground contact with thrust near its minimum; landed = maybe-landed
//! held for the trigger time. Disarmed vehicles are landed by definition.

use serde::{Deserialize, Serialize};

/// Land detector tuning (LNDMC_* parameters).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandDetectorParams {
    /// Maximum vertical speed on the ground [m/s] (LNDMC_Z_VEL_MAX).
    pub max_vertical_speed: f32,
    /// Maximum horizontal speed on the ground [m/s] (LNDMC_XY_VEL_MAX).
    pub max_horizontal_speed: f32,
    /// Time maybe-landed must hold before landed [s] (LNDMC_TRIG_TIME).
    pub trigger_time: f32,
    /// Minimum collective thrust in flight (MPC_THR_MIN).
    pub thrust_min: f32,
    /// Hover thrust (MPC_THR_HOVER).
    pub thrust_hover: f32,
    /// Fraction of (hover − min) below which thrust counts as low for ground contact
    /// (LNDMC_LOW_T_THR).
    pub low_thrust_threshold: f32,
}

impl Default for LandDetectorParams {
    fn default() -> Self {
        Self {
            max_vertical_speed: 0.5,
            max_horizontal_speed: 1.5,
            trigger_time: 1.0,
            thrust_min: 0.12,
            thrust_hover: 0.5,
            low_thrust_threshold: 0.3,
        }
    }
}

/// Land detector inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandDetectorInput {
    /// Time [ns].
    pub time_ns: u64,
    /// Armed.
    pub armed: bool,
    /// Vertical velocity, NED [m/s].
    pub vz: f32,
    /// Horizontal speed [m/s].
    pub vxy: f32,
    /// Collective thrust setpoint ∈ [0, 1].
    pub thrust: f32,
}

/// Land detector outputs (PX4 `vehicle_land_detected`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LandDetected {
    /// Touching the ground with low thrust.
    pub ground_contact: bool,
    /// Ground contact with minimal thrust.
    pub maybe_landed: bool,
    /// Landed.
    pub landed: bool,
}

/// Land detector with its hysteresis state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LandDetector {
    params: LandDetectorParams,
    maybe_landed_since: Option<u64>,
    state: LandDetected,
}

impl LandDetector {
    /// A detector that starts landed.
    pub fn new(params: LandDetectorParams) -> Self {
        Self {
            params,
            maybe_landed_since: None,
            state: LandDetected {
                ground_contact: true,
                maybe_landed: true,
                landed: true,
            },
        }
    }

    /// Current state.
    pub fn state(&self) -> LandDetected {
        self.state
    }

    /// Updates the detector.
    pub fn update(&mut self, input: &LandDetectorInput) -> LandDetected {
        let p = &self.params;
        if !input.armed {
            self.maybe_landed_since = Some(input.time_ns);
            self.state = LandDetected {
                ground_contact: true,
                maybe_landed: true,
                landed: true,
            };
            return self.state;
        }
        let span = (p.thrust_hover - p.thrust_min).max(0.0);
        // NaN speeds or thrust never count as "still", so an invalid estimate never lands.
        let still = input.vz.abs() < p.max_vertical_speed && input.vxy < p.max_horizontal_speed;
        let low_thrust = input.thrust < p.thrust_min + p.low_thrust_threshold * span;
        let minimal_thrust = input.thrust <= p.thrust_min + 0.1 * span;
        let ground_contact = still && low_thrust;
        let maybe_landed = ground_contact && minimal_thrust;
        if maybe_landed {
            let since = *self.maybe_landed_since.get_or_insert(input.time_ns);
            let held = input.time_ns.saturating_sub(since) as f64 * 1e-9;
            self.state.landed = held >= f64::from(p.trigger_time);
        } else {
            self.maybe_landed_since = None;
            if !ground_contact {
                self.state.landed = false;
            }
        }
        self.state.ground_contact = ground_contact;
        self.state.maybe_landed = maybe_landed;
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(t_s: f64, vz: f32, thrust: f32) -> LandDetectorInput {
        LandDetectorInput {
            time_ns: (t_s * 1e9) as u64,
            armed: true,
            vz,
            vxy: 0.0,
            thrust,
        }
    }

    #[test]
    fn disarmed_is_landed() {
        let mut d = LandDetector::new(LandDetectorParams::default());
        let s = d.update(&LandDetectorInput {
            armed: false,
            ..input(0.0, 3.0, 0.9)
        });
        assert!(s.landed && s.maybe_landed && s.ground_contact);
    }

    #[test]
    fn climbing_with_thrust_is_not_landed() {
        let mut d = LandDetector::new(LandDetectorParams::default());
        let s = d.update(&input(0.0, -1.0, 0.6));
        assert!(!s.landed && !s.ground_contact);
    }

    #[test]
    fn minimal_thrust_and_no_motion_lands_after_the_trigger_time() {
        let mut d = LandDetector::new(LandDetectorParams::default());
        d.update(&input(0.0, -1.0, 0.6));
        assert!(!d.update(&input(0.1, 0.0, 0.12)).landed);
        assert!(d.state().maybe_landed);
        assert!(!d.update(&input(1.0, 0.0, 0.12)).landed);
        assert!(d.update(&input(1.15, 0.0, 0.12)).landed);
    }

    #[test]
    fn low_but_not_minimal_thrust_is_ground_contact_only() {
        let mut d = LandDetector::new(LandDetectorParams::default());
        d.update(&input(0.0, -1.0, 0.6));
        let s = d.update(&input(0.1, 0.1, 0.2));
        assert!(s.ground_contact && !s.maybe_landed && !s.landed);
    }

    #[test]
    fn nan_speed_never_counts_as_landed() {
        let mut d = LandDetector::new(LandDetectorParams::default());
        d.update(&input(0.0, -1.0, 0.6));
        for i in 1..40 {
            assert!(!d.update(&input(f64::from(i) * 0.1, f32::NAN, 0.0)).landed);
        }
    }
}
