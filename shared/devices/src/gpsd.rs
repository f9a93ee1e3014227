//! gpsd's JSON protocol (gpsd_json(5), protocol 3.x): the GPS of `[sensors.gps] source =
//! "gpsd"`, gpsd being the daemon every Linux GPS setup runs in front of its receiver.
//!
//! [`GpsdDecoder`] turns report lines into fixes: TPV (mode, status, position, velocity,
//! `eph`/`epv`/`eps`), SKY (satellites used) and GST (the receiver's own 1σ position errors,
//! preferred to gpsd's DOP-based estimate, as PX4's NMEA driver prefers GST). [`GpsdClient`]
//! is the reader thread: it connects, asks for a JSON watch, reconnects when gpsd goes away,
//! and hands the newest fix to the source, which polls it once per step without blocking.
//!
//! Why not the `gpsd_proto` crate: it is serde over the same JSON, but its TPV type lacks
//! gpsd 3.20's `velN`/`velE`/`velD`/`altMSL`, and a reader this small is easier to keep
//! strict (every rejected report is named and counted) than a dependency to keep current.

use rtflight_laws::math::Vec3;
use rtflight_laws::model::GpsSample;
use rtflight_link::sensor_stream::{GpsFix, UNKNOWN_ACCURACY_M};
use serde::Deserialize;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

/// gpsd's default port.
pub const DEFAULT_PORT: u16 = 2947;
/// What the client asks for on connecting: every report, as JSON.
pub const WATCH: &[u8] = b"?WATCH={\"enable\":true,\"json\":true};\n";
/// A GST older than this no longer describes the fix [s].
const GST_MAX_AGE_S: f64 = 1.5;
/// A line longer than this is not gpsd's (its longest, SKY, is a few KiB) [bytes].
const MAX_LINE: usize = 65_536;

/// Why a report did not become a fix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GpsdRejected {
    /// Not JSON, or a field of the wrong type.
    Malformed(String),
    /// A field is NaN or infinite.
    NonFinite(&'static str),
    /// A field is outside what a receiver can report.
    OutOfRange(&'static str),
    /// A field a fix needs is absent.
    Missing(&'static str),
    /// The fix's time is not after the previous one (a repeated report, or a clock that
    /// jumped back).
    TimeWentBack,
    /// A line longer than any gpsd report.
    TooLong,
}

impl std::fmt::Display for GpsdRejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Malformed(why) => write!(f, "not a gpsd report: {why}"),
            Self::NonFinite(what) => write!(f, "TPV {what} is not finite"),
            Self::OutOfRange(what) => write!(f, "TPV {what} is out of range"),
            Self::Missing(what) => write!(f, "TPV has no {what}"),
            Self::TimeWentBack => f.write_str("TPV time is not after the previous fix's"),
            Self::TooLong => write!(f, "a line longer than {MAX_LINE} bytes"),
        }
    }
}

/// What one report line was.
#[derive(Debug, Clone, PartialEq)]
pub enum Report {
    /// A TPV with a 2-D or 3-D fix.
    Fix(GpsFix),
    /// A TPV without a fix (mode 0 or 1): the checks see fix type `mode`.
    NoFix(GpsFix),
    /// A TPV of the same time as the last fix: gpsd reporting the epoch again once more of
    /// the receiver's messages came (u-blox NAV-VELNED after NAV-PVT); it replaces that fix.
    Update(GpsFix),
    /// Another class (VERSION, DEVICES, WATCH, SKY, GST, …), taken in.
    Other,
}

/// The fields of the reports we read; every one optional, as gpsd omits what it does not
/// know.
#[derive(Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
struct Line {
    class: String,
    mode: Option<u8>,
    status: Option<u8>,
    time: Option<String>,
    lat: Option<f64>,
    lon: Option<f64>,
    alt: Option<f64>,
    #[serde(rename = "altMSL")]
    alt_msl: Option<f64>,
    #[serde(rename = "velN")]
    vel_n: Option<f64>,
    #[serde(rename = "velE")]
    vel_e: Option<f64>,
    #[serde(rename = "velD")]
    vel_d: Option<f64>,
    speed: Option<f64>,
    track: Option<f64>,
    climb: Option<f64>,
    eph: Option<f64>,
    epv: Option<f64>,
    epx: Option<f64>,
    epy: Option<f64>,
    eps: Option<f64>,
    // SKY
    u_sat: Option<u32>,
    satellites: Option<Vec<Satellite>>,
}

#[derive(Debug, Deserialize)]
struct Satellite {
    used: Option<bool>,
}

/// The 1σ errors of a GST report.
#[derive(Debug, Clone, Copy)]
struct Gst {
    time_s: f64,
    horizontal_m: f32,
    vertical_m: f32,
}

/// Seconds since 1970 of an ISO 8601 UTC time as gpsd writes it
/// (`2026-12-23T19:26:40.123Z`); `None` if it is not one.
pub fn iso_time_s(text: &str) -> Option<f64> {
    let t = text.strip_suffix('Z')?;
    let (date, clock) = t.split_once('T')?;
    let mut d = date.splitn(3, '-');
    let year: i64 = d.next()?.parse().ok()?;
    let month: i64 = d.next()?.parse().ok()?;
    let day: i64 = d.next()?.parse().ok()?;
    let mut c = clock.splitn(3, ':');
    let hour: i64 = c.next()?.parse().ok()?;
    let minute: i64 = c.next()?.parse().ok()?;
    let second: f64 = c.next()?.parse().ok()?;
    if !(1..=12).contains(&month)
        || !(1..=31).contains(&day)
        || !(0..24).contains(&hour)
        || !(0..60).contains(&minute)
        || !(0.0..61.0).contains(&second)
    {
        return None;
    }
    // Days from the civil date (Howard Hinnant's algorithm).
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (month + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some((days * 86_400 + hour * 3600 + minute * 60) as f64 + second)
}

/// Decodes gpsd's report lines into fixes, keeping what the next one is judged against.
#[derive(Debug, Clone, Default)]
pub struct GpsdDecoder {
    last_time_s: Option<f64>,
    satellites: u8,
    gst: Option<Gst>,
}

fn finite(value: f64, what: &'static str) -> Result<f64, GpsdRejected> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(GpsdRejected::NonFinite(what))
    }
}

/// An accuracy: finite and not negative, else unknown.
fn accuracy(value: Option<f64>) -> f32 {
    value
        .filter(|v| v.is_finite() && *v >= 0.0)
        .map_or(UNKNOWN_ACCURACY_M, |v| v as f32)
}

impl GpsdDecoder {
    /// A decoder that has seen nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Satellites used, from the last SKY.
    pub fn satellites(&self) -> u8 {
        self.satellites
    }

    /// Takes one line of gpsd's output.
    pub fn accept(&mut self, line: &str) -> Result<Report, GpsdRejected> {
        let l: Line =
            serde_json::from_str(line).map_err(|e| GpsdRejected::Malformed(e.to_string()))?;
        match l.class.as_str() {
            "TPV" => self.tpv(&l),
            "SKY" => {
                let used = match (l.u_sat, &l.satellites) {
                    (Some(n), _) => n,
                    (None, Some(list)) => {
                        list.iter().filter(|s| s.used == Some(true)).count() as u32
                    }
                    (None, None) => return Ok(Report::Other),
                };
                self.satellites = used.min(u32::from(u8::MAX)) as u8;
                Ok(Report::Other)
            }
            "GST" => {
                self.gst = gst(line);
                Ok(Report::Other)
            }
            _ => Ok(Report::Other),
        }
    }

    fn tpv(&mut self, l: &Line) -> Result<Report, GpsdRejected> {
        let mode = l.mode.ok_or(GpsdRejected::Missing("mode"))?;
        if mode > 3 {
            return Err(GpsdRejected::OutOfRange("mode"));
        }
        let no_fix = GpsFix {
            sample: GpsSample {
                lat: 0.0,
                lon: 0.0,
                alt: 0.0,
                vel_ned: Vec3::zeros(),
                eph: UNKNOWN_ACCURACY_M,
                epv: UNKNOWN_ACCURACY_M,
                s_variance: UNKNOWN_ACCURACY_M,
                fix_3d: false,
            },
            fix_type: mode.max(1),
            satellites: self.satellites,
        };
        if mode < 2 {
            return Ok(Report::NoFix(no_fix));
        }
        let time_s = l
            .time
            .as_deref()
            .ok_or(GpsdRejected::Missing("time"))
            .and_then(|t| iso_time_s(t).ok_or(GpsdRejected::Malformed(format!("time {t:?}"))))?;
        let lat = finite(l.lat.ok_or(GpsdRejected::Missing("lat"))?, "lat")?;
        let lon = finite(l.lon.ok_or(GpsdRejected::Missing("lon"))?, "lon")?;
        if lat.abs() > 90.0 {
            return Err(GpsdRejected::OutOfRange("lat"));
        }
        if lon.abs() > 180.0 {
            return Err(GpsdRejected::OutOfRange("lon"));
        }
        let alt = match l.alt_msl.or(l.alt) {
            Some(a) => finite(a, "altMSL")?,
            None if mode == 3 => return Err(GpsdRejected::Missing("altMSL")),
            None => 0.0,
        };
        if !(-1000.0..=100_000.0).contains(&alt) {
            return Err(GpsdRejected::OutOfRange("altMSL"));
        }
        // NED velocity (gpsd ≥ 3.20 with a receiver that reports it), else ground speed and
        // course with gpsd's climb.
        let vel = match (l.vel_n, l.vel_e, l.vel_d) {
            (Some(n), Some(e), Some(d)) => {
                [finite(n, "velN")?, finite(e, "velE")?, finite(d, "velD")?]
            }
            _ => {
                let speed = finite(l.speed.ok_or(GpsdRejected::Missing("speed"))?, "speed")?;
                let track = finite(l.track.unwrap_or(0.0), "track")?.to_radians();
                let climb = finite(l.climb.unwrap_or(0.0), "climb")?;
                [speed * track.cos(), speed * track.sin(), -climb]
            }
        };
        if vel.iter().any(|v| v.abs() > 600.0) {
            return Err(GpsdRejected::OutOfRange("velocity"));
        }
        if self.last_time_s.is_some_and(|last| time_s < last) {
            return Err(GpsdRejected::TimeWentBack);
        }
        let update = self.last_time_s == Some(time_s);
        self.last_time_s = Some(time_s);
        let gst = self
            .gst
            .filter(|g| (time_s - g.time_s).abs() <= GST_MAX_AGE_S);
        let eph = gst.map_or_else(
            || match (l.eph, l.epx, l.epy) {
                (Some(e), _, _) => accuracy(Some(e)),
                (None, Some(x), Some(y)) => accuracy(Some(x.hypot(y))),
                _ => UNKNOWN_ACCURACY_M,
            },
            |g| g.horizontal_m,
        );
        let epv = gst.map_or_else(|| accuracy(l.epv), |g| g.vertical_m);
        let fix_type = match (mode, l.status) {
            (3, Some(2)) => 4,
            (3, Some(3)) => 6,
            (3, Some(4)) => 5,
            (m, _) => m,
        };
        let fix = GpsFix {
            sample: GpsSample {
                lat,
                lon,
                alt: alt as f32,
                vel_ned: Vec3::new(vel[0] as f32, vel[1] as f32, vel[2] as f32),
                eph,
                epv,
                s_variance: accuracy(l.eps),
                fix_3d: mode == 3,
            },
            fix_type,
            satellites: self.satellites,
        };
        Ok(if update {
            Report::Update(fix)
        } else {
            Report::Fix(fix)
        })
    }

    /// Forgets the last fix's time (gpsd reconnected: its next fix may repeat one).
    pub fn restart(&mut self) {
        self.last_time_s = None;
    }
}

/// A GST report's 1σ errors (its `lat`, `lon` and `alt` are standard deviations [m]).
fn gst(line: &str) -> Option<Gst> {
    #[derive(Deserialize)]
    struct GstLine {
        time: Option<String>,
        lat: Option<f64>,
        lon: Option<f64>,
        alt: Option<f64>,
    }
    let g: GstLine = serde_json::from_str(line).ok()?;
    let time_s = iso_time_s(g.time.as_deref()?)?;
    let (lat, lon) = (g.lat?, g.lon?);
    if !(lat.is_finite() && lon.is_finite() && lat >= 0.0 && lon >= 0.0) {
        return None;
    }
    Some(Gst {
        time_s,
        horizontal_m: lat.hypot(lon) as f32,
        vertical_m: accuracy(g.alt),
    })
}

/// Splits a byte stream into lines, refusing lines longer than [`MAX_LINE`].
#[derive(Debug, Default)]
pub struct LineSplitter {
    buffer: Vec<u8>,
    overlong: bool,
}

impl LineSplitter {
    /// Appends `bytes`; calls `line` with each complete line (without its newline), or with
    /// `Err(TooLong)` for a line that outgrew the limit (its rest is skipped).
    pub fn push(&mut self, bytes: &[u8], mut line: impl FnMut(Result<&str, GpsdRejected>)) {
        for chunk in bytes.split_inclusive(|b| *b == b'\n') {
            let complete = chunk.last() == Some(&b'\n');
            let body = if complete {
                &chunk[..chunk.len() - 1]
            } else {
                chunk
            };
            if !self.overlong {
                self.buffer.extend_from_slice(body);
                if self.buffer.len() > MAX_LINE {
                    self.overlong = true;
                    self.buffer.clear();
                    line(Err(GpsdRejected::TooLong));
                }
            }
            if complete {
                if !self.overlong {
                    let text = String::from_utf8_lossy(&self.buffer);
                    let text = text.trim_end_matches('\r');
                    if !text.is_empty() {
                        line(Ok(text));
                    }
                }
                self.buffer.clear();
                self.overlong = false;
            }
        }
    }

    /// Drops a partial line (the connection it came on is gone).
    pub fn clear(&mut self) {
        self.buffer.clear();
        self.overlong = false;
    }
}

/// What the client counted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct GpsdCounts {
    /// Lines read.
    pub reports: u64,
    /// Fixes (TPV with a 2-D or 3-D fix) handed on.
    pub fixes: u64,
    /// Fixes reported again for the same epoch, completed (handed on in its place).
    pub updates: u64,
    /// Lines that were not used, and why the last one was not.
    pub rejected: u64,
    /// The last rejection.
    pub last_rejection: Option<String>,
    /// Connections made.
    pub connects: u64,
    /// Connections lost (gpsd went away, or closed on us).
    pub disconnects: u64,
}

#[derive(Debug, Default)]
struct Shared {
    latest: Option<(GpsFix, u64)>,
    fresh: bool,
    connected: bool,
    counts: GpsdCounts,
}

/// gpsd's reader thread, and the newest fix it read.
#[derive(Debug)]
pub struct GpsdClient {
    address: String,
    shared: Arc<Mutex<Shared>>,
    /// Set after each new fix: [`take`](GpsdClient::take), called every step, looks here
    /// before it takes the lock (a fix comes 5 times a second, a step 800).
    hint: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// How long one read waits before the thread looks at its stop flag.
const READ_TIMEOUT: Duration = Duration::from_millis(200);
/// How long the thread waits between connection attempts.
const RECONNECT_PERIOD: Duration = Duration::from_millis(500);

impl GpsdClient {
    /// Starts reading gpsd at `address` (`host:port`); `clock` stamps each fix's arrival
    /// [ns]. Connecting happens on the thread, retried until [`Drop`].
    pub fn spawn(address: &str, clock: fn() -> u64) -> Result<Self, String> {
        let shared = Arc::new(Mutex::new(Shared::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let hint = Arc::new(AtomicBool::new(false));
        let thread = {
            let (address, shared, stop, h) = (
                address.to_owned(),
                shared.clone(),
                stop.clone(),
                hint.clone(),
            );
            std::thread::Builder::new()
                .name("gpsd".to_owned())
                .spawn(move || read_gpsd(&address, &shared, &stop, &h, clock))
                .map_err(|e| format!("cannot start the gpsd reader thread: {e}"))?
        };
        Ok(Self {
            address: address.to_owned(),
            shared,
            hint,
            stop,
            thread: Some(thread),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The fix read since the last call, with its arrival time [ns].
    pub fn take(&self) -> Option<(GpsFix, u64)> {
        if !self.hint.load(Ordering::Acquire) {
            return None;
        }
        let mut s = self.lock();
        self.hint.store(false, Ordering::Release);
        if !s.fresh {
            return None;
        }
        s.fresh = false;
        s.latest
    }

    /// `true` while connected to gpsd.
    pub fn connected(&self) -> bool {
        self.lock().connected
    }

    /// What was counted so far.
    pub fn counts(&self) -> GpsdCounts {
        self.lock().counts.clone()
    }

    /// Where gpsd is read.
    pub fn address(&self) -> &str {
        &self.address
    }
}

impl Drop for GpsdClient {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The reader thread: connect, watch, read lines until stopped; reconnect on loss.
fn read_gpsd(
    address: &str,
    shared: &Mutex<Shared>,
    stop: &AtomicBool,
    hint: &AtomicBool,
    clock: fn() -> u64,
) {
    let lock = || shared.lock().unwrap_or_else(PoisonError::into_inner);
    let mut decoder = GpsdDecoder::new();
    let mut lines = LineSplitter::default();
    let mut buffer = [0u8; 4096];
    let mut said_unreachable = false;
    while !stop.load(Ordering::Relaxed) {
        let stream = std::net::ToSocketAddrs::to_socket_addrs(address)
            .ok()
            .and_then(|mut a| a.next())
            .and_then(|a| TcpStream::connect_timeout(&a, RECONNECT_PERIOD).ok());
        let Some(mut stream) = stream else {
            if !said_unreachable {
                eprintln!("rtflight-gpsd: gpsd is not reachable at {address}; retrying");
                said_unreachable = true;
            }
            std::thread::sleep(RECONNECT_PERIOD);
            continue;
        };
        if stream.set_read_timeout(Some(READ_TIMEOUT)).is_err() || stream.write_all(WATCH).is_err()
        {
            std::thread::sleep(RECONNECT_PERIOD);
            continue;
        }
        said_unreachable = false;
        {
            let mut s = lock();
            s.connected = true;
            s.counts.connects += 1;
        }
        decoder.restart();
        lines.clear();
        loop {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            match stream.read(&mut buffer) {
                Ok(0) => break,
                Ok(n) => lines.push(&buffer[..n], |line| {
                    let decoded = line.and_then(|l| decoder.accept(l));
                    let mut s = lock();
                    s.counts.reports += 1;
                    match decoded {
                        Ok(Report::Fix(fix) | Report::NoFix(fix)) => {
                            if fix.fix_type >= 2 {
                                s.counts.fixes += 1;
                            }
                            s.latest = Some((fix, clock()));
                            s.fresh = true;
                            hint.store(true, Ordering::Release);
                        }
                        Ok(Report::Update(fix)) => {
                            // The same epoch, completed: replaces the fix, taken or not.
                            s.latest = Some((fix, clock()));
                            s.fresh = true;
                            hint.store(true, Ordering::Release);
                            s.counts.updates += 1;
                        }
                        Ok(Report::Other) => {}
                        Err(why) => {
                            s.counts.rejected += 1;
                            if s.counts.rejected == 1 {
                                eprintln!(
                                    "rtflight-gpsd: a gpsd report was not used: {why} (counted, reported at the end)"
                                );
                            }
                            s.counts.last_rejection = Some(why.to_string());
                        }
                    }
                }),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(_) => break,
            }
        }
        let mut s = lock();
        s.connected = false;
        s.counts.disconnects += 1;
        drop(s);
        eprintln!("rtflight-gpsd: gpsd at {address} closed the connection; reconnecting");
    }
}

#[cfg(test)]
#[path = "gpsd_tests.rs"]
mod tests;
