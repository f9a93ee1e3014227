//! Quaternion helpers mirroring `src/lib/matrix/matrix/Quaternion.hpp` and `Dcm.hpp`.

use super::{FLT_EPSILON, Mat3, Quat, Vec3, sign};

/// Third column of the rotation matrix of `q` (the body z axis in NED), PX4 `Quatf::dcm_z`.
#[inline]
pub fn dcm_z(q: &Quat) -> Vec3 {
    let (a, b, c, d) = (q.w, q.i, q.j, q.k);
    Vec3::new(
        2.0 * (a * c + b * d),
        2.0 * (c * d - a * b),
        a * a - b * b - c * c + d * d,
    )
}

/// `q` multiplied by the sign of its first component with magnitude above `FLT_EPSILON`
/// (PX4 `Quaternion::canonical`): the representative with positive scalar part.
#[inline]
pub fn canonical(q: &Quat) -> Quat {
    for c in [q.w, q.i, q.j, q.k] {
        if c.abs() > FLT_EPSILON {
            return q * sign(c);
        }
    }
    *q
}

/// `q / |q|`. A zero quaternion stays zero-divided (NaN), as in PX4.
#[inline]
pub fn quat_normalized(q: &Quat) -> Quat {
    q / q.norm()
}

/// PX4 `Quaternion::inversed`: conjugate divided by the squared norm.
#[inline]
pub fn quat_inverse(q: &Quat) -> Quat {
    let n2 = q.norm_squared();
    Quat::new(q.w / n2, -q.i / n2, -q.j / n2, -q.k / n2)
}

/// Rotates `v` by `q` (body → world for an attitude quaternion), PX4 `Quaternion::rotateVector`.
#[inline]
pub fn rotate_vector(q: &Quat, v: &Vec3) -> Vec3 {
    dcm_from_quat(q) * v
}

/// Rotates `v` by `q⁻¹` (world → body), PX4 `Quaternion::rotateVectorInverse`.
#[inline]
pub fn rotate_vector_inverse(q: &Quat, v: &Vec3) -> Vec3 {
    dcm_from_quat(q).transpose() * v
}

/// Rotation matrix `ned_from_frd` of a unit quaternion (PX4 `Dcm(const Quaternion&)`).
pub fn dcm_from_quat(q: &Quat) -> Mat3 {
    let (a, b, c, d) = (q.w, q.i, q.j, q.k);
    let (aa, bb, cc, dd) = (a * a, b * b, c * c, d * d);
    Mat3::new(
        aa + bb - cc - dd,
        2.0 * (b * c - a * d),
        2.0 * (a * c + b * d),
        2.0 * (b * c + a * d),
        aa - bb + cc - dd,
        2.0 * (c * d - a * b),
        2.0 * (b * d - a * c),
        2.0 * (a * b + c * d),
        aa - bb - cc + dd,
    )
}

/// Quaternion of a rotation matrix with PX4's four-branch method (`Quaternion(const Dcm&)`):
/// trace > 0; else R00 largest; else R11 > R22; else.
pub fn quat_from_dcm(r: &Mat3) -> Quat {
    let t = r.trace();
    if t > 0.0 {
        let s = (1.0 + t).sqrt();
        let w = 0.5 * s;
        let f = 0.5 / s;
        Quat::new(
            w,
            (r[(2, 1)] - r[(1, 2)]) * f,
            (r[(0, 2)] - r[(2, 0)]) * f,
            (r[(1, 0)] - r[(0, 1)]) * f,
        )
    } else if r[(0, 0)] > r[(1, 1)] && r[(0, 0)] > r[(2, 2)] {
        let s = (1.0 + r[(0, 0)] - r[(1, 1)] - r[(2, 2)]).sqrt();
        let x = 0.5 * s;
        let f = 0.5 / s;
        Quat::new(
            (r[(2, 1)] - r[(1, 2)]) * f,
            x,
            (r[(1, 0)] + r[(0, 1)]) * f,
            (r[(0, 2)] + r[(2, 0)]) * f,
        )
    } else if r[(1, 1)] > r[(2, 2)] {
        let s = (1.0 - r[(0, 0)] + r[(1, 1)] - r[(2, 2)]).sqrt();
        let y = 0.5 * s;
        let f = 0.5 / s;
        Quat::new(
            (r[(0, 2)] - r[(2, 0)]) * f,
            (r[(1, 0)] + r[(0, 1)]) * f,
            y,
            (r[(2, 1)] + r[(1, 2)]) * f,
        )
    } else {
        let s = (1.0 - r[(0, 0)] - r[(1, 1)] + r[(2, 2)]).sqrt();
        let z = 0.5 * s;
        let f = 0.5 / s;
        Quat::new(
            (r[(1, 0)] - r[(0, 1)]) * f,
            (r[(0, 2)] + r[(2, 0)]) * f,
            (r[(2, 1)] + r[(1, 2)]) * f,
            z,
        )
    }
}

/// Quaternion of 3-2-1 Euler angles (roll φ, pitch θ, yaw ψ), PX4 `Quaternion(const Euler&)`.
pub fn quat_from_euler321(roll: f32, pitch: f32, yaw: f32) -> Quat {
    let (sp, cp) = (roll * 0.5).sin_cos();
    let (st, ct) = (pitch * 0.5).sin_cos();
    let (ss, cs) = (yaw * 0.5).sin_cos();
    Quat::new(
        cp * ct * cs + sp * st * ss,
        sp * ct * cs - cp * st * ss,
        cp * st * cs + sp * ct * ss,
        cp * ct * ss - sp * st * cs,
    )
}

/// Shortest-arc rotation taking the direction of `src` to the direction of `dst`
/// (PX4 `Quaternion(const Vector3& src, const Vector3& dst)`, eps = 1e-5).
///
/// Antiparallel vectors have no unique shortest arc: PX4 rotates by 180° about
/// `src × e`, where `e` is the unit axis of `src`'s smallest-magnitude component (ties go to z).
pub fn shortest_arc(src: &Vec3, dst: &Vec3) -> Quat {
    const EPS: f32 = 1e-5;
    let mut cr = src.cross(dst);
    let dt = src.dot(dst);
    let w;
    if cr.norm() < EPS && dt < 0.0 {
        let a = src.abs();
        let axis = if a.x < a.y {
            if a.x < a.z { Vec3::x() } else { Vec3::z() }
        } else if a.y < a.z {
            Vec3::y()
        } else {
            Vec3::z()
        };
        w = 0.0;
        cr = src.cross(&axis);
    } else {
        w = dt + (src.norm_squared() * dst.norm_squared()).sqrt();
    }
    quat_normalized(&Quat::new(w, cr.x, cr.y, cr.z))
}
