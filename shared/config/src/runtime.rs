//! `[runtime]` and `[runtime.<role>]`: placement, priorities and input deadlines of the
//! processes (not PX4 parameters). Defaults mirror PX4's work-queue order — rate, mixer and
//! actuator highest, then attitude, estimator, position, commander — and keep the causal loop
//! (plant included) on one core, because a cross-core wake-up costs ~40 µs on virtual machines
//! (iceoryx2-reference.md §2.4).

use crate::error::ConfigError;
use crate::param_section;
use rtflight_laws::schedule::Role;

param_section! {
    /// `[runtime]`: settings for the whole stack.
    pub struct RuntimeSection in "runtime" {
        /// Lock memory (`mlockall`) in every process.
        mlockall: bool = true, [0, 1], "";
        /// Lockstep: how long a process waits for an input of the current step before it
        /// reports the producer as stalled.
        lockstep_timeout_ms: u32 = 2000, [10, 600000], "ms";
        /// Real-time mode: an input older than this many of its periods is stale.
        stale_periods: u32 = 10, [2, 10000], "";

    }
}

/// Placement and scheduling of one process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Placement {
    /// CPU core to pin to; `None` leaves placement to the kernel.
    pub core: Option<usize>,
    /// SCHED_FIFO priority (1–99); 0 keeps SCHED_OTHER.
    pub priority: u8,
    /// Spin instead of blocking on the wake-up event (only for an isolated core).
    pub busy_poll: bool,
}

/// The default placement of `role` (PX4 work-queue order; the causal loop on core 0).
pub fn default_placement(role: Role) -> Placement {
    let (core, priority) = match role {
        Role::Plant => (0, 90),
        Role::Estimator => (0, 70),
        Role::Commander => (0, 50),
        Role::Position => (0, 60),
        Role::Attitude => (0, 80),
        Role::Mixer => (0, 80),
        Role::Actuator => (0, 80),
    };
    Placement {
        core: Some(core),
        priority,
        busy_poll: false,
    }
}

/// Reads `[runtime.<role>]` tables (`core` = −1 for none, `priority`, `busy_poll`).
pub fn read_placements(
    runtime: Option<&toml::Table>,
    file: &str,
) -> Result<[Placement; 7], ConfigError> {
    let mut out = Role::ALL.map(default_placement);
    let Some(runtime) = runtime else {
        return Ok(out);
    };
    for (key, value) in runtime {
        let Some(role) = Role::from_name(key) else {
            continue;
        };
        let toml::Value::Table(t) = value else {
            return Err(ConfigError::new(
                file,
                format!("[runtime.{key}]"),
                "must be a table",
            ));
        };
        let err = |k: &str, reason: String| {
            ConfigError::new(file, format!("[runtime.{key}] {k}"), reason)
        };
        let p = &mut out[role as usize];
        for (k, v) in t {
            match (k.as_str(), v) {
                ("core", toml::Value::Integer(c)) if *c == -1 => p.core = None,
                ("core", toml::Value::Integer(c)) if (0..1024).contains(c) => {
                    p.core = Some(*c as usize)
                }
                ("core", other) => {
                    return Err(err(
                        k,
                        format!("= {other} must be a core number (0…1023) or −1"),
                    ));
                }
                ("priority", toml::Value::Integer(x)) if (0..=99).contains(x) => {
                    p.priority = *x as u8
                }
                ("priority", other) => {
                    return Err(err(
                        k,
                        format!("= {other} must be 0 (SCHED_OTHER) or a SCHED_FIFO priority 1…99"),
                    ));
                }
                ("busy_poll", toml::Value::Boolean(b)) => p.busy_poll = *b,
                ("busy_poll", other) => {
                    return Err(err(k, format!("= {other} must be true or false")));
                }
                _ => {
                    return Err(err(
                        k,
                        "is not a known key (expected core, priority, busy_poll)".to_owned(),
                    ));
                }
            }
        }
    }
    Ok(out)
}
