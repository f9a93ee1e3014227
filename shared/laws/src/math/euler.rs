//! Euler angle decompositions: PX4's 3-2-1 (`src/lib/matrix/matrix/Euler.hpp`) and the seed
//! paper's 2-1-3 sequence (paper §2.1: pitch, then roll, then yaw).

use super::{Mat3, Quat, dcm_from_quat, quat_from_euler321};

/// 3-2-1 (yaw, pitch, roll) Euler angles [rad], the convention PX4 logs and uses for yaw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Euler321 {
    /// Roll φ about body x [rad].
    pub roll: f32,
    /// Pitch θ about the once-rotated y axis [rad].
    pub pitch: f32,
    /// Yaw ψ about world z (down) [rad]; 0 = north, +π/2 = east.
    pub yaw: f32,
}

impl Euler321 {
    /// Decomposes `ned_from_frd` as PX4 `Euler(const Dcm&)`: θ = asin(−R20) and, away from
    /// the ±90° pitch singularity, φ = atan2(R21, R22), ψ = atan2(R10, R00).
    pub fn from_dcm(r: &Mat3) -> Self {
        let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
        let half_pi = core::f32::consts::FRAC_PI_2;
        let (roll, yaw) = if (pitch - half_pi).abs() < 1.0e-3 {
            (0.0, r[(1, 2)].atan2(r[(0, 2)]))
        } else if (pitch + half_pi).abs() < 1.0e-3 {
            (0.0, (-r[(1, 2)]).atan2(-r[(0, 2)]))
        } else {
            (r[(2, 1)].atan2(r[(2, 2)]), r[(1, 0)].atan2(r[(0, 0)]))
        };
        Self { roll, pitch, yaw }
    }

    /// Euler angles of an attitude quaternion.
    pub fn from_quat(q: &Quat) -> Self {
        Self::from_dcm(&dcm_from_quat(q))
    }

    /// The quaternion of these angles.
    pub fn to_quat(&self) -> Quat {
        quat_from_euler321(self.roll, self.pitch, self.yaw)
    }
}

/// The seed paper's 2-1-3 decomposition (§2.1): `R = R_y(θ) · R_x(φ) · R_z(ψ)`, i.e. pitch θ
/// first, then roll φ — giving the tilted intermediate frame C — then yaw ψ about the tilted
/// z axis, giving the body frame B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Euler213 {
    /// Pitch θ, the first rotation, about axis 2 [rad].
    pub pitch: f32,
    /// Roll φ, the second rotation, about the once-rotated axis 1 [rad].
    pub roll: f32,
    /// Yaw ψ, the third rotation, about the twice-rotated axis 3 [rad].
    pub yaw: f32,
}

impl Euler213 {
    /// Rotation matrix `ned_from_frd` of these angles.
    pub fn to_dcm(&self) -> Mat3 {
        let (sp, cp) = self.roll.sin_cos();
        let (st, ct) = self.pitch.sin_cos();
        let (ss, cs) = self.yaw.sin_cos();
        Mat3::new(
            ct * cs + st * sp * ss,
            -ct * ss + st * sp * cs,
            st * cp,
            cp * ss,
            cp * cs,
            -sp,
            -st * cs + ct * sp * ss,
            st * ss + ct * sp * cs,
            ct * cp,
        )
    }

    /// Decomposes `ned_from_frd`: φ = asin(−R12), θ = atan2(R02, R22), ψ = atan2(R10, R11).
    /// Unique while |φ| < 90°.
    pub fn from_dcm(r: &Mat3) -> Self {
        Self {
            roll: (-r[(1, 2)]).clamp(-1.0, 1.0).asin(),
            pitch: r[(0, 2)].atan2(r[(2, 2)]),
            yaw: r[(1, 0)].atan2(r[(1, 1)]),
        }
    }

    /// The tilt-only part `R_C = R_y(θ)·R_x(φ)` (the paper's intermediate frame C).
    pub fn tilt_dcm(&self) -> Mat3 {
        Self { yaw: 0.0, ..*self }.to_dcm()
    }
}
