//! Ports of PX4 `src/modules/mc_pos_control/PositionControl/ControlMathTest.cpp`
//! (`ControlMathTest.*`, every TEST), then rtflight's own checks: NaN/∞ handling, property
//! tests, and the paper's linearised baseline (Eq. 14) against the geometric conversion.
#![allow(
    clippy::float_cmp,
    reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
)]

use super::*;
use crate::math::{Euler321, Mat3, dcm_from_quat, dcm_z};
use core::f32::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI};

/// `EXPECT_FLOAT_EQ` for an f32 port (px4-reference.md §0.3): 1e-5 absolute or relative.
#[track_caller]
fn float_eq(a: f32, b: f32) {
    let tol = 1e-5 * a.abs().max(b.abs()).max(1.0);
    assert!((a - b).abs() <= tol, "{a} != {b}");
}

/// `EXPECT_EQ` on matrix types: element-wise |a − b| ≤ 1e-4, NaN == NaN.
#[track_caller]
fn vec_eq(a: &Vec3, b: &Vec3) {
    for i in 0..3 {
        let ok = (a[i].is_nan() && b[i].is_nan()) || (a[i] - b[i]).abs() <= 1e-4;
        assert!(ok, "{a:?} != {b:?}");
    }
}

fn deg(x: f32) -> f32 {
    x.to_radians()
}

fn angle_to_z(v: &Vec3) -> f32 {
    v.dot(&Vec3::z()).clamp(-1.0, 1.0).acos()
}

/// Tiny deterministic generator (splitmix64) for property tests.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        let u = (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        lo + (hi - lo) * u
    }
    fn vec3(&mut self, r: f32) -> Vec3 {
        Vec3::new(
            self.uniform(-r, r),
            self.uniform(-r, r),
            self.uniform(-r, r),
        )
    }
}

// ---------------------------------------------------------------------------------------------
// ControlMathTest.cpp
// ---------------------------------------------------------------------------------------------

/// ControlMathTest.cpp, ControlMathTest.LimitTiltUnchanged
#[test]
fn limit_tilt_unchanged() {
    let body = Vec3::new(0.0, 0.0, 1.0).normalize();
    vec_eq(&limit_tilt(&body, &Vec3::z(), deg(45.0)), &body);
    let body = Vec3::new(0.0, 0.1, 1.0).normalize();
    vec_eq(&limit_tilt(&body, &Vec3::z(), deg(45.0)), &body);
}

/// ControlMathTest.cpp, ControlMathTest.LimitTiltOpposite
#[test]
fn limit_tilt_opposite() {
    let body = limit_tilt(&Vec3::new(0.0, 0.0, -1.0), &Vec3::z(), deg(45.0));
    assert!((angle_to_z(&body).to_degrees() - 45.0).abs() <= 1e-4);
    float_eq(body.norm(), 1.0);
}

/// ControlMathTest.cpp, ControlMathTest.LimitTiltAlmostOpposite
#[test]
fn limit_tilt_almost_opposite() {
    // Close to, but not in, the parallel corner case.
    let body = Vec3::new(0.001, 0.0, -1.0).normalize();
    let body = limit_tilt(&body, &Vec3::z(), deg(45.0));
    assert!((angle_to_z(&body).to_degrees() - 45.0).abs() <= 1e-4);
    float_eq(body.norm(), 1.0);
}

/// ControlMathTest.cpp, ControlMathTest.LimitTilt45degree
#[test]
fn limit_tilt_45degree() {
    let body = limit_tilt(&Vec3::x(), &Vec3::z(), deg(45.0));
    vec_eq(&body, &Vec3::new(FRAC_1_SQRT_2, 0.0, FRAC_1_SQRT_2));
    let body = limit_tilt(&Vec3::y(), &Vec3::z(), deg(45.0));
    vec_eq(&body, &Vec3::new(0.0, FRAC_1_SQRT_2, FRAC_1_SQRT_2));
}

/// ControlMathTest.cpp, ControlMathTest.LimitTilt10degree
#[test]
fn limit_tilt_10degree() {
    let body = limit_tilt(&Vec3::new(1.0, 1.0, 0.1).normalize(), &Vec3::z(), deg(10.0));
    assert!((angle_to_z(&body).to_degrees() - 10.0).abs() <= 1e-4);
    float_eq(body.norm(), 1.0);
    float_eq(body.x, body.y);

    // Not normalised on input: the result is unit anyway and keeps the horizontal direction.
    let body = limit_tilt(&Vec3::new(1.0, 2.0, 0.2), &Vec3::z(), deg(10.0));
    assert!((angle_to_z(&body).to_degrees() - 10.0).abs() <= 1e-4);
    float_eq(body.norm(), 1.0);
    float_eq(2.0 * body.x, body.y);
}

/// ControlMathTest.cpp, ControlMathTest.ThrottleAttitudeMapping
#[test]
fn throttle_attitude_mapping() {
    // Thrust straight up: identity, full thrust magnitude.
    let att = thrust_to_attitude(&Vec3::new(0.0, 0.0, -1.0), 0.0);
    float_eq(att.q_d.w, 1.0);
    float_eq(att.q_d.i, 0.0);
    float_eq(att.q_d.j, 0.0);
    float_eq(att.q_d.k, 0.0);
    float_eq(att.thrust_body.z, -1.0);

    // Same with 90° yaw: only yaw changes.
    let att = thrust_to_attitude(&Vec3::new(0.0, 0.0, -1.0), FRAC_PI_2);
    let e = Euler321::from_quat(&att.q_d);
    float_eq(e.roll, 0.0);
    float_eq(e.pitch, 0.0);
    float_eq(e.yaw, FRAC_PI_2);
    float_eq(att.thrust_body.z, -1.0);

    // Thrust straight down: roll 180° (Euler order roll, pitch, yaw), yaw kept.
    let att = thrust_to_attitude(&Vec3::new(0.0, 0.0, 1.0), FRAC_PI_2);
    let e = Euler321::from_quat(&att.q_d);
    float_eq(e.roll.abs(), PI);
    float_eq(e.pitch, 0.0);
    float_eq(e.yaw, FRAC_PI_2);
    float_eq(att.thrust_body.z, -1.0);
}

/// ControlMathTest.cpp, ControlMathTest.ConstrainXYPriorities
#[test]
fn constrain_xy_priorities() {
    let max = 5.0;
    // v0 already at max.
    let v0 = Vec2::new(max, 0.0);
    let v1 = Vec2::new(v0.y, -v0.x);
    let v_r = constrain_xy(&v0, &v1, max);
    float_eq(v_r.x, max);
    float_eq(v_r.y, 0.0);

    // |v1| exceeds max but v0 is zero.
    let v_r = constrain_xy(&Vec2::zeros(), &v1, max);
    float_eq(v_r.y, -max);
    float_eq(v_r.x, 0.0);

    // Within the limit: the plain sum.
    let (v0, v1) = (Vec2::new(0.5, 0.5), Vec2::new(0.5, -0.5));
    float_eq((constrain_xy(&v0, &v1, max) - (v0 + v1)).norm(), 0.0);

    // v0 and v1 together exceed max and are perpendicular: v0 kept, v1 shortened.
    let (v0, v1) = (Vec2::new(4.0, 0.0), Vec2::new(0.0, -4.0));
    let v_r = constrain_xy(&v0, &v1, max);
    float_eq(v_r.x, v0.x);
    assert!(v_r.x > 0.0);
    float_eq(v_r.y, -(max * max - v0.x * v0.x).sqrt());
}

/// ControlMathTest.cpp, ControlMathTest.CrossSphereLine
#[test]
fn cross_sphere_line_targets() {
    // Nine vehicle positions around the segment prev = 0 → curr = (0, 0, 2): on the line,
    // near it (0.5 m off) and far (2 m off), before prev, between, and after curr; radius 1.
    let prev = Vec3::zeros();
    let curr = Vec3::new(0.0, 0.0, 2.0);
    let cases: [(Vec3, bool, Vec3); 9] = [
        (Vec3::new(0.0, 0.0, -0.5), true, Vec3::new(0.0, 0.0, 0.5)),
        (Vec3::new(0.0, 0.0, 1.0), true, Vec3::new(0.0, 0.0, 2.0)),
        (Vec3::new(0.0, 0.0, 2.5), true, Vec3::new(0.0, 0.0, 2.0)),
        (
            Vec3::new(0.0, 0.5, -0.5),
            true,
            Vec3::new(0.0, 0.0, 0.366_025_4),
        ),
        (
            Vec3::new(0.0, 0.5, 1.0),
            true,
            Vec3::new(0.0, 0.0, 1.866_025_4),
        ),
        (Vec3::new(0.0, 0.5, 2.5), true, Vec3::new(0.0, 0.0, 2.0)),
        (Vec3::new(0.0, 2.0, -0.5), false, Vec3::zeros()),
        (Vec3::new(0.0, 2.0, 1.0), false, Vec3::new(0.0, 0.0, 1.0)),
        (Vec3::new(0.0, 2.0, 2.5), false, Vec3::new(0.0, 0.0, 2.0)),
    ];
    for (c, crossed, target) in cases {
        let (retval, res) = cross_sphere_line(&c, 1.0, &prev, &curr);
        assert_eq!(retval, crossed, "at {c:?}");
        vec_eq(&res, &target);
    }
}

/// ControlMathTest.cpp, ControlMathTest.addIfNotNan
#[test]
fn add_if_not_nan() {
    // Regular addition.
    let v = super::add_if_not_nan(1.0, 2.0);
    assert_eq!(v, 3.0);
    // A NaN addition has no influence.
    let v = super::add_if_not_nan(v, f32::NAN);
    assert_eq!(v, 3.0);
    // Both NaN.
    assert!(super::add_if_not_nan(f32::NAN, f32::NAN).is_nan());
    // A regular value added to NaN overwrites it.
    assert_eq!(super::add_if_not_nan(f32::NAN, 3.0), 3.0);
}

// ---------------------------------------------------------------------------------------------
// rtflight checks
// ---------------------------------------------------------------------------------------------

/// A symmetric diagonal thrust with yaw 0 gives Euler yaw 0 and a tilt equally north and east
/// (the thrust → attitude half of PX4's stale `PositionAttitudeTest.cpp`, whose quaternion
/// check `2·atan2(q_z, q_w) = ψ` does not hold for a tilted attitude).
#[test]
fn navigation_yaw_influence() {
    let att = thrust_to_attitude(&Vec3::new(1.0, 1.0, -0.5), 0.0);
    float_eq(Euler321::from_quat(&att.q_d).yaw, 0.0);
    let z = dcm_z(&att.q_d);
    float_eq(z.x, z.y);
    assert!(z.x < 0.0 && z.z > 0.0);
}

#[test]
fn add_if_not_nan_treats_infinity_as_uncommitted() {
    // PX4 tests PX4_ISFINITE, so ±∞ behaves exactly like NaN.
    assert_eq!(super::add_if_not_nan(1.0, f32::INFINITY), 1.0);
    assert_eq!(super::add_if_not_nan(f32::NEG_INFINITY, 2.0), 2.0);
    assert!(super::add_if_not_nan(f32::INFINITY, f32::NAN).is_nan());
    let v = add_if_not_nan_vec3(
        &Vec3::new(1.0, f32::NAN, f32::INFINITY),
        &Vec3::new(f32::NAN, 2.0, 3.0),
    );
    assert_eq!(v, Vec3::new(1.0, 2.0, 3.0));
    let z = set_zero_if_nan_vec3(&Vec3::new(f32::NAN, -4.0, f32::NEG_INFINITY));
    assert_eq!(z, Vec3::new(0.0, -4.0, 0.0));
}

#[test]
fn constrain_xy_with_nan_feed_forward_stays_nan() {
    // px4-reference.md §1.3: no xy velocity or position setpoint keeps the xy setpoint NaN.
    let r = constrain_xy(&Vec2::zeros(), &Vec2::new(f32::NAN, f32::NAN), 5.0);
    assert!(r.x.is_nan() && r.y.is_nan());
}

#[test]
fn constrain_xy_never_exceeds_max_and_keeps_v0_priority() {
    let mut rng = Rng(7);
    for _ in 0..5000 {
        let v0 = Vec2::new(rng.uniform(-8.0, 8.0), rng.uniform(-8.0, 8.0));
        let v1 = Vec2::new(rng.uniform(-8.0, 8.0), rng.uniform(-8.0, 8.0));
        let max = rng.uniform(0.1, 6.0);
        let r = constrain_xy(&v0, &v1, max);
        assert!(
            r.norm() <= max * (1.0 + 1e-5) + 1e-6,
            "{v0:?} {v1:?} {max} → {r:?}"
        );
        if (v0 + v1).norm() > max {
            // Saturated results lie on the circle.
            float_eq(r.norm(), max);
            if v0.norm() >= 0.001 && v0.norm() < max && (v1 - v0).norm() >= 0.001 {
                // v0 is kept whole; only v1 is shortened, never reversed.
                let d = r - v0;
                assert!(d.dot(&v1) >= -1e-4, "{v0:?} {v1:?} {max} → {r:?}");
                assert!((d.x * v1.y - d.y * v1.x).abs() <= 1e-3 * v1.norm().max(1.0));
            }
        } else {
            assert!((r - (v0 + v1)).norm() <= 1e-6);
        }
    }
}

#[test]
fn limit_tilt_properties() {
    let mut rng = Rng(11);
    for _ in 0..5000 {
        let b = rng.vec3(1.0);
        if b.norm() < 1e-3 {
            continue;
        }
        let b = b.normalize();
        let max = rng.uniform(0.01, 3.0);
        let r = limit_tilt(&b, &Vec3::z(), max);
        float_eq(r.norm(), 1.0);
        let before = angle_to_z(&b);
        let after = angle_to_z(&r);
        assert!(after <= max + 1e-3, "{b:?} {max} → {r:?}");
        if before <= max {
            vec_eq(&r, &b);
        } else {
            assert!((after - max).abs() <= 1e-3);
            // Rotated in the plane of b and z: the horizontal direction is kept.
            let (bh, rh) = (b.xy(), r.xy());
            if bh.norm() > 1e-3 {
                assert!((bh.x * rh.y - bh.y * rh.x).abs() <= 1e-4 && bh.dot(&rh) >= 0.0);
            }
        }
    }
    // NaN in, NaN out; no panic.
    assert!(
        limit_tilt(&Vec3::new(f32::NAN, 0.0, 1.0), &Vec3::z(), 1.0)
            .x
            .is_nan()
    );
}

#[test]
fn limit_tilt_clamps_rounding_above_one() {
    // A "unit" vector whose dot product with z rounds above 1 must stay vertical; PX4's
    // unclamped acos would give NaN and min() would select the full tilt limit.
    let b = Vec3::new(0.0, 0.0, 1.000_000_1);
    let r = limit_tilt(&b, &Vec3::z(), 0.5);
    vec_eq(&r, &Vec3::z());
}

#[test]
fn body_z_to_attitude_aligns_body_z_and_heading() {
    let mut rng = Rng(3);
    for _ in 0..3000 {
        let z = rng.vec3(2.0);
        if z.norm() < 0.05 || z.z.abs() < 0.05 {
            continue;
        }
        let yaw = rng.uniform(-PI, PI);
        let q = body_z_to_attitude(&z, yaw);
        float_eq(q.norm(), 1.0);
        let r: Mat3 = dcm_from_quat(&q);
        // Body z along the requested direction, frame orthonormal and right-handed.
        vec_eq(&r.column(2).into_owned(), &z.normalize());
        assert!((r * r.transpose() - Mat3::identity()).norm() < 1e-4);
        float_eq(r.determinant(), 1.0);
        // The body x axis lies in the vertical plane of the heading, nose forward (also when
        // inverted).
        let x = r.column(0).into_owned();
        let heading = Vec3::new(yaw.cos(), yaw.sin(), 0.0);
        let lateral = Vec3::new(-yaw.sin(), yaw.cos(), 0.0);
        assert!(x.dot(&lateral).abs() < 1e-4, "x {x:?} yaw {yaw}");
        assert!(
            x.dot(&heading) > 0.0,
            "nose backwards: x {x:?} yaw {yaw} z {z:?}"
        );
    }
}

#[test]
fn body_z_to_attitude_corner_cases() {
    // Zero vector: level, with the requested yaw.
    let q = body_z_to_attitude(&Vec3::zeros(), 0.7);
    let e = Euler321::from_quat(&q);
    float_eq(e.roll, 0.0);
    float_eq(e.pitch, 0.0);
    float_eq(e.yaw, 0.7);
    // Horizontal body z: x is forced to world down; still a proper rotation.
    let q = body_z_to_attitude(&Vec3::new(1.0, 0.0, 0.0), 0.3);
    let r = dcm_from_quat(&q);
    vec_eq(&r.column(2).into_owned(), &Vec3::x());
    vec_eq(&r.column(0).into_owned(), &Vec3::z());
    float_eq(r.determinant(), 1.0);
}

#[test]
fn thrust_to_attitude_thrust_body_is_minus_norm() {
    let att = thrust_to_attitude(&Vec3::new(0.3, -0.4, -1.2), 1.0);
    vec_eq(&att.thrust_body, &Vec3::new(0.0, 0.0, -1.3));
    assert_eq!(att.yaw_sp_move_rate, 0.0);
    // Body z is opposite to the thrust vector.
    vec_eq(&dcm_z(&att.q_d), &(-Vec3::new(0.3, -0.4, -1.2) / 1.3));
}

// --- The seed paper's linearised baseline (Eq. 14) -------------------------------------------

/// Paper Eq. 14 as printed: z-up frame, thrust along +z_body.
fn paper_eq14(a_x: f32, a_y: f32, yaw: f32) -> (f32, f32) {
    let roll = (a_x * yaw.sin() - a_y * yaw.cos()) / ONE_G;
    let pitch = (a_x * yaw.cos() + a_y * yaw.sin()) / ONE_G;
    (roll, pitch)
}

/// Thrust vector whose horizontal/vertical ratio encodes horizontal acceleration `a` [m/s²].
fn thrust_for(a_x: f32, a_y: f32, thr_z: f32) -> Vec3 {
    Vec3::new(-thr_z * a_x / ONE_G, -thr_z * a_y / ONE_G, thr_z)
}

#[test]
fn linearized_signs_map_to_paper_eq14_through_the_north_rotation() {
    // NED → (north, west, up) is (x, y, z) ↦ (x, −y, −z); Euler 3-2-1 angles map as
    // (φ, θ, ψ) ↦ (φ, −θ, −ψ). Eq. 14 in that frame must equal our NED law.
    let mut rng = Rng(5);
    for _ in 0..1000 {
        let (a_x, a_y, yaw) = (
            rng.uniform(-3.0, 3.0),
            rng.uniform(-3.0, 3.0),
            rng.uniform(-PI, PI),
        );
        let att = thrust_to_attitude_linearized(&thrust_for(a_x, a_y, -0.5), yaw);
        let e = Euler321::from_quat(&att.q_d);
        let (roll_paper, pitch_paper) = paper_eq14(a_x, -a_y, -yaw);
        assert!(
            (e.roll - roll_paper).abs() < 1e-4,
            "roll {} vs {}",
            e.roll,
            roll_paper
        );
        assert!(
            (e.pitch + pitch_paper).abs() < 1e-4,
            "pitch {} vs {}",
            e.pitch,
            -pitch_paper
        );
        assert!((wrap_pi_f32(e.yaw - yaw)).abs() < 1e-4);
        // Evaluated on the same NED numbers, Eq. 14 has both signs flipped.
        let (r14, p14) = paper_eq14(a_x, a_y, yaw);
        assert!((e.roll + r14).abs() < 1e-4 && (e.pitch + p14).abs() < 1e-4);
    }
}

fn wrap_pi_f32(x: f32) -> f32 {
    crate::math::wrap_pi(x)
}

#[test]
fn linearized_is_the_small_angle_inverse_of_the_thrust_direction() {
    // Forward model: a = g·e_z − g·z_b. For a small demand the linearised attitude must
    // reproduce the horizontal acceleration to first order (error O(ε²)).
    let mut rng = Rng(9);
    for _ in 0..500 {
        let eps = 0.01;
        let (a_x, a_y, yaw) = (
            rng.uniform(-1.0, 1.0) * eps * ONE_G,
            rng.uniform(-1.0, 1.0) * eps * ONE_G,
            rng.uniform(-PI, PI),
        );
        let att = thrust_to_attitude_linearized(&thrust_for(a_x, a_y, -0.6), yaw);
        let a = Vec3::new(0.0, 0.0, ONE_G) - dcm_z(&att.q_d) * ONE_G;
        assert!(
            (a.x - a_x).abs() < 4.0 * eps * eps * ONE_G,
            "{} vs {a_x}",
            a.x
        );
        assert!(
            (a.y - a_y).abs() < 4.0 * eps * eps * ONE_G,
            "{} vs {a_y}",
            a.y
        );
    }
}

/// Rotation angle between two attitudes [rad].
fn attitude_distance(a: &Quat, b: &Quat) -> f32 {
    // 2·asin|imag| is well conditioned for small angles (2·acos w is not in f32).
    let d = a.conjugate() * b;
    2.0 * d.imag().norm().min(1.0).asin()
}

#[test]
fn linearized_and_geometric_agree_to_first_order_for_small_tilts() {
    let mut rng = Rng(13);
    for eps in [0.2_f32, 0.1, 0.05, 0.02] {
        let mut worst = 0.0_f32;
        for _ in 0..200 {
            let dir = rng.uniform(-PI, PI);
            let yaw = rng.uniform(-PI, PI);
            let thr = thrust_for(eps * ONE_G * dir.cos(), eps * ONE_G * dir.sin(), -0.5);
            let geo = thrust_to_attitude(&thr, yaw);
            let lin = thrust_to_attitude_linearized(&thr, yaw);
            worst = worst.max(attitude_distance(&geo.q_d, &lin.q_d));
        }
        // They agree beyond first order: the only difference is the tilt, atan(ε) vs ε, so
        // the worst case (a demand along a body axis) is ε − atan ε ≈ ε³/3.
        let expected = eps - eps.atan();
        assert!(
            worst <= 1.02 * expected + 1e-6,
            "ε = {eps}: worst {worst} vs {expected}"
        );
        assert!(
            worst >= 0.9 * expected,
            "ε = {eps}: worst {worst} vs {expected}"
        );
    }
}

#[test]
fn linearized_tilts_more_than_atan_and_loses_vertical_thrust() {
    // Demand a_x = k·g north at yaw 0: geometric tilt atan(k), collective |thr| so the vertical
    // thrust is kept; linearised pitch −k rad (tilt k), collective |thr_z|, vertical part
    // |thr_z|·cos k. At k = 1 (45°): 57.3° instead of 45° and 54 % of the vertical thrust.
    let thr_z = -0.5;
    for k in [0.25_f32, 0.5, 1.0, 1.5] {
        let thr = thrust_for(k * ONE_G, 0.0, thr_z);
        let geo = thrust_to_attitude(&thr, 0.0);
        let lin = thrust_to_attitude_linearized(&thr, 0.0);
        let tilt_geo = angle_to_z(&dcm_z(&geo.q_d));
        let tilt_lin = angle_to_z(&dcm_z(&lin.q_d));
        float_eq(tilt_geo, k.atan());
        float_eq(tilt_lin, k);
        assert!(tilt_lin > tilt_geo);
        // Vertical thrust produced along −z_body, as a fraction of the demand |thr_z|.
        let up_geo = -geo.thrust_body.z * dcm_z(&geo.q_d).z / -thr_z;
        let up_lin = -lin.thrust_body.z * dcm_z(&lin.q_d).z / -thr_z;
        float_eq(up_geo, 1.0);
        float_eq(up_lin, k.cos());
    }
    let thr = thrust_for(ONE_G, 0.0, thr_z);
    let lin = thrust_to_attitude_linearized(&thr, 0.0);
    let e = Euler321::from_quat(&lin.q_d);
    float_eq(e.pitch, -1.0);
    assert!((angle_to_z(&dcm_z(&lin.q_d)) - FRAC_PI_2 / 2.0 - 0.2146).abs() < 1e-3);
    assert!((-lin.thrust_body.z * dcm_z(&lin.q_d).z / 0.5 - 0.5403).abs() < 1e-3);
    // Diagonal demand: still more tilt than the geometric conversion.
    let thr = thrust_for(ONE_G, ONE_G, thr_z);
    let tilt_geo = angle_to_z(&dcm_z(&thrust_to_attitude(&thr, 0.4).q_d));
    let tilt_lin = angle_to_z(&dcm_z(&thrust_to_attitude_linearized(&thr, 0.4).q_d));
    float_eq(tilt_geo, 2.0_f32.sqrt().atan());
    assert!(tilt_lin > tilt_geo + 0.2, "{tilt_lin} vs {tilt_geo}");
}

#[test]
fn linearized_thrust_body_and_degenerate_input() {
    let att = thrust_to_attitude_linearized(&Vec3::new(0.2, 0.1, -0.6), 0.0);
    vec_eq(&att.thrust_body, &Vec3::new(0.0, 0.0, -0.6));
    assert_eq!(att.yaw_sp_move_rate, 0.0);
    // No upward thrust: no acceleration defined, level with the requested yaw.
    let att = thrust_to_attitude_linearized(&Vec3::new(0.3, 0.0, 0.0), 1.2);
    let e = Euler321::from_quat(&att.q_d);
    float_eq(e.roll, 0.0);
    float_eq(e.pitch, 0.0);
    float_eq(e.yaw, 1.2);
    // NaN in → NaN out, no panic.
    let att = thrust_to_attitude_linearized(&Vec3::new(f32::NAN, 0.0, -0.5), 0.0);
    assert!(att.q_d.w.is_nan() || att.q_d.i.is_nan() || att.q_d.j.is_nan());
}

#[test]
fn conversion_dispatch() {
    let thr = Vec3::new(0.1, -0.2, -0.7);
    assert_eq!(
        thrust_to_attitude_setpoint(AttitudeSetpointConversion::Geometric, &thr, 0.5),
        thrust_to_attitude(&thr, 0.5)
    );
    assert_eq!(
        thrust_to_attitude_setpoint(AttitudeSetpointConversion::Linearized, &thr, 0.5),
        thrust_to_attitude_linearized(&thr, 0.5)
    );
    assert_eq!(
        AttitudeSetpointConversion::default(),
        AttitudeSetpointConversion::Geometric
    );
}
