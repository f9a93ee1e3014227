//! PX4's legacy mission setpoint generation, the code the seed paper analyses (PX4 v1.6.5
//! `src/modules/mc_pos_control/mc_pos_control_main.cpp`, `control_auto` and
//! `control_position`; px4-reference.md §2.4), and the corner speed and acceleration rule
//! its successor v1.7 added (`get_vel_close`, `control_auto`). Pure functions; the slow-down
//! steps I–III are the position stage's (`stages/position.rs`).
//!
//! v1.6.5 works in a scaled space, scale = MPC_XY_P / cruise per axis, where a position error
//! of 1 asks for the cruise speed: the position setpoint is the point where the unit sphere
//! around the vehicle crosses the previous → current line (the carrot), and it may move at
//! most dt per cycle in that space.

use crate::control::control_math::cross_sphere_line;
use crate::math::Vec3;

/// Below this distance two waypoints are one (v1.6.5 `MIN_DIST`).
const MIN_DIST: f32 = 0.01;
/// v1.7's `SIGMA_NORM`.
const SIGMA_NORM: f32 = 0.001;

/// One cycle of v1.6.5's position setpoint for a position item (`control_auto`).
///
/// - `position`: the vehicle; `previous`: the previous waypoint, if valid; `current`: the
///   target; `next`: the next waypoint, if valid; `old_setpoint`: last cycle's setpoint.
/// - `pos_p`: MPC_XY_P, MPC_XY_P, MPC_Z_P; `cruise`: the cruise speeds per axis (xy: the
///   item's or MPC_XY_CRUISE; z: the vertical speed limit).
///
/// Far from the line, the carrot is one scaled unit towards it; within one unit of the target
/// and with a next waypoint ahead, a feed-forward towards the next leg keeps the speed up
/// through the waypoint. The result moves at most `dt` (scaled) from `old_setpoint`.
#[allow(
    clippy::too_many_arguments,
    reason = "v1.6.5's control_auto reads these eight values from its members; a pure law takes them as arguments"
)]
pub fn carrot_setpoint(
    position: Vec3,
    previous: Option<Vec3>,
    current: Vec3,
    next: Option<Vec3>,
    old_setpoint: Vec3,
    pos_p: Vec3,
    cruise: Vec3,
    dt: f32,
) -> Vec3 {
    let scale = pos_p.component_div(&cruise);
    let curr_s = current.component_mul(&scale);
    let mut sp_s = curr_s;
    if let Some(prev) = previous.filter(|p| (current - p).norm() > MIN_DIST) {
        let pos_s = position.component_mul(&scale);
        let prev_s = prev.component_mul(&scale);
        let prev_curr_s = curr_s - prev_s;
        let curr_pos_s = pos_s - curr_s;
        let curr_pos_s_len = curr_pos_s.norm();
        if curr_pos_s_len < 1.0 {
            // Closer to the waypoint than one unit: look at the next one, to keep the speed
            // up through the waypoint.
            if let Some(next) = next.filter(|n| (n - current).norm() > MIN_DIST) {
                let next_s = next.component_mul(&scale);
                let curr_next_s = next_s - curr_s;
                let prev_curr_s_norm = prev_curr_s.normalize();
                // cos(a)·|curr → next|, a the angle between the two legs.
                let mut cos_a_curr_next = prev_curr_s_norm.dot(&curr_next_s);
                // cos(b), b the angle vehicle – current – previous.
                let cos_b = -curr_pos_s.dot(&prev_curr_s_norm) / curr_pos_s_len;
                if cos_a_curr_next > 0.0 && cos_b > 0.0 {
                    let curr_next_s_len = curr_next_s.norm();
                    if curr_next_s_len > 1.0 {
                        cos_a_curr_next /= curr_next_s_len;
                    }
                    let pos_ff = prev_curr_s_norm
                        * cos_a_curr_next
                        * cos_b
                        * cos_b
                        * (1.0 - curr_pos_s_len)
                        * (1.0 - (-curr_pos_s_len * curr_pos_s_len * 20.0).exp());
                    sp_s += pos_ff;
                }
            }
        } else {
            let (near, crossing) = cross_sphere_line(&pos_s, 1.0, &prev_s, &curr_s);
            sp_s = if near {
                crossing
            } else {
                // Far from the line: one unit towards its nearest point.
                pos_s + (crossing - pos_s).normalize()
            };
        }
    }
    // Not faster than the cruise speed: at most dt per cycle in scaled units.
    let old_s = old_setpoint.component_mul(&scale);
    let d_pos_m = (sp_s - old_s).component_div(&pos_p);
    let d_pos_m_len = d_pos_m.norm();
    if d_pos_m_len > dt {
        sp_s = old_s + (d_pos_m / d_pos_m_len * dt).component_mul(&pos_p);
    }
    sp_s.component_div(&scale)
}

/// v1.6.5's acceleration limits on the velocity setpoint.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SlewLimits {
    /// Horizontal acceleration [m/s²] (MPC_ACC_HOR_MAX, 5).
    pub acc_hor_max: f32,
    /// Horizontal deceleration [m/s²] (MPC_DEC_HOR_MAX, 10).
    pub dec_hor_max: f32,
    /// Upward acceleration [m/s²] (MPC_ACC_UP_MAX, 5).
    pub acc_up_max: f32,
    /// Downward acceleration [m/s²] (MPC_ACC_DOWN_MAX, 5).
    pub acc_down_max: f32,
}

/// The velocity setpoint `velocity` after last cycle's `previous`, its change limited to the
/// acceleration limits over `dt`: horizontally MPC_ACC_HOR_MAX, or MPC_DEC_HOR_MAX while it
/// brakes (the change opposes the previous velocity); vertically MPC_ACC_UP_MAX upwards
/// (NED −z) and MPC_ACC_DOWN_MAX downwards.
pub fn slew_velocity(velocity: Vec3, previous: Vec3, dt: f32, limits: &SlewLimits) -> Vec3 {
    if dt <= 0.0 {
        return velocity;
    }
    let mut out = velocity;
    let acc = [
        (velocity.x - previous.x) / dt,
        (velocity.y - previous.y) / dt,
    ];
    let acc_len = (acc[0] * acc[0] + acc[1] * acc[1]).sqrt();
    let braking = acc[0] * previous.x + acc[1] * previous.y < 0.0;
    let max = if braking {
        limits.dec_hor_max
    } else {
        limits.acc_hor_max
    };
    if acc_len > max {
        out.x = previous.x + acc[0] / acc_len * max * dt;
        out.y = previous.y + acc[1] / acc_len * max * dt;
    }
    let acc_z = (velocity.z - previous.z) / dt;
    let max_z = if acc_z < 0.0 {
        limits.acc_up_max
    } else {
        limits.acc_down_max
    };
    if acc_z.abs() > max_z {
        out.z = previous.z + acc_z.signum() * max_z * dt;
    }
    out
}

/// v1.7's speed at a waypoint passed on to the next leg (`get_vel_close`): from `cruise` on a
/// straight line to 1 m/s on a reversal, `middle` (MPC_CRUISE_90) at 90°. `prev_to_current`
/// and `current_to_next` are horizontal unit vectors of the two legs (a zero next leg counts
/// as a reversal). Linear in the corner measure 1 + cos(turn) when `middle` is the midpoint
/// of cruise and 1 m/s, else the exponential a·bˣ + c through the three points.
pub fn get_vel_close(
    cruise: f32,
    middle: f32,
    prev_to_current: [f32; 2],
    current_to_next: [f32; 2],
) -> f32 {
    let min = 1.0;
    if cruise - min < SIGMA_NORM {
        return cruise;
    }
    let mut middle = middle;
    if middle - min < SIGMA_NORM {
        middle = min + SIGMA_NORM;
    }
    if cruise - middle < SIGMA_NORM {
        middle = (cruise + min) * 0.5;
    }
    let linear = (cruise + min) * 0.5 - middle < SIGMA_NORM;
    let next_len = (current_to_next[0].powi(2) + current_to_next[1].powi(2)).sqrt();
    // 0: straight on, 2: straight back.
    let angle = if next_len > SIGMA_NORM {
        -(current_to_next[0] * prev_to_current[0] + current_to_next[1] * prev_to_current[1]) + 1.0
    } else {
        2.0
    };
    let v = if linear {
        -(cruise - min) / 2.0 * angle + cruise
    } else {
        let a = -((middle - cruise) * (middle - cruise)) / (2.0 * middle - cruise - min);
        let c = cruise - a;
        let b = (middle - c) / a;
        a * b.powf(angle) + c
    };
    v.clamp(min, cruise)
}

/// v1.6.5's slow-down towards a waypoint where the vehicle stops (`limit_vel_xy_gradually`,
/// the seed paper's steps II–III): the horizontal speed limit at `d_xy` from it — `cruise`
/// beyond `target_threshold` (MPC_TARGET_THRE), then linear down to 0.01 m/s at the waypoint.
pub fn limit_vel_xy_gradually(cruise: f32, target_threshold: f32, d_xy: f32) -> f32 {
    if d_xy <= target_threshold {
        (cruise - 0.01) / target_threshold * d_xy + 0.01
    } else {
        cruise
    }
}

/// v1.7's along-track speed towards a waypoint passed on to the next leg (`control_auto`):
/// `cruise` from 1.5·cruise out (`target_threshold_xy`), linear down to `vel_close` (from
/// [`get_vel_close`]) at the acceptance radius, and `vel_close` inside it.
pub fn vel_along_track_passing(
    cruise: f32,
    vel_close: f32,
    d_xy: f32,
    acceptance_radius: f32,
) -> f32 {
    let threshold = 1.5 * cruise;
    let radius = if acceptance_radius.is_finite() {
        acceptance_radius.clamp(0.0, threshold * 0.5)
    } else {
        0.0
    };
    let share = ((d_xy - radius) / (threshold - radius)).clamp(0.0, 1.0);
    vel_close + (cruise - vel_close) * share
}

/// v1.7's acceleration from the previous waypoint: MPC_ACC_HOR, or 0.5 m/s² while the
/// heading is more than MIS_YAW_ERR off (the vehicle turns towards the leg before it speeds
/// up).
pub fn yaw_error_acceleration_limit(yaw_error: f32, mis_yaw_err: f32, acc_hor: f32) -> f32 {
    if yaw_error.abs() > mis_yaw_err {
        0.5
    } else {
        acc_hor
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
    )]
    use super::*;

    const P: Vec3 = Vec3::new(0.95, 0.95, 1.0);
    const CRUISE: Vec3 = Vec3::new(5.0, 5.0, 3.0);

    #[test]
    fn far_from_the_target_the_carrot_is_one_scaled_unit_ahead_on_the_line() {
        // On the line from (0,0) to (100,0): the unit sphere in scaled space is
        // cruise / P = 5.26 m around the vehicle; the carrot sits that far ahead.
        let pos = Vec3::new(10.0, 0.0, -10.0);
        let sp = carrot_setpoint(
            pos,
            Some(Vec3::new(0.0, 0.0, -10.0)),
            Vec3::new(100.0, 0.0, -10.0),
            None,
            Vec3::new(15.26, 0.0, -10.0),
            P,
            CRUISE,
            0.01,
        );
        assert!((sp.x - (10.0 + 5.0 / 0.95)).abs() < 1e-3, "{sp:?}");
        assert!(sp.y.abs() < 1e-6 && (sp.z + 10.0).abs() < 1e-6);
    }

    #[test]
    fn off_the_line_the_carrot_leads_back_onto_it() {
        let pos = Vec3::new(10.0, 3.0, -10.0);
        let sp = carrot_setpoint(
            pos,
            Some(Vec3::new(0.0, 0.0, -10.0)),
            Vec3::new(100.0, 0.0, -10.0),
            None,
            Vec3::new(14.0, 0.0, -10.0),
            P,
            CRUISE,
            1.0,
        );
        // The sphere crosses the line ahead: the carrot is on the line, one unit away.
        assert!(sp.y.abs() < 1e-5, "{sp:?}");
        assert!(((sp - pos).norm() - 5.0 / 0.95).abs() < 1e-3, "{sp:?}");
        // Further off than one unit, the carrot is one unit towards the line.
        let far = Vec3::new(10.0, 20.0, -10.0);
        let sp = carrot_setpoint(
            far,
            Some(Vec3::new(0.0, 0.0, -10.0)),
            Vec3::new(100.0, 0.0, -10.0),
            None,
            far,
            P,
            CRUISE,
            2.0,
        );
        assert!((sp.x - 10.0).abs() < 1e-4 && (sp.y - (20.0 - 5.0 / 0.95)).abs() < 1e-3);
    }

    #[test]
    fn the_setpoint_moves_at_most_the_cruise_speed() {
        // From an old setpoint at the vehicle, one cycle of 10 ms moves it cruise · dt.
        let pos = Vec3::new(0.0, 0.0, -10.0);
        let sp = carrot_setpoint(
            pos,
            Some(pos),
            Vec3::new(100.0, 0.0, -10.0),
            None,
            pos,
            P,
            CRUISE,
            0.01,
        );
        assert!((sp.x - 0.05).abs() < 1e-5, "{sp:?}");
    }

    #[test]
    fn near_a_waypoint_the_next_leg_pulls_the_setpoint_ahead() {
        let prev = Vec3::new(0.0, 0.0, -10.0);
        let current = Vec3::new(30.0, 0.0, -10.0);
        let next = Vec3::new(60.0, 5.0, -10.0);
        // 2 m before the waypoint (0.38 scaled units).
        let pos = Vec3::new(28.0, 0.0, -10.0);
        let with_next = carrot_setpoint(
            pos,
            Some(prev),
            current,
            Some(next),
            current,
            P,
            CRUISE,
            1.0,
        );
        let alone = carrot_setpoint(pos, Some(prev), current, None, current, P, CRUISE, 1.0);
        assert!((alone - current).norm() < 1e-5, "{alone:?}");
        assert!(with_next.x > current.x + 0.5, "{with_next:?}");
        // A reversal (the next leg goes back) adds nothing.
        let back = Vec3::new(0.0, 1.0, -10.0);
        let reversal = carrot_setpoint(
            pos,
            Some(prev),
            current,
            Some(back),
            current,
            P,
            CRUISE,
            1.0,
        );
        assert!((reversal - current).norm() < 1e-5, "{reversal:?}");
    }

    const SLEW: SlewLimits = SlewLimits {
        acc_hor_max: 5.0,
        dec_hor_max: 10.0,
        acc_up_max: 5.0,
        acc_down_max: 5.0,
    };

    #[test]
    fn the_velocity_setpoint_slews_at_the_acceleration_limits() {
        let dt = 0.01;
        // Speeding up: 5 m/s².
        let v = slew_velocity(Vec3::new(5.0, 0.0, 0.0), Vec3::zeros(), dt, &SLEW);
        assert!((v.x - 0.05).abs() < 1e-6, "{v:?}");
        // Braking: 10 m/s².
        let v = slew_velocity(Vec3::zeros(), Vec3::new(5.0, 0.0, 0.0), dt, &SLEW);
        assert!((v.x - 4.9).abs() < 1e-6, "{v:?}");
        // The direction of the change is kept.
        let v = slew_velocity(Vec3::new(3.0, 4.0, 0.0), Vec3::zeros(), dt, &SLEW);
        assert!(
            (v.x - 0.03).abs() < 1e-6 && (v.y - 0.04).abs() < 1e-6,
            "{v:?}"
        );
        // Vertical: up and down at their own limits.
        let up = slew_velocity(Vec3::new(0.0, 0.0, -3.0), Vec3::zeros(), dt, &SLEW);
        assert!((up.z + 0.05).abs() < 1e-6);
        let limits = SlewLimits {
            acc_down_max: 2.0,
            ..SLEW
        };
        let down = slew_velocity(Vec3::new(0.0, 0.0, 3.0), Vec3::zeros(), dt, &limits);
        assert!((down.z - 0.02).abs() < 1e-6);
        // Within the limits nothing changes.
        let small = Vec3::new(0.01, 0.0, 0.01);
        assert_eq!(slew_velocity(small, Vec3::zeros(), dt, &SLEW), small);
    }

    #[test]
    fn the_close_in_speed_goes_from_cruise_straight_on_to_1_m_s_on_a_reversal() {
        let e = [1.0, 0.0];
        let (n, back) = ([0.0, 1.0], [-1.0, 0.0]);
        // MPC_CRUISE_90 = 3 is the midpoint of 5 and 1: linear.
        assert!((get_vel_close(5.0, 3.0, e, e) - 5.0).abs() < 1e-6);
        assert!((get_vel_close(5.0, 3.0, e, n) - 3.0).abs() < 1e-6);
        assert!((get_vel_close(5.0, 3.0, e, back) - 1.0).abs() < 1e-6);
        assert!((get_vel_close(5.0, 3.0, e, [0.0, 0.0]) - 1.0).abs() < 1e-6);
        // Off the midpoint: the exponential through (0, 8), (1, 3), (2, 1).
        assert!((get_vel_close(8.0, 3.0, e, e) - 8.0).abs() < 1e-4);
        assert!((get_vel_close(8.0, 3.0, e, n) - 3.0).abs() < 1e-4);
        assert!((get_vel_close(8.0, 3.0, e, back) - 1.0).abs() < 1e-3);
        // A 45° turn lies between straight on and 90°.
        let d = core::f32::consts::FRAC_1_SQRT_2;
        let v45 = get_vel_close(8.0, 3.0, e, [d, d]);
        assert!(v45 > 3.0 && v45 < 8.0, "{v45}");
        // A cruise speed at the minimum has nothing to slow down to.
        assert_eq!(get_vel_close(1.0, 3.0, e, back), 1.0);
    }

    #[test]
    fn stopping_the_speed_ramps_from_cruise_at_the_threshold_to_a_centimetre_per_second() {
        assert_eq!(limit_vel_xy_gradually(5.0, 15.0, 20.0), 5.0);
        assert_eq!(limit_vel_xy_gradually(5.0, 15.0, 15.0), 5.0);
        assert!((limit_vel_xy_gradually(5.0, 15.0, 0.0) - 0.01).abs() < 1e-7);
        let half = limit_vel_xy_gradually(5.0, 15.0, 7.5);
        assert!((half - (0.01 + 4.99 / 2.0)).abs() < 1e-5, "{half}");
    }

    #[test]
    fn passing_on_the_speed_ramps_from_cruise_to_the_close_in_speed_at_the_radius() {
        // Cruise 5 m/s: the ramp starts 7.5 m out; close-in speed 3 m/s at 2 m.
        assert_eq!(vel_along_track_passing(5.0, 3.0, 7.5, 2.0), 5.0);
        assert_eq!(vel_along_track_passing(5.0, 3.0, 30.0, 2.0), 5.0);
        assert!((vel_along_track_passing(5.0, 3.0, 2.0, 2.0) - 3.0).abs() < 1e-6);
        assert!((vel_along_track_passing(5.0, 3.0, 0.5, 2.0) - 3.0).abs() < 1e-6);
        let mid = vel_along_track_passing(5.0, 3.0, 4.75, 2.0);
        assert!((mid - 4.0).abs() < 1e-5, "{mid}");
        // With the corner speed of a reversal, down to 1 m/s; an unknown radius is zero.
        let back = get_vel_close(5.0, 3.0, [1.0, 0.0], [-1.0, 0.0]);
        assert!((vel_along_track_passing(5.0, back, 0.0, f32::NAN) - 1.0).abs() < 1e-5);
        // Straight on: no slow-down at all.
        let straight = get_vel_close(5.0, 3.0, [1.0, 0.0], [1.0, 0.0]);
        assert_eq!(vel_along_track_passing(5.0, straight, 1.0, 2.0), 5.0);
    }

    #[test]
    fn a_large_yaw_error_holds_the_acceleration_at_half_a_metre_per_second_squared() {
        let err = 12f32.to_radians();
        assert_eq!(yaw_error_acceleration_limit(0.3, err, 5.0), 0.5);
        assert_eq!(yaw_error_acceleration_limit(-0.3, err, 5.0), 0.5);
        assert_eq!(yaw_error_acceleration_limit(0.1, err, 5.0), 5.0);
    }
}
