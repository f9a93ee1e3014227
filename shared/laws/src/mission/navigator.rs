//! Mission progress (PX4 navigator `Mission` / `MissionBlock`, with the legacy v1.7.3 heading
//! rule the seed paper describes): resolves items to local and global targets, decides when
//! an item is reached (px4-reference.md §2.1), points the nose at the waypoint by great-circle
//! bearing while outside the acceptance radius and holds it inside (§2.3, paper Eq. 7), and
//! publishes the previous/current/next setpoint triplet. Runs at the navigator rate (20 Hz).

use super::mission::{Horizontal, ItemKind, Mission, MissionItem};
use super::setpoint::{PositionSetpoint, PositionSetpointTriplet, SetpointKind};
use crate::geo::{MapProjection, bearing_to, distance_to};
use crate::math::{Vec3, wrap_pi};
use serde::{Deserialize, Serialize};

/// Navigator tuning (PX4 names in the config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavigatorParams {
    /// Default horizontal acceptance radius [m] (NAV_ACC_RAD, 2 m for multicopters).
    pub acceptance_radius: f32,
    /// Altitude acceptance radius [m] (NAV_MC_ALT_RAD).
    pub altitude_acceptance_radius: f32,
    /// Heading acceptance [rad] (MIS_YAW_ERR).
    pub yaw_error: f32,
}

impl Default for NavigatorParams {
    fn default() -> Self {
        Self {
            acceptance_radius: 2.0,
            altitude_acceptance_radius: 0.8,
            yaw_error: 12f32.to_radians(),
        }
    }
}

/// What the navigator knows about the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavigatorInput {
    /// Time of the estimate [ns].
    pub time_ns: u64,
    /// Local position estimate, NED [m].
    pub position: Vec3,
    /// Latitude estimate [deg].
    pub lat: f64,
    /// Longitude estimate [deg].
    pub lon: f64,
    /// Altitude estimate above mean sea level [m].
    pub alt: f32,
    /// Heading estimate [rad].
    pub heading: f32,
    /// Local frame origin latitude [deg].
    pub ref_lat: f64,
    /// Local frame origin longitude [deg].
    pub ref_lon: f64,
    /// The land detector reports landed.
    pub landed: bool,
}

/// Progress through the mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MissionProgress {
    /// Index of the item being flown (== count when finished).
    pub current: u16,
    /// Number of items.
    pub count: u16,
    /// Items completed.
    pub reached: u16,
    /// Every item completed.
    pub finished: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum ItemState {
    Approach,
    Holding { since_ns: u64 },
}

/// Mission executor.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Navigator {
    params: NavigatorParams,
    mission: Mission,
    index: usize,
    state: ItemState,
    reached: usize,
    started: bool,
    /// Home: where the mission started (the takeoff point), local NED. Local items are
    /// offsets from it and altitudes are above it (as PX4's home position, set at arming).
    start: Vec3,
    /// Home altitude above mean sea level [m].
    home_alt: f32,
    yaw_sp: f32,
    last_triplet: PositionSetpointTriplet,
    /// A cold restart: take home's altitude from the next estimate (home is the local origin).
    rehome: bool,
}

impl Navigator {
    /// A navigator for `mission`, not yet started.
    pub fn new(params: NavigatorParams, mission: Mission) -> Self {
        Self {
            params,
            mission,
            index: 0,
            state: ItemState::Approach,
            reached: 0,
            started: false,
            start: Vec3::zeros(),
            home_alt: 0.0,
            yaw_sp: f32::NAN,
            last_triplet: PositionSetpointTriplet::default(),
            rehome: false,
        }
    }

    /// The mission being flown.
    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    /// Progress so far.
    pub fn progress(&self) -> MissionProgress {
        MissionProgress {
            current: self.index as u16,
            count: self.mission.len() as u16,
            reached: self.reached as u16,
            finished: self.index >= self.mission.len(),
        }
    }

    /// A cold restart in flight: continue the mission at item `current` with `reached` items
    /// done, with home at the local origin (the restarted commander kept only the safety
    /// registers, not the navigator's state).
    pub fn resume_at(&mut self, current: u16, reached: u16) {
        let count = self.mission.len();
        self.index = usize::from(current).min(count);
        self.reached = usize::from(reached).min(count);
        self.state = ItemState::Approach;
        self.started = true;
        self.start = Vec3::zeros();
        self.rehome = true;
    }

    /// Starts the mission now, with home at local `position` and `home_alt` AMSL, facing
    /// `heading` (a mission uploaded or restarted after arming keeps the vehicle's home).
    /// A leading takeoff item is skipped when `airborne`, as PX4 does.
    pub fn start_at_home(&mut self, position: Vec3, home_alt: f32, heading: f32, airborne: bool) {
        self.started = true;
        self.start = position;
        self.home_alt = home_alt;
        self.yaw_sp = heading;
        self.rehome = false;
        self.state = ItemState::Approach;
        let skip = airborne
            && self
                .mission
                .items()
                .first()
                .is_some_and(|i| i.kind == ItemKind::Takeoff);
        self.index = usize::from(skip);
        self.reached = self.index;
    }

    /// Makes item `index` the current one (MAV_CMD_DO_SET_MISSION_CURRENT): it and every
    /// later item are flown again; `false` (nothing changes) if there is no such item.
    pub fn set_current(&mut self, index: usize) -> bool {
        if index >= self.mission.len() {
            return false;
        }
        self.index = index;
        self.reached = self.reached.min(index);
        self.state = ItemState::Approach;
        true
    }

    /// `true` once the mission has been started.
    pub fn started(&self) -> bool {
        self.started
    }

    /// `true` if the item being flown (or the last one, when finished) is a land item.
    pub fn landing(&self) -> bool {
        let items = self.mission.items();
        items
            .get(self.index.min(items.len().saturating_sub(1)))
            .is_some_and(|i| i.kind == ItemKind::Land)
    }

    /// Advances the mission with a new state estimate and returns the setpoint triplet.
    pub fn update(&mut self, input: &NavigatorInput) -> PositionSetpointTriplet {
        if !self.started {
            self.started = true;
            self.start = input.position;
            self.home_alt = input.alt;
            self.yaw_sp = input.heading;
        }
        if core::mem::take(&mut self.rehome) {
            // Home is the local origin: its altitude is the estimate's plus its height (NED z
            // points down).
            self.home_alt = input.alt + input.position.z;
            self.yaw_sp = input.heading;
        }
        let projection = MapProjection::new(input.ref_lat, input.ref_lon);
        let count = self.mission.len();
        // Advance through every item reached now (an item may complete on arrival).
        while self.index < count {
            let target = self.target(self.index, &projection);
            if !self.item_reached(self.index, &target, input) {
                break;
            }
            self.reached += 1;
            self.index += 1;
            self.state = ItemState::Approach;
        }
        let triplet = if self.index < count {
            let current = self.target(self.index, &projection);
            let item = self.mission.items()[self.index];
            self.update_heading(&item, &current, input);
            let mut current = current;
            current.yaw = self.yaw_sp;
            PositionSetpointTriplet {
                previous: self.previous(&projection),
                current,
                next: if self.index + 1 < count {
                    self.target(self.index + 1, &projection)
                } else {
                    PositionSetpoint::INVALID
                },
            }
        } else {
            self.finished_triplet(&projection)
        };
        self.last_triplet = triplet;
        triplet
    }

    fn previous(&self, projection: &MapProjection) -> PositionSetpoint {
        if self.index == 0 {
            PositionSetpoint::INVALID
        } else {
            self.target(self.index - 1, projection)
        }
    }

    /// After the last item: hold at the last target, or stay idle after a landing.
    fn finished_triplet(&self, projection: &MapProjection) -> PositionSetpointTriplet {
        let last = self.mission.len() - 1;
        let mut hold = self.target(last, projection);
        if self.mission.items()[last].kind == ItemKind::Land {
            hold.kind = SetpointKind::Land;
        } else {
            hold.kind = SetpointKind::Loiter;
        }
        hold.yaw = self.yaw_sp;
        PositionSetpointTriplet {
            previous: hold,
            current: hold,
            next: PositionSetpoint::INVALID,
        }
    }

    /// Legacy v1.7.3 `heading_sp_update` (MIS_YAWMODE 1): an item yaw wins; otherwise face the
    /// waypoint by bearing while outside the acceptance radius; hold the heading inside it and
    /// during takeoff and landing.
    fn update_heading(
        &mut self,
        item: &MissionItem,
        target: &PositionSetpoint,
        input: &NavigatorInput,
    ) {
        if item.kind == ItemKind::Takeoff || item.kind == ItemKind::Land {
            return;
        }
        if item.yaw.is_finite() {
            self.yaw_sp = wrap_pi(item.yaw);
            return;
        }
        let d = distance_to(input.lat, input.lon, target.lat, target.lon) as f32;
        if d > target.acceptance_radius {
            self.yaw_sp = bearing_to(input.lat, input.lon, target.lat, target.lon);
        }
    }

    /// PX4 `MissionBlock::is_mission_item_reached` for the multicopter cases.
    fn item_reached(
        &mut self,
        index: usize,
        target: &PositionSetpoint,
        input: &NavigatorInput,
    ) -> bool {
        let item = self.mission.items()[index];
        let alt_error = (input.alt - target.alt).abs();
        let position_reached = match item.kind {
            ItemKind::Takeoff => alt_error <= self.params.altitude_acceptance_radius,
            ItemKind::Land => return input.landed,
            // The commander takes over in its return mode (PX4 switches to RTL).
            ItemKind::ReturnToLaunch => return true,
            ItemKind::Waypoint | ItemKind::Loiter => {
                let d = distance_to(input.lat, input.lon, target.lat, target.lon) as f32;
                d <= target.acceptance_radius && alt_error <= self.params.altitude_acceptance_radius
            }
        };
        if !position_reached {
            return matches!(self.state, ItemState::Holding { .. })
                && self.hold_elapsed(&item, input);
        }
        if item.yaw.is_finite() && item.kind != ItemKind::Takeoff {
            let yaw_error = wrap_pi(item.yaw - input.heading).abs();
            if yaw_error >= self.params.yaw_error {
                return false;
            }
        }
        if let ItemState::Approach = self.state {
            self.state = ItemState::Holding {
                since_ns: input.time_ns,
            };
        }
        self.hold_elapsed(&item, input)
    }

    fn hold_elapsed(&self, item: &MissionItem, input: &NavigatorInput) -> bool {
        match self.state {
            ItemState::Holding { since_ns } => {
                let held = input.time_ns.saturating_sub(since_ns) as f64 * 1e-9;
                held >= f64::from(item.hold_time)
            }
            ItemState::Approach => false,
        }
    }

    /// Local and global target of item `index`.
    fn target(&self, index: usize, projection: &MapProjection) -> PositionSetpoint {
        let items = self.mission.items();
        let item = items[index];
        let (north, east) = self.horizontal_of(index, projection);
        let altitude = self.altitude_of(index);
        let (north, east) = (north as f32, east as f32);
        let z = if matches!(item.kind, ItemKind::Land | ItemKind::ReturnToLaunch) {
            self.start.z
        } else {
            self.start.z - altitude
        };
        let (lat, lon) = projection.reproject(f64::from(north), f64::from(east));
        let kind = match item.kind {
            ItemKind::Takeoff => SetpointKind::Takeoff,
            ItemKind::Land | ItemKind::ReturnToLaunch => SetpointKind::Land,
            ItemKind::Loiter => SetpointKind::Loiter,
            ItemKind::Waypoint if item.hold_time > 0.0 => SetpointKind::Loiter,
            ItemKind::Waypoint => SetpointKind::Position,
        };
        let acceptance_radius =
            if item.acceptance_radius.is_finite() && item.acceptance_radius > f32::EPSILON {
                item.acceptance_radius
            } else {
                self.params.acceptance_radius
            };
        PositionSetpoint {
            valid: true,
            kind,
            position: Vec3::new(north, east, z),
            lat,
            lon,
            alt: self.home_alt + (self.start.z - z),
            yaw: item.yaw,
            acceptance_radius,
            cruise_speed: item.cruise_speed,
        }
    }

    fn horizontal_of(&self, index: usize, projection: &MapProjection) -> (f64, f64) {
        let items = self.mission.items();
        // Walk back to the nearest item that names a position; the start point otherwise.
        for i in (0..=index).rev() {
            match items[i].horizontal {
                Horizontal::Global { lat, lon } => return projection.project(lat, lon),
                Horizontal::Local { north, east } => {
                    return (
                        f64::from(self.start.x + north),
                        f64::from(self.start.y + east),
                    );
                }
                Horizontal::Here => {}
            }
        }
        (f64::from(self.start.x), f64::from(self.start.y))
    }

    fn altitude_of(&self, index: usize) -> f32 {
        let items = self.mission.items();
        for i in (0..=index).rev() {
            if items[i].altitude.is_finite() {
                return items[i].altitude;
            }
        }
        0.0
    }
}

#[cfg(test)]
mod tests;
