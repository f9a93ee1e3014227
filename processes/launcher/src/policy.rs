//! The supervisor's decisions as data and pure functions (faults.md §8; systemd's
//! `Restart=` with a start limit, Erlang/OTP's MaxR in MaxT): what to do when a role's
//! instance ends ([`EXIT_TABLE`], walked by [`on_exit`]), how long to wait before a restart
//! ([`backoff_ns`]), the restart window ([`RestartWindow`]), whether a silent process is hung
//! ([`hang_verdict`]) and whether a role keeps a spare ([`wants_spare`]). No I/O, no clock:
//! `supervisor.rs` gathers the facts, asks here, and acts.

use rtflight_config::{RestartPolicy, Supervision};
use rtflight_laws::schedule::Role;
use rtflight_msg::Supervised;
use std::collections::VecDeque;

/// A role's instance ended: what the decision depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExitCase {
    /// The role is one the supervisor restarts ([`Role::restartable`]: not the plant).
    pub restartable: bool,
    /// Its restart policy.
    pub policy: RestartPolicy,
    /// It failed: killed by a signal, exited non-zero, or was found hung.
    pub failed: bool,
    /// The fault was injected by a chaos run (exempt from the restart limit).
    pub injected: bool,
    /// Its restart limit is used up: `max_restarts` restarts inside the window already.
    pub limit_reached: bool,
    /// A planned lockstep fault: the plant asks for the respawn after the simulated downtime.
    pub awaits_plant: bool,
}

/// Why the supervisor gives up on a role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GiveUp {
    /// The role is never restarted (the plant: it is the world).
    NotRestartable,
    /// Its policy is `never`.
    PolicyNever,
    /// Policy `on-failure`, and it ended cleanly (status 0).
    EndedCleanly,
    /// Its restart limit is used up.
    LimitUsedUp,
}

/// What the supervisor does about an ended instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitDecision {
    /// Give up on the role. `stop_now`: stop the whole stack at once, as without
    /// supervision (the world ended, or the policy says never); otherwise the vehicle's
    /// failsafe runs (the commander lands it).
    GiveUp {
        /// Why.
        why: GiveUp,
        /// Stop everything at once.
        stop_now: bool,
    },
    /// Wait for the plant's respawn request (a planned lockstep fault).
    AwaitPlant,
    /// Restart it after its backoff ([`backoff_ns`]).
    Restart,
}

/// One row of the table: a guard and the decision.
type ExitRow = (fn(&ExitCase) -> bool, ExitDecision);

/// What to do when a role's instance ends. Rows are checked top to bottom; the first whose
/// guard holds decides (the table is data; [`on_exit`] only walks it).
pub const EXIT_TABLE: &[ExitRow] = &[
    // The plant is the simulated world: a new world mid-flight is another flight.
    (
        |c| !c.restartable,
        ExitDecision::GiveUp {
            why: GiveUp::NotRestartable,
            stop_now: true,
        },
    ),
    (
        |c| c.policy == RestartPolicy::Never,
        ExitDecision::GiveUp {
            why: GiveUp::PolicyNever,
            stop_now: true,
        },
    ),
    (
        |c| c.policy == RestartPolicy::OnFailure && !c.failed,
        ExitDecision::GiveUp {
            why: GiveUp::EndedCleanly,
            stop_now: false,
        },
    ),
    // Injected faults do not count against the limit: a chaos run plans how many it wants.
    (
        |c| c.limit_reached && !c.injected,
        ExitDecision::GiveUp {
            why: GiveUp::LimitUsedUp,
            stop_now: false,
        },
    ),
    (|c| c.awaits_plant, ExitDecision::AwaitPlant),
    (|_| true, ExitDecision::Restart),
];

/// The decision for `case` (the first row of [`EXIT_TABLE`] that matches).
pub fn on_exit(case: &ExitCase) -> ExitDecision {
    EXIT_TABLE
        .iter()
        .find(|(guard, _)| guard(case))
        .map_or(ExitDecision::Restart, |(_, decision)| *decision)
}

/// The longest restart backoff [ms].
pub const MAX_BACKOFF_MS: u64 = 60_000;

/// The delay before the `n`-th restart inside the window (1 for the first) [ns]: the
/// configured backoff, doubling with every further restart, at most [`MAX_BACKOFF_MS`].
pub fn backoff_ns(backoff_ms: u32, n: u32) -> u64 {
    let doublings = n.max(1) - 1;
    u64::from(backoff_ms)
        .saturating_mul(1u64 << doublings.min(16))
        .min(MAX_BACKOFF_MS)
        * 1_000_000
}

/// The restarts of one role inside its sliding window (MaxR in MaxT).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RestartWindow {
    times: VecDeque<u64>,
}

impl RestartWindow {
    /// Restarts inside the window ending at `now_ns` (older ones are forgotten).
    pub fn count(&mut self, now_ns: u64, window_ms: u32) -> u32 {
        let window = u64::from(window_ms) * 1_000_000;
        while self
            .times
            .front()
            .is_some_and(|t| now_ns.saturating_sub(*t) > window)
        {
            self.times.pop_front();
        }
        self.times.len() as u32
    }

    /// Notes a restart at `now_ns`.
    pub fn push(&mut self, now_ns: u64) {
        self.times.push_back(now_ns);
    }
}

/// What a process's scheduler state says while it sends no heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hang {
    /// Stopped (SIGSTOP, a debugger): hung at once.
    Stopped,
    /// Asleep or in uninterruptible wait for half a timeout: its loop would have woken and
    /// beaten.
    Blocked,
    /// On the CPU most of half a timeout without stepping: an endless loop.
    Spinning,
    /// Runnable but barely given the CPU: starved by an overloaded machine, not hung; look
    /// again over the next half timeout.
    Starved,
    /// Not decided yet (the silence just began, or less than half a timeout ago).
    Undecided,
}

impl Hang {
    /// Why a hung process is hung, for the supervisor's message; `None` when it is not.
    pub fn why(self) -> Option<&'static str> {
        match self {
            Self::Stopped => Some("is stopped"),
            Self::Blocked => Some("is blocked"),
            Self::Spinning => Some("loops without stepping"),
            Self::Starved | Self::Undecided => None,
        }
    }
}

/// Since when (wall) and with how much CPU time a process has been silent [ns].
pub type Silence = (u64, u64);

/// Whether a process silent for its hang timeout is hung, from its scheduler `state` letter
/// (`/proc/<pid>/stat`) and on-CPU time (`/proc/<pid>/schedstat`) now and since its silence
/// began. Returns the verdict and the silence to remember (restarted when starved).
pub fn hang_verdict(
    state: char,
    on_cpu_ns: u64,
    now_ns: u64,
    silent_since: Option<Silence>,
    hang_timeout_ns: u64,
) -> (Hang, Option<Silence>) {
    if matches!(state, 'T' | 't') {
        return (Hang::Stopped, silent_since);
    }
    let Some((since, cpu0)) = silent_since else {
        return (Hang::Undecided, Some((now_ns, on_cpu_ns)));
    };
    let elapsed = now_ns.saturating_sub(since);
    if elapsed < hang_timeout_ns / 2 {
        return (Hang::Undecided, silent_since);
    }
    if matches!(state, 'S' | 'D') {
        return (Hang::Blocked, silent_since);
    }
    if on_cpu_ns.saturating_sub(cpu0) * 2 >= elapsed {
        return (Hang::Spinning, silent_since);
    }
    (Hang::Starved, Some((now_ns, on_cpu_ns)))
}

/// A role's spares that died before they were needed: after this many it gets no more.
pub const MAX_SPARE_FAILURES: u32 = 3;

/// What keeping a spare depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SpareCase {
    /// The role.
    pub role: Role,
    /// Its supervision settings (the policy and `spare`, with any `--restart` override).
    pub policy: Supervision,
    /// Where it stands.
    pub state: Supervised,
    /// It has a spare standing by.
    pub has_spare: bool,
    /// Its spares that died before they were needed.
    pub spare_failures: u32,
    /// Lockstep: a restart is a step boundary of the simulation, no spare can shorten it.
    pub lockstep: bool,
}

/// `true` when the supervisor should start a spare for the role now: real time, a role it
/// restarts, that wants one (and has no active standby, which makes a spare pointless), is
/// up, has none, and whose spares have not kept dying.
pub fn wants_spare(c: &SpareCase) -> bool {
    !c.lockstep
        && c.role.restartable()
        && c.policy.spare
        && c.policy.standby == rtflight_config::Standby::Off
        && c.policy.restart != RestartPolicy::Never
        && c.state == Supervised::Up
        && !c.has_spare
        && c.spare_failures < MAX_SPARE_FAILURES
}

/// The policy the supervisor applies to `role`: its own, or the command line's `--restart`
/// for every role it restarts (the plant keeps "never").
pub fn effective_policy(
    role: Role,
    mut policy: Supervision,
    override_: Option<RestartPolicy>,
) -> Supervision {
    if role.restartable()
        && let Some(r) = override_
    {
        policy.restart = r;
    }
    policy
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case() -> ExitCase {
        ExitCase {
            restartable: true,
            policy: RestartPolicy::OnFailure,
            failed: true,
            injected: false,
            limit_reached: false,
            awaits_plant: false,
        }
    }

    /// Every row of the table, in order, with a case that reaches it and none before.
    #[test]
    fn each_row_of_the_exit_table_decides_its_case() {
        let rows: [(ExitCase, ExitDecision); 6] = [
            (
                ExitCase {
                    restartable: false,
                    ..case()
                },
                ExitDecision::GiveUp {
                    why: GiveUp::NotRestartable,
                    stop_now: true,
                },
            ),
            (
                ExitCase {
                    policy: RestartPolicy::Never,
                    ..case()
                },
                ExitDecision::GiveUp {
                    why: GiveUp::PolicyNever,
                    stop_now: true,
                },
            ),
            (
                ExitCase {
                    failed: false,
                    ..case()
                },
                ExitDecision::GiveUp {
                    why: GiveUp::EndedCleanly,
                    stop_now: false,
                },
            ),
            (
                ExitCase {
                    limit_reached: true,
                    ..case()
                },
                ExitDecision::GiveUp {
                    why: GiveUp::LimitUsedUp,
                    stop_now: false,
                },
            ),
            (
                ExitCase {
                    awaits_plant: true,
                    ..case()
                },
                ExitDecision::AwaitPlant,
            ),
            (case(), ExitDecision::Restart),
        ];
        assert_eq!(rows.len(), EXIT_TABLE.len(), "a row without its test");
        for (i, (c, expected)) in rows.iter().enumerate() {
            assert_eq!(on_exit(c), *expected, "row {i}: {c:?}");
            // The row that decides is row i: no earlier guard matches.
            let first = EXIT_TABLE.iter().position(|(guard, _)| guard(c));
            assert_eq!(first, Some(i), "{c:?}");
        }
    }

    #[test]
    fn the_plant_is_never_restarted_whatever_its_policy_or_fault() {
        for policy in RestartPolicy::ALL {
            for failed in [false, true] {
                for injected in [false, true] {
                    let c = ExitCase {
                        restartable: Role::Plant.restartable(),
                        policy,
                        failed,
                        injected,
                        ..case()
                    };
                    assert!(
                        matches!(on_exit(&c), ExitDecision::GiveUp { stop_now: true, .. }),
                        "{c:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn always_restarts_a_clean_exit_and_an_injected_fault_ignores_the_limit() {
        let clean = ExitCase {
            policy: RestartPolicy::Always,
            failed: false,
            ..case()
        };
        assert_eq!(on_exit(&clean), ExitDecision::Restart);
        let injected = ExitCase {
            limit_reached: true,
            injected: true,
            awaits_plant: true,
            ..case()
        };
        assert_eq!(on_exit(&injected), ExitDecision::AwaitPlant);
        // A clean exit under on-failure is given up even when injected: there is nothing to
        // recover from.
        let clean_injected = ExitCase {
            failed: false,
            injected: true,
            ..case()
        };
        assert!(matches!(
            on_exit(&clean_injected),
            ExitDecision::GiveUp { .. }
        ));
    }

    #[test]
    fn the_backoff_doubles_per_restart_in_the_window_up_to_a_minute() {
        assert_eq!(backoff_ns(0, 5), 0, "0: at once, every time");
        assert_eq!(backoff_ns(20, 0), 20_000_000, "the first restart");
        assert_eq!(backoff_ns(20, 1), 20_000_000);
        assert_eq!(backoff_ns(20, 2), 40_000_000);
        assert_eq!(backoff_ns(20, 4), 160_000_000);
        assert_eq!(backoff_ns(20, 30), MAX_BACKOFF_MS * 1_000_000);
        assert_eq!(backoff_ns(u32::MAX, 40), MAX_BACKOFF_MS * 1_000_000);
    }

    #[test]
    fn the_restart_window_forgets_restarts_older_than_it() {
        let mut w = RestartWindow::default();
        let s = 1_000_000_000;
        for t in [0, s, 2 * s] {
            w.push(t);
        }
        assert_eq!(w.count(2 * s, 10_000), 3);
        // 10.5 s later the first two are out of a 10 s window.
        assert_eq!(w.count(11 * s + s / 2, 10_000), 1);
        assert_eq!(w.count(100 * s, 10_000), 0);
    }

    #[test]
    fn a_silent_process_is_hung_when_stopped_blocked_or_spinning_not_when_starved() {
        let timeout = 100;
        // Stopped: at once.
        assert_eq!(hang_verdict('T', 0, 0, None, timeout).0, Hang::Stopped);
        assert_eq!(hang_verdict('t', 0, 0, None, timeout).0, Hang::Stopped);
        // The silence begins: remembered, undecided.
        let (v, s) = hang_verdict('R', 7, 1000, None, timeout);
        assert_eq!((v, s), (Hang::Undecided, Some((1000, 7))));
        // Less than half a timeout: undecided.
        assert_eq!(hang_verdict('S', 7, 1049, s, timeout).0, Hang::Undecided);
        // Half a timeout asleep: blocked.
        assert_eq!(hang_verdict('S', 7, 1050, s, timeout).0, Hang::Blocked);
        assert_eq!(hang_verdict('D', 7, 1050, s, timeout).0, Hang::Blocked);
        // Runnable and on the CPU half of the time or more: spinning.
        assert_eq!(
            hang_verdict('R', 7 + 25, 1050, s, timeout).0,
            Hang::Spinning
        );
        // Runnable but barely on the CPU: starved; the silence starts again from now.
        let (v, again) = hang_verdict('R', 7 + 5, 1050, s, timeout);
        assert_eq!((v, again), (Hang::Starved, Some((1050, 12))));
        assert_eq!(Hang::Starved.why(), None);
        assert_eq!(Hang::Spinning.why(), Some("loops without stepping"));
    }

    #[test]
    fn a_spare_is_kept_only_in_real_time_for_an_up_role_that_wants_one() {
        let policy = rtflight_config::RoleSection::default_for(Role::Attitude).supervision();
        let base = SpareCase {
            role: Role::Attitude,
            policy,
            state: Supervised::Up,
            has_spare: false,
            spare_failures: 0,
            lockstep: false,
        };
        assert!(wants_spare(&base));
        for not in [
            SpareCase {
                lockstep: true,
                ..base
            },
            SpareCase {
                role: Role::Plant,
                ..base
            },
            SpareCase {
                state: Supervised::Starting,
                ..base
            },
            SpareCase {
                has_spare: true,
                ..base
            },
            SpareCase {
                spare_failures: MAX_SPARE_FAILURES,
                ..base
            },
            SpareCase {
                policy: Supervision {
                    spare: false,
                    ..policy
                },
                ..base
            },
            SpareCase {
                policy: Supervision {
                    restart: RestartPolicy::Never,
                    ..policy
                },
                ..base
            },
        ] {
            assert!(!wants_spare(&not), "{not:?}");
        }
    }

    #[test]
    fn the_command_line_policy_applies_to_every_role_but_the_plant() {
        let own = |r| rtflight_config::RoleSection::default_for(r).supervision();
        for role in Role::ALL {
            let p = effective_policy(role, own(role), Some(RestartPolicy::Never));
            assert_eq!(p.restart, RestartPolicy::Never, "{role}");
            let p = effective_policy(role, own(role), Some(RestartPolicy::OnFailure));
            let expected = if role.restartable() {
                RestartPolicy::OnFailure
            } else {
                RestartPolicy::Never
            };
            assert_eq!(p.restart, expected, "{role}");
            assert_eq!(effective_policy(role, own(role), None), own(role));
        }
    }
}
