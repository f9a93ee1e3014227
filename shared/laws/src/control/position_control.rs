//! Multicopter position controller: P position loop → PID velocity loop → thrust vector with
//! tilt limit and vertical-priority saturation, then the attitude setpoint.
//!
//! Mirrors `src/modules/mc_pos_control/PositionControl/PositionControl.{hpp,cpp}` (PX4 `main` @
//! `02e73e3b`, px4-reference.md §1.1–1.7). Seed paper: Eq. 3 (position P), Eq. 4 (velocity
//! limits; PX4 today limits by norm with P priority), Eq. 5 (velocity PID with gravity
//! compensation), Fig. 8–9 (acceleration limits; PX4 today: tilt limit, vertical priority with a
//! horizontal margin), Eq. 6–9 (attitude from thrust) and Eq. 14 (linearised baseline).
//!
//! Frames and units: world NED [m, m/s, m/s²], yaw [rad] about down (0 = north); thrust is
//! normalised [-] with negative z pointing up. Setpoint components that are not finite (NaN,
//! and, as PX4's `PX4_ISFINITE`, ±∞) are uncommitted: a velocity setpoint next to a position
//! setpoint is a feed-forward, an acceleration setpoint is added to the PID output.
//!
//! Ordering as PX4 `main`: inputs are stored, validity is checked before anything runs (§1.2),
//! then `I_z` is clamped to ±g before use, the PID output goes through `_accelerationControl`,
//! vertical anti-windup, saturation with `MPC_THR_XY_MARG`, horizontal tracking anti-windup only
//! when saturated, non-finite error components are zeroed and the integral advances; finally
//! the outputs must be finite. Deviations (each a guard against values PX4's wrapper never
//! feeds): a non-finite or negative `dt` is rejected like an invalid input, a non-finite hover
//! thrust estimate is ignored, and a non-finite final yaw setpoint (NaN yaw setpoint and NaN
//! yaw estimate) fails the final check instead of producing a NaN `q_d`.

use crate::control::control_math::{
    AttitudeSetpoint, AttitudeSetpointConversion, add_if_not_nan_vec3, constrain_xy, limit_tilt,
    set_zero_if_nan_vec3, thrust_to_attitude_setpoint,
};
use crate::math::{ONE_G, Vec2, Vec3, all_finite, constrain, px4_max, px4_min};
use serde::{Deserialize, Serialize};

#[cfg(test)]
mod tests;

/// Hover thrust range [-] (PX4 `HOVER_THRUST_MIN`/`MAX`).
const HOVER_THRUST_MIN: f32 = 0.05;
/// Upper end of the hover thrust range [-].
const HOVER_THRUST_MAX: f32 = 0.9;
/// Floor of the minimum thrust [-], so an attitude can always be derived (PX4 writes `10e-4`).
const THR_MIN_FLOOR: f32 = 0.001;

/// Tuning, SI, changes rarely (PX4 `MPC_*` parameters, converted by the config crate).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionControlParams {
    /// Position P gain K_p per axis [1/s] (`MPC_XY_P`, `MPC_XY_P`, `MPC_Z_P`).
    pub gain_pos_p: Vec3,
    /// Velocity P gain K_vp per axis [1/s] (`MPC_XY_VEL_P_ACC` ×2, `MPC_Z_VEL_P_ACC`).
    pub gain_vel_p: Vec3,
    /// Velocity I gain K_vi per axis [1/s²] (`MPC_XY_VEL_I_ACC` ×2, `MPC_Z_VEL_I_ACC`).
    pub gain_vel_i: Vec3,
    /// Velocity D gain K_vd per axis [-], acting on the measured v̇ (`MPC_*_VEL_D_ACC`).
    pub gain_vel_d: Vec3,
    /// Horizontal thrust kept under vertical saturation [-] (`MPC_THR_XY_MARG`).
    pub lim_thr_xy_margin: f32,
    /// Tilt from (−a_x, −a_y, g), ignoring a_z (`MPC_ACC_DECOUPLE`, PX4 default true).
    pub decouple_horizontal_and_vertical_acceleration: bool,
    /// Thrust that hovers [-] (`MPC_THR_HOVER`), clamped to [0.05, 0.9]; must be finite.
    pub hover_thrust: f32,
    /// Conversion used for `PositionControlOutput::attitude_setpoint` (PX4: `Geometric`).
    pub attitude_setpoint_conversion: AttitudeSetpointConversion,
}

/// Limits that change per step (takeoff ramps, mission speed limits, landed state).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionControlLimits {
    /// Horizontal speed limit V_xy [m/s].
    pub vel_horizontal: f32,
    /// Upward speed limit V_up [m/s] (positive; the takeoff ramp may make it negative).
    pub vel_up: f32,
    /// Downward speed limit V_dn [m/s] (positive).
    pub vel_down: f32,
    /// Minimum collective thrust T_min [-]; floored at 0.001.
    pub thr_min: f32,
    /// Maximum thrust vector length T_max [-].
    pub thr_max: f32,
    /// Tilt limit α_max of the thrust direction [rad] (PX4 forces ≤ 89°).
    pub tilt: f32,
}

/// Trajectory setpoint (PX4 `trajectory_setpoint`); non-finite components are uncommitted.
/// The x and y components of each vector must be committed together.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySetpoint {
    /// Position setpoint p_sp, NED [m].
    pub position: Vec3,
    /// Velocity setpoint (feed-forward when a position is set) v_sp, NED [m/s].
    pub velocity: Vec3,
    /// Acceleration feed-forward a_sp, NED [m/s²].
    pub acceleration: Vec3,
    /// Yaw setpoint ψ_sp [rad]; NaN holds the current yaw.
    pub yaw: f32,
    /// Yaw-rate feed-forward ψ̇_sp [rad/s]; NaN means 0.
    pub yawspeed: f32,
}

const NAN3: Vec3 = Vec3::new(f32::NAN, f32::NAN, f32::NAN);

impl TrajectorySetpoint {
    /// Everything uncommitted (PX4 `empty_trajectory_setpoint`); invalid on its own.
    pub const fn empty() -> Self {
        Self {
            position: NAN3,
            velocity: NAN3,
            acceleration: NAN3,
            yaw: f32::NAN,
            yawspeed: f32::NAN,
        }
    }
    /// Hold position `p` [m] with yaw [rad] (NaN: hold the current yaw).
    pub const fn position(p: Vec3, yaw: f32) -> Self {
        Self {
            position: p,
            yaw,
            ..Self::empty()
        }
    }
    /// Track velocity `v` [m/s] with yaw [rad].
    pub const fn velocity(v: Vec3, yaw: f32) -> Self {
        Self {
            velocity: v,
            yaw,
            ..Self::empty()
        }
    }
    /// Position `p` [m] with velocity feed-forward `v` [m/s] and yaw [rad].
    pub const fn position_velocity(p: Vec3, v: Vec3, yaw: f32) -> Self {
        Self {
            position: p,
            velocity: v,
            yaw,
            ..Self::empty()
        }
    }
    /// Pure acceleration `a` [m/s²] with yaw [rad].
    pub const fn acceleration(a: Vec3, yaw: f32) -> Self {
        Self {
            acceleration: a,
            yaw,
            ..Self::empty()
        }
    }
    /// The wrapper's on-ground setpoint: a = (0, 0, 100) m/s² down, i.e. minimum thrust
    /// (`MulticopterPositionControl`, px4-reference.md §1.8).
    pub const fn idle() -> Self {
        Self::acceleration(Vec3::new(0.0, 0.0, 100.0), f32::NAN)
    }

    /// The same setpoint in an estimate's frame after a reset by `position`, `velocity` and
    /// `heading` (PX4 `MulticopterPositionControl`'s estimator-reset handling: the held
    /// setpoint moves with the estimate, so the reset is not flown as an error). Uncommitted
    /// (NaN) components stay uncommitted.
    pub fn moved_by(&self, position: Vec3, velocity: Vec3, heading: f32) -> Self {
        Self {
            position: self.position + position,
            velocity: self.velocity + velocity,
            yaw: crate::math::wrap_pi(self.yaw + heading),
            ..*self
        }
    }
}

/// Vehicle state estimate (PX4 `PositionControlStates`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionControlStates {
    /// Position p, NED [m].
    pub position: Vec3,
    /// Velocity v, NED [m/s].
    pub velocity: Vec3,
    /// Velocity derivative v̇ used by the D term, NED [m/s²].
    pub acceleration: Vec3,
    /// Yaw ψ [rad].
    pub yaw: f32,
}

/// Everything one `update` consumes besides `dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionControlInput {
    /// The trajectory setpoint.
    pub setpoint: TrajectorySetpoint,
    /// The state estimate.
    pub states: PositionControlStates,
    /// This step's limits.
    pub limits: PositionControlLimits,
}

/// Executed setpoints (PX4 `vehicle_local_position_setpoint`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalPositionSetpoint {
    /// Position setpoint as received, NED [m] (NaN where uncommitted).
    pub position: Vec3,
    /// Velocity setpoint after the P loop and limits, NED [m/s].
    pub velocity: Vec3,
    /// Acceleration setpoint after the PID, NED [m/s²].
    pub acceleration: Vec3,
    /// Thrust vector, NED [-] (z < 0 is up).
    pub thrust: Vec3,
    /// Yaw setpoint [rad].
    pub yaw: f32,
    /// Yaw-rate setpoint [rad/s].
    pub yawspeed: f32,
}

/// Result of a successful `update`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionControlOutput {
    /// The executed local position setpoint.
    pub local_position_setpoint: LocalPositionSetpoint,
    /// Attitude setpoint with the conversion chosen in the params.
    pub attitude_setpoint: AttitudeSetpoint,
}

/// Why `update` produced no executable setpoint (PX4: `update()` returned false).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PositionControlError {
    /// The setpoint/state combination is invalid (px4-reference.md §1.2); nothing was computed,
    /// the integrators and the thrust vector are unchanged.
    InvalidInput,
    /// `dt` is not finite or negative; nothing was computed (rtflight guard).
    InvalidDt,
    /// The computation ran (integrators advanced as in PX4) but the acceleration, thrust or
    /// yaw setpoint is not finite.
    NonFiniteOutput,
}

/// PX4 `PositionControl`: all state of the law; see the module docs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PositionControl {
    params: PositionControlParams,
    hover_thrust: f32,
    pos: Vec3,
    vel: Vec3,
    vel_dot: Vec3,
    yaw: f32,
    pos_sp: Vec3,
    vel_sp: Vec3,
    acc_sp: Vec3,
    thr_sp: Vec3,
    yaw_sp: f32,
    yawspeed_sp: f32,
    vel_int: Vec3,
}

impl PositionControl {
    /// A controller with zero state, setpoints and integral (PX4's default construction).
    pub fn new(params: &PositionControlParams) -> Self {
        let z = Vec3::zeros();
        Self {
            params: *params,
            hover_thrust: clamp_hover_thrust(params.hover_thrust),
            pos: z,
            vel: z,
            vel_dot: z,
            yaw: 0.0,
            pos_sp: z,
            vel_sp: z,
            acc_sp: z,
            thr_sp: z,
            yaw_sp: 0.0,
            yawspeed_sp: 0.0,
            vel_int: z,
        }
    }

    /// Replaces the tuning; keeps the integrators and setpoints. Also sets the hover thrust
    /// (PX4 `setHoverThrust`, no integrator bump), replacing an estimate given through
    /// `update_hover_thrust`.
    pub fn set_params(&mut self, params: &PositionControlParams) {
        self.params = *params;
        self.hover_thrust = clamp_hover_thrust(params.hover_thrust);
    }

    /// Replaces only the P/PID gains (a ground station's in-flight change): the integrators,
    /// setpoints and the hover thrust estimate stay.
    pub fn set_gains(&mut self, pos_p: Vec3, vel_p: Vec3, vel_i: Vec3, vel_d: Vec3) {
        self.params.gain_pos_p = pos_p;
        self.params.gain_vel_p = vel_p;
        self.params.gain_vel_i = vel_i;
        self.params.gain_vel_d = vel_d;
    }

    /// The tuning in use.
    pub fn params(&self) -> &PositionControlParams {
        &self.params
    }

    /// PX4 `updateHoverThrust` (§1.7): sets the hover thrust [-] (clamped to [0.05, 0.9]) and
    /// bumps `I_z` so the next thrust is unchanged. From T = a_z·h/g − h, keeping T for h → h'
    /// needs a_z' = (a_z − g)·h/h' + g, so I_z += a_z' − a_z. Skipped while a_z is not finite;
    /// a non-finite estimate is ignored (rtflight guard).
    pub fn update_hover_thrust(&mut self, hover_thrust: f32) {
        if !hover_thrust.is_finite() {
            return;
        }
        let previous = self.hover_thrust;
        self.hover_thrust = clamp_hover_thrust(hover_thrust);
        let acc_z = self.acc_sp.z;
        if acc_z.is_finite() {
            self.vel_int.z += (acc_z - ONE_G) * previous / self.hover_thrust + ONE_G - acc_z;
        }
    }

    /// Runs one step of `dt` [s]. On `Err` the getters still show what PX4 would publish.
    pub fn update(
        &mut self,
        input: &PositionControlInput,
        dt: f32,
    ) -> Result<PositionControlOutput, PositionControlError> {
        let sp = &input.setpoint;
        (self.pos_sp, self.vel_sp, self.acc_sp) = (sp.position, sp.velocity, sp.acceleration);
        (self.yaw_sp, self.yawspeed_sp) = (sp.yaw, sp.yawspeed);
        let st = &input.states;
        (self.pos, self.vel, self.vel_dot, self.yaw) =
            (st.position, st.velocity, st.acceleration, st.yaw);
        if !self.input_valid() {
            return Err(PositionControlError::InvalidInput);
        }
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(PositionControlError::InvalidDt);
        }
        let lim = PositionControlLimits {
            thr_min: px4_max(input.limits.thr_min, THR_MIN_FLOOR),
            ..input.limits
        };
        self.position_control(&lim);
        self.velocity_control(&lim, dt);
        if !self.yawspeed_sp.is_finite() {
            self.yawspeed_sp = 0.0;
        }
        if !self.yaw_sp.is_finite() {
            self.yaw_sp = self.yaw; // PX4: "TODO: better way to disable yaw control"
        }
        if !(all_finite(&self.acc_sp) && all_finite(&self.thr_sp) && self.yaw_sp.is_finite()) {
            return Err(PositionControlError::NonFiniteOutput);
        }
        Ok(PositionControlOutput {
            local_position_setpoint: self.local_position_setpoint(),
            attitude_setpoint: self.attitude_setpoint(self.params.attitude_setpoint_conversion),
        })
    }

    /// PX4 `getLocalPositionSetpoint`: the stored setpoints, valid or not.
    pub fn local_position_setpoint(&self) -> LocalPositionSetpoint {
        LocalPositionSetpoint {
            position: self.pos_sp,
            velocity: self.vel_sp,
            acceleration: self.acc_sp,
            thrust: self.thr_sp,
            yaw: self.yaw_sp,
            yawspeed: self.yawspeed_sp,
        }
    }

    /// PX4 `getAttitudeSetpoint`: the attitude of the stored thrust and yaw setpoints. After an
    /// `Err` the stored yaw setpoint may be the raw NaN input, and so may `q_d`.
    pub fn attitude_setpoint(&self, conversion: AttitudeSetpointConversion) -> AttitudeSetpoint {
        AttitudeSetpoint {
            yaw_sp_move_rate: self.yawspeed_sp,
            ..thrust_to_attitude_setpoint(conversion, &self.thr_sp, self.yaw_sp)
        }
    }

    /// Zeroes the velocity integral (PX4 `resetIntegral`).
    pub fn reset_integral(&mut self) {
        self.vel_int = Vec3::zeros();
    }

    /// Zeroes the horizontal velocity integral (PX4 `resetIntegralXY`).
    pub fn reset_integral_xy(&mut self) {
        self.vel_int.x = 0.0;
        self.vel_int.y = 0.0;
    }

    /// Velocity integral I, NED [m/s²].
    pub fn integral(&self) -> Vec3 {
        self.vel_int
    }

    /// The hover thrust in use [-].
    pub fn hover_thrust(&self) -> f32 {
        self.hover_thrust
    }

    /// PX4 `_inputValid` (§1.2), on the stored setpoints and states.
    fn input_valid(&self) -> bool {
        let (p, v, a) = (&self.pos_sp, &self.vel_sp, &self.acc_sp);
        let every_axis = (0..3).all(|i| p[i].is_finite() || v[i].is_finite() || a[i].is_finite());
        let xy_pairs = [p, v, a].iter().all(|s| s.x.is_finite() == s.y.is_finite());
        let states = (0..3).all(|i| {
            (!p[i].is_finite() || self.pos[i].is_finite())
                && (!v[i].is_finite() || (self.vel[i].is_finite() && self.vel_dot[i].is_finite()))
        });
        every_axis && xy_pairs && states
    }

    /// PX4 `_positionControl` (§1.3).
    fn position_control(&mut self, lim: &PositionControlLimits) {
        let vel_sp_position = (self.pos_sp - self.pos).component_mul(&self.params.gain_pos_p);
        self.vel_sp = add_if_not_nan_vec3(&self.vel_sp, &vel_sp_position);
        let vel_sp_position = set_zero_if_nan_vec3(&vel_sp_position);
        // The P term has priority over the feed-forward within the horizontal limit.
        let v0 = vel_sp_position.xy();
        let v1 = (self.vel_sp - vel_sp_position).xy();
        let vel_sp_xy = constrain_xy(&v0, &v1, lim.vel_horizontal);
        self.vel_sp.x = vel_sp_xy.x;
        self.vel_sp.y = vel_sp_xy.y;
        self.vel_sp.z = constrain(self.vel_sp.z, -lim.vel_up, lim.vel_down);
    }

    /// PX4 `_velocityControl` (§1.4).
    fn velocity_control(&mut self, lim: &PositionControlLimits, dt: f32) {
        let g = self.params;
        self.vel_int.z = constrain(self.vel_int.z, -ONE_G, ONE_G);
        let mut vel_error = self.vel_sp - self.vel;
        let acc_sp_velocity = vel_error.component_mul(&g.gain_vel_p) + self.vel_int
            - self.vel_dot.component_mul(&g.gain_vel_d);
        self.acc_sp = add_if_not_nan_vec3(&self.acc_sp, &acc_sp_velocity);
        self.acceleration_control(lim);

        // Vertical anti-windup by clamping (thrust before saturation).
        if (self.thr_sp.z >= -lim.thr_min && vel_error.z >= 0.0)
            || (self.thr_sp.z <= -lim.thr_max && vel_error.z <= 0.0)
        {
            vel_error.z = 0.0;
        }

        // Vertical priority; the horizontal part keeps min(|thr_xy|, margin).
        let thrust_sp_xy: Vec2 = self.thr_sp.xy();
        let thrust_sp_xy_norm = thrust_sp_xy.norm();
        let thrust_max_squared = lim.thr_max * lim.thr_max;
        let allocated_horizontal = px4_min(thrust_sp_xy_norm, g.lim_thr_xy_margin);
        let thrust_z_max_squared = thrust_max_squared - allocated_horizontal * allocated_horizontal;
        self.thr_sp.z = px4_max(self.thr_sp.z, -thrust_z_max_squared.sqrt());
        let thrust_max_xy_squared = thrust_max_squared - self.thr_sp.z * self.thr_sp.z;
        let thrust_max_xy = if thrust_max_xy_squared > 0.0 {
            thrust_max_xy_squared.sqrt()
        } else {
            0.0
        };
        if thrust_sp_xy_norm > thrust_max_xy {
            let xy = thrust_sp_xy * (thrust_max_xy / thrust_sp_xy_norm);
            self.thr_sp.x = xy.x;
            self.thr_sp.y = xy.y;
        }

        // Horizontal tracking anti-windup (Rundqwist 1990), only while saturated: feed the
        // unachieved acceleration back into the integrated error with gain 2/K_vp.
        let acc_sp_xy_produced = self.thr_sp.xy() * (ONE_G / self.hover_thrust);
        let acc_sp_xy = self.acc_sp.xy();
        if acc_sp_xy.norm_squared() > acc_sp_xy_produced.norm_squared() {
            let arw = (acc_sp_xy - acc_sp_xy_produced) * (2.0 / g.gain_vel_p.x);
            vel_error.x -= arw.x;
            vel_error.y -= arw.y;
        }

        let vel_error = set_zero_if_nan_vec3(&vel_error);
        self.vel_int += vel_error.component_mul(&g.gain_vel_i) * dt;
    }

    /// PX4 `_accelerationControl` (§1.5): thrust direction from the acceleration, tilt limit,
    /// collective from the vertical demand projected on that direction, at least T_min.
    fn acceleration_control(&mut self, lim: &PositionControlLimits) {
        let mut z_specific_force = -ONE_G;
        if !self.params.decouple_horizontal_and_vertical_acceleration {
            z_specific_force += self.acc_sp.z;
        }
        let body_z = Vec3::new(-self.acc_sp.x, -self.acc_sp.y, -z_specific_force);
        let body_z = limit_tilt(&(body_z / body_z.norm()), &Vec3::z(), lim.tilt);
        let h = self.hover_thrust;
        let thrust_ned_z = self.acc_sp.z * (h / ONE_G) - h;
        let collective_thrust = px4_min(thrust_ned_z / body_z.z, -lim.thr_min);
        self.thr_sp = body_z * collective_thrust;
    }
}

/// PX4 `setHoverThrust`: clamp to [0.05, 0.9] (NaN stays NaN).
fn clamp_hover_thrust(h: f32) -> f32 {
    constrain(h, HOVER_THRUST_MIN, HOVER_THRUST_MAX)
}
