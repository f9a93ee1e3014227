//! Offboard control: the setpoint a companion program streams, whether the stream is alive,
//! and what its loss does. Follows PX4's `mavlink_receiver.cpp`
//! (`handle_message_set_position_target_local_ned`, `_set_attitude_target`: what each
//! message asks for), `commander/HealthAndArmingChecks/checks/offboardCheck.cpp` (the stream
//! is present while its newest setpoint is younger than COM_OF_LOSS_T), `control_mode.cpp`
//! (position > velocity > acceleration > attitude > body rates) and the failsafe framework
//! (`failsafe.cpp`: COM_OBL_RC_ACT, taken after COM_FAIL_ACT_T in Hold).
//!
//! The setpoint is always local NED here: the endpoint turns a body-frame or global
//! setpoint into one before it reaches the stack, so nothing below it knows the frame.

use crate::control::position_control::TrajectorySetpoint;
use crate::math::{Quat, Vec3};
use serde::{Deserialize, Serialize};

crate::named_enum! {
    /// What an offboard setpoint controls: the highest of what it sets (PX4
    /// `offboard_control_mode`, resolved as `control_mode.cpp` resolves it).
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum OffboardControl: "offboard control" as u8 {
        /// Nothing: not a setpoint.
        #[default]
        None = 0 => "none",
        /// A position (with optional velocity and acceleration feed-forward).
        Position = 1 => "position",
        /// A velocity (with optional acceleration feed-forward).
        Velocity = 2 => "velocity",
        /// An acceleration.
        Acceleration = 3 => "acceleration",
        /// An attitude and thrust: the position loop stands aside.
        Attitude = 4 => "attitude",
        /// Body rates and thrust: the attitude loop stands aside too.
        BodyRate = 5 => "body-rate",
    }
}

impl OffboardControl {
    /// `true` when the position loop flies it (a trajectory setpoint).
    pub const fn is_trajectory(self) -> bool {
        matches!(self, Self::Position | Self::Velocity | Self::Acceleration)
    }
}

/// One offboard setpoint, local NED, NaN where the program left a field out (PX4
/// `trajectory_setpoint`, `vehicle_attitude_setpoint`, `vehicle_rates_setpoint` in one).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OffboardSetpoint {
    /// Increments with every setpoint the endpoint accepts: a new one is a proof of life.
    pub sequence: u32,
    /// What it controls.
    pub control: OffboardControl,
    /// Position [m].
    pub position: Vec3,
    /// Velocity [m/s].
    pub velocity: Vec3,
    /// Acceleration [m/s²].
    pub acceleration: Vec3,
    /// Heading [rad]; NaN holds the current one.
    pub yaw: f32,
    /// Yaw rate [rad/s]; NaN is 0.
    pub yawspeed: f32,
    /// Attitude, body FRD → NED (attitude control).
    pub attitude: Quat,
    /// Body rates [rad/s] (body-rate control; NaN yaw: no yaw-rate error).
    pub body_rates: Vec3,
    /// Normalised thrust, body FRD (attitude and body-rate control; (0, 0, −T)).
    pub thrust_body: Vec3,
}

const NAN3: Vec3 = Vec3::new(f32::NAN, f32::NAN, f32::NAN);

impl OffboardSetpoint {
    /// No setpoint.
    pub const NONE: Self = Self {
        sequence: 0,
        control: OffboardControl::None,
        position: NAN3,
        velocity: NAN3,
        acceleration: NAN3,
        yaw: f32::NAN,
        yawspeed: f32::NAN,
        attitude: Quat::new(1.0, 0.0, 0.0, 0.0),
        body_rates: NAN3,
        thrust_body: NAN3,
    };

    /// A trajectory setpoint from its fields, its control the highest one set (PX4: position
    /// > velocity > acceleration).
    pub fn trajectory(
        position: Vec3,
        velocity: Vec3,
        acceleration: Vec3,
        yaw: f32,
        yawspeed: f32,
    ) -> Self {
        let any = |v: &Vec3| v.iter().any(|c| c.is_finite());
        let control = if any(&position) {
            OffboardControl::Position
        } else if any(&velocity) {
            OffboardControl::Velocity
        } else if any(&acceleration) {
            OffboardControl::Acceleration
        } else {
            OffboardControl::None
        };
        Self {
            control,
            position,
            velocity,
            acceleration,
            yaw,
            yawspeed,
            ..Self::NONE
        }
    }

    /// What the position loop flies (a trajectory control's fields; empty otherwise).
    pub fn trajectory_setpoint(&self) -> TrajectorySetpoint {
        if !self.control.is_trajectory() {
            return TrajectorySetpoint::empty();
        }
        TrajectorySetpoint {
            position: self.position,
            velocity: self.velocity,
            acceleration: self.acceleration,
            yaw: self.yaw,
            yawspeed: self.yawspeed,
        }
    }

    /// PX4's takeoff trigger (`FlightTask::_checkTakeoff`): a position more than 0.2 m above
    /// the vehicle at `z` [m, NED], or an upward velocity above 0.3 m/s.
    pub fn wants_takeoff(&self, z: f32) -> bool {
        match self.control {
            OffboardControl::Position | OffboardControl::Velocity => {
                (self.position.z.is_finite() && self.position.z < z - 0.2)
                    || (self.velocity.z.is_finite() && self.velocity.z < -0.3)
            }
            OffboardControl::Acceleration => {
                self.acceleration.z.is_finite() && self.acceleration.z < 0.0
            }
            OffboardControl::Attitude | OffboardControl::BodyRate => self.thrust_body.z < 0.0,
            OffboardControl::None => false,
        }
    }

    /// Whether the setpoint can be flown within `limits`; the first reason it cannot.
    pub fn check(&self, limits: &OffboardLimits) -> Result<(), OffboardRefusal> {
        match self.control {
            OffboardControl::None => Err(OffboardRefusal::Empty),
            OffboardControl::Position
            | OffboardControl::Velocity
            | OffboardControl::Acceleration => self.check_trajectory(limits),
            OffboardControl::Attitude => {
                let norm = self.attitude.norm();
                if !norm.is_finite() || (norm - 1.0).abs() > 0.01 {
                    return Err(OffboardRefusal::NotUnitQuaternion(norm));
                }
                check_thrust(&self.thrust_body)
            }
            OffboardControl::BodyRate => {
                for (axis, (rate, max)) in ["roll", "pitch", "yaw"]
                    .iter()
                    .zip(self.body_rates.iter().zip(limits.rate_max.iter()))
                {
                    let within = rate.is_nan() || rate.abs() <= *max;
                    if !within {
                        return Err(OffboardRefusal::OverLimit {
                            field: axis,
                            value: *rate,
                            limit: *max,
                        });
                    }
                }
                if !(self.body_rates.x.is_finite() && self.body_rates.y.is_finite()) {
                    return Err(OffboardRefusal::HalfPair("roll and pitch rates"));
                }
                check_thrust(&self.thrust_body)
            }
        }
    }

    fn check_trajectory(&self, limits: &OffboardLimits) -> Result<(), OffboardRefusal> {
        // Each field may be unset (NaN) but never infinite; x and y come in pairs
        // (PositionControl::_inputValid).
        for (name, v) in [
            ("position", &self.position),
            ("velocity", &self.velocity),
            ("acceleration", &self.acceleration),
        ] {
            if v.iter().any(|c| c.is_infinite()) {
                return Err(OffboardRefusal::Infinite(name));
            }
            if v.x.is_nan() != v.y.is_nan() {
                return Err(OffboardRefusal::HalfPair(name));
            }
        }
        if self.yaw.is_infinite() || self.yawspeed.is_infinite() {
            return Err(OffboardRefusal::Infinite("yaw"));
        }
        for axis in 0..3 {
            let set = [&self.position, &self.velocity, &self.acceleration]
                .iter()
                .any(|v| v[axis].is_finite());
            if !set {
                return Err(OffboardRefusal::AxisUnset(["x", "y", "z"][axis]));
            }
        }
        let over = |field: &'static str, value: f32, limit: f32| {
            if value > limit {
                Err(OffboardRefusal::OverLimit {
                    field,
                    value,
                    limit,
                })
            } else {
                Ok(())
            }
        };
        let p = &self.position;
        let distance = Vec3::new(
            if p.x.is_finite() { p.x } else { 0.0 },
            if p.y.is_finite() { p.y } else { 0.0 },
            if p.z.is_finite() { p.z } else { 0.0 },
        )
        .norm();
        over(
            "position (distance from the origin)",
            distance,
            limits.max_distance,
        )?;
        let v = &self.velocity;
        if v.x.is_finite() {
            over("horizontal velocity", v.xy().norm(), limits.vel_xy_max)?;
        }
        if v.z.is_finite() {
            over("upward velocity", -v.z, limits.vel_up_max)?;
            over("downward velocity", v.z, limits.vel_down_max)?;
        }
        let a = &self.acceleration;
        let a_norm = Vec3::new(
            if a.x.is_finite() { a.x } else { 0.0 },
            if a.y.is_finite() { a.y } else { 0.0 },
            if a.z.is_finite() { a.z } else { 0.0 },
        )
        .norm();
        over("acceleration", a_norm, limits.acc_max)?;
        if self.yawspeed.is_finite() {
            over("yaw rate", self.yawspeed.abs(), limits.rate_max.z)?;
        }
        Ok(())
    }
}

fn check_thrust(thrust: &Vec3) -> Result<(), OffboardRefusal> {
    let t = -thrust.z;
    if !(thrust.x.is_finite() && thrust.y.is_finite() && (0.0..=1.0).contains(&t)) {
        return Err(OffboardRefusal::Thrust(t));
    }
    Ok(())
}

impl Default for OffboardSetpoint {
    fn default() -> Self {
        Self::NONE
    }
}

/// What an offboard setpoint may ask (from the position and attitude loops' own limits, so
/// a setpoint is refused rather than silently clipped).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OffboardLimits {
    /// Farthest position from the local origin [m].
    pub max_distance: f32,
    /// Horizontal speed (MPC_XY_VEL_MAX) [m/s].
    pub vel_xy_max: f32,
    /// Climb rate (MPC_Z_VEL_MAX_UP) [m/s].
    pub vel_up_max: f32,
    /// Descent rate (MPC_Z_VEL_MAX_DN) [m/s].
    pub vel_down_max: f32,
    /// Acceleration [m/s²]: what the tilt limit allows (g·tan MPC_TILTMAX_AIR), or more
    /// than 2 g.
    pub acc_max: f32,
    /// Body rates (MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX) [rad/s].
    pub rate_max: Vec3,
}

/// Why an offboard setpoint is refused (counted by the endpoint, named to the program).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OffboardRefusal {
    /// It sets nothing the vehicle can fly.
    Empty,
    /// A field is infinite.
    Infinite(&'static str),
    /// x without y or y without x.
    HalfPair(&'static str),
    /// No position, velocity or acceleration on this axis.
    AxisUnset(&'static str),
    /// A value above what the loops may fly.
    OverLimit {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f32,
        /// The limit.
        limit: f32,
    },
    /// The thrust (normalised, up) is outside 0–1 or not finite.
    Thrust(f32),
    /// The attitude quaternion's norm is not 1.
    NotUnitQuaternion(f32),
    /// The frame is not one the vehicle takes (the MAV_FRAME number).
    Frame(u8),
    /// A global setpoint before the local frame has an origin.
    NoOrigin,
    /// A field the vehicle does not fly.
    Unsupported(&'static str),
}

impl core::fmt::Display for OffboardRefusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Empty => write!(
                f,
                "sets no position, velocity, acceleration, attitude or rates"
            ),
            Self::Infinite(field) => write!(f, "{field} is infinite"),
            Self::HalfPair(field) => {
                write!(f, "{field}: x and y must both be set or both be ignored")
            }
            Self::AxisUnset(axis) => write!(f, "no position, velocity or acceleration on {axis}"),
            Self::OverLimit {
                field,
                value,
                limit,
            } => {
                write!(f, "{field} {value:.2} is above the limit {limit:.2}")
            }
            Self::Thrust(t) => write!(f, "thrust {t} is outside 0..1"),
            Self::NotUnitQuaternion(n) => write!(f, "attitude quaternion has norm {n}, not 1"),
            Self::Frame(frame) => write!(
                f,
                "frame {frame} is not supported (LOCAL_NED 1, BODY_NED 8, GLOBAL_INT 5, GLOBAL_RELATIVE_ALT_INT 6)"
            ),
            Self::NoOrigin => write!(f, "no local origin yet for a global setpoint"),
            Self::Unsupported(what) => write!(f, "{what} are not supported"),
        }
    }
}

crate::named_enum! {
    /// What the loss of the offboard stream does, after COM_FAIL_ACT_T in Hold (PX4
    /// COM_OBL_RC_ACT; its numbers). Position, Altitude and Stabilized are RC modes and
    /// Terminate needs a termination output: a stack without either does not offer them.
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum OffboardLossAction: "offboard loss action" as u8 {
        /// Return to launch.
        Return = 3 => "return",
        /// Land where the vehicle is: a companion program that dies never leaves the
        /// vehicle hovering until its battery is empty.
        #[default]
        Land = 4 => "land",
        /// Hold where the vehicle is.
        Hold = 5 => "hold",
        /// Stop the motors (for a vehicle on a tether or a test stand).
        Disarm = 7 => "disarm",
    }
}

/// Offboard parameters (PX4 names).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OffboardParams {
    /// The stream is lost when its newest setpoint is older than this [s] (COM_OF_LOSS_T).
    pub loss_timeout: f32,
    /// What the loss does (COM_OBL_RC_ACT).
    pub loss_action: OffboardLossAction,
    /// How long the vehicle holds before the loss action [s] (COM_FAIL_ACT_T).
    pub action_delay: f32,
}

impl Default for OffboardParams {
    fn default() -> Self {
        Self {
            loss_timeout: 1.0,
            loss_action: OffboardLossAction::Land,
            action_delay: 5.0,
        }
    }
}

/// The switch to Offboard needs a setpoint at most this old [ns]: the period of the 2 Hz
/// stream PX4 asks for. One is enough, as in PX4 (`offboardCheck.cpp` judges only the newest
/// setpoint's age), so that MAVSDK's `set_position_ned(...)` then `start()` -- its examples --
/// is accepted; the stream then lives while its newest setpoint is within COM_OF_LOSS_T.
pub const PROOF_OF_LIFE_NS: u64 = 500_000_000;

/// Whether a companion program's stream is alive, judged in the stack's clock: each new
/// setpoint (a new sequence) is seen at the step it first arrives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct OffboardSignal {
    last_sequence: Option<u32>,
    last_seen_ns: Option<u64>,
}

impl OffboardSignal {
    /// Takes the latest setpoint at step time `t` [ns]: a new sequence is a proof of life.
    /// A setpoint that sets nothing is none.
    pub fn observe(&mut self, setpoint: Option<&OffboardSetpoint>, t: u64) {
        let Some(sp) = setpoint.filter(|s| s.control != OffboardControl::None) else {
            return;
        };
        if self.last_sequence != Some(sp.sequence) {
            self.last_sequence = Some(sp.sequence);
            self.last_seen_ns = Some(t);
        }
    }

    /// The newest setpoint is no older than `max_age_ns` at `t`.
    fn within(&self, t: u64, max_age_ns: u64) -> bool {
        self.last_seen_ns
            .is_some_and(|last| t.saturating_sub(last) <= max_age_ns)
    }

    /// The stream is alive at `t`: its newest setpoint is no older than `loss_timeout` [s]
    /// (PX4 `offboardCheck.cpp`; what keeps the vehicle in Offboard).
    pub fn present(&self, t: u64, loss_timeout: f32) -> bool {
        self.within(t, (f64::from(loss_timeout.max(0.0)) * 1e9) as u64)
    }

    /// The stream is flowing as the switch to Offboard needs: its newest setpoint is no
    /// older than one period of 2 Hz (and within COM_OF_LOSS_T).
    pub fn proven(&self, t: u64, loss_timeout: f32) -> bool {
        self.present(t, loss_timeout) && self.within(t, PROOF_OF_LIFE_NS)
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "fields copied into the setpoint are compared exactly; a tolerance would hide a changed value"
    )]
    use super::*;

    fn limits() -> OffboardLimits {
        OffboardLimits {
            max_distance: 10_000.0,
            vel_xy_max: 12.0,
            vel_up_max: 3.0,
            vel_down_max: 1.5,
            acc_max: 10.0,
            rate_max: Vec3::new(3.8, 3.8, 3.5),
        }
    }

    fn position(x: f32, y: f32, z: f32) -> OffboardSetpoint {
        OffboardSetpoint::trajectory(Vec3::new(x, y, z), NAN3, NAN3, f32::NAN, f32::NAN)
    }

    #[test]
    fn the_control_is_the_highest_field_set_as_px4_resolves_it() {
        assert_eq!(position(1.0, 2.0, -3.0).control, OffboardControl::Position);
        let v = OffboardSetpoint::trajectory(
            NAN3,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::zeros(),
            0.0,
            f32::NAN,
        );
        assert_eq!(v.control, OffboardControl::Velocity);
        let a = OffboardSetpoint::trajectory(NAN3, NAN3, Vec3::zeros(), f32::NAN, f32::NAN);
        assert_eq!(a.control, OffboardControl::Acceleration);
        let none = OffboardSetpoint::trajectory(NAN3, NAN3, NAN3, 1.0, 0.5);
        assert_eq!(none.control, OffboardControl::None);
        assert_eq!(none.check(&limits()), Err(OffboardRefusal::Empty));
    }

    #[test]
    fn a_trajectory_setpoint_carries_every_field_and_nan_where_unset() {
        let sp = OffboardSetpoint::trajectory(
            Vec3::new(1.0, 2.0, f32::NAN),
            Vec3::new(f32::NAN, f32::NAN, -1.0),
            NAN3,
            0.5,
            f32::NAN,
        );
        assert_eq!(sp.check(&limits()), Ok(()));
        let t = sp.trajectory_setpoint();
        assert_eq!(t.position.xy(), Vec3::new(1.0, 2.0, 0.0).xy());
        assert!(t.position.z.is_nan() && t.velocity.x.is_nan());
        assert_eq!(t.velocity.z, -1.0);
        assert_eq!(t.yaw, 0.5);
        let att = OffboardSetpoint {
            control: OffboardControl::Attitude,
            ..sp
        };
        assert!(att.trajectory_setpoint().position.x.is_nan());
    }

    #[test]
    fn refusals_name_the_field() {
        let l = limits();
        let half = position(1.0, f32::NAN, -2.0);
        assert_eq!(half.check(&l), Err(OffboardRefusal::HalfPair("position")));
        let inf = position(f32::INFINITY, 0.0, -2.0);
        assert_eq!(inf.check(&l), Err(OffboardRefusal::Infinite("position")));
        let no_z = position(1.0, 1.0, f32::NAN);
        assert_eq!(no_z.check(&l), Err(OffboardRefusal::AxisUnset("z")));
        let far = position(20_000.0, 0.0, -2.0);
        assert!(
            matches!(far.check(&l), Err(OffboardRefusal::OverLimit { limit, .. }) if limit == 10_000.0)
        );
        let fast =
            OffboardSetpoint::trajectory(NAN3, Vec3::new(12.0, 1.0, 0.0), NAN3, f32::NAN, f32::NAN);
        assert!(matches!(
            fast.check(&l),
            Err(OffboardRefusal::OverLimit {
                field: "horizontal velocity",
                ..
            })
        ));
        let sink =
            OffboardSetpoint::trajectory(NAN3, Vec3::new(0.0, 0.0, 2.0), NAN3, f32::NAN, f32::NAN);
        assert!(matches!(
            sink.check(&l),
            Err(OffboardRefusal::OverLimit {
                field: "downward velocity",
                ..
            })
        ));
        let text = sink
            .check(&l)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert_eq!(text, "downward velocity 2.00 is above the limit 1.50");
        let spin = OffboardSetpoint {
            yawspeed: 4.0,
            ..position(0.0, 0.0, -1.0)
        };
        assert!(matches!(
            spin.check(&l),
            Err(OffboardRefusal::OverLimit {
                field: "yaw rate",
                ..
            })
        ));
    }

    #[test]
    fn attitude_and_rate_setpoints_need_a_unit_quaternion_a_thrust_in_range_and_rates_in_limits() {
        let l = limits();
        let att = OffboardSetpoint {
            control: OffboardControl::Attitude,
            attitude: Quat::new(1.0, 0.0, 0.0, 0.0),
            thrust_body: Vec3::new(0.0, 0.0, -0.5),
            ..OffboardSetpoint::NONE
        };
        assert_eq!(att.check(&l), Ok(()));
        let skew = OffboardSetpoint {
            attitude: Quat::new(1.0, 1.0, 0.0, 0.0),
            ..att
        };
        assert!(matches!(
            skew.check(&l),
            Err(OffboardRefusal::NotUnitQuaternion(_))
        ));
        let over = OffboardSetpoint {
            thrust_body: Vec3::new(0.0, 0.0, -1.5),
            ..att
        };
        assert_eq!(over.check(&l), Err(OffboardRefusal::Thrust(1.5)));
        let rates = OffboardSetpoint {
            control: OffboardControl::BodyRate,
            body_rates: Vec3::new(0.1, -0.2, f32::NAN),
            thrust_body: Vec3::new(0.0, 0.0, -0.6),
            ..OffboardSetpoint::NONE
        };
        assert_eq!(rates.check(&l), Ok(()));
        let wild = OffboardSetpoint {
            body_rates: Vec3::new(5.0, 0.0, 0.0),
            ..rates
        };
        assert!(matches!(
            wild.check(&l),
            Err(OffboardRefusal::OverLimit { field: "roll", .. })
        ));
        let nan = OffboardSetpoint {
            body_rates: Vec3::new(f32::NAN, 0.0, 0.0),
            ..rates
        };
        assert!(nan.check(&l).is_err());
    }

    #[test]
    fn takeoff_is_wanted_for_a_position_above_by_0_2_m_or_a_climb_faster_than_0_3_m_s() {
        assert!(position(0.0, 0.0, -0.25).wants_takeoff(0.0));
        assert!(!position(0.0, 0.0, -0.15).wants_takeoff(0.0));
        let climb = |vz| {
            OffboardSetpoint::trajectory(NAN3, Vec3::new(0.0, 0.0, vz), NAN3, f32::NAN, f32::NAN)
        };
        assert!(climb(-0.5).wants_takeoff(0.0));
        assert!(!climb(-0.2).wants_takeoff(0.0));
    }

    #[test]
    fn the_switch_needs_a_setpoint_within_half_a_second_and_the_stream_lives_until_com_of_loss_t() {
        let mut s = OffboardSignal::default();
        let sp = |n| OffboardSetpoint {
            sequence: n,
            ..position(0.0, 0.0, -2.0)
        };
        let ms = 1_000_000u64;
        assert!(!s.present(0, 1.0) && !s.proven(0, 1.0), "nothing yet");
        s.observe(Some(&sp(1)), 0);
        assert!(
            s.proven(0, 1.0),
            "MAVSDK's set-then-start: one fresh setpoint"
        );
        assert!(s.proven(500 * ms, 1.0));
        s.observe(Some(&sp(1)), 600 * ms);
        assert!(
            !s.proven(600 * ms, 1.0),
            "the same setpoint seen again is no proof of life"
        );
        assert!(
            s.present(600 * ms, 1.0),
            "but a flying stream lives on to COM_OF_LOSS_T"
        );
        s.observe(Some(&sp(2)), 800 * ms);
        assert!(s.proven(800 * ms, 1.0));
        assert!(
            s.present(1800 * ms, 1.0),
            "the last setpoint is exactly COM_OF_LOSS_T old"
        );
        assert!(!s.present(1801 * ms, 1.0), "lost after COM_OF_LOSS_T");
        assert!(!s.proven(1801 * ms, 1.0));
        assert!(
            !s.proven(1100 * ms, 0.2),
            "never beyond a shorter COM_OF_LOSS_T"
        );
        let empty = OffboardSetpoint {
            sequence: 4,
            ..OffboardSetpoint::NONE
        };
        s.observe(Some(&empty), 1900 * ms);
        assert!(
            !s.present(1900 * ms, 1.0),
            "a setpoint that sets nothing is no proof of life"
        );
    }
}
