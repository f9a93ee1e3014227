//! The geofence in the commander: one test per row of the flight-mode table a breach takes
//! (GF_ACTION from each mode it applies to), and the stage's checks: arming outside the
//! fence, a mission that leaves it, a reposition out of it, the hold point of a breach,
//! Return's rally points and its altitude under GF_MAX_VER_DIST, and the checkpoint.

#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a difference of stored altitudes, a copy, a clamp's bound); a tolerance would hide a changed result"
)]
use super::test_support::{gcs, inputs_at};
use super::*;
use crate::geo::MapProjection;
use crate::mission::geofence::{RallyPoint, RegionKind};
use crate::mission::{Horizontal, ItemKind, Mission, MissionItem};

use FlightMode::{Hold, Land, Mission as MissionMode, Offboard, Return, Takeoff};
use GeofenceAction as Fence;

fn breach(action: GeofenceAction) -> ModeConditions {
    ModeConditions {
        estimate_valid: true,
        preflight_ok: true,
        fence_breach: Some(action),
        ..ModeConditions::default()
    }
}

#[test]
fn a_breach_takes_gf_action_from_mission_takeoff_and_offboard() {
    for from in [MissionMode, Takeoff, Offboard] {
        assert_eq!(next_mode(from, &breach(Fence::Hold)), Hold, "from {from}");
        assert_eq!(
            next_mode(from, &breach(Fence::Return)),
            Return,
            "from {from}"
        );
        assert_eq!(next_mode(from, &breach(Fence::Land)), Land, "from {from}");
    }
}

#[test]
fn a_breach_in_hold_returns_or_lands_and_return_and_land_are_left_alone() {
    assert_eq!(next_mode(Hold, &breach(Fence::Hold)), Hold);
    assert_eq!(next_mode(Hold, &breach(Fence::Return)), Return);
    assert_eq!(next_mode(Hold, &breach(Fence::Land)), Land);
    for action in [Fence::Hold, Fence::Return, Fence::Land] {
        assert_eq!(next_mode(Return, &breach(action)), Return);
        assert_eq!(next_mode(Land, &breach(action)), Land);
    }
}

#[test]
fn the_operators_land_and_return_come_before_a_breach_and_a_hold_request_does_not() {
    let mut c = breach(Fence::Hold);
    c.land_request = true;
    assert_eq!(next_mode(MissionMode, &c), Land);
    let mut c = breach(Fence::Land);
    c.rtl_request = true;
    assert_eq!(next_mode(MissionMode, &c), Return);
    let mut c = breach(Fence::Return);
    c.hold_request = true;
    assert_eq!(next_mode(MissionMode, &c), Return);
}

const REF: (f64, f64) = (47.0, 8.0);

fn geo(north: f64, east: f64) -> GeoPoint {
    let (lat, lon) = MapProjection::new(REF.0, REF.1).reproject(north, east);
    GeoPoint::new(lat, lon)
}

/// An inclusion square of side 100 m about the origin.
fn square_fence() -> Geofence {
    let mut fence = Geofence::EMPTY;
    fence
        .push_polygon(
            true,
            &[
                geo(50.0, -50.0),
                geo(50.0, 50.0),
                geo(-50.0, 50.0),
                geo(-50.0, -50.0),
            ],
        )
        .unwrap();
    fence
}

/// Takeoff to 10 m, then 200 m north: leaves the square at its second item.
fn northward() -> Mission {
    Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local {
                north: 200.0,
                east: 0.0,
            },
            10.0,
        ),
    ])
    .unwrap()
}

fn commander(action: GeofenceAction, mission: Mission) -> CommanderStage {
    let params = CommanderParams {
        geofence: GeofenceParams {
            action,
            ..GeofenceParams::default()
        },
        ..CommanderParams::default()
    };
    let mut cmd = CommanderStage::new(params, mission);
    cmd.load_fence(square_fence(), RallyPoints::EMPTY, 3);
    cmd
}

/// One step at `t_s`, at `position` moving at `velocity`, with `command`.
fn step(
    cmd: &mut CommanderStage,
    t_s: f64,
    position: Vec3,
    velocity: Vec3,
    command: Option<OperatorCommand>,
) -> CommanderOutputs {
    cmd.step(&inputs_at(t_s, position, velocity, command, None))
}

const STILL: Vec3 = Vec3::new(0.0, 0.0, 0.0);

/// Settled on the ground at the origin, then armed at 6 s (home there).
fn armed(cmd: &mut CommanderStage) {
    step(cmd, 0.0, STILL, STILL, None);
    let out = step(cmd, 6.0, STILL, STILL, Some(gcs(1, |c| c.arm = true)));
    assert_eq!(out.status.mode, FlightMode::Ready);
}

/// Hovering at 10 m over the origin in Hold from 7 s to 10 s, then (from 10 s) flying north at
/// 5 m/s in Mission mode until the step after which `until` returns true (or 20 s).
fn fly_north(
    cmd: &mut CommanderStage,
    until: impl Fn(&CommanderOutputs) -> bool,
) -> (CommanderOutputs, Vec3) {
    let up = Vec3::new(0.0, 0.0, -10.0);
    let out = step(cmd, 6.1, STILL, STILL, Some(gcs(2, |c| c.takeoff = true)));
    assert_eq!(out.status.mode, Takeoff);
    for i in 0..30 {
        step(cmd, 7.0 + f64::from(i) * 0.1, up, STILL, None);
    }
    let out = step(
        cmd,
        10.0,
        up,
        STILL,
        Some(gcs(3, |c| c.start_mission = true)),
    );
    assert_eq!(
        out.status.command.result,
        CommandResult::Accepted,
        "{out:?}"
    );
    let mut position = up;
    for i in 1..=200 {
        position.x = 0.25 * i as f32;
        let out = step(
            cmd,
            10.0 + 0.05 * f64::from(i),
            position,
            Vec3::new(5.0, 0.0, 0.0),
            None,
        );
        if until(&out) {
            return (out, position);
        }
    }
    panic!("never happened")
}

/// A mission inside the square: takeoff, 40 m north.
fn inside() -> Mission {
    Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local {
                north: 40.0,
                east: 0.0,
            },
            10.0,
        ),
    ])
    .unwrap()
}

#[test]
fn a_vehicle_racing_at_the_fence_holds_inside_it_short_of_the_edge_with_the_failsafe_flag() {
    let mut cmd = commander(Fence::Hold, inside());
    armed(&mut cmd);
    // The mission is inside; the vehicle is flown past it (a stale mission, a gust).
    let (out, position) = fly_north(&mut cmd, |o| o.status.mode == Hold);
    assert!(out.status.failsafe);
    assert!(out.status.geofence.fence && !out.status.geofence.altitude);
    // Predicted: the breach comes before the edge (50 m), and the hold is inside it.
    assert!(position.x < 50.0, "breached at {position:?}");
    let hold = out.setpoint.current.position;
    assert!(
        hold.x > position.x && hold.x < 50.0,
        "hold {hold:?} from {position:?}"
    );
    assert!(square_fence().contains(&geo(f64::from(hold.x), f64::from(hold.y))));
    // While the breach lasts, neither the mission nor offboard flies it back out.
    let next = position + Vec3::new(0.25, 0.0, 0.0);
    let out = step(
        &mut cmd,
        30.0,
        next,
        Vec3::new(5.0, 0.0, 0.0),
        Some(gcs(9, |c| c.start_mission = true)),
    );
    assert_eq!(out.status.command.result, CommandResult::OutsideFence);
    assert_eq!(out.status.mode, Hold);
    // Stopped inside: the breach is over.
    let out = step(&mut cmd, 31.0, hold, STILL, None);
    assert!(!out.status.geofence.any());
    assert_eq!(out.status.fence_id, 3);
}

#[test]
fn gf_action_return_and_land_fly_their_modes_and_warning_only_reports() {
    for (action, mode) in [(Fence::Return, Return), (Fence::Land, Land)] {
        let mut cmd = commander(action, inside());
        armed(&mut cmd);
        let (out, _) = fly_north(&mut cmd, |o| o.status.mode != MissionMode);
        assert_eq!(out.status.mode, mode);
        assert!(out.status.failsafe);
    }
    let mut cmd = commander(Fence::Warning, inside());
    armed(&mut cmd);
    let (out, position) = fly_north(&mut cmd, |o| o.status.geofence.fence);
    assert_eq!(out.status.mode, MissionMode);
    assert!(!out.status.failsafe);
    assert!(position.x < 50.0);
}

#[test]
fn arming_outside_the_fence_is_refused_unless_the_fence_is_off() {
    for (action, result) in [
        (Fence::Hold, CommandResult::OutsideFence),
        (Fence::None, CommandResult::Accepted),
    ] {
        let mut cmd = commander(action, inside());
        let outside = Vec3::new(60.0, 0.0, 0.0);
        step(&mut cmd, 0.0, outside, STILL, None);
        let out = step(
            &mut cmd,
            6.0,
            outside,
            STILL,
            Some(gcs(1, |c| c.arm = true)),
        );
        assert_eq!(out.status.command.result, result, "GF_ACTION {action}");
        assert_eq!(out.status.armable, result == CommandResult::Accepted);
    }
}

#[test]
fn a_mission_that_leaves_the_fence_does_not_start_and_the_vehicle_stays_ready() {
    let mut cmd = commander(Fence::Hold, northward());
    armed(&mut cmd);
    let out = step(
        &mut cmd,
        6.1,
        STILL,
        STILL,
        Some(gcs(2, |c| c.start_mission = true)),
    );
    assert_eq!(
        out.status.command.result,
        CommandResult::MissionOutsideFence
    );
    assert_eq!(out.status.mode, FlightMode::Ready);
    // Without the fence the same mission starts.
    cmd.load_fence(Geofence::EMPTY, RallyPoints::EMPTY, 4);
    let out = step(
        &mut cmd,
        6.2,
        STILL,
        STILL,
        Some(gcs(3, |c| c.start_mission = true)),
    );
    assert_eq!(out.status.command.result, CommandResult::Accepted);
}

#[test]
fn a_reposition_outside_the_fence_is_refused_and_the_hold_point_stays() {
    let mut cmd = commander(Fence::Hold, inside());
    armed(&mut cmd);
    let up = Vec3::new(0.0, 0.0, -10.0);
    step(
        &mut cmd,
        6.1,
        STILL,
        STILL,
        Some(gcs(2, |c| c.takeoff = true)),
    );
    for i in 0..30 {
        step(&mut cmd, 7.0 + f64::from(i) * 0.1, up, STILL, None);
    }
    let to = |n: f64| {
        let p = geo(n, 0.0);
        move |c: &mut OperatorCommand| {
            c.reposition = true;
            c.hold = true;
            c.reposition_lat = p.lat;
            c.reposition_lon = p.lon;
            c.reposition_alt = f32::NAN;
            c.reposition_yaw = f32::NAN;
        }
    };
    let out = step(&mut cmd, 10.0, up, STILL, Some(gcs(3, to(80.0))));
    assert_eq!(out.status.command.result, CommandResult::OutsideFence);
    assert_eq!(out.setpoint.current.position.x, 0.0);
    let out = step(&mut cmd, 10.1, up, STILL, Some(gcs(4, to(30.0))));
    assert_eq!(out.status.command.result, CommandResult::Accepted);
    assert!((out.setpoint.current.position.x - 30.0).abs() < 0.01);
}

/// Hovering at 10 m, `north` of home, then asked to return.
fn returning(cmd: &mut CommanderStage, north: f32) -> CommanderOutputs {
    armed(cmd);
    step(cmd, 6.1, STILL, STILL, Some(gcs(2, |c| c.takeoff = true)));
    let at = Vec3::new(north, 0.0, -10.0);
    for i in 0..30 {
        step(cmd, 7.0 + f64::from(i) * 0.1, at, STILL, None);
    }
    step(
        cmd,
        10.0,
        at,
        STILL,
        Some(gcs(3, |c| c.return_to_launch = true)),
    )
}

#[test]
fn return_goes_to_a_rally_point_nearer_than_home_at_its_altitude() {
    let rally = RallyPoints::new(&[RallyPoint {
        position: geo(45.0, 20.0),
        altitude: 5.0,
        relative: true,
    }])
    .unwrap();
    let destination = |kind, north| {
        let mut cmd = commander(Fence::Hold, inside());
        cmd.params.return_type = kind;
        cmd.load_fence(Geofence::EMPTY, rally, 5);
        let out = returning(&mut cmd, north);
        assert_eq!(out.status.mode, Return);
        cmd.rtl.expect("return").destination()
    };
    let at_rally = destination(ReturnType::Closest, 40.0);
    assert!(
        (at_rally.x - 45.0).abs() < 0.01 && (at_rally.y - 20.0).abs() < 0.01,
        "{at_rally:?}"
    );
    assert!(
        (at_rally.z + 5.0).abs() < 0.01,
        "the rally point's altitude"
    );
    assert_eq!(
        destination(ReturnType::Closest, 5.0),
        Vec3::zeros(),
        "home is nearer"
    );
    let rally_first = destination(ReturnType::RallyFirst, 5.0);
    assert!(
        (rally_first.x - 45.0).abs() < 0.01,
        "RTL_TYPE 1: {rally_first:?}"
    );
}

#[test]
fn return_climbs_no_higher_than_gf_max_ver_dist_allows() {
    let mut cmd = commander(Fence::Hold, inside());
    cmd.params.geofence.max_vertical_distance = 40.0;
    cmd.load_fence(Geofence::EMPTY, RallyPoints::EMPTY, 6);
    let out = returning(&mut cmd, 30.0);
    assert_eq!(out.status.mode, Return);
    let ceiling = 40.0 - cmd.params.braking.min_vertical_distance();
    // RTL_RETURN_ALT is 60 m: the climb stops below the bound.
    let climb = out.setpoint.current.position;
    assert!(
        (-climb.z - ceiling).abs() < 0.01,
        "{climb:?} under {ceiling}"
    );
}

#[test]
fn the_fence_and_rally_points_survive_a_checkpoint() {
    let rally = RallyPoints::new(&[RallyPoint {
        position: geo(45.0, 20.0),
        altitude: 5.0,
        relative: true,
    }])
    .unwrap();
    let mut cmd = commander(Fence::Hold, inside());
    let mut fence = square_fence();
    fence.push_circle(false, geo(10.0, 10.0), 3.0).unwrap();
    cmd.load_fence(fence, rally, 7);
    let mut buffer = [0u8; 8192];
    let bytes = postcard::to_slice(&cmd, &mut buffer).unwrap();
    let restored: CommanderStage = postcard::from_bytes(bytes).unwrap();
    assert_eq!(restored.fence_id(), 7);
    assert_eq!(restored.fence, fence);
    assert_eq!(restored.rally, rally);
    assert_eq!(
        restored.fence.regions().map(|r| r.kind).collect::<Vec<_>>(),
        [RegionKind::InclusionPolygon, RegionKind::ExclusionCircle]
    );
}
