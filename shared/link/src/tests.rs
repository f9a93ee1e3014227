//! Links on loopback, one end against the other: delivery both ways, peer liveness from
//! heartbeats, reconnection after the peer goes away, failures counted while it is gone, and
//! garbage on the wire survived.

#![allow(
    clippy::unwrap_used,
    clippy::panic,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

use super::*;
use mavlink::dialects::common::MavMessage;
use std::time::{Duration, Instant};

fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn fast(system_id: u8) -> LinkOptions {
    LinkOptions {
        heartbeat_period: Duration::from_millis(50),
        peer_timeout: Duration::from_millis(400),
        backoff: Duration::from_millis(20),
        max_backoff: Duration::from_millis(100),
        ..LinkOptions::new(system_id, 1)
    }
}

fn until(timeout: Duration, mut done: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if done() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

/// The next message of `link` that `want` accepts (skipping heartbeats and the like).
fn next(
    link: &Link,
    want: impl Fn(&MavMessage) -> bool,
) -> Option<(mavlink::MavHeader, MavMessage)> {
    let deadline = Instant::now() + Duration::from_secs(3);
    while Instant::now() < deadline {
        if let Some((h, m)) = link.recv_timeout(Duration::from_millis(50))
            && want(&m)
        {
            return Some((h, m));
        }
    }
    None
}

#[test]
fn udp_links_carry_messages_both_ways_and_see_each_others_heartbeats() {
    let port = free_port();
    let vehicle = Link::open(
        Endpoint::parse(&format!("udpin:127.0.0.1:{port}")).unwrap(),
        fast(1),
    )
    .unwrap();
    let peer = Link::open(
        Endpoint::parse(&format!("udpout:127.0.0.1:{port}")).unwrap(),
        fast(2),
    )
    .unwrap();
    assert!(until(Duration::from_secs(3), || vehicle.peer_alive()
        && peer.peer_alive()));
    assert!(peer.send(&messages::hil_actuator_controls(42, &[0.5; 4], true, true)));
    let (header, m) = next(&vehicle, |m| {
        matches!(m, MavMessage::HIL_ACTUATOR_CONTROLS(_))
    })
    .unwrap();
    assert_eq!((header.system_id, header.component_id), (2, 1));
    let MavMessage::HIL_ACTUATOR_CONTROLS(d) = m else {
        panic!()
    };
    assert_eq!(d.time_usec, 42);
    assert_eq!(&d.controls[..4], &[0.5; 4]);
    // udpin answers whoever spoke last.
    assert!(vehicle.send(&messages::rc_channels_override(2, 1, &[1500])));
    assert!(next(&peer, |m| matches!(m, MavMessage::RC_CHANNELS_OVERRIDE(_))).is_some());
    assert!(vehicle.stats().heartbeats_sent > 0 && peer.stats().received > 0);
}

#[test]
fn our_heartbeat_says_armed_only_when_told() {
    let port = free_port();
    let vehicle = Link::open(
        Endpoint::parse(&format!("udpout:127.0.0.1:{port}")).unwrap(),
        fast(1),
    )
    .unwrap();
    let gcs = Link::open(
        Endpoint::parse(&format!("udpin:127.0.0.1:{port}")).unwrap(),
        fast(255),
    )
    .unwrap();
    let heartbeat = |armed: bool| {
        next(&gcs, |m| {
            matches!(m, MavMessage::HEARTBEAT(_)) && messages::says_armed(m) == armed
        })
        .is_some()
    };
    assert!(heartbeat(false), "a disarmed heartbeat");
    vehicle.set_heartbeat(true, 0);
    assert!(
        heartbeat(true),
        "an armed heartbeat after set_heartbeat(true)"
    );
}

#[test]
fn a_tcp_link_reopens_when_its_peer_goes_away_and_comes_back() {
    let port = free_tcp_port();
    let address = format!("127.0.0.1:{port}");
    let client = Link::open(
        Endpoint::parse(&format!("tcpout:{address}")).unwrap(),
        fast(1),
    )
    .unwrap();
    // Nobody listens yet: the client backs off and counts.
    assert!(until(Duration::from_secs(3), || client
        .stats()
        .open_failures
        >= 2));
    assert!(!client.send(&messages::hil_actuator_controls(1, &[0.1], true, false)));
    assert!(client.stats().send_failures >= 1);
    assert!(client.last_error().unwrap().contains(&address));
    for round in 0..2 {
        let server = Link::open(
            Endpoint::parse(&format!("tcpin:{address}")).unwrap(),
            fast(9),
        )
        .unwrap();
        assert!(
            until(Duration::from_secs(5), || client.peer_alive()
                && server.peer_alive()),
            "round {round}: {:?} / {:?}",
            client.last_error(),
            server.last_error()
        );
        assert!(client.send(&messages::hil_actuator_controls(round, &[0.3], true, true)));
        let (_, m) = next(&server, |m| {
            matches!(m, MavMessage::HIL_ACTUATOR_CONTROLS(_))
        })
        .unwrap();
        let MavMessage::HIL_ACTUATOR_CONTROLS(d) = m else {
            panic!()
        };
        assert_eq!(d.time_usec, round);
        drop(server);
    }
    assert!(client.stats().opens >= 2, "{:?}", client.stats());
}

#[test]
fn garbage_truncated_and_corrupted_frames_do_not_stop_a_link() {
    let port = free_port();
    let vehicle = Link::open(
        Endpoint::parse(&format!("udpin:127.0.0.1:{port}")).unwrap(),
        fast(1),
    )
    .unwrap();
    assert!(until(Duration::from_secs(3), || vehicle.is_open()));
    let raw = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let target = format!("127.0.0.1:{port}");
    // A valid frame, encoded by the crate, then damaged copies of it and plain garbage.
    let mut frame = Vec::new();
    mavlink::write_v2_msg(
        &mut frame,
        mavlink::MavHeader {
            system_id: 7,
            component_id: 1,
            sequence: 0,
        },
        &messages::hil_actuator_controls(99, &[0.5], true, false),
    )
    .unwrap();
    let mut corrupted = frame.clone();
    let last = corrupted.len() - 1;
    corrupted[last] ^= 0xff;
    let mut seed = 12345u32;
    let garbage: Vec<u8> = (0..4096)
        .map(|_| {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (seed >> 16) as u8
        })
        .collect();
    for datagram in [
        &garbage[..],
        &frame[..frame.len() / 2],
        &corrupted[..],
        &[0xfd][..],
        &[][..],
    ] {
        raw.send_to(datagram, &target).unwrap();
    }
    // The decoder resynchronises on the next start byte; a frame may go with the garbage it
    // was read after, so the peer repeats it, as a real stream would carry the next one.
    for _ in 0..3 {
        raw.send_to(&frame, &target).unwrap();
    }
    let (header, _) = next(
        &vehicle,
        |m| matches!(m, MavMessage::HIL_ACTUATOR_CONTROLS(d) if d.time_usec == 99),
    )
    .expect("the valid frame after the garbage");
    assert_eq!(header.system_id, 7);
    assert_eq!(vehicle.stats().opens, 1, "the garbage broke the link");
}

#[test]
fn random_byte_streams_never_panic_the_decoder() {
    // Every receive path reads through the crate's frame decoder: feed it random streams,
    // with and without valid frames spliced in, and require it to end each one cleanly.
    let mut frame = Vec::new();
    mavlink::write_v2_msg(
        &mut frame,
        mavlink::MavHeader {
            system_id: 3,
            component_id: 1,
            sequence: 0,
        },
        &messages::rc_channels_override(1, 1, &[1500; 8]),
    )
    .unwrap();
    let mut seed = 0x9e37_79b9u32;
    let mut next_byte = || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        (seed & 0xff) as u8
    };
    let mut decoded = 0;
    for round in 0..2000 {
        let len = usize::from(next_byte()) * 4;
        let mut bytes: Vec<u8> = (0..len).map(|_| next_byte()).collect();
        if round % 3 == 0 {
            let at = bytes.len() / 2;
            bytes.splice(at..at, frame.iter().copied());
        }
        let mut reader = mavlink::MavlinkReader::new(&bytes[..]);
        loop {
            match reader.read_any_message::<MavMessage>() {
                Ok(_) => decoded += 1,
                Err(mavlink::error::MessageReadError::Io(_)) => break,
                Err(mavlink::error::MessageReadError::Parse(_)) => {}
            }
        }
    }
    assert!(
        decoded >= 600,
        "the spliced frames were not found: {decoded}"
    );
}

/// A xorshift byte source (deterministic).
fn noise(seed: u32) -> impl FnMut() -> u8 {
    let mut s = seed;
    move || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        (s & 0xff) as u8
    }
}

#[test]
fn the_simulator_connection_survives_garbage_truncated_and_corrupted_frames() {
    use crate::sim::{Received, SimConnection};
    use std::io::Write;
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap();
    let writer = std::thread::spawn(move || {
        let (mut peer, _) = listener.accept().unwrap();
        let mut frame = Vec::new();
        mavlink::write_v2_msg(
            &mut frame,
            mavlink::MavHeader {
                system_id: 1,
                component_id: 51,
                sequence: 0,
            },
            &messages::hil_actuator_controls(7, &[0.5; 4], true, true),
        )
        .unwrap();
        let mut next = noise(0x1234_5678);
        let mut sent_whole = 0;
        for round in 0..300 {
            let garbage: Vec<u8> = (0..usize::from(next()) * 2).map(|_| next()).collect();
            peer.write_all(&garbage).unwrap();
            match round % 3 {
                0 => {
                    peer.write_all(&frame).unwrap();
                    sent_whole += 1;
                }
                1 => peer.write_all(&frame[..frame.len() / 2]).unwrap(),
                _ => {
                    let mut bad = frame.clone();
                    let last = bad.len() - 1;
                    bad[last] ^= 0x5a;
                    peer.write_all(&bad).unwrap();
                }
            }
        }
        // A last whole frame after a stretch of zeros, then the end.
        peer.write_all(&[0u8; 300]).unwrap();
        peer.write_all(&frame).unwrap();
        sent_whole + 1
    });
    let endpoint = Endpoint::TcpOut(address);
    let mut connection =
        SimConnection::open(&endpoint, 1, 1, Duration::from_secs(5), || true).unwrap();
    let mut got = 0;
    loop {
        match connection.recv(Duration::from_secs(2)) {
            Received::Message(_, MavMessage::HIL_ACTUATOR_CONTROLS(c)) => {
                assert_eq!(c.time_usec, 7);
                got += 1;
            }
            Received::Message(..) => {}
            Received::Timeout => panic!("the stream stalled after {got} frames"),
            Received::Closed(_) => break,
        }
    }
    let sent = writer.join().unwrap();
    // Garbage may swallow a frame that follows it (a false start of frame eats its bytes),
    // but most whole frames come through and nothing panics.
    // (Frames that fail their CRC are dropped by the crate's reader without a word.)
    assert!(
        got >= sent / 2 && got <= sent,
        "{got} of {sent} whole frames"
    );
}

#[test]
fn random_simulator_messages_never_panic_the_assembler_or_yield_non_finite_samples() {
    use crate::hil::{Home, SensorAssembler};
    use mavlink::dialects::common::{
        HIL_GPS_DATA, HIL_SENSOR_DATA, HIL_STATE_QUATERNION_DATA, HilSensorUpdatedFlags,
    };
    let mut next = noise(0xdead_beef);
    let mut f = || {
        let bits = u32::from_le_bytes([next(), next(), next(), next()]);
        f32::from_bits(bits)
    };
    let mut a = SensorAssembler::new(Home::new(47.4, 8.5, 488.0));
    let mut steps = 0;
    for i in 0..20_000u64 {
        let message = match i % 3 {
            0 => MavMessage::HIL_GPS(HIL_GPS_DATA {
                time_usec: i,
                lat: f().to_bits() as i32,
                lon: f().to_bits() as i32,
                alt: f().to_bits() as i32,
                eph: f().to_bits() as u16,
                epv: f().to_bits() as u16,
                vel: 0,
                vn: f().to_bits() as i16,
                ve: f().to_bits() as i16,
                vd: f().to_bits() as i16,
                cog: 0,
                fix_type: f().to_bits() as u8,
                satellites_visible: 0,
                id: 0,
                yaw: 0,
            }),
            1 => MavMessage::HIL_STATE_QUATERNION(HIL_STATE_QUATERNION_DATA {
                time_usec: i,
                attitude_quaternion: [f(), f(), f(), f()],
                rollspeed: f(),
                pitchspeed: f(),
                yawspeed: f(),
                lat: f().to_bits() as i32,
                lon: f().to_bits() as i32,
                alt: f().to_bits() as i32,
                ..HIL_STATE_QUATERNION_DATA::default()
            }),
            _ => MavMessage::HIL_SENSOR(HIL_SENSOR_DATA {
                time_usec: i,
                xacc: f(),
                yacc: f(),
                zacc: f(),
                xgyro: f(),
                ygyro: f(),
                zgyro: f(),
                xmag: f(),
                ymag: f(),
                zmag: f(),
                abs_pressure: f(),
                diff_pressure: f(),
                pressure_alt: f(),
                temperature: f(),
                fields_updated: HilSensorUpdatedFlags::from_bits_truncate(f().to_bits()),
                id: 0,
            }),
        };
        if let Some(step) = a.accept(&message) {
            steps += 1;
            let s = step.sensors;
            let imu = s.imu.primary();
            assert!(
                imu.accel
                    .iter()
                    .chain(imu.gyro.iter())
                    .all(|v| v.is_finite())
            );
            assert!(s.baro.is_none_or(|b| b.altitude.is_finite()));
            assert!(s.mag.is_none_or(|m| m.field.iter().all(|v| v.is_finite())));
            assert!(
                s.gps
                    .is_none_or(|g| g.lat.abs() <= 90.0 && g.lon.abs() <= 180.0)
            );
        }
    }
    assert!(steps > 100, "{steps} steps");
}
