//! Offboard in closed loop: the in-process reference (the default x500 with sensor noise)
//! flown by a companion program's setpoints as PX4's offboard examples fly it — up, a square
//! in position setpoints, a leg in velocity setpoints, a hover in attitude and in body-rate
//! setpoints — then the stream stops and the loss's hold and landing follow.

use crate::math::{Quat, Vec3};
use crate::mission::OffboardSetpoint;
use crate::sim::ReferenceSim;
use crate::stages::checkpoint_tests::survey_params;
use crate::stages::types::{FlightMode, OperatorCommand};

const HZ: u64 = 800;
/// The program streams at 20 Hz (MAVSDK's rate).
const STREAM_EVERY: u64 = HZ / 20;
const NAN3: Vec3 = Vec3::new(f32::NAN, f32::NAN, f32::NAN);

struct Flight {
    sim: ReferenceSim,
    sequence: u32,
    command: u32,
}

impl Flight {
    fn new() -> Self {
        Self {
            sim: ReferenceSim::new(&survey_params()).expect("x500 geometry"),
            sequence: 0,
            command: 0,
        }
    }

    fn command(&mut self, f: impl FnOnce(&mut OperatorCommand)) {
        self.command += 1;
        let mut c = OperatorCommand {
            sequence: self.command,
            immediate: true,
            ..OperatorCommand::NONE
        };
        f(&mut c);
        self.sim.command(c);
    }

    /// Flies `seconds`, streaming `setpoint` (when given) at 20 Hz.
    fn fly(&mut self, seconds: f64, setpoint: Option<OffboardSetpoint>) {
        let steps = (seconds * HZ as f64) as u64;
        for _ in 0..steps {
            if let Some(sp) = setpoint
                && self.sim.next_step().is_multiple_of(STREAM_EVERY)
            {
                self.sequence += 1;
                self.sim.offboard(OffboardSetpoint {
                    sequence: self.sequence,
                    ..sp
                });
            }
            self.sim.step();
        }
    }

    fn mode(&self) -> FlightMode {
        self.sim.status().map(|s| s.mode).unwrap_or_default()
    }

    fn position(&self) -> Vec3 {
        self.sim
            .store()
            .local_position
            .map_or(NAN3, |l| l.value.position)
    }

    fn velocity(&self) -> Vec3 {
        self.sim
            .store()
            .local_position
            .map_or(NAN3, |l| l.value.velocity)
    }

    /// Armed on the ground, the stream flowing, switched to Offboard.
    fn armed_in_offboard(start: OffboardSetpoint) -> Self {
        let mut f = Self::new();
        f.command(|c| c.arm = false);
        f.fly(6.0, None);
        f.command(|c| c.arm = true);
        f.fly(0.5, Some(start));
        assert_eq!(f.mode(), FlightMode::Ready, "armed");
        f.command(|c| c.offboard = true);
        f.fly(0.5, Some(start));
        assert_eq!(f.mode(), FlightMode::Offboard);
        f
    }
}

fn position(x: f32, y: f32, z: f32) -> OffboardSetpoint {
    OffboardSetpoint::trajectory(Vec3::new(x, y, z), NAN3, NAN3, 0.0, f32::NAN)
}

#[test]
fn a_square_in_position_setpoints_then_a_velocity_leg_then_the_stream_stops_and_it_lands() {
    let mut f = Flight::armed_in_offboard(position(0.0, 0.0, -5.0));
    f.fly(10.0, Some(position(0.0, 0.0, -5.0)));
    let up = f.position();
    assert!(
        (up - Vec3::new(0.0, 0.0, -5.0)).norm() < 0.5,
        "took off to 5 m: {up:?}"
    );
    for corner in [(10.0, 0.0), (10.0, 10.0), (0.0, 10.0), (0.0, 0.0)] {
        let sp = position(corner.0, corner.1, -5.0);
        f.fly(10.0, Some(sp));
        let p = f.position();
        assert!(
            (p - sp.position).norm() < 0.5,
            "corner {corner:?}: at {p:?}"
        );
        assert_eq!(f.mode(), FlightMode::Offboard);
    }
    // North at 2 m/s, holding the altitude.
    let north = OffboardSetpoint::trajectory(
        Vec3::new(f32::NAN, f32::NAN, -5.0),
        Vec3::new(2.0, 0.0, f32::NAN),
        NAN3,
        0.0,
        f32::NAN,
    );
    f.fly(6.0, Some(north));
    let v = f.velocity();
    assert!((v.x - 2.0).abs() < 0.2 && v.y.abs() < 0.2, "velocity {v:?}");
    assert!((f.position().z + 5.0).abs() < 0.5);
    // The program dies: Offboard for COM_OF_LOSS_T, then the hold, then the landing.
    f.fly(0.9, None);
    assert_eq!(f.mode(), FlightMode::Offboard);
    f.fly(0.3, None);
    assert_eq!(f.mode(), FlightMode::Hold);
    assert!(f.sim.status().is_some_and(|s| s.failsafe));
    f.fly(3.0, None);
    let stopped = f.velocity();
    assert!(
        stopped.xy().norm() < 0.5,
        "the hold stops the vehicle: {stopped:?}"
    );
    f.fly(2.0, None);
    assert_eq!(f.mode(), FlightMode::Land, "COM_FAIL_ACT_T after the loss");
    f.fly(20.0, None);
    assert_eq!(f.mode(), FlightMode::Standby, "landed and disarmed");
    let truth = f.sim.store().truth.map(|t| t.value);
    assert!(
        truth.is_some_and(|t| t.on_ground),
        "on the ground: {truth:?}"
    );
}

#[test]
fn attitude_and_body_rate_setpoints_hover_at_the_thrust_they_ask_for() {
    let mut f = Flight::armed_in_offboard(position(0.0, 0.0, -5.0));
    f.fly(10.0, Some(position(0.0, 0.0, -5.0)));
    let hover = f
        .sim
        .store()
        .attitude_setpoint
        .map_or(0.6, |s| -s.value.thrust_body.z);
    let level = OffboardSetpoint {
        control: crate::mission::OffboardControl::Attitude,
        attitude: Quat::identity(),
        thrust_body: Vec3::new(0.0, 0.0, -hover),
        ..OffboardSetpoint::NONE
    };
    f.fly(3.0, Some(level));
    assert_eq!(f.mode(), FlightMode::Offboard);
    let q = f
        .sim
        .store()
        .attitude
        .map_or(Quat::identity(), |a| a.value.q);
    let tilt = 2.0 * (q.i * q.i + q.j * q.j).sqrt().asin();
    assert!(tilt < 0.05, "level: tilt {tilt} rad");
    // The thrust goes to the mixer as asked (open loop: the altitude drifts as it would
    // under PX4, slowly at the hover thrust of a moment ago).
    let thrust = f.sim.store().torque_thrust.map(|t| t.value.thrust);
    assert_eq!(thrust, Some(Vec3::new(0.0, 0.0, -hover)));
    assert!(
        f.velocity().z.abs() < 2.0,
        "near a hover: {:?}",
        f.velocity()
    );
    let still = OffboardSetpoint {
        control: crate::mission::OffboardControl::BodyRate,
        body_rates: Vec3::new(0.0, 0.0, 0.5),
        thrust_body: Vec3::new(0.0, 0.0, -hover),
        ..OffboardSetpoint::NONE
    };
    f.fly(2.0, Some(still));
    let rate = f.sim.store().angular_velocity.map_or(NAN3, |a| a.value.xyz);
    assert!(
        (rate.z - 0.5).abs() < 0.1 && rate.xy().norm() < 0.1,
        "rates {rate:?}"
    );
    let thrust = f.sim.store().torque_thrust.map(|t| t.value.thrust);
    assert_eq!(thrust, Some(Vec3::new(0.0, 0.0, -hover)));
}

#[test]
fn a_switch_late_on_the_ground_takes_off_rather_than_disarming() {
    // The land detector lets go of the ground for a moment after arming; that is no flight,
    // so Offboard's disarm-after-landing does not take a vehicle that never left.
    let mut f = Flight::new();
    f.command(|c| c.arm = false);
    f.fly(6.0, None);
    f.command(|c| c.arm = true);
    f.fly(7.0, None);
    assert_eq!(f.mode(), FlightMode::Ready);
    f.fly(0.5, Some(position(0.0, 0.0, -3.0)));
    f.command(|c| c.offboard = true);
    f.fly(10.0, Some(position(0.0, 0.0, -3.0)));
    assert_eq!(f.mode(), FlightMode::Offboard);
    assert!((f.position().z + 3.0).abs() < 0.5, "{:?}", f.position());
}
