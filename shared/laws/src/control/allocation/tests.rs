//! Allocator-level tests: construction errors, status and saturation flags
//! (`ControlAllocator.cpp`, `MulticopterRateControl.cpp`), and property tests over many
//! pseudo-random demands. The PX4 unit-test ports live beside each sub-law.
#![allow(
    clippy::float_cmp,
    reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
)]

use super::*;
use crate::control::allocation::sequential_desaturation as seq;

/// Deterministic splitmix64 generator.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        let unit = (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        lo + (hi - lo) * unit
    }
    fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[(self.next_u64() % items.len() as u64) as usize]
    }
}

const AIRMODES: [Airmode; 3] = [Airmode::Disabled, Airmode::RollPitch, Airmode::RollPitchYaw];

fn geometries() -> Vec<(&'static str, Geometry)> {
    vec![
        ("quad_x", Geometry::quad_x(0.25, 0.25, 6.5, 0.05).unwrap()),
        ("x500", Geometry::px4_x500().unwrap()),
        ("quad_plus", Geometry::quad_plus(0.3, 6.5, 0.05).unwrap()),
        ("hexa_x", Geometry::hexa_x(0.4, 6.5, 0.05).unwrap()),
    ]
}

fn allocator(geometry: &Geometry, airmode: Airmode, normalize_rpy: bool) -> ControlAllocator {
    ControlAllocator::new(
        geometry,
        &AllocatorParams {
            airmode,
            normalize_rpy,
        },
    )
    .unwrap()
}

fn setpoint(roll: f32, pitch: f32, yaw: f32, thrust_up: f32) -> ControlSetpoint {
    ControlSetpoint {
        torque: Vec3::new(roll, pitch, yaw),
        thrust: Vec3::new(0.0, 0.0, -thrust_up),
    }
}

fn x500(airmode: Airmode) -> ControlAllocator {
    allocator(&Geometry::px4_x500().unwrap(), airmode, true)
}

// ---- construction errors ----

#[test]
fn singular_geometries_are_rejected_with_the_axis_named() {
    let rotor = |x: f32, y: f32, km: f32| RotorGeometry::new(Vec3::new(x, y, 0.0), 6.5, km);
    let params = AllocatorParams::default();
    let inline = Geometry::from_rotors(&[rotor(1.0, 0.0, 0.05), rotor(-1.0, 0.0, -0.05)]).unwrap();
    let err = ControlAllocator::new(&inline, &params).unwrap_err();
    assert_eq!(
        err,
        GeometryError::Singular {
            axis: ControlAxis::Roll
        }
    );
    assert_eq!(
        err.to_string(),
        "effectiveness matrix is singular: roll torque is not controllable"
    );

    let lateral = Geometry::from_rotors(&[
        rotor(0.0, 1.0, 0.05),
        rotor(0.0, -1.0, 0.05),
        rotor(0.0, 0.5, -0.05),
        rotor(0.0, -0.5, -0.05),
    ])
    .unwrap();
    assert_eq!(
        ControlAllocator::new(&lateral, &params)
            .unwrap_err()
            .to_string(),
        "effectiveness matrix is singular: pitch torque is not controllable"
    );

    let no_yaw = Geometry::quad_x(0.2, 0.2, 6.5, 0.0).unwrap();
    assert_eq!(
        ControlAllocator::new(&no_yaw, &params)
            .unwrap_err()
            .to_string(),
        "effectiveness matrix is singular: yaw torque is not controllable"
    );

    let thruster = |p: [f32; 3], a: [f32; 3]| RotorGeometry {
        position: Vec3::from(p),
        axis: Vec3::from(a),
        thrust_coef: 1.0,
        moment_ratio: 0.0,
    };
    let horizontal = Geometry::from_rotors(&[
        thruster([0.0, 0.0, -0.1], [1.0, 0.0, 0.0]),
        thruster([0.0, 0.0, 0.1], [-1.0, 0.0, 0.0]),
        thruster([0.0, 0.0, -0.1], [0.0, 1.0, 0.0]),
        thruster([0.0, 0.0, 0.1], [0.0, -1.0, 0.0]),
        thruster([0.2, 0.0, 0.0], [0.0, 1.0, 0.0]),
        thruster([-0.2, 0.0, 0.0], [0.0, -1.0, 0.0]),
    ])
    .unwrap();
    assert_eq!(
        ControlAllocator::new(&horizontal, &params)
            .unwrap_err()
            .to_string(),
        "effectiveness matrix is singular: collective thrust is not controllable"
    );

    // A single rotor, or rotors that are all ignored (zero CT), control nothing.
    let single = Geometry::from_rotors(&[rotor(0.1, 0.1, 0.05)]).unwrap();
    assert!(ControlAllocator::new(&single, &params).is_err());
    let mut dead = [rotor(1.0, 1.0, 0.05); 4];
    for r in &mut dead {
        r.thrust_coef = 0.0;
    }
    assert_eq!(
        ControlAllocator::new(&Geometry::from_rotors(&dead).unwrap(), &params).unwrap_err(),
        GeometryError::Singular {
            axis: ControlAxis::Roll
        }
    );
}

#[test]
fn airmode_from_parameter() {
    assert_eq!(Airmode::from_mc_airmode(0), Airmode::Disabled);
    assert_eq!(Airmode::from_mc_airmode(1), Airmode::RollPitch);
    assert_eq!(Airmode::from_mc_airmode(2), Airmode::RollPitchYaw);
    assert_eq!(Airmode::from_mc_airmode(3), Airmode::Disabled);
    assert_eq!(Airmode::from_mc_airmode(-1), Airmode::Disabled);
    assert_eq!(Airmode::default(), Airmode::Disabled);
}

// ---- nominal behaviour ----

#[test]
fn x500_hover_gives_equal_motors() {
    let out = x500(Airmode::Disabled).allocate(&setpoint(0.0, 0.0, 0.0, 0.6));
    assert_eq!(out.motor_count, 4);
    for i in 0..4 {
        assert!((out.motors[i] - 0.6).abs() < 1e-6, "{:?}", out.motors);
    }
    assert!(out.motors[4..].iter().all(|&m| m == 0.0));
    assert!(out.status.torque_setpoint_achieved && out.status.thrust_setpoint_achieved);
    assert!(
        out.status.actuator_saturation[..4]
            .iter()
            .all(|&s| s == ActuatorSaturation::Ok)
    );
    assert_eq!(out.status.saturation_flags(), SaturationFlags::default());
}

#[test]
fn seed_paper_quad_plus_signs() {
    // Paper Eq. 2: positive roll torque L needs ω2 > ω4, positive FRD pitch (−M) needs
    // ω1 > ω3, positive FRD yaw (−N) needs ω1, ω3 > ω2, ω4.
    let alloc = allocator(
        &Geometry::quad_plus(0.25, 6.5, 0.05).unwrap(),
        Airmode::Disabled,
        true,
    );
    let m = alloc.allocate(&setpoint(0.2, 0.0, 0.0, 0.5)).motors;
    assert!(m[1] > m[3] && (m[0] - m[2]).abs() < 1e-6, "{m:?}");
    let m = alloc.allocate(&setpoint(0.0, 0.2, 0.0, 0.5)).motors;
    assert!(m[0] > m[2] && (m[1] - m[3]).abs() < 1e-6, "{m:?}");
    let m = alloc.allocate(&setpoint(0.0, 0.0, 0.2, 0.5)).motors;
    assert!(m[0] > m[1] && m[2] > m[3], "{m:?}");
}

#[test]
fn rpy_normalization_changes_torque_but_not_thrust_allocation() {
    let g = Geometry::px4_x500().unwrap();
    let on = allocator(&g, Airmode::Disabled, true);
    let off = allocator(&g, Airmode::Disabled, false);
    let hover = setpoint(0.0, 0.0, 0.0, 0.5);
    assert_eq!(on.allocate(&hover).motors, off.allocate(&hover).motors);
    let roll = setpoint(0.1, 0.0, 0.0, 0.5);
    let (a, b) = (on.allocate(&roll), off.allocate(&roll));
    assert!((a.motors[0] - b.motors[0]).abs() > 1e-3);
    // Both report the demanded (normalized) torque as allocated.
    assert!((a.status.allocated_torque.x - 0.1).abs() < 1e-5);
    assert!((b.status.allocated_torque.x - 0.1).abs() < 1e-5);
}

// ---- status and rate-controller flags ----

#[test]
fn status_reports_unallocated_torque_and_lower_saturation_at_zero_thrust() {
    let alloc = x500(Airmode::Disabled);
    let out = alloc.allocate(&setpoint(0.3, 0.0, 0.0, 0.0));
    assert!(out.motors[..4].iter().all(|&m| m == 0.0));
    let s = out.status;
    assert!((s.unallocated_torque.x - 0.3).abs() < 1e-6);
    assert!(!s.torque_setpoint_achieved);
    assert!(s.thrust_setpoint_achieved);
    assert!(
        s.actuator_saturation[..4]
            .iter()
            .all(|&x| x == ActuatorSaturation::Lower)
    );
    assert!(
        s.actuator_saturation[4..]
            .iter()
            .all(|&x| x == ActuatorSaturation::Ok)
    );
    let flags = s.saturation_flags();
    assert_eq!(flags.positive, [true, false, false]);
    assert_eq!(flags.negative, [false, false, false]);

    let flags = alloc
        .allocate(&setpoint(-0.3, 0.0, 0.0, 0.0))
        .status
        .saturation_flags();
    assert_eq!(flags.positive, [false, false, false]);
    assert_eq!(flags.negative, [true, false, false]);
}

#[test]
fn status_reports_upper_saturation_and_unachieved_thrust() {
    let alloc = x500(Airmode::Disabled);
    let full = alloc.allocate(&setpoint(0.0, 0.0, 0.0, 1.0)).status;
    assert!(
        full.actuator_saturation[..4]
            .iter()
            .all(|&x| x == ActuatorSaturation::Upper)
    );
    assert!(full.thrust_setpoint_achieved && full.torque_setpoint_achieved);

    let over = alloc.allocate(&setpoint(0.0, 0.0, 0.0, 1.2)).status;
    assert!(!over.thrust_setpoint_achieved);
    assert!((over.unallocated_thrust.z + 0.2).abs() < 1e-5);
    assert!((over.allocated_thrust.z + 1.0).abs() < 1e-5);
    // Thrust saturation alone raises no torque flag.
    assert_eq!(over.saturation_flags(), SaturationFlags::default());
}

#[test]
fn yaw_saturation_at_full_thrust_flags_yaw_only() {
    let out = x500(Airmode::Disabled).allocate(&setpoint(0.0, 0.0, 1.0, 1.0));
    let flags = out.status.saturation_flags();
    assert!(!out.status.torque_setpoint_achieved);
    assert_eq!(flags.positive, [false, false, true]);
    assert_eq!(flags.negative, [false, false, false]);
}

fn status_with(unallocated: Vec3, achieved: bool) -> AllocatorStatus {
    AllocatorStatus {
        allocated_torque: Vec3::zeros(),
        allocated_thrust: Vec3::zeros(),
        unallocated_torque: unallocated,
        unallocated_thrust: Vec3::zeros(),
        torque_setpoint_achieved: achieved,
        thrust_setpoint_achieved: true,
        actuator_saturation: [ActuatorSaturation::Ok; MAX_ROTORS],
        control_sanitized: false,
    }
}

#[test]
fn saturation_flags_follow_the_rate_controller_rule() {
    let above = 2.0 * FLT_EPSILON;
    let flags = status_with(Vec3::new(above, FLT_EPSILON, -above), false).saturation_flags();
    assert_eq!(flags.positive, [true, false, false]);
    assert_eq!(flags.negative, [false, false, true]);
    // Exactly ±FLT_EPSILON and NaN set nothing.
    let flags = status_with(Vec3::new(-FLT_EPSILON, f32::NAN, 0.0), false).saturation_flags();
    assert_eq!(flags, SaturationFlags::default());
    // Achieved: everything cleared, whatever the residual.
    let flags = status_with(Vec3::new(0.5, -0.5, 0.5), true).saturation_flags();
    assert_eq!(flags, SaturationFlags::default());
}

// ---- NaN, infinity, extremes ----

#[test]
fn non_finite_components_are_treated_as_zero() {
    let alloc = x500(Airmode::Disabled);
    let base = setpoint(0.1, -0.05, 0.02, 0.5);
    let reference = alloc.allocate(&base);
    assert!(!reference.status.control_sanitized);
    for component in 0..6 {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut sp = base;
            let mut zeroed = base;
            if component < 3 {
                sp.torque[component] = bad;
                zeroed.torque[component] = 0.0;
            } else {
                sp.thrust[component - 3] = bad;
                zeroed.thrust[component - 3] = 0.0;
            }
            let out = alloc.allocate(&sp);
            assert!(out.status.control_sanitized);
            assert_eq!(
                out.motors,
                alloc.allocate(&zeroed).motors,
                "component {component}"
            );
            assert!(out.status.unallocated_torque.iter().all(|v| v.is_finite()));
        }
    }
    let all_nan = ControlSetpoint {
        torque: Vec3::repeat(f32::NAN),
        thrust: Vec3::repeat(f32::NAN),
    };
    let out = alloc.allocate(&all_nan);
    assert!(out.motors.iter().all(|&m| m == 0.0));
    assert!(out.status.torque_setpoint_achieved && out.status.control_sanitized);
}

#[test]
fn extreme_finite_demands_stay_finite_and_bounded() {
    let extremes = [
        f32::MAX,
        -f32::MAX,
        1e30,
        -1e30,
        1e6,
        -1e6,
        f32::MIN_POSITIVE,
    ];
    let mut rng = Rng(99);
    for (name, g) in geometries() {
        for airmode in AIRMODES {
            let alloc = allocator(&g, airmode, true);
            for _ in 0..200 {
                let sp = ControlSetpoint {
                    torque: Vec3::new(
                        rng.pick(&extremes),
                        rng.pick(&extremes),
                        rng.pick(&extremes),
                    ),
                    thrust: Vec3::new(
                        rng.pick(&extremes),
                        rng.pick(&extremes),
                        rng.pick(&extremes),
                    ),
                };
                let out = alloc.allocate(&sp);
                assert!(
                    out.motors.iter().all(|&m| (0.0..=1.0).contains(&m)),
                    "{name} {airmode:?} {sp:?} → {:?}",
                    out.motors
                );
            }
        }
    }
}

// ---- property tests ----

#[test]
fn outputs_are_finite_and_within_limits() {
    let mut rng = Rng(1);
    for (name, g) in geometries() {
        let n = g.rotors().len();
        for airmode in AIRMODES {
            for normalize_rpy in [false, true] {
                let alloc = allocator(&g, airmode, normalize_rpy);
                for _ in 0..2000 {
                    let sp = ControlSetpoint {
                        torque: Vec3::new(
                            rng.uniform(-3.0, 3.0),
                            rng.uniform(-3.0, 3.0),
                            rng.uniform(-3.0, 3.0),
                        ),
                        thrust: Vec3::new(
                            rng.uniform(-0.2, 0.2),
                            rng.uniform(-0.2, 0.2),
                            rng.uniform(-2.0, 0.5),
                        ),
                    };
                    let out = alloc.allocate(&sp);
                    assert_eq!(out.motor_count, n);
                    for (i, &m) in out.motors.iter().enumerate() {
                        assert!(m.is_finite() && (0.0..=1.0).contains(&m), "{name}: {sp:?}");
                        if i >= n {
                            assert_eq!(m, 0.0);
                        }
                    }
                    let s = out.status;
                    assert!(s.unallocated_torque.iter().all(|v| v.is_finite()));
                    assert!(s.unallocated_thrust.iter().all(|v| v.is_finite()));
                    assert!(!s.control_sanitized);
                }
            }
        }
    }
}

#[test]
fn unsaturated_demands_are_reproduced_exactly() {
    let mut rng = Rng(2);
    for (name, g) in geometries() {
        let n = g.rotors().len();
        for airmode in AIRMODES {
            let alloc = allocator(&g, airmode, true);
            let pinv = alloc.pseudo_inverse();
            let mut checked = 0;
            for _ in 0..3000 {
                let sp = setpoint(
                    rng.uniform(-0.6, 0.6),
                    rng.uniform(-0.6, 0.6),
                    rng.uniform(-0.4, 0.4),
                    rng.uniform(0.05, 1.0),
                );
                let c = sp.to_vector();
                let mut c_no_yaw = c;
                c_no_yaw[2] = 0.0;
                let u = pinv.allocate(&c);
                let u_no_yaw = pinv.allocate(&c_no_yaw);
                let inside = |v: &ActuatorVector| (0..n).all(|i| v[i] > 0.0 && v[i] < 1.0);
                if !(inside(&u) && inside(&u_no_yaw)) {
                    continue;
                }
                checked += 1;
                let out = alloc.allocate(&sp);
                for i in 0..n {
                    assert!((out.motors[i] - u[i]).abs() < 1e-6, "{name}: motor {i}");
                }
                // E·u reproduces the demand.
                let produced = pinv.allocated_control(alloc.effectiveness(), &u);
                assert!(
                    (produced - c).abs().max() < 1e-5,
                    "{name}: {produced:?} vs {c:?}"
                );
                assert!(out.status.unallocated_torque.norm() < 1e-5);
                assert!(out.status.torque_setpoint_achieved);
                assert!(out.status.thrust_setpoint_achieved);
                assert_eq!(out.status.saturation_flags(), SaturationFlags::default());
            }
            assert!(
                checked > 300,
                "{name} {airmode:?}: only {checked} unsaturated cases"
            );
        }
    }
}

#[test]
fn airmode_disabled_yaw_never_raises_thrust() {
    let mut rng = Rng(3);
    for (name, g) in geometries() {
        let alloc = allocator(&g, Airmode::Disabled, true);
        let limits = seq::ActuatorLimits::motors(g.rotors().len());
        for _ in 0..20_000 {
            let roll = rng.uniform(-1.5, 1.5);
            let pitch = rng.uniform(-1.5, 1.5);
            let yaw = rng.uniform(-1.5, 1.5);
            let thrust = rng.uniform(0.0, 1.3);
            let with_yaw = setpoint(roll, pitch, yaw, thrust);
            let without_yaw = setpoint(roll, pitch, 0.0, thrust);
            // The desaturated (unclipped) collective: Σu never grows when yaw is added.
            let mix = alloc.pseudo_inverse().mix();
            let sum = |sp: &ControlSetpoint| {
                seq::mix(mix, &sp.to_vector(), Airmode::Disabled, &limits).sum()
            };
            assert!(
                sum(&with_yaw) <= sum(&without_yaw) + 1e-5,
                "{name}: yaw raised Σu for {with_yaw:?}"
            );
            // The allocated (clipped) upward thrust never grows either.
            let up = |sp: &ControlSetpoint| -alloc.allocate(sp).status.allocated_thrust.z;
            assert!(
                up(&with_yaw) <= up(&without_yaw) + 1e-5,
                "{name}: yaw raised the allocated thrust for {with_yaw:?}"
            );
            // And thrust is never raised above the demand.
            assert!(up(&with_yaw) <= thrust + 1e-5);
        }
    }
}

#[test]
fn airmode_rp_may_raise_thrust_but_airmode_disabled_never_does() {
    let alloc_rp = x500(Airmode::RollPitch);
    let alloc_off = x500(Airmode::Disabled);
    let sp = setpoint(0.6, 0.0, 0.0, 0.05);
    let up_rp = -alloc_rp.allocate(&sp).status.allocated_thrust.z;
    let up_off = -alloc_off.allocate(&sp).status.allocated_thrust.z;
    assert!(up_rp > 0.05 + 0.1, "airmode raises the collective: {up_rp}");
    assert!(up_off <= 0.05 + 1e-6, "no airmode: {up_off}");
}

// ---- statelessness ----

#[test]
fn allocate_is_a_pure_function_of_its_input() {
    // `allocate` borrows immutably: a shared allocator serves several threads at once.
    fn run(alloc: &ControlAllocator, inputs: &[ControlSetpoint]) -> Vec<[f32; MAX_ROTORS]> {
        inputs.iter().map(|sp| alloc.allocate(sp).motors).collect()
    }
    let mut rng = Rng(4);
    let inputs: Vec<ControlSetpoint> = (0..500)
        .map(|_| {
            setpoint(
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(0.0, 1.2),
            )
        })
        .collect();
    let alloc = x500(Airmode::RollPitch);
    let forward = run(&alloc, &inputs);
    let reversed_inputs: Vec<ControlSetpoint> = inputs.iter().rev().copied().collect();
    let mut backward = run(&alloc, &reversed_inputs);
    backward.reverse();
    assert_eq!(forward, backward, "call history must not matter");

    let (a, b) = std::thread::scope(|s| {
        let t1 = s.spawn(|| run(&alloc, &inputs));
        let t2 = s.spawn(|| run(&alloc, &inputs));
        (t1.join().unwrap(), t2.join().unwrap())
    });
    assert_eq!(a, forward);
    assert_eq!(b, forward);
    // A clone is an independent, identical allocator.
    assert_eq!(run(&alloc.clone(), &inputs), forward);
}
