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

rtflight_laws::named_enum! {
    /// When the supervisor restarts a role that ended (`[runtime.<role>] restart`,
    /// `--restart`).
    #[derive(Debug)]
    pub enum RestartPolicy: "restart policy" {
        /// Never: the first end of the role ends the flight (the plant's only policy).
        Never => "never",
        /// When it was killed by a signal, exited non-zero or was found hung.
        OnFailure => "on-failure",
        /// Whenever it ends, even with status 0.
        Always => "always",
    }
}

rtflight_laws::named_enum! {
    /// What runs beside a role so that its death costs no output (`[runtime.<role>]
    /// standby`).
    #[derive(Debug)]
    pub enum Standby: "standby" {
        /// Nothing: a dead instance is restarted (from a spare, if one is kept).
        Off => "off",
        /// A second instance runs every step on the same inputs and publishes too; each
        /// consumer takes the first sample of a step. When one dies the other's samples go
        /// on arriving, and a new standby joins warm from the survivor's checkpoint. In
        /// lockstep both replicas' outputs must be byte-identical (the divergence check).
        Active => "active",
    }
}

/// How the supervisor watches and restarts one role (from [`RoleSection`]).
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
    /// An active standby beside the role.
    pub standby: Standby,
}

/// The floor of the default hang timeout [ms]: a virtual machine's scheduler alone stalls a
/// process for tens of milliseconds (cyclictest p99.9 of 19 ms here, latency-anchors.md), and
/// a hang decision on a healthy process costs a restart.
pub const MIN_HANG_TIMEOUT_MS: u32 = 50;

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

param_section! {
    /// `[runtime.<role>]`: where one role runs (placement, priority) and how the supervisor
    /// watches and restarts it (systemd's `Restart=` with a start limit, Erlang/OTP's MaxR in
    /// MaxT; faults.md §8). Each role has its own defaults ([`RoleSection::default_for`]).
    pub struct RoleSection in "runtime.<role>" {
        /// CPU core to pin to; −1 leaves placement to the kernel.
        core: i32 = 0, [-1, 1023], "";
        /// SCHED_FIFO priority in real-time mode (1–99); 0 keeps SCHED_OTHER.
        priority: u32 = 0, [0, 99], "";
        /// Spin instead of blocking on the wake-up event (only for an isolated core).
        busy_poll: bool = false, [0, 1], "";
        /// Restart policy: "never", "on-failure" or "always".
        restart: RestartPolicy = RestartPolicy::OnFailure, [0, 0], "";
        /// Delay before a restart; it doubles with every further restart inside the window
        /// (0: restart at once, every time).
        restart_backoff_ms: u32 = 0, [0, 60000], "ms";
        /// Most restarts inside the window; one more and the supervisor gives up on the role.
        max_restarts: u32 = 5, [0, 10000], "";
        /// The sliding window of `max_restarts`.
        restart_window_s: f64 = 10.0, [0.1, 3600], "s";
        /// A role alive but not looping for this long is hung: SIGKILLed and handled as a
        /// crash; 0 takes 5 periods of the role, at least MIN_HANG_TIMEOUT_MS (50 ms).
        hang_timeout_ms: u32 = 0, [0, 600000], "ms";
        /// Hand the restarted process the last checkpoint of its stage (false: a cold start).
        warm_restart: bool = true, [0, 1], "";
        /// Real time: keep a spare process of the role started, its ports open, waiting to be
        /// activated, so a restart skips exec and port set-up.
        spare: bool = true, [0, 1], "";
        /// "active": a second instance runs every step beside the role and publishes too,
        /// so its death costs no output period; "off": none.
        standby: Standby = Standby::Off, [0, 0], "";
    }
}

impl RoleSection {
    /// The defaults of `role`: its priority in PX4's work-queue order
    /// ([`Role::default_priority`]), the whole causal loop on core 0 (a cross-core wake-up
    /// costs ~40 µs on a VM, iceoryx2-reference.md §2.4). A role that is not restartable (the
    /// plant: it is the world) has restart "never" and no spare.
    pub fn default_for(role: Role) -> Self {
        let restartable = role.restartable();
        Self {
            priority: u32::from(role.default_priority()),
            restart: if restartable {
                RestartPolicy::OnFailure
            } else {
                RestartPolicy::Never
            },
            spare: restartable,
            ..Self::default()
        }
    }

    /// Reads `[runtime.<role>]` over the role's defaults; a role that is not restartable
    /// refuses a restart policy or a spare.
    pub fn read_role(
        role: Role,
        table: Option<&toml::Table>,
        file: &str,
    ) -> Result<Self, ConfigError> {
        let section = format!("runtime.{role}");
        let s = Self::read_in(table, file, &section, Self::default_for(role))?;
        let ctx = crate::params::Ctx {
            file,
            section: &section,
        };
        if !role.restartable() {
            if s.restart != RestartPolicy::Never {
                return Err(ctx.error(
                    "restart",
                    format!(
                        "= {:?}: the {role} is the simulated world and is never restarted",
                        s.restart.name()
                    ),
                ));
            }
            if s.spare {
                return Err(ctx.error(
                    "spare",
                    format!("= true: the {role} is never restarted, so it has no spare"),
                ));
            }
            if s.standby != Standby::Off {
                return Err(ctx.error(
                    "standby",
                    format!(
                        "= {:?}: the {role} is the simulated world; it has no standby",
                        s.standby.name()
                    ),
                ));
            }
        }
        Ok(s)
    }

    /// Where the role runs.
    pub fn placement(&self) -> Placement {
        Placement {
            core: usize::try_from(self.core).ok(),
            priority: u8::try_from(self.priority).unwrap_or(u8::MAX),
            busy_poll: self.busy_poll,
        }
    }

    /// How the supervisor treats the role.
    pub fn supervision(&self) -> Supervision {
        Supervision {
            restart: self.restart,
            restart_backoff_ms: self.restart_backoff_ms,
            max_restarts: self.max_restarts,
            restart_window_ms: (self.restart_window_s * 1000.0).round() as u32,
            hang_timeout_ms: self.hang_timeout_ms,
            warm_restart: self.warm_restart,
            spare: self.spare,
            standby: self.standby,
        }
    }
}
