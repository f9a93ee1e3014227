#![allow(
    clippy::float_cmp,
    reason = "the log stores the very f32 the simulation produced: it must read back bit for bit"
)]
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

use crate::reader::{Ulog, UlogError, Value};
use crate::topics::{self, Topic};
use crate::writer::{Level, Payload, Writer};
use crate::{Field, Type, format_size};
use rtflight_laws::sim::ReferenceSim;

/// A log of the first `steps` steps of the reference flight, as `rtflight sim` writes it.
fn reference_log(steps: u64) -> (Vec<u8>, ReferenceSim) {
    let config = rtflight_config::Config::embedded_default().unwrap();
    let mission = rtflight_config::default_mission().unwrap();
    let params = config.stack_params(&mission).unwrap();
    let mut sim = ReferenceSim::new(&params).unwrap();
    let mut out = Vec::new();
    let mut w = Writer::new(&mut out);
    w.header(0);
    w.flag_bits().unwrap();
    w.info_str("sys_name", "rtflight").unwrap();
    w.param_f32("MPC_XY_VEL_MAX", 12.0).unwrap();
    w.param_i32("MAV_SYS_ID", 1).unwrap();
    topics::write_formats(&mut w).unwrap();
    topics::write_subscriptions(&mut w).unwrap();
    let mut p = Payload::with_capacity(256);
    for _ in 0..steps {
        let step = sim.next_step();
        sim.step();
        for t in Topic::ALL {
            if topics::encode_from_store(t, sim.store(), step, &mut p) {
                let mut w = Writer::new(&mut out);
                w.data(t.msg_id(), p.bytes()).unwrap();
            }
        }
    }
    Writer::new(&mut out)
        .logging(Level::Warning, 1_000, "failsafe: test")
        .unwrap();
    (out, sim)
}

#[test]
fn message_ids_are_the_topics_places_in_all() {
    for (i, t) in Topic::ALL.iter().enumerate() {
        assert_eq!(usize::from(t.msg_id()), i, "{}", t.name());
    }
}

#[test]
fn every_topic_encodes_exactly_its_format_size() {
    let config = rtflight_config::Config::embedded_default().unwrap();
    let mission = rtflight_config::default_mission().unwrap();
    let mut sim = ReferenceSim::new(&config.stack_params(&mission).unwrap()).unwrap();
    let mut seen = [false; Topic::ALL.len()];
    let mut p = Payload::default();
    // 2 s: every topic, even the 10 Hz GPS and the 20 Hz commander, has published.
    for _ in 0..1600 {
        let step = sim.next_step();
        sim.step();
        for (i, t) in Topic::ALL.iter().enumerate() {
            if topics::encode_from_store(*t, sim.store(), step, &mut p) {
                seen[i] = true;
                assert_eq!(p.bytes().len(), format_size(t.fields()), "{}", t.name());
                assert!(p.bytes().len() >= 8, "{}: no timestamp", t.name());
            }
        }
    }
    // The host's load is the logger's own measurement, not the store's.
    let mut load = Payload::default();
    topics::cpuload(&mut load, 1_000_000, 0.25, 0.5);
    assert_eq!(load.bytes().len(), format_size(Topic::Cpuload.fields()));
    seen[Topic::Cpuload as usize] = true;
    for (i, t) in Topic::ALL.iter().enumerate() {
        assert!(seen[i], "{} never published in 2 s", t.name());
    }
}

#[test]
fn a_written_log_reads_back_with_its_values() {
    let (bytes, sim) = reference_log(800);
    let log = Ulog::parse(&bytes).unwrap();
    assert_eq!(log.truncated_at, None);
    assert_eq!(log.info("sys_name"), Some(&Value::Text("rtflight".into())));
    assert_eq!(log.param("MPC_XY_VEL_MAX"), Some(&Value::Float(12.0)));
    assert_eq!(log.param("MAV_SYS_ID"), Some(&Value::Int(1)));
    assert_eq!(log.logged.len(), 1);
    assert_eq!(log.logged[0].level, b'4');
    assert_eq!(log.logged[0].text, "failsafe: test");
    // 800 steps at 800 Hz: 800 IMU samples, 200 attitude estimates.
    assert_eq!(log.topic("sensor_combined").unwrap().len(), 800);
    assert_eq!(log.topic("vehicle_attitude").unwrap().len(), 200);
    // The last ground truth equals the reference's.
    let truth = sim.store().truth.unwrap();
    let gt = log.topic("vehicle_local_position_groundtruth").unwrap();
    assert_eq!(
        *gt.values("z").unwrap().last().unwrap(),
        f64::from(truth.value.position.z as f32)
    );
    assert_eq!(*gt.timestamps().last().unwrap(), truth.timestamp_ns / 1000);
    // Nested fields are addressable.
    let sp = log.topic("position_setpoint_triplet").unwrap();
    assert!(sp.values("current.lat").is_some());
    assert!(sp.values("next.valid").is_some());
    let motors = log.topic("actuator_motors").unwrap();
    assert!(motors.values("control[3]").is_some());
    assert!(motors.values("control[12]").is_none());
}

#[test]
fn a_log_cut_inside_the_data_reads_to_its_last_whole_message() {
    let (bytes, _) = reference_log(100);
    let whole = Ulog::parse(&bytes).unwrap();
    let cut = &bytes[..bytes.len() - 30];
    let log = Ulog::parse(cut).unwrap();
    let at = log.truncated_at.expect("the cut is reported");
    assert!(at < cut.len());
    let n = |l: &Ulog| l.subscriptions.iter().map(|s| s.len()).sum::<usize>();
    assert!(n(&log) < n(&whole) && n(&log) > 0);
}

#[test]
fn corrupt_input_is_a_clear_error() {
    let (bytes, _) = reference_log(10);
    assert_eq!(Ulog::parse(b"hello"), Err(UlogError::NotUlog));
    assert_eq!(Ulog::parse(&[]), Err(UlogError::NotUlog));
    let e = Ulog::parse(&bytes[..12]).unwrap_err();
    assert!(e.to_string().contains("file header"), "{e}");
    // Cut inside the definitions section.
    let e = Ulog::parse(&bytes[..60]).unwrap_err();
    assert!(e.to_string().contains("definitions"), "{e}");

    // A data message of a message id nobody subscribed.
    let mut bad = bytes.clone();
    Writer::new(&mut bad).data(999, &[0; 8]).unwrap();
    let e = Ulog::parse(&bad).unwrap_err();
    assert!(e.to_string().contains("message id 999"), "{e}");

    // A data message of the wrong size.
    let mut bad = bytes.clone();
    Writer::new(&mut bad).data(0, &[0; 9]).unwrap();
    let e = Ulog::parse(&bad).unwrap_err();
    assert!(
        e.to_string().contains("sensor_combined sample of 9 bytes"),
        "{e}"
    );

    // A subscription of a format never defined, and one without a timestamp.
    let mut bad = Vec::new();
    let mut w = Writer::new(&mut bad);
    w.header(0);
    w.format("x", &[Field::scalar(Type::F32, "v")]).unwrap();
    w.add_logged(0, 0, "y").unwrap();
    let e = Ulog::parse(&bad).unwrap_err();
    assert!(e.to_string().contains("no format \"y\""), "{e}");
    let mut bad = Vec::new();
    let mut w = Writer::new(&mut bad);
    w.header(0);
    w.format("x", &[Field::scalar(Type::F32, "v")]).unwrap();
    w.add_logged(0, 0, "x").unwrap();
    let e = Ulog::parse(&bad).unwrap_err();
    assert!(e.to_string().contains("timestamp"), "{e}");

    // Every prefix and every single flipped byte parses or fails, never panics.
    for n in 0..bytes.len().min(4000) {
        let _ = Ulog::parse(&bytes[..n]);
    }
    for i in 0..bytes.len().min(4000) {
        let mut b = bytes.clone();
        b[i] ^= 0xA5;
        let _ = Ulog::parse(&b);
    }
}

#[test]
fn oversized_messages_are_refused_not_truncated() {
    let mut out = Vec::new();
    let e = Writer::new(&mut out).data(0, &vec![0; 70_000]).unwrap_err();
    assert!(e.to_string().contains("longer than 65535"), "{e}");
    assert!(out.is_empty(), "nothing written");
}

#[test]
fn format_strings_are_px4s() {
    let mut out = Vec::new();
    Writer::new(&mut out)
        .format("vehicle_attitude", Topic::VehicleAttitude.fields())
        .unwrap();
    assert_eq!(
        &out[3..],
        b"vehicle_attitude:uint64_t timestamp;uint64_t timestamp_sample;float[4] q;"
    );
    assert_eq!(u16::from_le_bytes([out[0], out[1]]) as usize, out.len() - 3);
    assert_eq!(out[2], b'F');
}

#[test]
fn logger_intervals_are_read_per_px4_topic_and_an_unknown_name_is_refused() {
    use crate::topics::{Topic, log_intervals_us};
    let parse = |text: &str| rtflight_config::Config::parse(text, "test.toml").unwrap();
    // The full profile: every topic at every sample but the one given an interval.
    let c = parse("[logger]\nprofile = \"full\"\n[logger.interval_ms]\nvehicle_attitude = 20\n");
    let intervals = log_intervals_us(&c).unwrap();
    assert_eq!(intervals[Topic::VehicleAttitude as usize], 20_000);
    assert_eq!(
        intervals.iter().filter(|i| **i != 0).count(),
        1,
        "every other topic is logged at its full rate"
    );
    // The default profile: PX4's default intervals, which the table changes per topic.
    let default = log_intervals_us(&rtflight_config::Config::embedded_default().unwrap()).unwrap();
    for topic in Topic::ALL {
        assert_eq!(
            default[topic as usize],
            u64::from(topic.default_profile_interval_ms()) * 1000,
            "{topic:?}"
        );
    }
    for (topic, ms) in [
        (Topic::VehicleAttitude, 50),
        (Topic::VehicleAngularVelocity, 20),
        (Topic::VehicleLocalPosition, 100),
        (Topic::ActuatorMotors, 100),
        (Topic::VehicleGpsPosition, 100),
        (Topic::VehicleStatus, 0),
        (Topic::SensorCombined, 5),
    ] {
        assert_eq!(default[topic as usize], ms * 1000, "{topic:?}");
    }
    let changed = log_intervals_us(&parse("[logger.interval_ms]\nvehicle_attitude = 0\n")).unwrap();
    assert_eq!(changed[Topic::VehicleAttitude as usize], 0);
    assert_eq!(changed[Topic::ActuatorMotors as usize], 100_000);
    let e = log_intervals_us(&parse("[logger.interval_ms]\nvehicle_atitude = 20\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("test.toml: [logger.interval_ms] vehicle_atitude is not a logged topic"),
        "{e}"
    );
    assert!(e.contains("vehicle_attitude"), "{e}");
}

#[test]
fn every_logged_topic_comes_from_one_scheduled_topic_or_is_unscheduled() {
    use crate::topics::Topic;
    let mut seen = Vec::new();
    for scheduled in rtflight_laws::schedule::Topic::ALL {
        let logged = Topic::logged_as(scheduled);
        assert!(!logged.is_empty(), "{scheduled} is not logged");
        seen.extend_from_slice(logged);
    }
    seen.extend_from_slice(&Topic::UNSCHEDULED);
    for t in Topic::ALL {
        assert_eq!(
            seen.iter().filter(|s| **s == t).count(),
            1,
            "{} is written from {} scheduled topics",
            t.name(),
            seen.iter().filter(|s| **s == t).count()
        );
    }
    assert_eq!(seen.len(), Topic::ALL.len());
}
