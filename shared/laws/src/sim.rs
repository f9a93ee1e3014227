//! The in-process reference simulation: plant → estimator → commander → position → attitude →
//! mixer → actuator → plant, every stage called in one process in the order and at the rates
//! of [`crate::schedule`], each consuming exactly the sample the schedule assigns it. This loop
//! is the executable specification a lockstep run of the multi-process stack must reproduce
//! bit for bit.

use crate::control::allocation::{AllocatorParams, AllocatorStatus, Geometry, GeometryError};
use crate::control::control_math::AttitudeSetpoint;
use crate::estimation::{AngularVelocity, AttitudeEstimate, GlobalPosition, LocalPosition};
use crate::geo::MapProjection;
use crate::math::Vec3d;
use crate::mission::{Horizontal, ItemKind, Mission, OffboardSetpoint, PositionSetpointTriplet};
use crate::model::{BaroSample, GpsSample, ImuSet, MagSample};
use crate::schedule::{Role, Schedule};
use crate::stages::Stage;
use crate::stages::actuator::{ActuatorInputs, ActuatorStage, ActuatorStageParams};
use crate::stages::attitude::{AttitudeInputs, AttitudeStage, AttitudeStageParams};
use crate::stages::commander::{CommanderInputs, CommanderParams, CommanderStage};
use crate::stages::estimator::{EstimatorInputs, EstimatorStage, EstimatorStageParams};
use crate::stages::mixer::{MixerInputs, MixerStage};
use crate::stages::plant::{PlantStage, PlantStageParams};
use crate::stages::position::{PositionInputs, PositionStage, PositionStageParams};
use crate::stages::types::{
    ActuatorOutputs, ArmingCheck, GroundTruth, MotorCommands, OperatorCommand, Sample,
    TorqueThrustSetpoint, VehicleStatus,
};
use serde::{Deserialize, Serialize};

/// Everything the whole stack is configured with.
#[derive(Debug, Clone)]
pub struct StackParams {
    /// Loop rates.
    pub schedule: Schedule,
    /// Simulator.
    pub plant: PlantStageParams,
    /// Estimator.
    pub estimator: EstimatorStageParams,
    /// Commander.
    pub commander: CommanderParams,
    /// The mission to fly.
    pub mission: Mission,
    /// The geofence.
    pub fence: crate::mission::geofence::Geofence,
    /// The rally points Return may go to.
    pub rally: crate::mission::geofence::RallyPoints,
    /// Position loop.
    pub position: PositionStageParams,
    /// Attitude and rate loops.
    pub attitude: AttitudeStageParams,
    /// Allocation geometry.
    pub geometry: Geometry,
    /// Allocation options.
    pub allocator: AllocatorParams,
    /// Output stage.
    pub actuator: ActuatorStageParams,
}

/// The command the launcher sends before the first step: arm and start the mission.
pub const ARM_AND_START: OperatorCommand = OperatorCommand {
    sequence: 1,
    arm: true,
    start_mission: true,
    ..OperatorCommand::NONE
};

/// The latest sample of every topic (what each subscriber would hold).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TopicStore {
    /// IMU.
    pub imu: Option<Sample<ImuSet>>,
    /// Barometer.
    pub baro: Option<Sample<BaroSample>>,
    /// Magnetometer.
    pub mag: Option<Sample<MagSample>>,
    /// GPS.
    pub gps: Option<Sample<GpsSample>>,
    /// Ground truth.
    pub truth: Option<Sample<GroundTruth>>,
    /// Angular velocity.
    pub angular_velocity: Option<Sample<AngularVelocity>>,
    /// Attitude estimate.
    pub attitude: Option<Sample<AttitudeEstimate>>,
    /// Local position.
    pub local_position: Option<Sample<LocalPosition>>,
    /// Global position.
    pub global_position: Option<Sample<GlobalPosition>>,
    /// Vehicle status.
    pub status: Option<Sample<VehicleStatus>>,
    /// Setpoint triplet.
    pub setpoint: Option<Sample<PositionSetpointTriplet>>,
    /// Attitude setpoint.
    pub attitude_setpoint: Option<Sample<AttitudeSetpoint>>,
    /// The position loop's executed setpoint (p, v, a, thrust, yaw), for logs.
    pub local_setpoint: Option<Sample<crate::control::position_control::LocalPositionSetpoint>>,
    /// Torque and thrust setpoint.
    pub torque_thrust: Option<Sample<TorqueThrustSetpoint>>,
    /// Allocator status.
    pub allocator_status: Option<Sample<AllocatorStatus>>,
    /// Motor commands.
    pub motors: Option<Sample<MotorCommands>>,
    /// Actuator outputs.
    pub outputs: Option<Sample<ActuatorOutputs>>,
    /// Operator command.
    pub command: Option<OperatorCommand>,
    /// A companion program's offboard setpoint.
    pub offboard: Option<Sample<OffboardSetpoint>>,
    /// The estimator's report of itself, for logs.
    pub estimator_status: Option<Sample<crate::estimation::status::EstimatorStatus>>,
}

/// Every stage of a [`ReferenceSim`], mutably: to checkpoint one stage, or to restore one
/// from a checkpoint and continue the reference from there.
#[derive(Debug)]
pub struct ReferenceStages<'a> {
    /// Simulator.
    pub plant: &'a mut PlantStage,
    /// Estimator.
    pub estimator: &'a mut EstimatorStage,
    /// Commander.
    pub commander: &'a mut CommanderStage,
    /// Position loop.
    pub position: &'a mut PositionStage,
    /// Attitude and rate loops.
    pub attitude: &'a mut AttitudeStage,
    /// Allocator.
    pub mixer: &'a mut MixerStage,
    /// Output stage.
    pub actuator: &'a mut ActuatorStage,
}

/// The in-process stack. It serialises (serde) to its complete state: stages, latest samples
/// and step, so a deserialised copy continues bit for bit like the original.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReferenceSim {
    schedule: Schedule,
    plant: PlantStage,
    estimator: EstimatorStage,
    commander: CommanderStage,
    position: PositionStage,
    attitude: AttitudeStage,
    mixer: MixerStage,
    actuator: ActuatorStage,
    store: TopicStore,
    step: u64,
    uses_ground_truth: bool,
}

impl ReferenceSim {
    /// Builds every stage; fails for a geometry the allocator cannot use.
    pub fn new(params: &StackParams) -> Result<Self, GeometryError> {
        let schedule = params.schedule;
        let mixer = MixerStage::new(&params.geometry, &params.allocator)?;
        let channels = mixer.motor_count();
        let store = TopicStore {
            command: Some(ARM_AND_START),
            ..TopicStore::default()
        };
        Ok(Self {
            schedule,
            plant: PlantStage::new(schedule, params.plant),
            estimator: EstimatorStage::new(schedule, params.estimator),
            commander: {
                let mut commander = CommanderStage::new(params.commander, params.mission);
                commander.load_fence(params.fence, params.rally, 0);
                commander
            },
            position: PositionStage::new(params.position),
            attitude: AttitudeStage::new(params.attitude),
            mixer,
            actuator: ActuatorStage::new(params.actuator, channels),
            store,
            step: 0,
            uses_ground_truth: !matches!(
                params.estimator.source,
                crate::stages::estimator::EstimateSource::Sensors
            ),
        })
    }

    /// The next step to run.
    pub fn next_step(&self) -> u64 {
        self.step
    }

    /// An operator command for the next steps (what the launcher or a ground station
    /// publishes).
    pub fn command(&mut self, command: OperatorCommand) {
        self.store.command = Some(command);
    }

    /// A companion program's offboard setpoint for the next steps (what the ground-station
    /// endpoint publishes).
    pub fn offboard(&mut self, setpoint: OffboardSetpoint) {
        let t = self.schedule.time_ns(self.step);
        self.store.offboard = Some(Sample::new(self.step, t, setpoint));
    }

    /// Latest samples.
    pub fn store(&self) -> &TopicStore {
        &self.store
    }

    /// Every stage, mutably (checkpoints: [`ReferenceStages`]).
    pub fn stages_mut(&mut self) -> ReferenceStages<'_> {
        ReferenceStages {
            plant: &mut self.plant,
            estimator: &mut self.estimator,
            commander: &mut self.commander,
            position: &mut self.position,
            attitude: &mut self.attitude,
            mixer: &mut self.mixer,
            actuator: &mut self.actuator,
        }
    }

    /// Runs one physics step; returns the ground truth sampled at its start.
    pub fn step(&mut self) -> GroundTruth {
        let k = self.step;
        let s = self.schedule;
        let t = s.time_ns(k);
        let st = &mut self.store;

        // Plant: sensors and truth of step k.
        let plant = self.plant.sample(k);
        st.imu = Some(Sample::new(k, t, plant.sensors.imu));
        if let Some(b) = plant.sensors.baro {
            st.baro = Some(Sample::new(k, t, b));
        }
        if let Some(m) = plant.sensors.mag {
            st.mag = Some(Sample::new(k, t, m));
        }
        if let Some(g) = plant.sensors.gps {
            st.gps = Some(Sample::new(k, t, g));
        }
        st.truth = Some(Sample::new(k, t, plant.truth));

        // Estimator (every IMU sample).
        if let Some(imu) = st.imu {
            let out = self.estimator.step(&EstimatorInputs {
                step: k,
                imu,
                baro: st.baro,
                mag: st.mag,
                gps: st.gps,
                truth: if self.uses_ground_truth {
                    st.truth
                } else {
                    None
                },
            });
            st.angular_velocity = Some(Sample::new(k, t, out.angular_velocity));
            if let Some(a) = out.attitude {
                st.attitude = Some(Sample::new(k, t, a));
            }
            if let Some(l) = out.local_position {
                st.local_position = Some(Sample::new(k, t, l));
            }
            if let Some(g) = out.global_position {
                st.global_position = Some(Sample::new(k, t, g));
            }
            if let Some(e) = out.status {
                st.estimator_status = Some(Sample::new(k, t, e));
            }
        }

        if s.runs(Role::Commander, k)
            && let Some(local_position) = st.local_position
        {
            let out = self.commander.step(&CommanderInputs {
                offboard: st.offboard,
                local_position,
                global_position: st.global_position,
                attitude_setpoint: st.attitude_setpoint,
                command: st.command,
                supervision_lost: false,
                // The in-process reference has no output board and no real sensors.
                arming_check: ArmingCheck::Pass,
            });
            st.status = Some(Sample::new(k, local_position.timestamp_ns, out.status));
            st.setpoint = Some(Sample::new(k, local_position.timestamp_ns, out.setpoint));
        }

        if s.runs(Role::Position, k)
            && let Some(local_position) = st.local_position
        {
            let out = self.position.step(&PositionInputs {
                local_position,
                setpoint: st.setpoint,
                status: st.status,
                offboard: st.offboard,
            });
            st.attitude_setpoint = Some(Sample::new(
                k,
                local_position.timestamp_ns,
                out.attitude_setpoint,
            ));
            st.local_setpoint = Some(Sample::new(
                k,
                local_position.timestamp_ns,
                out.local_setpoint,
            ));
        }

        if s.runs(Role::Attitude, k)
            && let Some(angular_velocity) = st.angular_velocity
        {
            let out = self.attitude.step(&AttitudeInputs {
                angular_velocity,
                attitude: st.attitude,
                attitude_setpoint: st.attitude_setpoint,
                status: st.status,
                allocator_status: st.allocator_status,
                offboard: st.offboard,
            });
            st.torque_thrust = Some(Sample::new(k, angular_velocity.timestamp_ns, out));
        }

        if s.runs(Role::Mixer, k)
            && let Some(sp) = st.torque_thrust
        {
            let out = self.mixer.step(&MixerInputs { setpoint: sp.value });
            st.motors = Some(Sample::new(k, sp.timestamp_ns, out.motors));
            st.allocator_status = Some(Sample::new(k, sp.timestamp_ns, out.status));
        }

        if s.runs(Role::Actuator, k) {
            let out = self.actuator.step(&ActuatorInputs {
                now_ns: t,
                motors: st.motors,
                status: st.status,
            });
            let origin = st.motors.map_or(t, |m| m.timestamp_ns);
            st.outputs = Some(Sample::new(k, origin, out));
        }

        self.plant.advance(
            st.outputs.as_ref().map(|o| &o.value),
            st.outputs.map_or(0, |o| k.saturating_sub(o.step)),
        );
        self.step += 1;
        plant.truth
    }

    /// Latest vehicle status.
    pub fn status(&self) -> Option<VehicleStatus> {
        self.store.status.map(|s| s.value)
    }
}

/// Where the mission ends, in home-relative NED [m]: the last item's target (a landing ends
/// on the ground below the last position, a return to launch at home).
pub fn mission_final_target(mission: &Mission, home_lat: f64, home_lon: f64) -> Vec3d {
    if mission
        .items()
        .last()
        .is_some_and(|i| i.kind == ItemKind::ReturnToLaunch)
    {
        return Vec3d::zeros();
    }
    let projection = MapProjection::new(home_lat, home_lon);
    let items = mission.items();
    let mut north_east = (0.0, 0.0);
    let mut altitude = 0.0f64;
    for item in items {
        match item.horizontal {
            Horizontal::Global { lat, lon } => north_east = projection.project(lat, lon),
            Horizontal::Local { north, east } => north_east = (f64::from(north), f64::from(east)),
            Horizontal::Here => {}
        }
        if item.altitude.is_finite() {
            altitude = f64::from(item.altitude);
        }
    }
    let down = match items.last() {
        Some(i) if i.kind == ItemKind::Land => 0.0,
        _ => -altitude,
    };
    Vec3d::new(north_east.0, north_east.1, down)
}

#[cfg(test)]
mod tests;

#[cfg(test)]
#[path = "sim/offboard_tests.rs"]
mod offboard_tests;

/// Flight statistics gathered from the ground truth of every step (what `rtflight sim` and
/// `rtflight fly` both report).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightRecorder {
    /// Largest tilt of the body z axis from the vertical seen [rad].
    pub max_tilt: f64,
    /// Highest altitude above home [m].
    pub max_altitude: f64,
    /// The last ground truth observed.
    pub last: Option<GroundTruth>,
    /// Steps observed.
    pub steps: u64,
}

impl Default for FlightRecorder {
    fn default() -> Self {
        Self {
            max_tilt: 0.0,
            max_altitude: 0.0,
            last: None,
            steps: 0,
        }
    }
}

impl FlightRecorder {
    /// Takes one step's truth into account.
    pub fn observe(&mut self, truth: &GroundTruth) {
        let q = truth.attitude;
        // cos(tilt) = R22 = w² − x² − y² + z².
        let r22 = q.w * q.w - q.i * q.i - q.j * q.j + q.k * q.k;
        self.max_tilt = self.max_tilt.max(r22.clamp(-1.0, 1.0).acos());
        self.max_altitude = self.max_altitude.max(-truth.position.z);
        self.last = Some(*truth);
        self.steps += 1;
    }

    /// Distance from the last position to `target` (home-relative NED) [m].
    pub fn final_error(&self, target: &Vec3d) -> f64 {
        self.last.map_or(f64::NAN, |t| (t.position - target).norm())
    }
}
