#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a clamp's bound, a zero, a copy, a bit-identical replay); a tolerance would hide a changed result"
)]

use super::*;
use crate::mission::{MissionError, MissionProblem};

const REF_LAT: f64 = 47.397_742;
const REF_LON: f64 = 8.545_594;
const REF_ALT: f32 = 488.0;

fn input_at(t_s: f64, position: Vec3, heading: f32, landed: bool) -> NavigatorInput {
    let (lat, lon) = MapProjection::new(REF_LAT, REF_LON)
        .reproject(f64::from(position.x), f64::from(position.y));
    NavigatorInput {
        time_ns: (t_s * 1e9) as u64,
        position,
        lat,
        lon,
        alt: REF_ALT - position.z,
        heading,
        ref_lat: REF_LAT,
        ref_lon: REF_LON,
        landed,
    }
}

fn local(north: f32, east: f32, alt: f32) -> MissionItem {
    MissionItem::new(ItemKind::Waypoint, Horizontal::Local { north, east }, alt)
}

fn mission(items: &[MissionItem]) -> Mission {
    Mission::new(items).unwrap()
}

/// A navigator whose mission started on the ground at the origin (home), heading `heading`.
fn started(items: &[MissionItem], heading: f32) -> Navigator {
    let mut nav = Navigator::new(NavigatorParams::default(), mission(items));
    nav.update(&input_at(0.0, Vec3::zeros(), heading, true));
    nav
}

#[test]
fn takeoff_targets_start_position_at_item_altitude() {
    let m = mission(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 4.0),
        local(10.0, 0.0, 4.0),
    ]);
    let mut nav = Navigator::new(NavigatorParams::default(), m);
    let t = nav.update(&input_at(0.0, Vec3::new(1.0, 2.0, 0.0), 0.3, true));
    assert_eq!(t.current.kind, SetpointKind::Takeoff);
    assert_eq!(t.current.position, Vec3::new(1.0, 2.0, -4.0));
    assert!((t.current.alt - (REF_ALT + 4.0)).abs() < 1e-3);
    // Heading is held during takeoff.
    assert_eq!(t.current.yaw, 0.3);
    assert!(t.next.valid && t.next.kind == SetpointKind::Position);
    assert!(!t.previous.valid);
}

#[test]
fn takeoff_is_reached_within_the_altitude_acceptance() {
    let m = mission(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 4.0),
        local(10.0, 0.0, 4.0),
    ]);
    let mut nav = Navigator::new(NavigatorParams::default(), m);
    nav.update(&input_at(0.0, Vec3::zeros(), 0.0, true));
    nav.update(&input_at(1.0, Vec3::new(0.0, 0.0, -3.0), 0.0, false));
    assert_eq!(nav.progress().reached, 0);
    let t = nav.update(&input_at(2.0, Vec3::new(0.0, 0.0, -3.3), 0.0, false));
    assert_eq!(nav.progress().reached, 1);
    assert_eq!(t.current.kind, SetpointKind::Position);
    assert!(t.previous.valid && t.previous.kind == SetpointKind::Takeoff);
}

#[test]
fn heading_points_at_the_waypoint_by_bearing_outside_the_radius_and_holds_inside() {
    let mut nav = started(&[local(10.0, 10.0, 5.0), local(0.0, 0.0, 5.0)], 0.0);
    let t = nav.update(&input_at(0.0, Vec3::new(0.0, 0.0, -5.0), 0.0, false));
    assert!(
        (t.current.yaw - core::f32::consts::FRAC_PI_4).abs() < 1e-3,
        "{}",
        t.current.yaw
    );
    // Inside the 2 m radius but 1 m too high: not reached, heading held though the bearing changed.
    let t = nav.update(&input_at(1.0, Vec3::new(9.0, 10.5, -6.0), 0.0, false));
    assert_eq!(nav.progress().reached, 0);
    assert!((t.current.yaw - core::f32::consts::FRAC_PI_4).abs() < 1e-3);
}

#[test]
fn waypoint_is_reached_by_radius_and_altitude_then_hold_time() {
    let mut wp = local(10.0, 0.0, 5.0);
    wp.hold_time = 2.0;
    let mut nav = started(&[wp, local(20.0, 0.0, 5.0)], 0.0);
    let t = nav.update(&input_at(0.0, Vec3::new(0.0, 0.0, -5.0), 0.0, false));
    assert_eq!(t.current.kind, SetpointKind::Loiter);
    nav.update(&input_at(1.0, Vec3::new(8.5, 0.0, -5.5), 0.0, false));
    assert_eq!(nav.progress().reached, 0);
    nav.update(&input_at(2.9, Vec3::new(9.0, 0.0, -5.0), 0.0, false));
    assert_eq!(nav.progress().reached, 0);
    nav.update(&input_at(3.0, Vec3::new(9.0, 0.0, -5.0), 0.0, false));
    assert_eq!(nav.progress().reached, 1);
}

#[test]
fn item_acceptance_radius_overrides_nav_acc_rad() {
    let mut wp = local(1.0, 1.0, 5.0);
    wp.acceptance_radius = 0.2;
    let mut nav = started(&[wp], 0.0);
    nav.update(&input_at(0.0, Vec3::new(0.0, 0.0, -5.0), 0.0, false));
    assert_eq!(
        nav.progress().reached,
        0,
        "1.4 m away is outside a 0.2 m radius"
    );
    nav.update(&input_at(1.0, Vec3::new(0.9, 0.95, -5.0), 0.0, false));
    assert_eq!(nav.progress().reached, 1);
    assert!(nav.progress().finished);
}

#[test]
fn item_yaw_must_be_reached_within_mis_yaw_err() {
    let mut wp = local(0.0, 0.0, 5.0);
    wp.yaw = 1.0;
    let mut nav = started(&[wp, local(5.0, 0.0, 5.0)], 0.0);
    let t = nav.update(&input_at(0.0, Vec3::new(0.0, 0.0, -5.0), 0.5, false));
    assert_eq!(t.current.yaw, 1.0);
    assert_eq!(nav.progress().reached, 0);
    nav.update(&input_at(0.1, Vec3::new(0.0, 0.0, -5.0), 0.85, false));
    assert_eq!(nav.progress().reached, 1);
}

#[test]
fn land_completes_when_landed_and_finished_mission_holds() {
    let mut nav = started(
        &[
            local(5.0, 0.0, 3.0),
            MissionItem::new(ItemKind::Land, Horizontal::Here, f32::NAN),
        ],
        0.0,
    );
    nav.update(&input_at(0.0, Vec3::new(5.0, 0.0, -3.0), 0.0, false));
    let t = nav.update(&input_at(0.1, Vec3::new(5.0, 0.0, -3.0), 0.0, false));
    assert_eq!(t.current.kind, SetpointKind::Land);
    assert_eq!(t.current.position, Vec3::new(5.0, 0.0, 0.0));
    assert!(nav.landing());
    nav.update(&input_at(5.0, Vec3::new(5.0, 0.0, 0.0), 0.0, true));
    assert!(nav.progress().finished);
    assert_eq!(nav.progress().reached, 2);
}

#[test]
fn global_items_are_projected_into_the_local_frame() {
    let (lat, lon) = MapProjection::new(REF_LAT, REF_LON).reproject(30.0, -40.0);
    let mut nav = started(
        &[MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Global { lat, lon },
            10.0,
        )],
        0.0,
    );
    let t = nav.update(&input_at(0.0, Vec3::new(0.0, 0.0, -10.0), 0.0, false));
    assert!((t.current.position - Vec3::new(30.0, -40.0, -10.0)).norm() < 1e-3);
    // Bearing to (30 N, −40 E): atan2(−40, 30).
    assert!((t.current.yaw - (-40f32).atan2(30.0)).abs() < 1e-3);
}

#[test]
fn finished_mission_without_land_loiters_at_the_last_target() {
    let mut nav = started(&[local(0.0, 0.0, 5.0)], 0.0);
    let t = nav.update(&input_at(0.0, Vec3::new(0.0, 0.0, -5.0), 0.2, false));
    assert!(nav.progress().finished);
    assert_eq!(t.current.kind, SetpointKind::Loiter);
    assert_eq!(t.current.position, Vec3::new(0.0, 0.0, -5.0));
    assert!(!t.next.valid);
}

#[test]
fn invalid_missions_name_the_item_and_field() {
    let bad_lat = MissionItem::new(
        ItemKind::Waypoint,
        Horizontal::Global {
            lat: 95.0,
            lon: 8.0,
        },
        5.0,
    );
    let err: MissionError = Mission::new(&[local(0.0, 0.0, 2.0), bad_lat]).unwrap_err();
    assert_eq!(err.item, Some(1));
    assert_eq!(
        err.to_string(),
        "item 2 field `lat`: 95 is outside [-90, 90]"
    );
    let land_first = MissionItem::new(ItemKind::Land, Horizontal::Here, f32::NAN);
    let err = Mission::new(&[land_first, local(0.0, 0.0, 2.0)]).unwrap_err();
    assert_eq!(err.problem, MissionProblem::LandNotLast);
    let no_pos = MissionItem::new(ItemKind::Waypoint, Horizontal::Here, 2.0);
    assert_eq!(
        Mission::new(&[no_pos]).unwrap_err().problem,
        MissionProblem::MissingPosition
    );
    let mut nan_speed = local(0.0, 0.0, 2.0);
    nan_speed.cruise_speed = f32::INFINITY;
    assert_eq!(
        Mission::new(&[nan_speed]).unwrap_err().field,
        "cruise_speed"
    );
    assert_eq!(
        Mission::new(&[]).unwrap_err().problem,
        MissionProblem::Empty
    );
    let takeoff_late = MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 2.0);
    assert_eq!(
        Mission::new(&[local(0.0, 0.0, 1.0), takeoff_late])
            .unwrap_err()
            .problem,
        MissionProblem::TakeoffNotFirst
    );
}

#[test]
fn local_items_and_altitudes_are_relative_to_home_where_the_mission_started() {
    let mut nav = Navigator::new(
        NavigatorParams::default(),
        mission(&[local(10.0, 0.0, 5.0)]),
    );
    // The estimator's origin is not home: the mission starts at (2, 3, −1) in its frame.
    let t = nav.update(&input_at(0.0, Vec3::new(2.0, 3.0, -1.0), 0.0, true));
    assert_eq!(t.current.position, Vec3::new(12.0, 3.0, -6.0));
    assert!((t.current.alt - (REF_ALT + 6.0)).abs() < 1e-3);
}

fn item(kind: ItemKind) -> MissionItem {
    MissionItem::new(kind, Horizontal::Here, f32::NAN)
}

fn speed(v: f32) -> MissionItem {
    MissionItem {
        cruise_speed: v,
        ..item(ItemKind::ChangeSpeed)
    }
}

fn jump(target: u16, repeat: u16) -> MissionItem {
    MissionItem {
        jump_target: target,
        repeat,
        ..item(ItemKind::Jump)
    }
}

/// Flies `nav` to `p` (heading `heading`) at time `t`, returning the triplet.
fn at(nav: &mut Navigator, t: f64, p: Vec3, heading: f32) -> PositionSetpointTriplet {
    nav.update(&input_at(t, p, heading, false))
}

#[test]
fn a_speed_change_sets_the_cruise_speed_of_the_legs_after_it_until_the_next_one() {
    let mut nav = started(
        &[
            local(10.0, 0.0, 5.0),
            speed(3.0),
            local(20.0, 0.0, 5.0),
            local(30.0, 0.0, 5.0),
            speed(f32::NAN),
            local(40.0, 0.0, 5.0),
        ],
        0.0,
    );
    let t = at(&mut nav, 0.0, Vec3::new(0.0, 0.0, -5.0), 0.0);
    assert!(t.current.cruise_speed.is_nan(), "MPC_XY_CRUISE before");
    // At the first waypoint the speed item acts at once: the next leg is at 3 m/s, and the
    // speed item is never the current item.
    let t = at(&mut nav, 1.0, Vec3::new(10.0, 0.0, -5.0), 0.0);
    assert_eq!(nav.progress().current, 2);
    assert_eq!(t.current.cruise_speed, 3.0);
    assert_eq!(t.next.cruise_speed, 3.0);
    let t = at(&mut nav, 2.0, Vec3::new(20.0, 0.0, -5.0), 0.0);
    assert_eq!(t.current.cruise_speed, 3.0);
    // NaN goes back to the default.
    let t = at(&mut nav, 3.0, Vec3::new(30.0, 0.0, -5.0), 0.0);
    assert_eq!(nav.progress().current, 5);
    assert!(t.current.cruise_speed.is_nan());
    // An item's own speed wins over the mission's.
    let mut own = local(10.0, 0.0, 5.0);
    own.cruise_speed = 7.0;
    let mut nav = started(&[speed(3.0), own], 0.0);
    let t = at(&mut nav, 0.0, Vec3::new(0.0, 0.0, -5.0), 0.0);
    assert_eq!(t.current.cruise_speed, 7.0);
}

#[test]
fn a_jump_flies_its_section_one_plus_repeat_times_and_is_never_current() {
    let a = Vec3::new(10.0, 0.0, -5.0);
    let b = Vec3::new(10.0, 10.0, -5.0);
    let mut nav = started(
        &[
            local(10.0, 0.0, 5.0),
            local(10.0, 10.0, 5.0),
            jump(0, 2),
            local(0.0, 0.0, 5.0),
        ],
        0.0,
    );
    let mut currents = Vec::new();
    let mut reached = Vec::new();
    let mut last = nav.progress();
    let mut t = 0.0;
    for p in [a, b, a, b, a, b] {
        at(&mut nav, t, p, 0.0);
        t += 1.0;
        // The update after a jump moves on from its target.
        at(&mut nav, t, p, 0.0);
        t += 1.0;
        let now = nav.progress();
        currents.push(now.current);
        for k in 0..now.reached - last.reached {
            reached.push(now.last_reached - (now.reached - last.reached - 1 - k));
        }
        last = now;
    }
    // The section (items 0 and 1) flown three times, the jump (item 2) never current.
    assert_eq!(currents, [1, 0, 1, 0, 1, 3]);
    assert_eq!(reached, [0, 1, 0, 1, 0, 1]);
    assert!(!currents.contains(&2));
    // While the jump has repeats left, the next setpoint after b is a again.
    let mut nav = started(
        &[local(10.0, 0.0, 5.0), local(10.0, 10.0, 5.0), jump(0, 1)],
        0.0,
    );
    let t = at(&mut nav, 0.0, a, 0.0);
    assert_eq!(t.current.position, b);
    assert_eq!(t.next.position, a, "the jump is followed");
    // A repeat count of 0 is a jump never taken.
    let mut nav = started(
        &[local(10.0, 0.0, 5.0), jump(0, 0), local(0.0, 0.0, 5.0)],
        0.0,
    );
    at(&mut nav, 0.0, a, 0.0);
    at(&mut nav, 1.0, a, 0.0);
    assert_eq!(nav.progress().current, 2);
}

#[test]
fn the_delays_hold_where_the_previous_item_ended_for_their_time() {
    for kind in [ItemKind::Delay, ItemKind::ConditionDelay] {
        let wait = MissionItem {
            hold_time: 3.0,
            ..item(kind)
        };
        let mut nav = started(&[local(10.0, 0.0, 5.0), wait, local(20.0, 0.0, 5.0)], 0.0);
        let p = Vec3::new(10.0, 0.0, -5.0);
        let t = at(&mut nav, 1.0, p, 0.0);
        assert_eq!(nav.progress().current, 1);
        assert_eq!(t.current.kind, SetpointKind::Loiter);
        assert_eq!(t.current.position, p, "{kind:?} holds at the waypoint");
        at(&mut nav, 3.9, p, 0.0);
        assert_eq!(nav.progress().current, 1, "{kind:?}");
        at(&mut nav, 4.0, p, 0.0);
        assert_eq!(nav.progress().current, 2, "{kind:?} done after 3 s");
    }
}

#[test]
fn a_yaw_item_turns_in_place_and_is_reached_within_mis_yaw_err() {
    let p = Vec3::new(10.0, 0.0, -5.0);
    let east = MissionItem {
        yaw: core::f32::consts::FRAC_PI_2,
        ..item(ItemKind::Yaw)
    };
    let mut nav = started(&[local(10.0, 0.0, 5.0), east, local(20.0, 0.0, 5.0)], 0.0);
    let t = at(&mut nav, 1.0, p, 0.0);
    assert_eq!(nav.progress().current, 1);
    assert_eq!(t.current.position, p);
    assert_eq!(t.current.yaw, core::f32::consts::FRAC_PI_2);
    // 15° off: not yet (MIS_YAW_ERR 12°); 10° off: reached.
    at(&mut nav, 2.0, p, (90f32 - 15.0).to_radians());
    assert_eq!(nav.progress().current, 1);
    at(&mut nav, 3.0, p, (90f32 - 10.0).to_radians());
    assert_eq!(nav.progress().current, 2);
    // Relative: from the heading when the item starts, counter-clockwise when negative.
    let left = MissionItem {
        yaw: -(30f32.to_radians()),
        relative_yaw: true,
        ..item(ItemKind::Yaw)
    };
    let mut nav = started(&[local(10.0, 0.0, 5.0), left, local(20.0, 0.0, 5.0)], 0.0);
    let t = at(&mut nav, 1.0, p, 1.0);
    assert!((t.current.yaw - (1.0 - 30f32.to_radians())).abs() < 1e-6);
    // The target does not move with the heading.
    let t = at(&mut nav, 2.0, p, 0.9);
    assert!((t.current.yaw - (1.0 - 30f32.to_radians())).abs() < 1e-6);
}

#[test]
fn a_set_home_item_moves_home_and_later_altitudes_are_above_it() {
    let new_home = Vec3::new(10.0, 0.0, -2.0);
    let mut nav = started(
        &[
            local(10.0, 0.0, 2.0),
            item(ItemKind::SetHome),
            local(20.0, 0.0, 5.0),
        ],
        0.0,
    );
    assert!(nav.take_home_request().is_none());
    let t = at(&mut nav, 1.0, new_home, 0.0);
    let home = nav.take_home_request().expect("the set-home acted");
    assert_eq!(home.position, new_home);
    assert!((home.alt - (REF_ALT + 2.0)).abs() < 1e-3);
    assert!(nav.take_home_request().is_none(), "taken once");
    // 5 m above the new home, which is 2 m above the old one.
    assert_eq!(t.current.position.z, -7.0);
}

#[test]
fn payload_items_are_done_at_once_and_change_nothing() {
    let camera = MissionItem {
        command: 2000,
        ..item(ItemKind::Payload)
    };
    let mut with = started(&[local(10.0, 0.0, 5.0), camera, local(20.0, 0.0, 5.0)], 0.0);
    let mut without = started(&[local(10.0, 0.0, 5.0), local(20.0, 0.0, 5.0)], 0.0);
    for (t, p) in [
        (0.0, Vec3::new(0.0, 0.0, -5.0)),
        (1.0, Vec3::new(10.0, 0.0, -5.0)),
    ] {
        let a = at(&mut with, t, p, 0.0);
        let b = at(&mut without, t, p, 0.0);
        // Debug text: NaN fields compare equal there.
        assert_eq!(format!("{:?}", a.current), format!("{:?}", b.current));
        assert_eq!(format!("{:?}", a.next), format!("{:?}", b.next));
    }
    assert_eq!(with.progress().current, 2);
    assert_eq!(with.progress().reached, 2);
}

#[test]
fn loiter_unlimited_holds_until_the_operator_moves_the_mission_on() {
    let hold = MissionItem::new(
        ItemKind::LoiterUnlimited,
        Horizontal::Local {
            north: 10.0,
            east: 0.0,
        },
        5.0,
    );
    let mut nav = started(&[hold, local(20.0, 0.0, 5.0)], 0.0);
    let p = Vec3::new(10.0, 0.0, -5.0);
    for k in 0..100 {
        let t = at(&mut nav, f64::from(k), p, 0.0);
        assert_eq!(t.current.kind, SetpointKind::Loiter);
    }
    assert_eq!(nav.progress().current, 0);
    assert!(nav.set_current(1));
    let t = at(&mut nav, 101.0, p, 0.0);
    assert_eq!(t.current.position.x, 20.0);
}

#[test]
fn items_after_the_landing_are_done_once_it_has_landed() {
    let mut nav = started(
        &[
            local(5.0, 0.0, 3.0),
            item(ItemKind::Land),
            MissionItem {
                command: 1001,
                ..item(ItemKind::Payload)
            },
        ],
        0.0,
    );
    at(&mut nav, 0.0, Vec3::new(5.0, 0.0, -3.0), 0.0);
    assert!(nav.landing());
    nav.update(&input_at(5.0, Vec3::new(5.0, 0.0, 0.0), 0.0, true));
    assert!(nav.progress().finished);
    assert!(nav.landing(), "finished after a landing");
    let t = nav.update(&input_at(6.0, Vec3::new(5.0, 0.0, 0.0), 0.0, true));
    assert_eq!(t.current.kind, SetpointKind::Land);
}
