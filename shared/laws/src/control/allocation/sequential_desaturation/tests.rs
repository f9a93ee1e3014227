//! Ports of PX4's `ControlAllocationSequentialDesaturationTest.cpp`
//! (`src/lib/control_allocation/control_allocation/`, the `MC_AIRMODE` 0/1/2 version matching
//! `02e73e3b`; its 2024 predecessor's cases are in `px4_2024`), then own tests.
//! `EXPECT_EQ` on vectors is `matrix::isEqual`, |a − b| ≤ 1e-4 per element (§0.3).
#![allow(
    clippy::float_cmp,
    reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
)]

use super::*;
use crate::control::allocation::{
    AllocatorParams, ControlAllocator, ControlSetpoint, Effectiveness, Geometry, PseudoInverse,
    RotorGeometry,
};
use crate::math::{FLT_EPSILON, Vec3};

const TOL: f32 = 1e-4;

fn assert_vec4_eq(actual: [f32; 4], expected: [f32; 4], what: &str) {
    for i in 0..4 {
        assert!(
            (actual[i] - expected[i]).abs() <= TOL,
            "{what}: motor {i}: got {actual:?}, expected {expected:?}"
        );
    }
}

/// The fixture of `ControlAllocationSequentialDesaturationTestQuadX`: rotors at (1, 1),
/// (−1, 1), (−1, −1), (1, −1) ("clockwise motor numbering"), `KM` +1, −1, +1, −1, `CT` 1,
/// normalization scale updated with `normalize_rpy` = false (the library default).
struct QuadX {
    pinv: PseudoInverse,
    limits: ActuatorLimits,
    airmode: Airmode,
    allocator: ControlAllocator,
}

fn quad_x_fixture_geometry() -> Geometry {
    let rotor = |x: f32, y: f32, km: f32| RotorGeometry::new(Vec3::new(x, y, 0.0), 1.0, km);
    Geometry::from_rotors(&[
        rotor(1.0, 1.0, 1.0),
        rotor(-1.0, 1.0, -1.0),
        rotor(-1.0, -1.0, 1.0),
        rotor(1.0, -1.0, -1.0),
    ])
    .unwrap()
}

impl QuadX {
    fn new() -> Self {
        let geometry = quad_x_fixture_geometry();
        let e = geometry.effectiveness();
        assert_eq!(geometry.rotors().len(), 4); // EXPECT_EQ(num_actuators, NUM_ACTUATORS)
        Self {
            pinv: PseudoInverse::new(&e, 4, false),
            limits: ActuatorLimits::motors(4),
            airmode: Airmode::Disabled,
            allocator: ControlAllocator::new(&geometry, &AllocatorParams::default()).unwrap(),
        }
    }

    fn set_airmode(&mut self, mode: i32) {
        self.airmode = Airmode::from_mc_airmode(mode);
        let params = AllocatorParams {
            airmode: self.airmode,
            normalize_rpy: false,
        };
        self.allocator = ControlAllocator::new(&quad_x_fixture_geometry(), &params).unwrap();
    }

    /// PX4 fixture `allocate(roll, pitch, yaw, thrust)` → first four actuator setpoints
    /// (unclipped), checking that the twelve unused slots stay zero; also checks that the
    /// full allocator (which clips) agrees.
    fn allocate(&self, roll: f32, pitch: f32, yaw: f32, thrust: f32) -> [f32; 4] {
        let c = ControlVector::new(roll, pitch, yaw, 0.0, 0.0, thrust);
        let u = mix(self.pinv.mix(), &c, self.airmode, &self.limits);
        for i in 4..MAX_ROTORS {
            assert_eq!(u[i], 0.0, "unused actuator {i}");
        }
        let out = self.allocator.allocate(&ControlSetpoint {
            torque: Vec3::new(roll, pitch, yaw),
            thrust: Vec3::new(0.0, 0.0, thrust),
        });
        for i in 0..4 {
            let clipped = u[i].clamp(0.0, 1.0);
            assert!((out.motors[i] - clipped).abs() <= 1e-6, "allocator vs mix");
        }
        [u[0], u[1], u[2], u[3]]
    }
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTest.AllZeroCase
#[test]
fn all_zero_case() {
    // A default allocator: no effectiveness, no actuators.
    let limits = ActuatorLimits::motors(0);
    let u = mix(
        &MixMatrix::zeros(),
        &ControlVector::zeros(),
        Airmode::Disabled,
        &limits,
    );
    assert_eq!(u, ActuatorVector::zeros());
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTest.SetGetActuatorSetpoint
#[test]
fn set_get_actuator_setpoint() {
    // setActuatorSetpoint clips over the configured actuators only: none by default.
    let mut sp = ActuatorVector::zeros();
    for (i, v) in [1.0, 2.0, 3.0, 4.0, 5.0, 6.0].into_iter().enumerate() {
        sp[i] = v;
    }
    let mut got = sp;
    ActuatorLimits::motors(0).clip(&mut got);
    assert_eq!(got, sp);
    // With six configured motors the same values clip to the [0, 1] range.
    ActuatorLimits::motors(6).clip(&mut got);
    assert_eq!(&got.as_slice()[..6], &[1.0; 6]);
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.Zero
#[test]
fn zero() {
    assert_vec4_eq(QuadX::new().allocate(0.0, 0.0, 0.0, 0.0), [0.0; 4], "zero");
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.CollectiveThrust
#[test]
fn collective_thrust() {
    let f = QuadX::new();
    let mut thrust = 0.0_f32;
    let mut steps = 0;
    while thrust <= 1.0 + FLT_EPSILON {
        assert_vec4_eq(f.allocate(0.0, 0.0, 0.0, -thrust), [thrust; 4], "thrust");
        thrust += 0.1;
        steps += 1;
    }
    assert_eq!(steps, 11);
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.RollPitchYaw
#[test]
fn roll_pitch_yaw() {
    let f = QuadX::new();
    assert_vec4_eq(
        f.allocate(1.0, 0.0, 0.0, -0.5),
        [0.25, 0.25, 0.75, 0.75],
        "+roll",
    );
    assert_vec4_eq(
        f.allocate(-1.0, 0.0, 0.0, -0.5),
        [0.75, 0.75, 0.25, 0.25],
        "-roll",
    );
    assert_vec4_eq(
        f.allocate(0.0, 1.0, 0.0, -0.5),
        [0.75, 0.25, 0.25, 0.75],
        "+pitch",
    );
    assert_vec4_eq(
        f.allocate(0.0, -1.0, 0.0, -0.5),
        [0.25, 0.75, 0.75, 0.25],
        "-pitch",
    );
    assert_vec4_eq(
        f.allocate(0.0, 0.0, 1.0, -0.5),
        [0.75, 0.25, 0.75, 0.25],
        "+yaw",
    );
    assert_vec4_eq(
        f.allocate(0.0, 0.0, -1.0, -0.5),
        [0.25, 0.75, 0.25, 0.75],
        "-yaw",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.RollPitchYawFullThrust
#[test]
fn roll_pitch_yaw_full_thrust() {
    let f = QuadX::new();
    assert_vec4_eq(
        f.allocate(1.0, 0.0, 0.0, -1.0),
        [0.5, 0.5, 1.0, 1.0],
        "+roll",
    );
    assert_vec4_eq(
        f.allocate(-1.0, 0.0, 0.0, -1.0),
        [1.0, 1.0, 0.5, 0.5],
        "-roll",
    );
    assert_vec4_eq(
        f.allocate(0.0, 1.0, 0.0, -1.0),
        [1.0, 0.5, 0.5, 1.0],
        "+pitch",
    );
    assert_vec4_eq(
        f.allocate(0.0, -1.0, 0.0, -1.0),
        [0.5, 1.0, 1.0, 0.5],
        "-pitch",
    );
    // Yaw keeps 30 % authority at full thrust through the 15 % margin.
    assert_vec4_eq(
        f.allocate(0.0, 0.0, 1.0, -1.0),
        [1.0, 0.7, 1.0, 0.7],
        "+yaw",
    );
    assert_vec4_eq(
        f.allocate(0.0, 0.0, -1.0, -1.0),
        [0.7, 1.0, 0.7, 1.0],
        "-yaw",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.RollPitchYawZeroThrust
#[test]
fn roll_pitch_yaw_zero_thrust() {
    let f = QuadX::new();
    for (r, p, y) in [
        (1.0, 0.0, 0.0),
        (-1.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.0, -1.0, 0.0),
        (0.0, 0.0, 1.0),
        (0.0, 0.0, -1.0),
    ] {
        assert_vec4_eq(f.allocate(r, p, y, 0.0), [0.0; 4], "no axis allocated");
    }
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.RollPitchYawZeroThrustAirmodeRP
#[test]
fn roll_pitch_yaw_zero_thrust_airmode_rp() {
    let mut f = QuadX::new();
    f.set_airmode(1);
    assert_vec4_eq(
        f.allocate(1.0, 0.0, 0.0, 0.0),
        [0.0, 0.0, 0.5, 0.5],
        "+roll",
    );
    assert_vec4_eq(
        f.allocate(-1.0, 0.0, 0.0, 0.0),
        [0.5, 0.5, 0.0, 0.0],
        "-roll",
    );
    assert_vec4_eq(
        f.allocate(0.0, 1.0, 0.0, 0.0),
        [0.5, 0.0, 0.0, 0.5],
        "+pitch",
    );
    assert_vec4_eq(
        f.allocate(0.0, -1.0, 0.0, 0.0),
        [0.0, 0.5, 0.5, 0.0],
        "-pitch",
    );
    assert_vec4_eq(
        f.allocate(0.0, 0.0, 1.0, 0.0),
        [0.0; 4],
        "+yaw not allocated",
    );
    assert_vec4_eq(
        f.allocate(0.0, 0.0, -1.0, 0.0),
        [0.0; 4],
        "-yaw not allocated",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.RollPitchYawZeroThrustAirmodeRPY
#[test]
fn roll_pitch_yaw_zero_thrust_airmode_rpy() {
    let mut f = QuadX::new();
    f.set_airmode(2);
    assert_vec4_eq(
        f.allocate(1.0, 0.0, 0.0, 0.0),
        [0.0, 0.0, 0.5, 0.5],
        "+roll",
    );
    assert_vec4_eq(
        f.allocate(-1.0, 0.0, 0.0, 0.0),
        [0.5, 0.5, 0.0, 0.0],
        "-roll",
    );
    assert_vec4_eq(
        f.allocate(0.0, 1.0, 0.0, 0.0),
        [0.5, 0.0, 0.0, 0.5],
        "+pitch",
    );
    assert_vec4_eq(
        f.allocate(0.0, -1.0, 0.0, 0.0),
        [0.0, 0.5, 0.5, 0.0],
        "-pitch",
    );
    assert_vec4_eq(f.allocate(0.0, 0.0, 1.0, 0.0), [0.5, 0.0, 0.5, 0.0], "+yaw");
    assert_vec4_eq(
        f.allocate(0.0, 0.0, -1.0, 0.0),
        [0.0, 0.5, 0.0, 0.5],
        "-yaw",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.AirmodeDisabledOnlyYaw
#[test]
fn airmode_disabled_only_yaw() {
    assert_vec4_eq(
        QuadX::new().allocate(0.0, 0.0, 1.0, 0.0),
        [0.0; 4],
        "yaw only",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.AirmodeDisabledThrustZ
#[test]
fn airmode_disabled_thrust_z() {
    const THRUST: f32 = 0.75;
    assert_vec4_eq(
        QuadX::new().allocate(0.0, 0.0, 0.0, -THRUST),
        [THRUST; 4],
        "thrust",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.AirmodeDisabledThrustAndYaw
#[test]
fn airmode_disabled_thrust_and_yaw() {
    const THRUST: f32 = 0.75;
    const YAW_TORQUE: f32 = 0.02;
    const YAW: f32 = YAW_TORQUE / 4.0;
    assert_vec4_eq(
        QuadX::new().allocate(0.0, 0.0, YAW_TORQUE, -THRUST),
        [THRUST + YAW, THRUST - YAW, THRUST + YAW, THRUST - YAW],
        "thrust and yaw",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.AirmodeDisabledThrustAndSaturatedYaw
#[test]
fn airmode_disabled_thrust_and_saturated_yaw() {
    const THRUST: f32 = 0.75;
    const YAW_TORQUE: f32 = 1.0;
    const YAW: f32 = YAW_TORQUE / 4.0;
    assert_vec4_eq(
        QuadX::new().allocate(0.0, 0.0, YAW_TORQUE, -THRUST),
        [THRUST + YAW, THRUST - YAW, THRUST + YAW, THRUST - YAW],
        "thrust and saturated yaw",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.AirmodeDisabledThrustAndPitch
#[test]
fn airmode_disabled_thrust_and_pitch() {
    const THRUST: f32 = 0.75;
    const PITCH_TORQUE: f32 = 0.1;
    const PITCH: f32 = PITCH_TORQUE / 4.0;
    assert_vec4_eq(
        QuadX::new().allocate(0.0, PITCH_TORQUE, 0.0, -THRUST),
        [
            THRUST + PITCH,
            THRUST - PITCH,
            THRUST - PITCH,
            THRUST + PITCH,
        ],
        "thrust and pitch",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.AirmodeDisabledReducedThrustAndYaw
#[test]
fn airmode_disabled_reduced_thrust_and_yaw() {
    const YAW_MARGIN: f32 = MINIMUM_YAW_MARGIN;
    assert_vec4_eq(
        QuadX::new().allocate(0.0, 0.0, 1.0, -3.2),
        [1.0, 1.0 - 2.0 * YAW_MARGIN, 1.0, 1.0 - 2.0 * YAW_MARGIN],
        "reduced thrust and yaw",
    );
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.AirmodeDisabledReducedThrustAndPitch
#[test]
fn airmode_disabled_reduced_thrust_and_pitch() {
    assert_vec4_eq(
        QuadX::new().allocate(0.0, 2.0, 0.0, -3.0),
        [1.0, 0.0, 0.0, 1.0],
        "reduced thrust and pitch",
    );
}

/// The 65 inputs of the `PreviousMixingTests*` tables (the legacy mixer's test vectors): 13
/// (roll, pitch, yaw) triples, each at collective thrust 0, 0.1, 0.45, 0.9 and 1; row `k`
/// (1-based, as numbered in PX4) is triple `(k−1)/5` at thrust `(k−1)%5`.
const TRIPLES: [[f32; 3]; 13] = [
    [0.0, 0.0, 0.0],
    [-0.05, 0.0, 0.0],
    [0.05, -0.05, 0.0],
    [0.05, 0.05, -0.025],
    [0.0, 0.2, -0.025],
    [0.2, 0.05, 0.09],
    [-0.125, 0.02, 0.04],
    [1.0, 0.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 0.9, -0.9],
    [-1.0, 0.9, 0.0],
];
const THRUSTS: [f32; 5] = [0.0, 0.1, 0.45, 0.9, 1.0];

/// `PreviousMixingTestsNoAirmode` expected outputs, rows 1–65.
const NO_AIRMODE: [[f32; 4]; 65] = [
    [0.0, 0.0, 0.0, 0.0],
    [0.1, 0.1, 0.1, 0.1],
    [0.45, 0.45, 0.45, 0.45],
    [0.9, 0.9, 0.9, 0.9],
    [1.0, 1.0, 1.0, 1.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.1125, 0.1125, 0.0875, 0.0875],
    [0.4625, 0.4625, 0.4375, 0.4375],
    [0.9125, 0.9125, 0.8875, 0.8875],
    [1.0, 1.0, 0.975, 0.975],
    [0.0, 0.0, 0.0, 0.0],
    [0.075, 0.1, 0.125, 0.1],
    [0.425, 0.45, 0.475, 0.45],
    [0.875, 0.9, 0.925, 0.9],
    [0.95, 0.975, 1.0, 0.975],
    [0.0, 0.0, 0.0, 0.0],
    [0.09375, 0.08125, 0.09375, 0.13125],
    [0.44375, 0.43125, 0.44375, 0.48125],
    [0.89375, 0.88125, 0.89375, 0.93125],
    [0.9625, 0.95, 0.9625, 1.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.14375, 0.05625, 0.04375, 0.15625],
    [0.49375, 0.40625, 0.39375, 0.50625],
    [0.94375, 0.85625, 0.84375, 0.95625],
    [0.9875, 0.9, 0.8875, 1.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.085, 0.015, 0.16, 0.14],
    [0.435, 0.365, 0.51, 0.49],
    [0.885, 0.815, 0.96, 0.94],
    [0.9225, 0.8525, 0.9975, 0.9775],
    [0.0, 0.0, 0.0, 0.0],
    [0.14625, 0.11625, 0.07375, 0.06375],
    [0.49625, 0.46625, 0.42375, 0.41375],
    [0.94625, 0.91625, 0.87375, 0.86375],
    [1.0, 0.97, 0.9275, 0.9175],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.2, 0.2],
    [0.2, 0.2, 0.7, 0.7],
    [0.5, 0.5, 1.0, 1.0],
    [0.5, 0.5, 1.0, 1.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 0.2, 0.2, 0.0],
    [0.2, 0.7, 0.7, 0.2],
    [0.5, 1.0, 1.0, 0.5],
    [0.5, 1.0, 1.0, 0.5],
    [0.0, 0.0, 0.0, 0.0],
    [0.2, 0.0, 0.2, 0.0],
    [0.7, 0.2, 0.7, 0.2],
    [1.0, 0.5, 1.0, 0.5],
    [1.0, 0.7, 1.0, 0.7],
    [0.0, 0.0, 0.0, 0.0],
    [0.2, 0.0, 0.0, 0.2],
    [0.1, 0.1, 0.0, 1.0],
    [0.2, 0.0, 0.2, 1.0],
    [0.2, 0.0, 0.2, 1.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.2, 0.0, 0.0, 0.2],
    [0.9, 0.45, 0.0, 0.45],
    [0.95, 0.6, 0.0, 0.55],
    [0.95, 0.6, 0.0, 0.55],
    [0.0, 0.0, 0.0, 0.0],
    [0.2, 0.0, 0.0, 0.2],
    [0.9, 0.45, 0.0, 0.45],
    [1.0, 0.55, 0.05, 0.5],
    [1.0, 0.55, 0.05, 0.5],
];

/// `PreviousMixingTestsAirmodeRP` expected outputs, rows 1–65.
const AIRMODE_RP: [[f32; 4]; 65] = [
    [0.0, 0.0, 0.0, 0.0],
    [0.1, 0.1, 0.1, 0.1],
    [0.45, 0.45, 0.45, 0.45],
    [0.9, 0.9, 0.9, 0.9],
    [1.0, 1.0, 1.0, 1.0],
    [0.025, 0.025, 0.0, 0.0],
    [0.1125, 0.1125, 0.0875, 0.0875],
    [0.4625, 0.4625, 0.4375, 0.4375],
    [0.9125, 0.9125, 0.8875, 0.8875],
    [1.0, 1.0, 0.975, 0.975],
    [0.0, 0.025, 0.05, 0.025],
    [0.075, 0.1, 0.125, 0.1],
    [0.425, 0.45, 0.475, 0.45],
    [0.875, 0.9, 0.925, 0.9],
    [0.95, 0.975, 1.0, 0.975],
    [0.01875, 0.00625, 0.01875, 0.05625],
    [0.09375, 0.08125, 0.09375, 0.13125],
    [0.44375, 0.43125, 0.44375, 0.48125],
    [0.89375, 0.88125, 0.89375, 0.93125],
    [0.9625, 0.95, 0.9625, 1.0],
    [0.1, 0.0, 0.0, 0.1],
    [0.14375, 0.05625, 0.04375, 0.15625],
    [0.49375, 0.40625, 0.39375, 0.50625],
    [0.94375, 0.85625, 0.84375, 0.95625],
    [0.9875, 0.9, 0.8875, 1.0],
    [0.025, 0.0, 0.1, 0.125],
    [0.085, 0.015, 0.16, 0.14],
    [0.435, 0.365, 0.51, 0.49],
    [0.885, 0.815, 0.96, 0.94],
    [0.9225, 0.8525, 0.9975, 0.9775],
    [0.0825, 0.0525, 0.01, 0.0],
    [0.14625, 0.11625, 0.07375, 0.06375],
    [0.49625, 0.46625, 0.42375, 0.41375],
    [0.94625, 0.91625, 0.87375, 0.86375],
    [1.0, 0.97, 0.9275, 0.9175],
    [0.0, 0.0, 0.5, 0.5],
    [0.0, 0.0, 0.5, 0.5],
    [0.2, 0.2, 0.7, 0.7],
    [0.5, 0.5, 1.0, 1.0],
    [0.5, 0.5, 1.0, 1.0],
    [0.0, 0.5, 0.5, 0.0],
    [0.0, 0.5, 0.5, 0.0],
    [0.2, 0.7, 0.7, 0.2],
    [0.5, 1.0, 1.0, 0.5],
    [0.5, 1.0, 1.0, 0.5],
    [0.0, 0.0, 0.0, 0.0],
    [0.2, 0.0, 0.2, 0.0],
    [0.7, 0.2, 0.7, 0.2],
    [1.0, 0.5, 1.0, 0.5],
    [1.0, 0.7, 1.0, 0.7],
    [0.2, 0.0, 0.2, 1.0],
    [0.2, 0.0, 0.2, 1.0],
    [0.2, 0.0, 0.2, 1.0],
    [0.2, 0.0, 0.2, 1.0],
    [0.2, 0.0, 0.2, 1.0],
    [0.95, 0.5, 0.0, 0.45],
    [0.95, 0.5, 0.0, 0.45],
    [0.95, 0.5, 0.0, 0.45],
    [0.95, 0.6, 0.0, 0.55],
    [0.95, 0.6, 0.0, 0.55],
    [0.95, 0.5, 0.0, 0.45],
    [0.95, 0.5, 0.0, 0.45],
    [0.95, 0.5, 0.0, 0.45],
    [1.0, 0.55, 0.05, 0.5],
    [1.0, 0.55, 0.05, 0.5],
];

/// `PreviousMixingTestsAirmodeRPY` expected outputs, rows 1–65.
const AIRMODE_RPY: [[f32; 4]; 65] = [
    [0.0, 0.0, 0.0, 0.0],
    [0.1, 0.1, 0.1, 0.1],
    [0.45, 0.45, 0.45, 0.45],
    [0.9, 0.9, 0.9, 0.9],
    [1.0, 1.0, 1.0, 1.0],
    [0.025, 0.025, 0.0, 0.0],
    [0.1125, 0.1125, 0.0875, 0.0875],
    [0.4625, 0.4625, 0.4375, 0.4375],
    [0.9125, 0.9125, 0.8875, 0.8875],
    [1.0, 1.0, 0.975, 0.975],
    [0.0, 0.025, 0.05, 0.025],
    [0.075, 0.1, 0.125, 0.1],
    [0.425, 0.45, 0.475, 0.45],
    [0.875, 0.9, 0.925, 0.9],
    [0.95, 0.975, 1.0, 0.975],
    [0.0125, 0.0, 0.0125, 0.05],
    [0.09375, 0.08125, 0.09375, 0.13125],
    [0.44375, 0.43125, 0.44375, 0.48125],
    [0.89375, 0.88125, 0.89375, 0.93125],
    [0.9625, 0.95, 0.9625, 1.0],
    [0.1, 0.0125, 0.0, 0.1125],
    [0.14375, 0.05625, 0.04375, 0.15625],
    [0.49375, 0.40625, 0.39375, 0.50625],
    [0.94375, 0.85625, 0.84375, 0.95625],
    [0.9875, 0.9, 0.8875, 1.0],
    [0.07, 0.0, 0.145, 0.125],
    [0.085, 0.015, 0.16, 0.14],
    [0.435, 0.365, 0.51, 0.49],
    [0.885, 0.815, 0.96, 0.94],
    [0.925, 0.855, 1.0, 0.98],
    [0.0825, 0.0525, 0.01, 0.0],
    [0.14625, 0.11625, 0.07375, 0.06375],
    [0.49625, 0.46625, 0.42375, 0.41375],
    [0.94625, 0.91625, 0.87375, 0.86375],
    [1.0, 0.97, 0.9275, 0.9175],
    [0.0, 0.0, 0.5, 0.5],
    [0.0, 0.0, 0.5, 0.5],
    [0.2, 0.2, 0.7, 0.7],
    [0.5, 0.5, 1.0, 1.0],
    [0.5, 0.5, 1.0, 1.0],
    [0.0, 0.5, 0.5, 0.0],
    [0.0, 0.5, 0.5, 0.0],
    [0.2, 0.7, 0.7, 0.2],
    [0.5, 1.0, 1.0, 0.5],
    [0.5, 1.0, 1.0, 0.5],
    [0.5, 0.0, 0.5, 0.0],
    [0.5, 0.0, 0.5, 0.0],
    [0.7, 0.2, 0.7, 0.2],
    [1.0, 0.5, 1.0, 0.5],
    [1.0, 0.5, 1.0, 0.5],
    [0.0, 0.0, 0.0, 1.0],
    [0.0, 0.0, 0.0, 1.0],
    [0.0, 0.0, 0.0, 1.0],
    [0.0, 0.0, 0.0, 1.0],
    [0.0, 0.0, 0.0, 1.0],
    [0.95, 0.95, 0.0, 0.9],
    [0.95, 0.95, 0.0, 0.9],
    [0.95, 0.95, 0.0, 0.9],
    [1.0, 1.0, 0.05, 0.95],
    [1.0, 1.0, 0.05, 0.95],
    [0.95, 0.5, 0.0, 0.45],
    [0.95, 0.5, 0.0, 0.45],
    [0.95, 0.5, 0.0, 0.45],
    [1.0, 0.55, 0.05, 0.5],
    [1.0, 0.55, 0.05, 0.5],
];

/// Runs one `PreviousMixingTests*` table; returns the failing rows (1-based) instead of
/// stopping at the first, so a failure reports every mismatch.
fn run_table(mode: i32, expected: &[[f32; 4]; 65]) -> Vec<String> {
    let mut f = QuadX::new();
    f.set_airmode(mode);
    let mut failures = Vec::new();
    for (k, want) in expected.iter().enumerate() {
        let [r, p, y] = TRIPLES[k / 5];
        let t = THRUSTS[k % 5];
        let got = f.allocate(r, p, y, -t);
        if (0..4).any(|i| (got[i] - want[i]).abs() > TOL) {
            failures.push(format!(
                "row {}: allocate({r}, {p}, {y}, -{t}) = {got:?}, expected {want:?}",
                k + 1
            ));
        }
    }
    failures
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.PreviousMixingTestsNoAirmode
#[test]
fn previous_mixing_tests_no_airmode() {
    let failures = run_table(0, &NO_AIRMODE);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.PreviousMixingTestsAirmodeRP
#[test]
fn previous_mixing_tests_airmode_rp() {
    let failures = run_table(1, &AIRMODE_RP);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// ControlAllocationSequentialDesaturationTest.cpp, ControlAllocationSequentialDesaturationTestQuadX.PreviousMixingTestsAirmodeRPY
#[test]
fn previous_mixing_tests_airmode_rpy() {
    let failures = run_table(2, &AIRMODE_RPY);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The 2024 version of `ControlAllocationSequentialDesaturationTest.cpp` (PX4 commit
/// `a2d4e236`): PX4 quad-X numbering, `KM` ±0.05, all 16 actuators configured and
/// `update_normalization_scale = false`, so M is the raw pseudo-inverse (Fz column −0.25,
/// yaw ±5) and `EXPECT_NEAR(…, 1e-4)` per actuator.
mod px4_2024 {
    use super::*;

    fn allocate(control: ControlVector) -> ActuatorVector {
        let geometry = Geometry::quad_x(1.0, 1.0, 1.0, 0.05).unwrap();
        let e: Effectiveness = geometry.effectiveness();
        let pinv = PseudoInverse::unscaled(&e, MAX_ROTORS);
        mix(
            pinv.mix(),
            &control,
            Airmode::Disabled,
            &ActuatorLimits::motors(MAX_ROTORS),
        )
    }

    fn control(pitch: f32, yaw: f32, thrust_z: f32) -> ControlVector {
        ControlVector::new(0.0, pitch, yaw, 0.0, 0.0, thrust_z)
    }

    fn assert_near(u: &ActuatorVector, expected: [f32; 4]) {
        for i in 0..MAX_ROTORS {
            let want = if i < 4 { expected[i] } else { 0.0 };
            assert!(
                (u[i] - want).abs() <= TOL,
                "actuator {i}: {} vs {want}",
                u[i]
            );
        }
    }

    /// ControlAllocationSequentialDesaturationTest.cpp (2024), ControlAllocationSequentialDesaturationTest.AirmodeDisabledOnlyYaw
    #[test]
    fn airmode_disabled_only_yaw() {
        assert_near(&allocate(control(0.0, 1.0, 0.0)), [0.0; 4]);
    }

    /// ControlAllocationSequentialDesaturationTest.cpp (2024), ControlAllocationSequentialDesaturationTest.AirmodeDisabledThrustZ
    #[test]
    fn airmode_disabled_thrust_z() {
        const THRUST_Z_TOTAL: f32 = -0.75;
        assert_near(
            &allocate(control(0.0, 0.0, THRUST_Z_TOTAL)),
            [-THRUST_Z_TOTAL / 4.0; 4],
        );
    }

    /// ControlAllocationSequentialDesaturationTest.cpp (2024), ControlAllocationSequentialDesaturationTest.AirmodeDisabledThrustAndYaw
    #[test]
    fn airmode_disabled_thrust_and_yaw() {
        const THRUST_Z_TOTAL: f32 = -0.75;
        const YAW_CONTROL_SP: f32 = 0.02;
        const YAW_DIFF_PER_MOTOR: f32 = YAW_CONTROL_SP * 5.0; // yaw effectiveness factor
        let high = -THRUST_Z_TOTAL / 4.0 + YAW_DIFF_PER_MOTOR;
        let low = -THRUST_Z_TOTAL / 4.0 - YAW_DIFF_PER_MOTOR;
        assert_near(
            &allocate(control(0.0, YAW_CONTROL_SP, THRUST_Z_TOTAL)),
            [high, high, low, low],
        );
    }

    /// ControlAllocationSequentialDesaturationTest.cpp (2024), ControlAllocationSequentialDesaturationTest.AirmodeDisabledThrustAndSaturatedYaw
    #[test]
    fn airmode_disabled_thrust_and_saturated_yaw() {
        const THRUST_Z_TOTAL: f32 = -0.75;
        // At maximum yaw the two CCW motors carry all of the thrust.
        let per_motor = -THRUST_Z_TOTAL / 2.0;
        assert_near(
            &allocate(control(0.0, 0.25, THRUST_Z_TOTAL)),
            [per_motor, per_motor, 0.0, 0.0],
        );
    }

    /// ControlAllocationSequentialDesaturationTest.cpp (2024), ControlAllocationSequentialDesaturationTest.AirmodeDisabledThrustAndPitch
    #[test]
    fn airmode_disabled_thrust_and_pitch() {
        const THRUST_Z_TOTAL: f32 = -0.75;
        const PITCH_CONTROL_SP: f32 = 0.1;
        let high = -THRUST_Z_TOTAL / 4.0 + PITCH_CONTROL_SP / 4.0;
        let low = -THRUST_Z_TOTAL / 4.0 - PITCH_CONTROL_SP / 4.0;
        assert_near(
            &allocate(control(PITCH_CONTROL_SP, 0.0, THRUST_Z_TOTAL)),
            [high, low, high, low],
        );
    }

    /// ControlAllocationSequentialDesaturationTest.cpp (2024), ControlAllocationSequentialDesaturationTest.AirmodeDisabledReducedThrustAndYaw
    #[test]
    fn airmode_disabled_reduced_thrust_and_yaw() {
        const DESIRED_THRUST_Z_PER_MOTOR: f32 = 0.8;
        const YAW_MARGIN: f32 = 0.15;
        let yaw_diff = 1.0 + YAW_MARGIN - DESIRED_THRUST_Z_PER_MOTOR;
        let high = DESIRED_THRUST_Z_PER_MOTOR + yaw_diff - YAW_MARGIN;
        let low = DESIRED_THRUST_Z_PER_MOTOR - yaw_diff - YAW_MARGIN;
        assert_near(
            &allocate(control(0.0, 1.0, -DESIRED_THRUST_Z_PER_MOTOR * 4.0)),
            [high, high, low, low],
        );
    }

    /// ControlAllocationSequentialDesaturationTest.cpp (2024), ControlAllocationSequentialDesaturationTest.AirmodeDisabledReducedThrustAndPitch
    #[test]
    fn airmode_disabled_reduced_thrust_and_pitch() {
        const THRUST_Z_TOTAL: f32 = -0.75 * 4.0;
        const PITCH_CONTROL_SP: f32 = 2.0;
        let overage = -THRUST_Z_TOTAL / 4.0 + PITCH_CONTROL_SP / 4.0 - 1.0;
        assert!(overage > 0.0);
        let high = -THRUST_Z_TOTAL / 4.0 + PITCH_CONTROL_SP / 4.0 - overage;
        let low = -THRUST_Z_TOTAL / 4.0 - PITCH_CONTROL_SP / 4.0 - overage;
        assert_near(
            &allocate(control(PITCH_CONTROL_SP, 0.0, THRUST_Z_TOTAL)),
            [high, low, high, low],
        );
    }
}

// ---- own tests ----

fn limits4() -> ActuatorLimits {
    ActuatorLimits::motors(4)
}

fn vec4(v: [f32; 4]) -> ActuatorVector {
    let mut u = ActuatorVector::zeros();
    u.as_mut_slice()[..4].copy_from_slice(&v);
    u
}

#[test]
fn desaturation_gain_ignores_weak_actuators() {
    // Actuator 0 violates its upper limit but its effectiveness 0.19 is below the 0.2 cut.
    let u = vec4([1.5, 0.5, 0.5, 0.5]);
    let weak = vec4([0.19, 1.0, 1.0, 1.0]);
    assert_eq!(compute_desaturation_gain(&weak, &u, &limits4()), 0.0);
    let strong = vec4([0.2, 1.0, 1.0, 1.0]);
    assert!((compute_desaturation_gain(&strong, &u, &limits4()) - (-2.5)).abs() < 1e-6);
}

#[test]
fn desaturation_gain_sums_the_extreme_gains_of_both_signs() {
    // Upper violation 0.5 along +1 → k = −0.5; lower violation 0.2 along +1 → k = +0.2.
    let u = vec4([1.5, -0.2, 0.5, 0.5]);
    let d = vec4([1.0, 1.0, 1.0, 1.0]);
    assert!((compute_desaturation_gain(&d, &u, &limits4()) - (-0.3)).abs() < 1e-6);
}

#[test]
fn desaturate_applies_a_full_then_a_half_step() {
    // Gain −0.3 first, leaving (1.2, −0.5): the half step adds ½·(−0.2 + 0.5) = 0.15.
    let mut u = vec4([1.5, -0.2, 0.5, 0.5]);
    let d = vec4([1.0, 1.0, 1.0, 1.0]);
    desaturate_actuators(&mut u, &d, false, &limits4());
    let expected = [1.35, -0.35, 0.35, 0.35];
    for i in 0..4 {
        assert!((u[i] - expected[i]).abs() < 1e-6, "{u:?}");
    }
}

#[test]
fn increase_only_refuses_a_negative_gain() {
    let mut u = vec4([1.5, 0.5, 0.5, 0.5]);
    let before = u;
    desaturate_actuators(&mut u, &vec4([1.0; 4]), true, &limits4());
    assert_eq!(u, before);
    // Along a negative column the same violation gives a positive gain, which is applied.
    desaturate_actuators(&mut u, &vec4([-1.0; 4]), true, &limits4());
    assert!((u[0] - 1.0).abs() < 1e-6, "{u:?}");
}

#[test]
fn nan_command_passes_through_unchanged() {
    let mut u = vec4([f32::NAN, 0.5, 1.5, 0.5]);
    desaturate_actuators(&mut u, &vec4([-1.0; 4]), false, &limits4());
    assert!(u[0].is_nan());
    assert!(u.as_slice()[1..4].iter().all(|v| v.is_finite()));
}

#[test]
fn clip_sets_inverted_range_to_trim() {
    let mut limits = limits4();
    limits.max[1] = -1.0; // max < min
    let mut u = vec4([1.5, 0.7, -0.3, f32::NAN]);
    limits.clip(&mut u);
    assert_eq!(&u.as_slice()[..3], &[1.0, 0.0, 0.0]);
    assert!(u[3].is_nan(), "PX4 clip leaves NaN untouched");
}
