use super::*;

const MS: u64 = 1_000_000;

fn varying(k: u64) -> Vec3 {
    Vec3::new(0.2 + (k % 7) as f32 * 1e-3, 0.01, 0.4)
}

/// Feeds `monitor` a sample every `period_ms` for `seconds`, each from `value(k)` (`None`:
/// no sample that step), judging it every millisecond; the first time it is unhealthy.
fn first_unhealthy(
    monitor: &mut SensorMonitor,
    period_ms: u64,
    seconds: f64,
    mut value: impl FnMut(u64) -> Option<Vec3>,
) -> Option<(u64, Unhealthy)> {
    let end = (seconds * 1000.0) as u64;
    for ms in 0..end {
        if ms % period_ms == 0
            && let Some(v) = value(ms / period_ms)
        {
            monitor.sample(ms * MS, &v);
        }
        if let Some(why) = monitor.update(ms * MS) {
            return Some((ms, why));
        }
    }
    None
}

#[test]
fn a_sensor_that_keeps_its_rate_with_changing_plausible_values_stays_healthy() {
    let mut m = SensorMonitor::new(FaultySensor::Mag, 100.0, true);
    assert_eq!(first_unhealthy(&mut m, 10, 5.0, |k| Some(varying(k))), None);
}

#[test]
fn a_silent_sensor_has_no_data_after_five_periods() {
    let mut m = SensorMonitor::new(FaultySensor::Baro, 50.0, true);
    let found = first_unhealthy(&mut m, 20, 5.0, |k| {
        (k < 50).then(|| Vec3::new(488.0 + k as f32 * 0.01, 0.0, 0.0))
    });
    let (ms, why) = found.unwrap();
    assert_eq!(why, Unhealthy::NoData);
    // The last sample at 980 ms, five periods of 20 ms later.
    assert!((1080..=1100).contains(&ms), "{ms}");
}

#[test]
fn a_sensor_that_loses_half_its_samples_has_a_low_rate_within_a_second() {
    let mut m = SensorMonitor::new(FaultySensor::Mag, 100.0, true);
    let found = first_unhealthy(&mut m, 10, 5.0, |k| k.is_multiple_of(2).then(|| varying(k)));
    assert_eq!(found.map(|f| f.1), Some(Unhealthy::LowRate));
    assert!(found.unwrap().0 <= 1000);
}

#[test]
fn a_stuck_value_is_stale_after_a_quarter_second_unless_the_check_is_off() {
    let stuck = |k: u64| Some(if k < 100 { varying(k) } else { varying(99) });
    let mut m = SensorMonitor::new(FaultySensor::Mag, 100.0, true);
    let (ms, why) = first_unhealthy(&mut m, 10, 5.0, stuck).unwrap();
    assert_eq!(why, Unhealthy::Stale);
    assert!((1240..=1270).contains(&ms), "{ms}");
    // Ideal sensors repeat themselves: no stale check for them.
    let mut ideal = SensorMonitor::new(FaultySensor::Mag, 100.0, false);
    assert_eq!(first_unhealthy(&mut ideal, 10, 5.0, stuck), None);
}

#[test]
fn implausible_samples_are_never_fused_and_a_density_of_them_is_out_of_range() {
    let mut m = SensorMonitor::new(FaultySensor::Gyro, 800.0, true);
    assert!(!m.sample(0, &Vec3::new(30.0, 0.0, 0.0)), "beyond 20 rad/s");
    assert!(!m.sample(0, &Vec3::new(f32::NAN, 0.0, 0.0)));
    assert!(m.sample(MS, &Vec3::new(0.1, 0.0, 0.0)));
    let mut m = SensorMonitor::new(FaultySensor::Mag, 100.0, true);
    let garbage = |k: u64| {
        Some(if k.is_multiple_of(4) {
            varying(k)
        } else {
            Vec3::new(3.0, -2.0, 1.0)
        })
    };
    let (ms, why) = first_unhealthy(&mut m, 10, 5.0, garbage).unwrap();
    assert_eq!(why, Unhealthy::OutOfRange);
    assert!(ms < 300, "{ms}");
    // Plausible samples bring it back once the density has drained.
    for k in 0..100 {
        m.sample((1000 + k * 10) * MS, &varying(k));
    }
    assert_eq!(m.update(2000 * MS), None);
}

#[test]
fn a_sensor_the_gate_refuses_for_a_fifth_of_a_second_is_rejected_and_one_acceptance_clears_it() {
    let mut m = SensorMonitor::new(FaultySensor::Gps, 10.0, true);
    // A lone outlier is no fault.
    m.sample(0, &Vec3::zeros());
    m.gate(0, false);
    m.gate(100 * MS, true);
    assert_eq!(m.update(100 * MS), None);
    for k in 0..=2u64 {
        let t = (200 + k * 100) * MS;
        m.sample(t, &Vec3::new(k as f32 * 0.01, 0.0, 0.0));
        m.gate(t, false);
        let status = m.update(t);
        // The third refusal in a row, 0.2 s after the first.
        assert_eq!(status == Some(Unhealthy::Rejected), k == 2, "at {k}");
    }
    m.gate(500 * MS, true);
    assert_eq!(m.update(500 * MS), None);
    // A fast sensor needs the time as well as the count.
    let mut mag = SensorMonitor::new(FaultySensor::Mag, 100.0, true);
    for k in 0..10u64 {
        mag.sample(k * 10 * MS, &Vec3::new(0.2, 0.01 * k as f32, 0.4));
        mag.gate(k * 10 * MS, false);
    }
    assert_eq!(mag.update(90 * MS), None, "ten refusals in 90 ms");
}

#[test]
fn every_sensor_is_monitored_at_its_own_rate() {
    let mut health = SensorHealth::new(SensorRates::default(), true);
    // Only the IMU speaks: after 0.2 s the others (100, 50, 10 Hz) are silent too long.
    for ms in 0..200u64 {
        for s in [FaultySensor::Gyro, FaultySensor::Accel] {
            health.monitor(s).sample(ms * MS, &varying(ms));
        }
        health.update(ms * MS);
    }
    let report = health.report();
    assert_eq!(report[FaultySensor::Gyro as usize], None);
    assert_eq!(report[FaultySensor::Mag as usize], Some(Unhealthy::NoData));
    assert_eq!(report[FaultySensor::Baro as usize], Some(Unhealthy::NoData));
    assert_eq!(
        report[FaultySensor::Gps as usize],
        None,
        "five 100 ms periods not yet over"
    );
}

/// A source that publishes an invalid sample where it has none (the built-in plant, a
/// receiver without a fix): half of them lost is a low rate within about half a second of
/// the loss's start, wherever the one-second window stands, and the rate is healthy again
/// soon after the loss ends; a receiver that has never had a fix is no data, not low rate.
#[test]
fn published_invalid_samples_are_a_low_rate_within_half_a_second_of_the_loss() {
    for start_ms in [1000u64, 1300, 1700] {
        let mut m = SensorMonitor::new(FaultySensor::Gps, 10.0, true);
        let mut rng = crate::model::rng::Rng::new(start_ms);
        let mut found = None;
        let mut cleared = None;
        for ms in (0..6000).step_by(100) {
            let lost = (start_ms..start_ms + 2000).contains(&ms) && rng.uniform() < 0.5;
            if lost {
                m.missed();
            } else {
                m.sample(ms * MS, &varying(ms / 100));
            }
            let status = m.update(ms * MS);
            if found.is_none() && status.is_some() {
                found = Some((ms - start_ms, status));
            }
            if found.is_some() && cleared.is_none() && status.is_none() {
                cleared = Some(ms);
            }
        }
        let (after, why) = found.unwrap();
        assert_eq!(why, Some(Unhealthy::LowRate), "from {start_ms}");
        assert!(after <= 800, "from {start_ms}: after {after} ms");
        assert!(
            cleared.is_some_and(|c| c <= start_ms + 2000 + 2100),
            "{cleared:?}"
        );
    }
    let mut never = SensorMonitor::new(FaultySensor::Gps, 10.0, true);
    for ms in (0..400).step_by(100) {
        never.missed();
        assert_ne!(never.update(ms * MS), Some(Unhealthy::LowRate));
    }
}

/// A half-second loss of half the samples (a half-second `intermittent` fault): a 10 Hz
/// GPS is flagged exactly when two or more of its five fixes were lost (one lost fix is no
/// fault), within the half second; a 50 Hz barometer nearly always.
#[test]
fn a_half_second_loss_is_a_low_rate_from_the_second_lost_fix_and_one_lost_fix_is_not() {
    let run = |rate_hz: u64, seed: u64| {
        let period_ms = 1000 / rate_hz;
        let mut m = SensorMonitor::new(FaultySensor::Gps, rate_hz as f32, true);
        let mut rng = crate::model::rng::Rng::new(seed);
        let (mut lost, mut found) = (0, None);
        for ms in (0..4000).step_by(period_ms as usize) {
            if (2000..2500).contains(&ms) && rng.uniform() < 0.5 {
                lost += 1;
                m.missed();
            } else {
                m.sample(ms * MS, &varying(ms / period_ms));
            }
            if found.is_none() && m.update(ms * MS) == Some(Unhealthy::LowRate) {
                found = Some(ms);
            }
        }
        (lost, found)
    };
    let mut gps_flagged = 0;
    for seed in 1..=200 {
        let (lost, found) = run(10, seed);
        assert_eq!(
            found.is_some(),
            lost >= 2,
            "seed {seed}: {lost} lost, {found:?}"
        );
        if let Some(ms) = found {
            gps_flagged += 1;
            assert!((2000..2500).contains(&ms), "seed {seed}: at {ms} ms");
        }
    }
    // 26 of the 32 equally likely patterns of five fixes lose two or more: 81 %.
    assert!((140..=185).contains(&gps_flagged), "{gps_flagged} of 200");
    let baro_flagged = (1..=200).filter(|&seed| run(50, seed).1.is_some()).count();
    assert!(baro_flagged >= 190, "{baro_flagged} of 200");
}
