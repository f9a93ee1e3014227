//! The commander stage (PX4 `commander` + `navigator` + `land_detector`): arming and flight
//! mode as a transition table with a pure [`next_mode`], the land detector, and the mission
//! navigator that produces the position setpoint triplet.
//!
//! SAFETY-CRITICAL: this stage decides `armed`; the actuator stage enforces it.

use super::types::{FlightMode, OperatorCommand, Sample, VehicleStatus};
use crate::control::control_math::AttitudeSetpoint;
use crate::estimation::{GlobalPosition, LocalPosition};
use crate::math::Vec3;
use crate::mission::{
    LandDetector, LandDetectorInput, LandDetectorParams, Mission, Navigator, NavigatorInput,
    NavigatorParams, PositionSetpoint, PositionSetpointTriplet, SetpointKind,
};
use serde::{Deserialize, Serialize};

/// Commander configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommanderParams {
    /// Navigator tuning.
    pub navigator: NavigatorParams,
    /// Land detector tuning.
    pub land_detector: LandDetectorParams,
    /// Disarm after this long landed [s] (COM_DISARM_LAND); negative disables.
    pub disarm_land_delay: f32,
    /// Disarm when armed but not taken off for this long [s] (COM_DISARM_PRFLT); negative disables.
    pub disarm_preflight_delay: f32,
    /// Arming is refused until the position estimate has been valid this long [s], so that
    /// home (set at arming) is an averaged estimate rather than the first GPS fix (PX4's
    /// EKF2 GPS checks play this role).
    pub preflight_settle_time: f32,
}

impl Default for CommanderParams {
    fn default() -> Self {
        Self {
            navigator: NavigatorParams::default(),
            land_detector: LandDetectorParams::default(),
            disarm_land_delay: 2.0,
            disarm_preflight_delay: 10.0,
            preflight_settle_time: 5.0,
        }
    }
}

/// The conditions the mode transitions depend on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ModeConditions {
    /// The operator asks to arm.
    pub arm_request: bool,
    /// The operator asks to disarm.
    pub disarm_request: bool,
    /// The operator asks to start the mission.
    pub mission_start_request: bool,
    /// The operator asks to land.
    pub land_request: bool,
    /// Local position and velocity estimates are valid.
    pub estimate_valid: bool,
    /// Preflight checks pass: the estimate has been valid for the settle time.
    pub preflight_ok: bool,
    /// Every mission item is done.
    pub mission_finished: bool,
    /// The mission's last item is a landing.
    pub mission_ends_with_land: bool,
    /// The land detector reports landed.
    pub landed: bool,
    /// Landed for at least COM_DISARM_LAND.
    pub landed_for_disarm_delay: bool,
    /// Armed on the ground without taking off for at least COM_DISARM_PRFLT.
    pub preflight_timeout: bool,
    /// The stack is no longer whole: the supervisor died, or gave up on a role. The flight
    /// must end (faults.md §2).
    pub supervision_lost: bool,
}

/// The flight-mode transition table. Rows are checked top to bottom; the first that matches
/// gives the next mode (the table is data; [`next_mode`] only walks it).
/// One row of the table: from-mode, guard, to-mode.
type Transition = (FlightMode, fn(&ModeConditions) -> bool, FlightMode);

const TRANSITIONS: &[Transition] = &[
    // SAFETY-CRITICAL: disarm on request only when landed.
    (FlightMode::Ready, |c| c.disarm_request, FlightMode::Standby),
    (
        FlightMode::Mission,
        |c| c.disarm_request && c.landed,
        FlightMode::Standby,
    ),
    (
        FlightMode::Hold,
        |c| c.disarm_request && c.landed,
        FlightMode::Standby,
    ),
    (
        FlightMode::Land,
        |c| c.disarm_request && c.landed,
        FlightMode::Standby,
    ),
    (
        FlightMode::Standby,
        |c| c.arm_request && c.preflight_ok && !c.supervision_lost,
        FlightMode::Ready,
    ),
    // Failsafe: the stack is no longer whole → disarm on the ground, land in flight.
    (
        FlightMode::Ready,
        |c| c.supervision_lost,
        FlightMode::Standby,
    ),
    (
        FlightMode::Mission,
        |c| c.supervision_lost,
        FlightMode::Land,
    ),
    (FlightMode::Hold, |c| c.supervision_lost, FlightMode::Land),
    (
        FlightMode::Ready,
        |c| c.preflight_timeout,
        FlightMode::Standby,
    ),
    (
        FlightMode::Ready,
        |c| c.mission_start_request && c.estimate_valid,
        FlightMode::Mission,
    ),
    // Failsafe: no position estimate in flight → land in place.
    (FlightMode::Mission, |c| !c.estimate_valid, FlightMode::Land),
    (FlightMode::Hold, |c| !c.estimate_valid, FlightMode::Land),
    (FlightMode::Mission, |c| c.land_request, FlightMode::Land),
    (FlightMode::Hold, |c| c.land_request, FlightMode::Land),
    (
        FlightMode::Mission,
        |c| c.mission_finished && c.mission_ends_with_land && c.landed_for_disarm_delay,
        FlightMode::Standby,
    ),
    (
        FlightMode::Mission,
        |c| c.mission_finished && !c.mission_ends_with_land,
        FlightMode::Hold,
    ),
    (
        FlightMode::Land,
        |c| c.landed_for_disarm_delay,
        FlightMode::Standby,
    ),
];

/// The mode after `mode` under `conditions` (pure; one row of [`TRANSITIONS`] at most).
pub fn next_mode(mode: FlightMode, conditions: &ModeConditions) -> FlightMode {
    TRANSITIONS
        .iter()
        .find(|(from, guard, _)| *from == mode && guard(conditions))
        .map_or(mode, |(_, _, to)| *to)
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
    estimate_valid_since_ns: Option<u64>,
    landed_since_ns: Option<u64>,
    ready_since_ns: Option<u64>,
    land_point: Vec3,
    hold_yaw: f32,
    /// A cold restart in land mode: take the land point from the next estimate.
    land_point_pending: bool,
}

impl CommanderStage {
    /// A disarmed commander with `mission` loaded.
    pub fn new(params: CommanderParams, mission: Mission) -> Self {
        Self {
            params,
            navigator: Navigator::new(params.navigator, mission),
            land_detector: LandDetector::new(params.land_detector),
            mode: FlightMode::Standby,
            failsafe: false,
            last_command_sequence: None,
            pending: OperatorCommand::default(),
            estimate_valid_since_ns: None,
            landed_since_ns: None,
            ready_since_ns: None,
            land_point: Vec3::zeros(),
            hold_yaw: f32::NAN,
            land_point_pending: false,
        }
    }

    /// A cold restart: only the safety registers survived (armed follows the mode; the
    /// mission item and the count of items done). The navigator resumes at that item, the
    /// land detector and timers start afresh; a landing lands where the vehicle is.
    pub fn resume_cold(&mut self, mode: FlightMode, failsafe: bool, current: u16, reached: u16) {
        self.mode = mode;
        self.failsafe = failsafe;
        if matches!(mode, FlightMode::Mission | FlightMode::Hold) {
            self.navigator.resume_at(current, reached);
        }
        self.land_point_pending = mode == FlightMode::Land;
        // The launcher's arm-and-start was served before the restart.
        self.pending = OperatorCommand::default();
    }

    /// Current mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// One commander step.
    pub fn step(&mut self, inputs: &CommanderInputs) -> CommanderOutputs {
        let lp = inputs.local_position.value;
        let t = inputs.local_position.timestamp_ns;
        if self.land_point_pending {
            self.land_point_pending = false;
            self.land_point = lp.position;
            self.hold_yaw = lp.heading;
        }
        let armed = self.mode != FlightMode::Standby;
        let thrust = inputs
            .attitude_setpoint
            .map_or(0.0, |s| -s.value.thrust_body.z);
        let land = self.land_detector.update(&LandDetectorInput {
            time_ns: t,
            armed,
            vz: lp.velocity.z,
            vxy: lp.velocity.xy().norm(),
            thrust,
        });
        if land.landed {
            self.landed_since_ns.get_or_insert(t);
        } else {
            self.landed_since_ns = None;
        }
        let held = |since: Option<u64>, delay: f32| {
            delay >= 0.0
                && since.is_some_and(|s| t.saturating_sub(s) as f64 * 1e-9 >= f64::from(delay))
        };
        if let Some(c) = inputs.command.filter(|c| {
            self.last_command_sequence
                .is_none_or(|last| c.sequence > last)
        }) {
            self.last_command_sequence = Some(c.sequence);
            self.pending = c;
        }
        let c = self.pending;
        let estimate_valid = lp.xy_valid && lp.z_valid && lp.v_xy_valid && lp.v_z_valid;
        self.estimate_valid_since_ns = if estimate_valid {
            Some(self.estimate_valid_since_ns.unwrap_or(t))
        } else {
            None
        };
        let progress = self.navigator.progress();
        let conditions = ModeConditions {
            arm_request: c.arm,
            disarm_request: c.disarm,
            mission_start_request: c.start_mission,
            land_request: c.land,
            estimate_valid,
            preflight_ok: held(
                self.estimate_valid_since_ns,
                self.params.preflight_settle_time.max(0.0),
            ),
            mission_finished: progress.finished,
            mission_ends_with_land: self.mission_ends_with_land(),
            landed: land.landed,
            landed_for_disarm_delay: held(self.landed_since_ns, self.params.disarm_land_delay),
            preflight_timeout: held(self.ready_since_ns, self.params.disarm_preflight_delay),
            supervision_lost: inputs.supervision_lost,
        };
        let mut next = next_mode(self.mode, &conditions);
        // Arm and start in one command: both transitions in the same step.
        if next == FlightMode::Ready && self.mode == FlightMode::Standby {
            next = next_mode(next, &conditions);
        }
        if next != self.mode {
            self.enter(next, &lp, !estimate_valid || inputs.supervision_lost);
        }
        // A request is served once its transition happened; disarm and land are one-shot.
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
            FlightMode::Hold | FlightMode::Land => {
                self.pending.arm = false;
                self.pending.start_mission = false;
                self.pending.land = false;
            }
        }
        self.ready_since_ns = match self.mode {
            FlightMode::Ready => Some(self.ready_since_ns.unwrap_or(t)),
            _ => None,
        };

        let setpoint = match self.mode {
            FlightMode::Standby | FlightMode::Ready => PositionSetpointTriplet::default(),
            FlightMode::Mission | FlightMode::Hold => match inputs.global_position {
                Some(g) if estimate_valid => self.navigator.update(&NavigatorInput {
                    time_ns: t,
                    position: lp.position,
                    lat: g.value.lat,
                    lon: g.value.lon,
                    alt: g.value.alt,
                    heading: lp.heading,
                    ref_lat: lp.ref_lat,
                    ref_lon: lp.ref_lon,
                    landed: land.landed,
                }),
                _ => self.land_triplet(),
            },
            FlightMode::Land => self.land_triplet(),
        };
        let progress = self.navigator.progress();
        let completed = progress.finished
            && (!self.mission_ends_with_land() || self.mode == FlightMode::Standby);
        CommanderOutputs {
            status: VehicleStatus {
                armed: self.mode != FlightMode::Standby,
                mode: self.mode,
                failsafe: self.failsafe,
                land,
                mission: progress,
                mission_completed: completed && self.navigator.started(),
            },
            setpoint,
        }
    }

    fn mission_ends_with_land(&self) -> bool {
        self.navigator
            .mission()
            .items()
            .last()
            .is_some_and(|i| i.kind == crate::mission::ItemKind::Land)
    }

    fn enter(&mut self, mode: FlightMode, lp: &LocalPosition, failsafe: bool) {
        if mode == FlightMode::Land {
            self.failsafe = failsafe;
            self.land_point = lp.position;
            self.hold_yaw = lp.heading;
        }
        self.mode = mode;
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

#[cfg(test)]
mod tests;
