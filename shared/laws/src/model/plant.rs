//! 6-DOF rigid-body multicopter with a fixed-step RK4 integrator (the simulator half of the
//! loop). Rotor thrust k_f ω² and reaction moment k_m ω² per seed paper Eq. 1–2, first-order
//! motor lag with separate up/down time constants (gz `MulticopterMotorModel`), rotor and body
//! drag, and a ground plane at NED z = 0 that the vehicle can rest on, lift off from and land
//! on, but never sink below. State in `f64`; NED world, FRD body, quaternion body → NED.

use super::vehicle::{MAX_ROTORS, MotorModel, VehicleModel};
use crate::math::{ONE_G_F64, Quatd, Vec3d};
use serde::{Deserialize, Serialize};

/// Kinematic state of the rigid body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidBodyState {
    /// Position of the centre of gravity, NED [m]; z = 0 is the ground.
    pub position: Vec3d,
    /// Velocity, NED [m/s].
    pub velocity: Vec3d,
    /// Attitude, body FRD → NED, unit quaternion.
    pub attitude: Quatd,
    /// Body rates, FRD [rad/s].
    pub angular_velocity: Vec3d,
}

impl RigidBodyState {
    /// At rest on the ground at the origin, facing `yaw` [rad].
    pub fn on_ground(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self {
            position: Vec3d::zeros(),
            velocity: Vec3d::zeros(),
            attitude: Quatd::new(c, 0.0, 0.0, s),
            angular_velocity: Vec3d::zeros(),
        }
    }
}

/// The motor command the plant receives from the actuator outputs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorInput {
    /// ESCs armed; disarmed motors stop.
    pub armed: bool,
    /// Normalised command per motor ∈ [0, 1] (NaN or out-of-range values are clamped, NaN → 0).
    pub command: [f64; MAX_ROTORS],
}

impl MotorInput {
    /// All motors stopped.
    pub const STOPPED: Self = Self {
        armed: false,
        command: [0.0; MAX_ROTORS],
    };
}

/// Ground-truth quantities at one instant, including those an IMU measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantTruth {
    /// Rigid-body state.
    pub state: RigidBodyState,
    /// Specific force (acceleration minus gravity) in body FRD [m/s²] — what an ideal
    /// accelerometer reads.
    pub specific_force_body: Vec3d,
    /// Acceleration, NED [m/s²].
    pub acceleration: Vec3d,
    /// Resting on the ground.
    pub on_ground: bool,
    /// Rotor speeds [rad/s] (RotorSpeed motors) or lagged commands (DirectThrust motors).
    pub motor_state: [f64; MAX_ROTORS],
}

/// The simulated vehicle.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plant {
    model: VehicleModel,
    state: RigidBodyState,
    motor_state: [f64; MAX_ROTORS],
    on_ground: bool,
}

#[derive(Clone, Copy)]
struct Derivative {
    velocity: Vec3d,
    acceleration: Vec3d,
    attitude_rate: Quatd,
    angular_acceleration: Vec3d,
}

impl Plant {
    /// A plant in `initial` state with motors stopped.
    pub fn new(model: VehicleModel, initial: RigidBodyState) -> Self {
        let on_ground = initial.position.z >= 0.0;
        Self {
            model,
            state: initial,
            motor_state: [0.0; MAX_ROTORS],
            on_ground,
        }
    }

    /// The airframe being simulated.
    pub fn model(&self) -> &VehicleModel {
        &self.model
    }

    /// Current rigid-body state.
    pub fn state(&self) -> &RigidBodyState {
        &self.state
    }

    /// Ground truth now, including the specific force the accelerometer would read.
    pub fn truth(&self) -> PlantTruth {
        let d = self.derivative(&self.state);
        let mut acceleration = d.acceleration;
        if self.on_ground && acceleration.z >= 0.0 {
            // Resting: the ground's normal force and friction cancel the net force.
            acceleration = Vec3d::zeros();
        }
        let specific_force_world = acceleration - Vec3d::new(0.0, 0.0, ONE_G_F64);
        let specific_force_body = rotate_inverse(&self.state.attitude, &specific_force_world);
        PlantTruth {
            state: self.state,
            specific_force_body,
            acceleration,
            on_ground: self.on_ground,
            motor_state: self.motor_state,
        }
    }

    /// Advances the plant by `dt` [s]: motor lag first (exact discretisation, as gz does), then
    /// one RK4 step of the rigid body with the new rotor states held, then ground contact.
    pub fn step(&mut self, input: &MotorInput, dt: f64) {
        self.update_motors(input, dt);
        let s0 = self.state;
        let k1 = self.derivative(&s0);
        let k2 = self.derivative(&advance(&s0, &k1, 0.5 * dt));
        let k3 = self.derivative(&advance(&s0, &k2, 0.5 * dt));
        let k4 = self.derivative(&advance(&s0, &k3, dt));
        let w = |a: Vec3d, b: Vec3d, c: Vec3d, d: Vec3d| (a + 2.0 * b + 2.0 * c + d) * (dt / 6.0);
        let mut next = RigidBodyState {
            position: s0.position + w(k1.velocity, k2.velocity, k3.velocity, k4.velocity),
            velocity: s0.velocity
                + w(
                    k1.acceleration,
                    k2.acceleration,
                    k3.acceleration,
                    k4.acceleration,
                ),
            attitude: s0.attitude
                + (k1.attitude_rate
                    + k2.attitude_rate * 2.0
                    + k3.attitude_rate * 2.0
                    + k4.attitude_rate)
                    * (dt / 6.0),
            angular_velocity: s0.angular_velocity
                + w(
                    k1.angular_acceleration,
                    k2.angular_acceleration,
                    k3.angular_acceleration,
                    k4.angular_acceleration,
                ),
        };
        let n = next.attitude.norm();
        next.attitude /= n;
        let lim = self.model.max_body_rate;
        next.angular_velocity = next.angular_velocity.map(|c| c.clamp(-lim, lim));
        self.state = next;
        self.resolve_ground_contact();
    }

    /// Sets every motor to the steady state it would settle at under `input` (for starting a
    /// simulation in flight).
    pub fn set_motor_steady_state(&mut self, input: &MotorInput) {
        // A lag with an infinite step settles exactly on its target.
        self.update_motors(input, f64::INFINITY);
    }

    fn update_motors(&mut self, input: &MotorInput, dt: f64) {
        for i in 0..self.model.rotor_count.min(MAX_ROTORS) {
            let u = input.command[i];
            let u = if u.is_finite() {
                u.clamp(0.0, 1.0)
            } else {
                0.0
            };
            let x = &mut self.motor_state[i];
            match self.model.motor {
                MotorModel::RotorSpeed(m) => {
                    let target = if input.armed {
                        (m.omega_idle + u * m.omega_range).min(m.omega_max)
                    } else {
                        0.0
                    };
                    let tau = if target > *x { m.tau_up } else { m.tau_down };
                    let a = (-dt / tau).exp();
                    *x = a * *x + (1.0 - a) * target;
                }
                MotorModel::DirectThrust(m) => {
                    let target = if input.armed { u } else { 0.0 };
                    let a = (-dt / m.tau).exp();
                    *x = a * *x + (1.0 - a) * target;
                }
            }
        }
    }

    /// Force and moment in body FRD at state `s` with the current motor states.
    fn body_wrench(&self, s: &RigidBodyState) -> (Vec3d, Vec3d) {
        let mut force = Vec3d::zeros();
        let mut moment = Vec3d::zeros();
        let v_body = rotate_inverse(&s.attitude, &s.velocity);
        for (i, rotor) in self.model.active_rotors().iter().enumerate() {
            let x = self.motor_state[i];
            let (thrust, torque_ratio, omega) = match self.model.motor {
                MotorModel::RotorSpeed(m) => {
                    let mut t = m.k_f * x * x.abs();
                    if m.thrust_falloff_speed > 0.0 {
                        let v_axial = v_body.dot(&rotor.axis);
                        t *= (1.0 - v_axial / m.thrust_falloff_speed).clamp(0.0, 1.0);
                    }
                    (t, m.k_m, x)
                }
                MotorModel::DirectThrust(m) => (m.thrust_max * x, m.torque_max / m.thrust_max, 0.0),
            };
            let f = rotor.axis * thrust;
            force += f;
            // Reaction torque opposes the rotor's spin: −turning · k_m · thrust along the axis.
            moment +=
                rotor.position.cross(&f) - rotor.axis * (rotor.turning * torque_ratio * thrust);
            if let MotorModel::RotorSpeed(m) = self.model.motor {
                let v_perp = v_body - rotor.axis * v_body.dot(&rotor.axis);
                force -= v_perp * (omega.abs() * m.rotor_drag);
                moment -= v_perp * (omega.abs() * m.rolling_moment);
            }
        }
        moment -= s.angular_velocity * self.model.angular_drag;
        (force, moment)
    }

    fn derivative(&self, s: &RigidBodyState) -> Derivative {
        let (force_body, moment) = self.body_wrench(s);
        let force_world = rotate(&s.attitude, &force_body) - s.velocity * self.model.linear_drag;
        let acceleration = Vec3d::new(0.0, 0.0, ONE_G_F64) + force_world / self.model.mass;
        let w = s.angular_velocity;
        let inertia = self.model.inertia;
        let iw = inertia.component_mul(&w);
        let angular_acceleration = (moment - w.cross(&iw)).component_div(&inertia);
        let omega_q = Quatd::new(0.0, w.x, w.y, w.z);
        Derivative {
            velocity: s.velocity,
            acceleration,
            attitude_rate: (s.attitude * omega_q) * 0.5,
            angular_acceleration,
        }
    }

    /// Keeps the vehicle on or above the ground plane. Below it (or on it and pushed into it),
    /// the vehicle rests: no velocity, no rotation, level with its heading kept.
    fn resolve_ground_contact(&mut self) {
        if self.state.position.z < 0.0 {
            self.on_ground = false;
            return;
        }
        self.on_ground = true;
        self.state.position.z = 0.0;
        self.state.velocity = Vec3d::zeros();
        self.state.angular_velocity = Vec3d::zeros();
        let q = self.state.attitude;
        let yaw = (2.0 * (q.w * q.k + q.i * q.j)).atan2(1.0 - 2.0 * (q.j * q.j + q.k * q.k));
        let (s, c) = (0.5 * yaw).sin_cos();
        self.state.attitude = Quatd::new(c, 0.0, 0.0, s);
    }
}

fn advance(s: &RigidBodyState, d: &Derivative, h: f64) -> RigidBodyState {
    RigidBodyState {
        position: s.position + d.velocity * h,
        velocity: s.velocity + d.acceleration * h,
        attitude: s.attitude + d.attitude_rate * h,
        angular_velocity: s.angular_velocity + d.angular_acceleration * h,
    }
}

/// Rotates a body vector into NED with a (not necessarily unit) quaternion, normalising it.
pub fn rotate(q: &Quatd, v: &Vec3d) -> Vec3d {
    let q = q / q.norm();
    let p = q * Quatd::new(0.0, v.x, v.y, v.z) * q.conjugate();
    p.imag()
}

/// Rotates an NED vector into body FRD.
pub fn rotate_inverse(q: &Quatd, v: &Vec3d) -> Vec3d {
    let q = q / q.norm();
    let p = q.conjugate() * Quatd::new(0.0, v.x, v.y, v.z) * q;
    p.imag()
}

#[cfg(test)]
mod tests;
