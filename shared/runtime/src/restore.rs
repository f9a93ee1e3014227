//! What a restarted process does with what its supervisor hands it (faults.md §4): the
//! restore envelope on standard input (a stage checkpoint and the vehicle's safety
//! registers), the check that a checkpoint fits this configuration and build, and the vehicle
//! status the registers stand for until the commander's next one arrives.

use crate::signals;
use rtflight_laws::mission::{LandDetected, MissionProgress};
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::{FlightMode, Sample, VehicleStatus};
use rtflight_msg::{RestoreEnvelope, SafetyRegisters};
use std::fmt;

/// Environment variable that tells a process it is a restart with a restore envelope on its
/// standard input.
pub const RESTORE_ENV: &str = "RTFLIGHT_RESTORE";

/// Environment variable that makes a process a spare: it starts, opens its ports, then
/// waits on its standard input for the restore envelope that activates it.
pub const SPARE_ENV: &str = "RTFLIGHT_SPARE";

/// Largest restore envelope a process reads [bytes].
const MAX_ENVELOPE_BYTES: usize = 1 << 20;

/// How a stage started.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Restored {
    /// First start of the flight.
    Fresh,
    /// Restarted with the state of the checkpoint taken after `step`.
    Warm {
        /// The checkpoint's step.
        step: u64,
    },
    /// Restarted from scratch (no usable checkpoint); the safety registers, if any, still
    /// apply.
    Cold {
        /// Why not warm.
        reason: String,
    },
}

/// Why a restore envelope could not be read.
#[derive(Debug)]
pub enum RestoreError {
    /// A restart was announced ([`RESTORE_ENV`]) but standard input held nothing.
    Empty,
    /// Standard input held more than a restore envelope can be.
    TooLarge,
    /// Standard input could not be read.
    Read(std::io::Error),
    /// The bytes are not a restore envelope (the decoder's reason).
    Malformed(rtflight_msg::EnvelopeError),
    /// The envelope is another role's.
    WrongRole {
        /// The role the envelope is for.
        envelope: Role,
    },
    /// A stop request, or the supervisor's death, ended the wait (a spare let go).
    Interrupted,
}

impl fmt::Display for RestoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => f.write_str("the restore envelope is empty"),
            Self::TooLarge => f.write_str("the restore envelope is too large"),
            Self::Read(e) => write!(f, "cannot read the restore envelope: {e}"),
            Self::Malformed(why) => write!(f, "bad restore envelope: {why}"),
            Self::WrongRole { envelope } => {
                write!(f, "the restore envelope is for the {envelope} role")
            }
            Self::Interrupted => f.write_str("interrupted while waiting for the restore envelope"),
        }
    }
}

impl std::error::Error for RestoreError {}

/// FNV-1a, 64 bit: a stable hash (the same in every process and build of one source).
pub fn fnv1a(bytes: &[u8], seed: u64) -> u64 {
    let mut h = seed ^ 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The hash a checkpoint of stage type `S` of `role` carries: everything it depends on
/// (`params_hash`: configuration, mission, wire version) and the stage's layout.
pub fn checkpoint_hash<S>(role: Role, params_hash: u64) -> u64 {
    let layout = format!(
        "{}|{}|{}",
        role.name(),
        core::any::type_name::<S>(),
        core::mem::size_of::<S>()
    );
    fnv1a(layout.as_bytes(), params_hash)
}

/// What a (re)started stage does with what the supervisor handed it: restores `stage` from
/// a checkpoint of the expected hash (configuration, mission, wire version and stage layout),
/// and refuses any other — a cold start that says why.
pub fn decide_restore<S: serde::de::DeserializeOwned>(
    envelope: Option<&RestoreEnvelope>,
    expected_hash: u64,
    stage: &mut S,
) -> Restored {
    let Some(envelope) = envelope else {
        return Restored::Fresh;
    };
    let Some(c) = &envelope.checkpoint else {
        return Restored::Cold {
            reason: "no checkpoint (warm_restart = false, or none was taken)".to_owned(),
        };
    };
    if c.params_hash != expected_hash {
        return Restored::Cold {
            reason: format!(
                "the checkpoint of step {} was taken with another configuration, mission or build (hash {:016x}, expected {:016x})",
                c.header.step, c.params_hash, expected_hash
            ),
        };
    }
    match postcard::from_bytes::<S>(c.bytes()) {
        Ok(state) => {
            *stage = state;
            Restored::Warm {
                step: c.header.step,
            }
        }
        Err(e) => Restored::Cold {
            reason: format!(
                "the checkpoint of step {} does not decode: {e}",
                c.header.step
            ),
        },
    }
}

/// Reads the restore envelope from standard input when the supervisor says there is one.
pub fn read_restore(role: Role) -> Result<Option<RestoreEnvelope>, RestoreError> {
    if std::env::var_os(RESTORE_ENV).is_none() {
        return Ok(None);
    }
    read_envelope(role)?.map(Some).ok_or(RestoreError::Empty)
}

/// Reads standard input to its end and decodes the envelope (`None`: nothing was written, a
/// spare its supervisor no longer needs). A signal (stop request, or the supervisor's death)
/// ends the wait.
pub fn read_envelope(role: Role) -> Result<Option<RestoreEnvelope>, RestoreError> {
    use std::io::Read;
    let mut bytes = Vec::new();
    let mut stdin = std::io::stdin().lock();
    let mut chunk = [0u8; 4096];
    loop {
        match stdin.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) if bytes.len() + n <= MAX_ENVELOPE_BYTES => bytes.extend_from_slice(&chunk[..n]),
            Ok(_) => return Err(RestoreError::TooLarge),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {
                if signals::stop_requested() || signals::orphaned() {
                    return Err(RestoreError::Interrupted);
                }
            }
            Err(e) => return Err(RestoreError::Read(e)),
        }
    }
    if bytes.is_empty() {
        return Ok(None);
    }
    let envelope = RestoreEnvelope::decode(&bytes).map_err(RestoreError::Malformed)?;
    if envelope.role != role {
        return Err(RestoreError::WrongRole {
            envelope: envelope.role,
        });
    }
    Ok(Some(envelope))
}

/// The vehicle status the safety registers describe, for a restarted stage to use until the
/// commander's next status arrives: a restart never disarms a flying vehicle, and an armed
/// vehicle in a flying mode is taken to be airborne.
pub fn registers_status(r: &SafetyRegisters) -> Sample<VehicleStatus> {
    let flying = r.armed
        && matches!(
            r.mode,
            FlightMode::Mission
                | FlightMode::Hold
                | FlightMode::Land
                | FlightMode::Takeoff
                | FlightMode::Return
        );
    Sample::new(
        0,
        0,
        VehicleStatus {
            armed: r.armed,
            mode: r.mode,
            failsafe: r.failsafe,
            land: LandDetected {
                landed: !flying,
                maybe_landed: false,
                ground_contact: false,
            },
            mission: MissionProgress {
                current: r.mission_current,
                reached: r.mission_reached,
                ..Default::default()
            },
            mission_completed: false,
            ..Default::default()
        },
    )
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        clippy::panic,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;
    use rtflight_msg::{Checkpoint, Header, MAX_CHECKPOINT_BYTES};

    fn envelope(hash: u64, state: &[u8]) -> RestoreEnvelope {
        let mut c = Box::new(Checkpoint {
            header: Header {
                step: 400,
                ..Header::default()
            },
            params_hash: hash,
            role: Role::Attitude as u8,
            reserved: [0; 3],
            len: state.len() as u32,
            state: [0; MAX_CHECKPOINT_BYTES],
        });
        c.state[..state.len()].copy_from_slice(state);
        RestoreEnvelope {
            role: Role::Attitude,
            checkpoint: Some(c),
            registers: None,
        }
    }

    #[test]
    fn a_checkpoint_of_the_expected_hash_restores_the_stage() {
        let mut buffer = [0u8; 64];
        let bytes = postcard::to_slice(&(7u32, -1.5f32), &mut buffer)
            .unwrap()
            .to_vec();
        let mut stage = (0u32, 0f32);
        let r = decide_restore(Some(&envelope(42, &bytes)), 42, &mut stage);
        assert_eq!(r, Restored::Warm { step: 400 });
        assert_eq!(stage, (7, -1.5));
    }

    #[test]
    fn a_checkpoint_of_another_configuration_or_build_is_refused_and_nothing_changes() {
        let mut buffer = [0u8; 64];
        let bytes = postcard::to_slice(&(7u32, -1.5f32), &mut buffer)
            .unwrap()
            .to_vec();
        let mut stage = (1u32, 2f32);
        let r = decide_restore(Some(&envelope(41, &bytes)), 42, &mut stage);
        let Restored::Cold { reason } = r else {
            panic!("{r:?}")
        };
        assert!(
            reason.contains("another configuration, mission or build"),
            "{reason}"
        );
        assert_eq!(stage, (1, 2.0), "a refused checkpoint changed the stage");
        // Bytes that do not decode: refused too.
        let r = decide_restore(Some(&envelope(42, &[0xff])), 42, &mut stage);
        assert!(
            matches!(r, Restored::Cold { ref reason } if reason.contains("does not decode")),
            "{r:?}"
        );
        assert_eq!(stage, (1, 2.0));
        // No checkpoint: cold; no envelope at all: a first start.
        let mut empty = envelope(42, &[]);
        empty.checkpoint = None;
        assert!(matches!(
            decide_restore(Some(&empty), 42, &mut stage),
            Restored::Cold { .. }
        ));
        assert_eq!(decide_restore(None, 42, &mut stage), Restored::Fresh);
    }

    #[test]
    fn the_registers_of_an_armed_vehicle_in_a_flying_mode_say_it_is_airborne() {
        let registers = |armed, mode| SafetyRegisters {
            armed,
            mode,
            failsafe: false,
            mission_current: 3,
            mission_reached: 2,
        };
        let s = registers_status(&registers(true, FlightMode::Mission)).value;
        assert!(s.armed && !s.land.landed);
        assert_eq!((s.mission.current, s.mission.reached), (3, 2));
        for (armed, mode) in [(true, FlightMode::Ready), (false, FlightMode::Mission)] {
            assert!(registers_status(&registers(armed, mode)).value.land.landed);
        }
    }

    #[test]
    fn a_checkpoint_hash_binds_the_role_and_the_stage_layout() {
        let a = checkpoint_hash::<(u32, f32)>(Role::Attitude, 7);
        assert_eq!(a, checkpoint_hash::<(u32, f32)>(Role::Attitude, 7));
        assert_ne!(a, checkpoint_hash::<(u32, f32)>(Role::Position, 7));
        assert_ne!(a, checkpoint_hash::<(u32, f64)>(Role::Attitude, 7));
        assert_ne!(a, checkpoint_hash::<(u32, f32)>(Role::Attitude, 8));
    }
}
