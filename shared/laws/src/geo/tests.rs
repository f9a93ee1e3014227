//! Ports of PX4 `src/lib/geo/test_geo.cpp` (`GeoTest.*`) plus bearing checks of paper Eq. 7.

use super::*;

/// PX4 `one_degree_m`: the arc length of one degree on the reference sphere.
const ONE_DEGREE_M: f64 = RADIUS_OF_EARTH * core::f64::consts::PI / 180.0;

fn fixture() -> MapProjection {
    MapProjection::new(473_566_094.0 / 1e7, 85_190_237.0 / 1e7)
}

fn float_eq(a: f64, b: f64) {
    // EXPECT_FLOAT_EQ: 4 ULP in float32.
    let tol = 4.0 * f64::from(f32::EPSILON) * a.abs().max(b.abs()).max(1e-30);
    assert!((a - b).abs() <= tol.max(1e-6), "{a} != {b}");
}

/// `GeoTest.reprojectProject`
#[test]
fn reproject_project() {
    let proj = fixture();
    let (x, y) = (0.5, 1.0);
    let (lat, lon) = proj.reproject(x, y);
    let (x_new, y_new) = proj.project(lat, lon);
    let (lat_new, lon_new) = proj.reproject(x_new, y_new);
    float_eq(x, x_new);
    float_eq(y, y_new);
    float_eq(lat, lat_new);
    float_eq(lon, lon_new);
}

/// `GeoTest.projectReproject`
#[test]
fn project_reproject() {
    let proj = fixture();
    let (lat, lon) = (47.356_616_973_876_95, 8.519_050_598_144_531);
    let (x, y) = proj.project(lat, lon);
    let (lat_new, lon_new) = proj.reproject(x, y);
    let (x_new, y_new) = proj.project(lat_new, lon_new);
    float_eq(x, x_new);
    float_eq(y, y_new);
    float_eq(lat, lat_new);
    float_eq(lon, lon_new);
}

/// `GeoTest.mapProjectionAbsoluteValues`
#[test]
fn map_projection_absolute_values() {
    let proj = MapProjection::new(0.0, 0.0);
    let (x, y) = proj.project(1.0, 0.0);
    assert!((x - ONE_DEGREE_M).abs() < 0.01 && y.abs() < 0.01);
    let (x, y) = proj.project(0.0, 1.0);
    assert!(x.abs() < 0.01 && (y - ONE_DEGREE_M).abs() < 0.01);
    let (lat, lon) = proj.reproject(ONE_DEGREE_M, 0.0);
    assert!((lat - 1.0).abs() < 1e-6 && lon.abs() < 1e-6);
    let (lat, lon) = proj.reproject(0.0, ONE_DEGREE_M);
    assert!(lat.abs() < 1e-6 && (lon - 1.0).abs() < 1e-6);
}

#[test]
fn map_projection_reference_maps_to_origin_and_back() {
    let proj = fixture();
    assert_eq!(proj.project(proj.ref_lat(), proj.ref_lon()), (0.0, 0.0));
    let (lat, lon) = proj.reproject(0.0, 0.0);
    assert!((lat - proj.ref_lat()).abs() < 1e-12 && (lon - proj.ref_lon()).abs() < 1e-12);
}

/// `GeoTest.distanceAndBearingToNextWaypoint`
#[test]
fn distance_and_bearing_to_next_waypoint() {
    assert!((distance_to(0.0, 0.0, 1.0, 0.0) - ONE_DEGREE_M).abs() < 0.01);
    assert!((distance_to(0.0, 0.0, 0.0, 1.0) - ONE_DEGREE_M).abs() < 0.01);
    assert!(bearing_to(0.0, 0.0, 1.0, 0.0).abs() < 1e-6);
    assert!((bearing_to(0.0, 0.0, 0.0, 1.0) - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
}

#[test]
fn bearing_follows_paper_eq7_in_every_quadrant() {
    use core::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let (lat, lon) = (47.0, 8.0);
    let d = 1e-4;
    assert!(
        (bearing_to(lat, lon, lat - d, lon) - (-PI)).abs() < 1e-5
            || (bearing_to(lat, lon, lat - d, lon) - PI).abs() < 1e-5
    );
    assert!((bearing_to(lat, lon, lat, lon - d) + FRAC_PI_2).abs() < 1e-5);
    // North-east on the sphere: east displacement shrinks by cos(lat).
    let d_lon = d / 47f64.to_radians().cos();
    assert!((bearing_to(lat, lon, lat + d, lon + d_lon) - FRAC_PI_4).abs() < 1e-3);
}

/// `GeoTest.vectorToNextWaypoint`
#[test]
fn vector_to_next_waypoint() {
    let expected = RADIUS_OF_EARTH * 1f64.to_radians().sin();
    let (n, e) = vector_to(0.0, 0.0, 1.0, 0.0);
    assert!((n - expected).abs() < 0.01 && e.abs() < 0.01);
    let (n, e) = vector_to(0.0, 0.0, 0.0, 1.0);
    assert!(n.abs() < 0.01 && (e - expected).abs() < 0.01);
}

/// `GeoTest.fastVectorToNextWaypointWrapsAntimeridian`
#[test]
fn fast_vector_to_next_waypoint_wraps_antimeridian() {
    let (n, e) = vector_to_fast(0.0, 179.9, 0.0, -179.9);
    assert!(n.abs() < 0.01);
    assert!((e - RADIUS_OF_EARTH * 0.2f64.to_radians()).abs() < 0.1);
}

/// `GeoTest.addVectorToGlobalPositionWrapsAntimeridian`
#[test]
fn add_vector_to_global_position_wraps_antimeridian() {
    let (lat, lon) = add_vector(0.0, 179.9, 0.0, RADIUS_OF_EARTH * 0.2f64.to_radians());
    assert!(lat.abs() < 1e-6);
    assert!((lon + 179.9).abs() < 1e-6);
}

/// `GeoTest.distanceToLine`
#[test]
fn distance_to_line_reports_offset_and_past_end() {
    let e = distance_to_line((0.1, 0.5), (0.0, 0.0), (0.0, 1.0)).unwrap_or_else(unreachable_case);
    assert!(!e.past_end);
    assert!((f64::from(e.distance.abs()) - ONE_DEGREE_M / 10.0).abs() < 1.0);
    let e = distance_to_line((0.0, 1.1), (0.0, 0.0), (0.0, 1.0)).unwrap_or_else(unreachable_case);
    assert!(e.past_end);
    // At the end point the direction is undefined.
    assert!(distance_to_line((0.0, 1.0), (0.0, 0.0), (0.0, 1.0)).is_none());
}

fn unreachable_case() -> CrosstrackError {
    CrosstrackError {
        past_end: false,
        distance: f32::NAN,
        bearing: f32::NAN,
    }
}

/// `GeoTest.distanceToPointGlobalWgs84`
#[test]
fn distance_to_point_global_wgs84() {
    let (total, xy, z) = distance_global(0.0, 0.0, 100.0, 0.0, 1.0, 70.0);
    assert!((f64::from(xy) - ONE_DEGREE_M).abs() < 0.01 * ONE_DEGREE_M * 1e-6 + 0.02);
    assert!((z - 30.0).abs() < 1e-6);
    let expected = (ONE_DEGREE_M * ONE_DEGREE_M + 900.0).sqrt();
    assert!((f64::from(total) - expected).abs() < 0.02);
}

/// `GeoTest.mavlinkWpmDistanceToPointLocal`
#[test]
fn mavlink_wpm_distance_to_point_local() {
    let (total, xy, z) = distance_local([3.0, 4.0, 12.0], [0.0, 0.0, 0.0]);
    assert_eq!((xy, z, total), (5.0, 12.0, 13.0));
}

/// `GeoTest.waypoint_from_heading_and_zero_distance`
#[test]
fn waypoint_from_heading_and_zero_distance() {
    assert_eq!(
        waypoint_from_heading_and_distance(-33.0, 18.0, 0.0, 0.0),
        (-33.0, 18.0)
    );
}

/// `GeoTest.waypoint_from_heading_and_negative_distance` / `_positive_distance`
#[test]
fn waypoint_from_heading_and_signed_distance() {
    for lat_offset in [-0.01f32, 0.01] {
        let dist = (RADIUS_OF_EARTH as f32) * core::f32::consts::PI / 180.0 * lat_offset;
        let (lat, lon) = waypoint_from_heading_and_distance(-33.0, 18.0, 0.0, dist);
        float_eq(f64::from(-33.0f32 + lat_offset), lat);
        assert!((lon - 18.0).abs() < 1e-12);
    }
}

/// `GeoTest.waypoint_from_line_and_{zero,positive,negative}_distance`
#[test]
fn waypoint_from_line_and_distance_cases() {
    assert_eq!(
        waypoint_from_line_and_distance(-33.0, 18.0, -32.0, 18.0, 0.0),
        (-33.0, 18.0)
    );
    let lat_offset = 0.01f64;
    let dist = (RADIUS_OF_EARTH as f32) * core::f32::consts::PI / 180.0 * lat_offset as f32;
    for (sign, expected) in [(1.0f32, -33.0 + lat_offset), (-1.0, -33.0 - lat_offset)] {
        let (lat, lon) =
            waypoint_from_line_and_distance(-33.0, 18.0, -33.0 + lat_offset, 18.0, sign * dist);
        float_eq(expected, lat);
        assert!((lon - 18.0).abs() < 1e-9);
    }
}

#[test]
fn haversine_distance_matches_projection_for_short_ranges() {
    let proj = fixture();
    let (lat, lon) = proj.reproject(30.0, -40.0);
    let d = distance_to(proj.ref_lat(), proj.ref_lon(), lat, lon);
    assert!((d - 50.0).abs() < 1e-3, "{d}");
}
