#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a clamp's bound, a zero, a copy, a bit-identical replay); a tolerance would hide a changed result"
)]

use super::*;

fn assert_quat_near(a: &Quat, b: &Quat, tol: f32) {
    let d = (a.coords - b.coords).abs().max();
    assert!(d <= tol, "{a:?} != {b:?} (max diff {d})");
}

#[test]
fn dcm_z_equals_third_column_of_dcm() {
    let q = quat_from_euler321(0.3, -0.7, 2.1);
    let r = dcm_from_quat(&q);
    assert!((dcm_z(&q) - r.column(2)).norm() < 1e-6);
}

#[test]
fn canonical_makes_first_significant_component_positive() {
    let q = Quat::new(-0.5, 0.5, -0.5, 0.5);
    assert_quat_near(&canonical(&q), &Quat::new(0.5, -0.5, 0.5, -0.5), 0.0);
    // Scalar part below FLT_EPSILON: the sign of x decides.
    let q = Quat::new(0.0, -1.0, 0.0, 0.0);
    assert_quat_near(&canonical(&q), &Quat::new(0.0, 1.0, 0.0, 0.0), 0.0);
}

#[test]
fn dcm_quaternion_round_trip_in_every_branch() {
    // Angles chosen to exercise trace > 0, R00, R11 and R22 dominant branches.
    let cases = [
        (0.1, 0.2, 0.3),
        (3.0, 0.1, 0.0),
        (0.0, 0.1, 3.0),
        (3.0, 0.0, 3.0),
        (1.5, -1.2, -2.8),
        (-3.1, 0.05, 1.6),
    ];
    for (r, p, y) in cases {
        let q = quat_from_euler321(r, p, y);
        let back = quat_from_dcm(&dcm_from_quat(&q));
        assert_quat_near(&canonical(&back), &canonical(&q), 1e-5);
    }
}

#[test]
fn euler321_round_trip_and_singularity() {
    let e = Euler321::from_quat(&quat_from_euler321(0.4, -0.3, 2.5));
    assert!(
        (e.roll - 0.4).abs() < 1e-5 && (e.pitch + 0.3).abs() < 1e-5 && (e.yaw - 2.5).abs() < 1e-5
    );
    // At pitch = +90° roll is reported 0 and the yaw absorbs roll (PX4 Euler.hpp).
    let e = Euler321::from_quat(&quat_from_euler321(0.0, core::f32::consts::FRAC_PI_2, 0.7));
    assert_eq!(e.roll, 0.0);
    assert!((e.yaw - 0.7).abs() < 1e-2);
}

#[test]
fn rotate_vector_takes_body_to_world() {
    // Yawed 90° to the east: the body x axis (nose) points east.
    let q = quat_from_euler321(0.0, 0.0, core::f32::consts::FRAC_PI_2);
    let nose = rotate_vector(&q, &Vec3::x());
    assert!((nose - Vec3::y()).norm() < 1e-6);
    assert!((rotate_vector_inverse(&q, &nose) - Vec3::x()).norm() < 1e-6);
    // Same as the Hamilton sandwich product q v q⁻¹.
    let v = Vec3::new(0.3, -1.0, 2.0);
    let qv = q * Quat::new(0.0, v.x, v.y, v.z) * quat_inverse(&q);
    assert!((rotate_vector(&q, &v) - qv.imag()).norm() < 1e-6);
}

#[test]
fn shortest_arc_rotates_src_onto_dst() {
    let src = Vec3::new(0.2, -0.3, 1.0);
    let dst = Vec3::new(-1.0, 0.5, 0.1);
    let q = shortest_arc(&src, &dst);
    let r = rotate_vector(&q, &src.normalize());
    assert!((r - dst.normalize()).norm() < 1e-6);
    // Parallel vectors give the identity.
    assert_quat_near(
        &shortest_arc(&Vec3::z(), &(Vec3::z() * 3.0)),
        &Quat::identity(),
        1e-7,
    );
}

#[test]
fn shortest_arc_antiparallel_uses_smallest_component_axis() {
    // src = z: smallest |component| is x (ties x/y go to... x<y false, y<z true → y).
    let q = shortest_arc(&Vec3::z(), &(-Vec3::z()));
    // axis = z × y = -x
    assert_quat_near(&q, &Quat::new(0.0, -1.0, 0.0, 0.0), 1e-7);
    let q = shortest_arc(&Vec3::new(1.0, 2.0, 3.0), &Vec3::new(-1.0, -2.0, -3.0));
    // smallest component x → axis = src × x
    let expected = Vec3::new(1.0, 2.0, 3.0).cross(&Vec3::x()).normalize();
    assert_quat_near(
        &q,
        &Quat::new(0.0, expected.x, expected.y, expected.z),
        1e-6,
    );
    let r = rotate_vector(&q, &Vec3::new(1.0, 2.0, 3.0));
    assert!((r + Vec3::new(1.0, 2.0, 3.0)).norm() < 1e-5);
    // Equal magnitudes: ties go to z.
    let q = shortest_arc(&Vec3::new(1.0, 1.0, 1.0), &Vec3::new(-1.0, -1.0, -1.0));
    let expected = Vec3::new(1.0, 1.0, 1.0).cross(&Vec3::z()).normalize();
    assert_quat_near(
        &q,
        &Quat::new(0.0, expected.x, expected.y, expected.z),
        1e-6,
    );
}

#[test]
fn euler213_round_trip_and_tilt_frame() {
    let e = Euler213 {
        pitch: 0.3,
        roll: -0.2,
        yaw: 1.1,
    };
    let back = Euler213::from_dcm(&e.to_dcm());
    assert!((back.pitch - 0.3).abs() < 1e-6);
    assert!((back.roll + 0.2).abs() < 1e-6);
    assert!((back.yaw - 1.1).abs() < 1e-6);
    // R = R_C · R_z(ψ): the tilt part leaves the body z axis where the full rotation puts it.
    let rz = e.tilt_dcm();
    assert!((rz.column(2) - e.to_dcm().column(2)).norm() < 1e-6);
    // The matrix is orthonormal.
    let r = e.to_dcm();
    assert!((r * r.transpose() - Mat3::identity()).norm() < 1e-6);
}

#[test]
fn wrap_pi_wraps_and_keeps_nan() {
    use core::f32::consts::PI;
    assert!((wrap_pi(3.0 * PI) + PI).abs() < 1e-5);
    assert!((wrap_pi(-3.5 * PI) - 0.5 * PI).abs() < 1e-5);
    assert_eq!(wrap_pi(0.5), 0.5);
    assert!(wrap_pi(f32::NAN).is_nan());
    assert!((wrap_pi_f64(7.0) - (7.0 - 2.0 * core::f64::consts::PI)).abs() < 1e-12);
}

#[test]
fn px4_min_max_return_second_argument_on_nan() {
    assert_eq!(px4_min(1.0, 2.0), 1.0);
    assert_eq!(px4_min(f32::NAN, 2.0), 2.0);
    assert!(px4_min(2.0, f32::NAN).is_nan());
    assert_eq!(px4_max(f32::NAN, 2.0), 2.0);
    assert!(constrain(f32::NAN, 0.0, 1.0).is_nan());
}
