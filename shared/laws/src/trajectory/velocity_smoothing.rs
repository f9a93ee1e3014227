//! Jerk-limited velocity smoothing on one axis, and the time synchronisation of several axes
//! (PX4 `src/lib/motion_planning/VelocitySmoothing.{hpp,cpp}`, px4-reference.md §2.5).
//!
//! From the current state (acceleration a₀, velocity v₀, position x₀) towards a velocity
//! setpoint, the profile has three phases: jerk ±j for T1, constant acceleration for T2,
//! jerk ∓j for T3, after which the acceleration is zero and the velocity is the setpoint.
//! The acceleration never exceeds `max_accel`. Synchronised axes share one total time
//! T1 + T2 + T3 (the slowest axis's), so a 3D velocity change keeps its direction.

use serde::{Deserialize, Serialize};

/// The state of one axis.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AxisState {
    /// Jerk [m/s³] of the phase the last update ended in.
    pub j: f32,
    /// Acceleration [m/s²].
    pub a: f32,
    /// Velocity [m/s].
    pub v: f32,
    /// Position [m].
    pub x: f32,
}

/// One axis of PX4's `VelocitySmoothing`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VelocitySmoothing {
    max_jerk: f32,
    max_accel: f32,
    max_vel: f32,
    vel_sp: f32,
    state: AxisState,
    state_init: AxisState,
    direction: i8,
    local_time: f32,
    t1: f32,
    t2: f32,
    t3: f32,
}

fn sign(v: f32) -> i8 {
    if v > f32::EPSILON {
        1
    } else if v < -f32::EPSILON {
        -1
    } else {
        0
    }
}

/// The state after `t` of constant jerk `direction · j` from `(a0, v0, x0)`.
fn evaluate_poly(j: f32, a0: f32, v0: f32, x0: f32, t: f32, direction: i8) -> AxisState {
    let jt = f32::from(direction) * j;
    let t2 = t * t;
    let t3 = t2 * t;
    AxisState {
        j: jt,
        a: a0 + jt * t,
        v: v0 + a0 * t + 0.5 * jt * t2,
        x: x0 + v0 * t + 0.5 * a0 * t2 + (1.0 / 6.0) * jt * t3,
    }
}

/// T1 shortened so that the acceleration at its end stays within ±`a_max`.
fn saturate_t1_for_accel(a0: f32, j_max: f32, t1: f32, a_max: f32) -> f32 {
    let accel_t1 = a0 + j_max * t1;
    if accel_t1 > a_max {
        (a_max - a0) / j_max
    } else if accel_t1 < -a_max {
        (-a_max - a0) / j_max
    } else {
        t1
    }
}

/// The first phase for the shortest profile reaching `v3` = v_sp − v₀ from `a0`
/// (`computeT1`, minimum total time).
fn t1_minimum_time(a0: f32, v3: f32, j_max: f32, a_max: f32) -> f32 {
    let delta = 2.0 * a0 * a0 + 4.0 * j_max * v3;
    if delta < 0.0 {
        // Solution is not real: no T1 reaches v3 (numerical corner); let T2/T3 handle it.
        return 0.0;
    }
    let sqrt_delta = delta.sqrt();
    let t1_plus = (-a0 + 0.5 * sqrt_delta) / j_max;
    let t1_minus = (-a0 - 0.5 * sqrt_delta) / j_max;
    let t3_plus = a0 / j_max + t1_plus;
    let t3_minus = a0 / j_max + t1_minus;
    let t1 = if t1_plus >= 0.0 && t3_plus >= 0.0 {
        t1_plus
    } else if t1_minus >= 0.0 && t3_minus >= 0.0 {
        t1_minus
    } else {
        0.0
    };
    saturate_t1_for_accel(a0, j_max, t1, a_max).max(0.0)
}

/// The first phase of a profile of total time `t123` (`computeT1` given the total time).
///
/// T1 solves −j·T1² + (j·T − a₀)·T1 + … = 0; its roots give T1 + T3 on either side of T, and
/// the one inside is taken. When the axis's own shortest profile already takes T (an axis with
/// the same velocity change as the slowest), the roots coincide and the discriminant is zero
/// up to rounding: PX4's `computeT1` then returns 0 or the root depending on the last bit (its
/// test `testTimeSynchronizationSameDelta` relies on the root). Here a discriminant that is
/// zero within rounding is zero, and the double root is taken.
fn t1_given_total_time(t123: f32, a0: f32, v3: f32, j_max: f32, a_max: f32) -> f32 {
    let a = -j_max;
    let b = j_max * t123 - a0;
    let delta = t123 * t123 * j_max * j_max + 2.0 * t123 * a0 * j_max - a0 * a0 - 4.0 * j_max * v3;
    let rounding = 1e-5 * (t123 * t123 * j_max * j_max + a0 * a0 + (4.0 * j_max * v3).abs());
    if delta < -rounding {
        // No real solution: this total time cannot be met.
        return 0.0;
    }
    let sqrt_delta = delta.max(0.0).sqrt();
    let denominator_inv = 1.0 / (2.0 * a);
    let t1_plus = ((-b + sqrt_delta) * denominator_inv).max(0.0);
    let t1_minus = ((-b - sqrt_delta) * denominator_inv).max(0.0);
    let t3_plus = a0 / j_max + t1_plus;
    let t3_minus = a0 / j_max + t1_minus;
    let t1 = if t1_plus + t3_plus > t123 {
        t1_minus
    } else if t1_minus + t3_minus > t123 {
        t1_plus
    } else {
        // The double root (both sums equal T up to rounding).
        t1_plus
    };
    saturate_t1_for_accel(a0, j_max, t1, a_max)
}

/// The constant-acceleration phase of the shortest profile (`computeT2`).
fn t2_minimum_time(t1: f32, t3: f32, a0: f32, v3: f32, j_max: f32) -> f32 {
    let den = a0 + j_max * t1;
    let t2 = if den.abs() > f32::EPSILON {
        (-0.5 * t1 * t1 * j_max - t1 * t3 * j_max - t1 * a0 + 0.5 * t3 * t3 * j_max - t3 * a0 + v3)
            / den
    } else {
        0.0
    };
    t2.max(0.0)
}

/// The last phase: the jerk that brings the acceleration back to zero (`computeT3`).
fn t3_of(t1: f32, a0: f32, j_max: f32) -> f32 {
    (a0 / j_max + t1).max(0.0)
}

impl VelocitySmoothing {
    /// An axis at rest at the origin with the given limits (PX4's constructor arguments).
    pub fn new(max_jerk: f32, max_accel: f32, max_vel: f32) -> Self {
        Self {
            max_jerk,
            max_accel,
            max_vel,
            vel_sp: 0.0,
            state: AxisState::default(),
            state_init: AxisState::default(),
            direction: 0,
            local_time: 0.0,
            t1: 0.0,
            t2: 0.0,
            t3: 0.0,
        }
    }

    /// Sets the state (a re-initialisation: the profile starts over from it).
    pub fn reset(&mut self, a: f32, v: f32, x: f32) {
        self.state = AxisState { j: 0.0, a, v, x };
        self.state_init = self.state;
        self.local_time = 0.0;
        self.t1 = 0.0;
        self.t2 = 0.0;
        self.t3 = 0.0;
        self.direction = 0;
    }

    /// Moves the profile by `dx` and `dv` (an estimator reset): the same profile, jerk and
    /// acceleration kept, in the estimate's new frame.
    pub fn shift(&mut self, dx: f32, dv: f32) {
        for s in [&mut self.state, &mut self.state_init] {
            s.x += dx;
            s.v += dv;
        }
    }

    /// The current state.
    pub fn state(&self) -> AxisState {
        self.state
    }

    /// Maximum jerk [m/s³].
    pub fn max_jerk(&self) -> f32 {
        self.max_jerk
    }

    /// Maximum acceleration [m/s²].
    pub fn max_accel(&self) -> f32 {
        self.max_accel
    }

    /// Maximum velocity [m/s]: setpoints are clamped to ±this.
    pub fn max_vel(&self) -> f32 {
        self.max_vel
    }

    /// Sets the jerk limit.
    pub fn set_max_jerk(&mut self, j: f32) {
        self.max_jerk = j.max(0.0);
    }

    /// Sets the acceleration limit.
    pub fn set_max_accel(&mut self, a: f32) {
        self.max_accel = a.max(0.0);
    }

    /// Sets the velocity limit.
    pub fn set_max_vel(&mut self, v: f32) {
        self.max_vel = v.max(0.0);
    }

    /// The phase durations T1, T2, T3 [s] of the current profile.
    pub fn durations(&self) -> (f32, f32, f32) {
        (self.t1, self.t2, self.t3)
    }

    /// The total time T1 + T2 + T3 [s].
    pub fn total_time(&self) -> f32 {
        self.t1 + self.t2 + self.t3
    }

    /// The velocity setpoint in use.
    pub fn velocity_setpoint(&self) -> f32 {
        self.vel_sp
    }

    /// The velocity the axis would have if the acceleration were brought to zero at once at
    /// maximum jerk (`computeVelAtZeroAcc`).
    fn vel_at_zero_acc(&self) -> f32 {
        let a = self.state.a;
        if a.abs() > f32::EPSILON && self.max_jerk > f32::EPSILON {
            let j_zero_acc = -f32::from(sign(a)) * self.max_jerk;
            let t_zero_acc = -a / j_zero_acc;
            self.state.v + a * t_zero_acc + 0.5 * j_zero_acc * t_zero_acc * t_zero_acc
        } else {
            self.state.v
        }
    }

    fn compute_direction(&self) -> i8 {
        // Towards the setpoint from where the velocity settles if the acceleration stops now.
        match sign(self.vel_sp - self.vel_at_zero_acc()) {
            0 => sign(self.state.a),
            d => d,
        }
    }

    /// Plans a new profile from the current state to `vel_setpoint` (clamped to the velocity
    /// limit) in the shortest time (`updateDurations`).
    pub fn update_durations(&mut self, vel_setpoint: f32) {
        self.vel_sp = vel_setpoint.clamp(-self.max_vel, self.max_vel);
        self.local_time = 0.0;
        self.state_init = self.state;
        self.direction = self.compute_direction();
        if self.direction != 0 && self.max_jerk > f32::EPSILON {
            let j = f32::from(self.direction) * self.max_jerk;
            let delta_v = self.vel_sp - self.state.v;
            self.t1 = t1_minimum_time(self.state.a, delta_v, j, self.max_accel);
            self.t3 = t3_of(self.t1, self.state.a, j);
            self.t2 = t2_minimum_time(self.t1, self.t3, self.state.a, delta_v, j);
        } else {
            self.t1 = 0.0;
            self.t2 = 0.0;
            self.t3 = 0.0;
        }
    }

    /// Re-plans the current profile to take `t123` in all (`updateDurationsGivenTotalTime`):
    /// a slower axis stretched to the slowest one's time.
    pub fn update_durations_given_total_time(&mut self, t123: f32) {
        if self.direction == 0 || self.max_jerk <= f32::EPSILON {
            // No velocity change: the whole time at constant (zero) acceleration, as PX4's
            // arithmetic gives it with a zero jerk.
            self.t1 = 0.0;
            self.t3 = 0.0;
            self.t2 = t123.max(0.0);
            return;
        }
        let j = f32::from(self.direction) * self.max_jerk;
        let delta_v = self.vel_sp - self.state.v;
        self.t1 = t1_given_total_time(t123, self.state.a, delta_v, j, self.max_accel);
        self.t3 = t3_of(self.t1, self.state.a, j);
        self.t2 = (t123 - self.t1 - self.t3).max(0.0);
    }

    /// Advances the profile by `dt · time_stretch` seconds (`updateTraj`; PX4 stretches time
    /// below 1 when the vehicle lags the trajectory).
    pub fn update_traj(&mut self, dt: f32, time_stretch: f32) {
        self.local_time += dt * time_stretch;
        let t = self.local_time;
        let t1 = t.min(self.t1);
        let t2 = (t - self.t1).clamp(0.0, self.t2);
        let t3 = (t - self.t1 - self.t2).clamp(0.0, self.t3);
        let t4 = (t - self.t1 - self.t2 - self.t3).max(0.0);
        let j = self.max_jerk;
        let d = self.direction;
        let s = self.state_init;
        let mut state = s;
        if t1 > 0.0 {
            state = evaluate_poly(j, s.a, s.v, s.x, t1, d);
        }
        if t2 > 0.0 {
            state = evaluate_poly(0.0, state.a, state.v, state.x, t2, 0);
        }
        if t3 > 0.0 {
            state = evaluate_poly(j, state.a, state.v, state.x, t3, -d);
        }
        if t4 > 0.0 {
            state = evaluate_poly(0.0, 0.0, state.v, state.x, t4, 0);
        }
        self.state = state;
    }
}

/// Gives every axis the total time of the slowest (`timeSynchronization`): call after
/// [`VelocitySmoothing::update_durations`] on each. The slowest keeps its profile; every other
/// axis is re-planned to take as long.
pub fn time_synchronization(axes: &mut [VelocitySmoothing]) {
    let mut desired = 0.0;
    let mut longest = 0;
    for (i, a) in axes.iter().enumerate() {
        if a.total_time() > desired {
            desired = a.total_time();
            longest = i;
        }
    }
    if desired > f32::EPSILON {
        for (i, axis) in axes.iter_mut().enumerate() {
            if i != longest {
                axis.update_durations_given_total_time(desired);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
    )]
    use super::*;

    /// PX4's `VelocitySmoothing` defaults (jerk 22, acceleration 8, velocity 6).
    fn px4_default() -> VelocitySmoothing {
        VelocitySmoothing::new(22.0, 8.0, 6.0)
    }

    fn axes(j: f32, a: f32, v: f32) -> [VelocitySmoothing; 3] {
        [VelocitySmoothing::new(j, a, v); 3]
    }

    /// One cycle as PX4's test fixture and FlightTaskAuto run it: advance, check the limits,
    /// re-plan every axis, synchronise the first `sync` ones.
    fn update_trajectories(ax: &mut [VelocitySmoothing; 3], dt: f32, sp: [f32; 3], sync: usize) {
        for a in ax.iter_mut() {
            a.update_traj(dt, 1.0);
            let s = a.state();
            assert!(s.j.abs() <= a.max_jerk(), "{s:?}");
            assert!(s.a.abs() <= a.max_accel() + 1e-5, "{s:?}");
            assert!(s.v.abs() <= a.max_vel() + 1e-5, "{s:?}");
        }
        for (a, v) in ax.iter_mut().zip(sp) {
            a.update_durations(v);
        }
        time_synchronization(&mut ax[..sync]);
    }

    // PX4 VelocitySmoothingTest.cpp, testTimeSynchronization.
    #[test]
    fn time_synchronization_gives_x_and_y_the_same_total_time() {
        let mut ax = axes(55.2, 6.0, 6.0);
        for (a, (a0, v0)) in ax
            .iter_mut()
            .zip([(0.22, 2.47), (0.0, -5.59e-6), (0.22, 2.47)])
        {
            a.reset(a0, v0, 0.0);
        }
        update_trajectories(&mut ax, 0.0, [-3.0, 1.0, 0.0], 2);
        assert!((ax[0].total_time() - ax[1].total_time()).abs() <= 1e-4);
    }

    // testTimeSynchronizationSameDelta: the same velocity change gives the same phases, and an
    // axis with nothing to do spends the synchronised time in its constant phase.
    #[test]
    fn the_same_delta_gives_the_same_phases_and_a_still_axis_waits_in_t2() {
        let mut ax = [px4_default(); 3];
        for (a, v0) in ax.iter_mut().zip([0.5, -0.2, 0.0]) {
            a.reset(0.0, v0, 0.0);
        }
        for (a, v) in ax.iter_mut().zip([0.8, 0.1, 0.0]) {
            a.update_durations(v);
        }
        time_synchronization(&mut ax);
        let ulps = |a: f32, b: f32| (a.to_bits() as i64 - b.to_bits() as i64).abs() <= 4;
        assert!(ulps(ax[0].total_time(), ax[1].total_time()));
        let (d0, d1, d2) = (ax[0].durations(), ax[1].durations(), ax[2].durations());
        assert!(
            ulps(d0.0, d1.0) && ulps(d0.1, d1.1) && ulps(d0.2, d1.2),
            "{d0:?} {d1:?}"
        );
        assert!(ulps(ax[2].total_time(), ax[0].total_time()));
        assert_eq!((d2.0, d2.2), (0.0, 0.0));
        assert!(ulps(d2.1, ax[0].total_time()));
    }

    // testConstantSetpoint: re-planned every cycle, each axis reaches its setpoint with zero
    // acceleration within the first plan's total time, and no limit is exceeded on the way.
    #[test]
    fn a_constant_setpoint_is_reached_within_the_planned_time() {
        let mut ax = axes(55.2, 6.0, 6.0);
        let sp = [-3.0, 0.0, -1.0];
        let dt = 0.01;
        update_trajectories(&mut ax, 0.0, sp, 2);
        let steps = (ax[0].total_time() / dt).ceil() as usize;
        for _ in 0..steps {
            update_trajectories(&mut ax, dt, sp, 2);
        }
        for (a, v) in ax.iter().zip(sp) {
            let s = a.state();
            assert!((s.v - v).abs() <= 0.01, "{s:?} vs {v}");
            assert!(s.a.abs() <= 1e-4, "{s:?}");
        }
    }

    // testZeroSetpoint: at rest with a zero setpoint, everything stays exactly zero.
    #[test]
    fn at_rest_with_a_zero_setpoint_nothing_moves() {
        let mut ax = [px4_default(); 3];
        for _ in 0..60 {
            update_trajectories(&mut ax, 0.01, [0.0; 3], 2);
        }
        for a in &ax {
            assert_eq!(a.state(), AxisState::default());
        }
    }

    #[test]
    fn a_moving_axis_re_planned_every_cycle_stops_on_a_zero_setpoint() {
        let mut ax = axes(4.0, 3.0, 12.0);
        ax[0].reset(1.0, 2.0, 0.0);
        ax[1].reset(-1.0, 1.0, 5.0);
        ax[2].reset(0.0, -2.0, 0.0);
        for _ in 0..400 {
            update_trajectories(&mut ax, 0.01, [0.0; 3], 2);
        }
        for a in &ax {
            let s = a.state();
            assert!(s.v.abs() < 1e-3 && s.a.abs() < 1e-3, "{s:?}");
        }
    }

    #[test]
    fn the_phases_have_the_textbook_durations() {
        // From rest to 6 m/s at a = 3, j = 4: T1 = T3 = a/j = 0.75 s, T2 = Δv/a − a/j = 1.25 s.
        let mut a = VelocitySmoothing::new(4.0, 3.0, 12.0);
        a.update_durations(6.0);
        let (t1, t2, t3) = a.durations();
        assert!(
            (t1 - 0.75).abs() < 1e-5 && (t3 - 0.75).abs() < 1e-5,
            "{t1} {t3}"
        );
        assert!((t2 - 1.25).abs() < 1e-5, "{t2}");
        // A small step never reaches the acceleration limit: T2 = 0, T1 = T3 = sqrt(Δv/j).
        a.update_durations(1.0);
        let (t1, t2, t3) = a.durations();
        assert!(t2 == 0.0 && (t1 - 0.5).abs() < 1e-5 && (t3 - 0.5).abs() < 1e-5);
        // The symmetric profile covers its mean velocity times its duration.
        a.update_traj(1.0, 1.0);
        assert!((a.state().x - 0.5).abs() < 1e-5, "{:?}", a.state());
        assert!((a.state().v - 1.0).abs() < 1e-5, "{:?}", a.state());
    }

    #[test]
    fn the_setpoint_is_clamped_to_the_velocity_limit_and_time_stretch_slows_the_profile() {
        let mut a = VelocitySmoothing::new(4.0, 3.0, 2.0);
        a.update_durations(5.0);
        assert_eq!(a.velocity_setpoint(), 2.0);
        let mut b = a;
        a.update_traj(0.4, 1.0);
        b.update_traj(0.8, 0.5);
        assert_eq!(a.state(), b.state());
    }

    #[test]
    fn an_axis_at_its_setpoint_has_no_profile() {
        let mut a = VelocitySmoothing::new(4.0, 3.0, 12.0);
        a.reset(0.0, 1.5, 0.0);
        a.update_durations(1.5);
        assert_eq!(a.total_time(), 0.0);
        a.update_traj(0.1, 1.0);
        assert!((a.state().x - 0.15).abs() < 1e-6);
        assert_eq!(a.state().v, 1.5);
    }
}
