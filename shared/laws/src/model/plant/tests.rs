#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a clamp's bound, a zero, a copy, a bit-identical replay); a tolerance would hide a changed result"
)]

use super::*;

const DT: f64 = 1.0 / 800.0;

fn command(u: f64) -> MotorInput {
    let mut c = MotorInput {
        armed: true,
        command: [0.0; MAX_ROTORS],
    };
    c.command[..4].fill(u);
    c
}

fn airborne(model: VehicleModel, altitude: f64) -> Plant {
    let mut s = RigidBodyState::on_ground(0.0);
    s.position.z = -altitude;
    Plant::new(model, s)
}

#[test]
fn resting_on_the_ground_reads_minus_one_g_and_stays_put() {
    let mut plant = Plant::new(VehicleModel::x500(), RigidBodyState::on_ground(0.3));
    for _ in 0..800 {
        plant.step(&MotorInput::STOPPED, DT);
    }
    let t = plant.truth();
    assert!(t.on_ground);
    assert_eq!(t.state.position, Vec3d::zeros());
    assert!((t.specific_force_body - Vec3d::new(0.0, 0.0, -ONE_G_F64)).norm() < 1e-9);
}

#[test]
fn hover_command_holds_altitude() {
    for model in [
        VehicleModel::x500(),
        VehicleModel::iris(),
        VehicleModel::sih_quadx(),
    ] {
        let u = model.hover_command().unwrap();
        let mut plant = airborne(model, 10.0);
        plant.set_motor_steady_state(&command(u));
        let before = plant.state().position.z;
        for _ in 0..800 {
            plant.step(&command(u), DT);
        }
        let s = plant.state();
        assert!((s.position.z - before).abs() < 1e-3, "{:?}", s.position);
        assert!(s.velocity.norm() < 1e-3);
        assert!(s.angular_velocity.norm() < 1e-9);
    }
}

#[test]
fn x500_hover_command_matches_the_derived_value() {
    // px4-reference.md §8.1 DERIVED: ω ≈ 769 rad/s, u ≈ 0.73.
    let u = VehicleModel::x500().hover_command().unwrap();
    assert!((u - 0.7287).abs() < 1e-3, "{u}");
    let u = VehicleModel::sih_quadx().hover_command().unwrap();
    assert!((u - 0.490).abs() < 1e-3, "{u}");
}

#[test]
fn free_fall_accelerates_at_one_g_and_stops_at_the_ground() {
    let mut plant = airborne(VehicleModel::x500(), 5.0);
    plant.step(&MotorInput::STOPPED, DT);
    let t = plant.truth();
    assert!((t.acceleration.z - ONE_G_F64).abs() < 1e-9);
    // An ideal accelerometer in free fall reads zero.
    assert!(t.specific_force_body.norm() < 1e-9);
    for _ in 0..2000 {
        plant.step(&MotorInput::STOPPED, DT);
        assert!(plant.state().position.z <= 0.0, "sank below the ground");
    }
    assert!(plant.truth().on_ground);
}

#[test]
fn full_thrust_lifts_off_the_ground() {
    let mut plant = Plant::new(VehicleModel::x500(), RigidBodyState::on_ground(0.0));
    for _ in 0..800 {
        plant.step(&command(1.0), DT);
    }
    assert!(!plant.truth().on_ground);
    assert!(plant.state().position.z < -1.0);
}

#[test]
fn disarmed_motors_spin_down_to_zero() {
    let mut plant = airborne(VehicleModel::x500(), 50.0);
    for _ in 0..800 {
        plant.step(&command(0.5), DT);
    }
    assert!(plant.truth().motor_state[0] > 500.0);
    for _ in 0..800 {
        plant.step(&MotorInput::STOPPED, DT);
    }
    assert!(plant.truth().motor_state[0] < 1e-6 * 800.0);
}

#[test]
fn motor_lag_rises_with_tau_up_and_falls_with_tau_down() {
    let mut plant = airborne(VehicleModel::x500(), 50.0);
    plant.step(&command(1.0), DT);
    let a_up = (-DT / 0.0125f64).exp();
    assert!((plant.truth().motor_state[0] - (1.0 - a_up) * 1000.0).abs() < 1e-9);
    plant.set_motor_steady_state(&command(1.0));
    assert_eq!(plant.truth().motor_state[0], 1000.0);
    plant.step(&command(0.0), DT);
    let a_dn = (-DT / 0.025f64).exp();
    assert!((plant.truth().motor_state[0] - (a_dn * 1000.0 + (1.0 - a_dn) * 150.0)).abs() < 1e-9);
}

#[test]
fn torque_signs_follow_px4_conventions() {
    let model = VehicleModel::x500();
    let u = model.hover_command().unwrap();
    // Motors 1 and 2 (CCW) faster than 3 and 4 (CW): positive yaw torque (PX4 KM > 0 = CCW).
    let mut plant = airborne(model, 50.0);
    let mut c = command(u);
    c.command[0] += 0.05;
    c.command[1] += 0.05;
    for _ in 0..80 {
        plant.step(&c, DT);
    }
    assert!(plant.state().angular_velocity.z > 0.0);
    // Left motors (2 rear-left, 3 front-left) faster: roll right (positive roll rate).
    let mut plant = airborne(model, 50.0);
    let mut c = command(u);
    c.command[1] += 0.05;
    c.command[2] += 0.05;
    for _ in 0..80 {
        plant.step(&c, DT);
    }
    assert!(plant.state().angular_velocity.x > 0.0);
    // Front motors (1, 3) faster: nose up (positive pitch rate).
    let mut plant = airborne(model, 50.0);
    let mut c = command(u);
    c.command[0] += 0.05;
    c.command[2] += 0.05;
    for _ in 0..80 {
        plant.step(&c, DT);
    }
    assert!(plant.state().angular_velocity.y > 0.0);
}

#[test]
fn rk4_matches_the_analytic_torque_free_spin_about_a_principal_axis() {
    let mut s = RigidBodyState::on_ground(0.0);
    s.position.z = -1000.0;
    s.angular_velocity = Vec3d::new(0.0, 0.0, 2.0);
    let mut plant = Plant::new(VehicleModel::x500(), s);
    for _ in 0..800 {
        plant.step(&MotorInput::STOPPED, DT);
    }
    let q = plant.state().attitude;
    let yaw = 2.0 * q.k.atan2(q.w);
    assert!(
        (crate::math::wrap_pi_f64(yaw) - crate::math::wrap_pi_f64(2.0)).abs() < 1e-9,
        "{yaw}"
    );
    // Free fall for one second: z = −1000 + g/2.
    assert!((plant.state().position.z - (-1000.0 + 0.5 * ONE_G_F64)).abs() < 1e-9);
}

#[test]
fn non_finite_commands_are_treated_as_zero() {
    let mut plant = airborne(VehicleModel::x500(), 10.0);
    let mut c = command(f64::NAN);
    c.command[1] = f64::INFINITY;
    for _ in 0..100 {
        plant.step(&c, DT);
    }
    let t = plant.truth();
    assert!(t.motor_state.iter().all(|w| w.is_finite()));
    assert!(t.state.position.iter().all(|p| p.is_finite()));
}
