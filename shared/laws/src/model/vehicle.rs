//! Vehicle models of the simulators PX4 flies in SITL (px4-reference.md §8): the gz x500
//! (default), the Gazebo-classic iris and PX4's SIH quad X, plus the rotor and motor
//! descriptions the plant integrates (seed paper Eq. 1–2: thrust k_f ω², reaction moment k_m ω²).

use crate::math::Vec3d;
use serde::{Deserialize, Serialize};

/// Largest number of rotors a model may have (PX4 `NUM_ACTUATORS`, shared with allocation).
pub use crate::control::allocation::MAX_ROTORS;

/// One rotor of the simulated vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RotorModel {
    /// Rotor hub position relative to the centre of gravity, body FRD [m].
    pub position: Vec3d,
    /// Unit thrust direction in body FRD; (0, 0, −1) for a rotor pushing up.
    pub axis: Vec3d,
    /// +1 for a rotor turning counter-clockwise seen from above (its reaction torque yaws the
    /// body clockwise, i.e. positive FRD yaw, PX4 `CA_ROTORi_KM > 0`), −1 for clockwise.
    pub turning: f64,
}

impl RotorModel {
    /// An upward-pushing rotor at `(x, y, z)` FRD [m] with the given turning direction.
    pub const fn up(x: f64, y: f64, z: f64, turning: f64) -> Self {
        Self {
            position: Vec3d::new(x, y, z),
            axis: Vec3d::new(0.0, 0.0, -1.0),
            turning,
        }
    }
}

/// How a normalised motor command becomes thrust and reaction torque.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MotorModel {
    /// gz-sim `MulticopterMotorModel` / classic motor plugin: the armed command u ∈ [0, 1]
    /// asks for rotor speed ω_cmd = ω_idle + u·ω_range [rad/s], reached through a first-order lag
    /// (τ_up rising, τ_down falling); thrust k_f ω², reaction torque k_m·thrust about the axis.
    RotorSpeed(RotorSpeedMotor),
    /// PX4 SIH: thrust T_max·u_f and reaction torque Q_max·u_f, u_f a first-order lag of u.
    DirectThrust(DirectThrustMotor),
}

/// Parameters of [`MotorModel::RotorSpeed`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RotorSpeedMotor {
    /// Thrust coefficient k_f [N/(rad/s)²] (gz `motorConstant`).
    pub k_f: f64,
    /// Reaction-moment to thrust ratio k_m [m] (gz `momentConstant`).
    pub k_m: f64,
    /// Commanded rotor speed at u = 0 while armed [rad/s] (x500: SIM_GZ_EC_MIN 150).
    pub omega_idle: f64,
    /// Commanded speed span from u = 0 to u = 1 [rad/s] (x500: 1000 − 150).
    pub omega_range: f64,
    /// Rotor speed limit [rad/s] (gz `maxRotVelocity`).
    pub omega_max: f64,
    /// Spin-up time constant [s] (gz `timeConstantUp`).
    pub tau_up: f64,
    /// Spin-down time constant [s] (gz `timeConstantDown`).
    pub tau_down: f64,
    /// Rotor drag coefficient c_d [N/(rad/s · m/s)]: force −|ω| c_d v⊥ (gz `rotorDragCoefficient`).
    pub rotor_drag: f64,
    /// Rolling moment coefficient c_r [N·m/(rad/s · m/s)]: moment −|ω| c_r v⊥.
    pub rolling_moment: f64,
    /// Axial inflow speed at which thrust vanishes [m/s] (classic plugin: 25); 0 disables it.
    pub thrust_falloff_speed: f64,
}

/// Parameters of [`MotorModel::DirectThrust`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DirectThrustMotor {
    /// Thrust at u = 1 [N] (SIH_T_MAX).
    pub thrust_max: f64,
    /// Reaction torque at u = 1 [N·m] (SIH_Q_MAX).
    pub torque_max: f64,
    /// Motor time constant [s] (SIH_T_TAU).
    pub tau: f64,
}

/// Everything the plant needs to know about the airframe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleModel {
    /// Total mass [kg].
    pub mass: f64,
    /// Principal moments of inertia about body x, y, z [kg·m²].
    pub inertia: Vec3d,
    /// Rotors; only the first `rotor_count` are used.
    pub rotors: [RotorModel; MAX_ROTORS],
    /// Number of rotors.
    pub rotor_count: usize,
    /// Motor and propeller model shared by all rotors.
    pub motor: MotorModel,
    /// Linear drag on the body [N/(m/s)] (SIH_KDV).
    pub linear_drag: f64,
    /// Angular damping [N·m/(rad/s)] (SIH_KDW).
    pub angular_drag: f64,
    /// Body-rate magnitude limit per axis [rad/s] (SIH clamps at 6π); infinite for none.
    pub max_body_rate: f64,
}

const NO_ROTOR: RotorModel = RotorModel::up(0.0, 0.0, 0.0, 1.0);

fn rotors4(r: [RotorModel; 4]) -> [RotorModel; MAX_ROTORS] {
    let mut all = [NO_ROTOR; MAX_ROTORS];
    all[..4].copy_from_slice(&r);
    all
}

impl VehicleModel {
    /// The gz x500 (PX4-gazebo-models `x500_base`): 2.0 kg base + 4 × 0.016 kg rotors,
    /// rotors at ±0.174 m, k_f 8.54858e-6, k_m 0.016, ω = 150 + 850 u (px4-reference.md §8.1).
    pub fn x500() -> Self {
        // gz FLU rotor poses converted to FRD (y and z flip); PX4 motor order.
        let h = 0.174;
        Self {
            mass: 2.0 + 4.0 * 0.016_076_923,
            inertia: Vec3d::new(0.021_666_7, 0.021_666_7, 0.04),
            rotors: rotors4([
                RotorModel::up(h, h, -0.06, 1.0),   // rotor_0 front-right, ccw
                RotorModel::up(-h, -h, -0.06, 1.0), // rotor_1 rear-left, ccw
                RotorModel::up(h, -h, -0.06, -1.0), // rotor_2 front-left, cw
                RotorModel::up(-h, h, -0.06, -1.0), // rotor_3 rear-right, cw
            ]),
            rotor_count: 4,
            motor: MotorModel::RotorSpeed(RotorSpeedMotor {
                k_f: 8.548_58e-6,
                k_m: 0.016,
                omega_idle: 150.0,
                omega_range: 850.0,
                omega_max: 1000.0,
                tau_up: 0.0125,
                tau_down: 0.025,
                rotor_drag: 8.064_28e-5,
                rolling_moment: 1e-6,
                thrust_falloff_speed: 0.0,
            }),
            linear_drag: 0.0,
            angular_drag: 0.0,
            max_body_rate: f64::INFINITY,
        }
    }

    /// The Gazebo-classic iris (PX4-SITL_gazebo-classic `iris.sdf.jinja`), px4-reference.md §8.2.
    pub fn iris() -> Self {
        Self {
            mass: 1.5 + 0.015 + 4.0 * 0.005,
            inertia: Vec3d::new(0.029_125, 0.029_125, 0.055_225),
            rotors: rotors4([
                RotorModel::up(0.13, 0.22, -0.023, 1.0),
                RotorModel::up(-0.13, -0.2, -0.023, 1.0),
                RotorModel::up(0.13, -0.22, -0.023, -1.0),
                RotorModel::up(-0.13, 0.2, -0.023, -1.0),
            ]),
            rotor_count: 4,
            motor: MotorModel::RotorSpeed(RotorSpeedMotor {
                k_f: 5.84e-6,
                k_m: 0.06,
                omega_idle: 100.0,
                omega_range: 1000.0,
                omega_max: 1100.0,
                tau_up: 0.0125,
                tau_down: 0.025,
                rotor_drag: 0.000_175,
                rolling_moment: 1e-6,
                thrust_falloff_speed: 25.0,
            }),
            linear_drag: 0.0,
            angular_drag: 0.0,
            max_body_rate: f64::INFINITY,
        }
    }

    /// PX4's SIH quad X (`src/modules/simulation/simulator_sih/`), px4-reference.md §8.3:
    /// 1 kg, 5 N and 0.1 N·m per motor at 0.2 m arms, 50 ms motor lag, linear and angular drag.
    pub fn sih_quadx() -> Self {
        let l = 0.2;
        Self {
            mass: 1.0,
            inertia: Vec3d::new(0.025, 0.025, 0.030),
            rotors: rotors4([
                RotorModel::up(l, l, 0.0, 1.0),
                RotorModel::up(-l, -l, 0.0, 1.0),
                RotorModel::up(l, -l, 0.0, -1.0),
                RotorModel::up(-l, l, 0.0, -1.0),
            ]),
            rotor_count: 4,
            motor: MotorModel::DirectThrust(DirectThrustMotor {
                thrust_max: 5.0,
                torque_max: 0.1,
                tau: 0.05,
            }),
            linear_drag: 1.0,
            angular_drag: 0.025,
            max_body_rate: 6.0 * core::f64::consts::PI,
        }
    }

    /// The rotors in use.
    pub fn active_rotors(&self) -> &[RotorModel] {
        &self.rotors[..self.rotor_count.min(MAX_ROTORS)]
    }

    /// Steady hover command u (all motors equal) at zero velocity, or `None` if the motors
    /// cannot lift the vehicle.
    pub fn hover_command(&self) -> Option<f64> {
        let n = self.rotor_count as f64;
        let per_rotor = self.mass * crate::math::ONE_G_F64 / n;
        let u = match self.motor {
            MotorModel::RotorSpeed(m) => {
                ((per_rotor / m.k_f).sqrt() - m.omega_idle) / m.omega_range
            }
            MotorModel::DirectThrust(m) => per_rotor / m.thrust_max,
        };
        (0.0..=1.0).contains(&u).then_some(u)
    }
}
