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
        .map(|o| match o.flush() {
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
    assert!(outputs.iter().all(|o| o.flush() == Flushed::Nothing));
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
