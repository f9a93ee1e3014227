//! The gpsd decoder against lines real gpsd 3.22 wrote (u-blox and NMEA receivers), bad
//! reports, and random bytes.

#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    reason = "a test fails by panicking: an unwrap is its assertion; values copied unchanged compare exactly"
)]

use super::*;

/// gpsd 3.22 reading a u-blox receiver (UBX NAV-PVT): TPV with eph/epv/eps from hAcc/vAcc/sAcc.
const UBLOX_TPV: &str = r#"{"class":"TPV","device":"tcp://127.0.0.1:29501","mode":3,"time":"2026-12-23T19:26:40.000Z","ept":0.005,"lat":47.398333300,"lon":8.541666700,"altHAE":536.0000,"altMSL":488.0000,"alt":488.0000,"epv":1.200,"track":90.0000,"magtrack":2.5727,"magvar":2.6,"speed":0.224,"climb":-0.100,"eps":0.30,"epc":2.40,"geoidSep":45.041,"eph":0.800}"#;
const SKY: &str = r#"{"class":"SKY","device":"tcp://127.0.0.1:29502","time":"2019-04-10T19:27:47.698Z","nSat":12,"uSat":9,"satellites":[{"PRN":1,"el":45.0,"az":0.0,"ss":40.0,"used":true}]}"#;
/// gpsd 3.22 reading NMEA (GGA, RMC, GSA, GST): no eps, eph from HDOP, and a GST.
const NMEA_TPV: &str = r#"{"class":"TPV","device":"tcp://127.0.0.1:29500","mode":3,"time":"2026-12-23T19:26:02.370Z","ept":0.005,"lat":47.398333333,"lon":8.541666667,"altHAE":536.0000,"altMSL":488.0000,"alt":488.0000,"epv":27.600,"track":90.0000,"speed":0.257,"climb":0.000,"epc":276.00,"geoidSep":48.000,"eph":17.100,"sep":28.500}"#;
const NMEA_GST: &str = r#"{"class":"GST","device":"tcp://127.0.0.1:29500","time":"2026-12-23T19:26:02.170Z","rms":1.000,"major":0.800,"minor":0.600,"orient":45.000,"lat":0.700,"lon":0.600,"alt":1.100}"#;

fn fix(r: Result<Report, GpsdRejected>) -> GpsFix {
    match r {
        Ok(Report::Fix(f)) => f,
        other => panic!("not a fix: {other:?}"),
    }
}

#[test]
fn iso_times_are_seconds_since_1970() {
    assert_eq!(iso_time_s("1970-01-01T00:00:00Z"), Some(0.0));
    assert_eq!(iso_time_s("2000-03-01T00:00:00.000Z"), Some(951_868_800.0));
    let t = iso_time_s("2026-12-23T19:26:40.250Z").unwrap();
    assert!((t - 1_798_054_000.25).abs() < 1e-6, "{t}");
    for bad in [
        "",
        "2026-12-23T19:26:40",
        "2026-13-01T00:00:00Z",
        "x-y-zT1:2:3Z",
    ] {
        assert_eq!(iso_time_s(bad), None, "{bad}");
    }
}

#[test]
fn a_ublox_tpv_is_a_3d_fix_with_the_receivers_accuracies_and_the_sky_satellites() {
    let mut d = GpsdDecoder::new();
    assert_eq!(d.accept(SKY), Ok(Report::Other));
    let f = fix(d.accept(UBLOX_TPV));
    assert_eq!(f.fix_type, 3);
    assert_eq!(f.satellites, 9);
    let s = f.sample;
    assert!(s.fix_3d);
    assert!((s.lat - 47.3983333).abs() < 1e-9 && (s.lon - 8.5416667).abs() < 1e-9);
    assert!((s.alt - 488.0).abs() < 1e-3, "altMSL, not altHAE");
    // Course 90°: east at 0.224 m/s; climbing 0.1 m/s is down −0.1.
    assert!(s.vel_ned.x.abs() < 1e-6 && (s.vel_ned.y - 0.224).abs() < 1e-6);
    assert!((s.vel_ned.z - 0.1).abs() < 1e-6);
    assert!((s.eph - 0.8).abs() < 1e-6 && (s.epv - 1.2).abs() < 1e-6);
    assert!((s.s_variance - 0.3).abs() < 1e-6);
}

#[test]
fn ned_velocity_is_taken_when_gpsd_reports_it() {
    let mut d = GpsdDecoder::new();
    let line = UBLOX_TPV.replace(
        "\"eph\"",
        "\"velN\":1.5,\"velE\":-2.0,\"velD\":0.25,\"eph\"",
    );
    let v = fix(d.accept(&line)).sample.vel_ned;
    assert_eq!((v.x, v.y, v.z), (1.5, -2.0, 0.25));
}

#[test]
fn a_recent_gst_replaces_the_dop_based_estimate_and_an_nmea_fix_has_unknown_speed_accuracy() {
    let mut d = GpsdDecoder::new();
    let without = fix(d.accept(NMEA_TPV)).sample;
    assert!((without.eph - 17.1).abs() < 1e-4);
    assert_eq!(
        without.s_variance, UNKNOWN_ACCURACY_M,
        "NMEA reports no speed accuracy"
    );
    let mut d = GpsdDecoder::new();
    d.accept(NMEA_GST).unwrap();
    let with = fix(d.accept(NMEA_TPV)).sample;
    assert!((with.eph - 0.7f32.hypot(0.6)).abs() < 1e-6, "{}", with.eph);
    assert!((with.epv - 1.1).abs() < 1e-6);
    // A GST from long before says nothing about this fix.
    let mut d = GpsdDecoder::new();
    d.accept(&NMEA_GST.replace("19:26:02.170", "19:25:02.170"))
        .unwrap();
    assert!((fix(d.accept(NMEA_TPV)).sample.eph - 17.1).abs() < 1e-4);
}

#[test]
fn mode_1_is_no_fix_and_dgps_and_rtk_statuses_are_mavlink_fix_types() {
    let mut d = GpsdDecoder::new();
    match d.accept(r#"{"class":"TPV","mode":1}"#) {
        Ok(Report::NoFix(f)) => {
            assert_eq!(f.fix_type, 1);
            assert!(!f.sample.fix_3d);
        }
        other => panic!("{other:?}"),
    }
    for (status, fix_type) in [(2, 4), (3, 6), (4, 5)] {
        let mut d = GpsdDecoder::new();
        let line = UBLOX_TPV.replace("\"mode\":3", &format!("\"mode\":3,\"status\":{status}"));
        assert_eq!(fix(d.accept(&line)).fix_type, fix_type);
    }
    let mut d = GpsdDecoder::new();
    let f = fix(d.accept(&UBLOX_TPV.replace("\"mode\":3", "\"mode\":2")));
    assert!(!f.sample.fix_3d);
    assert_eq!(f.fix_type, 2);
}

#[test]
fn bad_reports_are_named_and_leave_the_decoder_as_it_was() {
    let cases: [(String, GpsdRejected); 8] = [
        (
            "not json".to_owned(),
            GpsdRejected::Malformed(String::new()),
        ),
        (
            UBLOX_TPV.replace("\"lat\":47.398333300", "\"lat\":91.0"),
            GpsdRejected::OutOfRange("lat"),
        ),
        (
            UBLOX_TPV.replace("\"lon\":8.541666700", "\"lon\":-180.5"),
            GpsdRejected::OutOfRange("lon"),
        ),
        (
            UBLOX_TPV.replace("\"lat\":47.398333300,", ""),
            GpsdRejected::Missing("lat"),
        ),
        (
            UBLOX_TPV
                .replace("\"altMSL\":488.0000,", "")
                .replace("\"alt\":488.0000,", ""),
            GpsdRejected::Missing("altMSL"),
        ),
        (
            UBLOX_TPV.replace("\"speed\":0.224,", ""),
            GpsdRejected::Missing("speed"),
        ),
        (
            UBLOX_TPV.replace("\"speed\":0.224", "\"speed\":900.0"),
            GpsdRejected::OutOfRange("velocity"),
        ),
        (
            UBLOX_TPV.replace("\"mode\":3", "\"mode\":7"),
            GpsdRejected::OutOfRange("mode"),
        ),
    ];
    for (line, want) in cases {
        let mut d = GpsdDecoder::new();
        d.accept(SKY).unwrap();
        let got = d.accept(&line).unwrap_err();
        match (&got, &want) {
            (GpsdRejected::Malformed(_), GpsdRejected::Malformed(_)) => {}
            _ => assert_eq!(got, want, "{line}"),
        }
        assert!(!got.to_string().is_empty());
        // Nothing changed: the good fix after it is accepted as the first one.
        assert_eq!(fix(d.accept(UBLOX_TPV)).satellites, 9);
    }
    // A number too large for a double is not a report.
    let mut d = GpsdDecoder::new();
    assert!(matches!(
        d.accept(&UBLOX_TPV.replace("\"lat\":47.398333300", "\"lat\":1e999")),
        Err(GpsdRejected::Malformed(_))
    ));
}

#[test]
fn an_older_fix_is_refused_until_the_decoder_restarts_and_a_repeated_one_updates() {
    let mut d = GpsdDecoder::new();
    fix(d.accept(UBLOX_TPV));
    // The same epoch again, completed by a later message: an update of that fix.
    let completed = UBLOX_TPV.replace("\"eph\"", "\"velN\":0.1,\"velE\":0.2,\"velD\":0.3,\"eph\"");
    match d.accept(&completed) {
        Ok(Report::Update(f)) => assert_eq!(f.sample.vel_ned.z, 0.3),
        other => panic!("{other:?}"),
    }
    let older = UBLOX_TPV.replace("19:26:40.000", "19:26:39.800");
    assert_eq!(d.accept(&older), Err(GpsdRejected::TimeWentBack));
    fix(d.accept(&UBLOX_TPV.replace("19:26:40.000", "19:26:40.200")));
    d.restart();
    fix(d.accept(UBLOX_TPV));
}

#[test]
fn lines_are_split_across_reads_and_an_overlong_line_is_refused_once() {
    let mut s = LineSplitter::default();
    let mut got: Vec<Result<String, GpsdRejected>> = Vec::new();
    let mut take = |r: Result<&str, GpsdRejected>| got.push(r.map(str::to_owned));
    s.push(b"{\"a\":1}\r\n{\"b\"", &mut take);
    s.push(b":2}\n\n", &mut take);
    let long = vec![b'x'; MAX_LINE + 10];
    s.push(&long, &mut take);
    s.push(&long, &mut take);
    s.push(b"\n{\"c\":3}\n", &mut take);
    assert_eq!(
        got,
        vec![
            Ok("{\"a\":1}".to_owned()),
            Ok("{\"b\":2}".to_owned()),
            Err(GpsdRejected::TooLong),
            Ok("{\"c\":3}".to_owned()),
        ]
    );
}

/// xorshift64: a fixed sequence of random words.
fn random(seed: &mut u64) -> u64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    *seed
}

#[test]
fn random_bytes_and_random_fields_never_panic_and_every_fix_is_finite() {
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut d = GpsdDecoder::new();
    let mut s = LineSplitter::default();
    for _ in 0..2000 {
        let n = (random(&mut seed) % 300) as usize;
        let bytes: Vec<u8> = (0..n).map(|_| random(&mut seed) as u8).collect();
        s.push(&bytes, |l| {
            if let Ok(l) = l {
                let _ = d.accept(l);
            }
        });
    }
    let fields = [
        "lat", "lon", "altMSL", "speed", "track", "climb", "eph", "epv", "eps",
    ];
    for i in 0..5000u32 {
        let mut line = UBLOX_TPV.replace("40.000", &format!("{:06.3}", 40.0 + f64::from(i) * 1e-3));
        for f in fields {
            if random(&mut seed).is_multiple_of(3) {
                let v = f64::from_bits(random(&mut seed));
                let text = if v.is_finite() {
                    format!("{v:e}")
                } else {
                    "null".to_owned()
                };
                line = line.replacen(
                    &format!("\"{f}\":"),
                    &format!("\"{f}\":{text},\"x_{f}\":"),
                    1,
                );
            }
        }
        if let Ok(Report::Fix(f)) = d.accept(&line) {
            let s = f.sample;
            assert!(
                s.lat.is_finite() && s.lon.is_finite() && s.alt.is_finite(),
                "{line}"
            );
            assert!(s.vel_ned.iter().all(|v| v.is_finite()), "{line}");
            assert!(
                s.eph >= 0.0 && s.epv >= 0.0 && s.s_variance >= 0.0,
                "{line}"
            );
        }
    }
}

#[test]
fn the_client_reads_fixes_from_a_live_socket_reconnects_when_gpsd_goes_away_and_counts_it() {
    use std::io::{BufRead, BufReader, Write};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    let server = std::thread::spawn(move || {
        for (connection, seconds) in [
            (0, ["40.000", "40.200", "40.400"]),
            (1, ["41.000", "41.200", "41.400"]),
        ] {
            let (mut c, _) = listener.accept().unwrap();
            // The client asks for a JSON watch first.
            let mut watch = String::new();
            BufReader::new(c.try_clone().unwrap())
                .read_line(&mut watch)
                .unwrap();
            assert!(
                watch.starts_with("?WATCH={\"enable\":true,\"json\":true}"),
                "{watch}"
            );
            c.write_all(b"{\"class\":\"VERSION\",\"release\":\"3.22\"}\n")
                .unwrap();
            c.write_all(SKY.as_bytes()).unwrap();
            c.write_all(b"\n").unwrap();
            for s in seconds {
                let line = UBLOX_TPV.replace("40.000", s);
                // Split mid-line: the reader must join reads.
                let (a, b) = line.split_at(line.len() / 2);
                c.write_all(a.as_bytes()).unwrap();
                c.flush().unwrap();
                std::thread::sleep(std::time::Duration::from_millis(30));
                c.write_all(b.as_bytes()).unwrap();
                c.write_all(b"\n").unwrap();
                std::thread::sleep(std::time::Duration::from_millis(30));
            }
            if connection == 1 {
                // gpsd sends garbage once, then stays.
                c.write_all(b"{not json\n").unwrap();
                std::thread::sleep(std::time::Duration::from_millis(400));
            }
            // Dropping the connection: gpsd went away.
        }
    });
    fn clock() -> u64 {
        1
    }
    let client = GpsdClient::spawn(&address, clock).unwrap();
    let start = std::time::Instant::now();
    let mut fixes = 0;
    while fixes < 6 && start.elapsed() < std::time::Duration::from_secs(10) {
        if client.take().is_some() {
            fixes += 1;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    server.join().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(100));
    let c = client.counts();
    assert_eq!(fixes, 6, "{c:?}");
    assert_eq!(c.fixes, 6, "{c:?}");
    assert_eq!(c.connects, 2, "{c:?}");
    assert!(c.disconnects >= 1, "{c:?}");
    assert_eq!(c.rejected, 1, "{c:?}");
    assert!(c.last_rejection.unwrap().contains("not a gpsd report"));
}
