use super::*;
use crate::model::rng::Rng;

const PERIOD_NS: u64 = 1_250_000;

/// Three IMUs at a slow roll: each its own bias and white noise (the plant's sizes).
fn three(k: u64, rng: &mut Rng) -> [ImuSample; MAX_IMUS] {
    let t = k as f32 * 1.25e-3;
    let rate = Vec3::new(0.2 * (t * 2.0).sin(), 0.1, -0.05);
    let force = Vec3::new(0.3 * t.cos(), 0.0, -9.81);
    let biases = [
        (
            Vec3::new(0.003, -0.002, 0.004),
            Vec3::new(0.12, -0.08, 0.15),
        ),
        (Vec3::new(-0.002, 0.001, 0.003), Vec3::new(-0.1, 0.05, 0.1)),
        (Vec3::new(0.001, 0.002, -0.003), Vec3::new(0.05, 0.1, -0.12)),
    ];
    biases.map(|(gb, ab)| {
        let mut n = |s: f64| {
            Vec3::new(
                rng.gaussian(s) as f32,
                rng.gaussian(s) as f32,
                rng.gaussian(s) as f32,
            )
        };
        ImuSample {
            gyro: rate + gb + n(0.005),
            accel: force + ab + n(0.03),
        }
    })
}

fn vote() -> ImuVote {
    ImuVote::new(SensorRates::default(), true)
}

/// Runs `steps` samples from step `from`, `fault` changing the samples first; returns the
/// voted samples and the truthful primary's.
fn run(
    v: &mut ImuVote,
    from: u64,
    steps: u64,
    imus: u8,
    rng: &mut Rng,
    mut fault: impl FnMut(u64, &mut [ImuSample; MAX_IMUS]),
) -> Vec<(ImuSample, [ImuSample; MAX_IMUS])> {
    (from..from + steps)
        .map(|k| {
            let truth = three(k, rng);
            let mut s = truth;
            fault(k, &mut s);
            let set = ImuSet::new(s, imus).expect("a count in range");
            (v.select(k * PERIOD_NS, &set), truth)
        })
        .collect()
}

#[test]
fn healthy_imus_keep_the_primary_and_report_no_inconsistency() {
    let mut v = vote();
    let mut rng = Rng::new(1);
    let out = run(&mut v, 0, 8000, 3, &mut rng, |_, _| {});
    assert!(out.iter().all(|(got, truth)| *got == truth[0]));
    assert_eq!((v.gyro.selected(), v.accel.selected()), (0, 0));
    assert_eq!((v.gyro.switches(), v.accel.switches()), (0, 0));
    assert!(!v.gyro.failover() && !v.accel.failover());
    // Biases a few mrad/s and a tenth of m/s² apart: far inside PX4's limits.
    assert!(
        v.gyro
            .inconsistency()
            .iter()
            .all(|d| *d < 0.2 * COM_ARM_IMU_GYR)
    );
    assert!(
        v.accel
            .inconsistency()
            .iter()
            .all(|d| *d < 0.6 * COM_ARM_IMU_ACC)
    );
}

#[test]
fn one_imu_is_passed_through_untouched() {
    let mut v = vote();
    let mut rng = Rng::new(2);
    let out = run(&mut v, 0, 800, 1, &mut rng, |_, s| {
        s[0].gyro = Vec3::repeat(f32::NAN)
    });
    assert!(out.iter().all(|(got, _)| got.gyro.x.is_nan()));
    assert!(!v.gyro.failover());
}

/// Each failure of the primary gyro, and when the vote has left it (in samples after the
/// fault's start): never is a faulted sample of the primary passed on after that.
#[test]
fn every_failure_of_the_primary_gyro_fails_over_to_the_second() {
    let start = 4000;
    let cases: [(&str, u64); 5] = [
        ("off", 6),          // no data after 5 periods
        ("garbage", 0),      // out of the median's reach at the first sample
        ("wrong", 80),       // +0.37 rad/s: the filtered distance passes 0.25 in ~56 ms
        ("stuck", 210),      // the same bits for 0.25 s (or far from the median before)
        ("intermittent", 6), // half the samples NaN: low rate after a window at most
    ];
    for (name, within) in cases {
        let mut v = vote();
        let mut rng = Rng::new(3);
        let mut garbage = Rng::new(9);
        let mut held = None;
        run(&mut v, 0, start, 3, &mut rng, |_, _| {});
        let out = run(&mut v, start, 2000, 3, &mut rng, |k, s| {
            let g = &mut s[0].gyro;
            match name {
                "off" => *g = Vec3::repeat(f32::NAN),
                "garbage" => {
                    *g = Vec3::new(
                        (garbage.uniform() * 70.0 - 35.0) as f32,
                        (garbage.uniform() * 70.0 - 35.0) as f32,
                        (garbage.uniform() * 70.0 - 35.0) as f32,
                    )
                }
                "wrong" => *g += Vec3::new(0.3, -0.2, 0.1),
                "stuck" => *g = *held.get_or_insert(*g),
                _ if k % 2 == 0 => *g = Vec3::repeat(f32::NAN),
                _ => {}
            }
        });
        let first_other = out
            .iter()
            .position(|(got, truth)| got.gyro == truth[1].gyro)
            .unwrap_or_else(|| panic!("{name}: never left the primary"));
        // A NaN half of `intermittent` is no sample: the vote leaves at the first.
        assert!(
            first_other as u64 <= within.max(1),
            "{name}: after {first_other} samples"
        );
        assert!(
            out[first_other..]
                .iter()
                .all(|(got, truth)| got.gyro == truth[1].gyro),
            "{name}: went back or on"
        );
        assert_eq!(v.gyro.selected(), 1, "{name}");
        assert_eq!(
            v.accel.selected(),
            0,
            "{name}: the accelerometer is another vote"
        );
        assert!(v.gyro.failover(), "{name}");
        assert!(v.gyro.health()[0].is_some(), "{name}");
        assert!(v.gyro.health()[1..].iter().all(Option::is_none), "{name}");
    }
}

#[test]
fn a_wrong_accelerometer_is_found_by_its_distance_from_the_median() {
    let mut v = vote();
    let mut rng = Rng::new(4);
    run(&mut v, 0, 2000, 3, &mut rng, |_, _| {});
    // The second (not the one flown on) reads 1.5, −1, 2 m/s² off.
    run(&mut v, 2000, 400, 3, &mut rng, |_, s| {
        s[1].accel += Vec3::new(1.5, -1.0, 2.0);
    });
    assert_eq!(v.accel.health()[1], Some(Unhealthy::Inconsistent));
    assert_eq!(v.accel.selected(), 0, "the primary is fine: no switch");
    assert!(v.accel.failover());
    assert!(v.accel.inconsistency()[1] > COM_ARM_IMU_ACC);
    // Healed: consistent again once its filtered distance is under half the limit, healthy
    // RECOVERY_S later; the vote never moved, and the failover is over.
    run(&mut v, 2400, 400, 3, &mut rng, |_, _| {});
    assert_eq!(
        v.accel.health()[1],
        Some(Unhealthy::Inconsistent),
        "recovering"
    );
    run(&mut v, 2800, 800, 3, &mut rng, |_, _| {});
    assert_eq!(v.accel.health()[1], None);
    assert!(!v.accel.failover());
}

#[test]
fn the_vote_does_not_switch_back_when_the_old_primary_recovers() {
    let mut v = vote();
    let mut rng = Rng::new(5);
    run(&mut v, 0, 1000, 3, &mut rng, |_, _| {});
    run(&mut v, 1000, 100, 3, &mut rng, |_, s| {
        s[0].gyro = Vec3::repeat(f32::NAN)
    });
    assert_eq!(v.gyro.selected(), 1);
    let out = run(&mut v, 1100, 2000, 3, &mut rng, |_, _| {});
    assert!(out.iter().all(|(got, truth)| got.gyro == truth[1].gyro));
    assert_eq!(v.gyro.switches(), 1);
    assert_eq!(v.gyro.health()[0], None, "healthy again, and not flown on");
}

#[test]
fn two_imus_drop_a_dead_one_but_cannot_say_which_of_two_disagreeing_is_wrong() {
    let mut v = vote();
    let mut rng = Rng::new(6);
    run(&mut v, 0, 1000, 2, &mut rng, |_, _| {});
    let out = run(&mut v, 1000, 400, 2, &mut rng, |_, s| {
        s[0].gyro += Vec3::new(0.3, -0.2, 0.1);
    });
    assert!(out.iter().all(|(got, truth)| got.gyro != truth[1].gyro));
    assert_eq!(v.gyro.selected(), 0);
    assert!(v.gyro.inconsistency()[0] > COM_ARM_IMU_GYR, "reported");
    let mut v = vote();
    run(&mut v, 0, 1000, 2, &mut rng, |_, _| {});
    run(&mut v, 1000, 20, 2, &mut rng, |_, s| {
        s[0].gyro = Vec3::repeat(f32::NAN)
    });
    assert_eq!(v.gyro.selected(), 1, "a dead one is dropped");
}

#[test]
fn when_every_instance_fails_the_vote_stays_and_passes_the_sample_on() {
    let mut v = vote();
    let mut rng = Rng::new(7);
    run(&mut v, 0, 1000, 3, &mut rng, |_, _| {});
    let out = run(&mut v, 1000, 50, 3, &mut rng, |_, s| {
        for imu in s.iter_mut() {
            imu.gyro = Vec3::repeat(f32::NAN);
        }
    });
    assert!(out.iter().all(|(got, _)| got.gyro.x.is_nan()));
    assert!(v.gyro.health().iter().all(Option::is_some));
}

#[test]
fn the_median_takes_the_middle_of_three_per_axis() {
    let m = median(
        &[
            Vec3::new(1.0, 9.0, -1.0),
            Vec3::new(2.0, 0.0, 5.0),
            Vec3::new(30.0, 1.0, 0.0),
        ],
        &[true; 3],
    );
    assert_eq!(m, Vec3::new(2.0, 1.0, 0.0));
    let two_usable = median(
        &[
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::repeat(f32::NAN),
            Vec3::new(3.0, 0.0, 0.0),
        ],
        &[true, false, true],
    );
    assert_eq!(two_usable, Vec3::new(2.0, 0.0, 0.0));
}

#[test]
fn an_instance_failing_on_and_off_is_one_failover_until_it_has_been_healthy_a_second() {
    let mut v = vote();
    let mut rng = Rng::new(8);
    run(&mut v, 0, 1000, 3, &mut rng, |_, _| {});
    // `slow`: one sample in ten, the others NaN, for two seconds.
    let mut failover = Vec::new();
    for k in 1001..1000 + 1600 {
        run(&mut v, k, 1, 3, &mut rng, |k, s| {
            if k % 10 != 0 {
                s[0].gyro = Vec3::repeat(f32::NAN);
            }
        });
        failover.push(v.gyro.failover());
    }
    assert!(failover.iter().all(|f| *f), "one failover, held");
    let after: Vec<bool> = (2600..2600 + 4000)
        .map(|k| {
            run(&mut v, k, 1, 3, &mut rng, |_, _| {});
            v.gyro.failover()
        })
        .collect();
    // Healthy a second after its last fault: the last NaN, or the low rate its monitor
    // finds over the one-second window that held the fault's end.
    let cleared = after.iter().position(|f| !f).expect("healthy again");
    assert!(
        (799..=2 * 800 + 800).contains(&cleared),
        "after {cleared} samples"
    );
    assert!(after[cleared..].iter().all(|f| !f));
    assert_eq!(v.gyro.switches(), 1);
}
