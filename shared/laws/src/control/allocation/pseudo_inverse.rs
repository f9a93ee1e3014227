//! Mixing matrix M = normalized pseudo-inverse of the effectiveness E, as PX4's
//! `ControlAllocationPseudoInverse` (`src/lib/control_allocation/control_allocation/`
//! `ControlAllocationPseudoInverse.cpp` @ `02e73e3b`; px4-reference.md §5.1).
//!
//! 1. M = E⁺ (PX4 `matrix::geninv`; here the Moore–Penrose inverse `Eᵀ(EEᵀ)⁺` computed in
//!    `f64` through the symmetric eigen-decomposition of `EEᵀ`, which is the same matrix).
//! 2. Control scales (`updateControlAllocationMatrixScale`): with `normalize_rpy`, roll and
//!    pitch share `max(s_r, s_p)` where `s = sqrt(|M_col|² / (n/2))` and n counts the entries
//!    with `|·| > 1e-3`; yaw uses the largest signed entry of its column; without
//!    `normalize_rpy` all three are 1. Each thrust axis (z first, then y, x) uses
//!    `Σ|M_i| / #{|M_i| > FLT_EPSILON}`, or the z scale if the column is empty.
//! 3. Columns divided by their scales (when the scale > `FLT_EPSILON`), then every entry with
//!    `|·| < 1e-3` set to 0 (`normalizeControlAllocationMatrix`).
//!
//! Allocated control is `(E·u)∘scale`, so it is expressed in the demanded units.
//! A non-finite E (impossible through [`super::Geometry`]) yields a zero M.

use super::{ActuatorVector, ControlAxis, ControlVector, Effectiveness, MAX_ROTORS, MixMatrix};
use crate::math::FLT_EPSILON;
use nalgebra::{Matrix6, SMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Entries of M below this magnitude are zeroed, and roll/pitch entries above it are counted.
pub const SMALL_ENTRY: f32 = 1e-3;
/// Eigenvalues of `EEᵀ` below `RANK_TOLERANCE · λ_max` count as zero (σ below ~3e-6·σ_max).
const RANK_TOLERANCE: f64 = 1e-11;
/// A unit demand on an axis must be reproduced by `E·E⁺` to this accuracy to be controllable.
const CONTROLLABILITY_TOLERANCE: f64 = 1e-6;

type Effectiveness64 = SMatrix<f64, 6, MAX_ROTORS>;
type Mix64 = SMatrix<f64, MAX_ROTORS, 6>;

fn geninv64(e: &Effectiveness64) -> Mix64 {
    if !e.iter().all(|x| x.is_finite()) {
        return Mix64::zeros();
    }
    let gram = e * e.transpose();
    let Some(eigen) = SymmetricEigen::try_new(gram, f64::EPSILON, 10_000) else {
        return Mix64::zeros();
    };
    let lambda_max = eigen.eigenvalues.iter().fold(0.0_f64, |m, &l| m.max(l));
    let mut gram_pinv = Matrix6::<f64>::zeros();
    if lambda_max > 0.0 {
        for (i, &lambda) in eigen.eigenvalues.iter().enumerate() {
            if lambda > lambda_max * RANK_TOLERANCE {
                let v = eigen.eigenvectors.column(i);
                gram_pinv += v * v.transpose() / lambda;
            }
        }
    }
    e.transpose() * gram_pinv
}

/// The Moore–Penrose pseudo-inverse of E (PX4 `matrix::geninv`), unnormalized.
pub fn geninv(e: &Effectiveness) -> MixMatrix {
    geninv64(&e.cast::<f64>()).cast::<f32>()
}

/// The first of roll, pitch, yaw, collective thrust that E cannot produce independently of
/// the other axes (`E·E⁺` is not the identity on it), or `None` if all four are controllable.
pub fn uncontrollable_axis(e: &Effectiveness) -> Option<ControlAxis> {
    let e64 = e.cast::<f64>();
    let projection = e64 * geninv64(&e64);
    [
        ControlAxis::Roll,
        ControlAxis::Pitch,
        ControlAxis::Yaw,
        ControlAxis::ThrustZ,
    ]
    .into_iter()
    .find(|axis| {
        let k = axis.index();
        (0..6).any(|j| {
            let target = if j == k { 1.0 } else { 0.0 };
            let error = (projection[(j, k)] - target).abs();
            error.is_nan() || error > CONTROLLABILITY_TOLERANCE
        })
    })
}

/// PX4 `updateControlAllocationMatrixScale` on the raw pseudo-inverse `mix`.
pub fn control_allocation_scale(
    mix: &MixMatrix,
    num_actuators: usize,
    normalize_rpy: bool,
) -> ControlVector {
    let n = num_actuators.min(MAX_ROTORS);
    let mut scale = ControlVector::repeat(1.0);
    if normalize_rpy {
        let rms_scale = |col: usize| {
            let count = (0..n)
                .filter(|&i| mix[(i, col)].abs() > SMALL_ENTRY)
                .count();
            if count > 0 {
                (mix.column(col).norm_squared() / (count as f32 / 2.0)).sqrt()
            } else {
                1.0
            }
        };
        let (roll, pitch) = (rms_scale(0), rms_scale(1));
        scale[0] = if roll > pitch { roll } else { pitch }; // fmaxf, inputs finite
        scale[1] = scale[0];
        scale[2] = mix.column(2).max();
    }
    for axis in (0..3).rev() {
        let col = 3 + axis;
        let sum: f32 = (0..n).map(|i| mix[(i, col)].abs()).sum();
        let count = (0..n)
            .filter(|&i| mix[(i, col)].abs() > FLT_EPSILON)
            .count();
        scale[col] = if count > 0 {
            sum / count as f32
        } else {
            scale[5]
        };
    }
    scale
}

/// PX4 `normalizeControlAllocationMatrix`: divides the columns by `scale` and zeroes the
/// entries below [`SMALL_ENTRY`] of the first `num_actuators` rows.
pub fn normalize(mix: &mut MixMatrix, scale: &ControlVector, num_actuators: usize) {
    if scale[0] > FLT_EPSILON {
        let (s0, s1) = (scale[0], scale[1]);
        mix.column_mut(0).unscale_mut(s0);
        mix.column_mut(1).unscale_mut(s1);
    }
    if scale[2] > FLT_EPSILON {
        mix.column_mut(2).unscale_mut(scale[2]);
    }
    if scale[3] > FLT_EPSILON {
        for col in 3..6 {
            mix.column_mut(col).unscale_mut(scale[col]);
        }
    }
    for i in 0..num_actuators.min(MAX_ROTORS) {
        for j in 0..6 {
            if mix[(i, j)].abs() < SMALL_ENTRY {
                mix[(i, j)] = 0.0;
            }
        }
    }
}

/// The normalized mixing matrix and its control scales.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PseudoInverse {
    mix: MixMatrix,
    scale: ControlVector,
}

impl PseudoInverse {
    /// Pseudo-inverse of `e`, scaled and cleaned as PX4 does when the normalization scale is
    /// (re)computed (`update_normalization_scale = true`).
    pub fn new(e: &Effectiveness, num_actuators: usize, normalize_rpy: bool) -> Self {
        let mut mix = geninv(e);
        let scale = control_allocation_scale(&mix, num_actuators, normalize_rpy);
        normalize(&mut mix, &scale, num_actuators);
        Self { mix, scale }
    }

    /// Pseudo-inverse of `e` on a fresh allocator loaded with
    /// `update_normalization_scale = false`: the scales keep their initial value 1, so only
    /// the small entries are zeroed (what PX4's 2024 desaturation tests exercise).
    pub fn unscaled(e: &Effectiveness, num_actuators: usize) -> Self {
        let mut mix = geninv(e);
        let scale = ControlVector::repeat(1.0);
        normalize(&mut mix, &scale, num_actuators);
        Self { mix, scale }
    }

    /// The normalized mixing matrix M.
    pub fn mix(&self) -> &MixMatrix {
        &self.mix
    }

    /// The control scales (`_control_allocation_scale`).
    pub fn scale(&self) -> &ControlVector {
        &self.scale
    }

    /// Unconstrained allocation `u = M·c` (PX4 `ControlAllocationPseudoInverse::allocate`).
    pub fn allocate(&self, control: &ControlVector) -> ActuatorVector {
        self.mix * control
    }

    /// Control produced by `u` in demanded units, `(E·u)∘scale` (`getAllocatedControl`).
    pub fn allocated_control(&self, e: &Effectiveness, u: &ActuatorVector) -> ControlVector {
        (e * u).component_mul(&self.scale)
    }
}

#[cfg(test)]
mod tests;
