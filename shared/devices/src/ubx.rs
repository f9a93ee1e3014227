//! The u-blox frames rtflight's stand-in GPS receiver writes (`rtflight-plant --serve-gps`):
//! UBX-NAV-PVT (position, velocity, time and their accuracies) each fix and UBX-NAV-SAT (the
//! satellites used) once a second, as a u-blox M8/M9 configured for navigation sends them.
//! gpsd reads them as it reads a real receiver (its `u-blox` driver), so the `gpsd` source
//! is tested against the real gpsd. Layouts: u-blox "u-blox 8 / u-blox M8 Receiver
//! Description, Interface Description" §32.17.17 (NAV-PVT) and §32.17.20 (NAV-SAT).

use rtflight_laws::model::GpsSample;

/// Sync characters of every UBX frame.
pub const SYNC: [u8; 2] = [0xB5, 0x62];
/// NAV class.
pub const CLASS_NAV: u8 = 0x01;
/// NAV-PVT message id.
pub const ID_NAV_PVT: u8 = 0x07;
/// NAV-VELNED message id.
pub const ID_NAV_VELNED: u8 = 0x12;
/// NAV-VELNED payload length.
pub const NAV_VELNED_LEN: usize = 36;
/// NAV-SAT message id.
pub const ID_NAV_SAT: u8 = 0x35;
/// NAV-PVT payload length.
pub const NAV_PVT_LEN: usize = 92;
/// A whole NAV-PVT frame (sync, class, id, length, payload, checksum).
pub const NAV_PVT_FRAME: usize = NAV_PVT_LEN + 8;
/// Satellites a NAV-SAT frame lists at most here.
pub const MAX_SATELLITES: usize = 32;
/// GPS time is ahead of UTC by the leap seconds since 1980 (18 since 2017) [s].
pub const GPS_LEAP_SECONDS: f64 = 18.0;
/// 1980-01-06T00:00:00Z, the start of GPS time, in seconds since 1970.
const GPS_EPOCH_UNIX_S: f64 = 315_964_800.0;

/// The 8-bit Fletcher checksum over class, id, length and payload.
pub fn checksum(body: &[u8]) -> [u8; 2] {
    let (mut a, mut b) = (0u8, 0u8);
    for x in body {
        a = a.wrapping_add(*x);
        b = b.wrapping_add(a);
    }
    [a, b]
}

/// A UTC civil time: (year, month, day, hour, minute, second, nanoseconds).
pub fn civil(unix_s: f64) -> (i64, u8, u8, u8, u8, u8, u32) {
    let whole = unix_s.floor();
    let nano = ((unix_s - whole) * 1e9).clamp(0.0, 999_999_999.0) as u32;
    let secs = whole as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // The civil date of a day count (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (
        year,
        month,
        day,
        (rem / 3600) as u8,
        (rem % 3600 / 60) as u8,
        (rem % 60) as u8,
        nano,
    )
}

/// GPS time of week [ms] of a UTC time.
pub fn itow_ms(unix_s: f64) -> u32 {
    let gps_s = unix_s - GPS_EPOCH_UNIX_S + GPS_LEAP_SECONDS;
    (gps_s.rem_euclid(604_800.0) * 1000.0) as u32
}

fn put(frame: &mut [u8], at: usize, bytes: &[u8]) {
    frame[at..at + bytes.len()].copy_from_slice(bytes);
}

/// Frames `payload` (already in `frame[6..6 + len]`): header and checksum.
fn seal(frame: &mut [u8], id: u8, len: usize) {
    put(frame, 0, &SYNC);
    frame[2] = CLASS_NAV;
    frame[3] = id;
    put(frame, 4, &(len as u16).to_le_bytes());
    let ck = checksum(&frame[2..6 + len]);
    put(frame, 6 + len, &ck);
}

/// UBX-NAV-PVT of `fix` at UTC time `unix_s` with `satellites` used. Accuracies are 1σ, as
/// the receiver's hAcc/vAcc/sAcc; a fix that is not 3-D says fix type 0 (no fix).
pub fn nav_pvt(unix_s: f64, fix: &GpsSample, satellites: u8) -> [u8; NAV_PVT_FRAME] {
    let mut f = [0u8; NAV_PVT_FRAME];
    let p = 6;
    let (year, month, day, hour, minute, second, nano) = civil(unix_s);
    put(&mut f, p, &itow_ms(unix_s).to_le_bytes());
    put(&mut f, p + 4, &(year as u16).to_le_bytes());
    put(&mut f, p + 6, &[month, day, hour, minute, second]);
    // valid: date, time, fully resolved.
    f[p + 11] = 0x07;
    put(&mut f, p + 12, &50u32.to_le_bytes()); // tAcc [ns]
    put(&mut f, p + 16, &(nano as i32).to_le_bytes());
    let fixed = fix.fix_3d;
    f[p + 20] = if fixed { 3 } else { 0 };
    // flags: gnssFixOK.
    f[p + 21] = u8::from(fixed);
    f[p + 23] = satellites;
    let deg7 = |d: f64| ((d * 1e7).round() as i32).to_le_bytes();
    let mm = |m: f32| ((f64::from(m) * 1000.0).round() as i32).to_le_bytes();
    let umm = |m: f32| ((f64::from(m.max(0.0)) * 1000.0).round().min(4e9) as u32).to_le_bytes();
    put(&mut f, p + 24, &deg7(fix.lon));
    put(&mut f, p + 28, &deg7(fix.lat));
    // Height above the ellipsoid: the stand-in's geoid is the ellipsoid.
    put(&mut f, p + 32, &mm(fix.alt));
    put(&mut f, p + 36, &mm(fix.alt));
    put(&mut f, p + 40, &umm(fix.eph));
    put(&mut f, p + 44, &umm(fix.epv));
    let v = fix.vel_ned;
    put(&mut f, p + 48, &mm(v.x));
    put(&mut f, p + 52, &mm(v.y));
    put(&mut f, p + 56, &mm(v.z));
    let ground = v.x.hypot(v.y);
    put(&mut f, p + 60, &mm(ground));
    let heading = f64::from(v.y)
        .atan2(f64::from(v.x))
        .to_degrees()
        .rem_euclid(360.0);
    put(
        &mut f,
        p + 64,
        &((heading * 1e5).round() as i32).to_le_bytes(),
    );
    put(&mut f, p + 68, &umm(fix.s_variance));
    put(&mut f, p + 72, &(1_000_000u32).to_le_bytes()); // headAcc 10° [1e-5 deg]
    put(&mut f, p + 76, &(120u16).to_le_bytes()); // pDOP 1.2
    seal(&mut f, ID_NAV_PVT, NAV_PVT_LEN);
    f
}

/// UBX-NAV-VELNED of `fix` (cm/s): the NED velocity gpsd 3.22 reports as `velN/velE/velD`
/// (from NAV-PVT alone it reports no vertical speed). Sent before the epoch's NAV-PVT.
pub fn nav_velned(unix_s: f64, fix: &GpsSample) -> [u8; NAV_VELNED_LEN + 8] {
    let mut f = [0u8; NAV_VELNED_LEN + 8];
    let p = 6;
    let cm = |v: f32| ((f64::from(v) * 100.0).round() as i32).to_le_bytes();
    let v = fix.vel_ned;
    put(&mut f, p, &itow_ms(unix_s).to_le_bytes());
    put(&mut f, p + 4, &cm(v.x));
    put(&mut f, p + 8, &cm(v.y));
    put(&mut f, p + 12, &cm(v.z));
    put(&mut f, p + 16, &cm(v.norm()));
    put(&mut f, p + 20, &cm(v.x.hypot(v.y)));
    let heading = f64::from(v.y)
        .atan2(f64::from(v.x))
        .to_degrees()
        .rem_euclid(360.0);
    put(
        &mut f,
        p + 24,
        &((heading * 1e5).round() as i32).to_le_bytes(),
    );
    put(&mut f, p + 28, &cm(fix.s_variance.max(0.0)));
    put(&mut f, p + 32, &(1_000_000u32).to_le_bytes());
    seal(&mut f, ID_NAV_VELNED, NAV_VELNED_LEN);
    f
}

/// UBX-NAV-SAT listing `satellites` GPS satellites, every one used in the fix; the frame and
/// its length in `out`.
pub fn nav_sat(unix_s: f64, satellites: u8) -> ([u8; 8 + 8 + 12 * MAX_SATELLITES], usize) {
    let n = usize::from(satellites).min(MAX_SATELLITES);
    let mut f = [0u8; 8 + 8 + 12 * MAX_SATELLITES];
    let p = 6;
    put(&mut f, p, &itow_ms(unix_s).to_le_bytes());
    f[p + 4] = 1; // version
    f[p + 5] = n as u8;
    for i in 0..n {
        let s = p + 8 + 12 * i;
        f[s] = 0; // GPS
        f[s + 1] = i as u8 + 1; // svId
        f[s + 2] = 40; // C/N0 [dBHz]
        f[s + 3] = 45; // elevation [deg]
        put(&mut f, s + 4, &((i as i16) * 30).to_le_bytes());
        // flags: quality 4 (code locked), svUsed.
        put(&mut f, s + 8, &(0x04u32 | 0x08).to_le_bytes());
    }
    let len = 8 + 12 * n;
    seal(&mut f, ID_NAV_SAT, len);
    (f, len + 8)
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        clippy::float_cmp,
        reason = "a test fails by panicking: an unwrap is its assertion; values copied unchanged compare exactly"
    )]

    use super::*;
    use rtflight_laws::math::Vec3;

    #[test]
    fn civil_time_inverts_the_gpsd_parser() {
        for t in [0.0, 951_868_800.0, 1_798_054_000.25, 4_102_444_799.5] {
            let (y, mo, d, h, mi, s, ns) = civil(t);
            let text = format!(
                "{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{:03}Z",
                ns / 1_000_000
            );
            let back = crate::gpsd::iso_time_s(&text).unwrap();
            assert!((back - t).abs() < 1e-3, "{t} → {text} → {back}");
        }
        assert_eq!(civil(1_798_054_000.25).0, 2026);
    }

    #[test]
    fn gps_time_of_week_counts_from_sunday_with_the_leap_seconds() {
        // 1980-01-06 (a Sunday) 00:00:00 UTC was GPS time 0; 18 leap seconds since.
        assert_eq!(itow_ms(GPS_EPOCH_UNIX_S), 18_000);
        assert_eq!(itow_ms(GPS_EPOCH_UNIX_S + 604_800.0 - 18.0), 0);
    }

    #[test]
    fn a_nav_pvt_frame_carries_the_fix_in_ublox_units_with_a_valid_checksum() {
        let fix = GpsSample {
            lat: 47.397_742,
            lon: 8.545_594,
            alt: 488.25,
            vel_ned: Vec3::new(1.0, 1.0, -0.5),
            eph: 0.8,
            epv: 1.2,
            s_variance: 0.3,
            fix_3d: true,
        };
        let f = nav_pvt(1_798_054_000.25, &fix, 12);
        assert_eq!(&f[..6], &[0xB5, 0x62, 0x01, 0x07, 92, 0]);
        assert_eq!(checksum(&f[2..98]), [f[98], f[99]]);
        let i32_at = |o: usize| i32::from_le_bytes(f[6 + o..10 + o].try_into().unwrap());
        assert_eq!(i32_at(28), 473_977_420);
        assert_eq!(i32_at(24), 85_455_940);
        assert_eq!(i32_at(36), 488_250);
        assert_eq!((i32_at(48), i32_at(52), i32_at(56)), (1000, 1000, -500));
        assert_eq!(i32_at(40), 800);
        assert_eq!(i32_at(68), 300);
        assert_eq!(i32_at(64), 4_500_000, "heading 45°");
        assert_eq!(i32_at(16), 250_000_000, "nano");
        assert_eq!((f[6 + 20], f[6 + 21], f[6 + 23]), (3, 1, 12));
        let no_fix = nav_pvt(
            0.0,
            &GpsSample {
                fix_3d: false,
                ..fix
            },
            0,
        );
        assert_eq!((no_fix[6 + 20], no_fix[6 + 21]), (0, 0));
    }

    #[test]
    fn a_nav_velned_frame_carries_the_velocity_in_cm_per_s() {
        let fix = GpsSample {
            lat: 0.0,
            lon: 0.0,
            alt: 0.0,
            vel_ned: Vec3::new(1.5, -0.25, 0.5),
            eph: 1.0,
            epv: 1.0,
            s_variance: 0.3,
            fix_3d: true,
        };
        let f = nav_velned(0.0, &fix);
        assert_eq!(&f[..6], &[0xB5, 0x62, 0x01, 0x12, 36, 0]);
        assert_eq!(checksum(&f[2..42]), [f[42], f[43]]);
        let at = |o: usize| i32::from_le_bytes(f[6 + o..10 + o].try_into().unwrap());
        assert_eq!((at(4), at(8), at(12), at(28)), (150, -25, 50, 30));
    }

    #[test]
    fn a_nav_sat_frame_lists_every_satellite_as_used() {
        let (f, len) = nav_sat(1_798_054_000.0, 10);
        assert_eq!(len, 8 + 8 + 120);
        assert_eq!(u16::from_le_bytes([f[4], f[5]]) as usize, 8 + 120);
        assert_eq!(f[6 + 5], 10);
        assert_eq!(checksum(&f[2..len - 2]), [f[len - 2], f[len - 1]]);
        let (_, capped) = nav_sat(0.0, 200);
        assert_eq!(capped, 16 + 12 * MAX_SATELLITES);
    }
}
