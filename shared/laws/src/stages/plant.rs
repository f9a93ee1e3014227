//! The plant stage: the simulator half of the loop. At each physics step it samples the
//! sensors that are due (from the schedule), and it advances the rigid body by one step with
//! the latest actuator outputs, decoding pulse widths as an ESC would.

use super::types::{ActuatorOutputs, GroundTruth};
use crate::control::output_mapping::{OutputMappingParams, pwm_to_command};
use crate::model::sensor_faults::{ActiveFaults, Failure, FaultPlan, FaultySensor, SensorFaults};
use crate::model::{
    MAX_ROTORS, MotorInput, Plant, RigidBodyState, SensorParams, SensorReadings, Sensors,
    SensorsDue, VehicleModel,
};
use crate::schedule::{Schedule, Topic};
use serde::{Deserialize, Serialize};

/// Plant stage configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantStageParams {
    /// Airframe.
    pub vehicle: VehicleModel,
    /// Sensor models.
    pub sensors: SensorParams,
    /// Seed of the one random generator.
    pub seed: u64,
    /// Initial heading [rad].
    pub initial_yaw: f64,
    /// The ESCs' pulse-width calibration (what PWM_MAIN_MIN/MAX map to 0 and 1).
    pub esc: OutputMappingParams,
    /// What the ESCs do when the pulse train stops.
    pub esc_timeout: EscTimeout,
    /// Sensor faults to inject, by physics step.
    pub faults: FaultPlan,
}

/// The ESCs' reaction to a lost signal (no new actuator output for a while): real ESCs stop
/// their motor after a signal timeout; some hold the last pulse width.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct EscTimeout {
    /// Signal timeout [physics steps]; 0 never times out.
    pub steps: u64,
    /// Hold the last pulse width after the timeout instead of stopping.
    pub hold: bool,
}

/// What the plant publishes at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantOutputs {
    /// Sensor readings (baro, mag and GPS only when due).
    pub sensors: SensorReadings,
    /// Ground truth.
    pub truth: GroundTruth,
    /// The sensor faults in force at this step.
    pub faults: ActiveFaults,
}

/// The simulator: vehicle dynamics plus sensors.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlantStage {
    schedule: Schedule,
    params: PlantStageParams,
    plant: Plant,
    sensors: Sensors,
    faults: SensorFaults,
    applied: MotorInput,
}

impl PlantStage {
    /// A vehicle at rest on the ground at home.
    pub fn new(schedule: Schedule, params: PlantStageParams) -> Self {
        Self {
            schedule,
            params,
            plant: Plant::new(
                params.vehicle,
                RigidBodyState::on_ground(params.initial_yaw),
            ),
            sensors: Sensors::new(params.sensors, params.seed),
            faults: SensorFaults::new(
                params.faults,
                params.seed,
                (params.sensors.home_lat, params.sensors.home_lon),
            ),
            applied: MotorInput::STOPPED,
        }
    }

    /// `true` if outputs received `age_steps` ago are past the ESCs' signal timeout.
    pub fn signal_lost(&self, age_steps: u64) -> bool {
        let t = self.params.esc_timeout;
        t.steps > 0 && age_steps > t.steps
    }

    /// The sensor models (their biases are the truth of an estimator's).
    pub fn sensors(&self) -> &Sensors {
        &self.sensors
    }

    /// The rigid body.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Samples ground truth and the sensors due at `step`. Call once per step, before
    /// [`advance`](Self::advance); the sensor noise generator moves on with every call.
    pub fn sample(&mut self, step: u64) -> PlantOutputs {
        let truth = self.plant.truth();
        let dt = self.schedule.step_period_ns() as f64 * 1e-9;
        let due = SensorsDue {
            baro: self.schedule.publishes(Topic::Baro, step),
            mag: self.schedule.publishes(Topic::Mag, step),
            gps: self.schedule.publishes(Topic::Gps, step),
            gps_epoch: self
                .schedule
                .publishes(Topic::Gps, step + gps_lag_steps(&self.params.sensors, dt)),
        };
        let mut sensors = self.sensors.sample(&truth, due, dt);
        self.faults.apply(step, &mut sensors);
        let count = self.params.vehicle.rotor_count.min(MAX_ROTORS);
        let mut motor_command = [0.0f32; MAX_ROTORS];
        for (dst, src) in motor_command
            .iter_mut()
            .zip(self.applied.command.iter())
            .take(count)
        {
            *dst = if self.applied.armed { *src as f32 } else { 0.0 };
        }
        PlantOutputs {
            sensors,
            truth: GroundTruth {
                position: truth.state.position,
                velocity: truth.state.velocity,
                attitude: truth.state.attitude,
                angular_velocity: truth.state.angular_velocity,
                acceleration: truth.acceleration,
                on_ground: truth.on_ground,
                motor_command,
                motor_count: count as u8,
            },
            faults: self.faults.active(),
        }
    }

    /// Starts `failure` on `sensor`'s `instance` (from 1; 0 every one) at `step` for
    /// `duration_steps` (0: until another injection ends it): `rtflight inject`,
    /// MAV_CMD_INJECT_FAILURE.
    pub fn inject(
        &mut self,
        sensor: FaultySensor,
        instance: u8,
        failure: Failure,
        step: u64,
        duration_steps: u64,
    ) {
        self.faults
            .inject(sensor, instance, failure, step, duration_steps);
    }

    /// Advances one physics step with `outputs` (the ESC inputs; `None` = nothing received
    /// yet, motors stopped), received `age_steps` physics steps ago: past the ESCs' signal
    /// timeout the motors stop (or hold the last pulse width, for ESCs configured so).
    pub fn advance(&mut self, outputs: Option<&ActuatorOutputs>, age_steps: u64) {
        let timeout = self.params.esc_timeout;
        let signal_lost = timeout.steps > 0 && age_steps > timeout.steps && !timeout.hold;
        self.applied = match outputs {
            Some(o) if o.armed && !signal_lost => {
                let mut command = [0.0; MAX_ROTORS];
                let n = usize::from(o.count).min(MAX_ROTORS);
                for (c, pwm) in command.iter_mut().zip(o.pwm_us.iter()).take(n) {
                    *c = f64::from(pwm_to_command(*pwm, &self.params.esc));
                }
                MotorInput {
                    armed: true,
                    command,
                }
            }
            _ => MotorInput::STOPPED,
        };
        let dt = self.schedule.step_period_ns() as f64 * 1e-9;
        self.plant.step(&self.applied, dt);
    }
}

/// The receiver's lag in whole physics steps (`dt` [s] each).
fn gps_lag_steps(sensors: &SensorParams, dt: f64) -> u64 {
    if dt > 0.0 {
        (sensors.gps_lag / dt).round().max(0.0) as u64
    } else {
        0
    }
}

/// Whether a receiver with `sensors`' lag can hold every fix it has measured and not yet
/// published at the schedule's GPS rate (the lag spans fewer than
/// [`GPS_LAG_QUEUE`](crate::model::GPS_LAG_QUEUE) fix periods).
pub fn gps_lag_fits(sensors: &SensorParams, schedule: &Schedule) -> bool {
    let gps_hz = f64::from(schedule.rates().gps_hz.max(1));
    sensors.gps_lag * gps_hz < (crate::model::GPS_LAG_QUEUE - 1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::Rates;

    #[test]
    fn the_plant_publishes_each_fix_one_configured_lag_after_it_measured_it() {
        let schedule = Schedule::new(Rates::default()).unwrap();
        let mut sensors = crate::model::sensors::tests::params().noiseless();
        sensors.gps_lag = 0.11;
        let mut plant = PlantStage::new(
            schedule,
            PlantStageParams {
                vehicle: VehicleModel::x500(),
                sensors,
                seed: 1,
                initial_yaw: 0.0,
                esc: OutputMappingParams::default(),
                esc_timeout: EscTimeout::default(),
                faults: FaultPlan::default(),
            },
        );
        let dt = schedule.step_period_ns() as f64 * 1e-9;
        let lag_steps = (0.11 / dt).round() as u64;
        let mut published = 0;
        for step in 0..2000u64 {
            let fix = plant.sample(step).sensors.gps;
            // Every publish instant carries a sample (lockstep waits for it); the first ones,
            // with nothing measured one lag before them, carry no fix.
            assert_eq!(
                fix.is_some(),
                schedule.publishes(Topic::Gps, step),
                "step {step}"
            );
            let has_fix = fix.is_some_and(|f| f.fix_3d);
            assert_eq!(has_fix, fix.is_some() && step >= lag_steps, "step {step}");
            published += u32::from(has_fix);
            plant.advance(None, 0);
        }
        assert_eq!(published, 23);
    }

    #[test]
    fn a_lag_longer_than_the_receiver_holds_is_refused() {
        let schedule = Schedule::new(Rates::default()).unwrap();
        let mut sensors = crate::model::sensors::tests::params();
        sensors.gps_lag = 1.0;
        assert!(gps_lag_fits(&sensors, &schedule), "10 fixes at 10 Hz");
        sensors.gps_lag = 1.6;
        assert!(!gps_lag_fits(&sensors, &schedule));
    }
}
