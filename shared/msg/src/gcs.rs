//! What the ground-station endpoint (`rtflight-gcs`) hands the stack: a mission uploaded by
//! the operator (`mission`, history 1, so a restarted commander or endpoint finds it), the
//! geofence and rally points (`fence`, history 1 likewise), and in-flight gain changes
//! (`tuning`, history 1). All are their own values, fixed size.

use super::{Header, Shape, UnknownByte, self_valued_wire};
use iceoryx2::prelude::ZeroCopySend;
use rtflight_laws::control::attitude_control::AttitudeControlParams;
use rtflight_laws::control::rate_control::RateControlParams;
use rtflight_laws::math::Vec3;
use rtflight_laws::mission::geofence::{
    FenceProblem, FenceRegion, GeoPoint, Geofence, MAX_FENCE_ITEMS, MAX_RALLY_POINTS, RallyPoint,
    RallyPoints, RegionKind,
};
use rtflight_laws::mission::mavlink_items::RawItem;
use rtflight_laws::mission::{
    Horizontal, ItemKind, MAX_MISSION_ITEMS, Mission, MissionError, MissionItem, MissionProblem,
};
use rtflight_laws::stages::Tuning;

/// Few readers, each costing the publisher a slot: commander and its spare, the endpoint and
/// a restarted one, the launcher.
const PLAN_READERS: Shape = Shape {
    max_subscribers: 8,
    buffer: 1,
    max_buffer: 1,
    history: 1,
};

/// One mission item on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct WireMissionItem {
    /// Latitude [deg] (global items).
    pub lat: f64,
    /// Longitude [deg] (global items).
    pub lon: f64,
    /// North of home [m] (local items).
    pub north: f32,
    /// East of home [m] (local items).
    pub east: f32,
    /// Altitude above home [m]; NaN = previous.
    pub altitude: f32,
    /// Acceptance radius [m]; NaN = NAV_ACC_RAD.
    pub acceptance_radius: f32,
    /// Hold time [s].
    pub hold_time: f32,
    /// Heading [rad]; NaN = face the waypoint.
    pub yaw: f32,
    /// Cruise speed [m/s]; NaN = the mission's (a speed change: the new speed, NaN default).
    pub cruise_speed: f32,
    /// A jump's target item (0-based).
    pub jump_target: u16,
    /// A jump's repeat count.
    pub repeat: u16,
    /// A payload item's MAV_CMD.
    pub command: u16,
    /// `ItemKind` (its wire byte: 0 takeoff, 1 waypoint, 2 loiter, 3 land, 4 return, 5
    /// loiter-unlimited, 6 loiter-turns, 7 delay, 8 condition-delay, 9 yaw, 10 speed, 11
    /// jump, 12 set-home, 13 payload).
    pub kind: u8,
    /// 0 here, 1 global, 2 local.
    pub horizontal: u8,
    /// 1: a yaw item's heading is relative.
    pub relative_yaw: u8,
    /// Reserved, zero.
    pub reserved: [u8; 3],
}

/// One item as the operator uploaded it (MISSION_ITEM_INT's fields), echoed on download.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct WireRawItem {
    /// MAV_CMD.
    pub command: u16,
    /// MAV_FRAME.
    pub frame: u8,
    /// Autocontinue.
    pub autocontinue: u8,
    /// Params 1–4.
    pub params: [f32; 4],
    /// Latitude [degE7] (or x).
    pub x: i32,
    /// Longitude [degE7] (or y).
    pub y: i32,
    /// Altitude [m].
    pub z: f32,
}

impl From<&RawItem> for WireRawItem {
    fn from(r: &RawItem) -> Self {
        Self {
            command: r.command,
            frame: r.frame,
            autocontinue: r.autocontinue,
            params: [r.param1, r.param2, r.param3, r.param4],
            x: r.x,
            y: r.y,
            z: r.z,
        }
    }
}

impl From<&WireRawItem> for RawItem {
    fn from(w: &WireRawItem) -> Self {
        Self {
            command: w.command,
            frame: w.frame,
            autocontinue: w.autocontinue,
            param1: w.params[0],
            param2: w.params[1],
            param3: w.params[2],
            param4: w.params[3],
            x: w.x,
            y: w.y,
            z: w.z,
        }
    }
}

/// A mission uploaded by the operator: the validated mission the commander flies, and the
/// items exactly as uploaded (what a download returns).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v2.MissionPlan")]
pub struct MissionPlan {
    /// Header.
    pub header: Header,
    /// Identity of the mission (MAVLink's `opaque_id`): increments with every upload.
    pub id: u32,
    /// Items of the mission in use.
    pub count: u16,
    /// Uploaded items in use.
    pub raw_count: u16,
    /// The mission.
    pub items: [WireMissionItem; MAX_MISSION_ITEMS],
    /// The uploaded items.
    pub raw: [WireRawItem; MAX_MISSION_ITEMS],
}

self_valued_wire!(MissionPlan, "mission", PLAN_READERS, checked);

impl MissionPlan {
    /// The plan of mission `mission`, uploaded as `raw`, with identity `id`.
    pub fn new(id: u32, mission: &Mission, raw: &[RawItem]) -> Self {
        let mut plan = Self {
            header: Header::default(),
            id,
            count: mission.len() as u16,
            raw_count: raw.len().min(MAX_MISSION_ITEMS) as u16,
            items: [WireMissionItem::default(); MAX_MISSION_ITEMS],
            raw: [WireRawItem::default(); MAX_MISSION_ITEMS],
        };
        for (w, item) in plan.items.iter_mut().zip(mission.items()) {
            *w = wire_item(item);
        }
        for (w, r) in plan.raw.iter_mut().zip(raw) {
            *w = WireRawItem::from(r);
        }
        plan
    }

    /// A cleared mission (no items) with identity `id`.
    pub fn cleared(id: u32) -> Self {
        Self {
            header: Header::default(),
            id,
            count: 0,
            raw_count: 0,
            items: [WireMissionItem::default(); MAX_MISSION_ITEMS],
            raw: [WireRawItem::default(); MAX_MISSION_ITEMS],
        }
    }

    /// `true` if the plan clears the mission.
    pub fn is_cleared(&self) -> bool {
        self.count == 0
    }

    /// The mission, validated again (a plan from a stranger on the bus is not trusted).
    pub fn mission(&self) -> Result<Mission, MissionError> {
        let n = usize::from(self.count).min(MAX_MISSION_ITEMS);
        let mut items =
            [MissionItem::new(ItemKind::Waypoint, Horizontal::Here, f32::NAN); MAX_MISSION_ITEMS];
        for (index, (out, w)) in items.iter_mut().zip(&self.items[..n]).enumerate() {
            *out = law_item(w).map_err(|(field, e)| MissionError {
                item: Some(index),
                field,
                problem: MissionProblem::UnknownByte(e),
            })?;
        }
        Mission::new(&items[..n])
    }

    /// Every enumeration byte of the items in use names a value.
    pub fn check(&self) -> Result<(), UnknownByte> {
        let n = usize::from(self.count).min(MAX_MISSION_ITEMS);
        self.items[..n]
            .iter()
            .try_for_each(|w| law_item(w).map(|_| ()).map_err(|(_, e)| e))
    }

    /// The items as uploaded.
    pub fn raw_items(&self) -> impl Iterator<Item = RawItem> + '_ {
        self.raw[..usize::from(self.raw_count).min(MAX_MISSION_ITEMS)]
            .iter()
            .map(RawItem::from)
    }
}

fn wire_item(item: &MissionItem) -> WireMissionItem {
    let (horizontal, lat, lon, north, east) = match item.horizontal {
        Horizontal::Here => (0, 0.0, 0.0, 0.0, 0.0),
        Horizontal::Global { lat, lon } => (1, lat, lon, 0.0, 0.0),
        Horizontal::Local { north, east } => (2, 0.0, 0.0, north, east),
    };
    WireMissionItem {
        lat,
        lon,
        north,
        east,
        altitude: item.altitude,
        acceptance_radius: item.acceptance_radius,
        hold_time: item.hold_time,
        yaw: item.yaw,
        cruise_speed: item.cruise_speed,
        jump_target: item.jump_target,
        repeat: item.repeat,
        command: item.command,
        kind: item.kind as u8,
        horizontal,
        relative_yaw: u8::from(item.relative_yaw),
        reserved: [0; 3],
    }
}

/// The law's item of a wire item; a byte that names nothing is an error with its field.
fn law_item(w: &WireMissionItem) -> Result<MissionItem, (&'static str, UnknownByte)> {
    let kind = ItemKind::try_from(w.kind).map_err(|e| ("kind", e))?;
    let horizontal = match w.horizontal {
        0 => Horizontal::Here,
        1 => Horizontal::Global {
            lat: w.lat,
            lon: w.lon,
        },
        2 => Horizontal::Local {
            north: w.north,
            east: w.east,
        },
        byte => {
            return Err((
                "horizontal",
                UnknownByte {
                    what: "horizontal position kind",
                    byte,
                },
            ));
        }
    };
    Ok(MissionItem {
        kind,
        horizontal,
        altitude: w.altitude,
        acceptance_radius: w.acceptance_radius,
        hold_time: w.hold_time,
        yaw: w.yaw,
        cruise_speed: w.cruise_speed,
        relative_yaw: match w.relative_yaw {
            0 => false,
            1 => true,
            byte => {
                return Err((
                    "relative_yaw",
                    UnknownByte {
                        what: "relative yaw flag",
                        byte,
                    },
                ));
            }
        },
        jump_target: w.jump_target,
        repeat: w.repeat,
        command: w.command,
    })
}

/// One fence region on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct WireFenceRegion {
    /// A circle's radius [m].
    pub radius: f32,
    /// Index of its first point.
    pub first: u16,
    /// Its number of points.
    pub count: u16,
    /// `RegionKind` byte (0 inclusion polygon, 1 exclusion polygon, 2 inclusion circle, 3
    /// exclusion circle).
    pub kind: u8,
    /// Reserved, zero.
    pub reserved: [u8; 3],
}

/// One rally point on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct WireRallyPoint {
    /// Latitude [deg].
    pub lat: f64,
    /// Longitude [deg].
    pub lon: f64,
    /// Altitude [m] (above home if `relative`, else AMSL).
    pub altitude: f32,
    /// 1: above home.
    pub relative: u8,
    /// Reserved, zero.
    pub reserved: [u8; 3],
}

/// The geofence and rally points the operator uploaded (or the plan file's): what the
/// commander checks and returns to, and the items as uploaded (what a download returns).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.FencePlan")]
pub struct FencePlan {
    /// Header.
    pub header: Header,
    /// Identity (MAVLink's `opaque_id` of the fence and rally downloads): increments with
    /// every upload of either.
    pub id: u32,
    /// Regions in use.
    pub region_count: u16,
    /// Points in use.
    pub point_count: u16,
    /// Rally points in use.
    pub rally_count: u16,
    /// Uploaded fence items in use.
    pub fence_raw_count: u16,
    /// Uploaded rally items in use.
    pub rally_raw_count: u16,
    /// Reserved, zero.
    pub reserved: u16,
    /// The fence's regions.
    pub regions: [WireFenceRegion; MAX_FENCE_ITEMS],
    /// Their points: latitude, longitude [deg].
    pub points: [[f64; 2]; MAX_FENCE_ITEMS],
    /// The rally points.
    pub rally: [WireRallyPoint; MAX_RALLY_POINTS],
    /// The fence items as uploaded.
    pub fence_raw: [WireRawItem; MAX_FENCE_ITEMS],
    /// The rally items as uploaded.
    pub rally_raw: [WireRawItem; MAX_RALLY_POINTS],
}

self_valued_wire!(FencePlan, "fence", PLAN_READERS, checked);

/// Why a [`FencePlan`]'s fence cannot be flown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FencePlanError {
    /// A region kind byte names nothing.
    Kind(UnknownByte),
    /// A region is not a fence region.
    Region(FenceProblem),
}

impl core::fmt::Display for FencePlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Kind(e) => write!(f, "{e}"),
            Self::Region(p) => write!(f, "{p}"),
        }
    }
}

fn fill<W: Copy, T>(out: &mut [W], items: &[T], f: impl Fn(&T) -> W) -> u16 {
    let n = out.len().min(items.len());
    for (w, t) in out.iter_mut().zip(items) {
        *w = f(t);
    }
    n as u16
}

impl FencePlan {
    /// The plan of `fence` and `rally` (uploaded as `fence_raw` and `rally_raw`), identity `id`.
    pub fn new(
        id: u32,
        fence: &Geofence,
        rally: &RallyPoints,
        fence_raw: &[RawItem],
        rally_raw: &[RawItem],
    ) -> Self {
        let mut plan = Self {
            header: Header::default(),
            id,
            region_count: 0,
            point_count: 0,
            rally_count: 0,
            fence_raw_count: 0,
            rally_raw_count: 0,
            reserved: 0,
            regions: [WireFenceRegion::default(); MAX_FENCE_ITEMS],
            points: [[0.0; 2]; MAX_FENCE_ITEMS],
            rally: [WireRallyPoint::default(); MAX_RALLY_POINTS],
            fence_raw: [WireRawItem::default(); MAX_FENCE_ITEMS],
            rally_raw: [WireRawItem::default(); MAX_RALLY_POINTS],
        };
        let (regions, points) = fence.raw_parts();
        plan.region_count = fill(&mut plan.regions, regions, |r| WireFenceRegion {
            radius: r.radius,
            first: r.first,
            count: r.count,
            kind: r.kind as u8,
            reserved: [0; 3],
        });
        plan.point_count = fill(&mut plan.points, points, |p| [p.lat, p.lon]);
        plan.rally_count = fill(&mut plan.rally, rally.points(), |r| WireRallyPoint {
            lat: r.position.lat,
            lon: r.position.lon,
            altitude: r.altitude,
            relative: u8::from(r.relative),
            reserved: [0; 3],
        });
        plan.fence_raw_count = fill(&mut plan.fence_raw, fence_raw, |r| WireRawItem::from(r));
        plan.rally_raw_count = fill(&mut plan.rally_raw, rally_raw, |r| WireRawItem::from(r));
        plan
    }

    fn region_kinds(&self) -> impl Iterator<Item = Result<RegionKind, UnknownByte>> + '_ {
        self.regions[..usize::from(self.region_count).min(MAX_FENCE_ITEMS)]
            .iter()
            .map(|r| RegionKind::try_from(r.kind))
    }

    /// Every region kind byte names a kind.
    pub fn check(&self) -> Result<(), UnknownByte> {
        self.region_kinds().try_for_each(|k| k.map(|_| ()))
    }

    /// The fence, checked again (a plan from a stranger on the bus is not trusted).
    pub fn fence(&self) -> Result<Geofence, FencePlanError> {
        let mut regions = [FenceRegion::default(); MAX_FENCE_ITEMS];
        let n = usize::from(self.region_count).min(MAX_FENCE_ITEMS);
        for ((out, w), kind) in regions
            .iter_mut()
            .zip(&self.regions[..n])
            .zip(self.region_kinds())
        {
            *out = FenceRegion {
                kind: kind.map_err(FencePlanError::Kind)?,
                first: w.first,
                count: w.count,
                radius: w.radius,
            };
        }
        let mut points = [GeoPoint::default(); MAX_FENCE_ITEMS];
        let m = usize::from(self.point_count).min(MAX_FENCE_ITEMS);
        for (out, p) in points.iter_mut().zip(&self.points[..m]) {
            *out = GeoPoint::new(p[0], p[1]);
        }
        Geofence::from_raw_parts(&regions[..n], &points[..m]).map_err(FencePlanError::Region)
    }

    /// The rally points, checked again; the index of the first bad one.
    pub fn rally(&self) -> Result<RallyPoints, usize> {
        let mut points = [RallyPoint::default(); MAX_RALLY_POINTS];
        let n = usize::from(self.rally_count).min(MAX_RALLY_POINTS);
        for (i, (out, w)) in points.iter_mut().zip(&self.rally[..n]).enumerate() {
            *out = RallyPoint {
                position: GeoPoint::new(w.lat, w.lon),
                altitude: w.altitude,
                relative: match w.relative {
                    0 => false,
                    1 => true,
                    _ => return Err(i),
                },
            };
        }
        RallyPoints::new(&points[..n])
    }

    /// The fence items as uploaded.
    pub fn fence_raw_items(&self) -> impl Iterator<Item = RawItem> + '_ {
        self.fence_raw[..usize::from(self.fence_raw_count).min(MAX_FENCE_ITEMS)]
            .iter()
            .map(RawItem::from)
    }

    /// The rally items as uploaded.
    pub fn rally_raw_items(&self) -> impl Iterator<Item = RawItem> + '_ {
        self.rally_raw[..usize::from(self.rally_raw_count).min(MAX_RALLY_POINTS)]
            .iter()
            .map(RawItem::from)
    }
}

/// In-flight gain changes ([`Tuning`]).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v2.Tuning")]
pub struct TuningMsg {
    /// Header.
    pub header: Header,
    /// Increments with every change.
    pub revision: u32,
    /// MC_YAW_WEIGHT.
    pub yaw_weight: f32,
    /// Position P, velocity P, I, D gains per axis.
    pub position: [[f32; 3]; 4],
    /// Attitude P gains, rate limits.
    pub attitude: [[f32; 3]; 2],
    /// Rate P, I, D, FF, K, integrator limit.
    pub rate: [[f32; 3]; 6],
    /// MPC_XY_VEL_MAX, MPC_XY_CRUISE [m/s].
    pub speeds: [f32; 2],
}

self_valued_wire!(TuningMsg, "tuning", Shape::LATEST_VALUE);

fn a3(v: &Vec3) -> [f32; 3] {
    [v.x, v.y, v.z]
}
fn v3(a: &[f32; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

impl TuningMsg {
    /// The message carrying `t`.
    pub fn new(t: &Tuning) -> Self {
        Self {
            header: Header::default(),
            revision: t.revision,
            yaw_weight: t.attitude.yaw_weight,
            position: [
                a3(&t.position_p),
                a3(&t.velocity_p),
                a3(&t.velocity_i),
                a3(&t.velocity_d),
            ],
            attitude: [
                a3(&t.attitude.proportional_gain),
                a3(&t.attitude.rate_limit),
            ],
            rate: [
                a3(&t.rate.gain_p),
                a3(&t.rate.gain_i),
                a3(&t.rate.gain_d),
                a3(&t.rate.gain_ff),
                a3(&t.rate.gain_k),
                a3(&t.rate.integrator_limit),
            ],
            speeds: [t.vel_xy_max, t.cruise_speed],
        }
    }

    /// The tuning, if every gain is finite (a broken sample must not reach a law).
    pub fn tuning(&self) -> Option<Tuning> {
        let finite = self.yaw_weight.is_finite()
            && self
                .position
                .iter()
                .chain(&self.attitude)
                .chain(&self.rate)
                .flatten()
                .chain(&self.speeds)
                .all(|x| x.is_finite());
        finite.then(|| Tuning {
            revision: self.revision,
            position_p: v3(&self.position[0]),
            velocity_p: v3(&self.position[1]),
            velocity_i: v3(&self.position[2]),
            velocity_d: v3(&self.position[3]),
            attitude: AttitudeControlParams {
                proportional_gain: v3(&self.attitude[0]),
                yaw_weight: self.yaw_weight,
                rate_limit: v3(&self.attitude[1]),
            },
            rate: RateControlParams {
                gain_p: v3(&self.rate[0]),
                gain_i: v3(&self.rate[1]),
                gain_d: v3(&self.rate[2]),
                gain_ff: v3(&self.rate[3]),
                gain_k: v3(&self.rate[4]),
                integrator_limit: v3(&self.rate[5]),
            },
            vel_xy_max: self.speeds[0],
            cruise_speed: self.speeds[1],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_carries_the_mission_and_the_uploaded_items_losslessly() {
        let mission = Mission::new(&[
            MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
            MissionItem {
                yaw: 0.5,
                hold_time: 2.0,
                ..MissionItem::new(
                    ItemKind::Waypoint,
                    Horizontal::Global {
                        lat: 47.39,
                        lon: 8.54,
                    },
                    12.0,
                )
            },
            MissionItem::new(
                ItemKind::Loiter,
                Horizontal::Local {
                    north: 3.0,
                    east: -4.0,
                },
                f32::NAN,
            ),
            MissionItem::new(ItemKind::ReturnToLaunch, Horizontal::Here, f32::NAN),
        ])
        .unwrap();
        let raw = [RawItem {
            command: 22,
            frame: 6,
            z: 10.0,
            ..RawItem::default()
        }];
        let plan = MissionPlan::new(9, &mission, &raw);
        let back = plan.mission().unwrap();
        assert_eq!(back.len(), mission.len());
        for (a, b) in back.items().iter().zip(mission.items()) {
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
        assert_eq!(plan.raw_items().collect::<Vec<_>>(), raw);
        assert_eq!(plan.id, 9);
    }

    #[test]
    fn a_corrupt_plan_is_refused() {
        let mission =
            Mission::new(&[MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0)]).unwrap();
        let mut plan = MissionPlan::new(1, &mission, &[]);
        plan.items[0].altitude = f32::NAN;
        assert!(plan.mission().is_err());
        plan.count = 0;
        assert!(plan.mission().is_err());
    }

    #[test]
    fn a_fence_plan_carries_the_fence_the_rally_points_and_the_items_and_is_checked_again() {
        let mut fence = Geofence::EMPTY;
        fence
            .push_polygon(
                true,
                &[
                    GeoPoint::new(47.0, 8.0),
                    GeoPoint::new(47.01, 8.0),
                    GeoPoint::new(47.01, 8.01),
                ],
            )
            .unwrap();
        fence
            .push_circle(false, GeoPoint::new(47.005, 8.004), 20.0)
            .unwrap();
        let rally = RallyPoints::new(&[RallyPoint {
            position: GeoPoint::new(47.002, 8.001),
            altitude: 15.0,
            relative: true,
        }])
        .unwrap();
        let raw = [RawItem {
            command: 5100,
            frame: 6,
            z: 15.0,
            ..RawItem::default()
        }];
        let plan = FencePlan::new(4, &fence, &rally, &[], &raw);
        assert_eq!(plan.check(), Ok(()));
        assert_eq!(plan.fence(), Ok(fence));
        assert_eq!(plan.rally(), Ok(rally));
        assert_eq!(plan.rally_raw_items().collect::<Vec<_>>(), raw);
        assert_eq!(plan.fence_raw_items().count(), 0);
        let mut bad = plan;
        bad.regions[1].kind = 9;
        assert!(bad.check().is_err());
        let mut bad = plan;
        bad.regions[1].radius = f32::NAN;
        assert!(matches!(
            bad.fence(),
            Err(FencePlanError::Region(FenceProblem::BadRadius(r))) if r.is_nan()
        ));
        let mut bad = plan;
        bad.regions[0].count = 70;
        assert_eq!(
            bad.fence(),
            Err(FencePlanError::Region(FenceProblem::TooManyItems))
        );
        let mut bad = plan;
        bad.rally[0].relative = 2;
        assert_eq!(bad.rally(), Err(0));
    }

    #[test]
    fn a_tuning_with_a_non_finite_gain_is_refused() {
        let t = Tuning {
            revision: 3,
            position_p: Vec3::new(0.95, 0.95, 1.0),
            velocity_p: Vec3::repeat(1.8),
            velocity_i: Vec3::repeat(0.4),
            velocity_d: Vec3::repeat(0.2),
            attitude: AttitudeControlParams {
                proportional_gain: Vec3::repeat(6.5),
                yaw_weight: 0.4,
                rate_limit: Vec3::repeat(3.8),
            },
            rate: RateControlParams {
                gain_p: Vec3::repeat(0.15),
                gain_i: Vec3::repeat(0.2),
                gain_d: Vec3::repeat(0.003),
                gain_ff: Vec3::zeros(),
                gain_k: Vec3::repeat(1.0),
                integrator_limit: Vec3::repeat(0.3),
            },
            vel_xy_max: 12.0,
            cruise_speed: 5.0,
        };
        let mut m = TuningMsg::new(&t);
        assert_eq!(m.tuning(), Some(t));
        m.rate[2][1] = f32::INFINITY;
        assert_eq!(m.tuning(), None);
        let mut m = TuningMsg::new(&t);
        m.speeds[1] = f32::NAN;
        assert_eq!(m.tuning(), None);
    }
}
