//! Rotor geometry → effectiveness matrix E, as PX4's `ActuatorEffectivenessRotors`
//! (`src/modules/control_allocator/VehicleActuatorEffectiveness/ActuatorEffectivenessRotors.cpp`
//! @ `02e73e3b`, `computeEffectivenessMatrix` and `tiltedAxis`; px4-reference.md §5.1, §5.4).
//!
//! For rotor i with position r (body FRD, m), unit axis a (the thrust direction, default
//! (0, 0, −1) = up), thrust coefficient `CT` (`CA_ROTORi_CT`) and moment ratio `KM`
//! (`CA_ROTORi_KM`, positive = the propeller turns CCW seen from above):
//! force column `CT·a`, moment column `CT·(r × a) − CT·KM·a`. For an upward axis that is
//! roll `−CT·r_y`, pitch `+CT·r_x`, yaw `+CT·KM`, Fz `−CT`. As in PX4, a rotor whose axis has
//! zero length or whose `|CT| < FLT_EPSILON` keeps its actuator slot but gets a zero column.
//! This is the seed paper's Eq. 2 (paper-notes.md "Motor model") for an arbitrary layout, with
//! the paper's `k_f ω_i²` replaced by the normalized motor command and `k_m/k_f` by `KM`.
//!
//! Rotor indices in errors and presets are 0-based, like `CA_ROTOR0_*`; PX4's motor numbers
//! (§5.4, "motor 1") are index + 1.

use super::{ControlAxis, Effectiveness, MAX_ROTORS};
use crate::math::{FLT_EPSILON, Vec3, dcm_from_quat, quat_from_euler321};
use core::fmt;

/// PX4's default `CA_ROTORi_CT`.
pub const DEFAULT_THRUST_COEF: f32 = 6.5;
/// PX4's default `CA_ROTORi_KM` magnitude.
pub const DEFAULT_MOMENT_RATIO: f32 = 0.05;

/// One rotor, as the `CA_ROTORi_*` parameters describe it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorGeometry {
    /// Rotor position relative to the centre of gravity, body FRD [m] (`PX`, `PY`, `PZ`).
    pub position: Vec3,
    /// Thrust direction, body FRD, any length (normalized here; zero = rotor ignored)
    /// (`AX`, `AY`, `AZ`).
    pub axis: Vec3,
    /// Thrust coefficient `CT` [normalized thrust per unit command].
    pub thrust_coef: f32,
    /// Moment ratio `KM` [m]: reaction torque per thrust; positive = CCW seen from above.
    pub moment_ratio: f32,
}

impl RotorGeometry {
    /// An upward-thrusting rotor at `position` [m].
    pub fn new(position: Vec3, thrust_coef: f32, moment_ratio: f32) -> Self {
        Self {
            position,
            axis: Vec3::new(0.0, 0.0, -1.0),
            thrust_coef,
            moment_ratio,
        }
    }
}

impl Default for RotorGeometry {
    /// PX4's parameter defaults: at the origin, thrusting up, `CT` 6.5, `KM` 0.05.
    fn default() -> Self {
        Self::new(Vec3::zeros(), DEFAULT_THRUST_COEF, DEFAULT_MOMENT_RATIO)
    }
}

/// Which rotor parameter an error refers to, named by its `CA_ROTORi_` suffix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotorField {
    /// `PX`, position x.
    PositionX,
    /// `PY`, position y.
    PositionY,
    /// `PZ`, position z.
    PositionZ,
    /// `AX`, axis x.
    AxisX,
    /// `AY`, axis y.
    AxisY,
    /// `AZ`, axis z.
    AxisZ,
    /// `CT`, thrust coefficient.
    ThrustCoef,
    /// `KM`, moment ratio.
    MomentRatio,
}

impl RotorField {
    /// The PX4 parameter suffix (`"CT"`).
    pub const fn param_suffix(self) -> &'static str {
        match self {
            Self::PositionX => "PX",
            Self::PositionY => "PY",
            Self::PositionZ => "PZ",
            Self::AxisX => "AX",
            Self::AxisY => "AY",
            Self::AxisZ => "AZ",
            Self::ThrustCoef => "CT",
            Self::MomentRatio => "KM",
        }
    }
}

/// Why a geometry cannot be used for allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeometryError {
    /// The rotor list is empty.
    NoRotors,
    /// More rotors than actuator slots ([`MAX_ROTORS`]).
    TooManyRotors {
        /// Number of rotors given.
        count: usize,
    },
    /// A rotor parameter is NaN or infinite.
    NonFinite {
        /// 0-based rotor index (`CA_ROTOR<rotor>_*`).
        rotor: usize,
        /// The offending parameter.
        field: RotorField,
    },
    /// The effectiveness matrix does not let the allocator command this axis independently.
    Singular {
        /// The first uncontrollable axis among roll, pitch, yaw, collective thrust.
        axis: ControlAxis,
    },
}

impl fmt::Display for GeometryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoRotors => write!(f, "geometry has no rotors"),
            Self::TooManyRotors { count } => write!(
                f,
                "geometry has {count} rotors, at most {MAX_ROTORS} are supported"
            ),
            Self::NonFinite { rotor, field } => {
                write!(f, "rotor {rotor}: {} is not finite", field.param_suffix())
            }
            Self::Singular { axis } => write!(
                f,
                "effectiveness matrix is singular: {} is not controllable",
                axis.name()
            ),
        }
    }
}

impl std::error::Error for GeometryError {}

/// A validated rotor layout of 1..=[`MAX_ROTORS`] rotors with finite parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    rotors: [RotorGeometry; MAX_ROTORS],
    count: usize,
}

impl Geometry {
    /// Any N-rotor layout; checks count and finiteness (not controllability, which
    /// [`super::ControlAllocator::new`] checks).
    pub fn from_rotors(rotors: &[RotorGeometry]) -> Result<Self, GeometryError> {
        if rotors.is_empty() {
            return Err(GeometryError::NoRotors);
        }
        if rotors.len() > MAX_ROTORS {
            return Err(GeometryError::TooManyRotors {
                count: rotors.len(),
            });
        }
        for (rotor, r) in rotors.iter().enumerate() {
            let fields = [
                (r.position.x, RotorField::PositionX),
                (r.position.y, RotorField::PositionY),
                (r.position.z, RotorField::PositionZ),
                (r.axis.x, RotorField::AxisX),
                (r.axis.y, RotorField::AxisY),
                (r.axis.z, RotorField::AxisZ),
                (r.thrust_coef, RotorField::ThrustCoef),
                (r.moment_ratio, RotorField::MomentRatio),
            ];
            if let Some(&(_, field)) = fields.iter().find(|(value, _)| !value.is_finite()) {
                return Err(GeometryError::NonFinite { rotor, field });
            }
        }
        let mut all = [RotorGeometry::default(); MAX_ROTORS];
        all[..rotors.len()].copy_from_slice(rotors);
        Ok(Self {
            rotors: all,
            count: rotors.len(),
        })
    }

    /// Quad X in PX4 numbering (§5.4): 1 front-right CCW, 2 rear-left CCW, 3 front-left CW,
    /// 4 rear-right CW, at (±`arm_x`, ±`arm_y`) [m]; `km` is the CCW rotors' `KM`.
    pub fn quad_x(arm_x: f32, arm_y: f32, ct: f32, km: f32) -> Result<Self, GeometryError> {
        Self::from_rotors(&[
            RotorGeometry::new(Vec3::new(arm_x, arm_y, 0.0), ct, km),
            RotorGeometry::new(Vec3::new(-arm_x, -arm_y, 0.0), ct, km),
            RotorGeometry::new(Vec3::new(arm_x, -arm_y, 0.0), ct, -km),
            RotorGeometry::new(Vec3::new(-arm_x, arm_y, 0.0), ct, -km),
        ])
    }

    /// The seed paper's "+" quad (Eq. 2), rotor 1 forward, arm length `arm` [m].
    ///
    /// The paper's body frame is x forward, y left, z up, so its `L = k_f l (ω2² − ω4²)` puts
    /// rotor 2 on the left and 4 on the right, `M = k_f l (ω3² − ω1²)` (nose-down positive
    /// about y-left) puts 3 at the rear, and `N = k_m(−ω1² + ω2² − ω3² + ω4²)` about z-up
    /// makes 2 and 4 turn CW and 1 and 3 CCW. In FRD: index 0 front `(l, 0)` `KM = +km`,
    /// 1 left `(0, −l)` `−km`, 2 rear `(−l, 0)` `+km`, 3 right `(0, l)` `−km`. Then E's roll
    /// row is the paper's L, its pitch row −M and its yaw row −N (FRD z is down), with
    /// `CT = k_f` and `KM = k_m/k_f`.
    pub fn quad_plus(arm: f32, ct: f32, km: f32) -> Result<Self, GeometryError> {
        Self::from_rotors(&[
            RotorGeometry::new(Vec3::new(arm, 0.0, 0.0), ct, km),
            RotorGeometry::new(Vec3::new(0.0, -arm, 0.0), ct, -km),
            RotorGeometry::new(Vec3::new(-arm, 0.0, 0.0), ct, km),
            RotorGeometry::new(Vec3::new(0.0, arm, 0.0), ct, -km),
        ])
    }

    /// Hexa X in PX4 numbering (airframe 6001, legacy `hexa_x`): motors at bearings 90°,
    /// 270°, 330°, 150°, 30°, 210° (clockwise from the nose) and radius `arm` [m], turning
    /// CW, CCW, CW, CCW, CCW, CW; `km` is the CCW rotors' `KM`.
    pub fn hexa_x(arm: f32, ct: f32, km: f32) -> Result<Self, GeometryError> {
        const BEARINGS_DEG: [f32; 6] = [90.0, 270.0, 330.0, 150.0, 30.0, 210.0];
        const CCW: [bool; 6] = [false, true, false, true, true, false];
        let mut rotors = [RotorGeometry::default(); 6];
        for (i, rotor) in rotors.iter_mut().enumerate() {
            let (sin, cos) = BEARINGS_DEG[i].to_radians().sin_cos();
            let km_i = if CCW[i] { km } else { -km };
            *rotor = RotorGeometry::new(Vec3::new(arm * cos, arm * sin, 0.0), ct, km_i);
        }
        Self::from_rotors(&rotors)
    }

    /// The `CA_ROTOR*` parameters of PX4's gz x500 airframe `4001_gz_x500`
    /// (px4-reference.md §8.1): PX/PY (0.13, 0.22), (−0.13, −0.20), (0.13, −0.22),
    /// (−0.13, 0.20), `CT` 6.5, `KM` ±0.05 in quad-X numbering.
    pub fn px4_x500() -> Result<Self, GeometryError> {
        let (ct, km) = (DEFAULT_THRUST_COEF, DEFAULT_MOMENT_RATIO);
        Self::from_rotors(&[
            RotorGeometry::new(Vec3::new(0.13, 0.22, 0.0), ct, km),
            RotorGeometry::new(Vec3::new(-0.13, -0.20, 0.0), ct, km),
            RotorGeometry::new(Vec3::new(0.13, -0.22, 0.0), ct, -km),
            RotorGeometry::new(Vec3::new(-0.13, 0.20, 0.0), ct, -km),
        ])
    }

    /// The rotors, in actuator order.
    pub fn rotors(&self) -> &[RotorGeometry] {
        &self.rotors[..self.count]
    }

    /// The 6×16 effectiveness matrix (PX4 `computeEffectivenessMatrix`); columns beyond the
    /// rotor count are zero.
    pub fn effectiveness(&self) -> Effectiveness {
        let mut e = Effectiveness::zeros();
        for (i, rotor) in self.rotors().iter().enumerate() {
            let axis_norm = rotor.axis.norm();
            if axis_norm <= FLT_EPSILON {
                continue; // bad axis definition: PX4 ignores the rotor
            }
            let axis = rotor.axis / axis_norm;
            let ct = rotor.thrust_coef;
            if ct.abs() < FLT_EPSILON {
                continue;
            }
            let thrust = axis * ct;
            let moment = rotor.position.cross(&axis) * ct - axis * (ct * rotor.moment_ratio);
            for j in 0..3 {
                e[(j, i)] = moment[j];
                e[(j + 3, i)] = thrust[j];
            }
        }
        e
    }
}

/// Axis of a rotor tilted by `tilt_angle` [rad] towards `tilt_direction` [rad, 0 = forward,
/// π/2 = right] (PX4 `tiltedAxis`: `Dcm(Euler(0, −tilt, direction))·(0, 0, −1)`).
pub fn tilted_axis(tilt_angle: f32, tilt_direction: f32) -> Vec3 {
    dcm_from_quat(&quat_from_euler321(0.0, -tilt_angle, tilt_direction)) * Vec3::new(0.0, 0.0, -1.0)
}

#[cfg(test)]
mod tests;
