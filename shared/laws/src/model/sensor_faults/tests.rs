use super::*;
use crate::model::sensors::{BaroSample, ImuSample, ImuSet, MagSample};

const HOME: (f64, f64) = (47.397_742, 8.545_594);

/// The readings of step `k`: every sensor due, each value a function of `k` so that a
/// sample says which step it came from.
fn readings(k: u64) -> SensorReadings {
    let x = k as f32;
    SensorReadings {
        imu: ImuSet::single(ImuSample {
            gyro: Vec3::new(x, 0.0, 0.0),
            accel: Vec3::new(0.0, 0.0, -9.8 + x * 1e-3),
        }),
        baro: Some(BaroSample {
            altitude: 488.0 + x,
        }),
        mag: Some(MagSample {
            field: Vec3::new(0.2, 0.01 * x, 0.4),
        }),
        gps: Some(GpsSample {
            lat: HOME.0 + f64::from(x) * 1e-6,
            lon: HOME.1,
            alt: 488.0,
            vel_ned: Vec3::zeros(),
            eph: 0.5,
            epv: 0.8,
            s_variance: 0.2,
            fix_3d: true,
        }),
    }
}

fn injector(sensor: FaultySensor, failure: Failure, start: u64, duration: u64) -> SensorFaults {
    let plan = FaultPlan::new(&[PlannedFault {
        sensor,
        instance: 0,
        failure,
        start_step: start,
        duration_steps: duration,
    }])
    .unwrap();
    SensorFaults::new(plan, 7, HOME)
}

/// Runs `faults` over steps `0..n`, returning what each step published.
fn run(faults: &mut SensorFaults, n: u64) -> Vec<SensorReadings> {
    (0..n)
        .map(|k| {
            let mut r = readings(k);
            faults.apply(k, &mut r);
            r
        })
        .collect()
}

#[test]
fn names_and_mavlink_numbers_are_px4s() {
    assert_eq!(FaultySensor::from_name("gps"), Some(FaultySensor::Gps));
    assert_eq!(FaultySensor::try_from(3), Ok(FaultySensor::Baro));
    assert!(
        FaultySensor::try_from(5).is_err(),
        "optical flow: no such sensor here"
    );
    assert_eq!(
        Failure::from_name("intermittent"),
        Some(Failure::Intermittent)
    );
    assert_eq!(Failure::try_from(2), Ok(Failure::Stuck));
    assert!(Failure::try_from(8).is_err());
    for f in Failure::ALL {
        assert_eq!(Failure::from_name(f.name()), Some(f));
    }
}

#[test]
fn without_a_fault_every_sample_passes_unchanged() {
    let mut faults = SensorFaults::new(FaultPlan::default(), 7, HOME);
    for (k, r) in run(&mut faults, 50).into_iter().enumerate() {
        assert_eq!(r, readings(k as u64));
    }
    assert_eq!(faults.active(), [Failure::Ok; 5]);
}

#[test]
fn off_publishes_nothing_for_its_duration_then_the_truth_again() {
    let mut faults = injector(FaultySensor::Baro, Failure::Off, 10, 5);
    let out = run(&mut faults, 20);
    for (k, r) in out.iter().enumerate() {
        let off = (10..15).contains(&k);
        assert_eq!(r.baro.unwrap().altitude.is_nan(), off, "step {k}");
        assert_eq!(r.mag, readings(k as u64).mag, "other sensors untouched");
    }
    assert_eq!(faults.active()[FaultySensor::Baro as usize], Failure::Ok);
}

#[test]
fn an_imu_half_that_is_off_reads_nan_and_the_other_half_is_untouched() {
    let mut faults = injector(FaultySensor::Gyro, Failure::Off, 0, 0);
    let r = run(&mut faults, 3).pop().unwrap();
    assert!(r.imu.primary().gyro.iter().all(|v| v.is_nan()));
    assert_eq!(r.imu.primary().accel, readings(2).imu.primary().accel);
    assert_eq!(faults.active()[FaultySensor::Gyro as usize], Failure::Off);
}

#[test]
fn a_fault_on_one_imu_instance_leaves_the_others_and_instance_zero_takes_every_one() {
    let three = |k: u64| {
        let mut r = readings(k);
        let p = r.imu.primary();
        let other = |d: f32| ImuSample {
            gyro: p.gyro + Vec3::repeat(d),
            accel: p.accel,
        };
        r.imu = ImuSet::new([p, other(0.01), other(0.02)], 3).unwrap();
        r
    };
    let plan = FaultPlan::new(&[PlannedFault {
        sensor: FaultySensor::Gyro,
        instance: 2,
        failure: Failure::Off,
        start_step: 5,
        duration_steps: 5,
    }])
    .unwrap();
    let mut faults = SensorFaults::new(plan, 7, HOME);
    for k in 0..20 {
        let mut r = three(k);
        faults.apply(k, &mut r);
        let clean = three(k);
        let off = (5..10).contains(&k);
        assert_eq!(r.imu.samples()[1].gyro.x.is_nan(), off, "step {k}");
        assert_eq!(r.imu.samples()[0], clean.imu.samples()[0]);
        assert_eq!(r.imu.samples()[2], clean.imu.samples()[2]);
        assert_eq!(r.imu.samples()[1].accel, clean.imu.samples()[1].accel);
        let active = faults.active()[FaultySensor::Gyro as usize];
        assert_eq!(active == Failure::Off, off, "step {k}");
    }
    // Instance 0: every IMU; an instance the vehicle lacks (4), none; the GPS has one.
    faults.inject(FaultySensor::Accel, 0, Failure::Off, 20, 0);
    faults.inject(FaultySensor::Gps, 2, Failure::Off, 20, 0);
    let mut r = three(20);
    faults.apply(20, &mut r);
    assert!(r.imu.samples().iter().all(|s| s.accel.x.is_nan()));
    assert_eq!(r.gps, three(20).gps, "the GPS has no second instance");
    faults.inject(FaultySensor::Accel, 0, Failure::Ok, 21, 0);
    faults.inject(FaultySensor::Gyro, 4, Failure::Off, 21, 0);
    let mut r = three(21);
    faults.apply(21, &mut r);
    assert_eq!(r, three(21));
}

#[test]
fn stuck_repeats_the_last_value_before_the_fault() {
    let mut faults = injector(FaultySensor::Mag, Failure::Stuck, 10, 0);
    let out = run(&mut faults, 30);
    for r in &out[10..] {
        assert_eq!(r.mag, readings(9).mag);
    }
}

#[test]
fn garbage_is_random_within_the_range_and_seeded() {
    let mut a = injector(FaultySensor::Accel, Failure::Garbage, 0, 0);
    let mut b = injector(FaultySensor::Accel, Failure::Garbage, 0, 0);
    let (out_a, out_b) = (run(&mut a, 200), run(&mut b, 200));
    assert_eq!(out_a, out_b, "the same seed gives the same garbage");
    let values: Vec<f32> = out_a.iter().map(|r| r.imu.primary().accel.x).collect();
    assert!(values.iter().all(|v| v.abs() <= 157.0));
    let spread = values.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(spread > 100.0, "{spread}: not random over the range");
    let mut gps = injector(FaultySensor::Gps, Failure::Garbage, 0, 0);
    let fix = run(&mut gps, 2)[1].gps.unwrap();
    assert!((fix.lat - HOME.0).abs() <= 1.0 && fix.fix_3d, "{fix:?}");
    assert_ne!(fix, readings(1).gps.unwrap());
}

#[test]
fn wrong_is_consistently_off_by_what_the_table_says() {
    let mut faults = injector(FaultySensor::Baro, Failure::Wrong, 0, 0);
    let r = run(&mut faults, 5);
    let offset = r[4].baro.unwrap().altitude - readings(4).baro.unwrap().altitude;
    assert!((offset - 30.0).abs() < 1e-3, "{offset}");
    let mut faults = injector(FaultySensor::Gps, Failure::Wrong, 0, 0);
    let fix = run(&mut faults, 1)[0].gps.unwrap();
    let projection = crate::geo::MapProjection::new(HOME.0, HOME.1);
    let (n, e) = projection.project(fix.lat, fix.lon);
    assert!(
        (n - 50.0).abs() < 1e-3 && (e - 30.0).abs() < 1e-3,
        "{n} {e}"
    );
    let mut faults = injector(FaultySensor::Mag, Failure::Wrong, 0, 0);
    let m = run(&mut faults, 1)[0].mag.unwrap().field;
    assert_eq!(m, Vec3::new(0.0, -0.2, 0.4), "rotated 90° about z");
}

#[test]
fn slow_publishes_one_sample_in_ten() {
    let mut faults = injector(FaultySensor::Gps, Failure::Slow, 0, 0);
    let published = run(&mut faults, 100)
        .iter()
        .filter(|r| r.gps.unwrap().fix_3d)
        .count();
    assert_eq!(published, 10);
}

#[test]
fn delayed_publishes_each_sample_eight_samples_late() {
    let mut faults = injector(FaultySensor::Baro, Failure::Delayed, 0, 0);
    let out = run(&mut faults, 20);
    for (k, r) in out.iter().enumerate() {
        if k < DELAY_SAMPLES {
            assert!(r.baro.unwrap().altitude.is_nan());
        } else {
            assert_eq!(
                r.baro,
                readings((k - DELAY_SAMPLES) as u64).baro,
                "step {k}"
            );
        }
    }
}

#[test]
fn intermittent_loses_about_half_the_samples() {
    let mut faults = injector(FaultySensor::Mag, Failure::Intermittent, 0, 0);
    let lost = run(&mut faults, 2000)
        .iter()
        .filter(|r| r.mag.unwrap().field.x.is_nan())
        .count();
    assert!((850..1150).contains(&lost), "{lost}");
}

#[test]
fn an_ok_injection_ends_a_fault_and_plans_start_in_order() {
    let plan = FaultPlan::new(&[
        PlannedFault {
            instance: 0,
            sensor: FaultySensor::Gps,
            failure: Failure::Ok,
            start_step: 20,
            duration_steps: 0,
        },
        PlannedFault {
            instance: 0,
            sensor: FaultySensor::Gps,
            failure: Failure::Off,
            start_step: 5,
            duration_steps: 0,
        },
    ])
    .unwrap();
    let mut faults = SensorFaults::new(plan, 7, HOME);
    let out = run(&mut faults, 30);
    let fix = |k: usize| out[k].gps.unwrap().fix_3d;
    assert!(fix(4) && !fix(5) && !fix(19) && fix(20));
    assert!(FaultPlan::new(&[PlannedFault::default(); MAX_PLANNED_FAULTS + 1]).is_err());
}

#[test]
fn a_live_injection_lasts_its_duration() {
    let mut faults = SensorFaults::new(FaultPlan::default(), 7, HOME);
    faults.inject(FaultySensor::Gyro, 0, Failure::Stuck, 3, 4);
    let mut r = readings(3);
    faults.apply(3, &mut r);
    assert_eq!(faults.active()[0], Failure::Stuck);
    for k in 4..8 {
        faults.apply(k, &mut readings(k));
    }
    assert_eq!(faults.active()[0], Failure::Ok, "ended at step 7");
}
