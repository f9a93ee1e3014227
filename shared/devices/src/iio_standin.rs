//! An IIO tree the way the kernel lays it out, written by rtflight's stand-in
//! (`rtflight-plant --serve-iio`): an IMU (`inv_mpu6050`-style: big-endian s16 accelerometer,
//! gyro and temperature channels and an s64 timestamp, one device), a barometer
//! (`in_pressure_input`, kPa) and a magnetometer (`in_magn_*_raw` with a shared scale),
//! in sysfs files, and the IMU's node as a FIFO carrying scans in the layout of the
//! channels the reader enabled, once it enabled the buffer — as the kernel does. The
//! timestamps are on the clock `current_timestamp_clock` names (the kernel's default is
//! `realtime`; the reader switches it to `monotonic`).

use crate::iio::{IioError, ScanLayout, ScanType, read_attribute};
use std::fs;
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// Accelerometer LSB [m/s²] (±16 g in s16).
pub const ACCEL_SCALE: f64 = 0.004_788_403;
/// Gyro LSB [rad/s] (±2000 °/s in s16).
pub const GYRO_SCALE: f64 = 0.001_065_264;
/// Magnetometer LSB [gauss] (AK8963 at 16 bits: 0.15 µT).
pub const MAG_SCALE: f64 = 0.0015;

/// The stand-in's channels: (name, index, type).
const CHANNELS: [(&str, u32, &str); 8] = [
    ("in_accel_x", 0, "be:s16/16>>0"),
    ("in_accel_y", 1, "be:s16/16>>0"),
    ("in_accel_z", 2, "be:s16/16>>0"),
    ("in_anglvel_x", 4, "be:s16/16>>0"),
    ("in_anglvel_y", 5, "be:s16/16>>0"),
    ("in_anglvel_z", 6, "be:s16/16>>0"),
    ("in_temp", 3, "be:s16/16>>0"),
    ("in_timestamp", 7, "le:s64/64>>0"),
];

/// The stand-in tree and its IMU FIFO.
#[derive(Debug)]
pub struct StandinTree {
    imu: PathBuf,
    fifo_path: PathBuf,
    fifo: Option<fs::File>,
    /// Layout and which of [`CHANNELS`] are in it, fixed when the reader enabled the buffer.
    layout: Option<(ScanLayout, Vec<usize>)>,
    realtime_offset_ns: Option<i64>,
    baro: PathBuf,
    mag: [PathBuf; 3],
    created: Vec<PathBuf>,
    /// Scans written.
    pub written: u64,
    /// Scans dropped (no reader, buffer off, or the FIFO full).
    pub dropped: u64,
    /// Scans written in two pieces (a short read for the reader).
    pub split_writes: u64,
    split_every: u64,
}

fn create_error(path: &Path, e: &std::io::Error) -> IioError {
    IioError::Sysfs {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

fn put(path: &Path, text: &str) -> Result<(), IioError> {
    fs::write(path, text).map_err(|e| create_error(path, &e))
}

/// Replaces a value file whole (a reader opens it anew for each read).
fn replace(path: &Path, text: &str) {
    let tmp = path.with_extension("new");
    if fs::write(&tmp, text).is_ok() {
        let _ = fs::rename(&tmp, path);
    }
}

impl StandinTree {
    /// Builds the tree: devices `iio:device0..2` under `sysfs` named `names` (IMU,
    /// barometer, magnetometer), the IMU's FIFO under `dev`. Refuses the real `/sys` and
    /// `/dev`. With `split_every` > 0, every so many scans are written in two pieces.
    pub fn create(
        sysfs: &Path,
        dev: &Path,
        names: [&str; 3],
        sampling_hz: u32,
        split_every: u64,
    ) -> Result<Self, IioError> {
        for (what, p) in [("sysfs", sysfs), ("dev", dev)] {
            if p.starts_with("/sys") || p == Path::new("/dev") || p.starts_with("/dev/") {
                return Err(IioError::Sysfs {
                    path: p.to_path_buf(),
                    reason: format!(
                        "the stand-in does not write into the real {what} tree: set [sensors.iio] sysfs and dev to a scratch directory"
                    ),
                });
            }
        }
        let mut created = Vec::new();
        let dirs: Vec<PathBuf> = (0..3)
            .map(|i| sysfs.join(format!("iio:device{i}")))
            .collect();
        for d in &dirs {
            fs::create_dir_all(d).map_err(|e| create_error(d, &e))?;
            created.push(d.clone());
        }
        fs::create_dir_all(dev).map_err(|e| create_error(dev, &e))?;
        let imu = dirs[0].clone();
        for (d, n) in dirs.iter().zip(names) {
            put(&d.join("name"), &format!("{n}\n"))?;
        }
        let scan = imu.join("scan_elements");
        for sub in ["scan_elements", "buffer", "trigger"] {
            let p = imu.join(sub);
            fs::create_dir_all(&p).map_err(|e| create_error(&p, &e))?;
        }
        for (name, index, t) in CHANNELS {
            put(&scan.join(format!("{name}_en")), "0\n")?;
            put(&scan.join(format!("{name}_index")), &format!("{index}\n"))?;
            put(&scan.join(format!("{name}_type")), &format!("{t}\n"))?;
        }
        put(&imu.join("in_accel_scale"), &format!("{ACCEL_SCALE:.9}\n"))?;
        put(&imu.join("in_anglvel_scale"), &format!("{GYRO_SCALE:.9}\n"))?;
        put(&imu.join("in_temp_scale"), "2.941176\n")?;
        put(&imu.join("in_temp_offset"), "12420\n")?;
        put(&imu.join("sampling_frequency"), &format!("{sampling_hz}\n"))?;
        put(&imu.join("current_timestamp_clock"), "realtime\n")?;
        put(&imu.join("buffer/enable"), "0\n")?;
        put(&imu.join("buffer/length"), "64\n")?;
        put(
            &imu.join("trigger/current_trigger"),
            &format!("{}-dev0\n", names[0]),
        )?;
        let baro = dirs[1].join("in_pressure_input");
        put(&baro, "101.325000\n")?;
        let mag = ["x", "y", "z"].map(|a| dirs[2].join(format!("in_magn_{a}_raw")));
        for m in &mag {
            put(m, "0\n")?;
        }
        put(&dirs[2].join("in_magn_scale"), &format!("{MAG_SCALE}\n"))?;
        let fifo_path = dev.join("iio:device0");
        let _ = fs::remove_file(&fifo_path);
        let c = std::ffi::CString::new(fifo_path.as_os_str().as_encoded_bytes()).map_err(|_| {
            IioError::Sysfs {
                path: fifo_path.clone(),
                reason: "has a NUL byte".to_owned(),
            }
        })?;
        // SAFETY: a valid NUL-terminated path.
        if unsafe { libc::mkfifo(c.as_ptr(), 0o600) } != 0 {
            return Err(create_error(&fifo_path, &std::io::Error::last_os_error()));
        }
        created.push(fifo_path.clone());
        Ok(Self {
            imu,
            fifo_path,
            fifo: None,
            layout: None,
            realtime_offset_ns: None,
            baro,
            mag,
            created,
            written: 0,
            dropped: 0,
            split_writes: 0,
            split_every,
        })
    }

    /// The FIFO once the reader has it open and the buffer enabled, with the layout of the
    /// channels enabled then.
    fn connect(&mut self) -> bool {
        if self.fifo.is_some() {
            return true;
        }
        if read_attribute(&self.imu.join("buffer/enable")).as_deref() != Ok("1") {
            return false;
        }
        let Ok(f) = fs::OpenOptions::new()
            .write(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&self.fifo_path)
        else {
            return false;
        };
        let scan = self.imu.join("scan_elements");
        let mut enabled = Vec::new();
        let mut channels = Vec::new();
        for (i, (name, index, t)) in CHANNELS.iter().enumerate() {
            if read_attribute(&scan.join(format!("{name}_en"))).as_deref() == Ok("1")
                && let Some(t) = ScanType::parse(t)
            {
                enabled.push(i);
                channels.push((*index, t));
            }
        }
        self.layout = Some((ScanLayout::new(&channels), enabled));
        self.realtime_offset_ns = (read_attribute(&self.imu.join("current_timestamp_clock"))
            .as_deref()
            != Ok("monotonic"))
        .then(realtime_minus_monotonic_ns);
        self.fifo = Some(f);
        true
    }

    /// One IMU scan: sensor-axis values in SI units, sampled at `monotonic_ns`.
    pub fn write_imu(&mut self, accel: [f64; 3], gyro: [f64; 3], monotonic_ns: i64) {
        if !self.connect() {
            self.dropped += 1;
            return;
        }
        let Some((layout, enabled)) = &self.layout else {
            return;
        };
        let lsb = |v: f64, scale: f64| (v / scale).round().clamp(-32768.0, 32767.0) as i16;
        let stamp = monotonic_ns + self.realtime_offset_ns.unwrap_or(0);
        let mut scan = [0u8; 64];
        for (slot, &c) in enabled.iter().enumerate() {
            let (offset, _) = layout.channels[slot];
            match c {
                0..=2 => scan[offset..offset + 2]
                    .copy_from_slice(&lsb(accel[c], ACCEL_SCALE).to_be_bytes()),
                3..=5 => scan[offset..offset + 2]
                    .copy_from_slice(&lsb(gyro[c - 3], GYRO_SCALE).to_be_bytes()),
                6 => scan[offset..offset + 2].copy_from_slice(&0i16.to_be_bytes()),
                _ => scan[offset..offset + 8].copy_from_slice(&stamp.to_le_bytes()),
            }
        }
        let bytes = &scan[..layout.scan_bytes.min(64)];
        let split = self.split_every > 0 && (self.written + 1).is_multiple_of(self.split_every);
        let Some(f) = self.fifo.as_mut() else {
            return;
        };
        let result = if split {
            // Two writes: the reader may wake between them and read half a scan.
            let half = bytes.len() / 2;
            f.write_all(&bytes[..half]).and_then(|()| {
                std::thread::yield_now();
                f.write_all(&bytes[half..])
            })
        } else {
            f.write(bytes).map(|n| {
                if n < bytes.len() {
                    // A partial write into a full pipe: finish it so the stream stays aligned.
                    let _ = f.write_all(&bytes[n..]);
                }
            })
        };
        match result {
            Ok(()) => {
                self.written += 1;
                if split {
                    self.split_writes += 1;
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => self.dropped += 1,
            Err(_) => {
                // The reader went away: wait for the next one.
                self.fifo = None;
                self.layout = None;
                self.dropped += 1;
            }
        }
    }

    /// The barometer's pressure [kPa].
    pub fn write_baro(&self, kpa: f64) {
        replace(&self.baro, &format!("{kpa:.6}\n"));
    }

    /// The magnetometer's field, sensor axes [gauss].
    pub fn write_mag(&self, gauss: [f64; 3]) {
        for (p, v) in self.mag.iter().zip(gauss) {
            replace(p, &format!("{}\n", (v / MAG_SCALE).round() as i64));
        }
    }

    /// Removes what [`create`](Self::create) made.
    pub fn remove(self) {
        for p in self.created.iter().rev() {
            if p.is_dir() {
                let _ = fs::remove_dir_all(p);
            } else {
                let _ = fs::remove_file(p);
            }
        }
    }
}

/// CLOCK_REALTIME − CLOCK_MONOTONIC [ns].
fn realtime_minus_monotonic_ns() -> i64 {
    let read = |clock| {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: a valid timespec out-pointer.
        unsafe { libc::clock_gettime(clock, &raw mut ts) };
        ts.tv_sec * 1_000_000_000 + ts.tv_nsec
    };
    read(libc::CLOCK_REALTIME) - read(libc::CLOCK_MONOTONIC)
}
