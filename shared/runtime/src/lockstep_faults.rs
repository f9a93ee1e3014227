//! The plant's side of deterministic fault injection in lockstep (faults.md §5). The plant is
//! the clock, so it decides at which step each role goes down and rejoins: before it publishes
//! a step it asks the supervisor to inject the faults planned for that step and waits until
//! they are done, marks the roles down from that step on, and publishes the stack health that
//! every role's harness schedules by. After the downtime (simulated) it asks for the respawn and
//! waits — wall time only — until the role is ready, restored, and every live publisher has
//! handed it the last sample of its topic; the role then rejoins at that step boundary. A role
//! that dies unplanned is marked down at the step the plant notices it and rejoins as soon as
//! the supervisor has it back (no simulated downtime beyond that).

use crate::clock::monotonic_ns;
use crate::ports::{Input, InputPort, Origin, Output, Ports};
use crate::signals;
use crate::supervision::SupervisionPorts;
use rtflight_laws::faults::StackHealth;
use rtflight_laws::schedule::Role;
use rtflight_msg as msg;
use rtflight_msg::{GoCommand, IpcError, StackHealthValue, Supervised, Wire};
use std::rc::Rc;
use std::time::Duration;

/// How long the plant sleeps between looks while it waits for the supervisor (wall).
const WAIT: Duration = Duration::from_micros(200);

/// The plant's fault bookkeeping.
pub struct LockstepFaults {
    value: StackHealthValue,
    plan: Box<GoCommand>,
    next_fault: usize,
    rejoin_at: [Option<u64>; Role::COUNT],
    published: Option<(u64, StackHealthValue)>,
    output: Output<msg::StackHealthMsg>,
    supervisor: Input<msg::SupervisorState>,
    heartbeats: Vec<(Role, Input<msg::Heartbeat>)>,
    wakes: Vec<(
        Role,
        Rc<iceoryx2::port::notifier::Notifier<rtflight_msg::Ipc>>,
    )>,
}

impl LockstepFaults {
    /// The bookkeeping of a run, its ports opened before the flight starts (opening ports
    /// takes milliseconds that the plant's heartbeat must not miss once it is up).
    pub fn new(p: &Ports) -> Result<Self, IpcError> {
        Ok(Self {
            value: StackHealthValue::default(),
            plan: Box::new(GoCommand::new(0)),
            next_fault: 0,
            rejoin_at: [None; Role::COUNT],
            published: None,
            output: p.output_on(msg::StackHealthMsg::NAME, false)?,
            supervisor: p.subscribe()?,
            heartbeats: Role::CAUSAL_ORDER
                .iter()
                .map(|r| Ok((*r, p.subscribe_on(&msg::heartbeat_suffix(*r))?)))
                .collect::<Result<_, IpcError>>()?,
            wakes: Role::CAUSAL_ORDER
                .iter()
                .map(|r| Ok((*r, p.notifier(*r)?)))
                .collect::<Result<_, IpcError>>()?,
        })
    }

    /// The fault plan of the run (from the launcher's go).
    pub fn set_plan(&mut self, plan: GoCommand) {
        *self.plan = plan;
        self.next_fault = 0;
    }

    /// Which roles are up.
    pub fn health(&self) -> &StackHealth {
        &self.value.health
    }

    fn supervised(&self, role: Role) -> Option<Supervised> {
        self.supervisor
            .latest_received()
            .and_then(|s| s.value.supervised(role).ok())
    }

    fn publish(&mut self, step: u64) {
        self.output.send(
            Origin {
                step,
                timestamp_ns: 0,
                ..Origin::default()
            },
            &self.value,
        );
        self.published = Some((step, self.value));
    }

    fn wake_all(&self) {
        for (_, n) in &self.wakes {
            let _ = n.notify();
        }
    }

    /// Marks every role the supervisor no longer has up as down from `step`; `true` if any.
    fn notice_deaths(&mut self, step: u64) -> bool {
        let mut changed = false;
        for role in Role::CAUSAL_ORDER {
            if self.value.health.up(role)
                && self.supervised(role).is_some_and(|s| s != Supervised::Up)
            {
                self.value.health.mark_down(role, step);
                changed = true;
            }
        }
        changed
    }

    /// While the plant waits at the barrier of `step`: a role that died meanwhile is down from
    /// this step; the health is republished and every role woken to re-evaluate what it waits
    /// for. `true` if anything changed.
    pub fn during_barrier(&mut self, step: u64) -> bool {
        self.supervisor.drain();
        if self.notice_deaths(step) {
            self.publish(step);
            self.wake_all();
            return true;
        }
        false
    }

    /// Everything that happens before the plant publishes `step`: planned faults, deaths,
    /// rejoins; then the stack health, if it changed or a role is down (it is the clock of
    /// the roles whose trigger is silent). Waits (wall time) as needed; `false` if a stop was
    /// requested meanwhile.
    pub fn before_step(&mut self, p: &Ports, step: u64, sup: &mut SupervisionPorts) -> bool {
        self.supervisor.drain();
        self.notice_deaths(step);
        // Planned faults of this step.
        while let Some(f) = self.plan.faults().get(self.next_fault).copied() {
            if f.step > step {
                break;
            }
            self.next_fault += 1;
            // The plan was checked when it was decoded.
            let (Ok(role), Ok(signal)) = (f.target(), f.fault_signal()) else {
                continue;
            };
            if f.step < step || !role.restartable() || !self.value.health.up(role) {
                continue;
            }
            self.value.kill_requests[role as usize] = Some(signal);
            self.publish(step);
            let done =
                self.wait_until(p, sup, step, |s| s.supervised(role) != Some(Supervised::Up));
            self.value.kill_requests[role as usize] = None;
            if !done {
                return false;
            }
            self.value.health.mark_down(role, step);
            self.rejoin_at[role as usize] = Some(step + self.plan.downtime_steps.max(1));
        }
        // Rejoins.
        for role in Role::CAUSAL_ORDER {
            if self.value.health.up(role) {
                continue;
            }
            if self.rejoin_at[role as usize].is_some_and(|at| step < at) {
                continue;
            }
            match self.supervised(role) {
                Some(Supervised::GivenUp) | None => continue,
                _ => {}
            }
            if self.rejoin_at[role as usize].is_some() {
                // Planned: the supervisor respawns it when asked.
                self.value.respawn_requests[role as usize] = true;
                self.publish(step);
            }
            let up = self.wait_until(p, sup, step, |s| {
                matches!(
                    s.supervised(role),
                    Some(Supervised::Up | Supervised::GivenUp)
                )
            });
            self.value.respawn_requests[role as usize] = false;
            if !up {
                return false;
            }
            if self.supervised(role) == Some(Supervised::GivenUp) {
                continue;
            }
            // Every live publisher must have connected the new subscribers (and handed them
            // its last sample) before the restarted role sees its first step.
            let generation = self
                .supervisor
                .latest_received()
                .map_or(0, |s| s.value.role(role).ready_generation);
            self.wake_all();
            if !self.wait_until(p, sup, step, |s| s.connected(role, generation)) {
                return false;
            }
            self.value.health.mark_up(role, step);
            self.rejoin_at[role as usize] = None;
        }
        let changed = self.published.is_none_or(|(_, v)| v != self.value);
        if changed || self.value.health.any_down() {
            self.publish(step);
            if self.value.health.any_down() {
                self.wake_all();
            }
        }
        true
    }

    /// `true` if every live role other than `rejoining` reports connections of at least
    /// `generation`.
    fn connected(&self, rejoining: Role, generation: u64) -> bool {
        self.heartbeats.iter().all(|(role, beat)| {
            *role == rejoining
                || !self.value.health.up(*role)
                || beat
                    .latest_received()
                    .is_some_and(|b| b.value.connections_generation >= generation)
        })
    }

    /// Waits until `done` holds, draining the supervisor state and heartbeats; `false` on a
    /// stop request. The plant's own publishers are connected by the caller's supervision.
    fn wait_until(
        &mut self,
        p: &Ports,
        sup: &mut SupervisionPorts,
        step: u64,
        done: impl Fn(&Self) -> bool,
    ) -> bool {
        let mut warned = false;
        let since = monotonic_ns();
        loop {
            // The plant is alive while it waits: its heartbeat goes on.
            sup.drain(p);
            sup.heartbeat(monotonic_ns(), step, step);
            self.supervisor.drain();
            // The plant's own publishers hand a restarted subscriber their last sample too.
            p.update_connections();
            for (_, b) in &self.heartbeats {
                b.drain();
            }
            if done(self) {
                return true;
            }
            if signals::stop_requested() {
                return false;
            }
            if !warned && monotonic_ns().saturating_sub(since) > 10_000_000_000 {
                warned = true;
                eprintln!("rtflight-plant: lockstep: still waiting for the supervisor after 10 s");
            }
            std::thread::sleep(WAIT);
        }
    }
}
