//! One test per row of the flight-mode table, plus the stage's command handling.

use super::*;
use crate::estimation::{GlobalPosition, LocalPosition};
use crate::mission::{Horizontal, ItemKind, MissionItem};

fn c() -> ModeConditions {
    ModeConditions {
        estimate_valid: true,
        preflight_ok: true,
        ..ModeConditions::default()
    }
}

#[test]
fn standby_arms_on_request_only_when_preflight_checks_pass() {
    assert_eq!(
        next_mode(
            FlightMode::Standby,
            &ModeConditions {
                arm_request: true,
                ..c()
            }
        ),
        FlightMode::Ready
    );
    let not_ready = ModeConditions {
        arm_request: true,
        preflight_ok: false,
        ..c()
    };
    assert_eq!(
        next_mode(FlightMode::Standby, &not_ready),
        FlightMode::Standby
    );
    assert_eq!(next_mode(FlightMode::Standby, &c()), FlightMode::Standby);
}

#[test]
fn ready_starts_the_mission_or_disarms() {
    assert_eq!(
        next_mode(
            FlightMode::Ready,
            &ModeConditions {
                mission_start_request: true,
                ..c()
            }
        ),
        FlightMode::Mission
    );
    assert_eq!(
        next_mode(
            FlightMode::Ready,
            &ModeConditions {
                disarm_request: true,
                ..c()
            }
        ),
        FlightMode::Standby
    );
    assert_eq!(
        next_mode(
            FlightMode::Ready,
            &ModeConditions {
                preflight_timeout: true,
                ..c()
            }
        ),
        FlightMode::Standby
    );
    let no_estimate = ModeConditions {
        mission_start_request: true,
        estimate_valid: false,
        ..c()
    };
    assert_eq!(
        next_mode(FlightMode::Ready, &no_estimate),
        FlightMode::Ready
    );
}

#[test]
fn disarm_in_the_air_is_refused() {
    for mode in [FlightMode::Mission, FlightMode::Hold, FlightMode::Land] {
        assert_eq!(
            next_mode(
                mode,
                &ModeConditions {
                    disarm_request: true,
                    ..c()
                }
            ),
            mode
        );
        let landed = ModeConditions {
            disarm_request: true,
            landed: true,
            ..c()
        };
        assert_eq!(next_mode(mode, &landed), FlightMode::Standby);
    }
}

#[test]
fn losing_the_estimate_in_flight_lands() {
    let lost = ModeConditions {
        estimate_valid: false,
        ..c()
    };
    assert_eq!(next_mode(FlightMode::Mission, &lost), FlightMode::Land);
    assert_eq!(next_mode(FlightMode::Hold, &lost), FlightMode::Land);
}

#[test]
fn land_request_lands_from_mission_and_hold() {
    let land = ModeConditions {
        land_request: true,
        ..c()
    };
    assert_eq!(next_mode(FlightMode::Mission, &land), FlightMode::Land);
    assert_eq!(next_mode(FlightMode::Hold, &land), FlightMode::Land);
}

#[test]
fn finished_mission_holds_or_disarms_after_landing() {
    let done = ModeConditions {
        mission_finished: true,
        ..c()
    };
    assert_eq!(next_mode(FlightMode::Mission, &done), FlightMode::Hold);
    let landing = ModeConditions {
        mission_ends_with_land: true,
        ..done
    };
    assert_eq!(
        next_mode(FlightMode::Mission, &landing),
        FlightMode::Mission
    );
    let landed = ModeConditions {
        landed_for_disarm_delay: true,
        landed: true,
        ..landing
    };
    assert_eq!(next_mode(FlightMode::Mission, &landed), FlightMode::Standby);
}

#[test]
fn land_mode_disarms_after_the_landed_delay() {
    assert_eq!(next_mode(FlightMode::Land, &c()), FlightMode::Land);
    let landed = ModeConditions {
        landed: true,
        landed_for_disarm_delay: true,
        ..c()
    };
    assert_eq!(next_mode(FlightMode::Land, &landed), FlightMode::Standby);
}

fn local_position(valid: bool) -> LocalPosition {
    LocalPosition {
        position: Vec3::zeros(),
        velocity: Vec3::zeros(),
        acceleration: Vec3::zeros(),
        heading: 0.0,
        xy_valid: valid,
        z_valid: valid,
        v_xy_valid: valid,
        v_z_valid: valid,
        ref_lat: 47.0,
        ref_lon: 8.0,
        ref_alt: 400.0,
    }
}

fn inputs(t_s: f64, valid: bool, command: Option<OperatorCommand>) -> CommanderInputs {
    let t = (t_s * 1e9) as u64;
    CommanderInputs {
        local_position: Sample::new(0, t, local_position(valid)),
        global_position: Some(Sample::new(
            0,
            t,
            GlobalPosition {
                lat: 47.0,
                lon: 8.0,
                alt: 400.0,
                valid,
            },
        )),
        attitude_setpoint: None,
        command,
        supervision_lost: false,
    }
}

fn commander() -> CommanderStage {
    let mission =
        Mission::new(&[MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 5.0)]).unwrap();
    CommanderStage::new(CommanderParams::default(), mission)
}

const ARM_START: OperatorCommand = OperatorCommand {
    sequence: 1,
    arm: true,
    start_mission: true,
    land: false,
    disarm: false,
};

#[test]
fn arm_request_waits_for_the_settle_time_then_arms_and_starts() {
    let mut cmd = commander();
    let out = cmd.step(&inputs(0.0, true, Some(ARM_START)));
    assert!(!out.status.armed, "armed before the estimate settled");
    let out = cmd.step(&inputs(4.9, true, Some(ARM_START)));
    assert!(!out.status.armed);
    let out = cmd.step(&inputs(5.0, true, Some(ARM_START)));
    assert!(out.status.armed);
    assert_eq!(out.status.mode, FlightMode::Mission);
    assert_eq!(out.setpoint.current.kind, SetpointKind::Takeoff);
}

#[test]
fn a_repeated_command_sequence_is_not_applied_twice() {
    let mut cmd = commander();
    cmd.step(&inputs(0.0, true, None));
    cmd.step(&inputs(6.0, true, Some(ARM_START)));
    assert_eq!(cmd.mode(), FlightMode::Mission);
    // Landed for long enough while still in mission would disarm only after the mission
    // ends; a stale copy of the same arm command must not re-arm after a disarm either.
    let disarm = OperatorCommand {
        sequence: 2,
        disarm: true,
        ..OperatorCommand::default()
    };
    cmd.step(&inputs(6.1, true, Some(disarm)));
    cmd.step(&inputs(8.0, true, Some(disarm)));
    assert_eq!(
        cmd.mode(),
        FlightMode::Standby,
        "landed vehicle disarms on request"
    );
    cmd.step(&inputs(9.0, true, Some(ARM_START)));
    assert_eq!(cmd.mode(), FlightMode::Standby, "old command re-applied");
}

#[test]
fn invalid_estimate_prevents_arming() {
    let mut cmd = commander();
    for i in 0..200 {
        let out = cmd.step(&inputs(f64::from(i) * 0.05, false, Some(ARM_START)));
        assert!(!out.status.armed);
    }
}

#[test]
fn a_lost_supervision_lands_a_flying_vehicle() {
    let lost = ModeConditions {
        supervision_lost: true,
        ..c()
    };
    assert_eq!(next_mode(FlightMode::Mission, &lost), FlightMode::Land);
    assert_eq!(next_mode(FlightMode::Hold, &lost), FlightMode::Land);
    assert_eq!(next_mode(FlightMode::Land, &lost), FlightMode::Land);
}

#[test]
fn a_lost_supervision_disarms_on_the_ground_and_refuses_to_arm() {
    let lost = ModeConditions {
        supervision_lost: true,
        arm_request: true,
        ..c()
    };
    assert_eq!(next_mode(FlightMode::Ready, &lost), FlightMode::Standby);
    assert_eq!(next_mode(FlightMode::Standby, &lost), FlightMode::Standby);
}

#[test]
fn the_stage_lands_with_the_failsafe_flag_when_supervision_is_lost_in_flight() {
    let mut cmd = commander();
    cmd.step(&inputs(0.0, true, None));
    cmd.step(&inputs(6.0, true, Some(ARM_START)));
    assert_eq!(cmd.mode(), FlightMode::Mission);
    let out = cmd.step(&CommanderInputs {
        supervision_lost: true,
        ..inputs(6.1, true, Some(ARM_START))
    });
    assert_eq!(out.status.mode, FlightMode::Land);
    assert!(out.status.failsafe && out.status.armed);
    assert_eq!(out.setpoint.current.kind, SetpointKind::Land);
}

#[test]
fn a_cold_restart_keeps_the_vehicle_armed_in_its_mode_at_its_mission_item() {
    let mission = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 5.0),
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local {
                north: 10.0,
                east: 0.0,
            },
            5.0,
        ),
    ])
    .unwrap();
    let mut cmd = CommanderStage::new(CommanderParams::default(), mission);
    cmd.resume_cold(FlightMode::Mission, false, 1, 1);
    let out = cmd.step(&inputs(100.0, true, Some(ARM_START)));
    assert!(out.status.armed, "a restart never disarms a flying vehicle");
    assert_eq!(out.status.mode, FlightMode::Mission);
    assert_eq!(out.status.mission.current, 1);
    assert_eq!(out.setpoint.current.kind, SetpointKind::Position);
    // In land mode it lands where the vehicle is, not at the origin.
    let mut cmd = commander();
    cmd.resume_cold(FlightMode::Land, true, 0, 0);
    let mut lp_inputs = inputs(100.0, true, None);
    lp_inputs.local_position.value.position = Vec3::new(3.0, 4.0, -6.0);
    let out = cmd.step(&lp_inputs);
    assert!(out.status.armed && out.status.failsafe);
    assert_eq!(out.setpoint.current.position.x, 3.0);
    assert_eq!(out.setpoint.current.position.y, 4.0);
}

#[test]
fn a_cold_restart_takes_home_altitude_from_the_estimate_so_global_items_are_reached() {
    // Home (the local origin) at 400 m AMSL; the vehicle at 10 m above it, over a lat/lon
    // waypoint at 10 m: a cold-restarted commander must find it reached.
    let mission = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Global {
                lat: 47.0,
                lon: 8.0,
            },
            10.0,
        ),
        MissionItem::new(ItemKind::Land, Horizontal::Here, f32::NAN),
    ])
    .unwrap();
    let mut cmd = CommanderStage::new(CommanderParams::default(), mission);
    cmd.resume_cold(FlightMode::Mission, false, 1, 1);
    let mut i = inputs(100.0, true, None);
    i.local_position.value.position = Vec3::new(0.0, 0.0, -10.0);
    if let Some(g) = i.global_position.as_mut() {
        g.value.alt = 410.0;
    }
    let out = cmd.step(&i);
    assert_eq!(
        out.status.mission.current, 2,
        "the waypoint under the vehicle was not reached"
    );
    assert_eq!(out.setpoint.current.kind, SetpointKind::Land);
}
