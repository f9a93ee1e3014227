//! Vectors, quaternions and rotations with PX4's semantics (`src/lib/matrix/matrix/*.hpp`).
//!
//! Frames: world NED (x north, y east, z down), body FRD. Quaternions are Hamilton, scalar
//! first `(w, x, y, z)` and rotate body → world, so `v_ned = q ⊗ v_frd ⊗ q⁻¹`
//! (px4-reference.md §0.2). Rotation matrices are `ned_from_frd`: their columns are the body
//! axes expressed in NED.

mod euler;
mod quaternion;

pub use euler::{Euler213, Euler321};
pub use quaternion::{
    canonical, dcm_from_quat, dcm_z, quat_from_dcm, quat_from_euler321, quat_inverse,
    quat_normalized, rotate_vector, rotate_vector_inverse, shortest_arc,
};

/// 3-vector of `f32` (control laws).
pub type Vec3 = nalgebra::Vector3<f32>;
/// 2-vector of `f32` (horizontal components).
pub type Vec2 = nalgebra::Vector2<f32>;
/// 3×3 matrix of `f32`.
pub type Mat3 = nalgebra::Matrix3<f32>;
/// Quaternion of `f32`, Hamilton convention, `Quat::new(w, x, y, z)`.
pub type Quat = nalgebra::Quaternion<f32>;
/// 3-vector of `f64` (plant state, geodesy).
pub type Vec3d = nalgebra::Vector3<f64>;
/// Quaternion of `f64` (plant state).
pub type Quatd = nalgebra::Quaternion<f64>;

/// Standard gravity [m/s²], PX4 `CONSTANTS_ONE_G` (`src/lib/geo/geo.h`).
pub const ONE_G: f32 = 9.806_65;
/// Standard gravity [m/s²] in double precision.
pub const ONE_G_F64: f64 = 9.806_65;
/// `FLT_EPSILON`, the threshold PX4 uses for "numerically zero".
pub const FLT_EPSILON: f32 = f32::EPSILON;

/// PX4 `math::min`: returns `a` if `a < b`, otherwise `b` — so a NaN in either argument
/// yields `b`. PX4's NaN handling in `limitTilt` and friends relies on this.
#[inline]
pub fn px4_min(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// PX4 `math::max`: returns `a` if `a > b`, otherwise `b` (NaN yields `b`).
#[inline]
pub fn px4_max(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// PX4 `math::constrain`: `min(max(x, lo), hi)` with PX4's NaN-propagating semantics
/// (a NaN `x` stays NaN; `f32::clamp` would panic on `lo > hi`).
#[inline]
pub fn constrain(x: f32, lo: f32, hi: f32) -> f32 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// Wraps an angle to `[-π, π)` (PX4 `matrix::wrap_pi`). Non-finite input is returned as is.
#[inline]
pub fn wrap_pi(x: f32) -> f32 {
    wrap(x, -core::f32::consts::PI, core::f32::consts::PI)
}

/// Wraps `x` into `[low, high)` (PX4 `matrix::wrap`).
#[inline]
pub fn wrap(x: f32, low: f32, high: f32) -> f32 {
    if !x.is_finite() {
        return x;
    }
    if low <= x && x < high {
        return x;
    }
    let range = high - low;
    let inv_range = 1.0 / range;
    let num_wraps = ((x - low) * inv_range).floor();
    x - range * num_wraps
}

/// Wraps an angle to `[-π, π)` in double precision.
#[inline]
pub fn wrap_pi_f64(x: f64) -> f64 {
    if !x.is_finite() {
        return x;
    }
    let pi = core::f64::consts::PI;
    if (-pi..pi).contains(&x) {
        return x;
    }
    let range = 2.0 * pi;
    x - range * ((x + pi) / range).floor()
}

/// `true` if every component is finite.
#[inline]
pub fn all_finite(v: &Vec3) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// Sign as PX4 `matrix::sign`: −1, 0 or +1.
#[inline]
pub fn sign(x: f32) -> f32 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests;
