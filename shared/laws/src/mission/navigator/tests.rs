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
