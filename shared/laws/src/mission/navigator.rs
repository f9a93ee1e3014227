//! Mission progress (PX4 navigator `Mission` / `MissionBlock`, with the legacy v1.7.3 heading
//! rule the seed paper describes): resolves items to local and global targets, decides when
//! an item is reached (px4-reference.md §2.1), points the nose at the waypoint by great-circle
//! bearing while outside the acceptance radius and holds it inside (§2.3, paper Eq. 7), and
//! publishes the previous/current/next setpoint triplet. Runs at the navigator rate (20 Hz).
//!
//! The "do" items act the moment they become current, as PX4's `MissionBlock` has them: a
//! speed change sets the cruise speed of every leg after it (until the next change), a jump
//! goes back `repeat` times (PX4's `do_jump_current_count`; the jump itself is never the
//! current item), a set-home moves home (the commander takes it with
//! [`Navigator::take_home_request`]), a payload item does nothing. The delays and the yaw
//! condition hold where the previous item ended.

use super::mission::{Horizontal, ItemKind, MAX_MISSION_ITEMS, Mission, MissionItem};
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
    /// Item completions since the start (a jump's loop completes its items again, so this
    /// may pass `count`). The completions of one update are the items up to
    /// `last_reached`, in order: an update stops at a jump.
    pub reached: u16,
    /// Index of the item completed last ([`NONE_REACHED`] before the first).
    pub last_reached: u16,
    /// Every item completed.
    pub finished: bool,
}

impl MissionProgress {
    /// How far through its items the mission is: all of them once finished, else the items
    /// before the current one (a jump's loop does not count its items twice).
    pub fn items_done(&self) -> u16 {
        if self.finished {
            self.count
        } else {
            self.current
        }
    }
}

/// [`MissionProgress::last_reached`] before any item was completed.
pub const NONE_REACHED: u16 = u16::MAX;

/// A set-home item asks the commander to move home here (local NED, and its altitude above
/// mean sea level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HomeRequest {
    /// Home, local NED [m].
    pub position: Vec3,
    /// Latitude [deg].
    pub lat: f64,
    /// Longitude [deg].
    pub lon: f64,
    /// Altitude above mean sea level [m].
    pub alt: f32,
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
    /// The cruise speed the last speed change set [m/s]; NaN = MPC_XY_CRUISE.
    speed: f32,
    /// Times each jump item has been taken (PX4's `do_jump_current_count`).
    #[serde(with = "crate::serde_array")]
    jumps_taken: [u16; MAX_MISSION_ITEMS],
    /// The heading a yaw item turns to, fixed when it becomes current [rad]; NaN = none yet.
    yaw_target: f32,
    /// Index of the item completed last.
    last_reached: u16,
    /// Where a set-home item moved home, for the commander.
    #[serde(skip)]
    home_request: Option<HomeRequest>,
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
            speed: f32::NAN,
            jumps_taken: [0; MAX_MISSION_ITEMS],
            yaw_target: f32::NAN,
            last_reached: NONE_REACHED,
            home_request: None,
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
            reached: self.reached.min(usize::from(u16::MAX)) as u16,
            last_reached: self.last_reached,
            finished: self.index >= self.mission.len(),
        }
    }

    /// Sets the cruise speed of the mission's legs from now on, as a speed item would
    /// (MAV_CMD_DO_CHANGE_SPEED as a command) [m/s]; NaN = MPC_XY_CRUISE.
    pub fn set_cruise_speed(&mut self, speed: f32) {
        self.speed = speed;
    }

    /// Where the last set-home item moved home, once (the commander makes it its home).
    pub fn take_home_request(&mut self) -> Option<HomeRequest> {
        self.home_request.take()
    }

    /// Moves home (a set-home command, or the commander's own home): later items' altitudes
    /// are above it, local items offsets from it.
    pub fn move_home(&mut self, position: Vec3, home_alt: f32) {
        self.start = position;
        self.home_alt = home_alt;
    }

    /// A cold restart in flight: continue the mission at item `current` with `reached` items
    /// done, with home at the local origin (the restarted commander kept only the safety
    /// registers, not the navigator's state).
    pub fn resume_at(&mut self, current: u16, reached: u16) {
        let count = self.mission.len();
        self.index = usize::from(current).min(count);
        self.reached = usize::from(reached);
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
        self.speed = f32::NAN;
        self.jumps_taken = [0; MAX_MISSION_ITEMS];
        self.yaw_target = f32::NAN;
        let skip = airborne
            && self
                .mission
                .items()
                .first()
                .is_some_and(|i| i.kind == ItemKind::Takeoff);
        self.index = usize::from(skip);
        self.reached = self.index;
        self.last_reached = if skip { 0 } else { NONE_REACHED };
    }

    /// Makes item `index` the current one (MAV_CMD_DO_SET_MISSION_CURRENT): it and every
    /// later item are flown again; `false` (nothing changes) if there is no such item.
    pub fn set_current(&mut self, index: usize) -> bool {
        if index >= self.mission.len() {
            return false;
        }
        self.index = index;
        self.state = ItemState::Approach;
        self.yaw_target = f32::NAN;
        true
    }

    /// `true` once the mission has been started.
    pub fn started(&self) -> bool {
        self.started
    }

    /// `true` if the item being flown (or the last navigation item, when finished) is a
    /// land item.
    pub fn landing(&self) -> bool {
        let items = self.mission.items();
        if self.index < items.len() {
            items[self.index].kind == ItemKind::Land
        } else {
            self.last_navigation()
                .is_some_and(|i| items[i].kind == ItemKind::Land)
        }
    }

    /// Index of the mission's last navigation item.
    fn last_navigation(&self) -> Option<usize> {
        self.mission
            .items()
            .iter()
            .rposition(|i| i.kind.is_navigation())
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
        // Advance through every item done now (an item may complete on arrival, a "do" item
        // the moment it is current). A jump ends the update, so the completions of one update
        // are consecutive items.
        while self.index < count {
            let item = self.mission.items()[self.index];
            if item.kind == ItemKind::Jump {
                self.jump(self.index, &item);
                break;
            }
            if item.kind.is_navigation() {
                let target = self.target(self.index, &projection);
                if !self.item_reached(self.index, &target, input) {
                    break;
                }
            } else {
                self.act(&item, input);
            }
            self.reached += 1;
            self.last_reached = self.index as u16;
            self.index += 1;
            self.state = ItemState::Approach;
            self.yaw_target = f32::NAN;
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
                next: self
                    .next_navigation(self.index)
                    .map_or(PositionSetpoint::INVALID, |i| self.target(i, &projection)),
            }
        } else {
            self.finished_triplet(&projection)
        };
        self.last_triplet = triplet;
        triplet
    }

    /// A jump item is current: back to its target while it has repeats left, else on.
    fn jump(&mut self, index: usize, item: &MissionItem) {
        if self.jumps_taken[index] < item.repeat {
            self.jumps_taken[index] += 1;
            self.index = usize::from(item.jump_target);
        } else {
            self.index += 1;
        }
        self.state = ItemState::Approach;
        self.yaw_target = f32::NAN;
    }

    /// A "do" item acts: a speed change, a home move; a payload item does nothing.
    fn act(&mut self, item: &MissionItem, input: &NavigatorInput) {
        match item.kind {
            // NaN: back to MPC_XY_CRUISE.
            ItemKind::ChangeSpeed => self.speed = item.cruise_speed,
            ItemKind::SetHome => {
                let projection = MapProjection::new(input.ref_lat, input.ref_lon);
                let request = match item.horizontal {
                    // Param1 = 1 (or no position given): the vehicle's own position.
                    Horizontal::Here => HomeRequest {
                        position: input.position,
                        lat: input.lat,
                        lon: input.lon,
                        alt: input.alt,
                    },
                    horizontal => {
                        let (north, east) = match horizontal {
                            Horizontal::Global { lat, lon } => projection.project(lat, lon),
                            Horizontal::Local { north, east } => (
                                f64::from(self.start.x + north),
                                f64::from(self.start.y + east),
                            ),
                            Horizontal::Here => (0.0, 0.0),
                        };
                        let above_home = if item.altitude.is_finite() {
                            item.altitude
                        } else {
                            0.0
                        };
                        let (lat, lon) = projection.reproject(north, east);
                        HomeRequest {
                            position: Vec3::new(
                                north as f32,
                                east as f32,
                                self.start.z - above_home,
                            ),
                            lat,
                            lon,
                            alt: self.home_alt + above_home,
                        }
                    }
                };
                self.move_home(request.position, request.alt);
                self.home_request = Some(request);
            }
            _ => {}
        }
    }

    /// The first navigation item after `index` in flying order (a jump with repeats left is
    /// followed to its target).
    fn next_navigation(&self, index: usize) -> Option<usize> {
        let items = self.mission.items();
        let mut i = index + 1;
        // Each step moves on or follows one jump: bounded by the items and their jumps.
        for _ in 0..2 * items.len() {
            let item = items.get(i)?;
            if item.kind == ItemKind::Jump && self.jumps_taken[i] < item.repeat {
                i = usize::from(item.jump_target);
            } else if item.kind.is_navigation() {
                return Some(i);
            } else {
                i += 1;
            }
        }
        None
    }

    /// The navigation item before the current one (in index order).
    fn previous_navigation(&self, index: usize) -> Option<usize> {
        self.mission.items()[..index]
            .iter()
            .rposition(|i| i.kind.is_navigation())
    }

    fn previous(&self, projection: &MapProjection) -> PositionSetpoint {
        self.previous_navigation(self.index)
            .map_or(PositionSetpoint::INVALID, |i| self.target(i, projection))
    }

    /// After the last item: hold at the last target, or stay idle after a landing.
    fn finished_triplet(&self, projection: &MapProjection) -> PositionSetpointTriplet {
        let Some(last) = self.last_navigation() else {
            // Only "do" items: hold at home.
            return self.hold_at_home(projection);
        };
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

    fn hold_at_home(&self, projection: &MapProjection) -> PositionSetpointTriplet {
        let (lat, lon) = projection.reproject(f64::from(self.start.x), f64::from(self.start.y));
        let hold = PositionSetpoint {
            valid: true,
            kind: SetpointKind::Loiter,
            position: self.start,
            lat,
            lon,
            alt: self.home_alt,
            yaw: self.yaw_sp,
            acceptance_radius: self.params.acceptance_radius,
            cruise_speed: self.speed,
        };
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
        if item.kind == ItemKind::Yaw {
            if self.yaw_target.is_nan() {
                self.yaw_target = if item.relative_yaw {
                    wrap_pi(input.heading + item.yaw)
                } else {
                    wrap_pi(item.yaw)
                };
            }
            self.yaw_sp = self.yaw_target;
            return;
        }
        if item.kind.holds_here() {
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
            // Held until the operator moves the mission on.
            ItemKind::LoiterUnlimited => return false,
            // Turning where the vehicle is: reached once the nose points within MIS_YAW_ERR.
            ItemKind::Yaw => {
                return self.yaw_target.is_finite()
                    && wrap_pi(self.yaw_target - input.heading).abs() < self.params.yaw_error;
            }
            // Holding where the vehicle is: the time runs from the item's start.
            ItemKind::Delay | ItemKind::ConditionDelay => {
                if let ItemState::Approach = self.state {
                    self.state = ItemState::Holding {
                        since_ns: input.time_ns,
                    };
                }
                return self.hold_elapsed(&item, input);
            }
            ItemKind::Waypoint | ItemKind::Loiter | ItemKind::LoiterTurns => {
                let d = distance_to(input.lat, input.lon, target.lat, target.lon) as f32;
                d <= target.acceptance_radius && alt_error <= self.params.altitude_acceptance_radius
            }
            // Done at once, never flown to.
            ItemKind::ChangeSpeed | ItemKind::Jump | ItemKind::SetHome | ItemKind::Payload => {
                return true;
            }
        };
        if !position_reached {
            return matches!(self.state, ItemState::Holding { .. })
                && self.hold_elapsed(&item, input);
        }
        if item.yaw.is_finite() && item.kind != ItemKind::Takeoff && !item.kind.holds_here() {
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
            ItemKind::Waypoint if item.hold_time > 0.0 => SetpointKind::Loiter,
            ItemKind::Waypoint => SetpointKind::Position,
            _ => SetpointKind::Loiter,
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
            cruise_speed: if item.cruise_speed.is_finite() {
                item.cruise_speed
            } else {
                self.speed
            },
        }
    }

    fn horizontal_of(&self, index: usize, projection: &MapProjection) -> (f64, f64) {
        let items = self.mission.items();
        // Walk back to the nearest navigation item that names a position (an item holding
        // where the vehicle is names none); the start point otherwise.
        for i in (0..=index).rev() {
            if !items[i].kind.is_navigation() || items[i].kind.holds_here() {
                continue;
            }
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
            if !items[i].kind.is_navigation() || items[i].kind.holds_here() {
                continue;
            }
            if items[i].altitude.is_finite() {
                return items[i].altitude;
            }
        }
        0.0
    }
}

#[cfg(test)]
mod tests;
