//! Reads a whole ULog file back: what `rtflight log` and the tests use. Corrupt input is an
//! [`UlogError`] naming the byte offset and what is wrong, never a panic; a file cut short
//! inside the data section (a killed logger) reads up to its last whole message and says
//! where it was cut.

use crate::{MAGIC, Type, kind};
use std::fmt;

/// Why a file is not a readable ULog.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum UlogError {
    /// It does not start with the ULog magic.
    NotUlog,
    /// It ends before its header or definitions are complete.
    Truncated {
        /// Where the incomplete part starts.
        offset: usize,
        /// What was being read.
        what: &'static str,
    },
    /// A message contradicts the format.
    Corrupt {
        /// Offset of the message.
        offset: usize,
        /// What is wrong.
        why: String,
    },
}

impl fmt::Display for UlogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UlogError::NotUlog => write!(f, "not a ULog file (no ULog magic at the start)"),
            UlogError::Truncated { offset, what } => {
                write!(f, "ULog file ends at byte {offset}, inside its {what}")
            }
            UlogError::Corrupt { offset, why } => {
                write!(f, "corrupt ULog message at byte {offset}: {why}")
            }
        }
    }
}

impl std::error::Error for UlogError {}

/// A field's type: a primitive, or another format (nested).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FieldType {
    /// A primitive.
    Primitive(Type),
    /// A nested format, by name.
    Nested(String),
}

/// One field of a parsed format.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParsedField {
    /// Type.
    pub ty: FieldType,
    /// Array length (1: scalar).
    pub len: usize,
    /// Name.
    pub name: String,
}

/// A parsed format definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Format {
    /// Message name.
    pub name: String,
    /// Fields in layout order.
    pub fields: Vec<ParsedField>,
}

/// A value of an information message or parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A string (`char[n]`).
    Text(String),
    /// An integer type.
    Int(i64),
    /// `float` or `double`.
    Float(f64),
    /// Any other type, raw.
    Raw(Vec<u8>),
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Text(s) => f.write_str(s),
            Value::Int(v) => write!(f, "{v}"),
            Value::Float(v) => write!(f, "{v}"),
            Value::Raw(b) => write!(f, "{} bytes", b.len()),
        }
    }
}

/// A logged string.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Logged {
    /// Level ('0'..'7').
    pub level: u8,
    /// Time [µs].
    pub timestamp_us: u64,
    /// Text.
    pub text: String,
}

/// A subscription and its data.
#[derive(Debug, Clone, PartialEq)]
pub struct Subscription {
    /// Message id its data carry.
    pub msg_id: u16,
    /// Instance.
    pub multi_id: u8,
    /// Message (format) name.
    pub name: String,
    /// Bytes per sample.
    pub row_size: usize,
    /// Samples, back to back.
    pub data: Vec<u8>,
    /// Layout: (field name with `[i]` for array elements, type, offset) of every primitive.
    pub layout: Vec<(String, Type, usize)>,
}

impl Subscription {
    /// Samples logged.
    pub fn len(&self) -> usize {
        self.data.len().checked_div(self.row_size).unwrap_or(0)
    }

    /// `true` when nothing was logged.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every sample's value of primitive field `name` (`q[0]` for an array element), as
    /// `f64`; `None` if the format has no such field.
    pub fn values(&self, name: &str) -> Option<Vec<f64>> {
        let (_, ty, offset) = self.layout.iter().find(|(n, _, _)| n == name)?;
        Some(
            self.data
                .chunks_exact(self.row_size)
                .map(|row| decode(*ty, &row[*offset..*offset + ty.size()]))
                .collect(),
        )
    }

    /// Every sample's `timestamp` [µs].
    pub fn timestamps(&self) -> Vec<u64> {
        self.data
            .chunks_exact(self.row_size)
            .map(|row| u64::from_le_bytes(array8(&row[..8])))
            .collect()
    }
}

fn array8(b: &[u8]) -> [u8; 8] {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    a
}

fn decode(ty: Type, b: &[u8]) -> f64 {
    let mut a = [0u8; 8];
    a[..b.len()].copy_from_slice(b);
    match ty {
        Type::I8 => f64::from(b[0] as i8),
        Type::U8 | Type::Bool | Type::Char => f64::from(b[0]),
        Type::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
        Type::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
        Type::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        Type::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        Type::I64 => i64::from_le_bytes(a) as f64,
        Type::U64 => u64::from_le_bytes(a) as f64,
        Type::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        Type::F64 => f64::from_le_bytes(a),
    }
}

/// A parsed ULog file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Ulog {
    /// Start time from the header [µs].
    pub timestamp_us: u64,
    /// Format definitions.
    pub formats: Vec<Format>,
    /// Information messages (key name, value).
    pub info: Vec<(String, Value)>,
    /// Parameters (name, value).
    pub params: Vec<(String, Value)>,
    /// Subscriptions with their data.
    pub subscriptions: Vec<Subscription>,
    /// Logged strings.
    pub logged: Vec<Logged>,
    /// Dropouts: (time of the last sample before it [µs], duration [ms]).
    pub dropouts: Vec<(u64, u16)>,
    /// Where the file was cut inside a message, if it was (the rest is dropped).
    pub truncated_at: Option<usize>,
}

struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn take(&mut self, n: usize) -> Option<&[u8]> {
        let end = self.at.checked_add(n)?;
        let s = self.bytes.get(self.at..end)?;
        self.at = end;
        Some(s)
    }
}

fn corrupt(offset: usize, why: impl Into<String>) -> UlogError {
    UlogError::Corrupt {
        offset,
        why: why.into(),
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).trim_end_matches('\0').to_owned()
}

/// Parses `type[n] name` (or `type name`).
fn parse_field(s: &str) -> Option<(String, usize, String)> {
    let (ty, name) = s.trim().split_once(' ')?;
    let (base, len) = match ty.split_once('[') {
        Some((base, rest)) => (base, rest.strip_suffix(']')?.parse().ok()?),
        None => (ty, 1),
    };
    (!base.is_empty() && !name.is_empty()).then(|| (base.to_owned(), len, name.trim().to_owned()))
}

fn parse_format(offset: usize, s: &str) -> Result<Format, UlogError> {
    let (name, fields) = s
        .split_once(':')
        .ok_or_else(|| corrupt(offset, format!("format {s:?} has no ':'")))?;
    let mut parsed = Vec::new();
    for f in fields.split(';').filter(|f| !f.trim().is_empty()) {
        let (ty, len, fname) =
            parse_field(f).ok_or_else(|| corrupt(offset, format!("bad field {f:?} in {name}")))?;
        let ty = match Type::from_name(&ty) {
            Some(t) => FieldType::Primitive(t),
            None => FieldType::Nested(ty),
        };
        parsed.push(ParsedField {
            ty,
            len,
            name: fname,
        });
    }
    Ok(Format {
        name: name.to_owned(),
        fields: parsed,
    })
}

/// Appends the primitive layout of format `name` at `base` to `out`; returns its size.
fn layout(
    formats: &[Format],
    name: &str,
    prefix: &str,
    base: usize,
    depth: usize,
    out: &mut Vec<(String, Type, usize)>,
) -> Result<usize, String> {
    if depth > 8 {
        return Err(format!("format {name} nests too deeply"));
    }
    let format = formats
        .iter()
        .find(|f| f.name == name)
        .ok_or_else(|| format!("no format {name:?} was defined"))?;
    let mut at = base;
    for f in &format.fields {
        for i in 0..f.len {
            let fname = if f.len == 1 {
                format!("{prefix}{}", f.name)
            } else {
                format!("{prefix}{}[{i}]", f.name)
            };
            match &f.ty {
                FieldType::Primitive(t) => {
                    if !f.name.starts_with("_padding") {
                        out.push((fname, *t, at));
                    }
                    at += t.size();
                }
                FieldType::Nested(n) => {
                    at += layout(formats, n, &format!("{fname}."), at, depth + 1, out)?;
                }
            }
        }
    }
    Ok(at - base)
}

fn key_value(offset: usize, payload: &[u8]) -> Result<(String, Value), UlogError> {
    let key_len = usize::from(
        *payload
            .first()
            .ok_or_else(|| corrupt(offset, "empty key"))?,
    );
    let key = payload
        .get(1..1 + key_len)
        .ok_or_else(|| corrupt(offset, "key longer than the message"))?;
    let key = text(key);
    let value = &payload[1 + key_len..];
    let (ty, _, name) =
        parse_field(&key).ok_or_else(|| corrupt(offset, format!("bad key {key:?}")))?;
    let v = match (Type::from_name(&ty), value.len()) {
        (Some(Type::Char), _) => Value::Text(text(value)),
        (Some(Type::F32), 4) => Value::Float(decode(Type::F32, value)),
        (Some(Type::F64), 8) => Value::Float(decode(Type::F64, value)),
        (Some(t @ (Type::I8 | Type::U8 | Type::I16 | Type::U16 | Type::I32 | Type::U32)), n)
        | (Some(t @ (Type::I64 | Type::U64)), n)
            if n == t.size() =>
        {
            Value::Int(decode(t, value) as i64)
        }
        _ => Value::Raw(value.to_vec()),
    };
    Ok((name, v))
}

impl Ulog {
    /// Parses a whole file.
    pub fn parse(bytes: &[u8]) -> Result<Ulog, UlogError> {
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            return Err(UlogError::NotUlog);
        }
        let mut c = Cursor { bytes, at: 0 };
        let header = c.take(16).ok_or(UlogError::Truncated {
            offset: 0,
            what: "file header",
        })?;
        let mut log = Ulog {
            timestamp_us: u64::from_le_bytes(array8(&header[8..16])),
            ..Ulog::default()
        };
        let mut in_data = false;
        let mut last_timestamp = log.timestamp_us;
        while c.at < bytes.len() {
            let offset = c.at;
            let Some(head) = c.take(3) else {
                return log.cut(offset, in_data);
            };
            let size = usize::from(u16::from_le_bytes([head[0], head[1]]));
            let kind = head[2];
            let Some(payload) = c.take(size) else {
                return log.cut(offset, in_data);
            };
            match kind {
                kind::FLAG_BITS => {
                    if payload.len() < 40 {
                        return Err(corrupt(offset, "flag bits shorter than 40 bytes"));
                    }
                    // Incompatible flags other than "data appended" (bit 0 of byte 0) mean
                    // this reader cannot interpret the file.
                    if payload[8] & !1 != 0 || payload[9..16].iter().any(|b| *b != 0) {
                        return Err(corrupt(offset, "unknown incompatible flag bits"));
                    }
                }
                kind::FORMAT => {
                    let f = parse_format(offset, &text(payload))?;
                    log.formats.push(f);
                }
                kind::INFO | kind::INFO_MULTIPLE => {
                    let p = if kind == kind::INFO_MULTIPLE {
                        payload.get(1..).unwrap_or(&[])
                    } else {
                        payload
                    };
                    log.info.push(key_value(offset, p)?);
                }
                kind::PARAMETER => log.params.push(key_value(offset, payload)?),
                kind::PARAMETER_DEFAULT => {}
                kind::ADD_LOGGED => {
                    in_data = true;
                    if payload.len() < 4 {
                        return Err(corrupt(offset, "subscription shorter than 4 bytes"));
                    }
                    let multi_id = payload[0];
                    let msg_id = u16::from_le_bytes([payload[1], payload[2]]);
                    let name = text(&payload[3..]);
                    if log.subscriptions.iter().any(|s| s.msg_id == msg_id) {
                        return Err(corrupt(
                            offset,
                            format!("message id {msg_id} subscribed twice"),
                        ));
                    }
                    let mut fields = Vec::new();
                    let row_size = layout(&log.formats, &name, "", 0, 0, &mut fields)
                        .map_err(|why| corrupt(offset, format!("subscription of {name}: {why}")))?;
                    if !fields
                        .first()
                        .is_some_and(|(n, t, o)| n == "timestamp" && *t == Type::U64 && *o == 0)
                    {
                        return Err(corrupt(
                            offset,
                            format!("{name} does not start with uint64_t timestamp"),
                        ));
                    }
                    log.subscriptions.push(Subscription {
                        msg_id,
                        multi_id,
                        name,
                        row_size,
                        data: Vec::new(),
                        layout: fields,
                    });
                }
                kind::REMOVE_LOGGED | kind::SYNC | kind::LOGGING_TAGGED => {}
                kind::DATA => {
                    in_data = true;
                    if payload.len() < 2 {
                        return Err(corrupt(offset, "data message without a message id"));
                    }
                    let msg_id = u16::from_le_bytes([payload[0], payload[1]]);
                    let sub = log
                        .subscriptions
                        .iter_mut()
                        .find(|s| s.msg_id == msg_id)
                        .ok_or_else(|| {
                            corrupt(
                                offset,
                                format!("data of message id {msg_id}, never subscribed"),
                            )
                        })?;
                    let row = &payload[2..];
                    if row.len() != sub.row_size {
                        return Err(corrupt(
                            offset,
                            format!(
                                "{} sample of {} bytes, its format says {}",
                                sub.name,
                                row.len(),
                                sub.row_size
                            ),
                        ));
                    }
                    last_timestamp = u64::from_le_bytes(array8(row));
                    sub.data.extend_from_slice(row);
                }
                kind::LOGGING => {
                    if payload.len() < 9 {
                        return Err(corrupt(offset, "logged string shorter than 9 bytes"));
                    }
                    log.logged.push(Logged {
                        level: payload[0],
                        timestamp_us: u64::from_le_bytes(array8(&payload[1..9])),
                        text: text(&payload[9..]),
                    });
                }
                kind::DROPOUT => {
                    if payload.len() < 2 {
                        return Err(corrupt(offset, "dropout shorter than 2 bytes"));
                    }
                    log.dropouts
                        .push((last_timestamp, u16::from_le_bytes([payload[0], payload[1]])));
                }
                // Unknown message types are skipped (the spec's forward compatibility).
                _ => {}
            }
        }
        Ok(log)
    }

    fn cut(mut self, offset: usize, in_data: bool) -> Result<Ulog, UlogError> {
        if !in_data {
            return Err(UlogError::Truncated {
                offset,
                what: "definitions section",
            });
        }
        self.truncated_at = Some(offset);
        Ok(self)
    }

    /// The subscription of topic `name` (instance 0).
    pub fn topic(&self, name: &str) -> Option<&Subscription> {
        self.subscriptions
            .iter()
            .find(|s| s.name == name && s.multi_id == 0)
    }

    /// Parameter `name`.
    pub fn param(&self, name: &str) -> Option<&Value> {
        self.params.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }

    /// Information `name`.
    pub fn info(&self, name: &str) -> Option<&Value> {
        self.info.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
}
