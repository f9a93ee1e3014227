//! The step schedule shared by the multi-process stack and the in-process reference: which
//! role runs at which physics step, which topic it publishes then, and which step's sample of
//! each input it must consume. Defined once here so that a lockstep run of separate processes
//! and `rtflight sim` execute the same computation on the same inputs, bit for bit.
//!
//! Time is counted in physics steps `k` (the IMU sample is the heartbeat, architecture.md §4);
//! step `k` happens at `k · step_period_ns`. Every topic is published at the steps that are
//! multiples of its period (so everything is published at step 0), and within one step the
//! roles run in causal order [`Role::CAUSAL_ORDER`]. A consumer of topic `T` with lag `L` at
//! step `k` uses the sample `T` published at the last publication step ≤ `k − L`; lag 1 marks
//! feedback (allocator status → rate law, thrust → land detector), which comes from an
//! earlier step.

use core::fmt;

use serde::{Deserialize, Serialize};

crate::named_enum! {
    /// One process of the stack.
    #[derive(Debug, Hash, PartialOrd, Ord)]
    pub enum Role: "role" as u8 {
        /// Simulator: rigid body, motors, sensors.
        Plant = 0 => "plant",
        /// Sensor fusion: angular velocity, attitude, local and global position.
        Estimator = 1 => "estimator",
        /// Arming, flight mode, mission progress, land detection.
        Commander = 2 => "commander",
        /// Position controller (mc_pos_control).
        Position = 3 => "position",
        /// Attitude law and rate law (mc_att_control + mc_rate_control).
        Attitude = 4 => "attitude",
        /// Control allocation (control_allocator).
        Mixer = 5 => "mixer",
        /// Output stage: disarmed-output enforcement, PWM mapping.
        Actuator = 6 => "actuator",
    }
}

impl Role {
    /// The order in which roles run within one physics step, after the plant has published
    /// the step's sensor samples.
    pub const CAUSAL_ORDER: [Role; 6] = [
        Role::Estimator,
        Role::Commander,
        Role::Position,
        Role::Attitude,
        Role::Mixer,
        Role::Actuator,
    ];

    /// Place in a step: the plant 0, then [`Role::CAUSAL_ORDER`] from 1.
    pub fn causal_rank(self) -> usize {
        Role::CAUSAL_ORDER
            .iter()
            .position(|r| *r == self)
            .map_or(0, |i| i + 1)
    }

    /// The topic whose arrival starts this role's step (`None` for the plant, which is paced
    /// by lockstep progress or by its own timer).
    pub const fn trigger(self) -> Option<Topic> {
        match self {
            Role::Plant => None,
            Role::Estimator => Some(Topic::Imu),
            Role::Commander | Role::Position => Some(Topic::LocalPosition),
            Role::Attitude => Some(Topic::AngularVelocity),
            Role::Mixer => Some(Topic::TorqueThrustSetpoint),
            Role::Actuator => Some(Topic::MotorCommands),
        }
    }

    /// Position of this role in the IMU → actuator chain (the slot of its hop in a header's
    /// `chain_ns`); `None` for roles off the chain. Exhaustive, so a new role has to say.
    pub const fn chain_index(self) -> Option<usize> {
        match self {
            Role::Estimator => Some(0),
            Role::Attitude => Some(1),
            Role::Mixer => Some(2),
            Role::Actuator => Some(3),
            Role::Plant | Role::Commander | Role::Position => None,
        }
    }

    /// `false` for the one role the supervisor never restarts: the plant is the simulated
    /// world (or the sensors' source), and a new world mid-flight is another flight. Every
    /// rule that treats the plant apart (restart policy, spares, the supervisor's verdicts)
    /// asks here. Exhaustive, so a new role has to say.
    pub const fn restartable(self) -> bool {
        match self {
            Role::Plant => false,
            Role::Estimator
            | Role::Commander
            | Role::Position
            | Role::Attitude
            | Role::Mixer
            | Role::Actuator => true,
        }
    }

    /// The role's SCHED_FIFO priority in real time unless `[runtime.<role>] priority` says
    /// otherwise: PX4's work-queue order (rate, mixer and actuator highest, then attitude,
    /// estimator, position, commander), with each consumer of the IMU → actuator chain above
    /// its producer (estimator 70 < attitude 80 < mixer 81 < actuator 82: a wake-up preempts
    /// at once, and the producer's bookkeeping waits until the chain is through), and the
    /// plant above the chain it feeds (90: it samples on its deadline, then the chain runs).
    /// Exhaustive, so a new role has to say.
    pub const fn default_priority(self) -> u8 {
        match self {
            Role::Plant => 90,
            Role::Estimator => 70,
            Role::Commander => 50,
            Role::Position => 60,
            Role::Attitude => 80,
            Role::Mixer => 81,
            Role::Actuator => 82,
        }
    }

    /// `true` if the role's stage keeps state worth a checkpoint for a warm restart
    /// (faults.md §4); the mixer and the actuator are stateless. Exhaustive, so a new role
    /// has to say.
    pub const fn keeps_state(self) -> bool {
        match self {
            Role::Estimator | Role::Commander | Role::Position | Role::Attitude => true,
            Role::Plant | Role::Mixer | Role::Actuator => false,
        }
    }

    /// The output by which a fault of this role is measured (its highest-rate one, the next
    /// stage's trigger on the chain): the longest interval without it around a fault is the
    /// fault's output gap. Exhaustive, so a new role has to say.
    pub const fn primary_output(self) -> Topic {
        match self {
            Role::Plant => Topic::Imu,
            Role::Estimator => Topic::AngularVelocity,
            Role::Commander => Topic::VehicleStatus,
            Role::Position => Topic::AttitudeSetpoint,
            Role::Attitude => Topic::TorqueThrustSetpoint,
            Role::Mixer => Topic::MotorCommands,
            Role::Actuator => Topic::ActuatorOutputs,
        }
    }

    /// The scheduled inputs of this role with their lags.
    pub const fn inputs(self) -> &'static [Input] {
        match self {
            Role::Plant => PLANT_INPUTS,
            Role::Estimator => ESTIMATOR_INPUTS,
            Role::Commander => COMMANDER_INPUTS,
            Role::Position => POSITION_INPUTS,
            Role::Attitude => ATTITUDE_INPUTS,
            Role::Mixer => MIXER_INPUTS,
            Role::Actuator => ACTUATOR_INPUTS,
        }
    }
}

const fn input(topic: Topic, lag: u8) -> Input {
    Input { topic, lag }
}
const PLANT_INPUTS: &[Input] = &[input(Topic::ActuatorOutputs, 0)];
const ESTIMATOR_INPUTS: &[Input] = &[
    input(Topic::Imu, 0),
    input(Topic::Baro, 0),
    input(Topic::Mag, 0),
    input(Topic::Gps, 0),
];
const COMMANDER_INPUTS: &[Input] = &[
    input(Topic::LocalPosition, 0),
    input(Topic::GlobalPosition, 0),
    input(Topic::AttitudeSetpoint, 1),
];
const POSITION_INPUTS: &[Input] = &[
    input(Topic::LocalPosition, 0),
    input(Topic::PositionSetpoint, 0),
    input(Topic::VehicleStatus, 0),
];
const ATTITUDE_INPUTS: &[Input] = &[
    input(Topic::AngularVelocity, 0),
    input(Topic::Attitude, 0),
    input(Topic::AttitudeSetpoint, 0),
    input(Topic::VehicleStatus, 0),
    input(Topic::AllocatorStatus, 1),
];
const MIXER_INPUTS: &[Input] = &[input(Topic::TorqueThrustSetpoint, 0)];
const ACTUATOR_INPUTS: &[Input] = &[
    input(Topic::MotorCommands, 0),
    input(Topic::VehicleStatus, 0),
];

/// A scheduled input of a role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Input {
    /// The topic consumed.
    pub topic: Topic,
    /// 0: the sample of the same step; 1: the sample of an earlier step (feedback).
    pub lag: u8,
}

crate::named_enum! {
    /// The data flowing between roles.
    #[derive(Debug, Hash, PartialOrd, Ord)]
    pub enum Topic: "topic" as u8 {
        /// Gyro + accelerometer (plant, every step).
        Imu = 0 => "imu",
        /// Barometer.
        Baro = 1 => "baro",
        /// Magnetometer.
        Mag = 2 => "mag",
        /// GPS fix.
        Gps = 3 => "gps",
        /// Simulator ground truth (plant, every step).
        GroundTruth = 4 => "ground_truth",
        /// Filtered angular velocity and its derivative (PX4 `vehicle_angular_velocity`).
        AngularVelocity = 5 => "angular_velocity",
        /// Attitude estimate (PX4 `vehicle_attitude`).
        Attitude = 6 => "attitude",
        /// Local position/velocity estimate (PX4 `vehicle_local_position`).
        LocalPosition = 7 => "local_position",
        /// Global position estimate (PX4 `vehicle_global_position`).
        GlobalPosition = 8 => "global_position",
        /// Arming, flight mode, land detection, mission progress (PX4 `vehicle_status` + friends).
        VehicleStatus = 9 => "vehicle_status",
        /// Mission setpoint triplet (PX4 `position_setpoint_triplet`).
        PositionSetpoint = 10 => "position_setpoint",
        /// Attitude setpoint (PX4 `vehicle_attitude_setpoint`).
        AttitudeSetpoint = 11 => "attitude_setpoint",
        /// Torque and thrust setpoints (PX4 `vehicle_torque_setpoint` + `vehicle_thrust_setpoint`).
        TorqueThrustSetpoint = 12 => "torque_thrust_setpoint",
        /// Allocator status with unallocated torque (PX4 `control_allocator_status`).
        AllocatorStatus = 13 => "allocator_status",
        /// Normalised motor commands (PX4 `actuator_motors`).
        MotorCommands = 14 => "motor_commands",
        /// Output values sent to the ESCs (PX4 `actuator_outputs`).
        ActuatorOutputs = 15 => "actuator_outputs",
    }
}

impl Topic {
    /// The role that publishes this topic.
    pub const fn producer(self) -> Role {
        match self {
            Topic::Imu | Topic::Baro | Topic::Mag | Topic::Gps | Topic::GroundTruth => Role::Plant,
            Topic::AngularVelocity
            | Topic::Attitude
            | Topic::LocalPosition
            | Topic::GlobalPosition => Role::Estimator,
            Topic::VehicleStatus | Topic::PositionSetpoint => Role::Commander,
            Topic::AttitudeSetpoint => Role::Position,
            Topic::TorqueThrustSetpoint => Role::Attitude,
            Topic::AllocatorStatus | Topic::MotorCommands => Role::Mixer,
            Topic::ActuatorOutputs => Role::Actuator,
        }
    }

    /// `true` if `role` consumes this topic on its schedule.
    pub fn is_consumed_by(self, role: Role) -> bool {
        role.inputs().iter().any(|i| i.topic == self)
    }

    /// Where this topic goes among its producer's outputs of one step, lower first (the one
    /// publish order of the stack, which the harness follows): first the topics that trigger
    /// no one, then the triggers of roles off the IMU → actuator chain, the chain's trigger
    /// last. A consumer woken by its trigger then finds every other sample of the step
    /// already there (the estimator is woken by the IMU once baro, magnetometer and GPS are
    /// out; the attitude loop by the angular velocity once the attitude is), and the chain's
    /// hop, timed from the trigger's publication, starts at the last of them.
    pub fn publish_rank(self) -> u8 {
        let triggers = |chain: bool| {
            Role::ALL
                .into_iter()
                .any(|r| r.trigger() == Some(self) && (!chain || r.chain_index().is_some()))
        };
        if triggers(true) {
            2
        } else if triggers(false) {
            1
        } else {
            0
        }
    }

    /// Whether a sample of this topic wakes `role`: an input the role may wait for within
    /// its step (lag 0), its trigger among them. A fed-back input (lag ≥ 1) was published a
    /// step before the role reads it, so its publication wakes no one (the allocator status
    /// woke the attitude process on every step for nothing).
    pub fn wakes(self, role: Role) -> bool {
        role.inputs().iter().any(|i| i.topic == self && i.lag == 0)
    }
}

/// Loop rates [Hz] (defaults from px4-reference.md §7 and architecture.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rates {
    /// Physics step and IMU rate (IMU_GYRO_RATEMAX on MC: 800).
    pub physics_hz: u32,
    /// Barometer (50).
    pub baro_hz: u32,
    /// Magnetometer (100).
    pub mag_hz: u32,
    /// GPS (10).
    pub gps_hz: u32,
    /// Angular velocity, rate controller and allocator (800).
    pub angular_velocity_hz: u32,
    /// Attitude estimate and attitude controller (IMU_INTEG_RATE: 200).
    pub attitude_hz: u32,
    /// Local position estimate and position controller (EKF2_PREDICT_US 10 ms: 100).
    pub local_position_hz: u32,
    /// Commander and navigator (20).
    pub commander_hz: u32,
    /// Actuator output (PWM frame rate: 400).
    pub actuator_hz: u32,
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            physics_hz: 800,
            baro_hz: 50,
            mag_hz: 100,
            gps_hz: 10,
            angular_velocity_hz: 800,
            attitude_hz: 200,
            local_position_hz: 100,
            commander_hz: 20,
            actuator_hz: 400,
        }
    }
}

/// Why a set of rates cannot be scheduled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScheduleError {
    /// A rate is zero or above the physics rate.
    OutOfRange {
        /// The offending rate's name.
        rate: &'static str,
        /// Its value [Hz].
        hz: u32,
    },
    /// A rate does not divide the physics rate.
    NotADivisor {
        /// The offending rate's name.
        rate: &'static str,
        /// Its value [Hz].
        hz: u32,
        /// The physics rate [Hz].
        physics_hz: u32,
    },
    /// A role would run at steps where its trigger topic is not published.
    TriggerMismatch {
        /// The role.
        role: Role,
        /// Its trigger topic.
        trigger: Topic,
    },
}

impl fmt::Display for ScheduleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ScheduleError::OutOfRange { rate, hz } => {
                write!(
                    f,
                    "{rate} = {hz} Hz must be at least 1 Hz and at most the physics rate"
                )
            }
            ScheduleError::NotADivisor {
                rate,
                hz,
                physics_hz,
            } => {
                write!(
                    f,
                    "{rate} = {hz} Hz must divide the physics rate {physics_hz} Hz"
                )
            }
            ScheduleError::TriggerMismatch { role, trigger } => write!(
                f,
                "the {role} rate must be a whole fraction of the {trigger} rate that triggers it"
            ),
        }
    }
}

impl std::error::Error for ScheduleError {}

/// Periods in physics steps, validated.
///
/// Serialised as its [`Rates`]; deserialisation rebuilds (and so re-validates) the periods
/// with [`Schedule::new`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "Rates", try_from = "Rates")]
pub struct Schedule {
    rates: Rates,
    topic_period: [u64; Topic::ALL.len()],
    role_period: [u64; Role::ALL.len()],
    step_period_ns: u64,
}

impl From<Schedule> for Rates {
    fn from(schedule: Schedule) -> Self {
        schedule.rates
    }
}

impl TryFrom<Rates> for Schedule {
    type Error = ScheduleError;

    fn try_from(rates: Rates) -> Result<Self, ScheduleError> {
        Self::new(rates)
    }
}

impl Schedule {
    /// Validates `rates` and derives every period.
    pub fn new(rates: Rates) -> Result<Self, ScheduleError> {
        let phys = rates.physics_hz;
        if phys == 0 || 1_000_000_000 % u64::from(phys) != 0 {
            return Err(ScheduleError::NotADivisor {
                rate: "physics_hz",
                hz: phys,
                physics_hz: 1_000_000_000,
            });
        }
        let period = |name: &'static str, hz: u32| -> Result<u64, ScheduleError> {
            if hz == 0 || hz > phys {
                return Err(ScheduleError::OutOfRange { rate: name, hz });
            }
            if !phys.is_multiple_of(hz) {
                return Err(ScheduleError::NotADivisor {
                    rate: name,
                    hz,
                    physics_hz: phys,
                });
            }
            Ok(u64::from(phys / hz))
        };
        let baro = period("baro_hz", rates.baro_hz)?;
        let mag = period("mag_hz", rates.mag_hz)?;
        let gps = period("gps_hz", rates.gps_hz)?;
        let rate = period("angular_velocity_hz", rates.angular_velocity_hz)?;
        let att = period("attitude_hz", rates.attitude_hz)?;
        let pos = period("local_position_hz", rates.local_position_hz)?;
        let cmd = period("commander_hz", rates.commander_hz)?;
        let act = period("actuator_hz", rates.actuator_hz)?;
        let mut topic_period = [1u64; Topic::ALL.len()];
        for t in Topic::ALL {
            topic_period[t as usize] = match t {
                Topic::Imu | Topic::GroundTruth => 1,
                Topic::Baro => baro,
                Topic::Mag => mag,
                Topic::Gps => gps,
                Topic::AngularVelocity | Topic::TorqueThrustSetpoint => rate,
                Topic::AllocatorStatus | Topic::MotorCommands => rate,
                Topic::Attitude => att,
                Topic::LocalPosition | Topic::GlobalPosition | Topic::AttitudeSetpoint => pos,
                Topic::VehicleStatus | Topic::PositionSetpoint => cmd,
                Topic::ActuatorOutputs => act,
            };
        }
        let mut role_period = [1u64; Role::ALL.len()];
        for r in Role::ALL {
            role_period[r as usize] = match r {
                Role::Plant | Role::Estimator => 1,
                Role::Commander => cmd,
                Role::Position => pos,
                Role::Attitude | Role::Mixer => rate,
                Role::Actuator => act,
            };
        }
        let schedule = Self {
            rates,
            topic_period,
            role_period,
            step_period_ns: 1_000_000_000 / u64::from(phys),
        };
        for r in Role::ALL {
            if let Some(trigger) = r.trigger()
                && !schedule
                    .role_period(r)
                    .is_multiple_of(schedule.topic_period(trigger))
            {
                return Err(ScheduleError::TriggerMismatch { role: r, trigger });
            }
        }
        if att % rate != 0 {
            return Err(ScheduleError::TriggerMismatch {
                role: Role::Attitude,
                trigger: Topic::Attitude,
            });
        }
        Ok(schedule)
    }

    /// The rates this schedule was built from.
    pub fn rates(&self) -> &Rates {
        &self.rates
    }

    /// Physics step period [ns].
    pub fn step_period_ns(&self) -> u64 {
        self.step_period_ns
    }

    /// Simulated time of step `k` [ns].
    pub fn time_ns(&self, step: u64) -> u64 {
        step * self.step_period_ns
    }

    /// The step whose time is `t_ns` (rounded down).
    pub fn step_at(&self, t_ns: u64) -> u64 {
        t_ns / self.step_period_ns
    }

    /// Period of `topic` in physics steps.
    pub fn topic_period(&self, topic: Topic) -> u64 {
        self.topic_period[topic as usize]
    }

    /// Period of `role` in physics steps.
    pub fn role_period(&self, role: Role) -> u64 {
        self.role_period[role as usize]
    }

    /// `true` if `role` runs at step `k`.
    pub fn runs(&self, role: Role, step: u64) -> bool {
        step.is_multiple_of(self.role_period(role))
    }

    /// `true` if `topic` is published at step `k`.
    pub fn publishes(&self, topic: Topic, step: u64) -> bool {
        step.is_multiple_of(self.topic_period(topic))
    }

    /// The step whose sample of `topic` a consumer with `lag` must use at step `k`: the last
    /// publication step ≤ `k − lag`, or `None` before the first publication.
    pub fn required_step(&self, topic: Topic, step: u64, lag: u8) -> Option<u64> {
        let k = step.checked_sub(u64::from(lag))?;
        let p = self.topic_period(topic);
        Some(k / p * p)
    }

    /// The last step ≤ `k` at which `role` ran.
    pub fn last_run(&self, role: Role, step: u64) -> u64 {
        let p = self.role_period(role);
        step / p * p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default() -> Schedule {
        Schedule::new(Rates::default()).unwrap()
    }

    #[test]
    fn each_role_is_measured_by_its_own_fastest_output() {
        let s = default();
        for role in Role::ALL {
            let out = role.primary_output();
            assert_eq!(out.producer(), role, "{role:?}");
            for t in Topic::ALL.into_iter().filter(|t| t.producer() == role) {
                assert!(s.topic_period(out) <= s.topic_period(t), "{role:?}: {t:?}");
            }
        }
    }

    #[test]
    fn default_rates_give_px4_like_periods() {
        let s = default();
        assert_eq!(s.step_period_ns(), 1_250_000);
        assert_eq!(s.topic_period(Topic::Imu), 1);
        assert_eq!(s.topic_period(Topic::Attitude), 4);
        assert_eq!(s.topic_period(Topic::LocalPosition), 8);
        assert_eq!(s.topic_period(Topic::Baro), 16);
        assert_eq!(s.topic_period(Topic::Mag), 8);
        assert_eq!(s.topic_period(Topic::Gps), 80);
        assert_eq!(s.role_period(Role::Commander), 40);
        assert_eq!(s.role_period(Role::Actuator), 2);
    }

    /// The chain slots follow the causal order, one per role on the IMU → actuator chain, and
    /// each role on it consumes what the previous one publishes.
    #[test]
    fn the_chain_is_the_imu_to_actuator_path_in_causal_order() {
        let chain: Vec<(usize, Role)> = Role::CAUSAL_ORDER
            .iter()
            .filter_map(|r| r.chain_index().map(|i| (i, *r)))
            .collect();
        assert_eq!(
            chain,
            vec![
                (0, Role::Estimator),
                (1, Role::Attitude),
                (2, Role::Mixer),
                (3, Role::Actuator)
            ]
        );
        assert_eq!(Role::Plant.chain_index(), None);
        for pair in chain.windows(2) {
            let trigger = pair[1].1.trigger().unwrap();
            assert_eq!(trigger.producer(), pair[0].1, "{trigger:?}");
        }
    }

    #[test]
    fn only_same_step_inputs_wake_their_consumer() {
        for role in Role::ALL {
            if let Some(trigger) = role.trigger() {
                assert!(trigger.wakes(role), "{role} by {trigger}");
            }
        }
        assert!(!Topic::AllocatorStatus.wakes(Role::Attitude));
        assert!(Topic::AllocatorStatus.is_consumed_by(Role::Attitude));
        assert!(!Topic::AttitudeSetpoint.wakes(Role::Commander));
        assert!(Topic::AttitudeSetpoint.wakes(Role::Attitude));
        for role in [Role::Position, Role::Attitude, Role::Actuator] {
            assert!(Topic::VehicleStatus.wakes(role), "{role}");
        }
        assert!(!Topic::Imu.wakes(Role::Attitude));
    }

    #[test]
    fn everything_runs_and_publishes_at_step_zero() {
        let s = default();
        assert!(Role::ALL.iter().all(|r| s.runs(*r, 0)));
        assert!(Topic::ALL.iter().all(|t| s.publishes(*t, 0)));
    }

    #[test]
    fn required_step_is_last_publication_at_or_before_step_minus_lag() {
        let s = default();
        assert_eq!(s.required_step(Topic::AttitudeSetpoint, 13, 0), Some(8));
        assert_eq!(s.required_step(Topic::AttitudeSetpoint, 16, 0), Some(16));
        assert_eq!(s.required_step(Topic::AttitudeSetpoint, 16, 1), Some(8));
        assert_eq!(s.required_step(Topic::AllocatorStatus, 0, 1), None);
        assert_eq!(s.required_step(Topic::AllocatorStatus, 5, 1), Some(4));
    }

    #[test]
    fn every_input_is_produced_by_a_role_that_runs_earlier_or_is_lagged() {
        for role in Role::ALL {
            for input in role.inputs() {
                let producer = input.topic.producer();
                if input.lag == 0 && role != Role::Plant && producer != Role::Plant {
                    let pos = |r: Role| Role::CAUSAL_ORDER.iter().position(|x| *x == r);
                    assert!(
                        pos(producer) < pos(role),
                        "{role} consumes {} from {producer}",
                        input.topic
                    );
                }
            }
        }
    }

    #[test]
    fn triggers_are_scheduled_inputs() {
        for role in Role::ALL {
            if let Some(t) = role.trigger() {
                assert!(t.is_consumed_by(role), "{role} trigger {t}");
            }
        }
    }

    #[test]
    fn invalid_rates_name_the_rate() {
        let err = Schedule::new(Rates {
            baro_hz: 0,
            ..Rates::default()
        })
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "baro_hz = 0 Hz must be at least 1 Hz and at most the physics rate"
        );
        let err = Schedule::new(Rates {
            gps_hz: 7,
            ..Rates::default()
        })
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "gps_hz = 7 Hz must divide the physics rate 800 Hz"
        );
        let err = Schedule::new(Rates {
            commander_hz: 160,
            local_position_hz: 100,
            ..Rates::default()
        })
        .unwrap_err();
        assert!(err.to_string().contains("commander"), "{err}");
        let err = Schedule::new(Rates {
            physics_hz: 0,
            ..Rates::default()
        })
        .unwrap_err();
        assert!(err.to_string().contains("physics_hz"));
    }

    #[test]
    fn role_names_round_trip() {
        for r in Role::ALL {
            assert_eq!(Role::from_name(r.name()), Some(r));
        }
        assert_eq!(Role::from_name("launcher"), None);
    }
}
