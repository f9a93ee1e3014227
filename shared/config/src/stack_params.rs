//! The one place where parameters become law parameters (PX4's `parameters_update()`):
//! degrees → radians, milliseconds → steps, PX4 names → the laws' fields, one builder per
//! stage.

use crate::MissionFile;
use crate::options::EscOnTimeout;
use crate::{Config, ConfigError};
use rtflight_laws::control::allocation::AllocatorParams;
use rtflight_laws::control::attitude_control::AttitudeControlParams;
use rtflight_laws::control::hover_thrust_estimator::HoverThrustEstimatorParams;
use rtflight_laws::control::output_mapping::OutputMappingParams;
use rtflight_laws::control::position_control::PositionControlParams;
use rtflight_laws::control::rate_control::RateControlParams;
use rtflight_laws::control::takeoff::TakeoffParams;
use rtflight_laws::estimation::ekf::EkfParams;
use rtflight_laws::estimation::sensor_health::SensorRates;
use rtflight_laws::estimation::{AttitudeEstimatorParams, EstimatorParams, PositionFilterParams};
use rtflight_laws::math::{Vec3, Vec3d};
use rtflight_laws::mission::geofence::{BrakingParams, GeofenceParams};
use rtflight_laws::mission::{
    LandDetectorParams, NavigatorParams, OffboardLimits, OffboardParams, ReturnParams,
};
use rtflight_laws::model::sensor_faults::{
    FaultPlan, FaultySensor, MAX_PLANNED_FAULTS, PlannedFault,
};
use rtflight_laws::model::{MAX_IMUS, SensorParams};
use rtflight_laws::schedule::Schedule;
use rtflight_laws::sim::StackParams;
use rtflight_laws::stages::actuator::ActuatorStageParams;
use rtflight_laws::stages::attitude::AttitudeStageParams;
use rtflight_laws::stages::commander::CommanderParams;
use rtflight_laws::stages::estimator::{EstimateSource, EstimatorStageParams};
use rtflight_laws::stages::plant::{EscTimeout, PlantStageParams, gps_lag_fits};
use rtflight_laws::stages::position::PositionStageParams;
use rtflight_laws::trajectory::mission_task::MissionTaskParams;

impl Config {
    /// Law and stage parameters for the whole stack, flying `mission` (with its geofence and
    /// rally points).
    pub fn stack_params(&self, mission: &MissionFile) -> Result<StackParams, ConfigError> {
        let schedule = self.schedule()?;
        Ok(StackParams {
            schedule,
            plant: self.plant_params(&schedule)?,
            estimator: self.estimator_params(&schedule),
            commander: self.commander_params(),
            mission: mission.mission,
            fence: mission.fence,
            rally: mission.rally,
            position: self.position_params(),
            attitude: self.attitude_params(),
            geometry: self.geometry()?,
            allocator: AllocatorParams {
                airmode: self.mixer.airmode,
                normalize_rpy: true,
            },
            actuator: self.actuator_params(),
        })
    }

    /// The simulator: airframe, sensors, ESCs.
    fn plant_params(&self, schedule: &Schedule) -> Result<PlantStageParams, ConfigError> {
        let pl = &self.plant;
        let sensors = SensorParams {
            imu_count: pl.SIM_IMU_COUNT.min(MAX_IMUS as u32) as u8,
            gyro_noise: pl.gyro_noise,
            gyro_bias_random_walk: pl.gyro_bias_random_walk,
            accel_noise: pl.accel_noise,
            accel_bias_random_walk: pl.accel_bias_random_walk,
            baro_noise: pl.baro_noise,
            baro_drift_random_walk: pl.baro_drift_random_walk,
            mag_noise: pl.mag_noise,
            gps_horizontal_noise: pl.gps_horizontal_noise,
            gps_vertical_noise: pl.gps_vertical_noise,
            gps_velocity_noise: pl.gps_velocity_noise,
            gyro_bias: Vec3d::new(pl.SIM_GYR1_BIAS_X, pl.SIM_GYR1_BIAS_Y, pl.SIM_GYR1_BIAS_Z),
            accel_bias: Vec3d::new(pl.SIM_ACC1_BIAS_X, pl.SIM_ACC1_BIAS_Y, pl.SIM_ACC1_BIAS_Z),
            gyro_scale_error: Vec3d::new(
                pl.SIM_GYR1_SCALE_X,
                pl.SIM_GYR1_SCALE_Y,
                pl.SIM_GYR1_SCALE_Z,
            ),
            accel_scale_error: Vec3d::new(
                pl.SIM_ACC1_SCAL_X,
                pl.SIM_ACC1_SCAL_Y,
                pl.SIM_ACC1_SCAL_Z,
            ),
            mag_offset: Vec3d::new(pl.SIM_MAG1_OFS_X, pl.SIM_MAG1_OFS_Y, pl.SIM_MAG1_OFS_Z) * 1e-3,
            gps_lag: pl.SIM_GPS1_LAG_MS * 1e-3,
            gps_wander_horizontal: pl.gps_wander_horizontal,
            gps_wander_vertical: pl.gps_wander_vertical,
            gps_wander_tau: pl.gps_wander_tau_s,
            mag_field_ned: SensorParams::field_from(
                pl.mag_declination_deg.to_radians(),
                pl.mag_inclination_deg.to_radians(),
                pl.mag_strength,
            ),
            home_lat: pl.home_lat,
            home_lon: pl.home_lon,
            home_alt: pl.home_alt,
        };
        if !gps_lag_fits(&sensors, schedule) {
            return Err(self.err(
                "[plant] SIM_GPS1_LAG_MS",
                format!(
                    "{} ms at gps_hz {} spans {} or more fixes, more than a receiver holds",
                    pl.SIM_GPS1_LAG_MS,
                    schedule.rates().gps_hz,
                    rtflight_laws::model::GPS_LAG_QUEUE - 1
                ),
            ));
        }
        Ok(PlantStageParams {
            vehicle: self.vehicle_model()?,
            sensors: if pl.noise {
                sensors
            } else {
                sensors.noiseless()
            },
            seed: pl.seed,
            initial_yaw: pl.initial_yaw_deg.to_radians(),
            esc: OutputMappingParams {
                thr_mdl_fac: 0.0,
                pwm_min: pl.esc_pwm_min as u16,
                pwm_max: pl.esc_pwm_max as u16,
                pwm_disarmed: pl.esc_pwm_min as u16,
            },
            esc_timeout: EscTimeout {
                steps: (u64::from(pl.esc_timeout_ms) * u64::from(schedule.rates().physics_hz))
                    .div_ceil(1000),
                hold: pl.esc_on_timeout == EscOnTimeout::Hold,
            },
            faults: self.fault_plan(schedule)?,
        })
    }

    /// `[[faults.sensor]]` in physics steps.
    fn fault_plan(&self, schedule: &Schedule) -> Result<FaultPlan, ConfigError> {
        let hz = f64::from(schedule.rates().physics_hz);
        let imus = self.plant.SIM_IMU_COUNT;
        if let Some((n, f)) = self.sensor_faults.iter().enumerate().find(|(_, f)| {
            matches!(f.sensor, FaultySensor::Gyro | FaultySensor::Accel)
                && u32::from(f.instance) > imus
        }) {
            return Err(self.err(
                &format!("[[faults.sensor]] {} instance", n + 1),
                format!(
                    "= {}: the vehicle has {imus} IMU(s) ([plant] SIM_IMU_COUNT)",
                    f.instance
                ),
            ));
        }
        let planned: Vec<PlannedFault> = self
            .sensor_faults
            .iter()
            .map(|f| PlannedFault {
                sensor: f.sensor,
                instance: f.instance,
                failure: f.failure,
                start_step: (f.start_s * hz).round() as u64,
                duration_steps: (f.duration_s * hz).round() as u64,
            })
            .collect();
        FaultPlan::new(&planned).map_err(|_| {
            self.err(
                "[[faults.sensor]]",
                format!(
                    "holds {} faults, more than the {MAX_PLANNED_FAULTS} a flight plans",
                    planned.len()
                ),
            )
        })
    }

    /// attitude_estimator_q and the position filter (PX4's ATT_* and EKF2_* parameters).
    fn estimator_params(&self, schedule: &Schedule) -> EstimatorStageParams {
        let e = &self.estimator;
        let pl = &self.plant;
        EstimatorStageParams {
            estimator: EstimatorParams {
                filter: e.filter,
                ekf: self.ekf_params(),
                imu_rate_hz: schedule.rates().physics_hz as f32,
                gyro_cutoff_hz: e.IMU_GYRO_CUTOFF,
                dgyro_cutoff_hz: e.IMU_DGYRO_CUTOFF,
                attitude: AttitudeEstimatorParams {
                    w_accel: e.ATT_W_ACC,
                    w_mag: e.ATT_W_MAG,
                    w_gyro_bias: e.ATT_W_GYRO_BIAS,
                    bias_max: e.ATT_BIAS_MAX,
                    mag_declination: e.ATT_MAG_DECL.to_radians(),
                },
                position: PositionFilterParams {
                    accel_noise: e.EKF2_ACC_NOISE,
                    accel_bias_noise: e.EKF2_ACC_B_NOISE,
                    gps_pos_noise: e.EKF2_GPS_P_NOISE,
                    gps_vel_noise: e.EKF2_GPS_V_NOISE,
                    baro_noise: e.EKF2_BARO_NOISE,
                    gps_pos_gate: e.EKF2_GPS_P_GATE,
                    gps_vel_gate: e.EKF2_GPS_V_GATE,
                    baro_gate: e.EKF2_BARO_GATE,
                },
                sensor_rates: SensorRates {
                    imu_hz: schedule.rates().physics_hz as f32,
                    mag_hz: schedule.rates().mag_hz as f32,
                    baro_hz: schedule.rates().baro_hz as f32,
                    gps_hz: schedule.rates().gps_hz as f32,
                },
                // The built-in plant's noisy sensors never repeat a value to the bit, so one
                // that does is stuck. Ideal sensors do repeat, and so may other sources: a
                // receiver's static hold, a barometer's resolution, a board stand-in, a
                // bridge that holds a sample between arrivals.
                stale_check: pl.noise
                    && matches!(
                        self.sensor_source(),
                        Ok(crate::options::SensorSource::Plant)
                    ),
            },
            source: if e.debug_ground_truth {
                EstimateSource::DebugGroundTruth {
                    home_lat: pl.home_lat,
                    home_lon: pl.home_lon,
                    home_alt: pl.home_alt as f32,
                }
            } else {
                EstimateSource::Sensors
            },
        }
    }

    /// The EKF's tuning (EKF2_*; the noise and gate parameters it shares with the
    /// complementary pair's position filter, the prediction period with `[schedule]` and the
    /// GPS requirements with `[sensors]`' arming checks are the same entries).
    fn ekf_params(&self) -> EkfParams {
        let e = &self.estimator;
        let gps = &self.sensors;
        let ms = |x: f32| x * 1e-3;
        EkfParams {
            predict_period: self.schedule.EKF2_PREDICT_US as f32 * 1e-6,
            delay_max: ms(e.EKF2_DELAY_MAX),
            gps_delay: ms(e.EKF2_GPS_DELAY),
            baro_delay: ms(e.EKF2_BARO_DELAY),
            mag_delay: ms(e.EKF2_MAG_DELAY),
            tau_vel: e.EKF2_TAU_VEL,
            tau_pos: e.EKF2_TAU_POS,
            gyro_noise: e.EKF2_GYR_NOISE,
            accel_noise: e.EKF2_ACC_NOISE,
            gyro_bias_noise: e.EKF2_GYR_B_NOISE,
            accel_bias_noise: e.EKF2_ACC_B_NOISE,
            mag_earth_noise: e.EKF2_MAG_E_NOISE,
            mag_body_noise: e.EKF2_MAG_B_NOISE,
            gps_pos_noise: e.EKF2_GPS_P_NOISE,
            gps_vel_noise: e.EKF2_GPS_V_NOISE,
            baro_noise: e.EKF2_BARO_NOISE,
            baro_bias_noise: e.baro_bias_nsd,
            mag_noise: e.EKF2_MAG_NOISE,
            noaid_noise: e.EKF2_NOAID_NOISE,
            gps_correlated_error: [
                e.gps_correlated_error_horizontal,
                e.gps_correlated_error_vertical,
            ],
            gps_correlated_error_tau: e.gps_correlated_error_tau,
            gps_pos_gate: e.EKF2_GPS_P_GATE,
            gps_vel_gate: e.EKF2_GPS_V_GATE,
            baro_gate: e.EKF2_BARO_GATE,
            mag_gate: e.EKF2_MAG_GATE,
            mag_fusion: e.EKF2_MAG_TYPE,
            heading_noise: e.EKF2_HEAD_NOISE,
            heading_gate: e.EKF2_HDG_GATE,
            req_eph: gps.EKF2_REQ_EPH,
            req_epv: gps.EKF2_REQ_EPV,
            req_sacc: gps.EKF2_REQ_SACC,
            req_gps_time: e.EKF2_REQ_GPS_H,
            noaid_timeout: e.EKF2_NOAID_TOUT as f32 * 1e-6,
            mag_declination: e.EKF2_MAG_DECL.to_radians(),
            gyro_bias_init: e.EKF2_GBIAS_INIT,
            accel_bias_init: e.EKF2_ABIAS_INIT,
            accel_bias_limit: e.EKF2_ABL_LIM,
        }
    }

    /// Navigator, land detector, return to launch and the arming timers.
    fn commander_params(&self) -> CommanderParams {
        let p = &self.position;
        let c = &self.commander;
        CommanderParams {
            navigator: NavigatorParams {
                acceptance_radius: c.NAV_ACC_RAD,
                altitude_acceptance_radius: c.NAV_MC_ALT_RAD,
                yaw_error: c.MIS_YAW_ERR.to_radians(),
            },
            land_detector: LandDetectorParams {
                max_vertical_speed: c.LNDMC_Z_VEL_MAX,
                max_horizontal_speed: c.LNDMC_XY_VEL_MAX,
                trigger_time: c.LNDMC_TRIG_TIME,
                thrust_min: p.MPC_THR_MIN,
                thrust_hover: p.MPC_THR_HOVER,
                low_thrust_threshold: c.LNDMC_LOW_T_THR,
            },
            rtl: ReturnParams {
                return_altitude: c.RTL_RETURN_ALT,
                descend_altitude: c.RTL_DESCEND_ALT,
                acceptance_radius: c.NAV_ACC_RAD,
                altitude_acceptance_radius: c.NAV_MC_ALT_RAD,
            },
            disarm_land_delay: c.COM_DISARM_LAND,
            disarm_preflight_delay: c.COM_DISARM_PRFLT,
            preflight_settle_time: c.preflight_settle_time,
            position_loss_delay: c.COM_POS_FS_DELAY,
            takeoff_altitude: c.MIS_TAKEOFF_ALT,
            offboard: OffboardParams {
                loss_timeout: c.COM_OF_LOSS_T,
                loss_action: c.COM_OBL_RC_ACT,
                action_delay: c.COM_FAIL_ACT_T,
            },
            geofence: self.geofence_params(),
            braking: BrakingParams {
                acc_hor: p.MPC_ACC_HOR,
                jerk: p.MPC_JERK_AUTO,
                acc_up: p.MPC_ACC_UP_MAX,
                acc_down: p.MPC_ACC_DOWN_MAX,
            },
            return_type: c.RTL_TYPE,
        }
    }

    /// The geofence's bounds and breach action (GF_*).
    pub fn geofence_params(&self) -> GeofenceParams {
        let c = &self.commander;
        GeofenceParams {
            action: c.GF_ACTION,
            max_horizontal_distance: c.GF_MAX_HOR_DIST,
            max_vertical_distance: c.GF_MAX_VER_DIST,
            predict: c.GF_PREDICT,
        }
    }

    /// What an offboard setpoint may ask: the position loop's speed limits, the
    /// acceleration its tilt limit allows, the attitude loop's rate limits, and 10 km from
    /// the local origin.
    pub fn offboard_limits(&self) -> OffboardLimits {
        let p = &self.position;
        let a = &self.attitude;
        OffboardLimits {
            max_distance: 10_000.0,
            vel_xy_max: p.MPC_XY_VEL_MAX,
            vel_up_max: p.MPC_Z_VEL_MAX_UP,
            vel_down_max: p.MPC_Z_VEL_MAX_DN,
            acc_max: rtflight_laws::math::ONE_G * p.MPC_TILTMAX_AIR.min(89.0).to_radians().tan(),
            rate_max: Vec3::new(a.MC_ROLLRATE_MAX, a.MC_PITCHRATE_MAX, a.MC_YAWRATE_MAX)
                .map(f32::to_radians),
        }
    }

    /// mc_pos_control with the takeoff ramp, the hover thrust estimator, and the mission
    /// flight task with its three setpoint generations.
    fn position_params(&self) -> PositionStageParams {
        let p = &self.position;
        let c = &self.commander;
        PositionStageParams {
            control: PositionControlParams {
                gain_pos_p: Vec3::new(p.MPC_XY_P, p.MPC_XY_P, p.MPC_Z_P),
                gain_vel_p: Vec3::new(p.MPC_XY_VEL_P_ACC, p.MPC_XY_VEL_P_ACC, p.MPC_Z_VEL_P_ACC),
                gain_vel_i: Vec3::new(p.MPC_XY_VEL_I_ACC, p.MPC_XY_VEL_I_ACC, p.MPC_Z_VEL_I_ACC),
                gain_vel_d: Vec3::new(p.MPC_XY_VEL_D_ACC, p.MPC_XY_VEL_D_ACC, p.MPC_Z_VEL_D_ACC),
                lim_thr_xy_margin: p.MPC_THR_XY_MARG,
                decouple_horizontal_and_vertical_acceleration: p.MPC_ACC_DECOUPLE,
                hover_thrust: p.MPC_THR_HOVER,
                attitude_setpoint_conversion: p.attitude_setpoint,
            },
            takeoff: TakeoffParams {
                spoolup_time: p.COM_SPOOLUP_TIME,
                ramp_time: p.MPC_TKO_RAMP_T,
                z_vel_p_acc: p.MPC_Z_VEL_P_ACC,
            },
            hover_thrust_estimator: p.MPC_USE_HTE.then_some(HoverThrustEstimatorParams {
                hover_thrust_noise: p.HTE_HT_NOISE,
                accel_gate: p.HTE_ACC_GATE,
                initial_error: p.HTE_HT_ERR_INIT,
                max_vertical_speed: p.HTE_VZ_THR,
                max_horizontal_speed: p.HTE_VXY_THR,
                ..HoverThrustEstimatorParams::default()
            }),
            tilt_max_land: p.MPC_TILTMAX_LND.to_radians(),
            vel_deriv_cutoff_hz: p.MPC_VELD_LP,
            mission: MissionTaskParams {
                tilt_max_air: p.MPC_TILTMAX_AIR.min(89.0).to_radians(),
                thr_min: p.MPC_THR_MIN,
                thr_max: p.MPC_THR_MAX,
                vel_xy_max: p.MPC_XY_VEL_MAX,
                vel_up_max: p.MPC_Z_VEL_MAX_UP,
                vel_down_max: p.MPC_Z_VEL_MAX_DN,
                cruise_speed: p.MPC_XY_CRUISE.min(p.MPC_XY_VEL_MAX),
                auto_up_speed: p.MPC_Z_V_AUTO_UP,
                auto_down_speed: p.MPC_Z_V_AUTO_DN,
                takeoff_speed: p.MPC_TKO_SPEED,
                land_speed: p.MPC_LAND_SPEED,
                land_alt1: p.MPC_LAND_ALT1,
                land_alt2: p.MPC_LAND_ALT2,
                target_threshold: p.MPC_TARGET_THRE,
                yaw_rate_auto_max: p.MPC_YAWRAUTO_MAX.to_radians(),
                trajectory: p.trajectory,
                smoothing: rtflight_laws::trajectory::PositionSmoothingParams {
                    max_jerk: p.MPC_JERK_AUTO,
                    max_acceleration: Vec3::new(p.MPC_ACC_HOR, p.MPC_ACC_HOR, p.MPC_ACC_UP_MAX),
                    max_velocity: Vec3::new(p.MPC_XY_VEL_MAX, p.MPC_XY_VEL_MAX, p.MPC_Z_V_AUTO_UP),
                    max_allowed_horizontal_error: p.MPC_XY_ERR_MAX,
                    vertical_acceptance_radius: c.NAV_MC_ALT_RAD,
                    cruise_speed: p.MPC_XY_CRUISE.min(p.MPC_XY_VEL_MAX),
                    horizontal_trajectory_gain: p.MPC_XY_TRAJ_P,
                    target_acceptance_radius: c.NAV_ACC_RAD,
                },
                acc_up_max: p.MPC_ACC_UP_MAX,
                acc_down_max: p.MPC_ACC_DOWN_MAX,
                slew: rtflight_laws::trajectory::legacy::SlewLimits {
                    acc_hor_max: p.MPC_ACC_HOR_MAX,
                    dec_hor_max: p.MPC_DEC_HOR_MAX,
                    acc_up_max: p.MPC_ACC_UP_MAX,
                    acc_down_max: p.MPC_ACC_DOWN_MAX,
                },
                cruise_90: p.MPC_CRUISE_90,
                yaw_error_max: c.MIS_YAW_ERR.to_radians(),
                position_gain: Vec3::new(p.MPC_XY_P, p.MPC_XY_P, p.MPC_Z_P),
            },
        }
    }

    /// mc_att_control and mc_rate_control.
    fn attitude_params(&self) -> AttitudeStageParams {
        let a = &self.attitude;
        let r = &self.rate;
        AttitudeStageParams {
            attitude: AttitudeControlParams {
                proportional_gain: Vec3::new(a.MC_ROLL_P, a.MC_PITCH_P, a.MC_YAW_P),
                yaw_weight: a.MC_YAW_WEIGHT,
                rate_limit: Vec3::new(a.MC_ROLLRATE_MAX, a.MC_PITCHRATE_MAX, a.MC_YAWRATE_MAX)
                    .map(f32::to_radians),
            },
            rate: RateControlParams {
                gain_p: Vec3::new(r.MC_ROLLRATE_P, r.MC_PITCHRATE_P, r.MC_YAWRATE_P),
                gain_i: Vec3::new(r.MC_ROLLRATE_I, r.MC_PITCHRATE_I, r.MC_YAWRATE_I),
                gain_d: Vec3::new(r.MC_ROLLRATE_D, r.MC_PITCHRATE_D, r.MC_YAWRATE_D),
                gain_ff: Vec3::new(r.MC_ROLLRATE_FF, r.MC_PITCHRATE_FF, r.MC_YAWRATE_FF),
                gain_k: Vec3::new(r.MC_ROLLRATE_K, r.MC_PITCHRATE_K, r.MC_YAWRATE_K),
                integrator_limit: Vec3::new(r.MC_RR_INT_LIM, r.MC_PR_INT_LIM, r.MC_YR_INT_LIM),
            },
            yaw_torque_cutoff_hz: r.MC_YAW_TQ_CUTOFF,
            failsafe_thrust: 0.9 * self.position.MPC_THR_HOVER,
        }
    }

    /// Output mapping and the stale-command failsafe.
    fn actuator_params(&self) -> ActuatorStageParams {
        let act = &self.actuator;
        ActuatorStageParams {
            mapping: OutputMappingParams {
                thr_mdl_fac: act.THR_MDL_FAC,
                pwm_min: act.PWM_MAIN_MIN as u16,
                pwm_max: act.PWM_MAIN_MAX as u16,
                pwm_disarmed: act.PWM_MAIN_DIS as u16,
            },
            command_timeout_ns: u64::from(act.command_timeout_ms) * 1_000_000,
        }
    }
}
