//! Geofence and rally points (PX4 `navigator/geofence.cpp`,
//! `navigator/GeofenceBreachAvoidance/geofence_breach_avoidance.cpp`, `navigator/rtl.cpp`'s
//! destination choice, `geofence_params.c`, `rtl_params.c`).
//!
//! - The fence is inclusion and exclusion polygons and circles: a point is inside when it is
//!   inside at least one inclusion region (if there is one) and in no exclusion region
//!   (`Geofence::isInsidePolygonOrCircle`). GF_MAX_HOR_DIST and GF_MAX_VER_DIST bound the
//!   distance from home and the altitude above it (0 = no bound).
//! - With GF_PREDICT the point tested is where the vehicle would stop: its position plus the
//!   braking distance along its velocity (`computeBrakingDistanceMultirotor`: a jerk-limited
//!   stop from the current speed, plus the distance flown in one 0.2 s check interval).
//! - A breach's Hold goes to a point inside the fence on the vehicle's track
//!   (`generateLoiterPointForMultirotor`): the braking point, or, when the fence is nearer,
//!   the fence's edge on the track less the minimum distance to it.
//! - A mission whose positions leave the fence is infeasible; the first such item is named.
//! - Return's destination is the nearest of home and the rally points (RTL_TYPE 0), or the
//!   nearest rally point and home only without one (RTL_TYPE 1).
//!
//! Positions are latitude/longitude; a polygon test projects the vertices about the point
//! tested (PX4's azimuthal equidistant `MapProjection`), so a fence is exact wherever it is.

use core::fmt;

use super::mission::{Horizontal, Mission};
use crate::geo::MapProjection;
use crate::math::Vec3;
use crate::trajectory::velocity_smoothing::VelocitySmoothing;
use serde::{Deserialize, Serialize};

/// Largest number of fence items (polygon vertices and circles) a fence may hold.
pub const MAX_FENCE_ITEMS: usize = 64;
/// Largest number of rally points (PX4's dataman holds 8 safe points).
pub const MAX_RALLY_POINTS: usize = 8;
/// PX4 checks the fence every 0.2 s (`GEOFENCE_CHECK_INTERVAL_US`); the braking distance
/// includes the distance flown in one interval.
pub const CHECK_INTERVAL_S: f32 = 0.2;

/// A position on the earth.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GeoPoint {
    /// Latitude [deg].
    pub lat: f64,
    /// Longitude [deg].
    pub lon: f64,
}

impl GeoPoint {
    /// The point at (`lat`, `lon`) [deg].
    pub const fn new(lat: f64, lon: f64) -> Self {
        Self { lat, lon }
    }

    fn is_valid(&self) -> bool {
        self.lat.is_finite()
            && self.lon.is_finite()
            && (-90.0..=90.0).contains(&self.lat)
            && (-180.0..=180.0).contains(&self.lon)
    }

    /// North/east of `self` [m] to `other`.
    fn offset_to(&self, other: &GeoPoint) -> (f64, f64) {
        MapProjection::new(self.lat, self.lon).project(other.lat, other.lon)
    }

    /// The point `distance` [m] from `self` along `bearing` [rad].
    fn moved(&self, bearing: f32, distance: f32) -> GeoPoint {
        let (sin, cos) = f64::from(bearing).sin_cos();
        let d = f64::from(distance);
        let (lat, lon) = MapProjection::new(self.lat, self.lon).reproject(d * cos, d * sin);
        GeoPoint { lat, lon }
    }

    /// Horizontal distance [m] to `other`.
    pub fn distance_to(&self, other: &GeoPoint) -> f32 {
        let (n, e) = self.offset_to(other);
        n.hypot(e) as f32
    }
}

crate::named_enum! {
    /// The shape and sense of one fence region (the MAV_CMD_NAV_FENCE_* item it came from).
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum RegionKind: "fence region kind" as u8 {
        /// Inside the polygon is allowed (FENCE_POLYGON_VERTEX_INCLUSION).
        #[default]
        InclusionPolygon = 0 => "inclusion_polygon",
        /// Inside the polygon is forbidden (FENCE_POLYGON_VERTEX_EXCLUSION).
        ExclusionPolygon = 1 => "exclusion_polygon",
        /// Inside the circle is allowed (FENCE_CIRCLE_INCLUSION).
        InclusionCircle = 2 => "inclusion_circle",
        /// Inside the circle is forbidden (FENCE_CIRCLE_EXCLUSION).
        ExclusionCircle = 3 => "exclusion_circle",
    }
}

impl RegionKind {
    /// `true` for the regions that allow their inside.
    pub fn is_inclusion(self) -> bool {
        matches!(self, Self::InclusionPolygon | Self::InclusionCircle)
    }

    /// `true` for circles.
    pub fn is_circle(self) -> bool {
        matches!(self, Self::InclusionCircle | Self::ExclusionCircle)
    }
}

/// One region: a polygon's vertices (`first..first + count` of the fence's points) or a
/// circle (its centre at `first`, `count` 1, and its radius).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FenceRegion {
    /// Shape and sense.
    pub kind: RegionKind,
    /// Index of the first point.
    pub first: u16,
    /// Number of points (1 for a circle).
    pub count: u16,
    /// A circle's radius [m] (0 for a polygon).
    pub radius: f32,
}

/// Why a fence region cannot be stored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FenceProblem {
    /// A polygon with fewer than three vertices.
    TooFewVertices(usize),
    /// A circle's radius is not a positive finite number.
    BadRadius(f32),
    /// A latitude or longitude is not finite or out of range.
    BadPosition,
    /// More points than [`MAX_FENCE_ITEMS`].
    TooManyItems,
}

impl fmt::Display for FenceProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::TooFewVertices(n) => write!(f, "a polygon needs at least 3 vertices, not {n}"),
            Self::BadRadius(r) => write!(f, "circle radius {r} must be a positive number"),
            Self::BadPosition => write!(f, "latitude/longitude out of range"),
            Self::TooManyItems => write!(f, "at most {MAX_FENCE_ITEMS} fence items are supported"),
        }
    }
}

/// A fence: regions over a fixed pool of points (fixed size, no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geofence {
    #[serde(with = "crate::serde_array")]
    regions: [FenceRegion; MAX_FENCE_ITEMS],
    region_count: u16,
    #[serde(with = "crate::serde_array")]
    points: [GeoPoint; MAX_FENCE_ITEMS],
    point_count: u16,
}

impl Default for Geofence {
    fn default() -> Self {
        Self::EMPTY
    }
}

/// One region with its points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region<'a> {
    /// Shape and sense.
    pub kind: RegionKind,
    /// A polygon's vertices, or a circle's centre (one point).
    pub points: &'a [GeoPoint],
    /// A circle's radius [m].
    pub radius: f32,
}

impl Region<'_> {
    /// `true` if `p` is inside the region (on a polygon's edge counts as either side, as in
    /// PX4's crossing test).
    pub fn contains(&self, p: &GeoPoint) -> bool {
        if self.kind.is_circle() {
            return self
                .points
                .first()
                .is_some_and(|c| c.distance_to(p) <= self.radius);
        }
        // Crossing number with `p` at the origin of a plane tangent at `p`.
        let projection = MapProjection::new(p.lat, p.lon);
        let local = |v: &GeoPoint| projection.project(v.lat, v.lon);
        let mut inside = false;
        let Some(last) = self.points.last() else {
            return false;
        };
        let mut j = local(last);
        for v in self.points {
            let i = local(v);
            if (i.1 > 0.0) != (j.1 > 0.0) {
                // Where the edge crosses east = 0: north there.
                let north = i.0 + (j.0 - i.0) * (0.0 - i.1) / (j.1 - i.1);
                if north > 0.0 {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside
    }
}

impl Geofence {
    /// No regions: everywhere is inside.
    pub const EMPTY: Geofence = Geofence {
        regions: [FenceRegion {
            kind: RegionKind::InclusionPolygon,
            first: 0,
            count: 0,
            radius: 0.0,
        }; MAX_FENCE_ITEMS],
        region_count: 0,
        points: [GeoPoint { lat: 0.0, lon: 0.0 }; MAX_FENCE_ITEMS],
        point_count: 0,
    };

    /// `true` without regions.
    pub fn is_empty(&self) -> bool {
        self.region_count == 0
    }

    /// Number of points (vertices and circle centres): the fence's item count.
    pub fn item_count(&self) -> usize {
        usize::from(self.point_count)
    }

    /// Adds a polygon.
    pub fn push_polygon(
        &mut self,
        inclusion: bool,
        vertices: &[GeoPoint],
    ) -> Result<(), FenceProblem> {
        if vertices.len() < 3 {
            return Err(FenceProblem::TooFewVertices(vertices.len()));
        }
        let kind = if inclusion {
            RegionKind::InclusionPolygon
        } else {
            RegionKind::ExclusionPolygon
        };
        self.push(kind, vertices, 0.0)
    }

    /// Adds a circle of `radius` [m] about `center`.
    pub fn push_circle(
        &mut self,
        inclusion: bool,
        center: GeoPoint,
        radius: f32,
    ) -> Result<(), FenceProblem> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(FenceProblem::BadRadius(radius));
        }
        let kind = if inclusion {
            RegionKind::InclusionCircle
        } else {
            RegionKind::ExclusionCircle
        };
        self.push(kind, &[center], radius)
    }

    fn push(
        &mut self,
        kind: RegionKind,
        points: &[GeoPoint],
        radius: f32,
    ) -> Result<(), FenceProblem> {
        if !points.iter().all(GeoPoint::is_valid) {
            return Err(FenceProblem::BadPosition);
        }
        let first = usize::from(self.point_count);
        let region = usize::from(self.region_count);
        if first + points.len() > MAX_FENCE_ITEMS || region >= MAX_FENCE_ITEMS {
            return Err(FenceProblem::TooManyItems);
        }
        self.points[first..first + points.len()].copy_from_slice(points);
        self.regions[region] = FenceRegion {
            kind,
            first: first as u16,
            count: points.len() as u16,
            radius,
        };
        self.point_count += points.len() as u16;
        self.region_count += 1;
        Ok(())
    }

    /// The regions in order.
    pub fn regions(&self) -> impl Iterator<Item = Region<'_>> + '_ {
        self.regions[..usize::from(self.region_count)]
            .iter()
            .map(|r| {
                let first = usize::from(r.first).min(MAX_FENCE_ITEMS);
                let end = (first + usize::from(r.count)).min(MAX_FENCE_ITEMS);
                Region {
                    kind: r.kind,
                    points: &self.points[first..end],
                    radius: r.radius,
                }
            })
    }

    /// The stored regions as they are (for the wire).
    pub fn raw_parts(&self) -> (&[FenceRegion], &[GeoPoint]) {
        (
            &self.regions[..usize::from(self.region_count).min(MAX_FENCE_ITEMS)],
            &self.points[..usize::from(self.point_count).min(MAX_FENCE_ITEMS)],
        )
    }

    /// A fence from stored regions, checked again (each region's points in range, polygons
    /// of 3 or more, circles with a radius).
    pub fn from_raw_parts(
        regions: &[FenceRegion],
        points: &[GeoPoint],
    ) -> Result<Self, FenceProblem> {
        let mut fence = Geofence::EMPTY;
        for r in regions {
            let first = usize::from(r.first);
            let end = first + usize::from(r.count);
            let pts = points.get(first..end).ok_or(FenceProblem::TooManyItems)?;
            match r.kind {
                RegionKind::InclusionPolygon | RegionKind::ExclusionPolygon => {
                    fence.push_polygon(r.kind.is_inclusion(), pts)?
                }
                RegionKind::InclusionCircle | RegionKind::ExclusionCircle => {
                    let [c] = pts else {
                        return Err(FenceProblem::TooFewVertices(pts.len()));
                    };
                    fence.push_circle(r.kind.is_inclusion(), *c, r.radius)?
                }
            }
        }
        Ok(fence)
    }

    /// `true` if `p` is allowed by the regions: inside an inclusion region (when there is
    /// one) and outside every exclusion region (`isInsidePolygonOrCircle`).
    pub fn contains(&self, p: &GeoPoint) -> bool {
        let mut had_inclusion = false;
        let mut inside_inclusion = false;
        for region in self.regions() {
            if region.kind.is_inclusion() {
                had_inclusion = true;
                inside_inclusion |= region.contains(p);
            } else if region.contains(p) {
                return false;
            }
        }
        !had_inclusion || inside_inclusion
    }
}

crate::named_enum! {
    /// What a breach does (PX4 GF_ACTION; its numbers). Terminate needs a termination output
    /// this stack does not have.
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum GeofenceAction: "geofence action" as u8 {
        /// Nothing (the fence is not checked in flight).
        None = 0 => "none",
        /// A warning to the ground station only.
        Warning = 1 => "warning",
        /// Hold at a point inside the fence on the vehicle's track.
        #[default]
        Hold = 2 => "hold",
        /// Return (to home or the nearest rally point).
        Return = 3 => "return",
        /// Land where the vehicle is.
        Land = 5 => "land",
    }
}

/// Geofence parameters (PX4 names).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeofenceParams {
    /// What a breach does (GF_ACTION).
    pub action: GeofenceAction,
    /// Largest horizontal distance from home [m]; 0 = no bound (GF_MAX_HOR_DIST).
    pub max_horizontal_distance: f32,
    /// Largest altitude above home [m]; 0 = no bound (GF_MAX_VER_DIST).
    pub max_vertical_distance: f32,
    /// Test where the vehicle would stop, not where it is (GF_PREDICT).
    pub predict: bool,
}

impl Default for GeofenceParams {
    fn default() -> Self {
        Self {
            action: GeofenceAction::Hold,
            max_horizontal_distance: 0.0,
            max_vertical_distance: 0.0,
            predict: true,
        }
    }
}

/// The position loop's limits the braking distance follows (PX4 MPC_* names).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BrakingParams {
    /// Horizontal acceleration [m/s²] (MPC_ACC_HOR).
    pub acc_hor: f32,
    /// Jerk [m/s³] (MPC_JERK_AUTO).
    pub jerk: f32,
    /// Upward acceleration [m/s²] (MPC_ACC_UP_MAX).
    pub acc_up: f32,
    /// Downward acceleration [m/s²] (MPC_ACC_DOWN_MAX).
    pub acc_down: f32,
}

impl Default for BrakingParams {
    fn default() -> Self {
        Self {
            acc_hor: 3.0,
            jerk: 4.0,
            acc_up: 4.0,
            acc_down: 3.0,
        }
    }
}

/// Distance to stop from `speed` [m/s] at `accel` and `jerk`, starting at `accel_delay`
/// (PX4's worst case: still accelerating), plus one check interval's flight.
fn stopping_distance(speed: f32, accel: f32, jerk: f32, accel_delay: f32) -> f32 {
    if !(speed.is_finite() && accel > 0.0 && jerk > 0.0) {
        return 0.0;
    }
    let mut predictor = VelocitySmoothing::new(jerk, accel, speed);
    predictor.reset(accel_delay, speed, 0.0);
    predictor.update_durations(0.0);
    let t = predictor.total_time();
    predictor.update_traj(t, 1.0);
    predictor.state().x.max(0.0) + CHECK_INTERVAL_S * speed
}

impl BrakingParams {
    /// Horizontal braking distance from `speed` [m/s] (`computeBrakingDistanceMultirotor`).
    pub fn horizontal(&self, speed: f32) -> f32 {
        stopping_distance(speed, self.acc_hor, self.jerk, self.acc_hor)
    }

    /// Vertical braking distance [m] from `climb_rate` [m/s, up positive], signed like it
    /// (`computeVerticalBrakingDistanceMultirotor`).
    pub fn vertical(&self, climb_rate: f32) -> f32 {
        let accel = if climb_rate > 0.0 {
            self.acc_down
        } else {
            self.acc_up
        };
        climb_rate.signum()
            * stopping_distance(
                climb_rate.abs(),
                accel,
                self.jerk,
                self.acc_up.max(self.acc_down),
            )
    }

    /// How far from the fence a hold point stays [m] (`updateMinHorDistToFenceMultirotor`:
    /// twice the distance to bring the acceleration to zero from standstill).
    pub fn min_horizontal_distance(&self) -> f32 {
        2.0 * stopping_distance(0.0, self.acc_hor, self.jerk, self.acc_hor)
    }

    /// How far below the altitude bound a hold stays [m] (`updateMinVertDistToFenceMultirotor`).
    pub fn min_vertical_distance(&self) -> f32 {
        2.0 * stopping_distance(
            0.0,
            self.acc_down,
            self.jerk,
            self.acc_up.max(self.acc_down),
        )
    }
}

/// Which bounds a position breaks (PX4 `geofence_result` flags).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Breach {
    /// Farther from home than GF_MAX_HOR_DIST.
    pub distance_to_home: bool,
    /// Higher above home than GF_MAX_VER_DIST.
    pub altitude: bool,
    /// Outside the fence's regions.
    pub fence: bool,
}

impl Breach {
    /// `true` if any bound is broken.
    pub fn any(&self) -> bool {
        self.distance_to_home || self.altitude || self.fence
    }
}

impl fmt::Display for Breach {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = [""; 3];
        let mut n = 0;
        for (on, text) in [
            (self.fence, "outside the fence"),
            (self.distance_to_home, "beyond GF_MAX_HOR_DIST from home"),
            (self.altitude, "above GF_MAX_VER_DIST"),
        ] {
            if on {
                parts[n] = text;
                n += 1;
            }
        }
        for (i, p) in parts[..n].iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            f.write_str(p)?;
        }
        Ok(())
    }
}

/// Where a position is tested against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FenceBounds<'a> {
    /// The regions.
    pub fence: &'a Geofence,
    /// The bounds around home.
    pub params: &'a GeofenceParams,
    /// Home.
    pub home: GeoPoint,
}

impl FenceBounds<'_> {
    /// Which bounds `p` at `altitude` [m above home] breaks.
    pub fn breach(&self, p: &GeoPoint, altitude: f32) -> Breach {
        let hor = self.params.max_horizontal_distance;
        let ver = self.params.max_vertical_distance;
        Breach {
            distance_to_home: hor > 0.0 && self.home.distance_to(p) > hor,
            altitude: ver > 0.0 && altitude > ver,
            fence: !self.fence.contains(p),
        }
    }

    /// `true` if nothing bounds the flight.
    pub fn is_unbounded(&self) -> bool {
        self.fence.is_empty()
            && self.params.max_horizontal_distance <= 0.0
            && self.params.max_vertical_distance <= 0.0
    }
}

/// The vehicle as the breach check sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FenceInput {
    /// Where it is.
    pub position: GeoPoint,
    /// Altitude above home [m].
    pub altitude: f32,
    /// Velocity, NED [m/s].
    pub velocity: Vec3,
}

/// A breach check's verdict and where a Hold should go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FenceCheck {
    /// The bounds the tested point breaks.
    pub breach: Breach,
    /// Where a Hold should hold.
    pub hold: GeoPoint,
    /// The hold's altitude above home [m].
    pub hold_altitude: f32,
}

/// Tests the vehicle against the bounds (PX4 `Navigator::geofence_breach_check`): with
/// GF_PREDICT the point where it would stop, else where it is; and the hold point of a breach
/// (`generateLoiterPointForMultirotor`, `generateLoiterAltitudeForMulticopter`).
pub fn check(bounds: &FenceBounds<'_>, braking: &BrakingParams, input: &FenceInput) -> FenceCheck {
    let speed = input.velocity.xy().norm();
    let bearing = input.velocity.y.atan2(input.velocity.x);
    let climb_rate = -input.velocity.z;
    let (distance, vertical) = if bounds.params.predict {
        (braking.horizontal(speed), braking.vertical(climb_rate))
    } else {
        (0.0, 0.0)
    };
    let test_point = input.position.moved(bearing, distance);
    let breach = bounds.breach(&test_point, input.altitude + vertical);
    let braking_distance = braking.horizontal(speed);
    let min_distance = braking.min_horizontal_distance();
    let hold = if breach.fence {
        // The fence's edge on the track, to within 0.5 m (PX4's binary search).
        let (mut lo, mut hi) = (0.0f32, distance);
        while hi - lo > 0.5 {
            let mid = 0.5 * (lo + hi);
            if bounds.fence.contains(&input.position.moved(bearing, mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let edge = 0.5 * (lo + hi);
        if braking_distance > edge - min_distance {
            input.position.moved(bearing, edge - min_distance)
        } else {
            input.position.moved(bearing, braking_distance)
        }
    } else if breach.distance_to_home {
        // On the line from home through the test point, inside the bound.
        let (n, e) = bounds.home.offset_to(&test_point);
        let toward = (e as f32).atan2(n as f32);
        let radius = (bounds.params.max_horizontal_distance - min_distance).max(0.0);
        bounds.home.moved(toward, radius)
    } else if speed > 0.5 {
        input.position.moved(bearing, braking_distance)
    } else {
        input.position
    };
    let hold_altitude = if breach.altitude {
        input.altitude + braking.vertical(climb_rate) - braking.min_vertical_distance()
    } else {
        input.altitude
    };
    FenceCheck {
        breach,
        hold,
        hold_altitude: if bounds.params.max_vertical_distance > 0.0 {
            hold_altitude.min(bounds.params.max_vertical_distance - braking.min_vertical_distance())
        } else {
            hold_altitude
        },
    }
}

/// A mission item that leaves the bounds, and which bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FenceViolation {
    /// 0-based index of the item.
    pub item: usize,
    /// The bounds it breaks.
    pub breach: Breach,
}

impl fmt::Display for FenceViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "item {} is {}", self.item + 1, self.breach)
    }
}

/// The first item of `mission` whose position breaks the bounds (PX4
/// `FeasibilityChecker::checkGeofence`: every item with a position, tested with
/// `checkPointAgainstAllGeofences`). Local items are offsets from home; an item without a
/// position is where the previous one ended; NaN altitudes keep the previous altitude.
/// Without a home (NaN) an item whose position is not known (local, or none yet) is checked
/// for its altitude only: the commander checks it again when the mission starts.
pub fn mission_violation(bounds: &FenceBounds<'_>, mission: &Mission) -> Option<FenceViolation> {
    if bounds.is_unbounded() {
        return None;
    }
    let home = MapProjection::new(bounds.home.lat, bounds.home.lon);
    let mut here = bounds.home;
    let mut altitude = 0.0f32;
    for (index, item) in mission.items().iter().enumerate() {
        if !item.kind.is_navigation() {
            continue;
        }
        match item.horizontal {
            Horizontal::Global { lat, lon } => here = GeoPoint::new(lat, lon),
            Horizontal::Local { north, east } => {
                let (lat, lon) = home.reproject(f64::from(north), f64::from(east));
                here = GeoPoint::new(lat, lon);
            }
            Horizontal::Here => {}
        }
        if item.altitude.is_finite() {
            altitude = item.altitude;
        }
        let mut breach = bounds.breach(&here, altitude);
        if !(here.lat.is_finite() && here.lon.is_finite()) {
            breach.fence = false;
            breach.distance_to_home = false;
        }
        if breach.any() {
            return Some(FenceViolation {
                item: index,
                breach,
            });
        }
    }
    None
}

/// One rally point (PX4's safe point, MAV_CMD_NAV_RALLY_POINT).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RallyPoint {
    /// Where.
    pub position: GeoPoint,
    /// Altitude [m]: above home if `relative`, else above mean sea level.
    pub altitude: f32,
    /// The altitude is above home (MAV_FRAME_GLOBAL_RELATIVE_ALT*).
    pub relative: bool,
}

impl RallyPoint {
    /// The altitude above home [m] of a home at `home_alt` [m AMSL].
    pub fn altitude_above_home(&self, home_alt: f32) -> f32 {
        if self.relative {
            self.altitude
        } else {
            self.altitude - home_alt
        }
    }
}

/// The rally points (fixed size).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RallyPoints {
    points: [RallyPoint; MAX_RALLY_POINTS],
    count: u8,
}

impl RallyPoints {
    /// No rally points.
    pub const EMPTY: RallyPoints = RallyPoints {
        points: [RallyPoint {
            position: GeoPoint { lat: 0.0, lon: 0.0 },
            altitude: 0.0,
            relative: true,
        }; MAX_RALLY_POINTS],
        count: 0,
    };

    /// Rally points from `points`: at most [`MAX_RALLY_POINTS`], each in range and finite.
    /// The index of the first that is not, if one is not.
    pub fn new(points: &[RallyPoint]) -> Result<Self, usize> {
        let mut out = Self::EMPTY;
        for (i, p) in points.iter().enumerate() {
            if i >= MAX_RALLY_POINTS || !p.position.is_valid() || !p.altitude.is_finite() {
                return Err(i);
            }
            out.points[i] = *p;
        }
        out.count = points.len() as u8;
        Ok(out)
    }

    /// The points.
    pub fn points(&self) -> &[RallyPoint] {
        &self.points[..usize::from(self.count).min(MAX_RALLY_POINTS)]
    }

    /// `true` without points.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }
}

crate::named_enum! {
    /// Where Return goes (PX4 RTL_TYPE; its numbers). A mission landing pattern (DO_LAND_START)
    /// is not supported, so PX4's 2 (the mission path to its landing) is not offered, and 3
    /// (the closest of home, landing pattern and rally point) is 0.
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum ReturnType: "return type" as u8 {
        /// The closest of home and the rally points.
        #[default]
        Closest = 0 => "closest",
        /// The closest rally point; home only without one.
        RallyFirst = 1 => "rally",
        /// As `closest` (there are no mission landing patterns).
        ClosestDestination = 3 => "closest_destination",
    }
}

/// Where a return from `position` goes: `None` for home, or the rally point chosen
/// (`RTL::findRtlDestination`: the horizontally closest).
pub fn return_destination(
    kind: ReturnType,
    rally: &RallyPoints,
    home: GeoPoint,
    position: GeoPoint,
) -> Option<RallyPoint> {
    let nearest = rally.points().iter().copied().min_by(|a, b| {
        position
            .distance_to(&a.position)
            .total_cmp(&position.distance_to(&b.position))
    })?;
    match kind {
        ReturnType::RallyFirst => Some(nearest),
        ReturnType::Closest | ReturnType::ClosestDestination => {
            (position.distance_to(&nearest.position) < position.distance_to(&home))
                .then_some(nearest)
        }
    }
}

#[cfg(test)]
#[path = "geofence/tests.rs"]
mod tests;
