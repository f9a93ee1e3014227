#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a difference of stored altitudes, a copy, a clamp's bound); a tolerance would hide a changed result"
)]

use super::*;
use crate::mission::{ItemKind, MissionItem};

const HOME: GeoPoint = GeoPoint::new(47.397742, 8.545594);

/// The point `north`, `east` [m] of home.
fn at(north: f64, east: f64) -> GeoPoint {
    let (lat, lon) = MapProjection::new(HOME.lat, HOME.lon).reproject(north, east);
    GeoPoint::new(lat, lon)
}

/// A square of side `2 * half` [m] centred `north`, `east` of home.
fn square(north: f64, east: f64, half: f64) -> [GeoPoint; 4] {
    [
        at(north + half, east - half),
        at(north + half, east + half),
        at(north - half, east + half),
        at(north - half, east - half),
    ]
}

fn fence_of(f: impl FnOnce(&mut Geofence) -> Result<(), FenceProblem>) -> Geofence {
    let mut fence = Geofence::EMPTY;
    f(&mut fence).expect("fence");
    fence
}

fn north(m: f32) -> Vec3 {
    Vec3::new(m, 0.0, 0.0)
}

#[test]
fn an_inclusion_polygon_holds_its_inside_and_a_concave_one_its_notch_out() {
    let fence = fence_of(|f| f.push_polygon(true, &square(0.0, 0.0, 50.0)));
    assert!(fence.contains(&at(0.0, 0.0)));
    assert!(fence.contains(&at(49.0, -49.0)));
    assert!(!fence.contains(&at(51.0, 0.0)));
    assert!(!fence.contains(&at(0.0, -51.0)));
    // An L: the square's north-east quarter cut out.
    let l = [
        at(50.0, -50.0),
        at(50.0, 0.0),
        at(0.0, 0.0),
        at(0.0, 50.0),
        at(-50.0, 50.0),
        at(-50.0, -50.0),
    ];
    let fence = fence_of(|f| f.push_polygon(true, &l));
    assert!(fence.contains(&at(25.0, -25.0)));
    assert!(fence.contains(&at(-25.0, 25.0)));
    assert!(!fence.contains(&at(25.0, 25.0)), "the notch is outside");
}

#[test]
fn inside_means_in_some_inclusion_and_in_no_exclusion() {
    // PX4 isInsidePolygonOrCircle: inclusion regions unite, exclusions cut out.
    let fence = fence_of(|f| {
        f.push_polygon(true, &square(0.0, 0.0, 50.0))?;
        f.push_circle(true, at(0.0, 200.0), 30.0)?;
        f.push_polygon(false, &square(20.0, 20.0, 10.0))?;
        f.push_circle(false, at(-30.0, -30.0), 5.0)
    });
    assert!(fence.contains(&at(0.0, 0.0)));
    assert!(fence.contains(&at(0.0, 220.0)), "the second inclusion");
    assert!(!fence.contains(&at(0.0, 100.0)), "between the inclusions");
    assert!(!fence.contains(&at(20.0, 20.0)), "in the exclusion polygon");
    assert!(
        !fence.contains(&at(-31.0, -31.0)),
        "in the exclusion circle"
    );
    // Only exclusions: everywhere else is inside.
    let fence = fence_of(|f| f.push_circle(false, at(0.0, 0.0), 10.0));
    assert!(!fence.contains(&at(5.0, 0.0)));
    assert!(fence.contains(&at(500.0, 0.0)));
    assert!(Geofence::EMPTY.contains(&at(1e5, 0.0)));
}

#[test]
fn regions_that_cannot_be_flown_are_refused_and_leave_the_fence_as_it_was() {
    let mut fence = fence_of(|f| f.push_circle(true, HOME, 100.0));
    let before = fence;
    assert_eq!(
        fence.push_polygon(true, &[HOME, at(1.0, 0.0)]),
        Err(FenceProblem::TooFewVertices(2))
    );
    assert_eq!(
        fence.push_circle(true, HOME, 0.0),
        Err(FenceProblem::BadRadius(0.0))
    );
    assert_eq!(
        fence
            .push_circle(true, HOME, f32::NAN)
            .map_err(|e| e.to_string()),
        Err("circle radius NaN must be a positive number".into())
    );
    assert_eq!(
        fence.push_circle(true, GeoPoint::new(91.0, 0.0), 5.0),
        Err(FenceProblem::BadPosition)
    );
    let many = [HOME; MAX_FENCE_ITEMS];
    assert_eq!(
        fence.push_polygon(true, &many),
        Err(FenceProblem::TooManyItems)
    );
    assert_eq!(fence, before);
    let (regions, points) = fence.raw_parts();
    assert_eq!(Geofence::from_raw_parts(regions, points), Ok(fence));
    let mut bad = *regions.first().expect("region");
    bad.radius = -1.0;
    assert!(Geofence::from_raw_parts(&[bad], points).is_err());
}

#[test]
fn the_braking_distance_grows_with_speed_and_includes_one_check_interval() {
    let b = BrakingParams::default();
    let d5 = b.horizontal(5.0);
    let d10 = b.horizontal(10.0);
    // At least v²/2a (a pure deceleration) plus the interval's flight.
    assert!(d5 >= 25.0 / 6.0 + CHECK_INTERVAL_S * 5.0, "{d5}");
    assert!(d10 > 2.0 * d5, "{d5} {d10}");
    assert!(b.vertical(3.0) > 0.0 && b.vertical(-3.0) < 0.0);
    assert!(b.min_horizontal_distance() > 0.0 && b.min_vertical_distance() > 0.0);
}

fn bounds<'a>(fence: &'a Geofence, params: &'a GeofenceParams) -> FenceBounds<'a> {
    FenceBounds {
        fence,
        params,
        home: HOME,
    }
}

#[test]
fn a_vehicle_racing_at_a_fence_holds_short_of_its_edge() {
    // PX4 GeofenceBreachAvoidanceTest.generateLoiterPointForMultirotor: the boundary 20 m
    // ahead, the vehicle at a "crazy velocity": the hold is the edge less the minimum
    // distance to it, on the track.
    let fence = fence_of(|f| f.push_polygon(true, &square(-80.0, 0.0, 100.0)));
    let params = GeofenceParams::default();
    let braking = BrakingParams {
        acc_hor: 3.0,
        jerk: 8.0,
        ..BrakingParams::default()
    };
    let input = FenceInput {
        position: HOME,
        altitude: 10.0,
        velocity: north(1000.0),
    };
    let c = check(&bounds(&fence, &params), &braking, &input);
    assert!(c.breach.fence && !c.breach.distance_to_home && !c.breach.altitude);
    let (n, e) = HOME.offset_to(&c.hold);
    let expected = 20.0 - f64::from(braking.min_horizontal_distance());
    assert!((n - expected).abs() < 0.5 && e.abs() < 1e-6, "{n} {e}");
    assert!(fence.contains(&c.hold));
    // Slowly, far from the edge: no breach, the hold is the braking point.
    let slow = FenceInput {
        velocity: north(2.0),
        ..input
    };
    let c = check(&bounds(&fence, &params), &braking, &slow);
    assert!(!c.breach.any());
    let (n, _) = HOME.offset_to(&c.hold);
    assert!((n as f32 - braking.horizontal(2.0)).abs() < 1e-3);
    // Hovering: the hold is where it is.
    let still = FenceInput {
        velocity: north(0.3),
        ..input
    };
    assert_eq!(check(&bounds(&fence, &params), &braking, &still).hold, HOME);
}

#[test]
fn prediction_breaches_before_the_edge_and_without_it_only_past_the_edge() {
    let fence = fence_of(|f| f.push_polygon(true, &square(0.0, 0.0, 50.0)));
    let braking = BrakingParams::default();
    let input = FenceInput {
        position: at(45.0, 0.0),
        altitude: 10.0,
        velocity: north(8.0),
    };
    let predict = GeofenceParams::default();
    assert!(
        check(&bounds(&fence, &predict), &braking, &input)
            .breach
            .fence
    );
    let now = GeofenceParams {
        predict: false,
        ..predict
    };
    assert!(!check(&bounds(&fence, &now), &braking, &input).breach.fence);
    let past = FenceInput {
        position: at(51.0, 0.0),
        ..input
    };
    let c = check(&bounds(&fence, &now), &braking, &past);
    assert!(c.breach.fence);
    // Already outside, not predicting: it steps back the minimum distance.
    let (n, _) = HOME.offset_to(&c.hold);
    assert!((n - (51.0 - f64::from(braking.min_horizontal_distance()))).abs() < 1e-3);
}

#[test]
fn beyond_the_distance_from_home_the_hold_is_inside_the_bound_on_the_way_home() {
    // PX4 GeofenceBreachAvoidanceTest.maxDistToHomeViolationMulticopter.
    let params = GeofenceParams {
        max_horizontal_distance: 100.0,
        ..GeofenceParams::default()
    };
    let braking = BrakingParams::default();
    let input = FenceInput {
        position: at(90.0, 0.0),
        altitude: 10.0,
        velocity: north(8.0),
    };
    let c = check(&bounds(&Geofence::EMPTY, &params), &braking, &input);
    assert!(c.breach.distance_to_home && !c.breach.fence);
    assert!(c.breach.to_string().contains("GF_MAX_HOR_DIST"));
    let (n, e) = HOME.offset_to(&c.hold);
    assert!(
        (n - (100.0 - f64::from(braking.min_horizontal_distance()))).abs() < 1e-3 && e.abs() < 1e-6
    );
}

#[test]
fn climbing_at_the_altitude_bound_holds_below_it() {
    // PX4 GeofenceBreachAvoidanceTest.generateLoiterAltitudeForMulticopter.
    let params = GeofenceParams {
        max_vertical_distance: 50.0,
        ..GeofenceParams::default()
    };
    let braking = BrakingParams::default();
    let input = FenceInput {
        position: HOME,
        altitude: 45.0,
        velocity: Vec3::new(0.0, 0.0, -3.0),
    };
    let c = check(&bounds(&Geofence::EMPTY, &params), &braking, &input);
    assert!(c.breach.altitude);
    let expected = (45.0 + braking.vertical(3.0) - braking.min_vertical_distance())
        .min(50.0 - braking.min_vertical_distance());
    assert_eq!(c.hold_altitude, expected);
    assert!(c.hold_altitude < 50.0);
    let level = FenceInput {
        velocity: Vec3::zeros(),
        altitude: 40.0,
        ..input
    };
    let c = check(&bounds(&Geofence::EMPTY, &params), &braking, &level);
    assert!(!c.breach.any());
    assert_eq!(c.hold_altitude, 40.0);
}

#[test]
fn a_mission_leaving_the_bounds_names_its_first_item_outside() {
    let fence = fence_of(|f| f.push_polygon(true, &square(0.0, 0.0, 50.0)));
    let params = GeofenceParams {
        max_vertical_distance: 30.0,
        ..GeofenceParams::default()
    };
    let local = |n, e, alt| {
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local { north: n, east: e },
            alt,
        )
    };
    let inside = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
        local(40.0, 0.0, f32::NAN),
        MissionItem::new(ItemKind::Land, Horizontal::Here, f32::NAN),
    ])
    .expect("mission");
    assert_eq!(mission_violation(&bounds(&fence, &params), &inside), None);
    let p = at(0.0, 60.0);
    let out = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
        local(40.0, 0.0, 10.0),
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Global {
                lat: p.lat,
                lon: p.lon,
            },
            10.0,
        ),
        MissionItem::new(ItemKind::Land, Horizontal::Here, f32::NAN),
    ])
    .expect("mission");
    let v = mission_violation(&bounds(&fence, &params), &out).expect("violation");
    assert_eq!(v.item, 2);
    assert_eq!(v.to_string(), "item 3 is outside the fence");
    let high = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
        MissionItem::new(ItemKind::Loiter, Horizontal::Here, 35.0),
    ])
    .expect("mission");
    let v = mission_violation(&bounds(&fence, &params), &high).expect("violation");
    assert_eq!(
        (v.item, v.breach.altitude, v.breach.fence),
        (1, true, false)
    );
    assert_eq!(
        mission_violation(&bounds(&Geofence::EMPTY, &GeofenceParams::default()), &out),
        None
    );
}

#[test]
fn return_goes_to_the_nearest_of_home_and_the_rally_points_as_rtl_type_says() {
    let rally = RallyPoints::new(&[
        RallyPoint {
            position: at(300.0, 0.0),
            altitude: 20.0,
            relative: true,
        },
        RallyPoint {
            position: at(0.0, 500.0),
            altitude: 520.0,
            relative: false,
        },
    ])
    .expect("rally");
    let near_first = at(250.0, 0.0);
    let near_home = at(20.0, 0.0);
    assert_eq!(
        return_destination(ReturnType::Closest, &rally, HOME, near_first).map(|r| r.altitude),
        Some(20.0)
    );
    assert_eq!(
        return_destination(ReturnType::Closest, &rally, HOME, near_home),
        None
    );
    assert_eq!(
        return_destination(ReturnType::ClosestDestination, &rally, HOME, near_home),
        None
    );
    // RTL_TYPE 1: a rally point even when home is nearer.
    assert_eq!(
        return_destination(ReturnType::RallyFirst, &rally, HOME, near_home).map(|r| r.altitude),
        Some(20.0)
    );
    assert_eq!(
        return_destination(ReturnType::RallyFirst, &RallyPoints::EMPTY, HOME, near_home),
        None
    );
    assert_eq!(rally.points()[1].altitude_above_home(488.0), 32.0);
    assert_eq!(
        RallyPoints::new(&[RallyPoint {
            altitude: f32::INFINITY,
            ..RallyPoint::default()
        }]),
        Err(0)
    );
    assert_eq!(
        RallyPoints::new(&[RallyPoint::default(); MAX_RALLY_POINTS + 1]),
        Err(MAX_RALLY_POINTS)
    );
}

#[test]
fn without_a_home_a_mission_is_checked_against_the_regions_and_the_altitude_only() {
    let fence = fence_of(|f| f.push_polygon(true, &square(0.0, 0.0, 50.0)));
    let params = GeofenceParams {
        max_horizontal_distance: 20.0,
        max_vertical_distance: 30.0,
        ..GeofenceParams::default()
    };
    let no_home = FenceBounds {
        fence: &fence,
        params: &params,
        home: GeoPoint::new(f64::NAN, f64::NAN),
    };
    let global = |n: f64, e: f64, alt| {
        let p = at(n, e);
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Global {
                lat: p.lat,
                lon: p.lon,
            },
            alt,
        )
    };
    // A takeoff where the vehicle stands and a local item cannot be placed yet: not refused
    // for where they are (the commander checks them at the start), nor is 40 m from a home
    // not known; a global item outside the polygon is.
    let placed_later = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local {
                north: 40.0,
                east: 0.0,
            },
            10.0,
        ),
        global(40.0, 0.0, 10.0),
    ])
    .expect("mission");
    assert_eq!(mission_violation(&no_home, &placed_later), None);
    let outside = Mission::new(&[global(0.0, 0.0, 5.0), global(80.0, 0.0, 5.0)]).expect("mission");
    let v = mission_violation(&no_home, &outside).expect("violation");
    assert_eq!(v.to_string(), "item 2 is outside the fence");
    let high = Mission::new(&[global(0.0, 0.0, 35.0)]).expect("mission");
    let v = mission_violation(&no_home, &high).expect("violation");
    assert!(v.breach.altitude && !v.breach.fence, "{v}");
}
