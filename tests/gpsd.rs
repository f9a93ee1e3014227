//! rtflight's gpsd reader against the real gpsd, fed by the real gpsfake (Debian `gpsd`,
//! `gpsd-clients`; scripts/test-all.sh installs them and fails when it cannot): NMEA written
//! from a plant trajectory (`rtflight sim`) goes through gpsd's NMEA driver and JSON output,
//! and every fix the reader hands on must be the trajectory's, within NMEA's resolution.
#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

mod common;

use common::*;
use rtflight_devices::gpsd::GpsdClient;
use std::time::{Duration, Instant};

/// PX4 SITL's home, as `config/default.toml`.
const HOME: (f64, f64, f64) = (47.397_742, 8.545_594, 488.0);
const EARTH_RADIUS_M: f64 = 6_371_000.0;
const EPOCH_S: f64 = 0.2;

fn nmea(body: &str) -> String {
    let sum = body.bytes().fold(0u8, |a, b| a ^ b);
    format!("${body}*{sum:02X}\r\n")
}

/// NMEA degrees-and-minutes with five decimals (1.8 cm), and the hemisphere.
fn dm(deg: f64, pos: char, neg: char, width: usize) -> (String, char) {
    let a = deg.abs();
    let d = a.floor();
    let m = (a - d) * 60.0;
    (
        format!("{:0width$}{:08.5}", d as u32, m),
        if deg >= 0.0 { pos } else { neg },
    )
}

/// One epoch of a receiver's NMEA (RMC, GGA, GSA, GST) for a fix at sim time `t`.
fn epoch(t: f64, lat: f64, lon: f64, alt: f64, vn: f64, ve: f64) -> String {
    let clock = 12.0 * 3600.0 + t;
    let (h, m, s) = (
        (clock / 3600.0) as u32,
        ((clock % 3600.0) / 60.0) as u32,
        clock % 60.0,
    );
    let time = format!("{h:02}{m:02}{s:05.2}");
    let (la, ns) = dm(lat, 'N', 'S', 2);
    let (lo, ew) = dm(lon, 'E', 'W', 3);
    let knots = vn.hypot(ve) / 0.514_444;
    let course = ve.atan2(vn).to_degrees().rem_euclid(360.0);
    [
        nmea(&format!(
            "GPRMC,{time},A,{la},{ns},{lo},{ew},{knots:.3},{course:.2},231226,,,A"
        )),
        nmea(&format!(
            "GPGGA,{time},{la},{ns},{lo},{ew},1,12,0.6,{alt:.2},M,0.0,M,,"
        )),
        nmea("GPGSA,A,3,01,02,03,04,05,06,07,08,09,10,11,12,1.0,0.6,0.8"),
        nmea(&format!("GPGST,{time},0.9,0.7,0.5,30.0,0.6,0.5,0.9")),
    ]
    .concat()
}

/// gpsfake on a port.
struct Fake(std::process::Child, u16);

impl Drop for Fake {
    fn drop(&mut self) {
        stop_gpsfake(&mut self.0, self.1);
    }
}

/// Stops gpsfake and the gpsd it started (SIGTERM lets gpsfake stop its daemon; a gpsd
/// left on our port is killed by its command line).
fn stop_gpsfake(fake: &mut std::process::Child, port: u16) {
    // SAFETY: signalling our own child, still unreaped.
    unsafe { libc::kill(fake.id() as i32, libc::SIGTERM) };
    let start = Instant::now();
    while fake.try_wait().ok().flatten().is_none() && start.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = fake.kill();
    let _ = fake.wait();
    for (pid, _) in processes_with(&format!("-S {port} ")) {
        // SAFETY: a gpsd of this test's port.
        unsafe { libc::kill(pid, libc::SIGKILL) };
    }
    let start = Instant::now();
    while !processes_with(&format!("-S {port} ")).is_empty()
        && start.elapsed() < Duration::from_secs(5)
    {
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn gpsfake_replays_nmea_from_a_plant_trajectory_and_every_fix_read_through_gpsd_is_the_trajectorys()
{
    let dir = temp_dir("gpsfake");
    let csv = dir.join("truth.csv");
    sim_trajectory(None, &repo("config/missions/paper.toml"), &csv);
    let rows = trajectory_rows(&csv);
    // A fix every 0.2 s of the flight, as a 5 Hz receiver reports it.
    let mut written = Vec::new();
    let mut log = String::new();
    let mut next = 0.0;
    for r in &rows {
        if r[0] + 1e-9 < next {
            continue;
        }
        next += EPOCH_S;
        let lat = HOME.0 + (r[1] / EARTH_RADIUS_M).to_degrees();
        let lon = HOME.1 + (r[2] / (EARTH_RADIUS_M * HOME.0.to_radians().cos())).to_degrees();
        let alt = HOME.2 - r[3];
        log.push_str(&epoch(r[0], lat, lon, alt, r[4], r[5]));
        written.push((lat, lon, alt, r[4], r[5]));
        if written.len() >= 150 {
            break;
        }
    }
    let file = dir.join("flight.nmea");
    std::fs::write(&file, log).unwrap();
    let port = free_tcp_port();
    let fake = std::process::Command::new("gpsfake")
        .args(["-1", "-q", "-n", "-c", "0.005", "-P", &port.to_string()])
        .arg(&file)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("gpsfake (Debian gpsd-clients) must be installed: scripts/test-all.sh installs it");
    // Stopped, with its gpsd, however the test ends.
    let mut fake = Fake(fake, port);
    fn now_ns() -> u64 {
        std::time::UNIX_EPOCH
            .elapsed()
            .map_or(0, |d| d.as_nanos() as u64)
    }
    let client = GpsdClient::spawn(&format!("127.0.0.1:{port}"), now_ns).unwrap();
    let mut fixes = Vec::new();
    let (start, mut last) = (Instant::now(), Instant::now());
    // Until the log is over: gpsfake done, or no new fix for 3 s after the first.
    while start.elapsed() < Duration::from_secs(60) {
        if let Some((fix, _)) = client.take() {
            fixes.push(fix);
            last = Instant::now();
        }
        let quiet = !fixes.is_empty() && last.elapsed() > Duration::from_secs(3);
        if quiet || fake.0.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    drop(fake);
    let counts = client.counts();
    drop(client);
    assert!(counts.connects >= 1, "{counts:?}");
    // gpsd reports every epoch; the reader polls fast enough to see most of them (an
    // epoch replaced before it was taken is not lost data for a source: it wants the newest).
    let good: Vec<_> = fixes.iter().filter(|f| f.sample.fix_3d).collect();
    assert!(
        good.len() >= written.len() / 2,
        "{} of {} ({counts:?})",
        good.len(),
        written.len()
    );
    assert_eq!(counts.rejected, 0, "{counts:?}");
    let m_per_deg = EARTH_RADIUS_M.to_radians();
    for f in good {
        let s = f.sample;
        // The fix is one of the written epochs: its position (altitude included: a slow climb
        // above one spot shares the horizontal position) and velocity within NMEA's
        // resolution (several epochs on the ground share a position: both are matched).
        let off = |w: &(f64, f64, f64, f64, f64)| {
            let d = ((s.lat - w.0) * m_per_deg)
                .hypot((s.lon - w.1) * m_per_deg * HOME.0.to_radians().cos())
                .hypot(f64::from(s.alt) - w.2);
            let v = (f64::from(s.vel_ned.x) - w.3).hypot(f64::from(s.vel_ned.y) - w.4);
            (d, v)
        };
        let best = *written
            .iter()
            .min_by(|a, b| {
                let (da, va) = off(a);
                let (db, vb) = off(b);
                (da + va).total_cmp(&(db + vb))
            })
            .unwrap();
        let (d, _) = off(&best);
        assert!(d < 0.05, "{d} m off: {s:?} vs {best:?}");
        assert!(
            (f64::from(s.alt) - best.2).abs() < 0.02,
            "{s:?} vs {best:?}"
        );
        assert!(
            (f64::from(s.vel_ned.x) - best.3).abs() < 0.02,
            "{s:?} vs {best:?}"
        );
        assert!(
            (f64::from(s.vel_ned.y) - best.4).abs() < 0.02,
            "{s:?} vs {best:?}"
        );
    }
    // After the first epoch's GST, the accuracies are GST's 1σ errors, not gpsd's
    // DOP-based estimate.
    let three_d: Vec<_> = fixes.iter().filter(|f| f.sample.fix_3d).collect();
    let with_gst = three_d
        .iter()
        .filter(|f| {
            (f.sample.eph - 0.6f32.hypot(0.5)).abs() < 1e-3 && (f.sample.epv - 0.9).abs() < 1e-3
        })
        .count();
    assert!(
        with_gst + 2 >= three_d.len(),
        "{with_gst} of {} with GST's errors: {:?}",
        three_d.len(),
        three_d.first()
    );
    assert!(
        processes_with(&format!("-S {port} ")).is_empty(),
        "gpsfake's gpsd left running"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
