//! Geodesy as PX4's `src/lib/geo/geo.cpp`: great-circle bearing (seed paper Eq. 7), haversine
//! distance, the azimuthal-equidistant local projection `MapProjection` and its inverse, and
//! the waypoint helpers the navigator uses. Latitudes and longitudes are degrees in `f64`
//! (PX4 uses double there); local coordinates are metres, x north and y east.

use crate::math::{wrap_pi, wrap_pi_f64};
use serde::{Deserialize, Serialize};

/// Earth radius [m], PX4 `CONSTANTS_RADIUS_OF_EARTH`.
pub const RADIUS_OF_EARTH: f64 = 6_371_000.0;

/// Initial great-circle bearing from point 1 to point 2 [rad], 0 = north, +π/2 = east
/// (PX4 `get_bearing_to_next_waypoint`; seed paper Eq. 7):
/// `atan2(sin Δλ cos φ2, cos φ1 sin φ2 − sin φ1 cos φ2 cos Δλ)`.
/// The trigonometry is in double; as in PX4 the two atan2 arguments are rounded to `f32`.
pub fn bearing_to(lat1_deg: f64, lon1_deg: f64, lat2_deg: f64, lon2_deg: f64) -> f32 {
    let lat1 = lat1_deg.to_radians();
    let lat2 = lat2_deg.to_radians();
    let d_lon = (lon2_deg - lon1_deg).to_radians();
    let cos_lat2 = lat2.cos();
    let y = d_lon.sin() * cos_lat2;
    let x = lat1.cos() * lat2.sin() - lat1.sin() * cos_lat2 * d_lon.cos();
    wrap_pi((y as f32).atan2(x as f32))
}

/// Haversine great-circle distance [m] (PX4 `get_distance_to_next_waypoint`).
pub fn distance_to(lat1_deg: f64, lon1_deg: f64, lat2_deg: f64, lon2_deg: f64) -> f64 {
    let lat1 = lat1_deg.to_radians();
    let lat2 = lat2_deg.to_radians();
    let d_lat = lat2 - lat1;
    let d_lon = (lon2_deg - lon1_deg).to_radians();
    let a = (d_lat / 2.0).sin().powi(2) + (d_lon / 2.0).sin().powi(2) * lat1.cos() * lat2.cos();
    let c = a.sqrt().atan2((1.0 - a).sqrt());
    2.0 * RADIUS_OF_EARTH * c
}

/// North/east vector [m] from point 1 to point 2 on the sphere
/// (PX4 `get_vector_to_next_waypoint`).
pub fn vector_to(lat1_deg: f64, lon1_deg: f64, lat2_deg: f64, lon2_deg: f64) -> (f64, f64) {
    let lat1 = lat1_deg.to_radians();
    let lat2 = lat2_deg.to_radians();
    let d_lon = (lon2_deg - lon1_deg).to_radians();
    let north = RADIUS_OF_EARTH * (lat1.cos() * lat2.sin() - lat1.sin() * lat2.cos() * d_lon.cos());
    let east = RADIUS_OF_EARTH * d_lon.sin() * lat2.cos();
    (north, east)
}

/// Flat-earth north/east vector [m] with the longitude difference wrapped across the
/// antimeridian (PX4 `get_vector_to_next_waypoint_fast`).
pub fn vector_to_fast(lat1_deg: f64, lon1_deg: f64, lat2_deg: f64, lon2_deg: f64) -> (f64, f64) {
    let lat1 = lat1_deg.to_radians();
    let d_lat = lat2_deg.to_radians() - lat1;
    let d_lon = wrap_pi_f64((lon2_deg - lon1_deg).to_radians());
    (
        RADIUS_OF_EARTH * d_lat,
        RADIUS_OF_EARTH * d_lon * lat1.cos(),
    )
}

/// Adds a north/east offset [m] to a position with the flat-earth approximation, wrapping the
/// longitude to [−180°, 180°) (PX4 `add_vector_to_global_position`).
pub fn add_vector(lat_deg: f64, lon_deg: f64, north: f64, east: f64) -> (f64, f64) {
    let lat = lat_deg.to_radians();
    let lat_res = lat + north / RADIUS_OF_EARTH;
    let lon_res = lon_deg.to_radians() + east / (RADIUS_OF_EARTH * lat.cos());
    (lat_res.to_degrees(), wrap_pi_f64(lon_res).to_degrees())
}

/// The point reached by travelling `distance` [m] along the great circle with initial
/// `bearing` [rad] (PX4 `waypoint_from_heading_and_distance`).
pub fn waypoint_from_heading_and_distance(
    lat_deg: f64,
    lon_deg: f64,
    bearing: f32,
    distance: f32,
) -> (f64, f64) {
    let bearing = f64::from(bearing).rem_euclid(2.0 * core::f64::consts::PI);
    let ratio = f64::from(distance) / RADIUS_OF_EARTH;
    let lat = lat_deg.to_radians();
    let lon = lon_deg.to_radians();
    let lat_t = (lat.sin() * ratio.cos() + lat.cos() * ratio.sin() * bearing.cos()).asin();
    let lon_t = lon
        + (bearing.sin() * ratio.sin() * lat.cos()).atan2(ratio.cos() - lat.sin() * lat_t.sin());
    (lat_t.to_degrees(), wrap_pi_f64(lon_t).to_degrees())
}

/// The point `distance` [m] from A along the great circle towards B; a negative distance goes
/// away from B (PX4 `create_waypoint_from_line_and_dist`).
pub fn waypoint_from_line_and_distance(
    lat_a: f64,
    lon_a: f64,
    lat_b: f64,
    lon_b: f64,
    distance: f32,
) -> (f64, f64) {
    if distance.abs() < f32::EPSILON {
        return (lat_a, lon_a);
    }
    let heading = bearing_to(lat_a, lon_a, lat_b, lon_b);
    waypoint_from_heading_and_distance(lat_a, lon_a, heading, distance)
}

/// Signed cross-track error to the line start → end (PX4 `get_distance_to_line`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrosstrackError {
    /// The position is beyond the end point (relative to the track direction).
    pub past_end: bool,
    /// Distance to the line [m], positive right of the track.
    pub distance: f32,
    /// Bearing from the position to the closest point of the line [rad].
    pub bearing: f32,
}

/// Cross-track error of `now` relative to the great-circle line start → end; `None` when
/// `now` is within 0.1 m of the end point (the direction is undefined there), as PX4's −1.
pub fn distance_to_line(
    now: (f64, f64),
    start: (f64, f64),
    end: (f64, f64),
) -> Option<CrosstrackError> {
    let dist_to_end = distance_to(now.0, now.1, end.0, end.1) as f32;
    if dist_to_end < 0.1 {
        return None;
    }
    let bearing_end = bearing_to(now.0, now.1, end.0, end.1);
    let bearing_track = bearing_to(start.0, start.1, end.0, end.1);
    let bearing_diff = wrap_pi(bearing_track - bearing_end);
    let half_pi = core::f32::consts::FRAC_PI_2;
    if !(-half_pi..=half_pi).contains(&bearing_diff) {
        return Some(CrosstrackError {
            past_end: true,
            distance: 0.0,
            bearing: 0.0,
        });
    }
    let bearing = if bearing_diff.sin() >= 0.0 {
        wrap_pi(bearing_track - half_pi)
    } else {
        wrap_pi(bearing_track + half_pi)
    };
    Some(CrosstrackError {
        past_end: false,
        distance: dist_to_end * bearing_diff.sin(),
        bearing,
    })
}

/// 3-D distance between two global positions, `(total, horizontal, |vertical|)` [m]
/// (PX4 `get_distance_to_point_global_wgs84`, altitudes in metres).
pub fn distance_global(
    lat_now: f64,
    lon_now: f64,
    alt_now: f32,
    lat_next: f64,
    lon_next: f64,
    alt_next: f32,
) -> (f32, f32, f32) {
    let dxy = distance_to(lat_now, lon_now, lat_next, lon_next) as f32;
    let dz = alt_now - alt_next;
    ((dxy * dxy + dz * dz).sqrt(), dxy.abs(), dz.abs())
}

/// 3-D distance between two local positions, `(total, horizontal, |vertical|)` [m]
/// (PX4 `mavlink_wpm_distance_to_point_local`).
pub fn distance_local(now: [f32; 3], next: [f32; 3]) -> (f32, f32, f32) {
    let dx = next[0] - now[0];
    let dy = next[1] - now[1];
    let dz = next[2] - now[2];
    let dxy = (dx * dx + dy * dy).sqrt();
    ((dxy * dxy + dz * dz).sqrt(), dxy, dz.abs())
}

/// PX4's `MapProjection`: an azimuthal equidistant projection about a reference point,
/// mapping latitude/longitude to local north/east metres and back.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapProjection {
    ref_lat_rad: f64,
    ref_lon_rad: f64,
    ref_sin_lat: f64,
    ref_cos_lat: f64,
}

impl MapProjection {
    /// A projection about (`lat_deg`, `lon_deg`).
    pub fn new(lat_deg: f64, lon_deg: f64) -> Self {
        let ref_lat_rad = lat_deg.to_radians();
        Self {
            ref_lat_rad,
            ref_lon_rad: lon_deg.to_radians(),
            ref_sin_lat: ref_lat_rad.sin(),
            ref_cos_lat: ref_lat_rad.cos(),
        }
    }

    /// Reference latitude [deg].
    pub fn ref_lat(&self) -> f64 {
        self.ref_lat_rad.to_degrees()
    }

    /// Reference longitude [deg].
    pub fn ref_lon(&self) -> f64 {
        self.ref_lon_rad.to_degrees()
    }

    /// Local (north, east) [m] of a global position:
    /// c = acos(sin φ0 sin φ + cos φ0 cos φ cos Δλ), k = c / sin c,
    /// x = k (cos φ0 sin φ − sin φ0 cos φ cos Δλ) R, y = k cos φ sin Δλ R.
    pub fn project(&self, lat_deg: f64, lon_deg: f64) -> (f64, f64) {
        let lat = lat_deg.to_radians();
        let (sin_lat, cos_lat) = lat.sin_cos();
        let d_lon = lon_deg.to_radians() - self.ref_lon_rad;
        let cos_d_lon = d_lon.cos();
        let arg =
            (self.ref_sin_lat * sin_lat + self.ref_cos_lat * cos_lat * cos_d_lon).clamp(-1.0, 1.0);
        let c = arg.acos();
        let k = if c.abs() > 0.0 { c / c.sin() } else { 1.0 };
        let x = k
            * (self.ref_cos_lat * sin_lat - self.ref_sin_lat * cos_lat * cos_d_lon)
            * RADIUS_OF_EARTH;
        let y = k * cos_lat * d_lon.sin() * RADIUS_OF_EARTH;
        (x, y)
    }

    /// Global (lat, lon) [deg] of a local (north, east) position, the inverse of
    /// [`project`](Self::project).
    pub fn reproject(&self, x: f64, y: f64) -> (f64, f64) {
        let x_rad = x / RADIUS_OF_EARTH;
        let y_rad = y / RADIUS_OF_EARTH;
        let c = (x_rad * x_rad + y_rad * y_rad).sqrt();
        if c.abs() > 0.0 {
            let (sin_c, cos_c) = c.sin_cos();
            let lat = (cos_c * self.ref_sin_lat + (x_rad * sin_c * self.ref_cos_lat) / c).asin();
            let lon = self.ref_lon_rad
                + (y_rad * sin_c)
                    .atan2(c * self.ref_cos_lat * cos_c - x_rad * self.ref_sin_lat * sin_c);
            (lat.to_degrees(), lon.to_degrees())
        } else {
            (self.ref_lat_rad.to_degrees(), self.ref_lon_rad.to_degrees())
        }
    }
}

#[cfg(test)]
mod tests;
