//! Position and velocity from GPS and barometer with accelerometer propagation: a linear
//! Kalman filter, decoupled per NED axis — north and east with state [p, v], down with
//! [p, v, b] where b is the vertical accelerometer bias. Every measurement passes an
//! innovation gate (innovation² > gate² · S rejects it) and non-finite measurements are
//! rejected before they reach the state; both are counted. In the spirit of EKF2's gating
//! (EKF2_*_GATE), not its full 24-state filter.

use serde::{Deserialize, Serialize};

/// Tuning of the position filter (EKF2 parameter names and defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionFilterParams {
    /// Accelerometer noise [m/s²] (EKF2_ACC_NOISE), used as the density of a white
    /// acceleration process [m/s²/√Hz].
    pub accel_noise: f32,
    /// Accelerometer bias random walk [m/s³] (EKF2_ACC_B_NOISE).
    pub accel_bias_noise: f32,
    /// GPS position noise floor [m] (EKF2_GPS_P_NOISE).
    pub gps_pos_noise: f32,
    /// GPS velocity noise floor [m/s] (EKF2_GPS_V_NOISE).
    pub gps_vel_noise: f32,
    /// Barometer height noise [m] (EKF2_BARO_NOISE).
    pub baro_noise: f32,
    /// GPS position innovation gate [σ] (EKF2_GPS_P_GATE).
    pub gps_pos_gate: f32,
    /// GPS velocity innovation gate [σ] (EKF2_GPS_V_GATE).
    pub gps_vel_gate: f32,
    /// Barometer innovation gate [σ] (EKF2_BARO_GATE).
    pub baro_gate: f32,
}

impl Default for PositionFilterParams {
    fn default() -> Self {
        Self {
            accel_noise: 0.35,
            accel_bias_noise: 0.003,
            gps_pos_noise: 0.5,
            gps_vel_noise: 0.3,
            baro_noise: 3.5,
            gps_pos_gate: 5.0,
            gps_vel_gate: 5.0,
            baro_gate: 5.0,
        }
    }
}

/// Outcome of one measurement update.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fusion {
    /// Fused into the state.
    Accepted,
    /// Innovation outside the gate.
    RejectedOutlier,
    /// NaN or infinite measurement.
    RejectedNonFinite,
}

/// A measurement update's outcome with its innovation and test ratio innovation² /
/// (gate² · S) (NaN for a non-finite measurement).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Update {
    fusion: Fusion,
    innovation: f64,
    ratio: f64,
}

/// One scalar measurement of state component `index` with variance `r`, gated at `gate` σ
/// (innovation² > gate² · S rejects it), fused into state `x` with covariance `p`.
fn fuse<const N: usize>(
    x: &mut [f64; N],
    p: &mut [[f64; N]; N],
    index: usize,
    z: f64,
    r: f64,
    gate: f64,
) -> Update {
    if !z.is_finite() {
        return Update {
            fusion: Fusion::RejectedNonFinite,
            innovation: f64::NAN,
            ratio: f64::NAN,
        };
    }
    let innov = z - x[index];
    let s = p[index][index] + r;
    let ratio = innov * innov / (gate * gate * s);
    let outcome = |fusion| Update {
        fusion,
        innovation: innov,
        ratio,
    };
    if innov * innov > gate * gate * s {
        return outcome(Fusion::RejectedOutlier);
    }
    let k: [f64; N] = core::array::from_fn(|i| p[i][index] / s);
    for (xi, ki) in x.iter_mut().zip(&k) {
        *xi += ki * innov;
    }
    let row = p[index];
    for (pi, ki) in p.iter_mut().zip(&k) {
        for (pij, rj) in pi.iter_mut().zip(&row) {
            *pij -= ki * rj;
        }
    }
    outcome(Fusion::Accepted)
}

/// Two-state [p, v] axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Axis2 {
    x: [f64; 2],
    p: [[f64; 2]; 2],
}

impl Axis2 {
    fn new(pos: f64, vel: f64, pos_var: f64, vel_var: f64) -> Self {
        Self {
            x: [pos, vel],
            p: [[pos_var, 0.0], [0.0, vel_var]],
        }
    }

    fn predict(&mut self, accel: f64, dt: f64, q_accel: f64) {
        let [p0, v0] = self.x;
        self.x = [p0 + v0 * dt + 0.5 * accel * dt * dt, v0 + accel * dt];
        let p = self.p;
        // F = [[1, dt], [0, 1]]; P = F P Fᵀ + Q with the continuous white-acceleration model
        // Q = q [[dt³/3, dt²/2], [dt²/2, dt]] (q = σa² as a density, so that unmodelled
        // accelerometer errors — tilt error, bias — are covered).
        let a = p[0][0] + dt * (p[1][0] + p[0][1]) + dt * dt * p[1][1];
        let b = p[0][1] + dt * p[1][1];
        let d = p[1][1];
        let (dt2, dt3) = (dt * dt, dt * dt * dt);
        self.p = [
            [a + q_accel * dt3 / 3.0, b + q_accel * dt2 / 2.0],
            [b + q_accel * dt2 / 2.0, d + q_accel * dt],
        ];
    }

    fn update(&mut self, index: usize, z: f64, r: f64, gate: f64) -> Update {
        fuse(&mut self.x, &mut self.p, index, z, r, gate)
    }
}

/// Three-state [p, v, b] vertical axis; the accelerometer input is corrected by −b.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Axis3 {
    x: [f64; 3],
    p: [[f64; 3]; 3],
}

impl Axis3 {
    fn new(pos: f64, vel: f64, pos_var: f64, vel_var: f64, bias_var: f64) -> Self {
        Self {
            x: [pos, vel, 0.0],
            p: [
                [pos_var, 0.0, 0.0],
                [0.0, vel_var, 0.0],
                [0.0, 0.0, bias_var],
            ],
        }
    }

    fn predict(&mut self, accel: f64, dt: f64, q_accel: f64, q_bias: f64) {
        let [p0, v0, b] = self.x;
        let a = accel - b;
        self.x = [p0 + v0 * dt + 0.5 * a * dt * dt, v0 + a * dt, b];
        // F = [[1, dt, −dt²/2], [0, 1, −dt], [0, 0, 1]].
        let f = [[1.0, dt, -0.5 * dt * dt], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]];
        let p = &self.p;
        let fp: [[f64; 3]; 3] = core::array::from_fn(|i| {
            core::array::from_fn(|j| (0..3).map(|k| f[i][k] * p[k][j]).sum())
        });
        let mut next: [[f64; 3]; 3] = core::array::from_fn(|i| {
            core::array::from_fn(|j| (0..3).map(|k| fp[i][k] * f[j][k]).sum())
        });
        let (dt2, dt3) = (dt * dt, dt * dt * dt);
        next[0][0] += q_accel * dt3 / 3.0;
        next[0][1] += q_accel * dt2 / 2.0;
        next[1][0] += q_accel * dt2 / 2.0;
        next[1][1] += q_accel * dt;
        next[2][2] += q_bias * dt;
        self.p = next;
    }

    fn update(&mut self, index: usize, z: f64, r: f64, gate: f64) -> Update {
        fuse(&mut self.x, &mut self.p, index, z, r, gate)
    }
}

/// The position/velocity filter in the local NED frame.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PositionFilter {
    params: PositionFilterParams,
    north: Axis2,
    east: Axis2,
    down: Axis3,
    /// Test ratios of the last GPS horizontal position, GPS velocity, baro and GPS height
    /// updates (the largest axis).
    ratios: [f64; 4],
    /// Innovations of the last GPS position (NED), GPS velocity (NED) and baro updates.
    innovations: [[f64; 3]; 2],
    baro_innovation: f64,
}

/// The outcomes of a 3-axis update; its innovations go to `innovations`.
fn outcomes(updates: [Update; 3], innovations: &mut [f64; 3]) -> [Fusion; 3] {
    *innovations = updates.map(|u| u.innovation);
    updates.map(|u| u.fusion)
}

impl PositionFilter {
    /// A filter initialised at `position`/`velocity` (NED) with the given 1σ uncertainties.
    pub fn new(
        params: PositionFilterParams,
        position: [f64; 3],
        velocity: [f64; 3],
        pos_sigma: f64,
        vel_sigma: f64,
    ) -> Self {
        let pv = pos_sigma * pos_sigma;
        let vv = vel_sigma * vel_sigma;
        Self {
            params,
            north: Axis2::new(position[0], velocity[0], pv, vv),
            east: Axis2::new(position[1], velocity[1], pv, vv),
            down: Axis3::new(position[2], velocity[2], pv, vv, 0.1 * 0.1),
            ratios: [f64::NAN; 4],
            innovations: [[f64::NAN; 3]; 2],
            baro_innovation: f64::NAN,
        }
    }

    /// Propagates with the NED acceleration `accel` [m/s²] over `dt` [s]. Non-finite input
    /// skips the prediction (returns `false`).
    pub fn predict(&mut self, accel: [f64; 3], dt: f64) -> bool {
        if !accel.iter().all(|a| a.is_finite()) || dt.is_nan() || dt <= 0.0 {
            return false;
        }
        let q = f64::from(self.params.accel_noise).powi(2);
        let qb = f64::from(self.params.accel_bias_noise).powi(2);
        self.north.predict(accel[0], dt, q);
        self.east.predict(accel[1], dt, q);
        self.down.predict(accel[2], dt, q, qb);
        true
    }

    /// Fuses a GPS position [m, NED] with accuracy `eph`/`epv` [m]; one outcome per axis.
    pub fn fuse_gps_position(&mut self, pos: [f64; 3], eph: f64, epv: f64) -> [Fusion; 3] {
        let floor = f64::from(self.params.gps_pos_noise);
        let gate = f64::from(self.params.gps_pos_gate);
        let rh = eph.max(floor).powi(2);
        let rv = epv.max(floor).powi(2);
        let updates = [
            self.north.update(0, pos[0], rh, gate),
            self.east.update(0, pos[1], rh, gate),
            self.down.update(0, pos[2], rv, gate),
        ];
        // Horizontal (the larger axis) and height apart, as EKF2 reports them.
        self.ratios[0] = updates[0].ratio.max(updates[1].ratio);
        self.ratios[3] = updates[2].ratio;
        outcomes(updates, &mut self.innovations[0])
    }

    /// Fuses a GPS velocity [m/s, NED] with speed accuracy `s_acc` [m/s].
    pub fn fuse_gps_velocity(&mut self, vel: [f64; 3], s_acc: f64) -> [Fusion; 3] {
        let r = s_acc.max(f64::from(self.params.gps_vel_noise)).powi(2);
        let gate = f64::from(self.params.gps_vel_gate);
        let updates = [
            self.north.update(1, vel[0], r, gate),
            self.east.update(1, vel[1], r, gate),
            self.down.update(1, vel[2], r, gate),
        ];
        self.ratios[1] = updates.iter().map(|u| u.ratio).fold(f64::NAN, f64::max);
        outcomes(updates, &mut self.innovations[1])
    }

    /// Fuses a barometric height as NED down position [m].
    pub fn fuse_baro(&mut self, down: f64) -> Fusion {
        let r = f64::from(self.params.baro_noise).powi(2);
        let u = self
            .down
            .update(0, down, r, f64::from(self.params.baro_gate));
        self.ratios[2] = u.ratio;
        self.baro_innovation = u.innovation;
        u.fusion
    }

    /// Test ratios of the last GPS horizontal position, GPS velocity, baro and GPS height
    /// updates (the largest axis; NaN before the first).
    pub fn test_ratios(&self) -> [f64; 4] {
        self.ratios
    }

    /// Innovations of the last GPS position and velocity updates (NED) and baro update.
    pub fn innovations(&self) -> ([[f64; 3]; 2], f64) {
        (self.innovations, self.baro_innovation)
    }

    /// Covariance of [position; velocity] (NED): the axes are independent.
    pub fn pos_vel_covariance(&self) -> nalgebra::SMatrix<f32, 6, 6> {
        let mut m = nalgebra::SMatrix::<f32, 6, 6>::zeros();
        let blocks = [
            (self.north.p[0][0], self.north.p[0][1], self.north.p[1][1]),
            (self.east.p[0][0], self.east.p[0][1], self.east.p[1][1]),
            (self.down.p[0][0], self.down.p[0][1], self.down.p[1][1]),
        ];
        for (axis, (pp, pv, vv)) in blocks.into_iter().enumerate() {
            m[(axis, axis)] = pp as f32;
            m[(axis, axis + 3)] = pv as f32;
            m[(axis + 3, axis)] = pv as f32;
            m[(axis + 3, axis + 3)] = vv as f32;
        }
        m
    }

    /// Position estimate, NED [m].
    pub fn position(&self) -> [f64; 3] {
        [self.north.x[0], self.east.x[0], self.down.x[0]]
    }

    /// Velocity estimate, NED [m/s].
    pub fn velocity(&self) -> [f64; 3] {
        [self.north.x[1], self.east.x[1], self.down.x[1]]
    }

    /// Vertical accelerometer bias estimate [m/s²].
    pub fn accel_bias_down(&self) -> f64 {
        self.down.x[2]
    }

    /// Position standard deviations, NED [m].
    pub fn position_sigma(&self) -> [f64; 3] {
        [
            self.north.p[0][0].sqrt(),
            self.east.p[0][0].sqrt(),
            self.down.p[0][0].sqrt(),
        ]
    }
}
