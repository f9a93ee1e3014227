//! PX4's ULog flight-log format (PX4 `src/modules/logger/messages.h`; the spec is
//! docs.px4.io "ULog File Format"), the format Flight Review, PlotJuggler and `pyulog` read.
//!
//! - [`writer`] encodes the file header, the definitions section (flag bits, formats,
//!   information, parameters) and the data section (subscriptions, data, logged strings,
//!   sync and dropout markers) into a caller-owned `Vec<u8>`: no I/O, no clock.
//! - [`reader`] parses a whole file back; corrupt input is an error that says where and
//!   why, and a file cut short inside the data section (a killed logger) reads up to its
//!   last whole message.
//! - [`topics`] defines rtflight's logged topics with PX4's topic and field names, and
//!   encodes each sample.

pub mod flight_log;
pub mod reader;
pub mod topics;
pub mod writer;

pub use reader::{Ulog, UlogError};
pub use writer::Writer;

/// The 7 magic bytes that open every ULog file, then the version (1).
pub const MAGIC: [u8; 7] = [0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35];
/// The file format version written.
pub const VERSION: u8 = 1;
/// The sync message's payload (lets a reader find the next message after corruption).
pub const SYNC_MAGIC: [u8; 8] = [0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12];

/// Message types (the byte after the 2-byte size).
pub mod kind {
    /// Flag bits (first message after the header).
    pub const FLAG_BITS: u8 = b'B';
    /// Format definition.
    pub const FORMAT: u8 = b'F';
    /// Information (key/value).
    pub const INFO: u8 = b'I';
    /// Multi-message information.
    pub const INFO_MULTIPLE: u8 = b'M';
    /// Parameter.
    pub const PARAMETER: u8 = b'P';
    /// Parameter default.
    pub const PARAMETER_DEFAULT: u8 = b'Q';
    /// Subscription of a topic instance.
    pub const ADD_LOGGED: u8 = b'A';
    /// End of a subscription.
    pub const REMOVE_LOGGED: u8 = b'R';
    /// Data of a subscription.
    pub const DATA: u8 = b'D';
    /// Logged string.
    pub const LOGGING: u8 = b'L';
    /// Tagged logged string.
    pub const LOGGING_TAGGED: u8 = b'C';
    /// Sync marker.
    pub const SYNC: u8 = b'S';
    /// Dropout (data lost).
    pub const DROPOUT: u8 = b'O';
}

/// A field's primitive type, as ULog names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    /// `int8_t`.
    I8,
    /// `uint8_t`.
    U8,
    /// `int16_t`.
    I16,
    /// `uint16_t`.
    U16,
    /// `int32_t`.
    I32,
    /// `uint32_t`.
    U32,
    /// `int64_t`.
    I64,
    /// `uint64_t`.
    U64,
    /// `float`.
    F32,
    /// `double`.
    F64,
    /// `bool`.
    Bool,
    /// `char`.
    Char,
}

impl Type {
    /// The ULog type name.
    pub const fn name(self) -> &'static str {
        match self {
            Type::I8 => "int8_t",
            Type::U8 => "uint8_t",
            Type::I16 => "int16_t",
            Type::U16 => "uint16_t",
            Type::I32 => "int32_t",
            Type::U32 => "uint32_t",
            Type::I64 => "int64_t",
            Type::U64 => "uint64_t",
            Type::F32 => "float",
            Type::F64 => "double",
            Type::Bool => "bool",
            Type::Char => "char",
        }
    }

    /// Size in bytes.
    pub const fn size(self) -> usize {
        match self {
            Type::I8 | Type::U8 | Type::Bool | Type::Char => 1,
            Type::I16 | Type::U16 => 2,
            Type::I32 | Type::U32 | Type::F32 => 4,
            Type::I64 | Type::U64 | Type::F64 => 8,
        }
    }

    /// The type called `name`, if it is a primitive.
    pub fn from_name(name: &str) -> Option<Type> {
        Some(match name {
            "int8_t" => Type::I8,
            "uint8_t" => Type::U8,
            "int16_t" => Type::I16,
            "uint16_t" => Type::U16,
            "int32_t" => Type::I32,
            "uint32_t" => Type::U32,
            "int64_t" => Type::I64,
            "uint64_t" => Type::U64,
            "float" => Type::F32,
            "double" => Type::F64,
            "bool" => Type::Bool,
            "char" => Type::Char,
            _ => return None,
        })
    }
}

/// What a field holds: a primitive, or a nested format of `size` bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A primitive.
    Primitive(Type),
    /// Another format, by name, of `size` bytes.
    Nested {
        /// Format name.
        name: &'static str,
        /// Its size in bytes.
        size: usize,
    },
}

impl Kind {
    /// The type name a format string uses.
    pub const fn name(self) -> &'static str {
        match self {
            Kind::Primitive(t) => t.name(),
            Kind::Nested { name, .. } => name,
        }
    }

    /// Size in bytes.
    pub const fn size(self) -> usize {
        match self {
            Kind::Primitive(t) => t.size(),
            Kind::Nested { size, .. } => size,
        }
    }
}

/// One field of a format: `float[3] xyz` is `{ ty: Primitive(F32), len: 3, name: "xyz" }`
/// (`len` 1 for a scalar).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Type.
    pub ty: Kind,
    /// Array length (1: scalar).
    pub len: usize,
    /// Field name.
    pub name: &'static str,
}

impl Field {
    /// A scalar field.
    pub const fn scalar(ty: Type, name: &'static str) -> Field {
        Field {
            ty: Kind::Primitive(ty),
            len: 1,
            name,
        }
    }

    /// An array field.
    pub const fn array(ty: Type, len: usize, name: &'static str) -> Field {
        Field {
            ty: Kind::Primitive(ty),
            len,
            name,
        }
    }

    /// A field of the nested format `format` (of `size` bytes).
    pub const fn nested(format: &'static str, size: usize, name: &'static str) -> Field {
        Field {
            ty: Kind::Nested { name: format, size },
            len: 1,
            name,
        }
    }

    /// Size in bytes.
    pub const fn size(&self) -> usize {
        self.ty.size() * self.len
    }
}

/// Size in bytes of a format with `fields`.
pub const fn format_size(fields: &[Field]) -> usize {
    let mut total = 0;
    let mut i = 0;
    while i < fields.len() {
        total += fields[i].size();
        i += 1;
    }
    total
}

/// `a` then `b` as one format (`N` = both lengths; a wrong `N` fails to compile where the
/// constant is evaluated).
pub const fn concat_fields<const N: usize>(a: &[Field], b: &[Field]) -> [Field; N] {
    assert!(
        a.len() + b.len() == N,
        "concat_fields: N is not the sum of the lengths"
    );
    let mut out = [a[0]; N];
    let mut i = 0;
    while i < b.len() {
        out[a.len() + i] = b[i];
        i += 1;
    }
    let mut i = 0;
    while i < a.len() {
        out[i] = a[i];
        i += 1;
    }
    out
}

#[cfg(test)]
mod tests;
