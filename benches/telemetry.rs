//! What a telemetry snapshot costs the loop that takes it: encoding an actuator's histograms
//! (the largest set: hops, ages and the end-to-end chain) after a minute of 400 Hz steps,
//! against recording one step's figures (criterion; compare within one run).

use criterion::{Criterion, criterion_group, criterion_main};
use hdrhistogram::serialization::V2Serializer;
use rtflight_laws::schedule::Role;
use rtflight_runtime::telemetry::LoopMetrics;
use std::hint::black_box;

const PERIOD_NS: u64 = 2_500_000;

/// An actuator's metrics with a minute of noisy samples in them.
fn filled() -> LoopMetrics {
    let mut m = LoopMetrics::new(PERIOD_NS, &["motor_commands", "vehicle_status"], true, true);
    let mut t = 0u64;
    for i in 0..24_000u64 {
        let jitter = (i * 7919) % 40_000;
        t += PERIOD_NS + jitter;
        m.record_wake(t - jitter, t);
        m.record_step(t, t + 5_000 + (i * 31) % 20_000);
        m.record_hop(0, t - 30_000 - jitter, t);
        m.record_hop(1, t - 80_000 - jitter, t);
        m.record_age(0, t - 40_000, t);
        m.record_age(1, t - 900_000, t);
        m.record_chain(&[
            (20_000 + jitter) as u32,
            (30_000 + jitter) as u32,
            40_000,
            50_000,
        ]);
    }
    m
}

fn snapshot(c: &mut Criterion) {
    let m = filled();
    let mut serializer = V2Serializer::new();
    let mut out = Vec::with_capacity(256 * 1024);
    c.bench_function(
        "telemetry snapshot encode (actuator, 1 min of steps)",
        |b| {
            b.iter(|| {
                m.encode(Role::Actuator, &mut serializer, &mut out)
                    .map_err(|e| e.to_string())
                    .unwrap_or_default();
                black_box(out.len())
            })
        },
    );
    let mut m = filled();
    let mut t = 100_000_000_000u64;
    c.bench_function("one step's recording (the baseline)", |b| {
        b.iter(|| {
            t += PERIOD_NS;
            m.record_wake(t, t + 3_000);
            m.record_step(t, t + 8_000);
            m.record_hop(0, t - 30_000, t);
            m.record_age(0, t - 40_000, t);
            m.record_chain(&[20_000, 30_000, 40_000, 50_000]);
        })
    });
}

criterion_group!(benches, snapshot);
criterion_main!(benches);
