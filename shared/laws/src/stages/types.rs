//! Values exchanged between stages (one per topic of [`crate::schedule::Topic`]) that are not
//! already defined by a law, and the [`Sample`] envelope that carries a value with the step
//! and sensor time it belongs to.

use crate::math::{Quatd, Vec3, Vec3d};
use crate::mission::{LandDetected, MissionProgress};
use crate::model::MAX_ROTORS;
use serde::{Deserialize, Serialize};

/// A value with the physics step and the originating sensor time it was computed from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample<T> {
    /// Physics step of the originating IMU sample.
    pub step: u64,
    /// Time of the originating sensor sample [ns] (PX4 `timestamp_sample`).
    pub timestamp_ns: u64,
    /// The value.
    pub value: T,
}

impl<T> Sample<T> {
    /// Wraps `value` computed for `step` at sensor time `timestamp_ns`.
    pub const fn new(step: u64, timestamp_ns: u64, value: T) -> Self {
        Self {
            step,
            timestamp_ns,
            value,
        }
    }
}

crate::named_enum! {
    /// The commander's flight mode (a small, table-driven state machine).
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum FlightMode: "flight mode" as u8 {
        /// Disarmed.
        #[default]
        Standby = 0 => "standby",
        /// Armed on the ground, waiting for the mission start.
        Ready = 1 => "ready",
        /// Flying the mission.
        Mission = 2 => "mission",
        /// Mission finished (without a landing): holding the last position.
        Hold = 3 => "hold",
        /// Landing where the vehicle is (commanded or failsafe).
        Land = 4 => "land",
        /// Climbing over home to the takeoff altitude (MAV_CMD_NAV_TAKEOFF), then holding.
        Takeoff = 5 => "takeoff",
        /// Returning to launch: climb to RTL_RETURN_ALT, fly home, descend and land
        /// (MAV_CMD_NAV_RETURN_TO_LAUNCH).
        Return = 6 => "return",
        /// Flying a companion program's setpoint stream (PX4 OFFBOARD): entered only while
        /// the stream is alive, left on its loss for Hold and then COM_OBL_RC_ACT.
        Offboard = 7 => "offboard",
    }
}

/// Arming, mode, land detection and mission progress (PX4 `vehicle_status`,
/// `vehicle_land_detected`, `mission_result`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VehicleStatus {
    /// Motors may spin. SAFETY-CRITICAL: the actuator outputs disarmed values when false.
    pub armed: bool,
    /// Flight mode.
    pub mode: FlightMode,
    /// A failsafe forced the current mode.
    pub failsafe: bool,
    /// Land detector state.
    pub land: LandDetected,
    /// Mission progress.
    pub mission: MissionProgress,
    /// Mission done: every item reached, and landed and disarmed if it ended with a landing.
    pub mission_completed: bool,
    /// Identity of the mission being flown (0: the one loaded at start-up; a ground-station
    /// upload carries its own).
    pub mission_id: u32,
    /// Home: where the vehicle armed.
    pub home: HomePosition,
    /// The outcome of the last operator command.
    pub command: CommandOutcome,
    /// A ground station's arm request would be accepted now (PX4's pre-arm checks pass).
    pub armable: bool,
    /// The geofence bounds the vehicle breaks (predicted with GF_PREDICT), in flight.
    pub geofence: crate::mission::geofence::Breach,
    /// Identity of the geofence and rally points loaded (0: the plan file's, or none).
    pub fence_id: u32,
}

/// Home (PX4 `home_position`): follows the position estimate while the vehicle is disarmed
/// and the estimate is valid, and stays where the vehicle armed.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HomePosition {
    /// Home has been set.
    pub valid: bool,
    /// Local NED [m].
    pub position: Vec3,
    /// Latitude [deg].
    pub lat: f64,
    /// Longitude [deg].
    pub lon: f64,
    /// Altitude above mean sea level [m].
    pub alt: f32,
}

crate::named_enum! {
    /// What the commander made of an operator command.
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum CommandResult: "command result" as u8 {
        /// Not decided yet (a launcher arm waits for the preflight checks).
        #[default]
        Pending = 0 => "pending",
        /// Done.
        Accepted = 1 => "accepted",
        /// The estimate has not been valid for the settle time yet (try again shortly).
        NotSettled = 2 => "not-settled",
        /// No valid position estimate.
        NoPosition = 3 => "no-position",
        /// No valid global position (GPS fix).
        NoGlobalPosition = 4 => "no-global-position",
        /// The stack is not whole (supervision lost): arming is refused.
        SupervisionLost = 5 => "supervision-lost",
        /// Refused in flight (disarm without force).
        NotLanded = 6 => "not-landed",
        /// Needs an armed vehicle.
        NotArmed = 7 => "not-armed",
        /// Needs a flying vehicle.
        OnGround = 8 => "on-ground",
        /// No such mission item.
        NoSuchItem = 9 => "no-such-item",
        /// Not possible in the current mode.
        WrongMode = 10 => "wrong-mode",
        /// An arming check failed: the output link is not up, or the board has not answered.
        OutputsNotConnected = 11 => "outputs-not-connected",
        /// An arming check failed: the output board refused to be driven (its parameters).
        OutputsRefused = 12 => "outputs-refused",
        /// An arming check failed: the sensor board's clock is not synchronised yet.
        SensorsNotSynced = 13 => "sensors-not-synced",
        /// An arming check failed: a sensor stream is missing or went quiet.
        SensorMissing = 14 => "sensor-missing",
        /// An arming check failed: a sensor streams below the rate the stack needs.
        SensorRateLow = 15 => "sensor-rate-low",
        /// An arming check failed: the GPS is short of what flying needs (EKF2_REQ_*).
        GpsNotGood = 16 => "gps-not-good",
        /// An arming check failed: the vehicle is moving (gyro or accelerometer not at rest).
        NotStill = 17 => "not-still",
        /// An arming check failed: a sensor reads what it cannot on a vehicle at rest
        /// (accelerometer magnitude, magnetic field strength).
        SensorImplausible = 18 => "sensor-implausible",
        /// Offboard needs a setpoint stream (≥ 2 Hz) flowing before the switch.
        NoOffboardSignal = 19 => "no-offboard-signal",
        /// The vehicle, or the point it was sent to, is outside the geofence (GF_*), or a
        /// breach is being handled.
        OutsideFence = 20 => "outside-fence",
        /// The mission leaves the geofence.
        MissionOutsideFence = 21 => "mission-outside-fence",
    }
}

impl CommandResult {
    /// Why a command was refused, for the operator.
    pub const fn reason(self) -> &'static str {
        match self {
            Self::Pending => "pending",
            Self::Accepted => "accepted",
            Self::NotSettled => "the position estimate has not settled yet",
            Self::NoPosition => "no valid position estimate",
            Self::NoGlobalPosition => "no GPS fix",
            Self::SupervisionLost => "the stack is not whole (a process was given up)",
            Self::NotLanded => "the vehicle is not landed",
            Self::NotArmed => "the vehicle is not armed",
            Self::OnGround => "the vehicle is on the ground",
            Self::NoSuchItem => "no such mission item",
            Self::WrongMode => "not possible in the current mode",
            Self::OutputsNotConnected => ArmingCheck::OutputsNotConnected.reason(),
            Self::OutputsRefused => ArmingCheck::OutputsRefused.reason(),
            Self::SensorsNotSynced => ArmingCheck::SensorsNotSynced.reason(),
            Self::SensorMissing => ArmingCheck::SensorMissing.reason(),
            Self::SensorRateLow => ArmingCheck::SensorRateLow.reason(),
            Self::GpsNotGood => ArmingCheck::GpsNotGood.reason(),
            Self::NotStill => ArmingCheck::NotStill.reason(),
            Self::SensorImplausible => ArmingCheck::SensorImplausible.reason(),
            Self::NoOffboardSignal => {
                "no offboard setpoint stream: send setpoints at 2 Hz or more before switching"
            }
            Self::OutsideFence => "outside the geofence, or a breach is being handled",
            Self::MissionOutsideFence => "the mission leaves the geofence",
        }
    }
}

crate::named_enum! {
    /// An arming check a process other than the commander judges (PX4
    /// `HealthAndArmingChecks`: each check reports, the commander refuses to arm on any
    /// failure). A process reports its most important failing check, or `Pass`; the
    /// supervisor carries it to the commander.
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum ArmingCheck: "arming check" as u8 {
        /// Every check of the process passes.
        #[default]
        Pass = 0 => "pass",
        /// The MAVLink output link is not up, or the board behind it has not answered the
        /// checks yet: nothing would reach the motors.
        OutputsNotConnected = 1 => "outputs-not-connected",
        /// The output board refused to be driven (its parameters make overrides unsafe, or it
        /// ignores our system id): nothing we send would be obeyed.
        OutputsRefused = 2 => "outputs-refused",
        /// The sensor board's clock is not mapped onto ours yet (TIMESYNC): its samples'
        /// times would be wrong.
        SensorsNotSynced = 3 => "sensors-not-synced",
        /// A sensor stream (IMU, barometer, magnetometer, GPS) never arrived or went quiet.
        SensorMissing = 4 => "sensor-missing",
        /// A sensor stream arrives below the rate the stack needs.
        SensorRateLow = 5 => "sensor-rate-low",
        /// The GPS is short of PX4's requirements (fix, satellites, EKF2_REQ_EPH/EPV/SACC).
        GpsNotGood = 6 => "gps-not-good",
        /// The vehicle is not still (PX4 refuses to arm, and re-estimates the gyro offsets,
        /// only at rest).
        NotStill = 7 => "not-still",
        /// A sensor reads what it cannot at rest: accelerometer magnitude outside 4–15 m/s²
        /// (PX4's preflight accelerometer check), magnetic field strength outside the
        /// earth's.
        SensorImplausible = 8 => "sensor-implausible",
    }
}

impl ArmingCheck {
    /// Why arming is refused, for the operator.
    pub const fn reason(self) -> &'static str {
        match self {
            Self::Pass => "every arming check passes",
            Self::OutputsNotConnected => "the output board is not connected (or has not answered)",
            Self::OutputsRefused => "the output board refused to be driven",
            Self::SensorsNotSynced => "the sensor board's clock is not synchronised",
            Self::SensorMissing => "a sensor stream is missing",
            Self::SensorRateLow => "a sensor streams too slowly",
            Self::GpsNotGood => "the GPS is not good enough to fly on",
            Self::NotStill => "the vehicle is moving: hold it still to arm",
            Self::SensorImplausible => "a sensor reads implausibly (accelerometer or magnetometer)",
        }
    }

    /// The command result an arm request gets while this check fails.
    pub const fn refusal(self) -> Option<CommandResult> {
        match self {
            Self::Pass => None,
            Self::OutputsNotConnected => Some(CommandResult::OutputsNotConnected),
            Self::OutputsRefused => Some(CommandResult::OutputsRefused),
            Self::SensorsNotSynced => Some(CommandResult::SensorsNotSynced),
            Self::SensorMissing => Some(CommandResult::SensorMissing),
            Self::SensorRateLow => Some(CommandResult::SensorRateLow),
            Self::GpsNotGood => Some(CommandResult::GpsNotGood),
            Self::NotStill => Some(CommandResult::NotStill),
            Self::SensorImplausible => Some(CommandResult::SensorImplausible),
        }
    }

    /// `true` when waiting will not make the check pass (the configuration or the hardware
    /// has to change): a launcher that waits to arm gives up at once.
    pub const fn is_final(self) -> bool {
        matches!(self, Self::OutputsRefused)
    }
}

/// The outcome of operator command `sequence`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CommandOutcome {
    /// The command's sequence number (0: none yet).
    pub sequence: u32,
    /// What became of it.
    pub result: CommandResult,
}

/// Torque and thrust setpoints (PX4 `vehicle_torque_setpoint` + `vehicle_thrust_setpoint`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TorqueThrustSetpoint {
    /// Normalised body torque, FRD.
    pub torque: Vec3,
    /// Normalised body thrust, FRD ((0, 0, −T) for a multicopter).
    pub thrust: Vec3,
}

/// Normalised motor commands ∈ [0, 1] (PX4 `actuator_motors`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorCommands {
    /// Per motor; slots ≥ `count` are 0.
    pub control: [f32; MAX_ROTORS],
    /// Number of motors.
    pub count: u8,
}

impl Default for MotorCommands {
    fn default() -> Self {
        Self {
            control: [0.0; MAX_ROTORS],
            count: 0,
        }
    }
}

/// Values sent to the ESCs (PX4 `actuator_outputs`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorOutputs {
    /// ESCs armed.
    pub armed: bool,
    /// The outputs are the disarmed values because an input went stale (failsafe).
    pub failsafe: bool,
    /// Pulse width per channel [µs].
    pub pwm_us: [u16; MAX_ROTORS],
    /// Number of channels.
    pub count: u8,
}

impl Default for ActuatorOutputs {
    fn default() -> Self {
        Self {
            armed: false,
            failsafe: false,
            pwm_us: [0; MAX_ROTORS],
            count: 0,
        }
    }
}

/// A command from the operator (launcher or ground station).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatorCommand {
    /// Increments with every new command; one not above the last applied is ignored.
    pub sequence: u32,
    /// Arm the motors.
    pub arm: bool,
    /// Start the mission (after arming).
    pub start_mission: bool,
    /// Land where the vehicle is.
    pub land: bool,
    /// Disarm (honoured only when landed, unless forced).
    pub disarm: bool,
    /// Ground-station semantics: the command is served in the step it arrives or refused
    /// with a reason ([`CommandOutcome`]); never left waiting (the launcher's arm waits for
    /// the preflight checks instead).
    pub immediate: bool,
    /// Arm without the preflight checks, or disarm in flight (MAV_CMD_COMPONENT_ARM_DISARM
    /// param2 = 21196).
    pub force: bool,
    /// Take off over the current position and hold.
    pub takeoff: bool,
    /// Takeoff altitude above home [m]; NaN = MIS_TAKEOFF_ALT.
    pub takeoff_altitude: f32,
    /// Return to launch.
    pub return_to_launch: bool,
    /// Hold the current position (PX4 AUTO.LOITER).
    pub hold: bool,
    /// Make this mission item the current one (MAV_CMD_DO_SET_MISSION_CURRENT); −1: no change.
    pub set_current: i32,
    /// Change the cruise speed (MAV_CMD_DO_CHANGE_SPEED) [m/s]: > 0 the new speed, 0 back to
    /// MPC_XY_CRUISE; NaN: no change.
    pub cruise_speed: f32,
    /// Go to a point and hold there (MAV_CMD_DO_REPOSITION, QGC's "Go to location", MAVSDK's
    /// `goto_location`): with `hold` it enters Hold; without, it moves the point of a Hold.
    pub reposition: bool,
    /// The reposition's latitude [deg]; NaN: where the vehicle is.
    pub reposition_lat: f64,
    /// The reposition's longitude [deg]; NaN: where the vehicle is.
    pub reposition_lon: f64,
    /// The reposition's altitude above mean sea level [m]; NaN: the current altitude.
    pub reposition_alt: f32,
    /// The reposition's heading [rad]; NaN: the current heading.
    pub reposition_yaw: f32,
    /// Fly the offboard setpoint stream (PX4 OFFBOARD mode); refused while it is not alive.
    pub offboard: bool,
}

impl Default for OperatorCommand {
    fn default() -> Self {
        Self::NONE
    }
}

impl OperatorCommand {
    /// A command that asks for nothing.
    pub const NONE: OperatorCommand = OperatorCommand {
        sequence: 0,
        arm: false,
        start_mission: false,
        land: false,
        disarm: false,
        immediate: false,
        force: false,
        takeoff: false,
        takeoff_altitude: f32::NAN,
        return_to_launch: false,
        hold: false,
        set_current: -1,
        cruise_speed: f32::NAN,
        reposition: false,
        reposition_lat: f64::NAN,
        reposition_lon: f64::NAN,
        reposition_alt: f32::NAN,
        reposition_yaw: f32::NAN,
        offboard: false,
    };
}

/// Simulator ground truth of one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// Position, NED from home [m].
    pub position: Vec3d,
    /// Velocity, NED [m/s].
    pub velocity: Vec3d,
    /// Attitude, body FRD → NED.
    pub attitude: Quatd,
    /// Body rates, FRD [rad/s].
    pub angular_velocity: Vec3d,
    /// Acceleration, NED [m/s²].
    pub acceleration: Vec3d,
    /// Resting on the ground.
    pub on_ground: bool,
    /// Normalised motor command applied over the step that ends here, per motor.
    pub motor_command: [f32; MAX_ROTORS],
    /// Number of motors.
    pub motor_count: u8,
}

/// Gains a ground station may change in flight (PX4 applies a parameter change to the
/// running module through `parameter_update`): the position loop's P/PID gains and the
/// attitude and rate laws' tuning. `revision` increments with every change; each stage
/// reports the revision it applied.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tuning {
    /// Increments with every change (0: the configuration's own gains).
    pub revision: u32,
    /// Position P gain per axis (MPC_XY_P ×2, MPC_Z_P).
    pub position_p: Vec3,
    /// Velocity P gain per axis (MPC_XY_VEL_P_ACC ×2, MPC_Z_VEL_P_ACC).
    pub velocity_p: Vec3,
    /// Velocity I gain per axis (MPC_XY_VEL_I_ACC ×2, MPC_Z_VEL_I_ACC).
    pub velocity_i: Vec3,
    /// Velocity D gain per axis (MPC_XY_VEL_D_ACC ×2, MPC_Z_VEL_D_ACC).
    pub velocity_d: Vec3,
    /// Attitude law tuning (MC_ROLL_P, MC_PITCH_P, MC_YAW_P, MC_YAW_WEIGHT, rate limits).
    pub attitude: crate::control::attitude_control::AttitudeControlParams,
    /// Rate law tuning (MC_*RATE_P/I/D/FF/K, integrator limits).
    pub rate: crate::control::rate_control::RateControlParams,
    /// Horizontal speed limit (MPC_XY_VEL_MAX; MAVSDK's `set_maximum_speed`) [m/s].
    pub vel_xy_max: f32,
    /// Default mission cruise speed (MPC_XY_CRUISE) [m/s].
    pub cruise_speed: f32,
}
