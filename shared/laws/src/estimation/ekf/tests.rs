//! The filter against a synthetic vehicle with exact sensors (plus the errors each test
//! names): PX4's EKF2 test suite's behaviours — alignment, the start of GPS fusion, gating,
//! bias estimation, the delayed horizon, the output predictor, the loss and the reset.

use super::*;
use crate::math::{Euler321, Vec3d, rotate_vector_inverse};
use crate::model::SensorParams;

const HOME: (f64, f64, f32) = (47.397742, 8.545594, 488.0);
const IMU_DT: f64 = 0.00125;

/// What the test sensors carry beyond the truth.
#[derive(Clone, Copy)]
struct Errors {
    gyro_bias: Vec3,
    accel_bias: Vec3,
    /// The GPS reports the vehicle this long ago [s].
    gps_delay: f64,
    /// Added to the GPS position, north/east [m].
    gps_offset: [f64; 2],
    gps_on: bool,
    eph: f32,
    /// Added to the barometer's altitude, and to the GPS's [m].
    baro_offset: f64,
    gps_alt_offset: f64,
}

impl Default for Errors {
    fn default() -> Self {
        Self {
            gyro_bias: Vec3::zeros(),
            accel_bias: Vec3::zeros(),
            gps_delay: 0.11,
            gps_offset: [0.0; 2],
            gps_on: true,
            eph: 0.8,
            baro_offset: 0.0,
            gps_alt_offset: 0.0,
        }
    }
}

/// A rigid body flown by a commanded NED acceleration, at a fixed attitude.
struct Sim {
    q: Quat,
    v: Vec3d,
    p: Vec3d,
    step: u64,
    history: Vec<(f64, Vec3d, Vec3d)>,
    field: Vec3,
    errors: Errors,
}

impl Sim {
    fn new(roll: f32, pitch: f32, yaw: f32) -> Self {
        let f = SensorParams::field_from(0.05, 1.1, 0.5);
        Self {
            q: quat_from_euler321(roll, pitch, yaw),
            v: Vec3d::zeros(),
            p: Vec3d::zeros(),
            step: 0,
            history: Vec::new(),
            field: Vec3::new(f.x as f32, f.y as f32, f.z as f32),
            errors: Errors::default(),
        }
    }

    fn t(&self) -> f64 {
        self.step as f64 * IMU_DT
    }

    /// One IMU period under `accel` (NED, m/s²), feeding `ekf` every sensor due.
    fn step(&mut self, ekf: &mut Ekf, accel: Vec3d) {
        self.v += accel * IMU_DT;
        self.p += self.v * IMU_DT;
        self.step += 1;
        let t = self.t();
        let ns = (t * 1e9).round() as u64;
        self.history.push((t, self.p, self.v));
        let g = Vec3d::new(0.0, 0.0, crate::math::ONE_G_F64);
        let specific = (accel - g).map(|x| x as f32);
        let imu = ImuSample {
            gyro: self.errors.gyro_bias,
            accel: rotate_vector_inverse(&self.q, &specific) + self.errors.accel_bias,
        };
        ekf.push_imu(ns, IMU_DT as f32, &imu);
        if self.step.is_multiple_of(8) {
            ekf.push_mag(
                ns,
                &MagSample {
                    field: rotate_vector_inverse(&self.q, &self.field),
                },
            );
        }
        if self.step.is_multiple_of(16) {
            ekf.push_baro(
                ns,
                &BaroSample {
                    altitude: (f64::from(HOME.2) - self.p.z + self.errors.baro_offset) as f32,
                },
            );
        }
        if self.step.is_multiple_of(80) && self.errors.gps_on {
            let then = t - self.errors.gps_delay;
            let (_, p, v) = *self
                .history
                .iter()
                .rev()
                .find(|(s, _, _)| *s <= then + 1e-9)
                .unwrap_or(&(0.0, Vec3d::zeros(), Vec3d::zeros()));
            let (lat, lon) = MapProjection::new(HOME.0, HOME.1).reproject(
                p.x + self.errors.gps_offset[0],
                p.y + self.errors.gps_offset[1],
            );
            ekf.push_gps(
                ns,
                &GpsSample {
                    lat,
                    lon,
                    alt: (f64::from(HOME.2) - p.z + self.errors.gps_alt_offset) as f32,
                    vel_ned: v.map(|x| x as f32),
                    eph: self.errors.eph,
                    epv: 1.2,
                    s_variance: 0.2,
                    fix_3d: true,
                },
            );
        }
    }

    fn run(&mut self, ekf: &mut Ekf, seconds: f64, accel: Vec3d) {
        let n = (seconds / IMU_DT).round() as u64;
        for _ in 0..n {
            self.step(ekf, accel);
        }
    }

    fn position(&self) -> Vec3 {
        self.p.map(|x| x as f32)
    }
}

fn attitude_error_deg(a: &Quat, b: &Quat) -> f32 {
    output_predictor::body_rotation_error(a, b)
        .norm()
        .to_degrees()
}

fn aligned_and_fusing(errors: Errors) -> (Ekf, Sim) {
    let mut ekf = Ekf::new(EkfParams::default());
    let mut sim = Sim::new(0.0, 0.0, 0.3);
    sim.errors = errors;
    sim.run(&mut ekf, 12.0, Vec3d::zeros());
    assert!(ekf.gps_fusing(), "GPS fusion never started");
    (ekf, sim)
}

#[test]
fn tilt_and_heading_align_from_the_first_tenth_of_a_second() {
    let mut ekf = Ekf::new(EkfParams::default());
    let mut sim = Sim::new(0.2, -0.1, 1.0);
    sim.run(&mut ekf, 0.05, Vec3d::zeros());
    assert!(!ekf.aligned(), "needs 0.1 s of samples");
    assert_eq!(ekf.output().resets.heading_counter, 0);
    sim.run(&mut ekf, 0.1, Vec3d::zeros());
    assert!(ekf.aligned());
    // The alignment is a heading reset (PX4 counts it): from 0 to the magnetometer's heading.
    let r = ekf.output().resets;
    assert_eq!(r.heading_counter, 1);
    assert!((r.delta_heading - (1.0 - 0.05)).abs() < 1e-2, "{r:?}");
    let e = attitude_error_deg(&ekf.output().q, &sim.q);
    // The magnetometer's declination is 0.05 rad here and EKF2_MAG_DECL 0: the heading is off
    // by it, the tilt exact.
    let euler = Euler321::from_quat(&ekf.output().q);
    assert!(
        (euler.roll - 0.2).abs() < 1e-3 && (euler.pitch + 0.1).abs() < 1e-3,
        "{euler:?}"
    );
    assert!((e - 0.05f32.to_degrees()).abs() < 0.1, "{e}°");
    let mut ekf = Ekf::new(EkfParams {
        mag_declination: 0.05,
        ..EkfParams::default()
    });
    let mut sim = Sim::new(0.2, -0.1, 1.0);
    sim.run(&mut ekf, 0.2, Vec3d::zeros());
    assert!(attitude_error_deg(&ekf.output().q, &sim.q) < 0.1);
}

#[test]
fn gps_fusion_starts_once_the_checks_passed_for_ekf2_req_gps_h_and_sets_the_origin_there() {
    let mut ekf = Ekf::new(EkfParams::default());
    let mut sim = Sim::new(0.0, 0.0, 0.0);
    sim.run(&mut ekf, 9.5, Vec3d::zeros());
    assert!(!ekf.output().xy_valid && !ekf.gps_fusing());
    assert!(
        ekf.output().z_valid,
        "the barometer aids the height from the start"
    );
    sim.run(&mut ekf, 1.5, Vec3d::zeros());
    let out = ekf.output();
    assert!(out.xy_valid && ekf.gps_fusing());
    let (lat, lon, alt) = out.origin.expect("origin");
    assert!((lat - HOME.0).abs() < 1e-7 && (lon - HOME.1).abs() < 1e-7);
    assert!((alt - HOME.2).abs() < 0.5, "{alt}");
    // A receiver short of EKF2_REQ_EPH never starts.
    let mut ekf = Ekf::new(EkfParams::default());
    let mut sim = Sim::new(0.0, 0.0, 0.0);
    sim.errors.eph = 5.0;
    sim.run(&mut ekf, 15.0, Vec3d::zeros());
    assert!(!ekf.gps_fusing() && !ekf.output().xy_valid && ekf.output().origin.is_none());
}

#[test]
fn a_gps_outlier_fails_its_gate_and_moves_nothing() {
    let (mut ekf, mut sim) = aligned_and_fusing(Errors::default());
    let before = ekf.counts;
    sim.errors.gps_offset = [50.0, 0.0];
    sim.run(&mut ekf, 0.15, Vec3d::zeros());
    sim.errors.gps_offset = [0.0, 0.0];
    sim.run(&mut ekf, 0.3, Vec3d::zeros());
    assert_eq!(ekf.counts.gps_rejected, before.gps_rejected + 1);
    assert!(ekf.counts.gps_fused > before.gps_fused);
    assert!((ekf.output().position - sim.position()).norm() < 0.2);
    assert!(ekf.output().xy_valid);
}

#[test]
fn gyro_and_vertical_accelerometer_biases_are_estimated_at_rest() {
    let gyro_bias = Vec3::new(0.01, -0.008, 0.005);
    let (mut ekf, mut sim) = aligned_and_fusing(Errors {
        gyro_bias,
        accel_bias: Vec3::new(0.0, 0.0, 0.15),
        ..Errors::default()
    });
    sim.run(&mut ekf, 60.0, Vec3d::zeros());
    let e = ekf.gyro_bias() - gyro_bias;
    assert!(e.abs().max() < 0.002, "gyro bias error {e:?}");
    assert!(
        (ekf.accel_bias().z - 0.15).abs() < 0.03,
        "{:?}",
        ekf.accel_bias()
    );
    assert!(
        attitude_error_deg(&ekf.output().q, &sim.q) < 3.5,
        "heading within the declination"
    );
    // The variances shrank from their EKF2_GBIAS_INIT start.
    assert!(ekf.variances()[GYRO_BIAS].sqrt() < 0.01);
}

/// Position error of the output against the truth after accelerating to 5 m/s north and
/// cruising, the GPS `delay` late and the filter told `assumed`.
fn cruise_error(delay: f64, assumed: f32) -> (f32, f32) {
    let mut ekf = Ekf::new(EkfParams {
        gps_delay: assumed,
        ..EkfParams::default()
    });
    let mut sim = Sim::new(0.0, 0.0, 0.0);
    sim.errors.gps_delay = delay;
    sim.run(&mut ekf, 12.0, Vec3d::zeros());
    sim.run(&mut ekf, 5.0, Vec3d::new(1.0, 0.0, 0.0));
    sim.run(&mut ekf, 10.0, Vec3d::zeros());
    let output = (ekf.output().position - sim.position()).norm();
    let delayed = (ekf.delayed_position() - sim.position()).norm();
    (output, delayed)
}

#[test]
fn a_late_gps_is_fused_at_its_own_time_and_the_output_predictor_gives_the_present() {
    let (right, delayed) = cruise_error(0.11, 0.11);
    let (wrong, _) = cruise_error(0.11, 0.0);
    eprintln!("cruising at 5 m/s, GPS 110 ms late: {right:.3} m told the delay, {wrong:.3} m not");
    assert!(right < 0.15, "{right} m with the delay known");
    assert!(wrong > 3.0 * right, "{wrong} m when it is not, vs {right}");
    // The filter's own state is EKF2_DELAY_MAX old: 5 m/s × 0.2 s behind.
    assert!((delayed - 1.0).abs() < 0.15, "{delayed}");
}

#[test]
fn without_gps_it_dead_reckons_for_ekf2_noaid_tout_then_a_returning_gps_resets_with_the_delta() {
    let (mut ekf, mut sim) = aligned_and_fusing(Errors::default());
    let resets = ekf.output().resets.xy_counter;
    sim.errors.gps_on = false;
    sim.run(&mut ekf, 4.5, Vec3d::zeros());
    assert!(ekf.output().xy_valid, "dead reckoning");
    sim.run(&mut ekf, 1.0, Vec3d::zeros());
    assert!(!ekf.output().xy_valid, "EKF2_NOAID_TOUT is 5 s");
    // Back, 20 m off (another receiver, a jump): reset to it, counted.
    sim.errors.gps_on = true;
    sim.errors.gps_offset = [20.0, -5.0];
    sim.run(&mut ekf, 0.5, Vec3d::zeros());
    let out = ekf.output();
    assert!(out.xy_valid);
    assert_eq!(out.resets.xy_counter, resets.wrapping_add(1));
    // Velocity is reset on all three axes (PX4 `resetVelocityToGps`), each counted.
    assert_eq!(out.resets.vxy_counter, out.resets.vz_counter);
    let [dn, de] = out.resets.delta_xy;
    assert!(
        (dn - 20.0).abs() < 0.5 && (de + 5.0).abs() < 0.5,
        "{dn} {de}"
    );
    assert!(
        (out.position.x - 20.0).abs() < 0.5,
        "the output moved with it: {:?}",
        out.position
    );
}

#[test]
fn a_gps_that_disagrees_for_ekf2_noaid_tout_is_believed() {
    let (mut ekf, mut sim) = aligned_and_fusing(Errors::default());
    sim.errors.gps_offset = [40.0, 0.0];
    sim.run(&mut ekf, 3.0, Vec3d::zeros());
    assert!(ekf.output().position.x.abs() < 1.0, "rejected at first");
    sim.run(&mut ekf, 3.0, Vec3d::zeros());
    assert!(
        (ekf.output().position.x - 40.0).abs() < 1.0,
        "{:?}",
        ekf.output().position
    );
    assert!(ekf.output().resets.xy_counter >= 2);
}

#[test]
fn bad_samples_are_ignored_and_a_restored_filter_flies_on_bit_for_bit() {
    let (mut ekf, mut sim) = aligned_and_fusing(Errors::default());
    let before = ekf.output();
    ekf.push_imu(
        1,
        0.00125,
        &ImuSample {
            gyro: Vec3::new(f32::NAN, 0.0, 0.0),
            accel: Vec3::zeros(),
        },
    );
    ekf.push_baro(
        1,
        &BaroSample {
            altitude: f32::INFINITY,
        },
    );
    assert_eq!(ekf.output(), before);
    let mut buffer = [0u8; 8192];
    let bytes = postcard::to_slice(&ekf, &mut buffer)
        .expect("fits a checkpoint")
        .to_vec();
    let mut restored: Ekf = postcard::from_bytes(&bytes).expect("restores");
    let mut twin = Sim {
        history: sim.history.clone(),
        ..Sim::new(0.0, 0.0, 0.3)
    };
    twin.step = sim.step;
    twin.p = sim.p;
    twin.v = sim.v;
    sim.run(&mut ekf, 2.0, Vec3d::new(0.5, 0.0, 0.0));
    twin.run(&mut restored, 2.0, Vec3d::new(0.5, 0.0, 0.0));
    let (a, b) = (ekf.output(), restored.output());
    assert_eq!(a.position.map(f32::to_bits), b.position.map(f32::to_bits));
    assert_eq!(a.q.coords.map(f32::to_bits), b.q.coords.map(f32::to_bits));
}

/// The embedded configuration's model of the GPS's correlated error: σ 0.4 m horizontally,
/// 0.6 m vertically, τ 30 s (the built-in plant's wander).
fn with_gps_error_states() -> EkfParams {
    EkfParams {
        gps_correlated_error: [0.4, 0.6],
        gps_correlated_error_tau: 30.0,
        ..EkfParams::default()
    }
}

fn aligned_and_fusing_with(params: EkfParams) -> (Ekf, Sim) {
    let mut ekf = Ekf::new(params);
    let mut sim = Sim::new(0.0, 0.0, 0.3);
    sim.run(&mut ekf, 12.0, Vec3d::zeros());
    assert!(ekf.gps_fusing(), "GPS fusion never started");
    (ekf, sim)
}

#[test]
fn the_position_is_never_surer_than_the_gps_wander_allows() {
    let (pxx, _) = aligned_and_fusing_with(EkfParams::default());
    let (gm, _) = aligned_and_fusing_with(with_gps_error_states());
    let sd = |ekf: &Ekf, i: usize| ekf.variances()[i].sqrt();
    // PX4's model: the fixes average out, the position grows sure to a few centimetres.
    assert!(sd(&pxx, POS) < 0.2, "{}", sd(&pxx, POS));
    // With the wander modelled the horizontal position stays about as uncertain as the
    // wander (its 30-s time constant leaves little to average in 2 s of fusion).
    for i in 0..2 {
        let s = sd(&gm, POS + i);
        assert!(s > 0.8 * 0.4 && s < 1.5 * 0.4, "axis {i}: {s} m");
    }
    // Vertically too: the GPS is the height's reference, so its wander at the origin is the
    // height's uncertainty (the barometer, offset by an unknown amount, cannot remove it).
    let (z_pxx, z_gm) = (sd(&pxx, POS + 2), sd(&gm, POS + 2));
    assert!(z_pxx < 0.5, "{z_pxx} m");
    assert!(
        z_gm > 0.8 * 0.6 && z_gm < 1.5 * 0.6,
        "{z_gm} against {z_pxx} m"
    );
    // The reported covariance says the same (what the NEES is judged by).
    let status = gm.status();
    assert!((status.pos_vel_covariance[0].sqrt() - sd(&gm, POS)).abs() < 1e-6);
    assert_eq!(status.variances.len(), super::super::status::VARIANCE_COUNT);
}

/// The largest horizontal velocity error and the final position error while the fixes drift
/// 1 m north over 10 s at rest (a wander: the receiver's velocity still says 0).
fn drift_response(params: EkfParams) -> (f32, f32) {
    let (mut ekf, mut sim) = aligned_and_fusing_with(params);
    let mut worst_velocity = 0.0f32;
    for k in 1..=100 {
        sim.errors.gps_offset = [f64::from(k) * 0.01, 0.0];
        sim.run(&mut ekf, 0.1, Vec3d::zeros());
        worst_velocity = worst_velocity.max(ekf.output().velocity.xy().norm());
    }
    (worst_velocity, ekf.output().position.x)
}

#[test]
fn a_wandering_fix_moves_the_position_without_dragging_the_velocity() {
    let (v_pxx, x_pxx) = drift_response(EkfParams::default());
    let (v_gm, x_gm) = drift_response(with_gps_error_states());
    // PX4's model must explain the drift as motion; the error states take it as the GPS's.
    assert!(v_gm < 0.75 * v_pxx, "velocity {v_gm} against {v_pxx} m/s");
    // Both still follow the fixes (the wander is unobservable from them alone), the
    // Gauss–Markov model somewhat less far: the prior says the wander is 0.4 m.
    assert!(x_pxx > 0.6, "{x_pxx}");
    assert!(x_gm > 0.3 && x_gm <= x_pxx + 0.05, "{x_gm} against {x_pxx}");
}

#[test]
fn a_reset_to_gps_leaves_the_fix_as_certain_as_its_noise() {
    let (mut ekf, mut sim) = aligned_and_fusing_with(with_gps_error_states());
    sim.errors.gps_on = false;
    sim.run(&mut ekf, 5.5, Vec3d::zeros());
    assert!(!ekf.output().xy_valid);
    sim.errors.gps_on = true;
    sim.errors.gps_offset = [20.0, 0.0];
    sim.run(&mut ekf, 0.5, Vec3d::zeros());
    assert!((ekf.output().position.x - 20.0).abs() < 0.5);
    // Position and GPS error are each the wander uncertain, their sum only the fix's noise.
    let c = &ekf.covariance;
    let sum = c[(POS, POS)] + c[(GPS_ERROR, GPS_ERROR)] + 2.0 * c[(POS, GPS_ERROR)];
    assert!(c[(POS, POS)].sqrt() > 0.4, "{}", c[(POS, POS)].sqrt());
    assert!(sum.sqrt() < 0.6, "{}", sum.sqrt());
}

#[test]
fn the_magnetometer_gives_a_heading_on_the_ground_and_its_three_axes_in_the_air() {
    let (mut ekf, mut sim) = aligned_and_fusing(Errors::default());
    assert!(
        !ekf.fuses_three_axes(),
        "EKF2_MAG_TYPE automatic: heading on the ground"
    );
    let on_ground = ekf.status().innovations;
    assert!(on_ground.heading.is_finite() && on_ground.mag_field[0].is_nan());
    // Climb 8 m: up 2 s at 2 m/s², then brake.
    sim.run(&mut ekf, 2.0, Vec3d::new(0.0, 0.0, -2.0));
    sim.run(&mut ekf, 2.0, Vec3d::new(0.0, 0.0, 2.0));
    assert!(ekf.fuses_three_axes(), "more than IN_AIR_HEIGHT up");
    let in_air = ekf.status().innovations;
    assert!(in_air.heading.is_nan() && in_air.mag_field.iter().all(|x| x.is_finite()));
    // Fixed choices.
    for (fusion, three) in [(MagFusion::ThreeAxis, true), (MagFusion::Heading, false)] {
        let mut ekf = Ekf::new(EkfParams {
            mag_fusion: fusion,
            ..EkfParams::default()
        });
        Sim::new(0.0, 0.0, 0.3).run(&mut ekf, 1.0, Vec3d::zeros());
        assert_eq!(ekf.fuses_three_axes(), three, "{fusion:?}");
    }
}

/// How far the heading moved [deg] in 2 s on the ground with the earth field turned 90° (a
/// compass mounted the wrong way round, or steel nearby), and the magnetometer samples
/// refused.
fn rotated_compass_on_the_ground(heading_gate: f32) -> (f32, u32) {
    let mut ekf = Ekf::new(EkfParams {
        heading_gate,
        ..EkfParams::default()
    });
    let mut sim = Sim::new(0.0, 0.0, 0.3);
    sim.run(&mut ekf, 12.0, Vec3d::zeros());
    let rejected = ekf.counts.mag_rejected;
    let before = Euler321::from_quat(&ekf.output().q).yaw;
    let f = sim.field;
    sim.field = Vec3::new(-f.y, f.x, f.z);
    sim.run(&mut ekf, 2.0, Vec3d::zeros());
    let yaw = Euler321::from_quat(&ekf.output().q).yaw;
    (
        wrap_pi(yaw - before).to_degrees().abs(),
        ekf.counts.mag_rejected - rejected,
    )
}

#[test]
fn a_heading_past_ekf2_hdg_gate_is_refused_and_the_heading_holds() {
    let (error, rejected) = rotated_compass_on_the_ground(2.6);
    assert!(error < 1.0, "{error}°");
    assert!(rejected > 150, "{rejected} of 200 refused");
    // A gate wide enough lets the wrong heading in.
    let (error, rejected) = rotated_compass_on_the_ground(10.0);
    assert!(error > 10.0, "{error}°");
    assert!(rejected < 10, "{rejected}");
}

#[test]
fn at_the_origin_the_height_takes_the_gps_frame_with_its_uncertainty() {
    let mut ekf = Ekf::new(with_gps_error_states());
    let mut sim = Sim::new(0.0, 0.0, 0.3);
    let (z, e, b) = (POS + 2, GPS_ERROR + 2, BARO_BIAS);
    let correlation = |c: &Cov, i: usize, j: usize| c[(i, j)] / (c[(i, i)] * c[(j, j)]).sqrt();
    // Until then the barometer's first sample is the height's zero: the height is not tied
    // to the GPS's error, nor to the barometer's offset.
    sim.run(&mut ekf, 5.0, Vec3d::zeros());
    assert!(!ekf.gps_fusing());
    let before = ekf.covariance;
    assert!(correlation(&before, z, e).abs() < 0.1 && correlation(&before, z, b) > -0.5);
    sim.run(&mut ekf, 7.0, Vec3d::zeros());
    assert!(ekf.gps_fusing());
    // After: the height is as uncertain as the GPS's vertical wander (0.6 m), the opposite of
    // the GPS's error; the barometer's offset is the opposite of the height's, so the
    // barometer still knows the changes of height.
    let c = ekf.covariance;
    assert!(c[(z, z)].sqrt() > 0.5 && c[(b, b)].sqrt() > 0.5, "{c:?}");
    assert!(correlation(&c, z, e) < -0.5, "{}", correlation(&c, z, e));
    assert!(correlation(&c, z, b) < -0.8, "{}", correlation(&c, z, b));
}

#[test]
fn a_drifting_barometer_moves_its_offset_not_the_height() {
    let (mut ekf, mut sim) = aligned_and_fusing_with(with_gps_error_states());
    // The weather moves the barometer's altitude 3 m up over a minute; the GPS does not.
    for k in 1..=600 {
        sim.errors.baro_offset = 3.0 * f64::from(k) / 600.0;
        sim.run(&mut ekf, 0.1, Vec3d::zeros());
    }
    sim.run(&mut ekf, 20.0, Vec3d::zeros());
    let height_error = ekf.output().position.z - sim.position().z;
    assert!(height_error.abs() < 0.3, "{height_error} m");
    assert!((ekf.baro_bias() + 3.0).abs() < 0.3, "{}", ekf.baro_bias());
    assert_eq!(ekf.output().resets.z_counter, 0);
}

#[test]
fn a_barometer_refused_for_ekf2_noaid_tout_has_its_offset_reset_and_the_height_holds() {
    let (mut ekf, mut sim) = aligned_and_fusing(Errors::default());
    // 30 m at once (past EKF2_BARO_GATE's 5 × 3.5 m): refused, then believed as an offset.
    sim.errors.baro_offset = 30.0;
    sim.run(&mut ekf, 3.0, Vec3d::zeros());
    assert!(ekf.counts.baro_rejected > 100, "{:?}", ekf.counts);
    assert!(ekf.baro_bias().abs() < 1.0, "{}", ekf.baro_bias());
    sim.run(&mut ekf, 3.0, Vec3d::zeros());
    assert!((ekf.baro_bias() + 30.0).abs() < 0.5, "{}", ekf.baro_bias());
    let fused = ekf.counts.baro_fused;
    sim.run(&mut ekf, 1.0, Vec3d::zeros());
    assert!(ekf.counts.baro_fused > fused + 40, "fused again");
    assert!((ekf.output().position.z - sim.position().z).abs() < 0.3);
    assert_eq!(ekf.output().resets.z_counter, 0);
}

#[test]
fn a_gps_height_that_disagrees_for_ekf2_noaid_tout_resets_the_height_with_the_delta() {
    let (mut ekf, mut sim) = aligned_and_fusing(Errors::default());
    // The receiver's altitude jumps 20 m up: refused at first (the barometer agrees with
    // the height), then the reference is believed, the height reset and counted.
    sim.errors.gps_alt_offset = 20.0;
    sim.run(&mut ekf, 3.0, Vec3d::zeros());
    assert!(
        ekf.output().position.z.abs() < 1.0,
        "{:?}",
        ekf.output().position
    );
    assert_eq!(ekf.output().resets.z_counter, 0);
    sim.run(&mut ekf, 3.0, Vec3d::zeros());
    let out = ekf.output();
    assert_eq!(out.resets.z_counter, 1);
    assert!(
        (out.resets.delta_z + 20.0).abs() < 1.0,
        "{}",
        out.resets.delta_z
    );
    assert!(
        (out.position.z + 20.0).abs() < 1.0,
        "the output moved: {:?}",
        out.position
    );
    // The barometer's offset moved with it: it goes on being fused.
    let fused = ekf.counts.baro_fused;
    sim.run(&mut ekf, 1.0, Vec3d::zeros());
    assert!(ekf.counts.baro_fused > fused + 40);
}
