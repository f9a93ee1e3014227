//! The plant's side of deterministic fault injection in lockstep (faults.md §5). The plant is
//! the clock, so it decides at which step each role goes down and rejoins: before it publishes
//! a step it asks the supervisor to inject the faults planned for that step and waits until
//! they are done, marks the roles down from that step on, and publishes the stack health that
//! every role's harness schedules by. After the downtime (simulated) it asks for the respawn and
//! waits — wall time only — until the role is ready, restored, and every live publisher has
//! handed it the last sample of its topic; the role then rejoins at that step boundary. A role
//! that dies unplanned is marked down at the step the plant notices it and rejoins as soon as
//! the supervisor has it back (no simulated downtime beyond that).
//!
//! A role with an active standby is never down: a kill takes one of its two replicas and
//! the other flies on. After the downtime the plant has a new standby join, exactly in step:
//! before a step that follows one of the survivor's checkpoints (its state after the last
//! step it ran), so the joiner, restored from it, runs every following step on the same
//! inputs and the divergence check holds it to byte-identical outputs. A silent fault
//! (`corrupt`) leaves every process running.

use crate::clock::monotonic_ns;
use crate::ports::{Input, InputPort, Origin, Output, Ports};
use crate::signals;
use crate::supervision::SupervisionPorts;
use rtflight_laws::faults::StackHealth;
use rtflight_laws::schedule::{Role, Schedule};
use rtflight_msg as msg;
use rtflight_msg::{GoCommand, IpcError, StackHealthValue, Supervised, Wire};
use std::rc::Rc;
use std::time::Duration;

/// How long the plant sleeps between looks while it waits for the supervisor (wall).
const WAIT: Duration = Duration::from_micros(200);

/// What the plant knows of the roles with an active standby.
#[derive(Debug, Clone, Copy)]
pub struct StandbyPlan {
    /// Per role: `[runtime.<role>] standby = "active"`.
    pub active: [bool; Role::COUNT],
    /// Per role: its lockstep checkpoint period [steps] (`None`: a stateless role).
    pub checkpoint_period: [Option<u64>; Role::COUNT],
    /// The schedule.
    pub schedule: Schedule,
}

/// `true` if an active standby of `role`, restored from the survivor's latest checkpoint,
/// is in step with the survivor when it joins before step `s`: the survivor's last run
/// before `s` was a checkpoint step — the first run of the role in its checkpoint period
/// (`CheckpointWriter`'s rule) — so the checkpoint holds its state after that run. A
/// stateless role joins before any step.
pub fn exact_join(schedule: &Schedule, role: Role, s: u64, checkpoint_period: Option<u64>) -> bool {
    let Some(period) = checkpoint_period else {
        return true;
    };
    let Some(before) = s.checked_sub(1) else {
        return false;
    };
    let r = schedule.role_period(role);
    let last_run = before / r * r;
    let first_run_in_period = (last_run / period * period).div_ceil(r) * r;
    last_run == first_run_in_period
}

/// The plant's fault bookkeeping.
pub struct LockstepFaults {
    value: StackHealthValue,
    standby: StandbyPlan,
    /// Per role with an active standby: the step from which a new standby joins.
    join_at: [Option<u64>; Role::COUNT],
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
    pub fn new(p: &Ports, standby: StandbyPlan) -> Result<Self, IpcError> {
        Ok(Self {
            value: StackHealthValue::default(),
            standby,
            join_at: [None; Role::COUNT],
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

    fn entry(&self, role: Role) -> msg::RoleSupervision {
        self.supervisor
            .latest_received()
            .map(|s| *s.value.role(role))
            .unwrap_or_default()
    }

    /// `true` if `role` has an active standby up beside its current instance.
    fn standby_up(&self, role: Role) -> bool {
        self.standby.active[role as usize]
            && self.entry(role).standby() == Ok(Supervised::Up)
            && self.supervised(role) == Some(Supervised::Up)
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
            if !signal.ends_process() || self.standby_up(role) {
                if !self.replica_fault(p, sup, step, role, signal) {
                    return false;
                }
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
        if !self.standby_joins(p, sup, step) {
            return false;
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
            if !self.await_connected(p, sup, step, role) {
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

    /// A planned fault that leaves `role` flying: a silent one (its process runs on with a
    /// bit of its state flipped), or the death of one of its two replicas (the other goes
    /// on, and a new standby joins after the downtime). Waits (wall time) until the
    /// supervisor has done it; `false` on a stop request.
    fn replica_fault(
        &mut self,
        p: &Ports,
        sup: &mut SupervisionPorts,
        step: u64,
        role: Role,
        signal: msg::FaultSignal,
    ) -> bool {
        let before = self.entry(role);
        self.value.kill_requests[role as usize] = Some(signal);
        self.publish(step);
        let done = self.wait_until(p, sup, step, |s| {
            let now = s.entry(role);
            if signal.ends_process() {
                now.pid != before.pid || s.supervised(role) != Some(Supervised::Up)
            } else {
                now.faults_injected != before.faults_injected || now.pid != before.pid
            }
        });
        self.value.kill_requests[role as usize] = None;
        if !done {
            return false;
        }
        if signal.ends_process() {
            self.join_at[role as usize] = Some(step + self.plan.downtime_steps.max(1));
        }
        // The kill request is withdrawn in the health published next.
        self.publish(step);
        true
    }

    /// New active standbys join (each role whose standby is down once its downtime is over,
    /// at the first step it can join exactly, [`exact_join`]): the supervisor starts it from
    /// the survivor's latest checkpoint when asked, and the plant waits until it is ready
    /// and every live publisher has handed it its last sample. `false` on a stop request.
    fn standby_joins(&mut self, p: &Ports, sup: &mut SupervisionPorts, step: u64) -> bool {
        for role in Role::CAUSAL_ORDER {
            let i = role as usize;
            if !self.standby.active[i]
                || !self.value.health.up(role)
                || self.supervised(role) != Some(Supervised::Up)
                || self.entry(role).standby() != Ok(Supervised::Down)
            {
                continue;
            }
            // A standby that died unplanned joins again as soon as it can.
            let at = *self.join_at[i].get_or_insert(step);
            if step < at
                || !exact_join(
                    &self.standby.schedule,
                    role,
                    step,
                    self.standby.checkpoint_period[i],
                )
            {
                continue;
            }
            self.value.respawn_requests[i] = true;
            self.publish(step);
            let up = self.wait_until(p, sup, step, |s| {
                matches!(
                    s.entry(role).standby(),
                    Ok(Supervised::Up | Supervised::GivenUp)
                ) || s.supervised(role) != Some(Supervised::Up)
            });
            self.value.respawn_requests[i] = false;
            if !up {
                return false;
            }
            self.join_at[i] = None;
            if self.entry(role).standby() != Ok(Supervised::Up) {
                continue;
            }
            if !self.await_connected(p, sup, step, role) {
                return false;
            }
            self.publish(step);
        }
        true
    }

    /// Every live publisher must have connected a new instance of `role`'s subscribers (and
    /// handed them its last sample) before it sees its first step: waits for that (wall
    /// time); `false` on a stop request.
    fn await_connected(
        &mut self,
        p: &Ports,
        sup: &mut SupervisionPorts,
        step: u64,
        role: Role,
    ) -> bool {
        let generation = self
            .supervisor
            .latest_received()
            .map_or(0, |s| s.value.role(role).ready_generation);
        self.wake_all();
        self.wait_until(p, sup, step, |s| s.connected(role, generation))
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

#[cfg(test)]
mod tests {
    use super::exact_join;
    use rtflight_laws::schedule::{Rates, Role, Schedule};

    #[allow(clippy::panic, reason = "a test's set-up failed")]
    fn schedule() -> Schedule {
        Schedule::new(Rates::default()).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn a_stateful_standby_joins_right_after_a_checkpoint_of_its_survivor() {
        let s = schedule();
        // 800 Hz estimator, checkpoints every 40 steps (20 Hz) at the first step of each
        // period: it joins before step 41, 81, … and at no step between.
        let p = Some(40);
        assert!(exact_join(&s, Role::Estimator, 41, p));
        assert!(exact_join(&s, Role::Estimator, 81, p));
        assert!(!exact_join(&s, Role::Estimator, 42, p));
        assert!(!exact_join(&s, Role::Estimator, 80, p));
        // The 100 Hz position loop runs every 8 steps: after its run at 40 it does not run
        // again before 48, so it joins before 41 … 48.
        for k in 41..=48 {
            assert!(exact_join(&s, Role::Position, k, p), "{k}");
        }
        assert!(!exact_join(&s, Role::Position, 49, p));
        // Before the first step there is no checkpoint to join from.
        assert!(!exact_join(&s, Role::Estimator, 0, p));
    }

    #[test]
    fn a_stateless_standby_joins_before_any_step() {
        let s = schedule();
        for k in [1, 2, 17, 1000] {
            assert!(exact_join(&s, Role::Mixer, k, None));
        }
    }
}
