//! Linux Industrial I/O: the companion's own IMU in buffered capture, its barometer and
//! magnetometer read from sysfs (`[sensors] source = "iio"`).
//!
//! Follows the kernel's ABI (`Documentation/ABI/testing/sysfs-bus-iio`) and buffer layout
//! (`Documentation/driver-api/iio/buffers.rst`): a device is `iio:deviceN` under the sysfs
//! directory, chosen by its `name`; each enabled channel of `scan_elements/` has an
//! `_index` (its place in a scan) and a `_type` (`le:s16/16>>0`: endianness, sign, bits,
//! storage bits, shift, optional repeat); each element sits at a multiple of its storage
//! size and a scan is padded to its largest element; values are (raw + offset) · scale,
//! accelerometers in m/s², gyros in rad/s, magnetometers in gauss, pressure in kPa. The
//! timestamp channel (s64 ns) is stamped by the kernel on the clock written to
//! `current_timestamp_clock`, which this reader sets to `monotonic`, the stack's clock.
//!
//! Why not the `industrial-io` crate: it binds libiio, a C library (and its daemon's
//! network layer) to cross-compile for every companion board, for what is a dozen sysfs
//! files and one read(2); this reader allocates nothing per scan.

use std::fs;
use std::io::{ErrorKind, Read};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// Why an IIO device could not be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IioError {
    /// No device under the sysfs directory has this name.
    NoSuchDevice {
        /// The name looked for.
        name: String,
        /// The sysfs directory.
        sysfs: PathBuf,
        /// The names that are there.
        found: Vec<String>,
    },
    /// A sysfs file could not be read or written.
    Sysfs {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A channel's `_type` is not the kernel's format.
    BadScanType {
        /// The file.
        path: PathBuf,
        /// Its text.
        text: String,
    },
    /// A channel the reader needs is absent.
    MissingChannel {
        /// The device.
        device: PathBuf,
        /// The channel (`in_accel_x`).
        channel: &'static str,
    },
}

impl std::fmt::Display for IioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoSuchDevice { name, sysfs, found } => write!(
                f,
                "no IIO device named {name:?} in {} (there: {})",
                sysfs.display(),
                if found.is_empty() {
                    "none".to_owned()
                } else {
                    found.join(", ")
                }
            ),
            Self::Sysfs { path, reason } => write!(f, "{}: {reason}", path.display()),
            Self::BadScanType { path, text } => write!(
                f,
                "{}: {text:?} is not a scan type like \"le:s16/16>>0\"",
                path.display()
            ),
            Self::MissingChannel { device, channel } => write!(
                f,
                "{} has no {channel} channel in scan_elements",
                device.display()
            ),
        }
    }
}

impl std::error::Error for IioError {}

fn sysfs_error(path: &Path, e: &std::io::Error) -> IioError {
    IioError::Sysfs {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Reads a sysfs attribute, trimmed.
pub fn read_attribute(path: &Path) -> Result<String, IioError> {
    fs::read_to_string(path)
        .map(|s| s.trim().to_owned())
        .map_err(|e| sysfs_error(path, &e))
}

/// Writes a sysfs attribute.
pub fn write_attribute(path: &Path, value: &str) -> Result<(), IioError> {
    fs::write(path, value).map_err(|e| sysfs_error(path, &e))
}

/// Reads a number attribute.
pub fn read_number(path: &Path) -> Result<f64, IioError> {
    let text = read_attribute(path)?;
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| IioError::Sysfs {
            path: path.to_path_buf(),
            reason: format!("{text:?} is not a number"),
        })
}

/// The device directory named `name` under `sysfs`.
pub fn find_device(sysfs: &Path, name: &str) -> Result<PathBuf, IioError> {
    let entries = fs::read_dir(sysfs).map_err(|e| sysfs_error(sysfs, &e))?;
    let mut found = Vec::new();
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("iio:device"))
        })
        .collect();
    dirs.sort();
    for dir in dirs {
        if let Ok(n) = read_attribute(&dir.join("name")) {
            if n == name {
                return Ok(dir);
            }
            found.push(n);
        }
    }
    Err(IioError::NoSuchDevice {
        name: name.to_owned(),
        sysfs: sysfs.to_path_buf(),
        found,
    })
}

/// One channel's storage in a scan (`scan_elements/*_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScanType {
    /// Big-endian.
    pub big_endian: bool,
    /// Two's complement.
    pub signed: bool,
    /// Valid bits.
    pub bits: u8,
    /// Bits of storage (8, 16, 32 or 64).
    pub storage_bits: u8,
    /// Right shift before the valid bits.
    pub shift: u8,
    /// Repeat count (1 without `X`).
    pub repeat: u8,
}

impl ScanType {
    /// Parses the kernel's `[be|le]:[s|u]bits/storagebits[Xrepeat]>>shift`.
    pub fn parse(text: &str) -> Option<Self> {
        let (endian, rest) = text.trim().split_once(':')?;
        let big_endian = match endian {
            "be" => true,
            "le" => false,
            _ => return None,
        };
        let signed = match rest.as_bytes().first()? {
            b's' => true,
            b'u' => false,
            _ => return None,
        };
        let (sizes, shift) = rest[1..].split_once(">>")?;
        let (bits, storage) = sizes.split_once('/')?;
        let (storage, repeat) = match storage.split_once('X') {
            Some((s, r)) => (s, r.parse::<u8>().ok()?),
            None => (storage, 1),
        };
        let t = Self {
            big_endian,
            signed,
            bits: bits.parse().ok()?,
            storage_bits: storage.parse().ok()?,
            shift: shift.parse().ok()?,
            repeat,
        };
        let valid = matches!(t.storage_bits, 8 | 16 | 32 | 64)
            && t.bits >= 1
            && u32::from(t.bits) + u32::from(t.shift) <= u32::from(t.storage_bits)
            && t.repeat >= 1;
        valid.then_some(t)
    }

    /// Bytes of one element.
    pub const fn bytes(self) -> usize {
        self.storage_bits as usize / 8
    }

    /// The value of the element in `bytes` (exactly [`bytes`](Self::bytes) long).
    pub fn value(self, bytes: &[u8]) -> i64 {
        let mut word = [0u8; 8];
        let n = self.bytes().min(bytes.len());
        let raw = if self.big_endian {
            word[8 - n..].copy_from_slice(&bytes[..n]);
            u64::from_be_bytes(word)
        } else {
            word[..n].copy_from_slice(&bytes[..n]);
            u64::from_le_bytes(word)
        };
        let shifted = raw >> self.shift;
        let bits = u32::from(self.bits);
        let masked = if bits >= 64 {
            shifted
        } else {
            shifted & ((1u64 << bits) - 1)
        };
        if self.signed && bits < 64 && masked & (1u64 << (bits - 1)) != 0 {
            (masked | !((1u64 << bits) - 1)) as i64
        } else {
            masked as i64
        }
    }
}

/// Where each channel of a scan is: offsets by the kernel's alignment rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanLayout {
    /// (offset, type) per channel, in the order given to [`ScanLayout::new`].
    pub channels: Vec<(usize, ScanType)>,
    /// Bytes of one scan.
    pub scan_bytes: usize,
}

impl ScanLayout {
    /// The layout of channels given as (scan index, type); enabled channels only.
    pub fn new(channels: &[(u32, ScanType)]) -> Self {
        let mut order: Vec<usize> = (0..channels.len()).collect();
        order.sort_by_key(|i| channels[*i].0);
        let mut offsets = vec![0usize; channels.len()];
        let (mut at, mut largest) = (0usize, 1usize);
        for i in order {
            let t = channels[i].1;
            let size = t.bytes();
            at = at.div_ceil(size) * size;
            offsets[i] = at;
            at += size * usize::from(t.repeat);
            largest = largest.max(size);
        }
        Self {
            channels: channels
                .iter()
                .zip(offsets)
                .map(|((_, t), o)| (o, *t))
                .collect(),
            scan_bytes: at.div_ceil(largest) * largest,
        }
    }

    /// Channel `i` of `scan`.
    pub fn value(&self, scan: &[u8], i: usize) -> i64 {
        let (offset, t) = self.channels[i];
        t.value(&scan[offset..offset + t.bytes()])
    }
}

/// A channel's conversion: value = (raw + offset) · scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conversion {
    /// `_offset` (0 when absent).
    pub offset: f64,
    /// `_scale`.
    pub scale: f64,
}

impl Conversion {
    /// The converted value.
    pub fn apply(self, raw: i64) -> f64 {
        (raw as f64 + self.offset) * self.scale
    }
}

/// The conversion of `channel` (`in_accel_x`) of `device`: its own `_scale`/`_offset`, else
/// its type's shared ones (`in_accel_scale`).
pub fn conversion(device: &Path, channel: &str) -> Result<Conversion, IioError> {
    let shared = channel
        .rsplit_once('_')
        .map_or(channel, |(kind, _)| kind)
        .to_owned();
    let attribute = |suffix: &str| -> Option<PathBuf> {
        [channel, shared.as_str()]
            .iter()
            .map(|c| device.join(format!("{c}_{suffix}")))
            .find(|p| p.exists())
    };
    let scale = match attribute("scale") {
        Some(p) => read_number(&p)?,
        None => 1.0,
    };
    let offset = match attribute("offset") {
        Some(p) => read_number(&p)?,
        None => 0.0,
    };
    Ok(Conversion { offset, scale })
}

/// The IMU channels, in the order of [`ImuScan`]'s fields.
pub const IMU_CHANNELS: [&str; 7] = [
    "in_accel_x",
    "in_accel_y",
    "in_accel_z",
    "in_anglvel_x",
    "in_anglvel_y",
    "in_anglvel_z",
    "in_timestamp",
];

/// One IMU scan, converted: sensor axes, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuScan {
    /// Specific force [m/s²].
    pub accel: [f64; 3],
    /// Angular rate [rad/s].
    pub gyro: [f64; 3],
    /// The kernel's timestamp [ns] on `current_timestamp_clock`.
    pub timestamp_ns: i64,
}

/// The IMU's buffered capture: the channels enabled, the buffer on, the node open.
#[derive(Debug)]
pub struct BufferedImu {
    device: PathBuf,
    node: fs::File,
    layout: ScanLayout,
    conversions: [Conversion; 6],
    pending: Vec<u8>,
    /// The device's `sampling_frequency` [Hz], if it has one.
    pub sampling_hz: Option<f64>,
    /// Reads that ended inside a scan.
    pub short_reads: u64,
    /// Scans decoded.
    pub scans: u64,
}

impl BufferedImu {
    /// Sets the device up for buffered capture (channels, timestamp clock, trigger, buffer)
    /// and opens its node under `dev`.
    pub fn open(device: &Path, dev: &Path, trigger: &str) -> Result<Self, IioError> {
        let scan = device.join("scan_elements");
        let buffer = ["buffer", "buffer0"]
            .iter()
            .map(|b| device.join(b))
            .find(|p| p.join("enable").exists())
            .unwrap_or_else(|| device.join("buffer"));
        // A buffer left on by a previous run must be off to change the channels.
        let _ = write_attribute(&buffer.join("enable"), "0");
        let mut channels = Vec::with_capacity(IMU_CHANNELS.len());
        for channel in IMU_CHANNELS {
            let en = scan.join(format!("{channel}_en"));
            if !en.exists() {
                return Err(IioError::MissingChannel {
                    device: device.to_path_buf(),
                    channel,
                });
            }
            write_attribute(&en, "1")?;
            let index = read_number(&scan.join(format!("{channel}_index")))? as u32;
            let type_path = scan.join(format!("{channel}_type"));
            let text = read_attribute(&type_path)?;
            let t = ScanType::parse(&text).ok_or_else(|| IioError::BadScanType {
                path: type_path.clone(),
                text: text.clone(),
            })?;
            channels.push((index, t));
        }
        // Every other channel off: the scan holds only what is read.
        if let Ok(entries) = fs::read_dir(&scan) {
            for e in entries.filter_map(Result::ok) {
                let name = e.file_name().to_string_lossy().into_owned();
                if let Some(channel) = name.strip_suffix("_en")
                    && !IMU_CHANNELS.contains(&channel)
                {
                    let _ = write_attribute(&e.path(), "0");
                }
            }
        }
        let clock = device.join("current_timestamp_clock");
        if clock.exists() && read_attribute(&clock)? != "monotonic" {
            write_attribute(&clock, "monotonic\n")?;
            let now = read_attribute(&clock)?;
            if now != "monotonic" {
                return Err(IioError::Sysfs {
                    path: clock,
                    reason: format!("is {now:?} after writing \"monotonic\""),
                });
            }
        }
        if !trigger.is_empty() {
            write_attribute(&device.join("trigger/current_trigger"), trigger)?;
        }
        let mut conversions = [Conversion {
            offset: 0.0,
            scale: 1.0,
        }; 6];
        for (c, channel) in conversions.iter_mut().zip(IMU_CHANNELS) {
            *c = conversion(device, channel)?;
        }
        let _ = write_attribute(&buffer.join("length"), "128");
        write_attribute(&buffer.join("enable"), "1")?;
        let name = device.file_name().map(|n| n.to_owned()).unwrap_or_default();
        let node_path = dev.join(&name);
        let node = fs::OpenOptions::new()
            .read(true)
            .custom_flags_nonblocking()
            .open(&node_path)
            .map_err(|e| sysfs_error(&node_path, &e))?;
        let layout = ScanLayout::new(&channels);
        Ok(Self {
            device: device.to_path_buf(),
            node,
            pending: Vec::with_capacity(layout.scan_bytes * 64),
            layout,
            conversions,
            sampling_hz: read_number(&device.join("sampling_frequency")).ok(),
            short_reads: 0,
            scans: 0,
        })
    }

    /// The device's sysfs directory.
    pub fn device(&self) -> &Path {
        &self.device
    }

    /// Bytes of one scan.
    pub fn scan_bytes(&self) -> usize {
        self.layout.scan_bytes
    }

    /// Waits up to `timeout_ms` for data, reads what is there, and calls `scan` with each
    /// whole scan in order. `Ok(false)` when the node reported its end (the writer went
    /// away).
    pub fn read(
        &mut self,
        timeout_ms: i32,
        mut scan: impl FnMut(ImuScan),
    ) -> std::io::Result<bool> {
        let mut pfd = libc::pollfd {
            fd: self.node.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd for the duration of the call.
        let ready = unsafe { libc::poll(&raw mut pfd, 1, timeout_ms) };
        if ready < 0 {
            let e = std::io::Error::last_os_error();
            return if e.kind() == ErrorKind::Interrupted {
                Ok(true)
            } else {
                Err(e)
            };
        }
        if ready == 0 {
            return Ok(true);
        }
        let mut chunk = [0u8; 4096];
        let mut open = true;
        loop {
            match self.node.read(&mut chunk) {
                Ok(0) => {
                    open = pfd.revents & libc::POLLHUP == 0;
                    break;
                }
                Ok(n) => self.pending.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        let size = self.layout.scan_bytes;
        if !self.pending.len().is_multiple_of(size) {
            self.short_reads += 1;
        }
        let whole = self.pending.len() / size * size;
        for s in self.pending[..whole].chunks_exact(size) {
            self.scans += 1;
            let v = |i: usize| self.conversions[i].apply(self.layout.value(s, i));
            scan(ImuScan {
                accel: [v(0), v(1), v(2)],
                gyro: [v(3), v(4), v(5)],
                timestamp_ns: self.layout.value(s, 6),
            });
        }
        self.pending.drain(..whole);
        Ok(open)
    }
}

impl Drop for BufferedImu {
    fn drop(&mut self) {
        for b in ["buffer", "buffer0"] {
            let p = self.device.join(b).join("enable");
            if p.exists() {
                let _ = write_attribute(&p, "0");
            }
        }
    }
}

/// `OpenOptions` with O_NONBLOCK.
trait NonBlocking {
    fn custom_flags_nonblocking(&mut self) -> &mut Self;
}

impl NonBlocking for fs::OpenOptions {
    fn custom_flags_nonblocking(&mut self) -> &mut Self {
        std::os::unix::fs::OpenOptionsExt::custom_flags(self, libc::O_NONBLOCK)
    }
}

/// A barometer read from sysfs: `in_pressure_input` [kPa], else raw · scale.
#[derive(Debug, Clone)]
pub struct SysfsBarometer {
    input: Option<PathBuf>,
    raw: PathBuf,
    conversion: Conversion,
}

impl SysfsBarometer {
    /// The barometer of device directory `device`.
    pub fn open(device: &Path) -> Result<Self, IioError> {
        let input = device.join("in_pressure_input");
        if input.exists() {
            read_number(&input)?;
            return Ok(Self {
                input: Some(input),
                raw: PathBuf::new(),
                conversion: Conversion {
                    offset: 0.0,
                    scale: 1.0,
                },
            });
        }
        let raw = device.join("in_pressure_raw");
        if !raw.exists() {
            return Err(IioError::MissingChannel {
                device: device.to_path_buf(),
                channel: "in_pressure_input",
            });
        }
        Ok(Self {
            input: None,
            conversion: conversion(device, "in_pressure")?,
            raw,
        })
    }

    /// The pressure now [kPa].
    pub fn read_kpa(&self) -> Result<f64, IioError> {
        match &self.input {
            Some(p) => read_number(p),
            None => Ok(self.conversion.apply(read_number(&self.raw)? as i64)),
        }
    }
}

/// A magnetometer read from sysfs: `in_magn_{x,y,z}_raw` with their conversions [gauss].
#[derive(Debug, Clone)]
pub struct SysfsMagnetometer {
    raw: [PathBuf; 3],
    conversions: [Conversion; 3],
}

impl SysfsMagnetometer {
    /// The magnetometer of device directory `device`.
    pub fn open(device: &Path) -> Result<Self, IioError> {
        const AXES: [&str; 3] = ["in_magn_x", "in_magn_y", "in_magn_z"];
        let mut conversions = [Conversion {
            offset: 0.0,
            scale: 1.0,
        }; 3];
        for (c, axis) in conversions.iter_mut().zip(AXES) {
            if !device.join(format!("{axis}_raw")).exists() {
                return Err(IioError::MissingChannel {
                    device: device.to_path_buf(),
                    channel: axis,
                });
            }
            *c = conversion(device, axis)?;
        }
        Ok(Self {
            raw: AXES.map(|a| device.join(format!("{a}_raw"))),
            conversions,
        })
    }

    /// The field now, sensor axes [gauss].
    pub fn read_gauss(&self) -> Result<[f64; 3], IioError> {
        let mut out = [0.0; 3];
        for ((o, p), c) in out.iter_mut().zip(&self.raw).zip(self.conversions) {
            *o = c.apply(read_number(p)? as i64);
        }
        Ok(out)
    }
}

#[cfg(test)]
#[path = "iio_tests.rs"]
mod tests;
