//! What the supervisor hands a restarted process on its standard input: the last checkpoint
//! of its stage (a warm restart) and the vehicle's safety registers (armed, mode, mission
//! item), which even a cold restart keeps, so a restart never disarms a flying vehicle
//! (faults.md §2; ArduPilot keeps the same in backup registers). Read once at start-up.

use super::{Checkpoint, MAX_CHECKPOINT_BYTES};
use crate::UnknownByte;
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::FlightMode;
use std::fmt;

const MAGIC: &[u8; 8] = b"RTFLRST1";

/// The vehicle's state that survives any restart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SafetyRegisters {
    /// Armed.
    pub armed: bool,
    /// Flight mode.
    pub mode: FlightMode,
    /// A failsafe forced the mode.
    pub failsafe: bool,
    /// Mission item being flown.
    pub mission_current: u16,
    /// Mission items completed.
    pub mission_reached: u16,
}

/// Why bytes are not a restore envelope.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EnvelopeError {
    /// The first eight bytes are not the envelope's magic.
    BadMagic,
    /// The bytes end before the envelope does.
    Truncated {
        /// Bytes received.
        len: usize,
        /// Bytes the next field needs.
        needed: usize,
        /// Where it starts.
        at: usize,
    },
    /// A role or flight-mode byte that names no value.
    Unknown(UnknownByte),
    /// A checkpoint longer than any stage's.
    CheckpointTooLarge(u32),
    /// Bytes after the envelope.
    Trailing(usize),
}

impl fmt::Display for EnvelopeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadMagic => f.write_str("not a restore envelope (bad magic)"),
            Self::Truncated { len, needed, at } => {
                write!(f, "truncated: {len} bytes, needed {needed} at offset {at}")
            }
            Self::Unknown(e) => e.fmt(f),
            Self::CheckpointTooLarge(len) => write!(f, "checkpoint of {len} bytes is too large"),
            Self::Trailing(n) => write!(f, "{n} trailing bytes after the envelope"),
        }
    }
}

impl std::error::Error for EnvelopeError {}

impl From<UnknownByte> for EnvelopeError {
    fn from(e: UnknownByte) -> Self {
        Self::Unknown(e)
    }
}

/// The restore envelope.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RestoreEnvelope {
    /// The role it is for.
    pub role: Role,
    /// The checkpoint (warm restart), if any.
    pub checkpoint: Option<Box<Checkpoint>>,
    /// The safety registers, if the supervisor saw a vehicle status.
    pub registers: Option<SafetyRegisters>,
}

impl RestoreEnvelope {
    /// The bytes written to the child.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(64 + MAX_CHECKPOINT_BYTES);
        out.extend_from_slice(MAGIC);
        out.push(self.role as u8);
        out.push(u8::from(self.checkpoint.is_some()) | (u8::from(self.registers.is_some()) << 1));
        if let Some(c) = &self.checkpoint {
            out.extend_from_slice(&c.params_hash.to_le_bytes());
            out.extend_from_slice(&c.header.step.to_le_bytes());
            out.extend_from_slice(&c.header.origin_timestamp_ns.to_le_bytes());
            out.extend_from_slice(&c.len.to_le_bytes());
            out.extend_from_slice(c.bytes());
        }
        if let Some(r) = &self.registers {
            out.push(u8::from(r.armed));
            out.push(r.mode as u8);
            out.push(u8::from(r.failsafe));
            out.extend_from_slice(&r.mission_current.to_le_bytes());
            out.extend_from_slice(&r.mission_reached.to_le_bytes());
        }
        out
    }

    /// Parses what [`encode`](Self::encode) wrote.
    pub fn decode(bytes: &[u8]) -> Result<Self, EnvelopeError> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(8)? != MAGIC {
            return Err(EnvelopeError::BadMagic);
        }
        let role = Role::try_from(r.u8()?)?;
        let flags = r.u8()?;
        let checkpoint = if flags & 1 != 0 {
            let params_hash = r.u64()?;
            let step = r.u64()?;
            let time_ns = r.u64()?;
            let len = r.u32()?;
            if len as usize > MAX_CHECKPOINT_BYTES {
                return Err(EnvelopeError::CheckpointTooLarge(len));
            }
            let data = r.take(len as usize)?;
            let mut c = Box::new(Checkpoint {
                header: super::Header {
                    step,
                    origin_timestamp_ns: time_ns,
                    ..super::Header::default()
                },
                params_hash,
                role: role as u8,
                reserved: [0; 3],
                len,
                state: [0; MAX_CHECKPOINT_BYTES],
            });
            c.state[..data.len()].copy_from_slice(data);
            Some(c)
        } else {
            None
        };
        let registers = if flags & 2 != 0 {
            Some(SafetyRegisters {
                armed: r.u8()? != 0,
                mode: FlightMode::try_from(r.u8()?)?,
                failsafe: r.u8()? != 0,
                mission_current: r.u16()?,
                mission_reached: r.u16()?,
            })
        } else {
            None
        };
        if r.at != bytes.len() {
            return Err(EnvelopeError::Trailing(bytes.len() - r.at));
        }
        Ok(Self {
            role,
            checkpoint,
            registers,
        })
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], EnvelopeError> {
        let end = self.at.checked_add(n).filter(|e| *e <= self.bytes.len());
        let Some(end) = end else {
            return Err(EnvelopeError::Truncated {
                len: self.bytes.len(),
                needed: n,
                at: self.at,
            });
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, EnvelopeError> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> Result<u16, EnvelopeError> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self) -> Result<u32, EnvelopeError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> Result<u64, EnvelopeError> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    #[test]
    fn an_envelope_round_trips_and_a_damaged_one_is_refused_with_a_reason() {
        let mut c = Box::new(Checkpoint {
            header: super::super::Header {
                step: 1234,
                origin_timestamp_ns: 99,
                ..super::super::Header::default()
            },
            params_hash: 0xfeed,
            role: Role::Position as u8,
            reserved: [0; 3],
            len: 3,
            state: [0; MAX_CHECKPOINT_BYTES],
        });
        c.state[..3].copy_from_slice(&[7, 8, 9]);
        let e = RestoreEnvelope {
            role: Role::Position,
            checkpoint: Some(c),
            registers: Some(SafetyRegisters {
                armed: true,
                mode: FlightMode::Mission,
                failsafe: false,
                mission_current: 3,
                mission_reached: 2,
            }),
        };
        let bytes = e.encode();
        assert_eq!(RestoreEnvelope::decode(&bytes).unwrap(), e);
        let err = RestoreEnvelope::decode(&bytes[..bytes.len() - 1]).unwrap_err();
        assert!(matches!(err, EnvelopeError::Truncated { .. }), "{err:?}");
        assert!(err.to_string().contains("truncated"), "{err}");
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert_eq!(RestoreEnvelope::decode(&bad), Err(EnvelopeError::BadMagic));
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(
            RestoreEnvelope::decode(&long),
            Err(EnvelopeError::Trailing(1))
        );
        let empty = RestoreEnvelope {
            role: Role::Attitude,
            checkpoint: None,
            registers: None,
        };
        assert_eq!(RestoreEnvelope::decode(&empty.encode()).unwrap(), empty);
    }

    #[test]
    fn an_envelope_with_an_unknown_role_or_mode_byte_is_refused_with_the_byte_named() {
        let e = RestoreEnvelope {
            role: Role::Commander,
            checkpoint: None,
            registers: Some(SafetyRegisters {
                armed: true,
                mode: FlightMode::Hold,
                failsafe: false,
                mission_current: 0,
                mission_reached: 0,
            }),
        };
        let bytes = e.encode();
        // magic (8), role, flags, armed, mode.
        assert_eq!(bytes[8], Role::Commander as u8);
        assert_eq!(bytes[11], FlightMode::Hold as u8);
        let mut bad = bytes.clone();
        bad[8] = 42;
        assert_eq!(
            RestoreEnvelope::decode(&bad).unwrap_err().to_string(),
            "42 is not a role on the wire"
        );
        let mut bad = bytes;
        bad[11] = 42;
        assert_eq!(
            RestoreEnvelope::decode(&bad).unwrap_err().to_string(),
            "42 is not a flight mode on the wire"
        );
    }
}
