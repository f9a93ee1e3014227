//! Encodes ULog messages onto the end of a caller-owned buffer; the caller decides when
//! and where the bytes are written (the logger's writer thread, a test's `Vec`).

use crate::{Field, MAGIC, SYNC_MAGIC, VERSION, kind};
use std::fmt;

/// A message longer than ULog's 16-bit size field allows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TooLong {
    /// Message type.
    pub kind: u8,
    /// Payload size asked for.
    pub size: usize,
}

impl fmt::Display for TooLong {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "ULog message '{}' of {} bytes is longer than 65535",
            self.kind as char, self.size
        )
    }
}

impl std::error::Error for TooLong {}

/// Severity of a logged string (PX4's, as the ASCII digits '0'..'7' ULog stores).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// System unusable.
    Emergency = b'0' as isize,
    /// Immediate action needed.
    Alert = b'1' as isize,
    /// Critical.
    Critical = b'2' as isize,
    /// Error.
    Error = b'3' as isize,
    /// Warning (failsafes, restarts).
    Warning = b'4' as isize,
    /// Normal but significant.
    Notice = b'5' as isize,
    /// Informational (mode changes).
    Info = b'6' as isize,
    /// Debug.
    Debug = b'7' as isize,
}

/// Appends ULog messages to `out`.
pub struct Writer<'a> {
    out: &'a mut Vec<u8>,
}

impl<'a> Writer<'a> {
    /// A writer appending to `out`.
    pub fn new(out: &'a mut Vec<u8>) -> Self {
        Self { out }
    }

    fn message(&mut self, kind: u8, parts: &[&[u8]]) -> Result<(), TooLong> {
        let size: usize = parts.iter().map(|p| p.len()).sum();
        let size16 = u16::try_from(size).map_err(|_| TooLong { kind, size })?;
        self.out.extend_from_slice(&size16.to_le_bytes());
        self.out.push(kind);
        for p in parts {
            self.out.extend_from_slice(p);
        }
        Ok(())
    }

    /// The 16-byte file header: magic, version, and the log's start time [µs].
    pub fn header(&mut self, timestamp_us: u64) {
        self.out.extend_from_slice(&MAGIC);
        self.out.push(VERSION);
        self.out.extend_from_slice(&timestamp_us.to_le_bytes());
    }

    /// The flag bits message (no compatibility flags, no appended data); written right after
    /// the header.
    pub fn flag_bits(&mut self) -> Result<(), TooLong> {
        self.message(kind::FLAG_BITS, &[&[0u8; 40]])
    }

    /// The format of message `name`: `name:type field;type[n] field;…`.
    pub fn format(&mut self, name: &str, fields: &[Field]) -> Result<(), TooLong> {
        let mut text = String::with_capacity(64 + fields.len() * 24);
        text.push_str(name);
        text.push(':');
        for f in fields {
            text.push_str(f.ty.name());
            if f.len != 1 {
                text.push('[');
                text.push_str(&f.len.to_string());
                text.push(']');
            }
            text.push(' ');
            text.push_str(f.name);
            text.push(';');
        }
        self.message(kind::FORMAT, &[text.as_bytes()])
    }

    fn key_value(&mut self, kind: u8, key: &str, value: &[u8]) -> Result<(), TooLong> {
        let key_len = u8::try_from(key.len()).map_err(|_| TooLong {
            kind,
            size: key.len(),
        })?;
        self.message(kind, &[&[key_len], key.as_bytes(), value])
    }

    /// Information `name` as a string (`char[len] name`).
    pub fn info_str(&mut self, name: &str, value: &str) -> Result<(), TooLong> {
        let key = format!("char[{}] {name}", value.len());
        self.key_value(kind::INFO, &key, value.as_bytes())
    }

    /// Information `name` as a `uint32_t`.
    pub fn info_u32(&mut self, name: &str, value: u32) -> Result<(), TooLong> {
        self.key_value(
            kind::INFO,
            &format!("uint32_t {name}"),
            &value.to_le_bytes(),
        )
    }

    /// Information `name` as a `uint64_t`.
    pub fn info_u64(&mut self, name: &str, value: u64) -> Result<(), TooLong> {
        self.key_value(
            kind::INFO,
            &format!("uint64_t {name}"),
            &value.to_le_bytes(),
        )
    }

    /// Parameter `name` (a PX4 name) as a `float`.
    pub fn param_f32(&mut self, name: &str, value: f32) -> Result<(), TooLong> {
        self.key_value(
            kind::PARAMETER,
            &format!("float {name}"),
            &value.to_le_bytes(),
        )
    }

    /// Parameter `name` as an `int32_t`.
    pub fn param_i32(&mut self, name: &str, value: i32) -> Result<(), TooLong> {
        self.key_value(
            kind::PARAMETER,
            &format!("int32_t {name}"),
            &value.to_le_bytes(),
        )
    }

    /// Subscribes instance `multi_id` of message `name` under `msg_id` (the id its data
    /// messages carry).
    pub fn add_logged(&mut self, multi_id: u8, msg_id: u16, name: &str) -> Result<(), TooLong> {
        self.message(
            kind::ADD_LOGGED,
            &[&[multi_id], &msg_id.to_le_bytes(), name.as_bytes()],
        )
    }

    /// One sample of subscription `msg_id`: `payload` laid out as its format says, starting
    /// with the `uint64_t timestamp` [µs].
    pub fn data(&mut self, msg_id: u16, payload: &[u8]) -> Result<(), TooLong> {
        self.message(kind::DATA, &[&msg_id.to_le_bytes(), payload])
    }

    /// A logged string at `timestamp_us`.
    pub fn logging(&mut self, level: Level, timestamp_us: u64, text: &str) -> Result<(), TooLong> {
        self.message(
            kind::LOGGING,
            &[&[level as u8], &timestamp_us.to_le_bytes(), text.as_bytes()],
        )
    }

    /// A sync marker.
    pub fn sync(&mut self) -> Result<(), TooLong> {
        self.message(kind::SYNC, &[&SYNC_MAGIC])
    }

    /// A dropout: `duration_ms` of data were lost here.
    pub fn dropout(&mut self, duration_ms: u16) -> Result<(), TooLong> {
        self.message(kind::DROPOUT, &[&duration_ms.to_le_bytes()])
    }
}

/// Lays out one data payload field by field, in format order (ULog data is packed).
#[derive(Debug, Default)]
pub struct Payload {
    bytes: Vec<u8>,
}

impl Payload {
    /// An empty payload with room for `capacity` bytes.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            bytes: Vec::with_capacity(capacity),
        }
    }

    /// Clears the payload for the next sample (keeps its memory).
    pub fn clear(&mut self) {
        self.bytes.clear();
    }

    /// The bytes laid out so far.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// Appends a `uint64_t`.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.bytes.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// Appends a `uint32_t`.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.bytes.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// Appends a `uint16_t`.
    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.bytes.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// Appends a `uint8_t`.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.bytes.push(v);
        self
    }

    /// Appends a `bool`.
    pub fn bool(&mut self, v: bool) -> &mut Self {
        self.bytes.push(u8::from(v));
        self
    }

    /// Appends a `float`.
    pub fn f32(&mut self, v: f32) -> &mut Self {
        self.bytes.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// Appends a `double`.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.bytes.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// Appends `float[n]`.
    pub fn f32s(&mut self, v: &[f32]) -> &mut Self {
        for x in v {
            self.f32(*x);
        }
        self
    }
}
