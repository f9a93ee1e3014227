//! The commander stage (PX4 `commander` + `navigator` + `land_detector`): arming and flight
//! mode as a transition table with a pure [`next_mode`], the land detector, and the mission
//! navigator that produces the position setpoint triplet; the geofence's breach check and
//! Return's choice between home and the rally points.
//!
//! SAFETY-CRITICAL: this stage decides `armed`; the actuator stage enforces it.

use super::Stage;
use super::types::{
    ArmingCheck, CommandOutcome, CommandResult, FlightMode, HomePosition, OperatorCommand, Sample,
    VehicleStatus,
};
use crate::control::control_math::AttitudeSetpoint;
use crate::estimation::{GlobalPosition, LocalPosition};
use crate::math::Vec3;
use crate::mission::geofence::{
    self, BrakingParams, Breach, FenceBounds, FenceInput, GeoPoint, Geofence, GeofenceAction,
    GeofenceParams, RallyPoints, ReturnType,
};
use crate::mission::{
    ItemKind, LandDetector, LandDetectorInput, LandDetectorParams, Navigator, NavigatorInput,
    NavigatorParams, OffboardLossAction, OffboardParams, OffboardSetpoint, OffboardSignal,
    PositionSetpoint, PositionSetpointTriplet, ReturnInput, ReturnParams, ReturnToLaunch,
    SetpointKind,
};
use serde::{Deserialize, Serialize};

/// Commander configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommanderParams {
    /// Navigator tuning.
    pub navigator: NavigatorParams,
    /// Land detector tuning.
    pub land_detector: LandDetectorParams,
    /// Return-to-launch tuning.
    pub rtl: ReturnParams,
    /// Disarm after this long landed [s] (COM_DISARM_LAND); negative disables.
    pub disarm_land_delay: f32,
    /// Disarm when armed but not taken off for this long [s] (COM_DISARM_PRFLT); negative disables.
    pub disarm_preflight_delay: f32,
    /// Arming is refused until the position estimate has been valid this long [s], so that
    /// home (set at arming) is an averaged estimate rather than the first GPS fix (PX4's
    /// EKF2 GPS checks play this role).
    pub preflight_settle_time: f32,
    /// In flight, the position estimate must be invalid this long before the position-loss
    /// failsafe lands (COM_POS_FS_DELAY) [s]: a GPS fix that comes back within it (a
    /// dead-reckoning timeout just missed) is no loss.
    pub position_loss_delay: f32,
    /// Takeoff altitude above home of the takeoff command when it names none [m]
    /// (MIS_TAKEOFF_ALT).
    pub takeoff_altitude: f32,
    /// Offboard mode: the stream's loss timeout and what its loss does.
    pub offboard: OffboardParams,
    /// Geofence bounds and the breach action (GF_*).
    pub geofence: GeofenceParams,
    /// The position loop's limits, for the braking distance of the breach prediction.
    pub braking: BrakingParams,
    /// Where Return goes: home or a rally point (RTL_TYPE).
    pub return_type: ReturnType,
}

impl Default for CommanderParams {
    fn default() -> Self {
        Self {
            navigator: NavigatorParams::default(),
            land_detector: LandDetectorParams::default(),
            rtl: ReturnParams::default(),
            disarm_land_delay: 2.0,
            disarm_preflight_delay: 10.0,
            preflight_settle_time: 5.0,
            position_loss_delay: 1.0,
            takeoff_altitude: 2.5,
            offboard: OffboardParams::default(),
            geofence: GeofenceParams::default(),
            braking: BrakingParams::default(),
            return_type: ReturnType::Closest,
        }
    }
}

/// The conditions the mode transitions depend on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ModeConditions {
    /// The operator asks to arm.
    pub arm_request: bool,
    /// The arm request skips the preflight checks (forced).
    pub force_arm: bool,
    /// The operator asks to disarm.
    pub disarm_request: bool,
    /// The operator forces a disarm, in flight too (an emergency stop).
    pub force_disarm_request: bool,
    /// The operator asks to start the mission.
    pub mission_start_request: bool,
    /// The operator asks to land.
    pub land_request: bool,
    /// The operator asks to take off.
    pub takeoff_request: bool,
    /// The operator asks to return to launch.
    pub rtl_request: bool,
    /// The operator asks to hold the current position.
    pub hold_request: bool,
    /// The operator asks for offboard control.
    pub offboard_request: bool,
    /// A companion program's setpoint stream is flowing: its newest setpoint is no older
    /// than one 2 Hz period (and COM_OF_LOSS_T). What the switch to Offboard needs.
    pub offboard_signal: bool,
    /// In Offboard, the stream is lost (its newest setpoint older than COM_OF_LOSS_T).
    pub offboard_lost: bool,
    /// Holding after an offboard loss for COM_FAIL_ACT_T: the action now due.
    pub offboard_loss_due: Option<OffboardLossAction>,
    /// In flight, the vehicle breaks the geofence's bounds (where it would stop, with
    /// GF_PREDICT): GF_ACTION when it is hold, return or land.
    pub fence_breach: Option<GeofenceAction>,
    /// The vehicle is outside the geofence's bounds now (what arming checks).
    pub outside_fence: bool,
    /// Local position and velocity estimates are valid.
    pub estimate_valid: bool,
    /// The estimate has been invalid for COM_POS_FS_DELAY: position lost.
    pub estimate_lost: bool,
    /// Preflight checks pass: the estimate has been valid for the settle time.
    pub preflight_ok: bool,
    /// Every mission item is done.
    pub mission_finished: bool,
    /// The mission's last item is a landing.
    pub mission_ends_with_land: bool,
    /// The mission's last item is a return to launch.
    pub mission_ends_with_rtl: bool,
    /// The takeoff altitude is reached.
    pub takeoff_reached: bool,
    /// The land detector reports landed.
    pub landed: bool,
    /// Landed for at least COM_DISARM_LAND.
    pub landed_for_disarm_delay: bool,
    /// Armed on the ground without taking off for at least COM_DISARM_PRFLT.
    pub preflight_timeout: bool,
    /// Landed for at least COM_DISARM_LAND after having flown since arming.
    pub landed_after_flight: bool,
    /// The stack is no longer whole: the supervisor died, or gave up on a role. The flight
    /// must end (faults.md §2).
    pub supervision_lost: bool,
    /// The failing arming check another process reports (the output board, the sensors),
    /// or `Pass`. SAFETY-CRITICAL: no arm, forced or not, while one fails.
    pub arming_check: ArmingCheck,
}

/// One row of the table: from-mode, guard, to-mode.
type Transition = (FlightMode, fn(&ModeConditions) -> bool, FlightMode);

/// The flight-mode transition table. Rows are checked top to bottom; the first that matches
/// gives the next mode (the table is data; [`next_mode`] only walks it).
const TRANSITIONS: &[Transition] = {
    use FlightMode::{Hold, Land, Mission, Offboard, Ready, Return, Standby, Takeoff};
    use GeofenceAction as Fence;
    use OffboardLossAction as Loss;
    &[
        // SAFETY-CRITICAL: disarm on request only when landed, or when forced (emergency stop).
        (Ready, |c| c.disarm_request, Standby),
        (Mission, |c| c.disarm_request && c.landed, Standby),
        (Hold, |c| c.disarm_request && c.landed, Standby),
        (Land, |c| c.disarm_request && c.landed, Standby),
        (Takeoff, |c| c.disarm_request && c.landed, Standby),
        (Return, |c| c.disarm_request && c.landed, Standby),
        (Offboard, |c| c.disarm_request && c.landed, Standby),
        (Mission, |c| c.force_disarm_request, Standby),
        (Hold, |c| c.force_disarm_request, Standby),
        (Land, |c| c.force_disarm_request, Standby),
        (Takeoff, |c| c.force_disarm_request, Standby),
        (Return, |c| c.force_disarm_request, Standby),
        (Offboard, |c| c.force_disarm_request, Standby),
        (
            Standby,
            |c| {
                c.arm_request
                    && (c.preflight_ok || c.force_arm)
                    && !c.supervision_lost
                    && c.arming_check == ArmingCheck::Pass
            },
            Ready,
        ),
        // Failsafe: the stack is no longer whole → disarm on the ground, land in flight.
        (Ready, |c| c.supervision_lost, Standby),
        (Mission, |c| c.supervision_lost, Land),
        (Hold, |c| c.supervision_lost, Land),
        (Takeoff, |c| c.supervision_lost, Land),
        (Return, |c| c.supervision_lost, Land),
        (Offboard, |c| c.supervision_lost, Land),
        (Ready, |c| c.preflight_timeout, Standby),
        (
            Ready,
            |c| c.mission_start_request && c.estimate_valid,
            Mission,
        ),
        (Ready, |c| c.takeoff_request && c.estimate_valid, Takeoff),
        (
            Ready,
            |c| c.offboard_request && c.offboard_signal && c.estimate_valid,
            Offboard,
        ),
        // Failsafe: no position estimate in flight for COM_POS_FS_DELAY → land in place.
        (Mission, |c| c.estimate_lost, Land),
        (Hold, |c| c.estimate_lost, Land),
        (Takeoff, |c| c.estimate_lost, Land),
        (Return, |c| c.estimate_lost, Land),
        (Offboard, |c| c.estimate_lost, Land),
        // Failsafe: the companion program's stream stopped → hold for COM_FAIL_ACT_T, then
        // COM_OBL_RC_ACT (rows below), unless the operator takes over first.
        (Offboard, |c| c.offboard_lost, Hold),
        (Mission, |c| c.land_request, Land),
        (Hold, |c| c.land_request, Land),
        (Takeoff, |c| c.land_request, Land),
        (Return, |c| c.land_request, Land),
        (Offboard, |c| c.land_request, Land),
        (Mission, |c| c.rtl_request, Return),
        (Hold, |c| c.rtl_request, Return),
        (Takeoff, |c| c.rtl_request, Return),
        (Land, |c| c.rtl_request, Return),
        (Offboard, |c| c.rtl_request, Return),
        // Failsafe: a geofence breach → GF_ACTION. The operator's land and return come
        // first; a hold, mission or offboard request does not override it.
        (Mission, |c| c.fence_breach == Some(Fence::Hold), Hold),
        (Takeoff, |c| c.fence_breach == Some(Fence::Hold), Hold),
        (Offboard, |c| c.fence_breach == Some(Fence::Hold), Hold),
        (Mission, |c| c.fence_breach == Some(Fence::Return), Return),
        (Takeoff, |c| c.fence_breach == Some(Fence::Return), Return),
        (Offboard, |c| c.fence_breach == Some(Fence::Return), Return),
        (Hold, |c| c.fence_breach == Some(Fence::Return), Return),
        (Mission, |c| c.fence_breach == Some(Fence::Land), Land),
        (Takeoff, |c| c.fence_breach == Some(Fence::Land), Land),
        (Offboard, |c| c.fence_breach == Some(Fence::Land), Land),
        (Hold, |c| c.fence_breach == Some(Fence::Land), Land),
        (Mission, |c| c.hold_request, Hold),
        (Takeoff, |c| c.hold_request, Hold),
        (Return, |c| c.hold_request, Hold),
        (Land, |c| c.hold_request, Hold),
        (Offboard, |c| c.hold_request, Hold),
        (Hold, |c| c.mission_start_request, Mission),
        (Takeoff, |c| c.mission_start_request, Mission),
        (Return, |c| c.mission_start_request, Mission),
        (Land, |c| c.mission_start_request, Mission),
        (Offboard, |c| c.mission_start_request, Mission),
        (
            Mission,
            |c| c.offboard_request && c.offboard_signal,
            Offboard,
        ),
        (Hold, |c| c.offboard_request && c.offboard_signal, Offboard),
        (
            Takeoff,
            |c| c.offboard_request && c.offboard_signal,
            Offboard,
        ),
        (
            Return,
            |c| c.offboard_request && c.offboard_signal,
            Offboard,
        ),
        (Land, |c| c.offboard_request && c.offboard_signal, Offboard),
        // The offboard loss's action, after the hold (SAFETY-CRITICAL: disarm only when
        // COM_OBL_RC_ACT asks for it).
        (Hold, |c| c.offboard_loss_due == Some(Loss::Land), Land),
        (Hold, |c| c.offboard_loss_due == Some(Loss::Return), Return),
        (Hold, |c| c.offboard_loss_due == Some(Loss::Disarm), Standby),
        (
            Mission,
            |c| c.mission_finished && c.mission_ends_with_land && c.landed_for_disarm_delay,
            Standby,
        ),
        (
            Mission,
            |c| c.mission_finished && c.mission_ends_with_rtl,
            Return,
        ),
        (
            Mission,
            |c| c.mission_finished && !c.mission_ends_with_land,
            Hold,
        ),
        (Takeoff, |c| c.takeoff_reached, Hold),
        (Land, |c| c.landed_for_disarm_delay, Standby),
        (Return, |c| c.landed_for_disarm_delay, Standby),
        (Offboard, |c| c.landed_after_flight, Standby),
    ]
};

/// The mode after `mode` under `conditions` (pure; one row of [`TRANSITIONS`] at most).
pub fn next_mode(mode: FlightMode, conditions: &ModeConditions) -> FlightMode {
    TRANSITIONS
        .iter()
        .find(|(from, guard, _)| *from == mode && guard(conditions))
        .map_or(mode, |(_, _, to)| *to)
}

/// PX4's arming checks that the commander can judge (`PreFlightCheck`), and the ones other
/// processes report ([`ArmingCheck`]): why arming is refused, or `None` when it may arm. A
/// forced arm skips the estimate checks, never the supervision check nor a reported one
/// (unlike PX4's force arm): an output board that is absent or refuses our frames, or
/// sensors that fail, cannot be flown on by insisting.
pub fn arm_refusal(
    conditions: &ModeConditions,
    global_valid: bool,
    force: bool,
) -> Option<CommandResult> {
    if conditions.supervision_lost {
        Some(CommandResult::SupervisionLost)
    } else if let Some(refusal) = conditions.arming_check.refusal() {
        Some(refusal)
    } else if force {
        None
    } else if !conditions.estimate_valid {
        Some(CommandResult::NoPosition)
    } else if !global_valid {
        Some(CommandResult::NoGlobalPosition)
    } else if !conditions.preflight_ok {
        Some(CommandResult::NotSettled)
    } else if conditions.outside_fence {
        Some(CommandResult::OutsideFence)
    } else {
        None
    }
}

/// Commander inputs of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommanderInputs {
    /// Local position estimate of this step.
    pub local_position: Sample<LocalPosition>,
    /// Global position estimate of this step.
    pub global_position: Option<Sample<GlobalPosition>>,
    /// Latest attitude setpoint (for the thrust the land detector needs).
    pub attitude_setpoint: Option<Sample<AttitudeSetpoint>>,
    /// Latest operator command.
    pub command: Option<OperatorCommand>,
    /// The supervisor died or gave up on a role (see [`ModeConditions::supervision_lost`]).
    pub supervision_lost: bool,
    /// The failing arming check another process reports, or `Pass` (see
    /// [`ModeConditions::arming_check`]).
    pub arming_check: ArmingCheck,
    /// The latest offboard setpoint, whatever its age (the stream's life is judged here).
    pub offboard: Option<Sample<OffboardSetpoint>>,
}

/// What the commander publishes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommanderOutputs {
    /// Vehicle status.
    pub status: VehicleStatus,
    /// Setpoint triplet for the position loop.
    pub setpoint: PositionSetpointTriplet,
}

/// Commander state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CommanderStage {
    params: CommanderParams,
    navigator: Navigator,
    land_detector: LandDetector,
    mode: FlightMode,
    failsafe: bool,
    last_command_sequence: Option<u32>,
    /// Requests waiting until they can be served (arm waits for the preflight checks).
    pending: OperatorCommand,
    /// The outcome of the last command.
    outcome: CommandOutcome,
    estimate_valid_since_ns: Option<u64>,
    estimate_invalid_since_ns: Option<u64>,
    landed_since_ns: Option<u64>,
    ready_since_ns: Option<u64>,
    land_point: Vec3,
    hold_yaw: f32,
    /// A cold restart in land mode: take the land point from the next estimate.
    land_point_pending: bool,
    /// Where the vehicle armed.
    home: HomePosition,
    /// Identity of the mission loaded.
    mission_id: u32,
    /// Identity of the newest mission refused.
    refused_mission_id: u32,
    /// The mission was cleared.
    cleared: bool,
    /// Hold at `hold_point` (an operator hold), rather than at the mission's last item.
    hold_here: bool,
    hold_point: Vec3,
    /// The takeoff mode's target, local NED.
    takeoff_target: Vec3,
    /// The return in progress.
    rtl: Option<ReturnToLaunch>,
    /// Its destination's altitude AMSL [m].
    rtl_destination_alt: f32,
    /// The cruise speed of an operator hold's flight to its point [m/s] (a reposition's, or
    /// the last speed change); NaN = MPC_XY_CRUISE.
    hold_speed: f32,
    /// The last estimate, for a mission loaded between steps.
    last_position: Vec3,
    last_heading: f32,
    /// Whether the offboard stream is alive.
    offboard_signal: OffboardSignal,
    /// Holding since this time after an offboard loss: COM_OBL_RC_ACT follows the hold.
    offboard_loss_since_ns: Option<u64>,
    /// The vehicle has left the ground (a metre above home) since it armed.
    flew: bool,
    /// The geofence (the ground station's, or the plan file's).
    fence: Geofence,
    /// The rally points Return may go to.
    rally: RallyPoints,
    /// Identity of the fence and rally points loaded.
    fence_id: u32,
    /// The bounds broken at the last step (what the status reports).
    breach: Breach,
    /// Where a breach's hold holds, local NED [m].
    fence_hold: Vec3,
}

impl CommanderStage {
    /// A disarmed commander with `mission` loaded.
    pub fn new(params: CommanderParams, mission: crate::mission::Mission) -> Self {
        Self {
            params,
            navigator: Navigator::new(params.navigator, mission),
            land_detector: LandDetector::new(params.land_detector),
            mode: FlightMode::Standby,
            failsafe: false,
            last_command_sequence: None,
            pending: OperatorCommand::default(),
            outcome: CommandOutcome::default(),
            estimate_valid_since_ns: None,
            estimate_invalid_since_ns: None,
            landed_since_ns: None,
            ready_since_ns: None,
            land_point: Vec3::zeros(),
            hold_yaw: f32::NAN,
            land_point_pending: false,
            home: HomePosition::default(),
            mission_id: 0,
            refused_mission_id: 0,
            cleared: false,
            hold_here: false,
            hold_point: Vec3::zeros(),
            takeoff_target: Vec3::zeros(),
            rtl: None,
            rtl_destination_alt: 0.0,
            hold_speed: f32::NAN,
            last_position: Vec3::zeros(),
            last_heading: 0.0,
            offboard_signal: OffboardSignal::default(),
            offboard_loss_since_ns: None,
            flew: false,
            fence: Geofence::EMPTY,
            rally: RallyPoints::EMPTY,
            fence_id: 0,
            breach: Breach::default(),
            fence_hold: Vec3::zeros(),
        }
    }

    /// Replaces the geofence and the rally points (identity `id`) between two steps: the
    /// next step checks the new fence; a return in progress keeps its destination.
    pub fn load_fence(&mut self, fence: Geofence, rally: RallyPoints, id: u32) {
        self.fence = fence;
        self.rally = rally;
        self.fence_id = id;
    }

    /// Identity of the fence and rally points loaded.
    pub fn fence_id(&self) -> u32 {
        self.fence_id
    }

    /// A cold restart: only the safety registers survived (armed follows the mode; the
    /// mission item and the count of items done). The navigator resumes at that item, the
    /// land detector and timers start afresh; a landing lands where the vehicle is. Home is
    /// the local origin.
    pub fn resume_cold(&mut self, mode: FlightMode, failsafe: bool, current: u16, reached: u16) {
        self.mode = mode;
        self.failsafe = failsafe;
        if matches!(mode, FlightMode::Mission | FlightMode::Hold) {
            self.navigator.resume_at(current, reached);
        }
        self.land_point_pending = matches!(mode, FlightMode::Land | FlightMode::Takeoff);
        if mode == FlightMode::Takeoff {
            // The target is lost with the state: hold where the vehicle is.
            self.mode = FlightMode::Hold;
            self.hold_here = true;
        }
        // The launcher's arm-and-start was served before the restart.
        self.pending = OperatorCommand::default();
    }

    /// Current mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// Identity of the newest mission seen (loaded or refused).
    pub fn mission_id(&self) -> u32 {
        self.mission_id.max(self.refused_mission_id)
    }

    /// Replaces the mission with `mission` (identity `id`) between two steps, atomically: a
    /// vehicle flying the mission flies the new one from its first item (a leading takeoff
    /// skipped in the air), with the same home; one holding keeps holding where it is; on
    /// the ground the new mission waits for the start.
    pub fn load_mission(&mut self, mission: crate::mission::Mission, id: u32) {
        self.navigator = Navigator::new(self.params.navigator, mission);
        self.mission_id = id;
        self.cleared = false;
        match self.mode {
            FlightMode::Mission => {
                let home = self.home_or_origin();
                self.navigator
                    .start_at_home(home.position, home.alt, self.last_heading, true);
            }
            FlightMode::Hold if !self.hold_here => {
                self.hold_here = true;
                self.hold_point = self.last_position;
                self.hold_yaw = self.last_heading;
            }
            _ => {}
        }
    }

    /// Clears the mission (identity `id`): nothing to start until a new one is loaded; a
    /// vehicle flying it holds where it is.
    pub fn clear_mission(&mut self, id: u32) {
        self.cleared = true;
        self.mission_id = id;
        if self.mode == FlightMode::Mission {
            self.mode = FlightMode::Hold;
            self.hold_here = true;
            self.hold_point = self.last_position;
            self.hold_yaw = self.last_heading;
        }
    }

    /// Records mission `id` as seen without loading it (it failed validation): the mission
    /// flown stays.
    pub fn refuse_mission(&mut self, id: u32) {
        self.refused_mission_id = self.refused_mission_id.max(id);
    }

    fn home_or_origin(&self) -> HomePosition {
        if self.home.valid {
            self.home
        } else {
            HomePosition {
                valid: false,
                position: Vec3::zeros(),
                lat: f64::NAN,
                lon: f64::NAN,
                alt: 0.0,
            }
        }
    }

    /// Why a ground-station request cannot be served from the current mode, if it cannot.
    fn judge(
        &self,
        r: &OperatorCommand,
        c: &ModeConditions,
        global_valid: bool,
    ) -> Option<CommandResult> {
        let on_ground = matches!(self.mode, FlightMode::Standby | FlightMode::Ready);
        if r.arm
            && self.mode == FlightMode::Standby
            && let Some(why) = arm_refusal(c, global_valid, r.force)
        {
            return Some(why);
        }
        if r.disarm && !on_ground && !c.landed && !r.force {
            return Some(CommandResult::NotLanded);
        }
        let armed_after = self.mode != FlightMode::Standby || r.arm;
        if (r.takeoff || r.start_mission) && !armed_after {
            return Some(CommandResult::NotArmed);
        }
        if (r.start_mission || r.set_current >= 0) && self.cleared {
            return Some(CommandResult::NoSuchItem);
        }
        if r.takeoff && !on_ground {
            return Some(CommandResult::WrongMode);
        }
        if (r.land || r.return_to_launch || r.hold) && on_ground {
            return Some(CommandResult::OnGround);
        }
        if (r.takeoff || r.start_mission || r.return_to_launch || r.hold) && !c.estimate_valid {
            return Some(CommandResult::NoPosition);
        }
        if r.reposition {
            if on_ground {
                return Some(CommandResult::OnGround);
            }
            if !c.estimate_valid || !global_valid {
                return Some(CommandResult::NoPosition);
            }
            // Without the change-mode flag a reposition only moves a hold's point (PX4).
            if !r.hold && self.mode != FlightMode::Hold {
                return Some(CommandResult::WrongMode);
            }
            // PX4 `geofence_allows_position`: a point outside the fence is refused.
            if !self.fence_allows(r) {
                return Some(CommandResult::OutsideFence);
            }
        }
        if r.cruise_speed.is_finite() && r.cruise_speed < 0.0 {
            return Some(CommandResult::WrongMode);
        }
        if r.offboard {
            if !armed_after {
                return Some(CommandResult::NotArmed);
            }
            if !c.offboard_signal {
                return Some(CommandResult::NoOffboardSignal);
            }
            if !c.estimate_valid {
                return Some(CommandResult::NoPosition);
            }
        }
        // While a breach is handled, nothing flies the vehicle back out.
        if (r.start_mission || r.offboard) && c.fence_breach.is_some() {
            return Some(CommandResult::OutsideFence);
        }
        // PX4's feasibility check: a mission that leaves the fence does not start.
        if r.start_mission
            && let Some(bounds) = self.fence_bounds()
            && geofence::mission_violation(&bounds, self.navigator.mission()).is_some()
        {
            return Some(CommandResult::MissionOutsideFence);
        }
        None
    }

    /// The geofence's bounds about home, if home is set and there are any.
    fn fence_bounds(&self) -> Option<FenceBounds<'_>> {
        let bounds = FenceBounds {
            fence: &self.fence,
            params: &self.params.geofence,
            home: GeoPoint::new(self.home.lat, self.home.lon),
        };
        (self.home.valid && !bounds.is_unbounded()).then_some(bounds)
    }

    /// `true` unless a reposition's target is outside the fence's bounds (its altitude
    /// above home from the AMSL one; NaN coordinates are the vehicle's, judged by the
    /// breach check instead).
    fn fence_allows(&self, r: &OperatorCommand) -> bool {
        let Some(bounds) = self.fence_bounds() else {
            return true;
        };
        if self.params.geofence.action == GeofenceAction::None
            || !(r.reposition_lat.is_finite() && r.reposition_lon.is_finite())
        {
            return true;
        }
        let altitude = if r.reposition_alt.is_finite() {
            r.reposition_alt - self.home.alt
        } else {
            self.home.position.z - self.last_position.z
        };
        !bounds
            .breach(&GeoPoint::new(r.reposition_lat, r.reposition_lon), altitude)
            .any()
    }

    /// A reposition accepted in Hold: the hold point moves to the target (NaN coordinates
    /// keep the vehicle's own), facing the target heading (NaN: the current one).
    fn reposition(&mut self, r: &OperatorCommand, lp: &LocalPosition) {
        self.hold_here = true;
        let (mut north, mut east) = (lp.position.x, lp.position.y);
        if r.reposition_lat.is_finite() && r.reposition_lon.is_finite() {
            let (n, e) = crate::geo::MapProjection::new(lp.ref_lat, lp.ref_lon)
                .project(r.reposition_lat, r.reposition_lon);
            (north, east) = (n as f32, e as f32);
        }
        let home = self.home_or_origin();
        let (home_alt, home_z) = if home.valid {
            (home.alt, home.position.z)
        } else {
            (lp.ref_alt, 0.0)
        };
        let z = if r.reposition_alt.is_finite() {
            home_z - (r.reposition_alt - home_alt)
        } else {
            lp.position.z
        };
        self.hold_point = Vec3::new(north, east, z);
        self.hold_yaw = if r.reposition_yaw.is_finite() {
            crate::math::wrap_pi(r.reposition_yaw)
        } else {
            lp.heading
        };
    }

    /// The result of a request that was not refused: accepted if the mode it asked for was
    /// entered.
    fn served(&self, r: &OperatorCommand) -> CommandResult {
        let mode_ok = |asked: bool, mode: FlightMode| !asked || self.mode == mode;
        let ok = mode_ok(r.disarm, FlightMode::Standby)
            && (!r.arm || self.mode != FlightMode::Standby)
            && mode_ok(r.takeoff, FlightMode::Takeoff)
            && mode_ok(r.start_mission, FlightMode::Mission)
            && mode_ok(r.land, FlightMode::Land)
            && mode_ok(r.return_to_launch, FlightMode::Return)
            && mode_ok(r.hold, FlightMode::Hold)
            && mode_ok(r.reposition, FlightMode::Hold)
            && mode_ok(r.offboard, FlightMode::Offboard);
        if ok {
            CommandResult::Accepted
        } else {
            CommandResult::WrongMode
        }
    }

    fn set_home(&mut self, lp: &LocalPosition, global: Option<GlobalPosition>) {
        let (lat, lon, alt) = match global.filter(|g| g.valid) {
            Some(g) => (g.lat, g.lon, g.alt),
            None => {
                let (lat, lon) = crate::geo::MapProjection::new(lp.ref_lat, lp.ref_lon)
                    .reproject(f64::from(lp.position.x), f64::from(lp.position.y));
                (lat, lon, lp.ref_alt - lp.position.z)
            }
        };
        self.home = HomePosition {
            valid: true,
            position: lp.position,
            lat,
            lon,
            alt,
        };
    }

    fn mission_ends_with(&self, kind: ItemKind) -> bool {
        self.navigator
            .mission()
            .items()
            .iter()
            .rfind(|i| i.kind.is_navigation())
            .is_some_and(|i| i.kind == kind)
    }

    fn enter(
        &mut self,
        mode: FlightMode,
        lp: &LocalPosition,
        failsafe: bool,
        request: Option<OperatorCommand>,
        landed: bool,
    ) {
        match mode {
            FlightMode::Land => {
                self.failsafe = failsafe;
                self.land_point = lp.position;
                self.hold_yaw = lp.heading;
            }
            FlightMode::Hold => {
                // An operator hold (or the end of a takeoff) holds here; the end of the
                // mission holds at its last item (the navigator's).
                self.hold_here =
                    self.mode != FlightMode::Mission || request.is_some_and(|r| r.hold);
                self.hold_point = if self.mode == FlightMode::Takeoff {
                    self.takeoff_target
                } else {
                    lp.position
                };
                self.hold_yaw = lp.heading;
            }
            FlightMode::Takeoff => {
                let altitude = request
                    .map(|r| r.takeoff_altitude)
                    .filter(|a| a.is_finite() && *a > 0.0)
                    .unwrap_or(self.params.takeoff_altitude);
                let home = self.home_or_origin();
                self.takeoff_target =
                    Vec3::new(lp.position.x, lp.position.y, home.position.z - altitude);
                self.hold_point = self.takeoff_target;
                self.hold_yaw = lp.heading;
            }
            FlightMode::Return => self.rtl = None,
            FlightMode::Offboard => {
                // What the position loop holds should a setpoint be missing.
                self.hold_here = true;
                self.hold_point = lp.position;
                self.hold_yaw = lp.heading;
            }
            // PX4 `Mission::need_to_reset_mission`: a mission flown to its end, landed and
            // disarmed, starts again from its first item when the vehicle is armed and the
            // mission started again (as the first time: from where the vehicle stands).
            FlightMode::Mission
                if matches!(self.mode, FlightMode::Standby | FlightMode::Ready)
                    && self.navigator.progress().finished =>
            {
                self.navigator = Navigator::new(self.params.navigator, *self.navigator.mission());
            }
            FlightMode::Mission if self.mode != FlightMode::Ready && !self.navigator.started() => {
                // A mission started in the air (or loaded since the last start) keeps home.
                let home = self.home_or_origin();
                self.navigator
                    .start_at_home(home.position, home.alt, lp.heading, !landed);
            }
            _ => {}
        }
        if mode != self.mode {
            // PX4: a speed change lasts until the mode changes.
            self.hold_speed = f32::NAN;
        }
        self.mode = mode;
    }

    /// Hold (or climb to) `hold_point` facing `hold_yaw`.
    fn hold_triplet(&self, lp: &LocalPosition, kind: SetpointKind) -> PositionSetpointTriplet {
        let home = self.home_or_origin();
        let alt =
            if home.valid { home.alt } else { lp.ref_alt } + (home.position.z - self.hold_point.z);
        let params = ReturnParams {
            acceptance_radius: self.params.navigator.acceptance_radius,
            ..self.params.rtl
        };
        let input = ReturnInput {
            position: lp.position,
            heading: lp.heading,
            ref_lat: lp.ref_lat,
            ref_lon: lp.ref_lon,
            home_alt: alt,
        };
        let mut current = crate::mission::rtl::setpoint(
            kind,
            self.hold_point,
            alt,
            self.hold_yaw,
            &params,
            &input,
        );
        current.cruise_speed = self.hold_speed;
        PositionSetpointTriplet {
            previous: PositionSetpoint::INVALID,
            current,
            next: PositionSetpoint::INVALID,
        }
    }

    fn land_triplet(&self) -> PositionSetpointTriplet {
        let current = PositionSetpoint {
            valid: true,
            kind: SetpointKind::Land,
            position: Vec3::new(self.land_point.x, self.land_point.y, 0.0),
            yaw: self.hold_yaw,
            acceptance_radius: self.params.navigator.acceptance_radius,
            ..PositionSetpoint::INVALID
        };
        PositionSetpointTriplet {
            previous: PositionSetpoint::INVALID,
            current,
            next: PositionSetpoint::INVALID,
        }
    }
}

impl CommanderStage {
    /// The offboard stream's life, and the action an offboard loss's hold has made due;
    /// whether the vehicle has flown since arming.
    fn offboard_conditions(
        &mut self,
        inputs: &CommanderInputs,
        facts: &StepFacts,
        c: &mut ModeConditions,
    ) {
        let t = inputs.local_position.timestamp_ns;
        let p = self.params.offboard;
        self.offboard_signal
            .observe(inputs.offboard.as_ref().map(|s| &s.value), t);
        c.offboard_signal = self.offboard_signal.proven(t, p.loss_timeout);
        c.offboard_lost =
            self.mode == FlightMode::Offboard && !self.offboard_signal.present(t, p.loss_timeout);
        let delay_ns = (f64::from(p.action_delay.max(0.0)) * 1e9) as u64;
        c.offboard_loss_due = self
            .offboard_loss_since_ns
            .filter(|since| self.mode == FlightMode::Hold && t.saturating_sub(*since) >= delay_ns)
            .map(|_| p.loss_action)
            .filter(|a| *a != OffboardLossAction::Hold);
        // Flown: the land detector let go of the ground and the vehicle climbed a metre
        // above home (the detector alone lets go briefly while the motors spool up).
        let climbed =
            inputs.local_position.value.position.z < self.home_or_origin().position.z - 1.0;
        self.flew = match self.mode {
            FlightMode::Standby | FlightMode::Ready => false,
            _ => self.flew || (!facts.land.landed && climbed),
        };
        c.landed_after_flight = c.landed_for_disarm_delay && self.flew;
    }
}

impl CommanderStage {
    /// The geofence check of the step (PX4 `Navigator::geofence_breach_check`): whether the
    /// vehicle is outside the bounds now (what arming checks) and, in flight, the bounds it
    /// breaks where it would stop (GF_PREDICT), with GF_ACTION's hold point. GF_ACTION none
    /// checks nothing.
    fn fence_conditions(
        &mut self,
        inputs: &CommanderInputs,
        facts: &StepFacts,
        c: &mut ModeConditions,
    ) {
        self.breach = Breach::default();
        let action = self.params.geofence.action;
        let global = inputs.global_position.filter(|g| g.value.valid);
        let (Some(g), Some(bounds)) = (global, self.fence_bounds()) else {
            return;
        };
        if action == GeofenceAction::None || !facts.estimate_valid {
            return;
        }
        let lp = inputs.local_position.value;
        let here = GeoPoint::new(g.value.lat, g.value.lon);
        let altitude = self.home.position.z - lp.position.z;
        c.outside_fence = bounds.breach(&here, altitude).any();
        if matches!(self.mode, FlightMode::Standby | FlightMode::Ready) || facts.land.landed {
            return;
        }
        let input = FenceInput {
            position: here,
            altitude,
            velocity: lp.velocity,
        };
        let check = geofence::check(&bounds, &self.params.braking, &input);
        self.breach = check.breach;
        if check.breach.any() {
            c.fence_breach = matches!(
                action,
                GeofenceAction::Hold | GeofenceAction::Return | GeofenceAction::Land
            )
            .then_some(action);
            let (north, east) = crate::geo::MapProjection::new(lp.ref_lat, lp.ref_lon)
                .project(check.hold.lat, check.hold.lon);
            self.fence_hold = Vec3::new(
                north as f32,
                east as f32,
                self.home.position.z - check.hold_altitude,
            );
        }
    }

    /// Where a return goes, local NED, and that point's altitude AMSL: home, or the rally
    /// point RTL_TYPE picks (PX4 `RTL::findRtlDestination`); the rally point's altitude is
    /// the destination's, as in PX4.
    fn return_destination(&self, lp: &LocalPosition) -> (Vec3, f32) {
        let home = self.home_or_origin();
        let home_alt = if home.valid { home.alt } else { lp.ref_alt };
        if !home.valid || self.rally.is_empty() {
            return (home.position, home_alt);
        }
        let projection = crate::geo::MapProjection::new(lp.ref_lat, lp.ref_lon);
        let (lat, lon) = projection.reproject(f64::from(lp.position.x), f64::from(lp.position.y));
        match geofence::return_destination(
            self.params.return_type,
            &self.rally,
            GeoPoint::new(home.lat, home.lon),
            GeoPoint::new(lat, lon),
        ) {
            None => (home.position, home_alt),
            Some(rally) => {
                let (north, east) = projection.project(rally.position.lat, rally.position.lon);
                let above_home = rally.altitude_above_home(home.alt);
                (
                    Vec3::new(north as f32, east as f32, home.position.z - above_home),
                    home.alt + above_home,
                )
            }
        }
    }

    /// RTL_RETURN_ALT above the destination, kept below GF_MAX_VER_DIST (less the fence's
    /// vertical margin) when that bounds the flight: a return must not breach it.
    fn return_params(&self, destination: Vec3) -> ReturnParams {
        let mut params = self.params.rtl;
        let max = self.params.geofence.max_vertical_distance;
        if max > 0.0 && self.params.geofence.action != GeofenceAction::None {
            let above_home = self.home_or_origin().position.z - destination.z;
            let ceiling = max - self.params.braking.min_vertical_distance() - above_home;
            params.return_altitude = params.return_altitude.min(ceiling.max(0.0));
            params.descend_altitude = params.descend_altitude.min(params.return_altitude);
        }
        params
    }
}

/// What one step knows of the vehicle before it decides: the estimate's validity and the
/// land detector's verdict.
struct StepFacts {
    /// Local position and velocity estimates are valid.
    estimate_valid: bool,
    /// The global position is valid.
    global_valid: bool,
    /// The land detector's verdict.
    land: crate::mission::LandDetected,
}

impl CommanderStage {
    /// The land detector, and how long the vehicle has been landed.
    fn detect_land(
        &mut self,
        lp: &LocalPosition,
        t: u64,
        attitude_setpoint: Option<Sample<AttitudeSetpoint>>,
    ) -> crate::mission::LandDetected {
        let thrust = attitude_setpoint.map_or(0.0, |s| -s.value.thrust_body.z);
        let land = self.land_detector.update(&LandDetectorInput {
            time_ns: t,
            armed: self.mode != FlightMode::Standby,
            vz: lp.velocity.z,
            vxy: lp.velocity.xy().norm(),
            thrust,
        });
        if land.landed {
            self.landed_since_ns.get_or_insert(t);
        } else {
            self.landed_since_ns = None;
        }
        land
    }

    /// A new operator command: the launcher's waits (pending) until it can be served; a
    /// ground station's is served in this step or refused (the request returned).
    fn take_command(&mut self, command: Option<OperatorCommand>) -> Option<OperatorCommand> {
        let c = command.filter(|c| {
            self.last_command_sequence
                .is_none_or(|last| c.sequence > last)
        })?;
        self.last_command_sequence = Some(c.sequence);
        if c.immediate {
            self.outcome = CommandOutcome {
                sequence: c.sequence,
                result: CommandResult::Pending,
            };
            Some(c)
        } else {
            self.pending = c;
            None
        }
    }

    /// The conditions the mode transitions depend on this step (the pending requests').
    fn conditions(
        &mut self,
        lp: &LocalPosition,
        t: u64,
        facts: &StepFacts,
        lost: bool,
    ) -> ModeConditions {
        let held = |since: Option<u64>, delay: f32| {
            delay >= 0.0
                && since.is_some_and(|s| t.saturating_sub(s) as f64 * 1e-9 >= f64::from(delay))
        };
        self.estimate_valid_since_ns = if facts.estimate_valid {
            Some(self.estimate_valid_since_ns.unwrap_or(t))
        } else {
            None
        };
        self.estimate_invalid_since_ns = if facts.estimate_valid {
            None
        } else {
            Some(self.estimate_invalid_since_ns.unwrap_or(t))
        };
        let c = self.pending;
        ModeConditions {
            arm_request: c.arm,
            disarm_request: c.disarm,
            mission_start_request: c.start_mission,
            land_request: c.land,
            estimate_valid: facts.estimate_valid,
            estimate_lost: !facts.estimate_valid
                && held(
                    self.estimate_invalid_since_ns,
                    self.params.position_loss_delay.max(0.0),
                ),
            preflight_ok: held(
                self.estimate_valid_since_ns,
                self.params.preflight_settle_time.max(0.0),
            ),
            mission_finished: self.navigator.progress().finished,
            mission_ends_with_land: self.mission_ends_with(ItemKind::Land),
            mission_ends_with_rtl: self.mission_ends_with(ItemKind::ReturnToLaunch),
            takeoff_reached: self.mode == FlightMode::Takeoff
                && (lp.position.z - self.takeoff_target.z).abs()
                    <= self.params.navigator.altitude_acceptance_radius,
            landed: facts.land.landed,
            landed_for_disarm_delay: held(self.landed_since_ns, self.params.disarm_land_delay),
            preflight_timeout: held(self.ready_since_ns, self.params.disarm_preflight_delay),
            supervision_lost: lost,
            ..ModeConditions::default()
        }
    }

    /// A ground station's request this step: judged from the current mode; when not
    /// refused, it joins the conditions. The refusal, if any.
    fn admit(
        &self,
        request: Option<OperatorCommand>,
        conditions: &mut ModeConditions,
        global_valid: bool,
    ) -> Option<CommandResult> {
        let r = request?;
        let refusal = self.judge(&r, conditions, global_valid);
        if refusal.is_none() {
            conditions.arm_request |= r.arm;
            conditions.force_arm = r.arm && r.force;
            conditions.disarm_request |= r.disarm;
            conditions.force_disarm_request = r.disarm && r.force;
            conditions.mission_start_request |= r.start_mission;
            conditions.land_request |= r.land;
            conditions.takeoff_request = r.takeoff;
            conditions.rtl_request = r.return_to_launch;
            conditions.hold_request = r.hold;
            conditions.offboard_request = r.offboard;
        }
        refusal
    }

    /// The mode transition of the step ([`next_mode`]), home with it: home follows a valid
    /// estimate on the ground until arming fixes it (PX4 `Commander::set_home_position`);
    /// arm and start in one command make both transitions in the same step.
    fn transition(
        &mut self,
        inputs: &CommanderInputs,
        conditions: &ModeConditions,
        facts: &StepFacts,
        request: Option<OperatorCommand>,
    ) {
        let lp = inputs.local_position.value;
        let global = inputs.global_position.map(|g| g.value);
        if self.mode == FlightMode::Standby && facts.estimate_valid && facts.global_valid {
            self.set_home(&lp, global);
        }
        let mut next = next_mode(self.mode, conditions);
        if next == FlightMode::Ready && self.mode == FlightMode::Standby {
            self.set_home(&lp, global);
            next = next_mode(next, conditions);
        }
        if next != self.mode {
            let from = self.mode;
            // The breach made this transition: without it the table gives another mode.
            let fence_failsafe = conditions.fence_breach.is_some()
                && next_mode(
                    self.mode,
                    &ModeConditions {
                        fence_breach: None,
                        ..*conditions
                    },
                ) != next;
            let offboard_failsafe = conditions.offboard_lost
                || conditions.offboard_loss_due.is_some()
                || fence_failsafe;
            let failsafe = !facts.estimate_valid || inputs.supervision_lost;
            self.enter(next, &lp, failsafe, request, facts.land.landed);
            if fence_failsafe && next == FlightMode::Hold {
                // Hold inside the fence, on the track (GeofenceBreachAvoidance).
                self.hold_here = true;
                self.hold_point = self.fence_hold;
            }
            // The hold after an offboard loss is timed; any other mode change ends it.
            self.offboard_loss_since_ns = (from == FlightMode::Offboard
                && next == FlightMode::Hold
                && conditions.offboard_lost)
                .then_some(inputs.local_position.timestamp_ns);
            if offboard_failsafe {
                self.failsafe = true;
            } else if request.is_some() && !failsafe {
                // The operator took over.
                self.failsafe = false;
            }
        }
    }

    /// The outcome of this step's request: refused, or accepted once its mode was entered
    /// (a jump to a mission item is refused when there is no such item).
    fn answer(
        &mut self,
        request: Option<OperatorCommand>,
        mut refusal: Option<CommandResult>,
        lp: &LocalPosition,
    ) {
        let Some(r) = request else { return };
        if refusal.is_none()
            && r.set_current >= 0
            && !self.navigator.set_current(r.set_current as usize)
        {
            refusal = Some(CommandResult::NoSuchItem);
        }
        let result = refusal.unwrap_or_else(|| self.served(&r));
        if result == CommandResult::Accepted {
            // An operator's accepted command ends the hold before an offboard loss action:
            // the operator took over.
            if self.offboard_loss_since_ns.take().is_some() {
                self.failsafe = false;
            }
            if r.cruise_speed.is_finite() {
                // 0: back to MPC_XY_CRUISE (NaN in the setpoints).
                let speed = if r.cruise_speed > 0.0 {
                    r.cruise_speed
                } else {
                    f32::NAN
                };
                // A reposition's speed is for its flight to the point; a speed change is
                // for the mission too.
                if !r.reposition {
                    self.navigator.set_cruise_speed(speed);
                }
                self.hold_speed = speed;
            }
            if r.reposition {
                self.reposition(&r, lp);
            }
        }
        self.outcome = CommandOutcome {
            sequence: r.sequence,
            result,
        };
    }

    /// A pending request is served once its transition happened; disarm and land are
    /// one-shot. The ready timer and the last estimate follow the mode.
    fn retire_served(&mut self, t: u64, lp: &LocalPosition) {
        match self.mode {
            FlightMode::Standby => {
                self.pending.disarm = false;
                self.pending.land = false;
            }
            FlightMode::Ready => {
                self.pending.arm = false;
                self.pending.land = false;
            }
            FlightMode::Mission => {
                self.pending.arm = false;
                self.pending.start_mission = false;
            }
            FlightMode::Hold
            | FlightMode::Land
            | FlightMode::Takeoff
            | FlightMode::Return
            | FlightMode::Offboard => {
                self.pending.arm = false;
                self.pending.start_mission = false;
                self.pending.land = false;
            }
        }
        self.ready_since_ns = match self.mode {
            FlightMode::Ready => Some(self.ready_since_ns.unwrap_or(t)),
            _ => None,
        };
        self.last_position = lp.position;
        self.last_heading = lp.heading;
    }

    /// The setpoint triplet of the mode: the navigator's in a mission, the hold, takeoff,
    /// return or landing point otherwise.
    fn setpoint(&mut self, inputs: &CommanderInputs, facts: &StepFacts) -> PositionSetpointTriplet {
        let lp = inputs.local_position.value;
        match self.mode {
            FlightMode::Standby | FlightMode::Ready => PositionSetpointTriplet::default(),
            FlightMode::Hold | FlightMode::Offboard if self.hold_here => {
                self.hold_triplet(&lp, SetpointKind::Loiter)
            }
            FlightMode::Mission | FlightMode::Hold | FlightMode::Offboard => {
                match inputs.global_position {
                    Some(g) if facts.estimate_valid => {
                        let triplet = self.navigator.update(&NavigatorInput {
                            time_ns: inputs.local_position.timestamp_ns,
                            position: lp.position,
                            lat: g.value.lat,
                            lon: g.value.lon,
                            alt: g.value.alt,
                            heading: lp.heading,
                            ref_lat: lp.ref_lat,
                            ref_lon: lp.ref_lon,
                            landed: facts.land.landed,
                        });
                        // A set-home item moved home: the return goes there (PX4's DO_SET_HOME).
                        if let Some(h) = self.navigator.take_home_request() {
                            self.home = HomePosition {
                                valid: true,
                                position: h.position,
                                lat: h.lat,
                                lon: h.lon,
                                alt: h.alt,
                            };
                        }
                        triplet
                    }
                    _ => self.land_triplet(),
                }
            }
            FlightMode::Takeoff => self.hold_triplet(&lp, SetpointKind::Takeoff),
            FlightMode::Return => {
                // The destination is chosen once, when the return starts.
                let rtl = match self.rtl {
                    Some(rtl) => rtl,
                    None => {
                        let (destination, altitude) = self.return_destination(&lp);
                        self.rtl_destination_alt = altitude;
                        let params = self.return_params(destination);
                        ReturnToLaunch::start(&params, destination, lp.position, lp.heading)
                    }
                };
                let params = self.return_params(rtl.destination());
                let input = ReturnInput {
                    position: lp.position,
                    heading: lp.heading,
                    ref_lat: lp.ref_lat,
                    ref_lon: lp.ref_lon,
                    home_alt: self.rtl_destination_alt,
                };
                self.rtl.insert(rtl).update(&params, &input)
            }
            FlightMode::Land => self.land_triplet(),
        }
    }

    /// The vehicle status the step publishes.
    fn status(&self, land: crate::mission::LandDetected, armable: bool) -> VehicleStatus {
        let mut progress = self.navigator.progress();
        if self.cleared {
            progress = crate::mission::MissionProgress::default();
        }
        let ends_landed = self.mission_ends_with(ItemKind::Land)
            || self.mission_ends_with(ItemKind::ReturnToLaunch);
        let completed = progress.finished && (!ends_landed || self.mode == FlightMode::Standby);
        VehicleStatus {
            armed: self.mode != FlightMode::Standby,
            mode: self.mode,
            failsafe: self.failsafe,
            land,
            mission: progress,
            mission_completed: completed && self.navigator.started(),
            mission_id: self.mission_id,
            home: self.home,
            command: self.outcome,
            armable,
            geofence: self.breach,
            fence_id: self.fence_id,
        }
    }
}

impl Stage for CommanderStage {
    type Inputs = CommanderInputs;
    type Outputs = CommanderOutputs;

    /// One commander step: the land detector, the operator's command, the conditions, the
    /// mode transition (SAFETY-CRITICAL: arming and disarming happen here, by
    /// [`TRANSITIONS`]), the command's answer, then the setpoint and the status.
    fn step(&mut self, inputs: &CommanderInputs) -> CommanderOutputs {
        let lp = inputs.local_position.value;
        let t = inputs.local_position.timestamp_ns;
        if self.land_point_pending {
            self.land_point_pending = false;
            self.land_point = lp.position;
            self.hold_point = lp.position;
            self.hold_yaw = lp.heading;
        }
        let land = self.detect_land(&lp, t, inputs.attitude_setpoint);
        let request = self.take_command(inputs.command);
        let facts = StepFacts {
            estimate_valid: lp.xy_valid && lp.z_valid && lp.v_xy_valid && lp.v_z_valid,
            global_valid: inputs.global_position.is_some_and(|g| g.value.valid),
            land,
        };
        let mut conditions = self.conditions(&lp, t, &facts, inputs.supervision_lost);
        conditions.arming_check = inputs.arming_check;
        self.offboard_conditions(inputs, &facts, &mut conditions);
        self.fence_conditions(inputs, &facts, &mut conditions);
        let refusal = self.admit(request, &mut conditions, facts.global_valid);
        let armable = self.mode == FlightMode::Standby
            && arm_refusal(&conditions, facts.global_valid, false).is_none();
        self.transition(inputs, &conditions, &facts, request);
        self.answer(request, refusal, &lp);
        self.retire_served(t, &lp);
        let setpoint = self.setpoint(inputs, &facts);
        CommanderOutputs {
            status: self.status(land, armable),
            setpoint,
        }
    }
}

#[cfg(test)]
#[path = "commander/test_support.rs"]
mod test_support;

#[cfg(test)]
mod tests;

#[cfg(test)]
#[path = "commander/offboard_tests.rs"]
mod offboard_tests;

#[cfg(test)]
#[path = "commander/geofence_tests.rs"]
mod geofence_tests;
