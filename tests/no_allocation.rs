//! No step function allocates: a counting global allocator watches every law update and every
//! stage step of a whole flight (the in-process reference calls them all).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static WATCHING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: defers to the system allocator; only counts calls made while watching.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if WATCHING.with(Cell::get) {
            ALLOCATIONS.with(|c| c.set(c.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if WATCHING.with(Cell::get) {
            ALLOCATIONS.with(|c| c.set(c.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> u64 {
    ALLOCATIONS.with(|c| c.set(0));
    WATCHING.with(|w| w.set(true));
    f();
    WATCHING.with(|w| w.set(false));
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn a_whole_flight_of_stage_steps_allocates_nothing() {
    // With each mission setpoint generation: "px4" (the default), "v1.6.5" and "step".
    // And the EKF as the estimator (with the default trajectory).
    use rtflight_laws::estimation::EstimatorFilter;
    let runs = rtflight_laws::stages::position::MissionTrajectory::ALL
        .map(|t| (t, EstimatorFilter::Complementary))
        .into_iter()
        .chain([(Default::default(), EstimatorFilter::Ekf)]);
    for (trajectory, filter) in runs {
        let mut config = common::default_config();
        config.position.trajectory = trajectory;
        config.estimator.filter = filter;
        let mission = common::mission("survey");
        let params = config.stack_params(&mission.into()).unwrap();
        let mut sim = rtflight_laws::sim::ReferenceSim::new(&params).unwrap();
        // The whole mission: takeoff, saturated manoeuvres, landing, disarm.
        let n = allocations_during(|| {
            // 95 s: the EKF's GPS health time (10 s) delays its takeoff.
            for _ in 0..800 * 95 {
                sim.step();
            }
        });
        assert!(
            sim.status().is_some_and(|s| s.mission_completed),
            "{trajectory} {filter}: the flight did not exercise every phase"
        );
        assert_eq!(
            n, 0,
            "{trajectory} {filter}: {n} allocations in step functions"
        );
    }
}

#[test]
fn the_counter_sees_allocations() {
    let n = allocations_during(|| {
        let v: Vec<u64> = (0..100).collect();
        std::hint::black_box(v);
    });
    assert!(n >= 1);
}

#[test]
fn recording_latency_and_encoding_snapshots_allocate_nothing_after_warm_up() {
    use rtflight_laws::schedule::Role;
    use rtflight_runtime::telemetry::LoopMetrics;
    let mut metrics = LoopMetrics::new(1_250_000, &["imu", "baro"], true, true);
    // As TelemetryOutput does at start-up: grow the serializer's scratch buffer to its widest.
    let mut serializer = hdrhistogram::serialization::V2Serializer::new();
    let mut widest: rtflight_runtime::telemetry::LoopHistogram =
        rtflight_runtime::telemetry::new_histogram();
    widest.saturating_record(rtflight_runtime::telemetry::HIGHEST_NS);
    hdrhistogram::serialization::Serializer::serialize(
        &mut serializer,
        &widest,
        &mut std::io::sink(),
    )
    .unwrap();
    let mut buffer = Vec::with_capacity(1 << 18);
    let fill = |m: &mut LoopMetrics, base: u64| {
        for i in 0..10_000u64 {
            let t = base + i * 1_250_000;
            m.record_step(t, t + 20_000 + i % 97);
            m.record_hop(0, t, t + 5_000 + i % 13);
            m.record_age(1, t, t + 40_000);
            m.record_wake(t, t + 30_000);
            m.record_chain(&[10_000, 20_000, 30_000, 40_000 + (i % 7) as u32]);
        }
    };
    fill(&mut metrics, 0);
    metrics
        .encode(Role::Actuator, &mut serializer, &mut buffer)
        .unwrap();
    // Time goes on where the warm-up stopped.
    let recording = allocations_during(|| fill(&mut metrics, 10_000 * 1_250_000));
    let encoding = allocations_during(|| {
        metrics
            .encode(Role::Actuator, &mut serializer, &mut buffer)
            .unwrap()
    });
    assert_eq!(
        (recording, encoding),
        (0, 0),
        "allocations while (recording, encoding); snapshot {} bytes",
        buffer.len()
    );
}

#[test]
fn the_jerk_limited_planner_allocates_nothing() {
    use rtflight_laws::math::Vec3;
    use rtflight_laws::trajectory::{PositionSmoothing, PositionSmoothingParams};
    let mut planner = PositionSmoothing::new(PositionSmoothingParams {
        max_jerk: 4.0,
        max_acceleration: Vec3::new(3.0, 3.0, 4.0),
        max_velocity: Vec3::new(12.0, 12.0, 3.0),
        max_allowed_horizontal_error: 2.0,
        vertical_acceptance_radius: 0.8,
        cruise_speed: 5.0,
        horizontal_trajectory_gain: 0.5,
        target_acceptance_radius: 2.0,
    });
    let waypoints = [
        Vec3::zeros(),
        Vec3::new(20.0, 0.0, -5.0),
        Vec3::new(20.0, 20.0, -5.0),
    ];
    let mut position = Vec3::zeros();
    let n = allocations_during(|| {
        for _ in 0..2000 {
            position = planner
                .generate_setpoints(position, &waypoints, Vec3::zeros(), 0.01, false)
                .position;
        }
    });
    assert!((position - waypoints[1]).norm() < 5.0, "{position:?}");
    assert_eq!(n, 0, "{n} allocations in the planner");
}
