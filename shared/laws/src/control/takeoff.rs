//! The takeoff state machine and upward-velocity ramp of PX4's
//! `src/modules/mc_pos_control/Takeoff/Takeoff.cpp` (px4-reference.md §1.8): disarmed →
//! spool-up (armed for COM_SPOOLUP_TIME) → ready → ramp-up (on want-takeoff) → flight.
//! During the ramp the upward velocity limit rises from −g/MPC_Z_VEL_P_ACC, the value at which
//! the velocity controller demands zero thrust, to the desired climb speed over MPC_TKO_RAMP_T.

use crate::math::ONE_G;
use serde::{Deserialize, Serialize};

/// PX4 `TakeoffState`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Serialize, Deserialize)]
#[repr(u8)]
pub enum TakeoffState {
    /// Motors off.
    #[default]
    Disarmed = 0,
    /// Armed, motors spinning up.
    Spoolup = 1,
    /// Spun up, waiting for a takeoff request.
    ReadyForTakeoff = 2,
    /// Climbing with a ramped velocity limit.
    Rampup = 3,
    /// Flying.
    Flight = 4,
}

/// Takeoff tuning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TakeoffParams {
    /// Motor spool-up time after arming [s] (COM_SPOOLUP_TIME).
    pub spoolup_time: f32,
    /// Duration of the velocity ramp [s] (MPC_TKO_RAMP_T).
    pub ramp_time: f32,
    /// Vertical velocity P gain [(m/s²)/(m/s)] (MPC_Z_VEL_P_ACC), for the ramp start value.
    pub z_vel_p_acc: f32,
}

impl Default for TakeoffParams {
    fn default() -> Self {
        Self {
            spoolup_time: 1.0,
            ramp_time: 3.0,
            z_vel_p_acc: 4.0,
        }
    }
}

/// Takeoff state machine.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Takeoff {
    params: TakeoffParams,
    state: TakeoffState,
    armed_since_ns: Option<u64>,
    ramp_progress: f32,
}

impl Takeoff {
    /// Disarmed.
    pub fn new(params: TakeoffParams) -> Self {
        Self {
            params,
            state: TakeoffState::Disarmed,
            armed_since_ns: None,
            ramp_progress: 0.0,
        }
    }

    /// Current state.
    pub fn state(&self) -> TakeoffState {
        self.state
    }

    /// PX4 `updateTakeoffState` (falls through states in one call, as PX4's switch does).
    pub fn update_state(&mut self, armed: bool, landed: bool, want_takeoff: bool, now_ns: u64) {
        let spooled_up = if armed {
            let since = *self.armed_since_ns.get_or_insert(now_ns);
            now_ns.saturating_sub(since) as f64 * 1e-9 >= f64::from(self.params.spoolup_time)
        } else {
            self.armed_since_ns = None;
            false
        };
        if self.state == TakeoffState::Disarmed && armed {
            self.state = TakeoffState::Spoolup;
        }
        if self.state == TakeoffState::Spoolup && spooled_up {
            self.state = TakeoffState::ReadyForTakeoff;
        }
        if self.state == TakeoffState::ReadyForTakeoff && want_takeoff {
            self.state = TakeoffState::Rampup;
            self.ramp_progress = 0.0;
        }
        if self.state == TakeoffState::Rampup && self.ramp_progress >= 1.0 {
            self.state = TakeoffState::Flight;
        }
        if self.state == TakeoffState::Flight && landed {
            self.state = TakeoffState::ReadyForTakeoff;
        }
        if !armed {
            self.state = TakeoffState::Disarmed;
        }
    }

    /// The controller (re)started while the vehicle is armed and airborne: it is flying, not
    /// waiting to spool up (a cold restart must not cut the thrust of a flying vehicle).
    pub fn assume_flight(&mut self, now_ns: u64) {
        self.state = TakeoffState::Flight;
        self.armed_since_ns = Some(now_ns);
        self.ramp_progress = 1.0;
    }

    /// Upward velocity limit [m/s] for this step: the ramp value while ramping, the initial
    /// value before, `desired_up` in flight (PX4 `updateRamp`).
    pub fn update_ramp(&mut self, dt: f32, desired_up: f32) -> f32 {
        let initial = -ONE_G / self.params.z_vel_p_acc;
        if self.state < TakeoffState::Rampup {
            return initial;
        }
        if self.state == TakeoffState::Rampup {
            if self.params.ramp_time > dt {
                self.ramp_progress += dt / self.params.ramp_time;
            } else {
                self.ramp_progress = 1.0;
            }
            if self.ramp_progress < 1.0 {
                return initial + self.ramp_progress * (desired_up - initial);
            }
        }
        desired_up
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
    )]
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn spools_up_for_the_spoolup_time_then_waits_for_a_takeoff_request() {
        let mut t = Takeoff::new(TakeoffParams::default());
        t.update_state(true, true, false, 0);
        assert_eq!(t.state(), TakeoffState::Spoolup);
        t.update_state(true, true, true, S / 2);
        assert_eq!(t.state(), TakeoffState::Spoolup);
        t.update_state(true, true, false, S);
        assert_eq!(t.state(), TakeoffState::ReadyForTakeoff);
        t.update_state(true, true, true, S + 1);
        assert_eq!(t.state(), TakeoffState::Rampup);
    }

    #[test]
    fn ramp_starts_at_zero_thrust_velocity_and_reaches_the_desired_speed() {
        let mut t = Takeoff::new(TakeoffParams::default());
        assert!((t.update_ramp(0.01, 1.5) + 2.451_662_5).abs() < 1e-5);
        t.update_state(true, true, false, 0);
        t.update_state(true, true, true, S);
        let mut v = 0.0;
        for _ in 0..150 {
            v = t.update_ramp(0.01, 1.5);
        }
        // Halfway through the 3 s ramp.
        assert!(
            (v - (-2.451_662_5 + 0.5 * (1.5 + 2.451_662_5))).abs() < 1e-3,
            "{v}"
        );
        for _ in 0..151 {
            v = t.update_ramp(0.01, 1.5);
            t.update_state(true, false, true, 2 * S);
        }
        assert_eq!(t.state(), TakeoffState::Flight);
        assert_eq!(v, 1.5);
    }

    #[test]
    fn landing_returns_to_ready_and_disarming_to_disarmed() {
        let mut t = Takeoff::new(TakeoffParams {
            ramp_time: 0.0,
            ..TakeoffParams::default()
        });
        t.update_state(true, true, false, 0);
        t.update_state(true, true, true, S);
        t.update_ramp(0.01, 1.0);
        t.update_state(true, false, true, S + 1);
        assert_eq!(t.state(), TakeoffState::Flight);
        t.update_state(true, true, false, S + 2);
        assert_eq!(t.state(), TakeoffState::ReadyForTakeoff);
        t.update_state(false, true, false, S + 3);
        assert_eq!(t.state(), TakeoffState::Disarmed);
    }
}
