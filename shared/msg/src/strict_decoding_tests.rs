//! Every payload that carries an enumeration as a byte decodes strictly: a byte that names no
//! value is an [`UnknownByte`] error naming what it should have been, never a default.

#![allow(
    clippy::unwrap_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

use super::*;
use rtflight_laws::math::Vec3;
use rtflight_laws::mission::{Horizontal, ItemKind, Mission, MissionItem};
use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
use rtflight_laws::model::{ImuSample, ImuSet};
use rtflight_laws::schedule::{Role, Topic};
use rtflight_laws::stages::{ArmingCheck, CommandResult, FlightMode, VehicleStatus as LawStatus};

fn unknown(what: &'static str, byte: u8) -> UnknownByte {
    UnknownByte { what, byte }
}

#[test]
fn a_vehicle_status_with_an_unknown_mode_or_command_result_is_refused() {
    let good = VehicleStatus::encode(
        Header::default(),
        &LawStatus {
            mode: FlightMode::Mission,
            ..LawStatus::default()
        },
    );
    assert_eq!(good.decode().unwrap().mode, FlightMode::Mission);
    let mut bad = good;
    bad.mode = FlightMode::COUNT as u8;
    assert_eq!(
        bad.decode().unwrap_err(),
        unknown("flight mode", FlightMode::COUNT as u8)
    );
    let mut bad = good;
    bad.command_result = CommandResult::COUNT as u8;
    assert_eq!(
        bad.decode().unwrap_err(),
        unknown("command result", CommandResult::COUNT as u8)
    );
}

#[test]
fn a_setpoint_triplet_with_an_unknown_kind_is_refused() {
    let good = PositionSetpoint::encode(Header::default(), &Default::default());
    assert!(good.decode().is_ok());
    let mut bad = good;
    bad.entries[2].kind = 5;
    assert_eq!(bad.decode().unwrap_err(), unknown("setpoint kind", 5));
}

#[test]
fn supervision_payloads_with_unknown_bytes_are_refused() {
    let mut state = SupervisorState::default();
    assert!(state.decode().is_ok());
    state.roles[Role::Mixer as usize].state = 5;
    assert_eq!(state.decode().unwrap_err(), unknown("supervision state", 5));
    assert_eq!(
        state.supervised(Role::Mixer),
        Err(unknown("supervision state", 5))
    );
    assert!(
        !state.any_given_up(),
        "an unknown state is not read as given up"
    );

    let mut event = FailsafeEvent {
        header: Header::default(),
        time_ns: 0,
        kind: FailsafeKind::InputStale as u8,
        topic: Topic::Imu as u8,
        engaged: true,
        reserved: [0; 5],
    };
    assert_eq!(event.stale_topic(), Ok(Some(Topic::Imu)));
    event.topic = u8::MAX;
    assert_eq!(event.stale_topic(), Ok(None));
    event.topic = Topic::COUNT as u8;
    assert_eq!(
        event.decode().unwrap_err(),
        unknown("topic", Topic::COUNT as u8)
    );
    event.topic = u8::MAX;
    event.kind = FailsafeKind::COUNT as u8;
    assert_eq!(
        event.decode().unwrap_err(),
        unknown("failsafe kind", FailsafeKind::COUNT as u8)
    );
    // Every IMU of the set goes over, and a count no set has is refused.
    let three = ImuSet::new(
        [0.1f32, 0.2, 0.3].map(|g| ImuSample {
            gyro: Vec3::new(g, -g, 0.0),
            accel: Vec3::new(0.0, g, -9.8),
        }),
        3,
    )
    .unwrap();
    let mut imu = Imu::encode(Header::default(), &three);
    assert_eq!(imu.decode(), Ok(three));
    let one = ImuSet::single(three.primary());
    assert_eq!(Imu::encode(Header::default(), &one).decode(), Ok(one));
    for count in [0, 4] {
        imu.count = count;
        assert_eq!(imu.decode().unwrap_err(), unknown("IMU count", count));
    }
    // The estimator's report carries the IMU vote; a health byte or a count it cannot have
    // is refused.
    let mut status_value = rtflight_laws::estimation::status::EstimatorStatus::default();
    status_value.imu_vote.count = 3;
    status_value.imu_vote.gyro_selected = 1;
    status_value.imu_vote.gyro_health[0] =
        Some(rtflight_laws::estimation::sensor_health::Unhealthy::Stale);
    status_value.imu_vote.gyro_inconsistency = [0.3, 0.01, 0.02];
    status_value.imu_vote.switches = [1, 0];
    let mut status = EstimatorStatus::encode(Header::default(), &status_value);
    assert_eq!(status.decode().unwrap().imu_vote, status_value.imu_vote);
    status.imu_health[2] = 7;
    assert_eq!(status.decode().unwrap_err(), unknown("sensor health", 7));
    status.imu_health[2] = 0;
    status.imu_count = 4;
    assert_eq!(status.decode().unwrap_err(), unknown("IMU count", 4));
    let mut request = SensorFaultRequest::new(FaultySensor::Gps, 0, Failure::Off, 0);
    assert!(request.decode().is_ok());
    request.sensor = 5;
    assert_eq!(request.decode().unwrap_err(), unknown("sensor", 5));
    request.sensor = 4;
    request.failure = 8;
    assert_eq!(request.decode().unwrap_err(), unknown("failure type", 8));

    let mut status = ProcessStatus::new(ProcessState::Running);
    assert_eq!(
        status.decode().unwrap().process_state(),
        Ok(ProcessState::Running)
    );
    status.state = 5;
    assert_eq!(status.decode().unwrap_err(), unknown("process state", 5));
}

#[test]
fn an_unknown_arming_check_is_refused_never_read_as_pass() {
    let bad = ArmingCheck::COUNT as u8;
    let mut beat = Heartbeat {
        header: Header::default(),
        steps_run: 0,
        first_output_wall_ns: 0,
        connections_generation: 0,
        arming_check: ArmingCheck::OutputsRefused as u8,
        reserved: [0; 7],
    };
    assert_eq!(beat.arming_check(), Ok(ArmingCheck::OutputsRefused));
    beat.arming_check = bad;
    assert_eq!(beat.decode().unwrap_err(), unknown("arming check", bad));

    let mut state = SupervisorState::default();
    assert_eq!(state.failing_arming_check(), None);
    state.roles[Role::Actuator as usize].arming_check = ArmingCheck::OutputsNotConnected as u8;
    assert_eq!(
        state.failing_arming_check(),
        Some((Role::Actuator, ArmingCheck::OutputsNotConnected))
    );
    state.roles[Role::Plant as usize].arming_check = bad;
    assert_eq!(state.decode().unwrap_err(), unknown("arming check", bad));
    let mut state = SupervisorState::default();
    state.roles[Role::Mixer as usize].standby_state = bad;
    assert_eq!(
        state.decode().unwrap_err(),
        unknown("supervision state", bad)
    );
}

#[test]
fn a_role_owes_each_step_from_both_replicas_once_its_standby_is_up() {
    let mut r = crate::RoleSupervision {
        pid: 10,
        state: Supervised::Up as u8,
        standby_state: Supervised::Down as u8,
        ..crate::RoleSupervision::default()
    };
    assert_eq!(r.running_pids(), [Some(10), None]);
    // A standby starting is not waited for; up, it is, from the step it joined at.
    r.standby_pid = 20;
    r.standby_state = Supervised::Starting as u8;
    assert_eq!(r.running_pids(), [Some(10), None]);
    r.standby_state = Supervised::Up as u8;
    r.standby_join_step = 400;
    assert_eq!(r.running_pids(), [Some(10), Some(20)]);
    assert!(!r.owes(20, 399) && r.owes(20, 400));
    assert!(r.owes(10, 0), "the current instance owes every step");
    // The current instance down: only the standby runs.
    r.state = Supervised::Down as u8;
    assert_eq!(r.running_pids(), [None, Some(20)]);
}

#[test]
fn a_fault_request_with_an_unknown_signal_or_role_is_refused_not_read_as_sigkill() {
    let mut value = StackHealthValue::default();
    value.kill_requests[Role::Attitude as usize] = Some(FaultSignal::Stop);
    let good = StackHealthMsg::encode(Header::default(), &value);
    assert_eq!(good.decode().unwrap(), value);
    let mut bad = good;
    bad.roles[Role::Attitude as usize].signal = 4;
    assert_eq!(bad.decode().unwrap_err(), unknown("fault signal", 4));

    let mut plan = GoCommand::new(10);
    plan.fault_count = 1;
    plan.faults[0] = PlannedFault {
        step: 5,
        role: Role::Mixer as u8,
        signal: FaultSignal::Segv as u8,
        reserved: [0; 6],
    };
    let good = Go::encode(Header::default(), &plan);
    assert_eq!(good.decode().unwrap().faults()[0].target(), Ok(Role::Mixer));
    let mut bad = good;
    bad.faults[0].role = Role::COUNT as u8;
    assert_eq!(
        bad.decode().unwrap_err(),
        unknown("role", Role::COUNT as u8)
    );
    let mut bad = good;
    bad.faults[0].signal = 200;
    assert_eq!(bad.decode().unwrap_err(), unknown("fault signal", 200));
}

#[test]
fn a_mission_plan_with_an_unknown_item_kind_is_refused_not_flown_as_a_waypoint() {
    let mission = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
        MissionItem::new(ItemKind::Land, Horizontal::Here, f32::NAN),
    ])
    .unwrap();
    let good = MissionPlan::new(1, &mission, &[]);
    assert!(good.decode().is_ok());
    let mut bad = good;
    bad.items[1].kind = 14;
    assert_eq!(bad.decode().unwrap_err(), unknown("mission item kind", 14));
    let e = bad.mission().unwrap_err();
    assert_eq!(
        e.to_string(),
        "item 2 field `kind`: 14 is not a mission item kind on the wire"
    );
    let mut bad = good;
    bad.items[1].relative_yaw = 2;
    assert!(bad.decode().is_err());
    let mut bad = good;
    bad.items[0].horizontal = 3;
    assert!(bad.decode().is_err());
    assert!(
        bad.mission()
            .unwrap_err()
            .to_string()
            .contains("`horizontal`")
    );
}

#[test]
fn a_checkpoint_of_an_unknown_role_is_refused() {
    let mut c = Box::new(Checkpoint {
        header: Header::default(),
        params_hash: 0,
        role: Role::Estimator as u8,
        reserved: [0; 3],
        len: 0,
        state: [0; MAX_CHECKPOINT_BYTES],
    });
    assert_eq!(c.stage_role(), Ok(Role::Estimator));
    c.role = 77;
    assert_eq!(c.decode().unwrap_err(), unknown("role", 77));
}

#[test]
fn an_offboard_setpoint_with_an_unknown_control_is_refused() {
    use rtflight_laws::mission::{OffboardControl, OffboardSetpoint as LawOffboard};
    let good = crate::OffboardSetpoint::encode(
        Header::default(),
        &LawOffboard {
            sequence: 9,
            ..LawOffboard::trajectory(
                rtflight_laws::math::Vec3::new(1.0, 2.0, -3.0),
                rtflight_laws::math::Vec3::new(f32::NAN, f32::NAN, f32::NAN),
                rtflight_laws::math::Vec3::new(f32::NAN, f32::NAN, f32::NAN),
                0.5,
                f32::NAN,
            )
        },
    );
    let back = good.decode().unwrap();
    assert_eq!(
        (back.sequence, back.control),
        (9, OffboardControl::Position)
    );
    assert!(back.velocity.x.is_nan() && back.yawspeed.is_nan());
    let mut bad = good;
    bad.control = OffboardControl::COUNT as u8;
    assert_eq!(
        bad.decode().unwrap_err(),
        unknown("offboard control", OffboardControl::COUNT as u8)
    );
}
