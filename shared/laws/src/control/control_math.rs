//! Vector helpers of the position controller and the thrust → attitude conversions.
//!
//! Mirrors `src/modules/mc_pos_control/PositionControl/ControlMath.{hpp,cpp}` (PX4 `main` @
//! `02e73e3b`; px4-reference.md §1.3, §1.5, §1.6): `limit_tilt`, `body_z_to_attitude`,
//! `thrust_to_attitude`, `constrain_xy`, `add_if_not_nan`, plus PX4's legacy
//! `cross_sphere_line`, which only PX4's unit test still calls (see its doc).
//!
//! It adds the seed paper's baseline, the small-angle conversion of paper Eq. 14
//! (`thrust_to_attitude_linearized`), and `AttitudeSetpointConversion` to choose between the two
//! conversions (paper §4, Fig. 16).
//!
//! Frames: world NED, body FRD; a thrust vector points up when its z is negative; quaternions
//! are Hamilton, scalar first, body → world (px4-reference.md §0.2). Thrust is normalised
//! (hover ≈ `hover_thrust`, full = 1). "Not finite" is PX4's `!PX4_ISFINITE`: NaN and ±∞ both
//! mean "uncommitted" in `add_if_not_nan`.

use crate::math::{
    FLT_EPSILON, ONE_G, Quat, Vec2, Vec3, constrain, px4_min, quat_from_dcm, quat_from_euler321,
};
use serde::{Deserialize, Serialize};

#[cfg(test)]
mod tests;

/// Attitude setpoint handed to the attitude controller (PX4 `vehicle_attitude_setpoint`, minus
/// the logging-only and fixed-wing fields).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeSetpoint {
    /// Desired attitude, body (FRD) → world (NED).
    pub q_d: Quat,
    /// Normalised thrust in body FRD [-]; a multicopter uses only z, negative = up.
    pub thrust_body: Vec3,
    /// Yaw-rate feed-forward about world z [rad/s].
    pub yaw_sp_move_rate: f32,
}

crate::named_enum! {
    /// How a thrust vector and a yaw become an attitude setpoint (`[position]
    /// attitude_setpoint`, `--attitude-setpoint`).
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum AttitudeSetpointConversion: "attitude setpoint conversion" {
        /// PX4's geometric construction (`thrustToAttitude`): body z along −thrust, collective `|thr|`.
        #[default]
        Geometric => "geometric",
        /// The seed paper's small-angle baseline (paper Eq. 14), see `thrust_to_attitude_linearized`.
        Linearized => "linearized",
    }
}

/// Converts a thrust vector [-] (NED) and a yaw setpoint [rad] with the chosen conversion.
/// `yaw_sp_move_rate` of the result is 0; the caller fills it in.
pub fn thrust_to_attitude_setpoint(
    conversion: AttitudeSetpointConversion,
    thr_sp: &Vec3,
    yaw_sp: f32,
) -> AttitudeSetpoint {
    match conversion {
        AttitudeSetpointConversion::Geometric => thrust_to_attitude(thr_sp, yaw_sp),
        AttitudeSetpointConversion::Linearized => thrust_to_attitude_linearized(thr_sp, yaw_sp),
    }
}

/// PX4 `thrustToAttitude`: `q_d = body_z_to_attitude(−thr_sp, yaw_sp)` and
/// `thrust_body = (0, 0, −|thr_sp|)`. `yaw_sp_move_rate` is 0.
pub fn thrust_to_attitude(thr_sp: &Vec3, yaw_sp: f32) -> AttitudeSetpoint {
    AttitudeSetpoint {
        q_d: body_z_to_attitude(&(-thr_sp), yaw_sp),
        thrust_body: Vec3::new(0.0, 0.0, -thr_sp.norm()),
        yaw_sp_move_rate: 0.0,
    }
}

/// The seed paper's baseline (Eq. 14): roll and pitch from the small-angle relation between
/// horizontal acceleration and tilt about hover, in PX4's NED/FRD frames:
/// `φ = (a_y cos ψ − a_x sin ψ)/g`, `θ = −(a_x cos ψ + a_y sin ψ)/g`, `q_d` = 3-2-1 Euler
/// (φ, θ, ψ = `yaw_sp`), `thrust_body = (0, 0, −|thr_z|)` (no tilt compensation).
///
/// Derivation: with thrust along −z_body, `a = g·e_z − T·z_b`, and for 3-2-1 angles
/// `z_b ≈ (θ cos ψ + φ sin ψ, θ sin ψ − φ cos ψ, 1)` to first order; with `T ≈ g` this gives
/// `a_x = −g(θ cos ψ + φ sin ψ)`, `a_y = −g(θ sin ψ − φ cos ψ)`, solved above. The paper writes
/// `φ = (a_x sin ψ − a_y cos ψ)/g`, `θ = (a_x cos ψ + a_y sin ψ)/g`: the same law in a z-up
/// frame with thrust along +z_body (x north, y west, z up, body forward-left-up). The map
/// NED → that frame is the 180° rotation about north, `(x, y, z) ↦ (x, −y, −z)`, under which
/// 3-2-1 angles map as `(φ, θ, ψ) ↦ (φ, −θ, −ψ)`; substituting turns Eq. 14 into the formulas
/// here. Evaluated on the same NED numbers, Eq. 14 has both signs flipped.
///
/// The demanded horizontal acceleration [m/s²] is read back from the (already saturated)
/// thrust vector as `a_xy = g·thr_xy/(−thr_z)`, so both conversions see the same demand: PX4's
/// body z is `normalize(−a_x, −a_y, g)`, whose horizontal-to-vertical ratio is exactly `a_xy/g`.
/// The linearised tilt is therefore `≈ tan` of the geometric one (more tilt for large demands)
/// and, without `1/cos` compensation, it also loses vertical thrust. A thrust with no upward
/// part (`−thr_z ≤ FLT_EPSILON`) defines no acceleration: the attitude is then level.
pub fn thrust_to_attitude_linearized(thr_sp: &Vec3, yaw_sp: f32) -> AttitudeSetpoint {
    let thr_up = -thr_sp.z;
    let (a_x, a_y) = if thr_up <= FLT_EPSILON {
        (0.0, 0.0)
    } else {
        (ONE_G * thr_sp.x / thr_up, ONE_G * thr_sp.y / thr_up)
    };
    let (sin_yaw, cos_yaw) = yaw_sp.sin_cos();
    let roll = (a_y * cos_yaw - a_x * sin_yaw) / ONE_G;
    let pitch = -(a_x * cos_yaw + a_y * sin_yaw) / ONE_G;
    AttitudeSetpoint {
        q_d: quat_from_euler321(roll, pitch, yaw_sp),
        thrust_body: Vec3::new(0.0, 0.0, -thr_sp.z.abs()),
        yaw_sp_move_rate: 0.0,
    }
}

/// PX4 `bodyzToAttitude`: the attitude whose body z axis points along `body_z` (NED, any
/// length) with heading `yaw_sp` [rad]: `x = (−sin ψ, cos ψ, 0) × z`, negated when inverted
/// (keeps the nose forward), `(0, 0, 1)` when z is horizontal; `y = z × x`.
/// A (near-)zero `body_z` means level.
pub fn body_z_to_attitude(body_z: &Vec3, yaw_sp: f32) -> Quat {
    let mut body_z = *body_z;
    if body_z.norm_squared() < FLT_EPSILON {
        body_z.z = 1.0;
    }
    body_z /= body_z.norm();

    let (sin_yaw, cos_yaw) = yaw_sp.sin_cos();
    let y_c = Vec3::new(-sin_yaw, cos_yaw, 0.0);
    let mut body_x = y_c.cross(&body_z);
    if body_z.z < 0.0 {
        body_x = -body_x;
    }
    if body_z.z.abs() < 0.000_001 {
        // Thrust in the horizontal plane: yaw is meaningless; point x down to get a valid frame.
        body_x = Vec3::z();
    }
    body_x /= body_x.norm();
    let body_y = body_z.cross(&body_x);

    let r_sp = crate::math::Mat3::from_columns(&[body_x, body_y, body_z]);
    quat_from_dcm(&r_sp)
}

/// PX4 `limitTilt`: rotates `body_unit` towards `world_unit` (both unit) in their common plane
/// until the angle between them is at most `max_angle` [rad]; returns a unit vector.
/// Exactly (anti)parallel vectors tilt towards +x. The dot product is clamped to [−1, 1] before
/// `acos` (px4-reference.md §1.5: PX4's `acos(1 + ε)` = NaN would select `max_angle`).
pub fn limit_tilt(body_unit: &Vec3, world_unit: &Vec3, max_angle: f32) -> Vec3 {
    let dot_product_unit = body_unit.dot(world_unit);
    let angle = px4_min(constrain(dot_product_unit, -1.0, 1.0).acos(), max_angle);
    let mut rejection = body_unit - world_unit * dot_product_unit;
    if rejection.norm_squared() < FLT_EPSILON {
        rejection.x = 1.0;
    }
    world_unit * angle.cos() + rejection * (angle.sin() / rejection.norm())
}

/// PX4 `constrainXY`: `v0 + v1` limited to length `max`, where `v0` has priority: if `v0`
/// alone reaches `max` it is scaled to `max`; otherwise `v0 + s·v1/|v1|` with `s ≥ 0` chosen so
/// the length is exactly `max`. A non-finite `v1` yields NaN (px4-reference.md §1.3).
pub fn constrain_xy(v0: &Vec2, v1: &Vec2, max: f32) -> Vec2 {
    let sum = v0 + v1;
    if sum.norm() <= max {
        sum
    } else if v0.norm() >= max || (v1 - v0).norm() < 0.001 {
        // v0 alone reaches the limit, or v1 adds nothing new: v0's direction at full length.
        v0 * (max / v0.norm())
    } else if v0.norm() < 0.001 {
        v1 * (max / v1.norm())
    } else {
        // |v0 + s·u|² = max² with u = v1/|v1|: s² + 2(u·v0)s + |v0|² − max² = 0, positive root.
        let u1 = v1 / v1.norm();
        let m = u1.dot(v0);
        let c = v0.dot(v0) - max * max;
        let s = -m + (m * m - c).sqrt();
        v0 + u1 * s
    }
}

/// PX4 `addIfNotNan`: `setpoint + addition` if both are finite, `addition` if `setpoint` is
/// not finite (uncommitted), else `setpoint` unchanged.
#[inline]
pub fn add_if_not_nan(setpoint: f32, addition: f32) -> f32 {
    if setpoint.is_finite() && addition.is_finite() {
        setpoint + addition
    } else if !setpoint.is_finite() {
        addition
    } else {
        setpoint
    }
}

/// PX4 `addIfNotNanVector3f`: `add_if_not_nan` per component.
#[inline]
pub fn add_if_not_nan_vec3(setpoint: &Vec3, addition: &Vec3) -> Vec3 {
    setpoint.zip_map(addition, add_if_not_nan)
}

/// PX4 `setZeroIfNanVector3f`: non-finite components (NaN, ±∞) become 0.
#[inline]
pub fn set_zero_if_nan_vec3(v: &Vec3) -> Vec3 {
    add_if_not_nan_vec3(v, &Vec3::zeros())
}

/// PX4 `cross_sphere_line` (legacy): the target on the line `line_a → line_b` for a vehicle at
/// `sphere_c` with look-ahead radius `sphere_r` [m]. Returns `(true, point)` when the sphere
/// crosses the line (the forward crossing, or `line_b` once past it) and `(false, point)`
/// otherwise (the foot of the perpendicular, clamped to the segment ends).
///
/// PX4 v1.6.5's position setpoint generation used it (px4-reference.md §2.4, the code the seed
/// paper analyses); current PX4 keeps it only for `ControlMathTest`, and no rtflight law calls
/// it yet. Deviation: for a degenerate line (`|b − a| < 0.01`) PX4 returns true and leaves its
/// output argument untouched; here the point is `line_b`.
pub fn cross_sphere_line(
    sphere_c: &Vec3,
    sphere_r: f32,
    line_a: &Vec3,
    line_b: &Vec3,
) -> (bool, Vec3) {
    let ab = line_b - line_a;
    if ab.norm() < 0.01 {
        return (true, *line_b);
    }
    let ab_norm = ab / ab.norm();
    let d = line_a + ab_norm * (sphere_c - line_a).dot(&ab_norm);
    let cd_len = (sphere_c - d).norm();
    let past_b = (sphere_c - line_b).dot(&ab_norm) > 0.0;
    if sphere_r > cd_len {
        if past_b {
            (true, *line_b)
        } else {
            let dx_len = (sphere_r * sphere_r - cd_len * cd_len).sqrt();
            (true, d + ab_norm * dx_len)
        }
    } else if past_b {
        (false, *line_b)
    } else if (sphere_c - line_a).dot(&ab_norm) < 0.0 {
        (false, *line_a)
    } else {
        (false, d)
    }
}
