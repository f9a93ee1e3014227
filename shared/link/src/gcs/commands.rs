//! The MAVLink command protocol, vehicle side (mavlink-reference.md §4.3): what a
//! COMMAND_LONG or COMMAND_INT asks for, the flight-mode encoding, and the de-duplication of
//! retries. Pure: no I/O, no clock (times are arguments).
//!
//! Mode encoding: PX4's `custom_mode` (main mode in bits 16–23, sub mode in bits 24–31,
//! `px4_custom_mode.h`), under MAV_AUTOPILOT_GENERIC. MAVSDK's action and mission plugins
//! send PX4's encoding in DO_SET_MODE whatever the autopilot type (AUTO.MISSION to start a
//! mission), and QGroundControl's generic plugin shows the custom mode number; claiming
//! MAV_AUTOPILOT_PX4 would make QGC expect PX4's parameter set and component metadata.

use mavlink::dialects::common::{MavCmd, MavFrame};
use num_traits::ToPrimitive;
use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
use rtflight_laws::model::sensors::MAX_IMUS;
use rtflight_laws::stages::{FlightMode, OperatorCommand};

/// PX4 main mode AUTO.
pub const PX4_MAIN_MODE_AUTO: u8 = 4;
/// PX4 AUTO sub modes.
pub const PX4_AUTO_READY: u8 = 1;
/// AUTO.TAKEOFF.
pub const PX4_AUTO_TAKEOFF: u8 = 2;
/// AUTO.LOITER.
pub const PX4_AUTO_LOITER: u8 = 3;
/// AUTO.MISSION.
pub const PX4_AUTO_MISSION: u8 = 4;
/// AUTO.RTL.
pub const PX4_AUTO_RTL: u8 = 5;
/// AUTO.LAND.
pub const PX4_AUTO_LAND: u8 = 6;

/// PX4 main mode OFFBOARD (no sub mode).
pub const PX4_MAIN_MODE_OFFBOARD: u8 = 6;

/// MAV_CMD_COMPONENT_ARM_DISARM param2 that forces arming or disarming.
pub const FORCE_MAGIC: f32 = 21196.0;

/// The PX4 custom mode of a flight mode.
pub fn custom_mode(mode: FlightMode) -> u32 {
    if mode == FlightMode::Offboard {
        return u32::from(PX4_MAIN_MODE_OFFBOARD) << 16;
    }
    let sub = match mode {
        FlightMode::Standby | FlightMode::Ready => PX4_AUTO_READY,
        FlightMode::Mission => PX4_AUTO_MISSION,
        FlightMode::Hold => PX4_AUTO_LOITER,
        FlightMode::Land => PX4_AUTO_LAND,
        FlightMode::Takeoff => PX4_AUTO_TAKEOFF,
        FlightMode::Return => PX4_AUTO_RTL,
        FlightMode::Offboard => 0,
    };
    (u32::from(PX4_MAIN_MODE_AUTO) << 16) | (u32::from(sub) << 24)
}

/// What a command asks of the endpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// An operator command for the commander (its outcome gives the ACK).
    Operator(OperatorCommand),
    /// Send message `id` once (REQUEST_MESSAGE and the older request commands).
    SendMessage(u32),
    /// SET_MESSAGE_INTERVAL: message id, interval [µs] (−1 off, 0 default).
    SetInterval(u32, i32),
    /// A mode this vehicle does not have.
    UnknownMode,
    /// A parameter (1–7) with a value the command cannot take: MAV_RESULT_DENIED, named.
    InvalidParam(u8),
    /// MAV_CMD_INJECT_FAILURE of a sensor this vehicle has (param1 FAILURE_UNIT 0–4) with a
    /// failure type (param2 FAILURE_TYPE 0–7), on an instance (param3, from 1; 0 every one).
    InjectFailure(FaultySensor, Failure, u8),
    /// A command this vehicle does not implement: MAV_RESULT_UNSUPPORTED.
    Unsupported,
}

/// A command's parameters, from COMMAND_LONG or COMMAND_INT.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandParams {
    /// The command.
    pub command: MavCmd,
    /// param1–param4.
    pub p: [f32; 4],
    /// param5/x (lat [deg]: COMMAND_INT's degE7 converted by the endpoint).
    pub x: f64,
    /// param6/y.
    pub y: f64,
    /// param7/z.
    pub z: f32,
    /// Frame of COMMAND_INT (`None` for COMMAND_LONG).
    pub frame: Option<MavFrame>,
}

/// Decodes a command. `home_alt` (AMSL) turns a takeoff's AMSL altitude into one above home.
pub fn decode(c: &CommandParams, home_alt: Option<f32>) -> Request {
    let op = |f: &dyn Fn(&mut OperatorCommand)| {
        let mut o = OperatorCommand {
            immediate: true,
            ..OperatorCommand::NONE
        };
        f(&mut o);
        Request::Operator(o)
    };
    match c.command {
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
            let force = (c.p[1] - FORCE_MAGIC).abs() < 0.5;
            if c.p[0] >= 0.5 {
                op(&|o| {
                    o.arm = true;
                    o.force = force;
                })
            } else {
                op(&|o| {
                    o.disarm = true;
                    o.force = force;
                })
            }
        }
        MavCmd::MAV_CMD_NAV_TAKEOFF => {
            // PX4: param7 is AMSL; a relative frame of COMMAND_INT names it above home.
            let relative = matches!(
                c.frame,
                Some(
                    MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
                        | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                )
            );
            let altitude = if !c.z.is_finite() {
                f32::NAN
            } else if relative {
                c.z
            } else {
                home_alt.map_or(f32::NAN, |h| c.z - h)
            };
            op(&|o| {
                o.takeoff = true;
                o.takeoff_altitude = altitude;
            })
        }
        MavCmd::MAV_CMD_NAV_LAND => op(&|o| o.land = true),
        MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => op(&|o| o.return_to_launch = true),
        MavCmd::MAV_CMD_MISSION_START => {
            let first = c.p[0];
            op(&|o| {
                o.start_mission = true;
                if first.is_finite() && first >= 1.0 {
                    o.set_current = first as i32;
                }
            })
        }
        MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => {
            let seq = c.p[0];
            if !seq.is_finite() || seq < 0.0 {
                return Request::Unsupported;
            }
            op(&|o| o.set_current = seq as i32)
        }
        MavCmd::MAV_CMD_DO_SET_MODE => {
            let custom = (c.p[0] as u32) & 1 != 0;
            let (main, sub) = (c.p[1] as u32, c.p[2] as u32);
            if custom && main == u32::from(PX4_MAIN_MODE_OFFBOARD) {
                return op(&|o| o.offboard = true);
            }
            if !custom || main != u32::from(PX4_MAIN_MODE_AUTO) {
                return Request::UnknownMode;
            }
            match sub as u8 {
                PX4_AUTO_MISSION => op(&|o| o.start_mission = true),
                PX4_AUTO_LOITER => op(&|o| o.hold = true),
                PX4_AUTO_RTL => op(&|o| o.return_to_launch = true),
                PX4_AUTO_LAND => op(&|o| o.land = true),
                PX4_AUTO_TAKEOFF => op(&|o| o.takeoff = true),
                _ => Request::UnknownMode,
            }
        }
        MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
            // PX4's navigator: param2 > 0 the new cruise speed whatever the speed type;
            // -1, -2 and 0 back to MPC_XY_CRUISE.
            let speed = c.p[1];
            if !(speed.is_finite() && speed >= -2.0) {
                return Request::InvalidParam(2);
            }
            op(&|o| o.cruise_speed = speed.max(0.0))
        }
        MavCmd::MAV_CMD_DO_REPOSITION | MavCmd::MAV_CMD_NAV_LOITER_UNLIM => {
            let Some(target) = reposition_target(c, home_alt) else {
                return Request::InvalidParam(7);
            };
            let loiter = c.command == MavCmd::MAV_CMD_NAV_LOITER_UNLIM;
            // DO_REPOSITION: param1 ground speed (≤ 0 or NaN: the default), param2 bit 0
            // MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, param4 yaw [rad]. NAV_LOITER_UNLIM:
            // param4 yaw [deg], always a change to Hold.
            let change_mode = loiter || (c.p[1].is_finite() && (c.p[1] as u32) & 1 != 0);
            let speed = if !loiter && c.p[0].is_finite() && c.p[0] > 0.0 {
                c.p[0]
            } else {
                f32::NAN
            };
            let yaw = if loiter { c.p[3].to_radians() } else { c.p[3] };
            op(&|o| {
                o.reposition = true;
                o.hold = change_mode;
                o.cruise_speed = speed;
                (o.reposition_lat, o.reposition_lon, o.reposition_alt) = target;
                o.reposition_yaw = yaw;
            })
        }
        MavCmd::MAV_CMD_DO_PAUSE_CONTINUE => {
            // param1 0: pause (hold where the vehicle is), 1: continue the mission.
            if c.p[0] == 0.0 {
                op(&|o| o.hold = true)
            } else if (c.p[0] - 1.0).abs() < f32::EPSILON {
                op(&|o| o.start_mission = true)
            } else {
                Request::InvalidParam(1)
            }
        }
        MavCmd::MAV_CMD_REQUEST_MESSAGE => {
            if c.p[0].is_finite() && c.p[0] >= 0.0 {
                Request::SendMessage(c.p[0] as u32)
            } else {
                Request::Unsupported
            }
        }
        MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => Request::SendMessage(148),
        MavCmd::MAV_CMD_REQUEST_PROTOCOL_VERSION => Request::SendMessage(300),
        MavCmd::MAV_CMD_GET_HOME_POSITION => Request::SendMessage(242),
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
            if c.p[0].is_finite() && c.p[0] >= 0.0 && c.p[1].is_finite() {
                Request::SetInterval(c.p[0] as u32, c.p[1] as i32)
            } else {
                Request::Unsupported
            }
        }
        MavCmd::MAV_CMD_INJECT_FAILURE => inject_failure(c),
        _ => Request::Unsupported,
    }
}

/// MAV_CMD_INJECT_FAILURE: a sensor unit (0–4) we have, a failure type (0–7) and an instance
/// (0 every one; an IMU has up to [`MAX_IMUS`], the other sensors one). Other units (optical
/// flow, airspeed, battery, motors, …) are not ours to fail: unsupported.
fn inject_failure(c: &CommandParams) -> Request {
    let byte =
        |v: f32| (v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= 255.0).then_some(v as u8);
    let Some(sensor) = byte(c.p[0]).and_then(|u| FaultySensor::try_from(u).ok()) else {
        return Request::Unsupported;
    };
    let Some(failure) = byte(c.p[1]).and_then(|t| Failure::try_from(t).ok()) else {
        return Request::InvalidParam(2);
    };
    let instances = match sensor {
        FaultySensor::Gyro | FaultySensor::Accel => MAX_IMUS as u8,
        FaultySensor::Mag | FaultySensor::Baro | FaultySensor::Gps => 1,
    };
    match byte(c.p[2]).filter(|i| *i <= instances) {
        Some(instance) => Request::InjectFailure(sensor, failure, instance),
        None => Request::InvalidParam(3),
    }
}

/// Where a reposition goes: latitude and longitude [deg] and altitude above mean sea level
/// [m], NaN for "where the vehicle is" (a NaN, or a coordinate out of range: COMMAND_INT's
/// INT32_MAX "unset" is 214.7° once in degrees). COMMAND_LONG's altitude is AMSL (PX4);
/// COMMAND_INT's is its frame's (relative frames above home, which `home_alt` converts).
/// `None` when a relative altitude has no home.
fn reposition_target(c: &CommandParams, home_alt: Option<f32>) -> Option<(f64, f64, f32)> {
    let (lat, lon) = (c.x, c.y);
    let (lat, lon) = if lat.is_finite()
        && lon.is_finite()
        && (-90.0..=90.0).contains(&lat)
        && (-180.0..=180.0).contains(&lon)
    {
        (lat, lon)
    } else {
        (f64::NAN, f64::NAN)
    };
    let relative = matches!(
        c.frame,
        Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
    );
    let alt = if !c.z.is_finite() {
        f32::NAN
    } else if relative {
        c.z + home_alt?
    } else {
        c.z
    };
    Some((lat, lon, alt))
}

/// `true` for commands that change what the vehicle does (arming, modes, mission control):
/// accepted only from the configured ground stations.
pub fn commands_the_vehicle(request: &Request) -> bool {
    matches!(request, Request::Operator(_) | Request::InjectFailure(..))
}

/// Identity of a command for de-duplication: who sent it, the command and its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandKey {
    sender: (u8, u8),
    command: u32,
    params: [u32; 7],
}

impl CommandKey {
    /// The key of `c` from `sender`.
    pub fn new(sender: (u8, u8), c: &CommandParams) -> Self {
        Self {
            sender,
            command: c.command.to_u32().unwrap_or(u32::MAX),
            params: [
                c.p[0].to_bits(),
                c.p[1].to_bits(),
                c.p[2].to_bits(),
                c.p[3].to_bits(),
                (c.x as f32).to_bits(),
                (c.y as f32).to_bits(),
                c.z.to_bits(),
            ],
        }
    }
}

/// Remembers recent commands so that a retry (confirmation > 0, same sender, command and
/// parameters) is answered with the first one's result instead of being executed again.
#[derive(Debug, Clone, Default)]
pub struct Dedup<R: Copy> {
    recent: Vec<(CommandKey, u64, Option<R>)>,
}

/// How long a command is remembered [ns] (GCSes retry within 1.5 s, five times).
pub const DEDUP_WINDOW_NS: u64 = 10_000_000_000;

/// What to do with an incoming command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Seen<R> {
    /// New: execute it.
    New,
    /// A retry of one still in progress: say nothing (its ACK will come).
    InProgress,
    /// A retry of one that was answered: send this result again.
    Answered(R),
}

impl<R: Copy> Dedup<R> {
    /// An empty memory.
    pub fn new() -> Self {
        Self { recent: Vec::new() }
    }

    /// Classifies command `key` with `confirmation` at `now_ns` (a new one is remembered).
    pub fn check(&mut self, key: CommandKey, confirmation: u8, now_ns: u64) -> Seen<R> {
        self.recent
            .retain(|(_, at, _)| now_ns.saturating_sub(*at) <= DEDUP_WINDOW_NS);
        if confirmation > 0
            && let Some((_, _, result)) = self.recent.iter().rev().find(|(k, _, _)| *k == key)
        {
            return match result {
                Some(r) => Seen::Answered(*r),
                None => Seen::InProgress,
            };
        }
        self.recent.push((key, now_ns, None));
        if self.recent.len() > 64 {
            self.recent.remove(0);
        }
        Seen::New
    }

    /// Records the result of the latest command `key`.
    pub fn answered(&mut self, key: CommandKey, result: R) {
        if let Some(entry) = self.recent.iter_mut().rev().find(|(k, _, _)| *k == key) {
            entry.2 = Some(result);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "the values compared are exact by construction (a zero, a copy, a decoded literal); a tolerance would hide a changed result"
    )]
    use super::*;

    fn long(command: MavCmd, p: [f32; 7]) -> CommandParams {
        CommandParams {
            command,
            p: [p[0], p[1], p[2], p[3]],
            x: f64::from(p[4]),
            y: f64::from(p[5]),
            z: p[6],
            frame: None,
        }
    }

    fn operator(r: Request) -> OperatorCommand {
        match r {
            Request::Operator(o) => o,
            other => panic!("not an operator command: {other:?}"),
        }
    }

    #[test]
    fn arm_disarm_and_the_force_code() {
        let arm = operator(decode(
            &long(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
            None,
        ));
        assert!(arm.arm && !arm.force && arm.immediate);
        let force = operator(decode(
            &long(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [0.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
            None,
        ));
        assert!(force.disarm && force.force);
    }

    #[test]
    fn takeoff_altitude_is_amsl_in_command_long_and_relative_in_a_relative_command_int() {
        let t = operator(decode(
            &long(
                MavCmd::MAV_CMD_NAV_TAKEOFF,
                [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, 498.0],
            ),
            Some(488.0),
        ));
        assert_eq!(t.takeoff_altitude, 10.0);
        let mut c = long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7]);
        c.z = 7.0;
        c.frame = Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
        assert_eq!(operator(decode(&c, Some(488.0))).takeoff_altitude, 7.0);
        let none = operator(decode(
            &long(
                MavCmd::MAV_CMD_NAV_TAKEOFF,
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, f32::NAN],
            ),
            Some(488.0),
        ));
        assert!(none.takeoff_altitude.is_nan(), "NaN takes MIS_TAKEOFF_ALT");
    }

    #[test]
    fn mavsdk_start_mission_is_do_set_mode_auto_mission() {
        let m = operator(decode(
            &long(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, 4.0, 4.0, 0.0, 0.0, 0.0, 0.0],
            ),
            None,
        ));
        assert!(m.start_mission);
        let h = operator(decode(
            &long(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0],
            ),
            None,
        ));
        assert!(h.hold);
        // MAVSDK's Offboard::start: main mode OFFBOARD.
        let o = operator(decode(
            &long(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
            None,
        ));
        assert!(o.offboard && !o.hold && !o.start_mission);
        // STABILIZED (7) is an RC mode this vehicle does not have.
        assert_eq!(
            decode(
                &long(
                    MavCmd::MAV_CMD_DO_SET_MODE,
                    [1.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0]
                ),
                None
            ),
            Request::UnknownMode
        );
        assert_eq!(custom_mode(FlightMode::Mission), (4 << 16) | (4 << 24));
        assert_eq!(custom_mode(FlightMode::Offboard), 6 << 16);
    }

    #[test]
    fn inject_failure_takes_px4s_sensor_units_and_failure_types() {
        let on = |unit: f32, kind: f32, instance: f32| {
            decode(
                &long(
                    MavCmd::MAV_CMD_INJECT_FAILURE,
                    [unit, kind, instance, 0.0, 0.0, 0.0, 0.0],
                ),
                None,
            )
        };
        let inject = |unit: f32, kind: f32| on(unit, kind, 0.0);
        assert_eq!(
            inject(4.0, 1.0),
            Request::InjectFailure(FaultySensor::Gps, Failure::Off, 0)
        );
        assert_eq!(
            inject(0.0, 2.0),
            Request::InjectFailure(FaultySensor::Gyro, Failure::Stuck, 0)
        );
        assert_eq!(
            inject(3.0, 0.0),
            Request::InjectFailure(FaultySensor::Baro, Failure::Ok, 0)
        );
        // param3: the instance; the IMU has three, the GPS one.
        assert_eq!(
            on(0.0, 3.0, 2.0),
            Request::InjectFailure(FaultySensor::Gyro, Failure::Garbage, 2)
        );
        assert_eq!(on(1.0, 3.0, 4.0), Request::InvalidParam(3));
        assert_eq!(on(4.0, 1.0, 2.0), Request::InvalidParam(3));
        assert_eq!(
            on(4.0, 1.0, 1.0),
            Request::InjectFailure(FaultySensor::Gps, Failure::Off, 1)
        );
        assert_eq!(on(0.0, 1.0, 0.5), Request::InvalidParam(3));
        // Optical flow (5), a motor (101): not sensors of this vehicle.
        assert_eq!(inject(5.0, 1.0), Request::Unsupported);
        assert_eq!(inject(101.0, 1.0), Request::Unsupported);
        assert_eq!(inject(1.5, 1.0), Request::Unsupported);
        // No failure type 8.
        assert_eq!(inject(2.0, 8.0), Request::InvalidParam(2));
    }

    #[test]
    fn unknown_commands_are_unsupported_and_requests_are_not_vehicle_commands() {
        assert_eq!(
            decode(&long(MavCmd::MAV_CMD_DO_SET_SERVO, [0.0; 7]), None),
            Request::Unsupported
        );
        let r = decode(
            &long(
                MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
            None,
        );
        assert_eq!(r, Request::SendMessage(148));
        assert!(!commands_the_vehicle(&r));
        let s = decode(
            &long(
                MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
                [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
            None,
        );
        assert_eq!(operator(s).set_current, 2);
    }

    #[test]
    fn a_retry_is_not_executed_twice_but_answered_again() {
        let c = long(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        let key = CommandKey::new((255, 190), &c);
        let mut d: Dedup<u8> = Dedup::new();
        assert_eq!(d.check(key, 0, 0), Seen::New);
        assert_eq!(d.check(key, 1, 1), Seen::InProgress);
        d.answered(key, 0);
        assert_eq!(d.check(key, 2, 2), Seen::Answered(0));
        // The same command sent afresh (confirmation 0) is a new command.
        assert_eq!(d.check(key, 0, 3), Seen::New);
        // Another sender's identical command is not a retry.
        let other = CommandKey::new((245, 190), &c);
        assert_eq!(d.check(other, 1, 4), Seen::New);
        // Forgotten after the window.
        d.answered(other, 0);
        assert_eq!(d.check(other, 1, 4 + DEDUP_WINDOW_NS + 1), Seen::New);
    }

    #[test]
    fn a_speed_change_takes_param2_and_its_resets() {
        let speed = |p2: f32| {
            decode(
                &long(
                    MavCmd::MAV_CMD_DO_CHANGE_SPEED,
                    [1.0, p2, -1.0, 0.0, 0.0, 0.0, 0.0],
                ),
                None,
            )
        };
        assert_eq!(operator(speed(4.0)).cruise_speed, 4.0);
        for reset in [0.0, -1.0, -2.0] {
            assert_eq!(operator(speed(reset)).cruise_speed, 0.0, "{reset}");
        }
        assert_eq!(speed(f32::NAN), Request::InvalidParam(2));
        assert_eq!(speed(-3.0), Request::InvalidParam(2));
    }

    #[test]
    fn a_reposition_goes_to_its_point_in_either_command_and_frame() {
        // COMMAND_LONG: degrees, AMSL; param2 bit 0 changes the mode to Hold.
        let o = operator(decode(
            &long(
                MavCmd::MAV_CMD_DO_REPOSITION,
                [3.0, 1.0, 0.0, 1.5, 47.5, 8.25, 520.0],
            ),
            Some(488.0),
        ));
        assert!(o.reposition && o.hold);
        assert_eq!((o.reposition_lat, o.reposition_lon), (47.5, 8.25));
        assert_eq!(
            (o.reposition_alt, o.reposition_yaw, o.cruise_speed),
            (520.0, 1.5, 3.0)
        );
        // COMMAND_INT: degE7, a relative frame's altitude above home; no flag, no speed.
        let mut c = long(
            MavCmd::MAV_CMD_DO_REPOSITION,
            [-1.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 12.0],
        );
        c.x = 47.5;
        c.y = 8.25;
        c.frame = Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
        let o = operator(decode(&c, Some(488.0)));
        assert!(o.reposition && !o.hold);
        assert!((o.reposition_lat - 47.5).abs() < 1e-9 && (o.reposition_lon - 8.25).abs() < 1e-9);
        assert_eq!(o.reposition_alt, 500.0);
        assert!(o.cruise_speed.is_nan() && o.reposition_yaw.is_nan());
        // A relative altitude without a home cannot be placed; INT32_MAX is "unset".
        assert_eq!(decode(&c, None), Request::InvalidParam(7));
        c.x = f64::from(i32::MAX) * 1e-7;
        c.z = f32::NAN;
        let o = operator(decode(&c, Some(488.0)));
        assert!(o.reposition_lat.is_nan() && o.reposition_alt.is_nan());
        // NAV_LOITER_UNLIM: always a hold, its yaw in degrees.
        let o = operator(decode(
            &long(
                MavCmd::MAV_CMD_NAV_LOITER_UNLIM,
                [0.0, 0.0, 0.0, 90.0, 47.5, 8.25, 500.0],
            ),
            None,
        ));
        assert!(o.reposition && o.hold);
        assert_eq!(o.reposition_yaw, 90f32.to_radians());
    }

    #[test]
    fn pause_holds_continue_resumes_and_anything_else_is_refused() {
        let pause = |p1: f32| {
            decode(
                &long(
                    MavCmd::MAV_CMD_DO_PAUSE_CONTINUE,
                    [p1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                ),
                None,
            )
        };
        assert!(operator(pause(0.0)).hold);
        assert!(operator(pause(1.0)).start_mission);
        assert_eq!(pause(2.0), Request::InvalidParam(1));
        assert!(commands_the_vehicle(&pause(0.0)));
    }
}
