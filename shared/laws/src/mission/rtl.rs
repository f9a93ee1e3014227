//! Return to launch (PX4 navigator `rtl.cpp`, the multicopter path without rally points or
//! a mission landing): climb over the current position to RTL_RETURN_ALT (or stay higher
//! if already higher), fly home at that altitude facing home, descend to RTL_DESCEND_ALT
//! over home, then land there. A vehicle already within the acceptance radius of home
//! skips the climb and the return. Also the takeoff-and-hold target of the takeoff mode.

use super::setpoint::{PositionSetpoint, PositionSetpointTriplet, SetpointKind};
use crate::geo::MapProjection;
use crate::math::Vec3;
use serde::{Deserialize, Serialize};

/// Return tuning (PX4 names in the config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReturnParams {
    /// Altitude above home to return at [m] (RTL_RETURN_ALT).
    pub return_altitude: f32,
    /// Altitude above home to descend to before landing [m] (RTL_DESCEND_ALT).
    pub descend_altitude: f32,
    /// Horizontal acceptance radius [m] (NAV_ACC_RAD).
    pub acceptance_radius: f32,
    /// Altitude acceptance radius [m] (NAV_MC_ALT_RAD).
    pub altitude_acceptance_radius: f32,
}

impl Default for ReturnParams {
    fn default() -> Self {
        Self {
            return_altitude: 60.0,
            descend_altitude: 30.0,
            acceptance_radius: 2.0,
            altitude_acceptance_radius: 0.8,
        }
    }
}

/// Where the return is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReturnPhase {
    /// Climbing over the start point to the return altitude.
    Climb,
    /// Flying home at the return altitude.
    Return,
    /// Descending over home to the descend altitude.
    Descend,
    /// Landing at home.
    Land,
}

/// The return's state: the phase, its altitude and where it started.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReturnToLaunch {
    phase: ReturnPhase,
    /// Home, local NED [m].
    home: Vec3,
    /// Where the climb happens, local NED [m].
    start: Vec3,
    /// Return altitude above home [m].
    altitude: f32,
    /// Heading to hold [rad].
    yaw: f32,
}

/// What the return needs of the vehicle each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReturnInput {
    /// Local position estimate, NED [m].
    pub position: Vec3,
    /// Heading estimate [rad].
    pub heading: f32,
    /// Local frame origin latitude [deg].
    pub ref_lat: f64,
    /// Local frame origin longitude [deg].
    pub ref_lon: f64,
    /// Home altitude above mean sea level [m].
    pub home_alt: f32,
}

impl ReturnToLaunch {
    /// A return to `home` (local NED) starting from `position`.
    pub fn start(params: &ReturnParams, home: Vec3, position: Vec3, heading: f32) -> Self {
        let height = home.z - position.z;
        let near = (position.xy() - home.xy()).norm() <= params.acceptance_radius;
        let phase = if near {
            ReturnPhase::Land
        } else if height + params.altitude_acceptance_radius < params.return_altitude {
            ReturnPhase::Climb
        } else {
            ReturnPhase::Return
        };
        Self {
            phase,
            home,
            start: position,
            altitude: params.return_altitude.max(height),
            yaw: heading,
        }
    }

    /// The phase.
    pub fn phase(&self) -> ReturnPhase {
        self.phase
    }

    /// Where the return lands, local NED [m] (home, or the rally point chosen).
    pub fn destination(&self) -> Vec3 {
        self.home
    }

    /// Advances the phase and returns the setpoint triplet.
    pub fn update(
        &mut self,
        params: &ReturnParams,
        input: &ReturnInput,
    ) -> PositionSetpointTriplet {
        let p = input.position;
        loop {
            let target = self.target(params);
            let reached = match self.phase {
                ReturnPhase::Climb | ReturnPhase::Descend => {
                    (p.z - target.z).abs() <= params.altitude_acceptance_radius
                }
                ReturnPhase::Return => (p.xy() - target.xy()).norm() <= params.acceptance_radius,
                ReturnPhase::Land => false,
            };
            if !reached {
                break;
            }
            self.phase = match self.phase {
                ReturnPhase::Climb => ReturnPhase::Return,
                ReturnPhase::Return if self.altitude > params.descend_altitude => {
                    ReturnPhase::Descend
                }
                ReturnPhase::Return | ReturnPhase::Descend | ReturnPhase::Land => ReturnPhase::Land,
            };
        }
        if self.phase == ReturnPhase::Return {
            // Face home while flying there (PX4 RTL yaw mode 0), hold it once there.
            let to_home = self.home.xy() - p.xy();
            if to_home.norm() > params.acceptance_radius {
                self.yaw = to_home.y.atan2(to_home.x);
            }
        }
        let position = self.target(params);
        let kind = match self.phase {
            ReturnPhase::Climb | ReturnPhase::Return => SetpointKind::Position,
            ReturnPhase::Descend => SetpointKind::Loiter,
            ReturnPhase::Land => SetpointKind::Land,
        };
        let alt = input.home_alt + (self.home.z - position.z);
        let current = setpoint(kind, position, alt, self.yaw, params, input);
        PositionSetpointTriplet {
            previous: PositionSetpoint::INVALID,
            current,
            next: PositionSetpoint::INVALID,
        }
    }

    fn target(&self, params: &ReturnParams) -> Vec3 {
        match self.phase {
            ReturnPhase::Climb => {
                Vec3::new(self.start.x, self.start.y, self.home.z - self.altitude)
            }
            ReturnPhase::Return => Vec3::new(self.home.x, self.home.y, self.home.z - self.altitude),
            ReturnPhase::Descend => Vec3::new(
                self.home.x,
                self.home.y,
                self.home.z - params.descend_altitude.min(self.altitude),
            ),
            ReturnPhase::Land => self.home,
        }
    }
}

/// A setpoint of `kind` at local `position` (`alt` AMSL), with its global coordinates.
pub fn setpoint(
    kind: SetpointKind,
    position: Vec3,
    alt: f32,
    yaw: f32,
    params: &ReturnParams,
    input: &ReturnInput,
) -> PositionSetpoint {
    let (lat, lon) = MapProjection::new(input.ref_lat, input.ref_lon)
        .reproject(f64::from(position.x), f64::from(position.y));
    PositionSetpoint {
        valid: true,
        kind,
        position,
        lat,
        lon,
        alt,
        yaw,
        acceptance_radius: params.acceptance_radius,
        cruise_speed: f32::NAN,
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
    )]
    use super::*;

    fn input(position: Vec3) -> ReturnInput {
        ReturnInput {
            position,
            heading: 0.0,
            ref_lat: 47.0,
            ref_lon: 8.0,
            home_alt: 400.0,
        }
    }

    #[test]
    fn climbs_first_when_below_the_return_altitude_then_returns_descends_and_lands() {
        let params = ReturnParams::default();
        let home = Vec3::zeros();
        let far = Vec3::new(100.0, 50.0, -10.0);
        let mut rtl = ReturnToLaunch::start(&params, home, far, 0.0);
        let sp = rtl.update(&params, &input(far));
        assert_eq!(rtl.phase(), ReturnPhase::Climb);
        assert_eq!(sp.current.position, Vec3::new(100.0, 50.0, -60.0));
        let sp = rtl.update(&params, &input(Vec3::new(100.0, 50.0, -60.0)));
        assert_eq!(rtl.phase(), ReturnPhase::Return);
        assert_eq!(sp.current.position, Vec3::new(0.0, 0.0, -60.0));
        // Facing home: south-west.
        let expected = (-50.0f32).atan2(-100.0);
        assert!((sp.current.yaw - expected).abs() < 1e-6);
        let sp = rtl.update(&params, &input(Vec3::new(0.5, 0.5, -60.0)));
        assert_eq!(rtl.phase(), ReturnPhase::Descend);
        assert_eq!(sp.current.position, Vec3::new(0.0, 0.0, -30.0));
        let sp = rtl.update(&params, &input(Vec3::new(0.0, 0.0, -30.2)));
        assert_eq!(rtl.phase(), ReturnPhase::Land);
        assert_eq!(sp.current.kind, SetpointKind::Land);
        assert_eq!(sp.current.position, home);
    }

    #[test]
    fn returns_at_the_current_altitude_when_already_higher() {
        let params = ReturnParams::default();
        let high = Vec3::new(100.0, 0.0, -80.0);
        let mut rtl = ReturnToLaunch::start(&params, Vec3::zeros(), high, 0.0);
        let sp = rtl.update(&params, &input(high));
        assert_eq!(rtl.phase(), ReturnPhase::Return);
        assert_eq!(sp.current.position.z, -80.0);
    }

    #[test]
    fn lands_at_once_when_already_over_home() {
        let params = ReturnParams::default();
        let over = Vec3::new(1.0, 1.0, -5.0);
        let mut rtl = ReturnToLaunch::start(&params, Vec3::zeros(), over, 0.3);
        let sp = rtl.update(&params, &input(over));
        assert_eq!(rtl.phase(), ReturnPhase::Land);
        assert_eq!(sp.current.kind, SetpointKind::Land);
        assert_eq!(sp.current.yaw, 0.3);
    }

    #[test]
    fn a_low_return_altitude_skips_the_descent() {
        let params = ReturnParams {
            return_altitude: 10.0,
            ..ReturnParams::default()
        };
        let p = Vec3::new(50.0, 0.0, -10.0);
        let mut rtl = ReturnToLaunch::start(&params, Vec3::zeros(), p, 0.0);
        rtl.update(&params, &input(p));
        assert_eq!(rtl.phase(), ReturnPhase::Return);
        rtl.update(&params, &input(Vec3::new(0.0, 0.0, -10.0)));
        assert_eq!(rtl.phase(), ReturnPhase::Land);
    }
}
