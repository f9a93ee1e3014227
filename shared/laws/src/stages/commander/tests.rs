//! One test per row of the flight-mode table, plus the stage's command handling.
#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a clamp's bound, a zero, a copy, a bit-identical replay); a tolerance would hide a changed result"
)]

use super::test_support::gcs;
use super::*;
use crate::estimation::{GlobalPosition, LocalPosition};
use crate::mission::{Horizontal, ItemKind, Mission, MissionItem};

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
fn losing_the_estimate_in_flight_for_com_pos_fs_delay_lands() {
    let lost = ModeConditions {
        estimate_valid: false,
        estimate_lost: true,
        ..c()
    };
    assert_eq!(next_mode(FlightMode::Mission, &lost), FlightMode::Land);
    assert_eq!(next_mode(FlightMode::Hold, &lost), FlightMode::Land);
    // Invalid, but not yet for the delay: the mission flies on.
    let invalid = ModeConditions {
        estimate_valid: false,
        ..c()
    };
    assert_eq!(
        next_mode(FlightMode::Mission, &invalid),
        FlightMode::Mission
    );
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
        resets: Default::default(),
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
        arming_check: ArmingCheck::Pass,
        offboard: None,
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
    ..OperatorCommand::NONE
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
fn a_failing_arming_check_blocks_the_arm_transition_forced_or_not() {
    for check in [
        ArmingCheck::OutputsNotConnected,
        ArmingCheck::OutputsRefused,
    ] {
        for force_arm in [false, true] {
            let blocked = ModeConditions {
                arm_request: true,
                force_arm,
                arming_check: check,
                ..c()
            };
            assert_eq!(
                next_mode(FlightMode::Standby, &blocked),
                FlightMode::Standby,
                "{check:?} force {force_arm}"
            );
            assert_eq!(arm_refusal(&blocked, true, force_arm), check.refusal());
        }
    }
    let passing = ModeConditions {
        arm_request: true,
        ..c()
    };
    assert_eq!(next_mode(FlightMode::Standby, &passing), FlightMode::Ready);
    assert_eq!(arm_refusal(&passing, true, false), None);
}

#[test]
fn every_failing_arming_check_has_its_own_named_refusal() {
    for check in ArmingCheck::ALL {
        match check.refusal() {
            None => assert_eq!(check, ArmingCheck::Pass),
            Some(r) => {
                assert_ne!(r, CommandResult::Pending);
                assert_eq!(r.reason(), check.reason(), "{check:?}");
            }
        }
    }
}

#[test]
fn a_launcher_arm_waits_for_the_outputs_and_a_ground_station_arm_is_refused_naming_them() {
    let mut cmd = commander();
    let blocked = |t: f64, command| CommanderInputs {
        arming_check: ArmingCheck::OutputsNotConnected,
        ..inputs(t, true, command)
    };
    cmd.step(&blocked(0.0, None));
    // The launcher's arm (not immediate) stays pending while the board is not connected.
    let out = cmd.step(&blocked(6.0, Some(ARM_START)));
    assert!(!out.status.armed && !out.status.armable);
    let out = cmd.step(&blocked(7.0, None));
    assert!(!out.status.armed);
    // A ground station's arm is answered at once, naming the check.
    let out = cmd.step(&blocked(7.1, Some(gcs(5, |c| c.arm = true))));
    assert!(!out.status.armed);
    assert_eq!(
        out.status.command.result,
        CommandResult::OutputsNotConnected
    );
    // A forced one too: insisting does not reach a board that is not there.
    let out = cmd.step(&blocked(
        7.2,
        Some(gcs(6, |c| {
            c.arm = true;
            c.force = true;
        })),
    ));
    assert!(!out.status.armed);
    assert_eq!(
        out.status.command.result,
        CommandResult::OutputsNotConnected
    );
    // The board answers: the pending launcher arm is served.
    let out = cmd.step(&inputs(7.3, true, None));
    assert!(
        out.status.armed,
        "the pending arm was not served once the check passed"
    );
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

// --- Ground-station commands: served in the step they arrive, or refused with a reason. ---

fn at(t_s: f64, position: Vec3, command: Option<OperatorCommand>) -> CommanderInputs {
    let mut i = inputs(t_s, true, command);
    i.local_position.value.position = position;
    if let Some(g) = i.global_position.as_mut() {
        g.value.alt = 400.0 - position.z;
    }
    i
}

#[test]
fn a_ground_station_arm_is_refused_with_the_reason_until_the_checks_pass() {
    let mut cmd = commander();
    let out = cmd.step(&inputs(0.0, false, Some(gcs(1, |c| c.arm = true))));
    assert!(!out.status.armed);
    assert_eq!(out.status.command.sequence, 1);
    assert_eq!(out.status.command.result, CommandResult::NoPosition);
    let out = cmd.step(&inputs(0.1, true, Some(gcs(2, |c| c.arm = true))));
    assert_eq!(out.status.command.result, CommandResult::NotSettled);
    // Refused, not left pending: the vehicle does not arm by itself once settled.
    let out = cmd.step(&inputs(6.0, true, None));
    assert!(!out.status.armed, "a refused arm was kept pending");
    let mut no_gps = inputs(6.1, true, Some(gcs(3, |c| c.arm = true)));
    if let Some(g) = no_gps.global_position.as_mut() {
        g.value.valid = false;
    }
    let out = cmd.step(&no_gps);
    assert_eq!(out.status.command.result, CommandResult::NoGlobalPosition);
    let out = cmd.step(&inputs(6.2, true, Some(gcs(4, |c| c.arm = true))));
    assert!(out.status.armed);
    assert_eq!(out.status.mode, FlightMode::Ready);
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    assert!(out.status.home.valid, "home is set at arming");
}

#[test]
fn a_forced_arm_skips_the_estimate_checks_but_not_the_supervision_check() {
    let mut cmd = commander();
    let out = cmd.step(&inputs(
        0.0,
        true,
        Some(gcs(1, |c| {
            c.arm = true;
            c.force = true;
        })),
    ));
    assert!(out.status.armed, "forced arm refused");
    let mut cmd = commander();
    let out = cmd.step(&CommanderInputs {
        supervision_lost: true,
        ..inputs(
            6.0,
            true,
            Some(gcs(1, |c| {
                c.arm = true;
                c.force = true;
            })),
        )
    });
    assert!(!out.status.armed);
    assert_eq!(out.status.command.result, CommandResult::SupervisionLost);
}

fn armed_commander() -> CommanderStage {
    let mut cmd = commander();
    cmd.step(&inputs(0.0, true, None));
    cmd.step(&inputs(6.0, true, Some(gcs(1, |c| c.arm = true))));
    assert_eq!(cmd.mode(), FlightMode::Ready);
    cmd
}

#[test]
fn takeoff_climbs_to_the_commanded_altitude_over_home_then_holds() {
    let mut cmd = armed_commander();
    let out = cmd.step(&inputs(
        6.1,
        true,
        Some(gcs(2, |c| {
            c.takeoff = true;
            c.takeoff_altitude = 7.0;
        })),
    ));
    assert_eq!(out.status.mode, FlightMode::Takeoff);
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    assert_eq!(out.setpoint.current.kind, SetpointKind::Takeoff);
    assert_eq!(out.setpoint.current.position.z, -7.0);
    let out = cmd.step(&at(8.0, Vec3::new(0.0, 0.0, -6.9), None));
    assert_eq!(out.status.mode, FlightMode::Hold);
    assert_eq!(out.setpoint.current.kind, SetpointKind::Loiter);
    assert_eq!(
        out.setpoint.current.position.z, -7.0,
        "holds the takeoff target"
    );
}

#[test]
fn a_takeoff_without_an_altitude_uses_mis_takeoff_alt_and_needs_an_armed_vehicle() {
    let mut cmd = commander();
    let out = cmd.step(&inputs(6.0, true, Some(gcs(1, |c| c.takeoff = true))));
    assert_eq!(out.status.command.result, CommandResult::NotArmed);
    let mut cmd = armed_commander();
    let out = cmd.step(&inputs(6.1, true, Some(gcs(2, |c| c.takeoff = true))));
    assert_eq!(out.setpoint.current.position.z, -2.5);
}

#[test]
fn land_return_and_hold_are_refused_on_the_ground() {
    let mut cmd = armed_commander();
    for (seq, f) in [
        (
            2,
            (|c: &mut OperatorCommand| c.land = true) as fn(&mut OperatorCommand),
        ),
        (3, |c| c.return_to_launch = true),
        (4, |c| c.hold = true),
    ] {
        let out = cmd.step(&inputs(6.1, true, Some(gcs(seq, f))));
        assert_eq!(out.status.command.result, CommandResult::OnGround);
        assert_eq!(out.status.mode, FlightMode::Ready);
    }
}

#[test]
fn return_to_launch_climbs_over_the_vehicle_then_flies_home() {
    let mut cmd = armed_commander();
    cmd.step(&inputs(6.1, true, Some(gcs(2, |c| c.start_mission = true))));
    assert_eq!(cmd.mode(), FlightMode::Mission);
    let away = Vec3::new(40.0, 0.0, -5.0);
    let out = cmd.step(&at(20.0, away, Some(gcs(3, |c| c.return_to_launch = true))));
    assert_eq!(out.status.mode, FlightMode::Return);
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    // Climb over the current position to RTL_RETURN_ALT first.
    assert_eq!(out.setpoint.current.position, Vec3::new(40.0, 0.0, -60.0));
    let out = cmd.step(&at(20.05, Vec3::new(40.0, 0.0, -60.0), None));
    assert_eq!(out.status.mode, FlightMode::Return);
    assert_eq!(out.setpoint.current.position, Vec3::new(0.0, 0.0, -60.0));
}

#[test]
fn hold_in_a_mission_holds_where_the_vehicle_is_and_mission_start_resumes() {
    let mut cmd = flying_to_the_waypoint();
    let here = Vec3::new(20.0, 0.0, -5.0);
    let out = cmd.step(&at(10.0, here, Some(gcs(2, |c| c.hold = true))));
    assert_eq!(out.status.mode, FlightMode::Hold);
    assert_eq!(out.setpoint.current.position, here);
    assert_eq!(out.setpoint.current.kind, SetpointKind::Loiter);
    let out = cmd.step(&at(12.0, here, Some(gcs(3, |c| c.start_mission = true))));
    assert_eq!(out.status.mode, FlightMode::Mission);
    assert_eq!(out.status.mission.current, 1, "resumes at the item it left");
    assert_eq!(out.setpoint.current.position.x, 50.0);
}

#[test]
fn a_mission_ending_with_return_to_launch_returns_then_completes_disarmed() {
    let mission = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 5.0),
        MissionItem::new(ItemKind::ReturnToLaunch, Horizontal::Here, f32::NAN),
    ])
    .unwrap();
    let mut cmd = CommanderStage::new(CommanderParams::default(), mission);
    cmd.step(&inputs(0.0, true, None));
    cmd.step(&inputs(6.0, true, Some(ARM_START)));
    let out = cmd.step(&at(8.0, Vec3::new(0.0, 0.0, -5.0), None));
    assert!(out.status.mission.finished);
    let out = cmd.step(&at(8.05, Vec3::new(0.0, 0.0, -5.0), None));
    assert_eq!(out.status.mode, FlightMode::Return);
    assert!(!out.status.mission_completed, "completed before landing");
    // Over home: lands at once.
    assert_eq!(out.setpoint.current.kind, SetpointKind::Land);
}

#[test]
fn a_forced_disarm_stops_the_motors_in_flight_and_an_unforced_one_is_refused() {
    let mut cmd = armed_commander();
    cmd.step(&inputs(6.1, true, Some(gcs(2, |c| c.start_mission = true))));
    let flying = Vec3::new(0.0, 0.0, -5.0);
    let mut i = at(7.0, flying, Some(gcs(3, |c| c.disarm = true)));
    i.local_position.value.velocity = Vec3::new(0.0, 0.0, -2.0);
    let out = cmd.step(&i);
    assert!(out.status.armed);
    assert_eq!(out.status.command.result, CommandResult::NotLanded);
    let mut i = at(
        7.1,
        flying,
        Some(gcs(4, |c| {
            c.disarm = true;
            c.force = true;
        })),
    );
    i.local_position.value.velocity = Vec3::new(0.0, 0.0, -2.0);
    let out = cmd.step(&i);
    assert!(!out.status.armed);
    assert_eq!(out.status.command.result, CommandResult::Accepted);
}

#[test]
fn set_current_refuses_an_item_that_does_not_exist() {
    let mut cmd = armed_commander();
    let out = cmd.step(&inputs(6.1, true, Some(gcs(2, |c| c.set_current = 5))));
    assert_eq!(out.status.command.result, CommandResult::NoSuchItem);
    let out = cmd.step(&inputs(6.2, true, Some(gcs(3, |c| c.set_current = 0))));
    assert_eq!(out.status.command.result, CommandResult::Accepted);
}

#[test]
fn a_mission_loaded_in_flight_is_flown_from_its_first_item_with_the_same_home() {
    let mut cmd = armed_commander();
    cmd.step(&inputs(6.1, true, Some(gcs(2, |c| c.start_mission = true))));
    cmd.step(&at(7.0, Vec3::new(0.0, 0.0, -5.0), None));
    let new = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 5.0),
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local {
                north: 0.0,
                east: 30.0,
            },
            8.0,
        ),
    ])
    .unwrap();
    cmd.load_mission(new, 7);
    let out = cmd.step(&at(7.1, Vec3::new(0.0, 0.0, -5.0), None));
    assert_eq!(out.status.mission_id, 7);
    assert_eq!(out.status.mode, FlightMode::Mission);
    assert_eq!(
        out.status.mission.current, 1,
        "the takeoff is skipped in the air"
    );
    // Altitudes stay above home (the ground), not above where the upload found the vehicle.
    assert_eq!(out.setpoint.current.position, Vec3::new(0.0, 30.0, -8.0));
}

#[test]
fn new_rows_of_the_table() {
    let m = |from, f: fn(&mut ModeConditions)| {
        let mut x = c();
        f(&mut x);
        next_mode(from, &x)
    };
    use FlightMode::*;
    assert_eq!(m(Ready, |x| x.takeoff_request = true), Takeoff);
    assert_eq!(m(Takeoff, |x| x.takeoff_reached = true), Hold);
    assert_eq!(m(Takeoff, |x| x.supervision_lost = true), Land);
    assert_eq!(m(Return, |x| x.supervision_lost = true), Land);
    assert_eq!(m(Takeoff, |x| x.estimate_lost = true), Land);
    assert_eq!(m(Return, |x| x.estimate_lost = true), Land);
    for from in [Mission, Hold, Takeoff, Land] {
        assert_eq!(m(from, |x| x.rtl_request = true), Return);
    }
    for from in [Mission, Takeoff, Return, Land] {
        assert_eq!(m(from, |x| x.hold_request = true), Hold);
    }
    for from in [Hold, Takeoff, Return, Land] {
        assert_eq!(m(from, |x| x.mission_start_request = true), Mission);
    }
    for from in [Mission, Hold, Land, Takeoff, Return] {
        assert_eq!(m(from, |x| x.force_disarm_request = true), Standby);
        assert_eq!(
            m(from, |x| x.disarm_request = true),
            from,
            "disarmed in flight"
        );
    }
    assert_eq!(
        m(Mission, |x| {
            x.mission_finished = true;
            x.mission_ends_with_rtl = true;
        }),
        Return
    );
    assert_eq!(m(Return, |x| x.landed_for_disarm_delay = true), Standby);
    assert_eq!(
        m(Standby, |x| {
            x.arm_request = true;
            x.preflight_ok = false;
            x.force_arm = true;
        }),
        Ready
    );
}

#[test]
fn home_follows_the_estimate_on_the_ground_and_armable_says_when_arming_would_pass() {
    let mut cmd = commander();
    let out = cmd.step(&at(0.0, Vec3::new(1.0, 0.0, 0.0), None));
    assert!(
        out.status.home.valid,
        "home before arming (PX4 sets it on a valid estimate)"
    );
    assert!(!out.status.armable, "armable before the settle time");
    let out = cmd.step(&at(6.0, Vec3::new(2.0, 0.0, 0.0), None));
    assert!(out.status.armable);
    assert_eq!(out.status.home.position.x, 2.0, "home follows the estimate");
    cmd.step(&at(
        6.1,
        Vec3::new(3.0, 0.0, 0.0),
        Some(gcs(1, |c| c.arm = true)),
    ));
    let out = cmd.step(&at(6.2, Vec3::new(9.0, 0.0, 0.0), None));
    assert_eq!(
        out.status.home.position.x, 3.0,
        "home stays where the vehicle armed"
    );
    assert!(!out.status.armable, "armed: nothing to arm");
}

#[test]
fn a_cleared_mission_cannot_be_started_and_a_new_one_can() {
    let mut cmd = armed_commander();
    cmd.clear_mission(3);
    let out = cmd.step(&inputs(6.1, true, Some(gcs(2, |c| c.start_mission = true))));
    assert_eq!(out.status.command.result, CommandResult::NoSuchItem);
    assert_eq!(out.status.mission.count, 0);
    assert_eq!(out.status.mission_id, 3);
    cmd.load_mission(
        Mission::new(&[MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 4.0)]).unwrap(),
        4,
    );
    let out = cmd.step(&inputs(6.2, true, Some(gcs(3, |c| c.start_mission = true))));
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    assert_eq!(out.status.mode, FlightMode::Mission);
    assert_eq!(out.status.mission.count, 1);
}

#[test]
fn a_mission_refused_by_validation_leaves_the_old_one_and_is_not_offered_again() {
    let mut cmd = commander();
    cmd.refuse_mission(5);
    assert_eq!(cmd.mission_id(), 5);
    let out = cmd.step(&inputs(0.0, true, None));
    assert_eq!(out.status.mission.count, 1, "the loaded mission stays");
    assert_eq!(out.status.mission_id, 0);
}

/// A commander flying a mission to 50 m north, at item 1 (the waypoint), 5 m up.
fn flying_to_the_waypoint() -> CommanderStage {
    let mission = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 5.0),
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local {
                north: 50.0,
                east: 0.0,
            },
            5.0,
        ),
    ])
    .unwrap();
    let mut cmd = CommanderStage::new(CommanderParams::default(), mission);
    cmd.step(&inputs(0.0, true, None));
    cmd.step(&inputs(6.0, true, Some(ARM_START)));
    let out = cmd.step(&at(7.0, Vec3::new(0.0, 0.0, -5.0), None));
    assert_eq!(out.status.mission.current, 1);
    cmd
}

#[test]
fn a_reposition_with_the_change_mode_flag_holds_at_its_point_at_its_speed() {
    let mut cmd = flying_to_the_waypoint();
    let here = Vec3::new(20.0, 0.0, -5.0);
    // 30 m east of the local origin, 12 m above home (400 m AMSL), facing south.
    let (lat, lon) = crate::geo::MapProjection::new(47.0, 8.0).reproject(0.0, 30.0);
    let go = gcs(2, |c| {
        c.reposition = true;
        c.hold = true;
        c.cruise_speed = 2.5;
        c.reposition_lat = lat;
        c.reposition_lon = lon;
        c.reposition_alt = 412.0;
        c.reposition_yaw = core::f32::consts::PI;
    });
    let out = cmd.step(&at(10.0, here, Some(go)));
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    assert_eq!(out.status.mode, FlightMode::Hold);
    let p = out.setpoint.current.position;
    assert!(p.x.abs() < 1e-3 && (p.y - 30.0).abs() < 1e-3, "{p}");
    assert!((p.z + 12.0).abs() < 1e-4, "{p}");
    assert_eq!(out.setpoint.current.yaw.abs(), core::f32::consts::PI);
    assert_eq!(out.setpoint.current.cruise_speed, 2.5);
    // It stays there in the steps after.
    let later = cmd.step(&at(10.5, here, None));
    assert_eq!(later.setpoint.current.position, p);
    assert_eq!(later.status.mode, FlightMode::Hold);
    // The mission's own speed is not the reposition's: continuing flies at the default.
    let out = cmd.step(&at(11.0, here, Some(gcs(3, |c| c.start_mission = true))));
    assert_eq!(out.status.mode, FlightMode::Mission);
    assert!(out.setpoint.current.cruise_speed.is_nan());
    // NaN coordinates: where the vehicle is, at its altitude.
    let out = cmd.step(&at(
        12.0,
        here,
        Some(gcs(4, |c| {
            c.reposition = true;
            c.hold = true;
        })),
    ));
    assert_eq!(out.status.mode, FlightMode::Hold);
    assert_eq!(out.setpoint.current.position, here);
}

#[test]
fn a_reposition_without_the_flag_moves_a_hold_only_and_none_is_taken_on_the_ground() {
    let mut cmd = flying_to_the_waypoint();
    let here = Vec3::new(20.0, 0.0, -5.0);
    let (lat, lon) = crate::geo::MapProjection::new(47.0, 8.0).reproject(10.0, 0.0);
    let nudge = |sequence| {
        gcs(sequence, |c| {
            c.reposition = true;
            c.reposition_lat = lat;
            c.reposition_lon = lon;
        })
    };
    let out = cmd.step(&at(10.0, here, Some(nudge(2))));
    assert_eq!(out.status.command.result, CommandResult::WrongMode);
    assert_eq!(out.status.mode, FlightMode::Mission, "nothing changed");
    cmd.step(&at(11.0, here, Some(gcs(3, |c| c.hold = true))));
    let out = cmd.step(&at(12.0, here, Some(nudge(4))));
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    assert!((out.setpoint.current.position.x - 10.0).abs() < 1e-3);
    // On the ground: refused.
    let mut cmd = armed_commander();
    let out = cmd.step(&inputs(
        6.5,
        true,
        Some(gcs(2, |c| {
            c.reposition = true;
            c.hold = true;
        })),
    ));
    assert_eq!(out.status.command.result, CommandResult::OnGround);
    assert_eq!(out.status.mode, FlightMode::Ready);
}

#[test]
fn a_speed_change_command_sets_the_missions_cruise_speed_and_zero_resets_it() {
    let mut cmd = flying_to_the_waypoint();
    let here = Vec3::new(5.0, 0.0, -5.0);
    let out = cmd.step(&at(8.0, here, Some(gcs(2, |c| c.cruise_speed = 3.0))));
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    assert_eq!(out.status.mode, FlightMode::Mission);
    assert_eq!(out.setpoint.current.cruise_speed, 3.0);
    let out = cmd.step(&at(9.0, here, Some(gcs(3, |c| c.cruise_speed = 0.0))));
    assert!(out.setpoint.current.cruise_speed.is_nan(), "MPC_XY_CRUISE");
    let out = cmd.step(&at(10.0, here, Some(gcs(4, |c| c.cruise_speed = -1.0))));
    assert_ne!(out.status.command.result, CommandResult::Accepted);
}
