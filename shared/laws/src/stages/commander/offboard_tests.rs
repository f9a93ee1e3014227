//! Offboard mode: one test per row of the flight-mode table that enters or leaves it, and
//! the stage's judgement of the stream (COM_OF_LOSS_T, the ≥ 2 Hz proof of life) and of its
//! loss (a COM_FAIL_ACT_T hold, then COM_OBL_RC_ACT).

use super::test_support::{gcs, inputs_at};
use super::*;
use crate::mission::{Horizontal, ItemKind, Mission, MissionItem, OffboardLossAction};

fn c() -> ModeConditions {
    ModeConditions {
        estimate_valid: true,
        preflight_ok: true,
        ..ModeConditions::default()
    }
}

fn with(f: impl FnOnce(&mut ModeConditions)) -> ModeConditions {
    let mut c = c();
    f(&mut c);
    c
}

use FlightMode::{Hold, Land, Mission as MissionMode, Offboard, Ready, Return, Standby, Takeoff};

#[test]
fn offboard_is_entered_from_ready_only_with_a_live_stream_and_an_estimate() {
    let asked = |signal, estimate| {
        with(|c| {
            c.offboard_request = true;
            c.offboard_signal = signal;
            c.estimate_valid = estimate;
        })
    };
    assert_eq!(next_mode(Ready, &asked(true, true)), Offboard);
    assert_eq!(next_mode(Ready, &asked(false, true)), Ready);
    assert_eq!(next_mode(Ready, &asked(true, false)), Ready);
    assert_eq!(
        next_mode(Standby, &asked(true, true)),
        Standby,
        "never arms"
    );
}

#[test]
fn offboard_is_entered_from_every_flying_mode_with_a_live_stream() {
    for from in [MissionMode, Hold, Takeoff, Return, Land] {
        let asked = with(|c| {
            c.offboard_request = true;
            c.offboard_signal = true;
        });
        assert_eq!(next_mode(from, &asked), Offboard, "from {from}");
        let no_stream = with(|c| c.offboard_request = true);
        assert_eq!(
            next_mode(from, &no_stream),
            from,
            "from {from} without a stream"
        );
    }
}

#[test]
fn offboard_disarms_on_request_only_when_landed_or_forced() {
    let disarm = |landed| {
        with(|c| {
            c.disarm_request = true;
            c.landed = landed;
            c.offboard_signal = true;
        })
    };
    assert_eq!(next_mode(Offboard, &disarm(true)), Standby);
    assert_eq!(next_mode(Offboard, &disarm(false)), Offboard);
    let forced = with(|c| {
        c.force_disarm_request = true;
        c.offboard_signal = true;
    });
    assert_eq!(next_mode(Offboard, &forced), Standby);
}

#[test]
fn offboard_lands_when_supervision_or_the_estimate_is_lost() {
    let lost = with(|c| {
        c.supervision_lost = true;
        c.offboard_signal = true;
    });
    assert_eq!(next_mode(Offboard, &lost), Land);
    let no_estimate = with(|c| {
        c.estimate_valid = false;
        c.estimate_lost = true;
        c.offboard_signal = true;
    });
    assert_eq!(next_mode(Offboard, &no_estimate), Land);
}

#[test]
fn offboard_holds_when_the_stream_is_lost() {
    let lost = with(|c| c.offboard_lost = true);
    assert_eq!(next_mode(Offboard, &lost), Hold);
}

#[test]
fn offboard_is_left_by_the_operators_land_return_hold_and_mission() {
    let live = |f: fn(&mut ModeConditions)| {
        with(|c| {
            c.offboard_signal = true;
            f(c);
        })
    };
    assert_eq!(next_mode(Offboard, &live(|c| c.land_request = true)), Land);
    assert_eq!(next_mode(Offboard, &live(|c| c.rtl_request = true)), Return);
    assert_eq!(next_mode(Offboard, &live(|c| c.hold_request = true)), Hold);
    assert_eq!(
        next_mode(Offboard, &live(|c| c.mission_start_request = true)),
        MissionMode
    );
}

#[test]
fn the_hold_after_an_offboard_loss_ends_in_com_obl_rc_act() {
    let due = |a| with(|c| c.offboard_loss_due = Some(a));
    assert_eq!(next_mode(Hold, &due(OffboardLossAction::Land)), Land);
    assert_eq!(next_mode(Hold, &due(OffboardLossAction::Return)), Return);
    assert_eq!(next_mode(Hold, &due(OffboardLossAction::Disarm)), Standby);
    assert_eq!(next_mode(Hold, &c()), Hold);
}

#[test]
fn offboard_disarms_after_landing_only_once_it_has_flown() {
    let landed = with(|c| {
        c.offboard_signal = true;
        c.landed = true;
        c.landed_for_disarm_delay = true;
    });
    assert_eq!(
        next_mode(Offboard, &landed),
        Offboard,
        "armed on the ground, not yet flown"
    );
    let after = ModeConditions {
        landed_after_flight: true,
        ..landed
    };
    assert_eq!(next_mode(Offboard, &after), Standby);
}

// --- The stage: the stream, the switch, the loss. ---

/// One step at `t_s`, at `position`, with the newest offboard setpoint `stream` (its
/// sequence) and `command`.
fn step(
    cmd: &mut CommanderStage,
    t_s: f64,
    position: Vec3,
    stream: Option<u32>,
    command: Option<OperatorCommand>,
) -> CommanderOutputs {
    let t = (t_s * 1e9) as u64;
    let setpoint = stream.map(|n| {
        let sp = OffboardSetpoint::trajectory(
            Vec3::new(0.0, 0.0, -5.0),
            Vec3::new(f32::NAN, f32::NAN, f32::NAN),
            Vec3::new(f32::NAN, f32::NAN, f32::NAN),
            0.0,
            f32::NAN,
        );
        Sample::new(0, t, OffboardSetpoint { sequence: n, ..sp })
    });
    cmd.step(&inputs_at(t_s, position, Vec3::zeros(), command, setpoint))
}

fn commander(action: OffboardLossAction) -> CommanderStage {
    let mission =
        Mission::new(&[MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 5.0)]).unwrap();
    let params = CommanderParams {
        offboard: OffboardParams {
            loss_action: action,
            ..OffboardParams::default()
        },
        ..CommanderParams::default()
    };
    CommanderStage::new(params, mission)
}

const GROUND: Vec3 = Vec3::new(0.0, 0.0, 0.0);
const UP: Vec3 = Vec3::new(0.0, 0.0, -5.0);

/// Armed on the ground at 6 s, streaming at 10 Hz from 5 s, switched to Offboard at 6.1 s,
/// flying at 5 m from 7 s to 10 s.
fn flying_offboard(action: OffboardLossAction) -> (CommanderStage, u32) {
    let mut cmd = commander(action);
    let mut n = 0;
    step(&mut cmd, 0.0, GROUND, None, None);
    for i in 0..10 {
        n += 1;
        step(&mut cmd, 5.0 + f64::from(i) * 0.1, GROUND, Some(n), None);
    }
    let out = step(
        &mut cmd,
        6.0,
        GROUND,
        Some(n),
        Some(gcs(1, |c| c.arm = true)),
    );
    assert_eq!(out.status.mode, FlightMode::Ready);
    n += 1;
    let out = step(
        &mut cmd,
        6.1,
        GROUND,
        Some(n),
        Some(gcs(2, |c| c.offboard = true)),
    );
    assert_eq!(out.status.mode, FlightMode::Offboard);
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    for i in 0..30 {
        n += 1;
        let out = step(&mut cmd, 7.0 + f64::from(i) * 0.1, UP, Some(n), None);
        assert_eq!(out.status.mode, FlightMode::Offboard);
    }
    (cmd, n)
}

#[test]
fn the_switch_is_refused_without_a_fresh_setpoint_or_an_armed_vehicle_and_says_why() {
    let mut cmd = commander(OffboardLossAction::Land);
    step(&mut cmd, 0.0, GROUND, None, None);
    let out = step(
        &mut cmd,
        6.0,
        GROUND,
        None,
        Some(gcs(1, |c| c.offboard = true)),
    );
    assert_eq!(out.status.command.result, CommandResult::NotArmed);
    step(&mut cmd, 6.1, GROUND, None, Some(gcs(2, |c| c.arm = true)));
    let out = step(
        &mut cmd,
        6.2,
        GROUND,
        None,
        Some(gcs(3, |c| c.offboard = true)),
    );
    assert_eq!(out.status.command.result, CommandResult::NoOffboardSignal);
    assert_eq!(out.status.mode, FlightMode::Ready);
    // A setpoint 0.6 s old is not a stream flowing at 2 Hz; a fresh one is.
    step(&mut cmd, 6.3, GROUND, Some(1), None);
    let out = step(
        &mut cmd,
        6.9,
        GROUND,
        Some(1),
        Some(gcs(4, |c| c.offboard = true)),
    );
    assert_eq!(out.status.command.result, CommandResult::NoOffboardSignal);
    step(&mut cmd, 7.3, GROUND, Some(2), None);
    let out = step(
        &mut cmd,
        7.4,
        GROUND,
        Some(2),
        Some(gcs(5, |c| c.offboard = true)),
    );
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    assert_eq!(out.status.mode, FlightMode::Offboard);
}

#[test]
fn a_lost_stream_holds_for_com_fail_act_t_then_lands_with_the_failsafe_flag() {
    let (mut cmd, n) = flying_offboard(OffboardLossAction::Land);
    // The last setpoint came at 9.9 s: still alive at 10.9 s, lost after.
    let out = step(&mut cmd, 10.9, UP, Some(n), None);
    assert_eq!(out.status.mode, FlightMode::Offboard);
    let out = step(&mut cmd, 11.0, UP, Some(n), None);
    assert_eq!(out.status.mode, FlightMode::Hold);
    assert!(out.status.failsafe);
    assert_eq!(out.setpoint.current.position, UP, "holds where it is");
    let out = step(&mut cmd, 15.9, UP, Some(n), None);
    assert_eq!(out.status.mode, FlightMode::Hold, "COM_FAIL_ACT_T is 5 s");
    let out = step(&mut cmd, 16.0, UP, Some(n), None);
    assert_eq!(out.status.mode, FlightMode::Land);
    assert!(out.status.failsafe);
    // A stream that comes back does not take the vehicle back (PX4: a new switch is needed).
    let out = step(&mut cmd, 16.1, UP, Some(n + 1), None);
    assert_eq!(out.status.mode, FlightMode::Land);
}

#[test]
fn the_loss_action_is_com_obl_rc_act_return_hold_or_disarm() {
    for (action, mode) in [
        (OffboardLossAction::Return, FlightMode::Return),
        (OffboardLossAction::Hold, FlightMode::Hold),
        (OffboardLossAction::Disarm, FlightMode::Standby),
    ] {
        let (mut cmd, n) = flying_offboard(action);
        step(&mut cmd, 11.0, UP, Some(n), None);
        let out = step(&mut cmd, 16.0, UP, Some(n), None);
        assert_eq!(out.status.mode, mode, "{action}");
        let out = step(&mut cmd, 30.0, UP, Some(n), None);
        assert_eq!(out.status.mode, mode, "{action}, later");
    }
}

#[test]
fn an_operator_who_takes_over_during_the_hold_cancels_the_loss_action() {
    let (mut cmd, n) = flying_offboard(OffboardLossAction::Land);
    step(&mut cmd, 11.0, UP, Some(n), None);
    let out = step(&mut cmd, 12.0, UP, Some(n), Some(gcs(3, |c| c.hold = true)));
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    let out = step(&mut cmd, 20.0, UP, Some(n), None);
    assert_eq!(
        out.status.mode,
        FlightMode::Hold,
        "the operator's hold stays"
    );
    assert!(!out.status.failsafe, "the operator took over");
}

#[test]
fn landing_in_offboard_disarms_after_com_disarm_land_once_flown() {
    let (mut cmd, mut n) = flying_offboard(OffboardLossAction::Land);
    // Down on the ground, the stream still flowing: the land detector needs its time,
    // then COM_DISARM_LAND (2 s).
    let mut t = 10.0;
    let mut disarmed_at = None;
    while t < 20.0 && disarmed_at.is_none() {
        n += 1;
        let out = step(&mut cmd, t, GROUND, Some(n), None);
        if !out.status.armed {
            disarmed_at = Some(t);
        }
        t += 0.1;
    }
    let at = disarmed_at.expect("never disarmed after landing in offboard");
    assert!(at > 12.0, "disarmed at {at} s, before COM_DISARM_LAND");
}

#[test]
fn in_offboard_the_triplet_holds_the_entry_point_for_a_position_loop_without_a_setpoint() {
    let (mut cmd, n) = flying_offboard(OffboardLossAction::Land);
    let out = step(&mut cmd, 10.0, UP, Some(n), None);
    assert_eq!(out.setpoint.current.kind, SetpointKind::Loiter);
    assert_eq!(
        out.setpoint.current.position, GROUND,
        "where offboard was entered"
    );
}
