use super::*;

const MS: u64 = 1_000_000;
const US: u64 = 1_000;

#[test]
fn synthetic_periods_give_signed_jitter() {
    let mut m = LoopMetrics::new(MS, &[], false, true);
    // Starts at 0, 1.0 ms, 2.3 ms (0.3 late), 2.9 ms (0.4 early), 3.9 ms.
    for (start, end) in [
        (0, 100 * US),
        (MS, MS + 100 * US),
        (2300 * US, 2400 * US),
        (2900 * US, 3000 * US),
        (3900 * US, 4000 * US),
    ] {
        m.record_step(start, end);
    }
    assert_eq!(m.jitter_late.len(), 3); // 0, 0.3 ms, 0
    assert_eq!(m.jitter_early.len(), 1);
    assert!(m.jitter_late.equivalent(m.jitter_late.max(), 300 * US));
    assert!(m.jitter_early.equivalent(m.jitter_early.max(), 400 * US));
    assert_eq!(m.compute.len(), 5);
    assert!(
        m.compute
            .equivalent(m.compute.value_at_quantile(0.5), 100 * US)
    );
    assert_eq!(m.overruns, 0);
}

#[test]
fn a_deliberately_slow_step_counts_as_an_overrun() {
    let mut m = LoopMetrics::new(MS, &[], false, true);
    assert!(!m.record_step(0, 900 * US));
    assert!(m.record_step(MS, MS + 1500 * US));
    assert_eq!(m.overruns, 1);
}

#[test]
fn the_longest_run_of_overruns_in_a_row_is_kept_after_it_ends() {
    let mut m = LoopMetrics::new(MS, &[], false, true);
    // slow, fast, slow ×3, fast, slow ×2: three in a row at most.
    for (i, slow) in [true, false, true, true, true, false, true, true]
        .into_iter()
        .enumerate()
    {
        let start = i as u64 * 2 * MS;
        m.record_step(start, start + if slow { 1500 * US } else { 500 * US });
    }
    assert_eq!(m.overruns, 6);
    assert_eq!(m.max_consecutive_overruns, 3);
    let mut out = Vec::new();
    m.encode(Role::Mixer, &mut V2Serializer::new(), &mut out)
        .unwrap();
    assert_eq!(decode(&out).unwrap().max_consecutive_overruns, 3);
}

#[test]
fn lockstep_records_no_period_jitter() {
    let mut m = LoopMetrics::new(MS, &[], false, false);
    m.record_step(0, 10);
    m.record_step(50 * MS, 50 * MS + 10);
    assert_eq!(m.jitter_late.len() + m.jitter_early.len(), 0);
    assert_eq!(m.compute.len(), 2);
}

#[test]
fn timer_wake_lateness_and_missed_deadlines() {
    let mut m = LoopMetrics::new(1250 * US, &[], false, true);
    m.record_wake(10 * MS, 10 * MS + 60 * US);
    // 3 ms late at a 1.25 ms period: two whole periods missed.
    m.record_wake(20 * MS, 20 * MS + 3 * MS);
    m.record_wake(30 * MS, 30 * MS - 5 * US);
    assert_eq!(m.jitter_late.len(), 2);
    assert!(m.jitter_late.equivalent(m.jitter_late.min(), 60 * US));
    assert_eq!(m.jitter_early.len(), 1);
    assert_eq!(m.missed_deadlines, 2);
}

#[test]
fn hop_age_and_chain_arithmetic() {
    let mut m = LoopMetrics::new(MS, &["imu", "baro"], true, true);
    m.record_hop(0, 1_000_000, 1_004_000);
    m.record_hop(1, 1_000_000, 1_000_500);
    m.record_hop(7, 0, 1); // unknown input: ignored
    m.record_age(0, 1_000_000, 1_010_000);
    assert!(m.hops[0].1.equivalent(m.hops[0].1.max(), 4 * US));
    assert!(m.hops[1].1.equivalent(m.hops[1].1.max(), 500));
    assert!(m.ages[0].1.equivalent(m.ages[0].1.max(), 10 * US));
    // estimator +10 µs, attitude +25 µs, mixer +31 µs, actuator +40 µs after the IMU sample.
    m.record_chain(&[10_000, 25_000, 31_000, 40_000]);
    let expect = [40_000, 10_000, 15_000, 6_000, 9_000];
    for (h, e) in m.chain.iter().zip(expect) {
        assert!(h.equivalent(h.max(), e), "{} vs {e}", h.max());
    }
    // A chain with a missing stage (0) is not recorded.
    m.record_chain(&[10_000, 0, 31_000, 40_000]);
    assert_eq!(m.chain[0].len(), 1);
}

#[test]
fn encode_decode_round_trip_keeps_every_count() {
    let mut m = LoopMetrics::new(MS, &["imu"], true, true);
    for i in 0..1000u64 {
        m.record_step(i * MS + i % 7 * US, i * MS + 50 * US + i);
        m.record_hop(0, i * MS, i * MS + 3 * US + i);
    }
    m.record_chain(&[1_000, 2_000, 3_000, 4_000]);
    m.stale_inputs = 3;
    m.failed_sends = 5;
    m.dropped_rows = 7;
    let mut out = Vec::new();
    m.encode(Role::Attitude, &mut V2Serializer::new(), &mut out)
        .unwrap();
    let t = decode(&out).unwrap();
    assert_eq!(t.role, Role::Attitude);
    assert_eq!(t.stale_inputs, 3);
    assert_eq!(t.failed_sends, 5);
    assert_eq!(t.dropped_rows, 7);
    assert_eq!(t.steps, 1000);
    for (name, h) in m.named() {
        let d = t.get(name).unwrap();
        // The decoded u64 histogram holds what the process's u32 one counted, bucket by bucket.
        assert_eq!(d.len(), h.len(), "{name}");
        for v in h.iter_recorded() {
            assert_eq!(
                d.count_at(v.value_iterated_to()),
                u64::from(v.count_at_value()),
                "{name}"
            );
        }
    }
    assert!(decode(&out[..out.len() - 3]).is_err());
    assert!(decode(b"nope").is_err());
}

#[test]
fn recording_does_not_allocate_after_construction() {
    // The histograms are fixed-size: recording is an index computation and an add.
    let mut m = LoopMetrics::new(MS, &["imu"], true, true);
    let cap_before = m.compute.distinct_values();
    for v in [1, 10, 1_000, 1_000_000, 59_000_000_000, u64::MAX] {
        m.compute.saturating_record(v);
    }
    assert_eq!(m.compute.distinct_values(), cap_before);
    assert_eq!(m.compute.max(), m.compute.highest_equivalent(HIGHEST_NS));
}

/// A snapshot encoded a histogram per call is the snapshot encoded at once, it starts once
/// a period and not before, and no call encodes more than one histogram.
#[test]
fn a_snapshot_encoded_piece_by_piece_is_the_whole_snapshot() {
    let mut m = LoopMetrics::new(MS, &["imu", "baro"], true, true).with_extra(&["extra.one"]);
    for i in 0..500u64 {
        m.record_step(i * MS, i * MS + 40 * US + i);
        m.record_hop(1, i * MS, i * MS + 9 * US);
        m.record_age(0, i * MS, i * MS + 2 * US);
        m.record_chain(&[1_000, 2_000, 3_000, 4_000]);
    }
    m.stale_inputs = 2;
    let mut whole = Vec::new();
    m.encode(Role::Actuator, &mut V2Serializer::new(), &mut whole)
        .unwrap();
    let named: Vec<&str> = m.named().into_iter().map(|(n, _)| n).collect();
    let at: Vec<&str> = (0..m.histogram_count())
        .map(|i| m.histogram_at(i).unwrap().0)
        .collect();
    assert_eq!(at, named);
    assert!(m.histogram_at(m.histogram_count()).is_none());

    let mut encoder = SnapshotEncoder::new(Role::Actuator);
    let start = TELEMETRY_PERIOD_NS;
    let mut calls = 0;
    let pieces = loop {
        calls += 1;
        if let Some(bytes) = encoder.advance(&m, start + calls) {
            break bytes.to_vec();
        }
        assert!(calls < 1000);
    };
    assert_eq!(calls as usize, m.histogram_count());
    assert_eq!(pieces, whole);
    // The next one is due a period after the first started.
    assert!(
        encoder
            .advance(&m, start + TELEMETRY_PERIOD_NS - 1)
            .is_none()
    );
    assert!(
        encoder
            .advance(&m, start + 2 * TELEMETRY_PERIOD_NS)
            .is_none()
    );
    // At shutdown, whole at once.
    assert_eq!(encoder.encode_now(&m).unwrap(), whole.as_slice());
}

/// Fills every bucket of `h` between `from_ns` and `to_ns` with `count` (denser than any
/// real distribution: each bucket holds what a flight's busiest one would).
fn fill(h: &mut LoopHistogram, from_ns: u64, to_ns: u64, count: u64) {
    let mut v = from_ns;
    let count = u32::try_from(count).unwrap();
    while v <= to_ns {
        h.record_n(v, count).unwrap();
        v = h.next_non_equivalent(v);
    }
}

/// A snapshot of a process with more inputs than any stage has, after an hour at 800 Hz
/// with every bucket of a wide latency range filled, fits its shared-memory slot with room
/// to spare: what `TelemetryOutput` publishes does not outgrow it.
#[test]
fn an_hour_of_the_busiest_process_fits_the_telemetry_slot() {
    let inputs = ["a", "b", "c", "d", "e", "f", "g", "h", "i", "j"];
    let mut m = LoopMetrics::new(1250 * US, &inputs, true, true).with_extra(&["x", "y", "z"]);
    let hour = 800 * 3600;
    fill(&mut m.jitter_late, 100, MS, hour / 1000);
    fill(&mut m.jitter_early, 100, MS, hour / 1000);
    fill(&mut m.compute, US, 200 * US, hour / 500);
    for (_, h) in m.hops.iter_mut().chain(m.extra.iter_mut()) {
        fill(h, US, 500 * US, hour / 700);
    }
    for (_, h) in &mut m.ages {
        // A 10 Hz topic's age spreads over its period.
        fill(h, US, 100 * MS, hour / 1500);
    }
    for h in &mut m.chain {
        fill(h, 5 * US, 2 * MS, hour / 900);
    }
    let mut out = Vec::new();
    m.encode(Role::Estimator, &mut V2Serializer::new(), &mut out)
        .unwrap();
    assert!(
        out.len() < rtflight_msg::MAX_TELEMETRY_BYTES * 3 / 4,
        "{} bytes for {} histograms",
        out.len(),
        m.histogram_count()
    );
    assert_eq!(decode(&out).unwrap().histograms.len(), m.histogram_count());
}
