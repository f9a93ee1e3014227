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
        /// Lockstep: 0 runs every process SCHED_OTHER; 1–99 runs them all at SCHED_FIFO at
        /// this one priority. At one priority a woken consumer waits for its producer to
        /// block instead of preempting it: about 4.8 context switches per step instead of
        /// 7–9, and some 10 % less CPU per step (`bench stack`). Its always-runnable chain
        /// then holds the chain's core against everything else, bounded only by the
        /// kernel's RT throttling: for a machine given to the benchmark.
        lockstep_priority: u32 = 0, [0, 99], "";
        /// An input older than this many of its periods is stale (real time: by the time it
        /// was received; lockstep, while its producer is down: by simulated time).
        stale_periods: u32 = 10, [2, 10000], "";
        /// Rate at which each stateful stage publishes its checkpoint for warm restarts.
        checkpoint_hz: u32 = 20, [1, 800], "Hz";
    }
}

/// When the supervisor restarts a role that ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestartPolicy {
    /// Never: the first end of the role ends the flight (the plant's only policy).
    Never,
    /// When it was killed by a signal, exited non-zero or was found hung.
    OnFailure,
    /// Whenever it ends, even with status 0.
    Always,
}

impl RestartPolicy {
    /// The config spelling.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Never => "never",
            Self::OnFailure => "on-failure",
            Self::Always => "always",
        }
    }

    /// From the config spelling.
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Never, Self::OnFailure, Self::Always]
            .into_iter()
            .find(|p| p.name() == name)
    }
}

/// How the supervisor watches and restarts one role (systemd's `Restart=` with a start limit,
/// Erlang/OTP's MaxR in MaxT; faults.md §8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Supervision {
    /// Restart policy.
    pub restart: RestartPolicy,
    /// Delay before a restart [ms]; it doubles with every further restart inside the window
    /// (0: restart at once, every time).
    pub restart_backoff_ms: u32,
    /// Most restarts inside the window; one more and the supervisor gives up on the role.
    pub max_restarts: u32,
    /// The sliding window of `max_restarts` [ms] (`restart_window_s` in the file).
    pub restart_window_ms: u32,
    /// A role alive but not looping for this long is hung: SIGKILLed and handled as a crash
    /// [ms]; 0 takes the default, 5 periods of the role and at least
    /// [`MIN_HANG_TIMEOUT_MS`].
    pub hang_timeout_ms: u32,
    /// Hand the restarted process the last checkpoint of its stage (false: a cold start).
    pub warm_restart: bool,
    /// Real time: keep a spare process of the role started, its ports open, waiting to be
    /// activated, so a restart skips exec and port set-up.
    pub spare: bool,
}

/// The floor of the default hang timeout [ms]: a virtual machine's scheduler alone stalls a
/// process for tens of milliseconds (cyclictest p99.9 of 19 ms here, latency-anchors.md), and
/// a hang decision on a healthy process costs a restart.
pub const MIN_HANG_TIMEOUT_MS: u32 = 50;

/// The default supervision of `role`: on-failure for every control role, never for the plant
/// (it is the world).
pub fn default_supervision(role: Role) -> Supervision {
    Supervision {
        restart: if role == Role::Plant {
            RestartPolicy::Never
        } else {
            RestartPolicy::OnFailure
        },
        restart_backoff_ms: 0,
        max_restarts: 5,
        restart_window_ms: 10_000,
        hang_timeout_ms: 0,
        warm_restart: true,
        spare: role != Role::Plant,
    }
}

impl Supervision {
    /// The hang timeout for a role that runs every `period_ns` [ns].
    pub fn hang_timeout_ns(&self, period_ns: u64) -> u64 {
        if self.hang_timeout_ms > 0 {
            u64::from(self.hang_timeout_ms) * 1_000_000
        } else {
            (5 * period_ns).max(u64::from(MIN_HANG_TIMEOUT_MS) * 1_000_000)
        }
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

/// What `[runtime.<role>]` tables say of every role.
pub type RoleSettings = ([Placement; Role::COUNT], [Supervision; Role::COUNT]);

/// Reads `[runtime.<role>]` tables: placement (`core` = −1 for none, `priority`,
/// `busy_poll`) and supervision (`restart`, `restart_backoff_ms`, `max_restarts`,
/// `restart_window_s`, `hang_timeout_ms`, `warm_restart`, `spare`).
pub fn read_roles(runtime: Option<&toml::Table>, file: &str) -> Result<RoleSettings, ConfigError> {
    let mut out = Role::ALL.map(default_placement);
    let mut supervision = Role::ALL.map(default_supervision);
    let Some(runtime) = runtime else {
        return Ok((out, supervision));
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
        let sv = &mut supervision[role as usize];
        let integer = |k: &str, v: &toml::Value, min: i64, max: i64, unit: &str| match v {
            toml::Value::Integer(x) if (min..=max).contains(x) => Ok(*x as u32),
            other => Err(err(
                k,
                format!("= {other} must be an integer from {min} to {max} {unit}"),
            )),
        };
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
                ("restart", toml::Value::String(name)) => {
                    sv.restart = RestartPolicy::from_name(name).ok_or_else(|| {
                        err(
                            k,
                            format!("= {name:?} is not \"never\", \"on-failure\" or \"always\""),
                        )
                    })?;
                    if role == Role::Plant && sv.restart != RestartPolicy::Never {
                        return Err(err(
                            k,
                            format!(
                                "= {name:?}: the plant is the simulated world and is never restarted"
                            ),
                        ));
                    }
                }
                ("restart", other) => {
                    return Err(err(
                        k,
                        format!("= {other} must be \"never\", \"on-failure\" or \"always\""),
                    ));
                }
                ("restart_backoff_ms", v) => {
                    sv.restart_backoff_ms = integer(k, v, 0, 60_000, "ms")?;
                }
                ("max_restarts", v) => sv.max_restarts = integer(k, v, 0, 10_000, "")?,
                ("restart_window_s", v) => {
                    let seconds = match v {
                        toml::Value::Integer(x) => *x as f64,
                        toml::Value::Float(x) => *x,
                        _ => f64::NAN,
                    };
                    if !(0.1..=3600.0).contains(&seconds) {
                        return Err(err(k, format!("= {v} must be from 0.1 to 3600 s")));
                    }
                    sv.restart_window_ms = (seconds * 1000.0).round() as u32;
                }
                ("hang_timeout_ms", v) => {
                    sv.hang_timeout_ms = integer(k, v, 0, 600_000, "ms (0: automatic)")?;
                }
                ("warm_restart", toml::Value::Boolean(b)) => sv.warm_restart = *b,
                ("warm_restart", other) => {
                    return Err(err(k, format!("= {other} must be true or false")));
                }
                ("spare", toml::Value::Boolean(b)) => {
                    if role == Role::Plant && *b {
                        return Err(err(
                            k,
                            "= true: the plant is never restarted, so it has no spare".to_owned(),
                        ));
                    }
                    sv.spare = *b;
                }
                ("spare", other) => {
                    return Err(err(k, format!("= {other} must be true or false")));
                }
                _ => {
                    return Err(err(
                        k,
                        "is not a known key (expected core, priority, busy_poll, restart, restart_backoff_ms, max_restarts, restart_window_s, hang_timeout_ms, warm_restart, spare)".to_owned(),
                    ));
                }
            }
        }
    }
    Ok((out, supervision))
}
