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
    pub roles: [RoleHealth; 7],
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
