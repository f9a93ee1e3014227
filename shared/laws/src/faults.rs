//! Which roles run at a step while some are down: the schedule of a lockstep run with faults
//! (faults.md §5). A down role runs nothing; a live role runs at its scheduled steps when its
//! trigger was published then, or — for a role with a timer of its own (the actuator's
//! output timer) — clocked by the step. A consumer waits for a scheduled input only if its
//! producer actually published it at the step the schedule assigns; otherwise it takes the
//! last sample it has, which then ages by simulated time until the input is stale and the
//! stage's failsafe takes over, at the same simulated instant in every run.
//!
//! Pure and deterministic: the plant, which decides the steps at which roles go down and
//! rejoin, and every role's harness evaluate the same functions on the same [`StackHealth`].

use crate::schedule::{Role, Schedule, Topic};

/// Up or down, and the steps of the last transitions of one role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RoleHealth {
    /// Up now.
    pub up: bool,
    /// The last step from which the role was down (it did not run at that step).
    pub down_step: Option<u64>,
    /// The last step from which it was up again (it runs from that step on).
    pub up_step: Option<u64>,
}

impl Default for RoleHealth {
    fn default() -> Self {
        Self {
            up: true,
            down_step: None,
            up_step: None,
        }
    }
}

impl RoleHealth {
    /// `true` if the role was up at `step`. Exact when at most one down interval lies
    /// within the look-back of the question (the fault planner spaces faults so).
    pub fn up_at(&self, step: u64) -> bool {
        match (self.up, self.down_step, self.up_step) {
            // Up now, last down interval [down, up).
            (true, Some(down), Some(up)) => !(down <= step && step < up),
            (true, _, _) => true,
            // Down since `down`.
            (false, Some(down), _) => step < down,
            (false, None, _) => false,
        }
    }
}

/// The health of every role (indexed by `Role as usize`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StackHealth {
    /// Per role.
    pub roles: [RoleHealth; Role::COUNT],
}

impl StackHealth {
    /// Every role up, no fault ever.
    pub fn all_up() -> Self {
        Self::default()
    }

    /// The health of `role`.
    pub fn role(&self, role: Role) -> &RoleHealth {
        &self.roles[role as usize]
    }

    /// `true` if `role` is up now.
    pub fn up(&self, role: Role) -> bool {
        self.roles[role as usize].up
    }

    /// `true` if no role has ever been down: the schedule then holds as it is (tested
    /// below), which is what the fast paths of [`Schedule::runs_with`] rely on.
    pub fn never_faulted(&self) -> bool {
        *self == Self::all_up()
    }

    /// `true` if any role is down now.
    pub fn any_down(&self) -> bool {
        self.roles.iter().any(|r| !r.up)
    }

    /// `role` is down from `step` on (it does not run at `step`).
    pub fn mark_down(&mut self, role: Role, step: u64) {
        let r = &mut self.roles[role as usize];
        if r.up {
            r.up = false;
            r.down_step = Some(step);
        }
    }

    /// `role` runs again from `step` on.
    pub fn mark_up(&mut self, role: Role, step: u64) {
        let r = &mut self.roles[role as usize];
        if !r.up {
            r.up = true;
            r.up_step = Some(step);
        }
    }
}

impl Role {
    /// `true` for a role that a timer of its own runs when its trigger goes silent (the
    /// actuator's output timer, which holds and then disarms stale motor commands); other
    /// roles wait for their trigger.
    pub const fn has_own_timer(self) -> bool {
        matches!(self, Role::Actuator)
    }
}

impl Schedule {
    /// `true` if `role` runs at `step` under `health`: it is up then, the schedule runs it,
    /// and its trigger was published at that step (or it has a timer of its own).
    pub fn runs_with(&self, role: Role, step: u64, health: &StackHealth) -> bool {
        if role == Role::Plant {
            return true;
        }
        // Without a fault the schedule is the answer: skips the walk up the trigger chain,
        // which every input's readiness and every wake-up asks for.
        if health.never_faulted() {
            return self.runs(role, step);
        }
        if !health.role(role).up_at(step) || !self.runs(role, step) {
            return false;
        }
        role.has_own_timer()
            || role
                .trigger()
                .is_none_or(|t| self.published_with(t, step, health))
    }

    /// `true` if `topic` was published at `step` under `health`.
    pub fn published_with(&self, topic: Topic, step: u64, health: &StackHealth) -> bool {
        self.publishes(topic, step) && self.runs_with(topic.producer(), step, health)
    }

    /// The step whose sample of `topic` a consumer with `lag` must wait for at `step` under
    /// `health`: as [`Schedule::required_step`], but `None` (take the last sample there is)
    /// when the producer did not publish at that step because it, or the chain that
    /// triggers it, was down.
    pub fn required_step_with(
        &self,
        topic: Topic,
        step: u64,
        lag: u8,
        health: &StackHealth,
    ) -> Option<u64> {
        let required = self.required_step(topic, step, lag)?;
        self.published_with(topic, required, health)
            .then_some(required)
    }

    /// The last role, in causal order, that runs at `step` under `health` (the plant when no
    /// other does). With every role up, every other role running at `step` feeds it within the
    /// step, directly or through others (tested below), so only it wakes the plant. The
    /// plant's barrier still reads every role's progress: around a rejoin, the actuator
    /// clocked by its own timer under the health before it can report a step the chain has
    /// not reached yet (a barrier on the last role alone deadlocked there).
    pub fn last_role_with(&self, step: u64, health: &StackHealth) -> Role {
        Role::CAUSAL_ORDER
            .iter()
            .rev()
            .copied()
            .find(|r| self.runs_with(*r, step, health))
            .unwrap_or(Role::Plant)
    }

    /// The producer whose publication at `step` wakes `consumer` in lockstep: the last, in
    /// causal order, of the producers of its lag-0 inputs that publish at `step` under
    /// `health`. The consumer waits for all of them, so a wake-up from an earlier one only
    /// costs it a futile pass (the attitude loop woken by the angular velocity at a step where
    /// the position loop's setpoint is still to come). `None` if none publishes.
    pub fn waking_producer(&self, consumer: Role, step: u64, health: &StackHealth) -> Option<Role> {
        consumer
            .inputs()
            .iter()
            .filter(|i| i.lag == 0 && self.published_with(i.topic, step, health))
            .map(|i| i.topic.producer())
            .max_by_key(|r| r.causal_rank())
    }

    /// `true` if a sample of `topic` from `sample_step`, seen at `step`, is older than
    /// `stale_periods` periods of the topic (simulated time).
    pub fn stale_at(&self, topic: Topic, sample_step: u64, step: u64, stale_periods: u32) -> bool {
        step.saturating_sub(sample_step) > u64::from(stale_periods) * self.topic_period(topic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::Rates;

    fn schedule() -> Schedule {
        Schedule::new(Rates::default()).unwrap()
    }

    /// [`Schedule::runs_with`] without its fast path: the walk up the trigger chain.
    fn runs_by_the_chain(s: &Schedule, role: Role, step: u64, h: &StackHealth) -> bool {
        role == Role::Plant
            || (h.role(role).up_at(step)
                && s.runs(role, step)
                && (role.has_own_timer()
                    || role.trigger().is_none_or(|t| {
                        s.publishes(t, step) && runs_by_the_chain(s, t.producer(), step, h)
                    })))
    }

    #[test]
    fn without_a_fault_the_fast_path_answers_as_the_trigger_chain_does() {
        let h = StackHealth::all_up();
        assert!(h.never_faulted());
        let mut faulted = h;
        faulted.mark_down(Role::Mixer, 10);
        faulted.mark_up(Role::Mixer, 20);
        assert!(!faulted.never_faulted() && !faulted.any_down());
        // Every role up again, yet the mixer did not run in its down steps: the fast path
        // (the schedule alone) would say it did.
        assert!(!schedule().runs_with(Role::Mixer, 15, &faulted));
        assert!(schedule().runs(Role::Mixer, 15));
        for s in [
            schedule(),
            Schedule::new(Rates {
                physics_hz: 1000,
                angular_velocity_hz: 500,
                attitude_hz: 250,
                local_position_hz: 50,
                commander_hz: 10,
                actuator_hz: 250,
                ..Rates::default()
            })
            .unwrap(),
        ] {
            for k in 0..400 {
                for role in Role::ALL {
                    assert_eq!(
                        s.runs_with(role, k, &h),
                        runs_by_the_chain(&s, role, k, &h),
                        "{role} at {k}"
                    );
                    // A past fault takes the chain's walk: the mixer's down steps say so.
                    assert_eq!(
                        s.runs_with(role, k, &faulted),
                        runs_by_the_chain(&s, role, k, &faulted),
                        "{role} at {k} after a fault"
                    );
                }
            }
        }
    }

    #[test]
    fn with_every_role_up_the_fault_schedule_is_the_schedule() {
        let s = schedule();
        let h = StackHealth::all_up();
        for k in 0..400 {
            for role in Role::ALL {
                assert_eq!(s.runs_with(role, k, &h), s.runs(role, k), "{role} at {k}");
                for input in role.inputs() {
                    assert_eq!(
                        s.required_step_with(input.topic, k, input.lag, &h),
                        s.required_step(input.topic, k, input.lag)
                    );
                }
            }
        }
    }

    /// The roles whose step-`step` outputs `role` waits for at `step`, directly or through
    /// others (lag-0 inputs published at that step), the plant left out.
    fn feeders(s: &Schedule, role: Role, step: u64, h: &StackHealth, out: &mut Vec<Role>) {
        for input in role.inputs().iter().filter(|i| i.lag == 0) {
            let producer = input.topic.producer();
            if producer != Role::Plant
                && s.published_with(input.topic, step, h)
                && !out.contains(&producer)
            {
                out.push(producer);
                feeders(s, producer, step, h, out);
            }
        }
    }

    #[test]
    fn with_every_role_up_the_last_role_of_a_step_is_fed_by_every_other_role_running_then() {
        let h = StackHealth::all_up();
        // The default rates, and every schedule a configuration may give at 1000 Hz physics
        // with the other rates from a grid of its divisors.
        let mut schedules = vec![schedule()];
        let hz = [1000, 500, 250, 200, 100, 50, 20, 10];
        for angular_velocity_hz in hz {
            for attitude_hz in hz {
                for local_position_hz in hz {
                    for commander_hz in hz {
                        for actuator_hz in hz {
                            let rates = Rates {
                                physics_hz: 1000,
                                angular_velocity_hz,
                                attitude_hz,
                                local_position_hz,
                                commander_hz,
                                actuator_hz,
                                ..Rates::default()
                            };
                            if let Ok(s) = Schedule::new(rates) {
                                schedules.push(s);
                            }
                        }
                    }
                }
            }
        }
        assert!(schedules.len() > 100, "{} schedules", schedules.len());
        for s in &schedules {
            // Two of the longest period (100 steps at 10 Hz) cover every combination.
            for k in 0..200 {
                let last = s.last_role_with(k, &h);
                let mut fed_by = Vec::new();
                feeders(s, last, k, &h, &mut fed_by);
                for role in Role::CAUSAL_ORDER {
                    if role != last && s.runs_with(role, k, &h) {
                        assert!(
                            fed_by.contains(&role),
                            "{role} at {k} does not feed {last} ({:?})",
                            s.rates()
                        );
                    }
                }
            }
        }
        let s = schedule();
        // The actuator's steps end with it, the others with the mixer.
        assert_eq!(s.last_role_with(2, &h), Role::Actuator);
        assert_eq!(s.last_role_with(3, &h), Role::Mixer);
    }

    #[test]
    fn a_consumer_is_woken_by_the_last_producer_it_waits_for_at_that_step() {
        let s = schedule();
        let h = StackHealth::all_up();
        let waker = |consumer, k| s.waking_producer(consumer, k, &h);
        // The attitude loop: the estimator, but the position loop at its 100 Hz steps (the
        // setpoint comes after the angular velocity), also at the commander's 20 Hz steps.
        assert_eq!(waker(Role::Attitude, 1), Some(Role::Estimator));
        assert_eq!(waker(Role::Attitude, 4), Some(Role::Estimator));
        assert_eq!(waker(Role::Attitude, 8), Some(Role::Position));
        assert_eq!(waker(Role::Attitude, 40), Some(Role::Position));
        // The position loop: the estimator, the commander at its steps.
        assert_eq!(waker(Role::Position, 8), Some(Role::Estimator));
        assert_eq!(waker(Role::Position, 40), Some(Role::Commander));
        // The actuator: the mixer, also when the commander's status is new.
        assert_eq!(waker(Role::Actuator, 40), Some(Role::Mixer));
        // Every lag-0 input published at a step comes from the waker or before it.
        for k in 0..160 {
            for consumer in Role::CAUSAL_ORDER {
                let Some(w) = waker(consumer, k) else {
                    continue;
                };
                for input in consumer.inputs().iter().filter(|i| i.lag == 0) {
                    if s.published_with(input.topic, k, &h) {
                        assert!(input.topic.producer().causal_rank() <= w.causal_rank());
                    }
                }
            }
        }
        // A down position loop publishes nothing: the estimator wakes the attitude loop.
        let mut down = h;
        down.mark_down(Role::Position, 0);
        assert_eq!(
            s.waking_producer(Role::Attitude, 8, &down),
            Some(Role::Estimator)
        );
    }

    #[test]
    fn a_down_estimator_silences_every_role_it_triggers_but_the_actuator_timer() {
        let s = schedule();
        let mut h = StackHealth::all_up();
        h.mark_down(Role::Estimator, 100);
        assert!(s.runs_with(Role::Estimator, 99, &h));
        assert!(!s.runs_with(Role::Estimator, 100, &h));
        for role in [Role::Commander, Role::Position, Role::Attitude, Role::Mixer] {
            assert!((100..300).all(|k| !s.runs_with(role, k, &h)), "{role}");
        }
        assert!(s.runs_with(Role::Actuator, 100, &h));
        assert!(
            !s.runs_with(Role::Actuator, 101, &h),
            "only at its own period"
        );
        assert!(s.runs_with(Role::Plant, 150, &h));
    }

    #[test]
    fn consumers_do_not_wait_for_samples_a_down_producer_never_published() {
        let s = schedule();
        let mut h = StackHealth::all_up();
        h.mark_down(Role::Mixer, 100);
        // The actuator at 100 needs the motor commands of 100: never published.
        assert_eq!(s.required_step_with(Topic::MotorCommands, 100, 0, &h), None);
        // The attitude's lag-1 feedback of step 99 was published before the fault.
        assert_eq!(
            s.required_step_with(Topic::AllocatorStatus, 100, 1, &h),
            Some(99)
        );
        assert_eq!(
            s.required_step_with(Topic::AllocatorStatus, 101, 1, &h),
            None
        );
        // The vehicle status (commander, alive) is still waited for.
        assert_eq!(
            s.required_step_with(Topic::VehicleStatus, 120, 0, &h),
            Some(120)
        );
    }

    #[test]
    fn a_rejoined_role_runs_from_its_rejoin_step_and_is_waited_for_again() {
        let s = schedule();
        let mut h = StackHealth::all_up();
        h.mark_down(Role::Position, 100);
        h.mark_up(Role::Position, 117);
        assert!(!s.runs_with(Role::Position, 112, &h));
        assert!(s.runs_with(Role::Position, 120, &h));
        assert!(s.runs_with(Role::Position, 96, &h), "before the fault");
        // At 118 the attitude setpoint of 112 was never published: take what there is.
        assert_eq!(
            s.required_step_with(Topic::AttitudeSetpoint, 118, 0, &h),
            None
        );
        assert_eq!(
            s.required_step_with(Topic::AttitudeSetpoint, 121, 0, &h),
            Some(120)
        );
        // The commander's lag-1 feedback at 120 looks back to 112: not published.
        assert_eq!(
            s.required_step_with(Topic::AttitudeSetpoint, 120, 1, &h),
            None
        );
    }

    #[test]
    fn up_at_answers_for_the_last_down_interval() {
        let mut r = RoleHealth::default();
        assert!(r.up_at(0) && r.up_at(1000));
        r.up = false;
        r.down_step = Some(50);
        assert!(r.up_at(49) && !r.up_at(50) && !r.up_at(60));
        r.up = true;
        r.up_step = Some(70);
        assert!(r.up_at(49) && !r.up_at(50) && !r.up_at(69) && r.up_at(70));
    }

    #[test]
    fn inputs_go_stale_after_their_periods_of_simulated_time() {
        let s = schedule();
        // Motor commands every step: 10 periods = 10 steps.
        assert!(!s.stale_at(Topic::MotorCommands, 100, 110, 10));
        assert!(s.stale_at(Topic::MotorCommands, 100, 111, 10));
        // Vehicle status every 40 steps.
        assert!(!s.stale_at(Topic::VehicleStatus, 0, 400, 10));
        assert!(s.stale_at(Topic::VehicleStatus, 0, 401, 10));
    }
}
