//! The harness's ports on a real node: a step's outputs go out in the one publish order of
//! the stack whatever order the stage published them in, and an input drops and counts a
//! sample whose enumeration byte names nothing, keeping its last good value.
#![allow(
    clippy::expect_used,
    reason = "test helpers: a failed expect is a failed test, with the reason in the message"
)]

use rtflight_laws::estimation::{AngularVelocity, AttitudeEstimate, LocalPosition};
use rtflight_laws::schedule::{Role, Topic};
use rtflight_laws::stages::{FlightMode, VehicleStatus};
use rtflight_msg as msg;
use rtflight_msg::{Header, Wire};
use rtflight_runtime::ports::{Flushed, Origin, Ports};
use rtflight_runtime::{Input, InputPort};

/// Removes the vehicle's iceoryx2 files from /dev/shm once everything else is gone.
struct Files(String);

impl Drop for Files {
    fn drop(&mut self) {
        msg::remove_shm_files(&self.0, msg::ShmFiles::All);
    }
}

fn vehicle(tag: &str) -> String {
    format!("tports{tag}{}", std::process::id())
}

#[test]
fn the_chains_trigger_goes_out_last_whatever_order_the_stage_published_in() {
    let name = vehicle("order");
    let _files = Files(name.clone());
    let node = msg::create_node(&name, "ports-test").expect("node");
    let ports = Ports::new(Role::Estimator, &name, node);
    // Opened and published in the worst order: the attitude loop's trigger first.
    let angular_velocity = ports
        .output_on::<msg::AngularVelocity>(msg::AngularVelocity::NAME, true)
        .expect("output");
    let local = ports
        .output_on::<msg::LocalPosition>(msg::LocalPosition::NAME, true)
        .expect("output");
    let attitude = ports
        .output_on::<msg::Attitude>(msg::Attitude::NAME, true)
        .expect("output");
    let outputs = ports.stage_outputs_in_publish_order();
    let ranks: Vec<u8> = outputs.iter().map(|o| o.publish_rank()).collect();
    assert_eq!(
        ranks,
        [0, 1, 2],
        "attitude, local position, angular velocity"
    );
    assert_eq!(Topic::Attitude.publish_rank(), 0);
    assert_eq!(Topic::LocalPosition.publish_rank(), 1);
    assert_eq!(Topic::AngularVelocity.publish_rank(), 2);
    // Held, then flushed in that order: the publish times follow it.
    let origin = Origin {
        step: 8,
        ..Origin::default()
    };
    angular_velocity.hold(origin, &AngularVelocity::default());
    local.hold(origin, &LocalPosition::default());
    attitude.hold(origin, &AttitudeEstimate::default());
    let sent: Vec<Header> = outputs
        .iter()
        .map(|o| match o.flush(false) {
            Flushed::Sent(h) => h,
            other => panic!("not sent: {other:?}"),
        })
        .collect();
    assert!(
        sent.windows(2)
            .all(|w| w[0].publish_wall_ns <= w[1].publish_wall_ns)
    );
    assert!(
        sent.iter()
            .all(|h| h.step == 8 && h.publisher_role == Role::Estimator as u8)
    );
    // Nothing held: nothing sent.
    assert!(outputs.iter().all(|o| o.flush(false) == Flushed::Nothing));
    assert_eq!(angular_velocity.sent(), 1);
}

#[test]
fn an_input_drops_and_counts_a_sample_that_does_not_decode_and_keeps_its_last_value() {
    let name = vehicle("reject");
    let _files = Files(name.clone());
    let node = msg::create_node(&name, "ports-test").expect("node");
    let publisher =
        msg::publisher::<msg::VehicleStatus>(&node, &name, msg::VehicleStatus::NAME).expect("pub");
    let input: Input<msg::VehicleStatus> =
        rtflight_runtime::subscribe_standalone(&node, &name, msg::VehicleStatus::NAME)
            .expect("sub");
    let good = VehicleStatus {
        armed: true,
        mode: FlightMode::Mission,
        ..VehicleStatus::default()
    };
    let header = Header {
        step: 1,
        ..Header::default()
    };
    msg::send(&publisher, header, &good).expect("send");
    assert!(input.drain().is_some());
    assert_eq!(input.rejected(), (0, None));
    // The same status with a flight-mode byte no build knows.
    let mut bad = msg::VehicleStatus::encode(
        Header {
            step: 2,
            ..Header::default()
        },
        &good,
    );
    bad.mode = 200;
    let sample = publisher.loan_uninit().expect("loan");
    sample.write_payload(bad).send().expect("send");
    assert!(
        input.drain().is_none(),
        "a rejected sample is no new sample"
    );
    let (count, why) = input.rejected();
    assert_eq!(count, 1);
    assert_eq!(
        why.map(|e| e.to_string()),
        Some("200 is not a flight mode on the wire".to_owned())
    );
    let latest = input.latest_received().expect("the last good value");
    assert_eq!(
        (latest.header.step, latest.value.mode),
        (1, FlightMode::Mission)
    );
}

/// A sample of the angular velocity for `step` from replica `pid` of the estimator.
fn rate_sample(step: u64, pid: u32, x: f32) -> (Header, AngularVelocity) {
    let header = Header {
        step,
        publisher_pid: pid,
        publisher_role: Role::Estimator as u8,
        ..Header::default()
    };
    let mut value = AngularVelocity::default();
    value.xyz.x = x;
    (header, value)
}

/// Two publishers of the angular velocity (an active standby's replicas) and a subscription
/// with the divergence check on, on `name`'s node.
struct Replicas {
    a: msg::Pub<msg::AngularVelocity>,
    b: msg::Pub<msg::AngularVelocity>,
    input: Input<msg::AngularVelocity>,
    node: iceoryx2::prelude::Node<msg::Ipc>,
}

impl Replicas {
    fn new(name: &str) -> Self {
        let node = msg::create_node(name, "ports-test").expect("node");
        let publisher = || {
            msg::publisher::<msg::AngularVelocity>(&node, name, msg::AngularVelocity::NAME)
                .expect("pub")
        };
        let (a, b) = (publisher(), publisher());
        let input: Input<msg::AngularVelocity> =
            rtflight_runtime::subscribe_standalone(&node, name, msg::AngularVelocity::NAME)
                .expect("sub");
        input.check_replicas();
        Self { a, b, input, node }
    }

    /// Replica `a` (pid 100) or `b` (pid 200) sends `x` for `step`.
    fn send(&self, from_a: bool, step: u64, x: f32) {
        let (publisher, pid) = if from_a {
            (&self.a, 100)
        } else {
            (&self.b, 200)
        };
        let (h, v) = rate_sample(step, pid, x);
        msg::send(publisher, h, &v).expect("send");
    }
}

#[test]
fn an_input_keeps_the_first_copy_of_each_step_of_two_replicas_and_goes_on_with_either() {
    let name = vehicle("replicas");
    let _files = Files(name.clone());
    let r = Replicas::new(&name);
    let input = &r.input;
    // Step 1 from A, then B's copy of it: B's is dropped (the step is the same).
    r.send(true, 1, 0.5);
    r.send(false, 1, 0.5);
    input.drain();
    let kept = input.latest_received().expect("a sample");
    assert_eq!((kept.header.step, kept.header.publisher_pid), (1, 100));
    assert_eq!(input.duplicates(), 1);
    assert_eq!(input.take_divergence(), None, "identical copies agree");
    // B is first with step 2: its copy is kept, A's later one dropped.
    r.send(false, 2, 0.25);
    input.drain();
    r.send(true, 2, 0.25);
    input.drain();
    let kept = input.latest_received().expect("a sample");
    assert_eq!((kept.header.step, kept.header.publisher_pid), (2, 200));
    assert_eq!(input.duplicates(), 2);
    assert_eq!(input.newest_step_of(100), Some(2));
    assert_eq!(input.newest_step_of(200), Some(2));
    // A dies: B's samples go on arriving, nothing waits for A.
    r.send(false, 3, 0.125);
    input.drain();
    assert_eq!(input.latest_step(), Some(3));
    // An older sample of a replica never replaces a newer one.
    r.send(true, 1, 9.0);
    input.drain();
    assert_eq!(input.latest_step(), Some(3));
    let x = input.latest_received().expect("a sample").value.xyz.x;
    assert_eq!(x.to_bits(), 0.125f32.to_bits());
}

#[test]
fn two_replicas_copies_of_a_step_that_differ_are_a_divergence_until_they_agree_again() {
    let name = vehicle("diverge");
    let _files = Files(name.clone());
    let r = Replicas::new(&name);
    let input = &r.input;
    r.send(true, 1, 0.5);
    r.send(false, 1, 0.5);
    input.drain();
    assert_eq!(input.take_divergence(), None);
    // One bit of B's value differs (the least significant of the mantissa).
    r.send(true, 2, 0.5);
    input.drain();
    r.send(false, 2, f32::from_bits(0.5f32.to_bits() ^ 1));
    input.drain();
    assert_eq!(input.take_divergence(), Some((2, true)));
    assert_eq!(input.divergent_steps(), 1);
    // Still apart: no new transition, one more step counted.
    r.send(true, 3, 0.5);
    r.send(false, 3, 0.75);
    input.drain();
    assert_eq!(input.take_divergence(), None);
    assert_eq!(input.divergent_steps(), 2);
    // Together again.
    r.send(true, 4, 0.5);
    r.send(false, 4, 0.5);
    input.drain();
    assert_eq!(input.take_divergence(), Some((4, false)));
    // A copy that never came (the replica finished the step without it).
    input.note_missing_copy(5);
    input.note_missing_copy(5);
    assert_eq!(input.take_divergence(), Some((5, true)));
    assert_eq!(input.divergent_steps(), 3, "counted once per step");
    // Without the check (real time), copies are dropped but never compared.
    let unchecked: Input<msg::AngularVelocity> =
        rtflight_runtime::subscribe_standalone(&r.node, &name, msg::AngularVelocity::NAME)
            .expect("sub");
    r.send(true, 6, 0.5);
    r.send(false, 6, 0.75);
    unchecked.drain();
    assert_eq!(unchecked.take_divergence(), None);
    assert_eq!(unchecked.duplicates(), 1);
}

#[test]
fn a_corrupted_flush_flips_one_bit_of_the_first_value_and_nothing_else() {
    let name = vehicle("corrupt");
    let _files = Files(name.clone());
    let node = msg::create_node(&name, "ports-test").expect("node");
    let ports = Ports::new(Role::Mixer, &name, node);
    let motors = ports
        .output_on::<msg::MotorCommands>(msg::MotorCommands::NAME, true)
        .expect("output");
    let input: Input<msg::MotorCommands> =
        rtflight_runtime::subscribe_standalone(ports.node(), &name, msg::MotorCommands::NAME)
            .expect("sub");
    let mut value = rtflight_laws::stages::MotorCommands::default();
    value.control[0] = 0.5;
    value.control[1] = 0.25;
    value.count = 4;
    let outputs = ports.stage_outputs_in_publish_order();
    let origin = Origin {
        step: 3,
        ..Origin::default()
    };
    motors.hold(origin, &value);
    assert!(outputs[0].holds());
    assert!(matches!(outputs[0].flush(true), Flushed::Sent(_)));
    assert!(!outputs[0].holds());
    input.drain();
    let got = input.latest_received().expect("sent").value;
    assert_eq!(got.control[0].to_bits(), 0.5f32.to_bits() ^ 1);
    assert_eq!((got.control[1], got.count), (0.25, 4));
}
