//! Checkpoints: every stage, and the whole reference, survives a postcard round trip with its
//! complete state — the restored copy prints like the original and continues the flight bit
//! for bit. A field left out of the serialisation would come back at its default and show up
//! in the printed state or, if it matters, in the trajectory.
#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a clamp's bound, a zero, a copy, a bit-identical replay); a tolerance would hide a changed result"
)]

use std::sync::OnceLock;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::control::allocation::{AllocatorParams, Geometry};
use crate::control::attitude_control::AttitudeControlParams;
use crate::control::control_math::AttitudeSetpointConversion;
use crate::control::hover_thrust_estimator::HoverThrustEstimatorParams;
use crate::control::output_mapping::OutputMappingParams;
use crate::control::position_control::PositionControlParams;
use crate::control::rate_control::RateControlParams;
use crate::control::takeoff::TakeoffParams;
use crate::estimation::{AttitudeEstimatorParams, EstimatorParams};
use crate::math::{Vec3, Vec3d};
use crate::mission::{Horizontal, ItemKind, LandDetectorParams, Mission, MissionItem};
use crate::model::sensor_faults::{Failure, FaultPlan, FaultySensor, PlannedFault};
use crate::model::{SensorParams, VehicleModel};
use crate::schedule::{Rates, Schedule};
use crate::sim::{ReferenceSim, StackParams};
use crate::stages::actuator::ActuatorStageParams;
use crate::stages::attitude::AttitudeStageParams;
use crate::stages::commander::CommanderParams;
use crate::stages::estimator::{EstimateSource, EstimatorStageParams};
use crate::stages::plant::PlantStageParams;
use crate::stages::position::{PositionStage, PositionStageParams};
use crate::stages::types::{FlightMode, GroundTruth};

/// Physics steps per second at the default 800 Hz.
const HZ: usize = 800;
/// Where the checkpoint is taken: armed and flying the mission.
const CHECKPOINT_S: usize = 20;
/// How long both copies fly on after the checkpoint.
const CONTINUE_S: usize = 5;
/// Largest encoded stage the runtime's checkpoint buffer has to hold.
const MAX_STAGE_BYTES: usize = 8192;

const HOME_LAT: f64 = 47.397742;
const HOME_LON: f64 = 8.545594;

/// The embedded default configuration (gz x500, PX4 defaults, sensor noise on) flying the
/// default survey mission: what `Config::stack_params` builds from `config/default.toml` and
/// `config/missions/survey.toml` (the config crate cannot be used from here).
pub(crate) fn survey_params() -> StackParams {
    let schedule = Schedule::new(Rates::default()).unwrap();
    let global = |lat, lon| Horizontal::Global { lat, lon };
    let mut hold = MissionItem::new(ItemKind::Waypoint, global(47.397_876_9, 8.545_793_3), 8.0);
    hold.hold_time = 1.0;
    let mission = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
        MissionItem::new(ItemKind::Waypoint, global(47.398_011_8, 8.545_594_0), 10.0),
        MissionItem::new(ItemKind::Waypoint, global(47.398_011_8, 8.545_992_7), 12.0),
        MissionItem::new(ItemKind::Waypoint, global(47.397_742_0, 8.545_992_7), 12.0),
        hold,
        MissionItem::new(ItemKind::Land, Horizontal::Here, f32::NAN),
    ])
    .unwrap();
    let hover_thrust = 0.6;
    StackParams {
        schedule,
        plant: PlantStageParams {
            esc_timeout: crate::stages::plant::EscTimeout {
                steps: 80,
                hold: false,
            },
            vehicle: VehicleModel::x500(),
            sensors: SensorParams {
                imu_count: 1,
                gyro_noise: 0.003,
                gyro_bias_random_walk: 0.0001,
                accel_noise: 0.03,
                accel_bias_random_walk: 0.001,
                baro_noise: 0.1,
                baro_drift_random_walk: 0.005,
                mag_noise: 0.003,
                gps_horizontal_noise: 0.3,
                gps_vertical_noise: 0.4,
                gps_velocity_noise: 0.05,
                gyro_bias: Vec3d::new(0.003, -0.002, 0.004),
                accel_bias: Vec3d::new(0.12, -0.08, 0.15),
                gyro_scale_error: Vec3d::new(0.005, -0.003, 0.004),
                accel_scale_error: Vec3d::new(0.004, -0.005, 0.003),
                mag_offset: Vec3d::new(0.008, -0.005, 0.006),
                gps_lag: 0.11,
                gps_wander_horizontal: 0.4,
                gps_wander_vertical: 0.6,
                gps_wander_tau: 30.0,
                mag_field_ned: SensorParams::field_from(
                    3f64.to_radians(),
                    63f64.to_radians(),
                    0.48,
                ),
                home_lat: HOME_LAT,
                home_lon: HOME_LON,
                home_alt: 488.0,
            },
            seed: 1,
            initial_yaw: 0.0,
            esc: OutputMappingParams::default(),
            // Faults in force across the checkpoints: their state resumes too.
            faults: FaultPlan::new(&[
                PlannedFault {
                    instance: 0,
                    sensor: FaultySensor::Mag,
                    failure: Failure::Delayed,
                    start_step: 8_000,
                    duration_steps: 16_000,
                },
                PlannedFault {
                    instance: 0,
                    sensor: FaultySensor::Baro,
                    failure: Failure::Intermittent,
                    start_step: 12_000,
                    duration_steps: 8_000,
                },
            ])
            .expect("two faults"),
        },
        estimator: EstimatorStageParams {
            estimator: EstimatorParams {
                attitude: AttitudeEstimatorParams {
                    mag_declination: 3f32.to_radians(),
                    ..AttitudeEstimatorParams::default()
                },
                ..EstimatorParams::default()
            },
            source: EstimateSource::Sensors,
        },
        commander: CommanderParams {
            land_detector: LandDetectorParams {
                thrust_hover: hover_thrust,
                ..LandDetectorParams::default()
            },
            ..CommanderParams::default()
        },
        mission,
        fence: crate::mission::geofence::Geofence::EMPTY,
        rally: crate::mission::geofence::RallyPoints::EMPTY,
        position: PositionStageParams {
            control: PositionControlParams {
                gain_pos_p: Vec3::new(0.95, 0.95, 1.0),
                gain_vel_p: Vec3::new(1.8, 1.8, 4.0),
                gain_vel_i: Vec3::new(0.4, 0.4, 2.0),
                gain_vel_d: Vec3::new(0.2, 0.2, 0.0),
                lim_thr_xy_margin: 0.3,
                decouple_horizontal_and_vertical_acceleration: true,
                hover_thrust,
                attitude_setpoint_conversion: AttitudeSetpointConversion::default(),
            },
            takeoff: TakeoffParams::default(),
            hover_thrust_estimator: Some(HoverThrustEstimatorParams::default()),
            tilt_max_land: 12f32.to_radians(),
            vel_deriv_cutoff_hz: 5.0,
            mission: crate::trajectory::mission_task::MissionTaskParams {
                tilt_max_air: 45f32.to_radians(),
                thr_min: 0.12,
                thr_max: 1.0,
                vel_xy_max: 12.0,
                vel_up_max: 3.0,
                vel_down_max: 1.5,
                cruise_speed: 5.0,
                auto_up_speed: 3.0,
                auto_down_speed: 1.5,
                takeoff_speed: 1.5,
                land_speed: 0.7,
                land_alt1: 10.0,
                land_alt2: 5.0,
                target_threshold: 15.0,
                yaw_rate_auto_max: 60f32.to_radians(),
                // The jerk-limited planner: its state travels in the position checkpoint too.
                trajectory: crate::stages::position::MissionTrajectory::Px4,
                smoothing: crate::trajectory::PositionSmoothingParams {
                    max_jerk: 4.0,
                    max_acceleration: Vec3::new(3.0, 3.0, 4.0),
                    max_velocity: Vec3::new(12.0, 12.0, 3.0),
                    max_allowed_horizontal_error: 2.0,
                    vertical_acceptance_radius: 0.8,
                    cruise_speed: 5.0,
                    horizontal_trajectory_gain: 0.5,
                    target_acceptance_radius: 2.0,
                },
                acc_up_max: 4.0,
                acc_down_max: 3.0,
                slew: crate::trajectory::legacy::SlewLimits {
                    acc_hor_max: 5.0,
                    dec_hor_max: 10.0,
                    acc_up_max: 4.0,
                    acc_down_max: 3.0,
                },
                cruise_90: 3.0,
                yaw_error_max: 12f32.to_radians(),
                position_gain: Vec3::new(0.95, 0.95, 1.0),
            },
        },
        attitude: AttitudeStageParams {
            attitude: AttitudeControlParams {
                proportional_gain: Vec3::new(4.0, 4.0, 2.8),
                yaw_weight: 0.4,
                rate_limit: Vec3::new(220.0, 220.0, 200.0).map(f32::to_radians),
            },
            rate: RateControlParams {
                gain_p: Vec3::new(0.15, 0.15, 0.2),
                gain_i: Vec3::new(0.2, 0.2, 0.1),
                gain_d: Vec3::new(0.003, 0.003, 0.0),
                gain_ff: Vec3::zeros(),
                gain_k: Vec3::repeat(1.0),
                integrator_limit: Vec3::repeat(0.3),
            },
            yaw_torque_cutoff_hz: 2.0,
            failsafe_thrust: 0.9 * hover_thrust,
        },
        geometry: Geometry::px4_x500().unwrap(),
        allocator: AllocatorParams {
            normalize_rpy: true,
            ..AllocatorParams::default()
        },
        actuator: ActuatorStageParams {
            mapping: OutputMappingParams::default(),
            command_timeout_ns: 100_000_000,
        },
    }
}

/// The reference after [`CHECKPOINT_S`] of the survey flight (flown once, shared by the tests).
fn at_checkpoint() -> &'static ReferenceSim {
    static SIM: OnceLock<ReferenceSim> = OnceLock::new();
    SIM.get_or_init(|| {
        let mut sim = ReferenceSim::new(&survey_params()).unwrap();
        for _ in 0..CHECKPOINT_S * HZ {
            sim.step();
        }
        sim
    })
}

/// Encodes without allocating, as the runtime does: `postcard::to_slice` into a fixed buffer.
fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    let mut buffer = [0u8; 64 * 1024];
    postcard::to_slice(value, &mut buffer).unwrap().to_vec()
}

fn decode<T: DeserializeOwned>(bytes: &[u8]) -> T {
    postcard::from_bytes(bytes).unwrap()
}

/// Encodes, decodes, and checks that nothing visible was lost on the way: the copy prints
/// like the original (derived `Debug` shows every field; float formatting round-trips) and
/// encodes to the same bytes.
fn round_trip<T: Serialize + DeserializeOwned + core::fmt::Debug>(value: &T) -> T {
    let bytes = encode(value);
    let copy: T = decode(&bytes);
    assert_eq!(format!("{copy:?}"), format!("{value:?}"));
    assert_eq!(encode(&copy), bytes);
    copy
}

/// Every number of a ground truth, as bits.
fn truth_bits(t: &GroundTruth) -> Vec<u64> {
    let mut bits: Vec<u64> = [t.position, t.velocity, t.angular_velocity, t.acceleration]
        .iter()
        .flat_map(|v| v.iter().map(|c| c.to_bits()))
        .collect();
    bits.extend(t.attitude.coords.iter().map(|c| c.to_bits()));
    bits.extend(t.motor_command.iter().map(|c| u64::from(c.to_bits())));
    bits.push(u64::from(t.on_ground));
    bits.push(u64::from(t.motor_count));
    bits
}

/// Steps after the checkpoint at which the copy is restored again: one GPS period (10 Hz),
/// a multiple of every other period, so a restore falls on every phase of every decimated
/// loop and sensor.
const RESTORES: usize = HZ / 10;

/// Continues the checkpointed reference twice — as it is, and as a copy to which `restore`
/// is applied at each of the first [`RESTORES`] steps — and requires the ground truth of both
/// flights to be bit-identical at every step of the next [`CONTINUE_S`], and both references
/// to end in the same state.
fn assert_restored_copy_flies_on_bit_for_bit(restore: impl Fn(&mut ReferenceSim)) {
    let mut original = at_checkpoint().clone();
    let status = original.status().unwrap();
    assert!(
        status.armed && status.mode == FlightMode::Mission,
        "{status:?}"
    );
    let mut restored = original.clone();
    for step in 0..CONTINUE_S * HZ {
        if step < RESTORES {
            restore(&mut restored);
            assert_eq!(restored.next_step(), original.next_step());
        }
        let (expected, actual) = (original.step(), restored.step());
        assert_eq!(
            truth_bits(&actual),
            truth_bits(&expected),
            "ground truth differs {step} steps after the checkpoint"
        );
    }
    assert_eq!(format!("{restored:?}"), format!("{original:?}"));
}

#[test]
fn a_restored_reference_flies_on_bit_for_bit() {
    assert_restored_copy_flies_on_bit_for_bit(|sim| *sim = round_trip(sim));
}

#[test]
fn a_restored_commander_stage_flies_on_bit_for_bit() {
    assert_restored_copy_flies_on_bit_for_bit(|sim| {
        let s = sim.stages_mut();
        *s.commander = round_trip(s.commander);
    });
}

#[test]
fn a_restored_position_stage_flies_on_bit_for_bit() {
    assert_restored_copy_flies_on_bit_for_bit(|sim| {
        let s = sim.stages_mut();
        *s.position = round_trip(s.position);
    });
}

#[test]
fn a_restored_attitude_stage_flies_on_bit_for_bit() {
    assert_restored_copy_flies_on_bit_for_bit(|sim| {
        let s = sim.stages_mut();
        *s.attitude = round_trip(s.attitude);
    });
}

#[test]
fn a_restored_estimator_stage_flies_on_bit_for_bit() {
    assert_restored_copy_flies_on_bit_for_bit(|sim| {
        let s = sim.stages_mut();
        *s.estimator = round_trip(s.estimator);
    });
}

#[test]
fn restored_plant_mixer_and_actuator_stages_fly_on_bit_for_bit() {
    assert_restored_copy_flies_on_bit_for_bit(|sim| {
        let s = sim.stages_mut();
        *s.plant = round_trip(s.plant);
        *s.mixer = round_trip(s.mixer);
        *s.actuator = round_trip(s.actuator);
    });
}

#[test]
fn every_stage_fits_a_checkpoint_buffer_of_8_kib() {
    let mut sim = at_checkpoint().clone();
    let s = sim.stages_mut();
    let sizes = [
        ("plant", encode(s.plant).len()),
        ("estimator", encode(s.estimator).len()),
        ("commander", encode(s.commander).len()),
        ("position", encode(s.position).len()),
        ("attitude", encode(s.attitude).len()),
        ("mixer", encode(s.mixer).len()),
        ("actuator", encode(s.actuator).len()),
    ];
    eprintln!("postcard size after {CHECKPOINT_S} s of flight:");
    for (stage, bytes) in sizes {
        eprintln!("  {stage:<9} {bytes:>5} bytes");
    }
    eprintln!("  reference {:>5} bytes", encode(&sim).len());
    for (stage, bytes) in sizes {
        assert!(bytes <= MAX_STAGE_BYTES, "{stage}: {bytes} bytes");
    }
}

#[test]
fn nan_and_negative_zero_survive_a_round_trip_bit_for_bit() {
    let values = [
        f32::NAN,
        -f32::NAN,
        f32::from_bits(0x7fc0_1234),
        -0.0,
        f32::INFINITY,
    ];
    let copy: [f32; 5] = decode(&encode(&values));
    assert_eq!(copy.map(f32::to_bits), values.map(f32::to_bits));
}

#[test]
fn a_truncated_checkpoint_is_an_error_not_a_panic() {
    let bytes = encode(at_checkpoint());
    for len in [0, 1, bytes.len() / 2, bytes.len() - 1] {
        assert!(
            postcard::from_bytes::<ReferenceSim>(&bytes[..len]).is_err(),
            "{len} bytes"
        );
    }
}

#[test]
fn a_checkpointed_mission_with_an_impossible_item_count_is_rejected() {
    let mission = survey_params().mission;
    let bytes = encode(&mission);
    // The count is the last field: a one-byte varint for 6 items.
    assert_eq!(bytes.last(), Some(&6));
    let with_count = |count: &[u8]| [&bytes[..bytes.len() - 1], count].concat();
    assert!(postcard::from_bytes::<Mission>(&with_count(&[0])).is_err());
    // 129 > MAX_MISSION_ITEMS.
    assert!(postcard::from_bytes::<Mission>(&with_count(&[0x81, 0x01])).is_err());
    // 7: the seventh slot is an unused placeholder without a position.
    assert!(postcard::from_bytes::<Mission>(&with_count(&[7])).is_err());
    let copy: Mission = decode(&with_count(&[6]));
    assert_eq!(format!("{copy:?}"), format!("{mission:?}"));
}

#[test]
fn a_checkpointed_schedule_is_its_rates_and_is_validated_again() {
    let schedule = Schedule::new(Rates::default()).unwrap();
    assert_eq!(encode(&schedule), encode(&Rates::default()));
    assert_eq!(round_trip(&schedule), schedule);
    let invalid = Rates {
        gps_hz: 3,
        ..Rates::default()
    };
    assert!(postcard::from_bytes::<Schedule>(&encode(&invalid)).is_err());
}

/// The lowest altitude [m] over `seconds` after replacing the position stage of the
/// checkpointed flight by a fresh one (`cold` marks it as a cold restart).
fn lowest_altitude_after_a_fresh_position_stage(cold: bool, seconds: usize) -> (f64, f64) {
    let mut sim = at_checkpoint().clone();
    let before = -sim.step().position.z;
    let mut fresh = PositionStage::new(survey_params().position);
    if cold {
        fresh.resume_cold();
    }
    *sim.stages_mut().position = fresh;
    let mut lowest = f64::INFINITY;
    for _ in 0..seconds * HZ {
        lowest = lowest.min(-sim.step().position.z);
    }
    (before, lowest)
}

#[test]
fn a_cold_restarted_position_stage_keeps_a_flying_vehicle_in_the_air() {
    let (before, lowest) = lowest_altitude_after_a_fresh_position_stage(true, 3);
    assert!(
        before - lowest < 1.0,
        "lost {:.2} m of altitude (from {before:.2} m)",
        before - lowest
    );
    // Without the cold-restart rule the fresh stage spools up for a takeoff: idle thrust.
    let (before, lowest) = lowest_altitude_after_a_fresh_position_stage(false, 3);
    assert!(
        before - lowest > 2.0,
        "a fresh stage did not drop the vehicle: the test cannot tell"
    );
}

#[test]
fn a_position_retune_replaces_the_gains_only() {
    use crate::stages::position::PositionStage;
    let params = survey_params();
    let mut stage = PositionStage::new(params.position);
    let before = *stage.control_params();
    let tuning = crate::stages::types::Tuning {
        revision: 1,
        position_p: before.gain_pos_p * 1.5,
        velocity_p: before.gain_vel_p * 0.5,
        velocity_i: before.gain_vel_i * 2.0,
        velocity_d: before.gain_vel_d,
        attitude: params.attitude.attitude,
        rate: params.attitude.rate,
        vel_xy_max: params.position.mission.vel_xy_max,
        cruise_speed: params.position.mission.cruise_speed,
    };
    stage.retune(&tuning);
    let after = *stage.control_params();
    assert_eq!(after.gain_pos_p, tuning.position_p);
    assert_eq!(after.gain_vel_p, tuning.velocity_p);
    assert_eq!(after.gain_vel_i, tuning.velocity_i);
    // Everything else (hover thrust, margins, conversion) stays as it was.
    assert_eq!(after.hover_thrust, before.hover_thrust);
    assert_eq!(after.lim_thr_xy_margin, before.lim_thr_xy_margin);
    assert_eq!(
        after.attitude_setpoint_conversion,
        before.attitude_setpoint_conversion
    );
}

#[test]
fn an_ekf_estimator_fits_a_checkpoint_and_flies_on_bit_for_bit() {
    let mut params = survey_params();
    params.estimator.estimator.filter = crate::estimation::EstimatorFilter::Ekf;
    let mut original = ReferenceSim::new(&params).unwrap();
    // GPS fusion starts after EKF2_REQ_GPS_H (10 s); then arming, takeoff and the mission.
    for _ in 0..25 * HZ {
        original.step();
    }
    let status = original.status().unwrap();
    assert!(
        status.armed && status.mode == FlightMode::Mission,
        "{status:?}"
    );
    let bytes = encode(original.stages_mut().estimator).len();
    eprintln!("ekf estimator checkpoint: {bytes} bytes");
    assert!(bytes <= MAX_STAGE_BYTES, "{bytes} bytes");
    let mut restored = original.clone();
    for step in 0..CONTINUE_S * HZ {
        if step < RESTORES {
            let s = restored.stages_mut();
            *s.estimator = round_trip(s.estimator);
        }
        let (expected, actual) = (original.step(), restored.step());
        assert_eq!(
            truth_bits(&actual),
            truth_bits(&expected),
            "{step} steps on"
        );
    }
}
