//! MAVLink fence and rally items (MISSION_ITEM_INT with MAV_MISSION_TYPE_FENCE / RALLY,
//! mavlink devguide `services/mission.md`, PX4 `MavlinkMissionManager`'s checks) and the law's
//! [`Geofence`] and [`RallyPoints`], both ways.
//!
//! - Fence: MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION (5001) / _EXCLUSION (5002), one item
//!   per vertex, param1 the polygon's vertex count on each of them (consecutive items);
//!   MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION (5003) / _EXCLUSION (5004), param1 the radius [m].
//!   Their altitude is not used (as PX4). The fixed-wing return point (5000) is refused.
//! - Rally: MAV_CMD_NAV_RALLY_POINT (5100), altitude above mean sea level (GLOBAL, GLOBAL_INT)
//!   or above home (GLOBAL_RELATIVE_ALT, GLOBAL_RELATIVE_ALT_INT).
//! - x/y are degE7 in every global frame (the non-INT frames too, as for mission items).

use core::fmt;

use super::geofence::{
    FenceProblem, GeoPoint, Geofence, MAX_FENCE_ITEMS, MAX_RALLY_POINTS, RallyPoint, RallyPoints,
    RegionKind,
};
use super::mavlink_items::{
    MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT, MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, RawItem, deg_e7, degrees, frame_name,
};

/// MAV_CMD_NAV_FENCE_RETURN_POINT (fixed-wing: where to fly on a breach).
pub const MAV_CMD_NAV_FENCE_RETURN_POINT: u16 = 5000;
/// MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: param1 vertex count.
pub const MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: u16 = 5001;
/// MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: param1 vertex count.
pub const MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: u16 = 5002;
/// MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: param1 radius [m].
pub const MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: u16 = 5003;
/// MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: param1 radius [m].
pub const MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: u16 = 5004;
/// MAV_CMD_NAV_RALLY_POINT: a safe point to return to.
pub const MAV_CMD_NAV_RALLY_POINT: u16 = 5100;

/// What is wrong with a fence or rally item.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FenceItemProblem {
    /// A command that is not a fence (or rally) item.
    UnsupportedCommand(u16),
    /// A frame without a global position.
    UnsupportedFrame(u8),
    /// A polygon vertex whose count (param1) is not an integer of 3 or more, or whose
    /// polygon has another number of consecutive vertices.
    VertexCount {
        /// The count param1 declares.
        declared: f32,
        /// The consecutive vertices found.
        found: usize,
    },
    /// The region cannot be stored (radius, position, space).
    Region(FenceProblem),
    /// More rally points than [`MAX_RALLY_POINTS`].
    TooManyRallyPoints,
    /// A rally point's position or altitude is out of range.
    BadRallyPoint,
}

/// A refused fence or rally item, and which one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FenceItemError {
    /// 0-based sequence number of the item.
    pub index: usize,
    /// What is wrong.
    pub problem: FenceItemProblem,
}

impl FenceItemError {
    /// The MAV_MISSION_RESULT to answer the upload with: UNSUPPORTED (3), UNSUPPORTED_FRAME
    /// (2), NO_SPACE (4), INVALID_PARAM1 (6) for a count or radius, INVALID_PARAM5_X (10)
    /// for a position.
    pub fn mav_mission_result(&self) -> u8 {
        match self.problem {
            FenceItemProblem::UnsupportedCommand(_) => 3,
            FenceItemProblem::UnsupportedFrame(_) => 2,
            FenceItemProblem::Region(FenceProblem::TooManyItems)
            | FenceItemProblem::TooManyRallyPoints => 4,
            FenceItemProblem::VertexCount { .. }
            | FenceItemProblem::Region(FenceProblem::TooFewVertices(_))
            | FenceItemProblem::Region(FenceProblem::BadRadius(_)) => 6,
            FenceItemProblem::Region(FenceProblem::BadPosition)
            | FenceItemProblem::BadRallyPoint => 10,
        }
    }
}

impl fmt::Display for FenceItemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "item {}: ", self.index + 1)?;
        match self.problem {
            FenceItemProblem::UnsupportedCommand(MAV_CMD_NAV_FENCE_RETURN_POINT) => write!(
                f,
                "NAV_FENCE_RETURN_POINT (5000) is a fixed-wing item; a multicopter's breach holds, returns or lands (GF_ACTION)"
            ),
            FenceItemProblem::UnsupportedCommand(c) => write!(
                f,
                "command {c} is not a fence or rally item: supported are NAV_FENCE_POLYGON_VERTEX_INCLUSION (5001), _EXCLUSION (5002), NAV_FENCE_CIRCLE_INCLUSION (5003), _EXCLUSION (5004) and NAV_RALLY_POINT (5100)"
            ),
            FenceItemProblem::UnsupportedFrame(frame) => write!(
                f,
                "frame {frame} ({}) is not supported: GLOBAL (0), GLOBAL_RELATIVE_ALT (3), GLOBAL_INT (5), GLOBAL_RELATIVE_ALT_INT (6)",
                frame_name(frame).unwrap_or("unknown")
            ),
            FenceItemProblem::VertexCount { declared, found } => write!(
                f,
                "polygon vertex count (param1) {declared} does not match its {found} consecutive vertices (3 or more)"
            ),
            FenceItemProblem::Region(p) => write!(f, "{p}"),
            FenceItemProblem::TooManyRallyPoints => {
                write!(f, "at most {MAX_RALLY_POINTS} rally points are supported")
            }
            FenceItemProblem::BadRallyPoint => {
                write!(f, "rally point latitude/longitude/altitude out of range")
            }
        }
    }
}

impl std::error::Error for FenceItemError {}

fn position_of(index: usize, item: &RawItem) -> Result<GeoPoint, FenceItemError> {
    match item.frame {
        MAV_FRAME_GLOBAL
        | MAV_FRAME_GLOBAL_INT
        | MAV_FRAME_GLOBAL_RELATIVE_ALT
        | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => Ok(GeoPoint::new(degrees(item.x), degrees(item.y))),
        frame => Err(FenceItemError {
            index,
            problem: FenceItemProblem::UnsupportedFrame(frame),
        }),
    }
}

/// Converts a GCS's fence items to a [`Geofence`] (no items: no fence).
pub fn fence_from_raw(items: &[RawItem]) -> Result<Geofence, FenceItemError> {
    let mut fence = Geofence::EMPTY;
    let mut vertices = [GeoPoint::default(); MAX_FENCE_ITEMS];
    let mut index = 0;
    while let Some(item) = items.get(index) {
        let error = |problem| FenceItemError { index, problem };
        if index >= MAX_FENCE_ITEMS {
            return Err(error(FenceItemProblem::Region(FenceProblem::TooManyItems)));
        }
        let center = position_of(index, item)?;
        match item.command {
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION => {
                let declared = item.param1;
                // The consecutive vertices of the same polygon: same command, same count.
                let found = items[index..]
                    .iter()
                    .take_while(|v| {
                        v.command == item.command && v.param1.to_bits() == declared.to_bits()
                    })
                    .count();
                let n = declared as usize;
                if declared.fract() != 0.0
                    || !(3.0..=MAX_FENCE_ITEMS as f32).contains(&declared)
                    || found < n
                {
                    return Err(error(FenceItemProblem::VertexCount { declared, found }));
                }
                for (k, v) in items[index..index + n].iter().enumerate() {
                    vertices[k] = position_of(index + k, v)?;
                }
                let inclusion = item.command == MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION;
                fence
                    .push_polygon(inclusion, &vertices[..n])
                    .map_err(|p| error(FenceItemProblem::Region(p)))?;
                index += n;
            }
            MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION => {
                let inclusion = item.command == MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION;
                fence
                    .push_circle(inclusion, center, item.param1)
                    .map_err(|p| error(FenceItemProblem::Region(p)))?;
                index += 1;
            }
            command => return Err(error(FenceItemProblem::UnsupportedCommand(command))),
        }
    }
    Ok(fence)
}

/// Converts a GCS's rally items to [`RallyPoints`].
pub fn rally_from_raw(items: &[RawItem]) -> Result<RallyPoints, FenceItemError> {
    let mut points = [RallyPoint::default(); MAX_RALLY_POINTS];
    for (index, item) in items.iter().enumerate() {
        let error = |problem| FenceItemError { index, problem };
        if item.command != MAV_CMD_NAV_RALLY_POINT {
            return Err(error(FenceItemProblem::UnsupportedCommand(item.command)));
        }
        let position = position_of(index, item)?;
        let slot = points
            .get_mut(index)
            .ok_or(error(FenceItemProblem::TooManyRallyPoints))?;
        *slot = RallyPoint {
            position,
            altitude: item.z,
            relative: matches!(
                item.frame,
                MAV_FRAME_GLOBAL_RELATIVE_ALT | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            ),
        };
    }
    RallyPoints::new(&points[..items.len()]).map_err(|index| FenceItemError {
        index,
        problem: FenceItemProblem::BadRallyPoint,
    })
}

fn raw_at(command: u16, p: &GeoPoint, param1: f32, z: f32, frame: u8) -> RawItem {
    RawItem {
        command,
        frame,
        autocontinue: 0,
        param1,
        x: deg_e7(p.lat),
        y: deg_e7(p.lon),
        z,
        ..RawItem::default()
    }
}

/// The fence items a download returns for a fence that came from a file; the number written
/// to `out`.
pub fn raw_from_fence(fence: &Geofence, out: &mut [RawItem]) -> usize {
    let mut n = 0;
    for region in fence.regions() {
        let (command, param1) = match region.kind {
            RegionKind::InclusionPolygon => (
                MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                region.points.len() as f32,
            ),
            RegionKind::ExclusionPolygon => (
                MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                region.points.len() as f32,
            ),
            RegionKind::InclusionCircle => (MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, region.radius),
            RegionKind::ExclusionCircle => (MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, region.radius),
        };
        for p in region.points {
            let Some(slot) = out.get_mut(n) else {
                return n;
            };
            *slot = raw_at(command, p, param1, 0.0, MAV_FRAME_GLOBAL_INT);
            n += 1;
        }
    }
    n
}

/// The rally items a download returns for rally points that came from a file; the number
/// written to `out`.
pub fn raw_from_rally(rally: &RallyPoints, out: &mut [RawItem]) -> usize {
    let mut n = 0;
    for (slot, p) in out.iter_mut().zip(rally.points()) {
        let frame = if p.relative {
            MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        } else {
            MAV_FRAME_GLOBAL_INT
        };
        *slot = raw_at(MAV_CMD_NAV_RALLY_POINT, &p.position, 0.0, p.altitude, frame);
        n += 1;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vertex(command: u16, count: f32, lat: f64, lon: f64) -> RawItem {
        raw_at(
            command,
            &GeoPoint::new(lat, lon),
            count,
            0.0,
            MAV_FRAME_GLOBAL_INT,
        )
    }

    fn square(command: u16, lat: f64, lon: f64, d: f64) -> Vec<RawItem> {
        [(d, -d), (d, d), (-d, d), (-d, -d)]
            .iter()
            .map(|(a, b)| vertex(command, 4.0, lat + a, lon + b))
            .collect()
    }

    #[test]
    fn polygons_and_circles_become_the_fence_and_come_back_as_uploaded() {
        let mut items = square(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 47.0, 8.0, 0.01);
        items.extend(square(
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
            47.002,
            8.002,
            0.001,
        ));
        items.push(vertex(
            MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
            25.0,
            46.995,
            7.995,
        ));
        let fence = fence_from_raw(&items).expect("fence");
        assert_eq!(fence.regions().count(), 3);
        assert_eq!(fence.item_count(), 9);
        assert!(fence.contains(&GeoPoint::new(47.0, 8.0)));
        assert!(!fence.contains(&GeoPoint::new(47.002, 8.002)));
        assert!(!fence.contains(&GeoPoint::new(46.995, 7.995)));
        assert!(!fence.contains(&GeoPoint::new(47.02, 8.0)));
        let mut out = [RawItem::default(); MAX_FENCE_ITEMS];
        let n = raw_from_fence(&fence, &mut out);
        assert_eq!(&out[..n], &items[..]);
        assert_eq!(fence_from_raw(&[]), Ok(Geofence::EMPTY));
    }

    #[test]
    fn a_wrong_vertex_count_an_unknown_command_and_a_local_frame_are_refused_by_item() {
        let mut items = square(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 47.0, 8.0, 0.01);
        items[3].param1 = 3.0;
        let e = fence_from_raw(&items).expect_err("count");
        assert_eq!((e.index, e.mav_mission_result()), (0, 6));
        assert!(
            e.to_string()
                .contains("vertex count (param1) 4 does not match its 3"),
            "{e}"
        );
        let mut items = square(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 47.0, 8.0, 0.01);
        items.push(vertex(MAV_CMD_NAV_FENCE_RETURN_POINT, 0.0, 47.0, 8.0));
        let e = fence_from_raw(&items).expect_err("return point");
        assert_eq!((e.index, e.mav_mission_result()), (4, 3));
        assert!(
            e.to_string().starts_with("item 5: NAV_FENCE_RETURN_POINT"),
            "{e}"
        );
        let mut items = square(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 47.0, 8.0, 0.01);
        items[2].frame = 1;
        let e = fence_from_raw(&items).expect_err("frame");
        assert_eq!((e.index, e.mav_mission_result()), (2, 2));
        let circle = [vertex(MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, -5.0, 47.0, 8.0)];
        let e = fence_from_raw(&circle).expect_err("radius");
        assert_eq!(
            e.problem,
            FenceItemProblem::Region(FenceProblem::BadRadius(-5.0))
        );
        let two = [
            vertex(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, 2.0, 47.0, 8.0),
            vertex(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, 2.0, 47.1, 8.0),
        ];
        assert!(matches!(
            fence_from_raw(&two).map_err(|e| e.problem),
            Err(FenceItemProblem::VertexCount { found: 2, .. })
        ));
        let many =
            vec![vertex(MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 5.0, 47.0, 8.0); MAX_FENCE_ITEMS + 1];
        let e = fence_from_raw(&many).expect_err("space");
        assert_eq!((e.index, e.mav_mission_result()), (MAX_FENCE_ITEMS, 4));
    }

    #[test]
    fn rally_points_keep_their_altitude_reference_and_are_refused_past_eight() {
        let items = [
            raw_at(
                MAV_CMD_NAV_RALLY_POINT,
                &GeoPoint::new(47.0, 8.0),
                0.0,
                30.0,
                MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ),
            raw_at(
                MAV_CMD_NAV_RALLY_POINT,
                &GeoPoint::new(47.1, 8.0),
                0.0,
                520.0,
                MAV_FRAME_GLOBAL,
            ),
        ];
        let rally = rally_from_raw(&items).expect("rally");
        assert_eq!(rally.points().len(), 2);
        assert!(rally.points()[0].relative && !rally.points()[1].relative);
        assert!((rally.points()[1].altitude_above_home(500.0) - 20.0).abs() < 1e-6);
        let mut out = [RawItem::default(); MAX_RALLY_POINTS];
        let n = raw_from_rally(&rally, &mut out);
        assert_eq!(out[0], items[0]);
        assert_eq!(
            (n, out[1].frame, out[1].z),
            (2, MAV_FRAME_GLOBAL_INT, 520.0)
        );
        let e = rally_from_raw(&vec![items[0]; MAX_RALLY_POINTS + 1]).expect_err("too many");
        assert_eq!((e.index, e.mav_mission_result()), (MAX_RALLY_POINTS, 4));
        let e = rally_from_raw(&[vertex(MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 5.0, 47.0, 8.0)])
            .expect_err("not rally");
        assert_eq!(e.problem, FenceItemProblem::UnsupportedCommand(5003));
        let mut bad = items[0];
        bad.x = 950_000_000;
        assert_eq!(
            rally_from_raw(&[bad]).map_err(|e| e.problem),
            Err(FenceItemProblem::BadRallyPoint)
        );
    }
}
