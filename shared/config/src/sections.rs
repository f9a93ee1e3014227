//! Every configuration section, declared once with PX4's parameter names, defaults and
//! ranges (PX4 `*_params.c` / `module.yaml`, px4-reference.md §6), and the [`Config`] they
//! make, at the bottom: a new section is declared here and named once in its list. Settings
//! PX4 does not have use lower-case names.

use crate::options::{
    Airframe, BoardAutopilot, EscOnTimeout, GpsSource, LogProfile, OutputBackend,
    OutputProtocolKind, Profile, SensorSource,
};
use crate::params::NumberList;
use crate::runtime::RuntimeSection;
use crate::{Endpoint, param_section};
use rtflight_laws::control::control_math::AttitudeSetpointConversion;
use rtflight_laws::estimation::EstimatorFilter;
use rtflight_laws::estimation::ekf::MagFusion;
use rtflight_laws::mission::OffboardLossAction;
use rtflight_laws::mission::geofence::{GeofenceAction, ReturnType};
use rtflight_laws::stages::position::MissionTrajectory;

/// `127.0.0.1:port`.
fn localhost(port: u16) -> std::net::SocketAddr {
    std::net::SocketAddr::from(([127, 0, 0, 1], port))
}

param_section! {
    /// `[vehicle]`: identity.
    pub struct VehicleSection in "vehicle" {
        /// Vehicle name; namespaces the topics (`rtflight/<name>/...`), so two stacks with
        /// different names run side by side.
        name: String = "x500".to_owned(), [0, 0], "";
    }
}

param_section! {
    /// `[schedule]`: loop rates (px4-reference.md §7).
    pub struct ScheduleSection in "schedule" {
        /// Physics step and IMU sample rate.
        physics_hz: u32 = 800, [1, 10000], "Hz";
        /// Angular velocity, rate controller and allocator rate (PX4 IMU_GYRO_RATEMAX, 800 on MC).
        IMU_GYRO_RATEMAX: u32 = 800, [1, 10000], "Hz";
        /// Attitude estimate and attitude controller rate (PX4 IMU_INTEG_RATE).
        IMU_INTEG_RATE: u32 = 200, [1, 1000], "Hz";
        /// Estimator position update period; position control runs at its rate (PX4 EKF2_PREDICT_US).
        EKF2_PREDICT_US: u32 = 10000, [1000, 100000], "us";
        /// Commander / navigator rate.
        commander_hz: u32 = 20, [1, 1000], "Hz";
        /// Actuator output rate (PWM frame rate).
        actuator_hz: u32 = 400, [1, 10000], "Hz";
        /// Barometer sample rate.
        baro_hz: u32 = 50, [1, 1000], "Hz";
        /// Magnetometer sample rate.
        mag_hz: u32 = 100, [1, 1000], "Hz";
        /// GPS fix rate.
        gps_hz: u32 = 10, [1, 100], "Hz";
    }
}

param_section! {
    /// `[plant]`: the simulator.
    pub struct PlantSection in "plant" {
        /// Airframe preset: "x500" (gz), "iris" (Gazebo classic) or "sih_quadx" (PX4 SIH).
        model: Airframe = Airframe::X500, [0, 0], "";
        /// Use the [mixer] CA_ROTOR* geometry for the simulated rotors (with the preset's motors),
        /// e.g. to fly a hexacopter layout.
        rotors_from_mixer: bool = false, [0, 1], "";
        /// Seed of the simulator's one random generator.
        seed: u64 = 1, [0, 9.0e18], "";
        /// Initial heading.
        initial_yaw_deg: f64 = 0.0, [-360, 360], "deg";
        /// Home latitude (PX4 SITL default: Zurich).
        home_lat: f64 = 47.397742, [-90, 90], "deg";
        /// Home longitude.
        home_lon: f64 = 8.545594, [-180, 180], "deg";
        /// Home altitude above mean sea level.
        home_alt: f64 = 488.0, [-500, 9000], "m";
        /// Sensor noise and drift on (false = ideal sensors).
        noise: bool = true, [0, 1], "";
        /// Gyro white noise per sample (1σ).
        gyro_noise: f64 = 0.003, [0, 1], "rad/s";
        /// Gyro bias random walk.
        gyro_bias_random_walk: f64 = 0.0001, [0, 0.1], "rad/s/sqrt(s)";
        /// Accelerometer white noise per sample (1σ).
        accel_noise: f64 = 0.03, [0, 10], "m/s^2";
        /// Accelerometer bias random walk.
        accel_bias_random_walk: f64 = 0.001, [0, 1], "m/s^2/sqrt(s)";
        /// Barometer white noise (1σ).
        baro_noise: f64 = 0.1, [0, 10], "m";
        /// Barometer drift random walk.
        baro_drift_random_walk: f64 = 0.005, [0, 1], "m/sqrt(s)";
        /// Magnetometer white noise (1σ).
        mag_noise: f64 = 0.003, [0, 1], "gauss";
        /// GPS horizontal position noise (1σ).
        gps_horizontal_noise: f64 = 0.3, [0, 50], "m";
        /// GPS vertical position noise (1σ).
        gps_vertical_noise: f64 = 0.4, [0, 50], "m";
        /// GPS velocity noise (1σ).
        gps_velocity_noise: f64 = 0.05, [0, 5], "m/s";
        /// IMUs on the vehicle, voted on by the estimator (ArduPilot SITL's name; a Pixhawk 6X
        /// or a Cube carries three).
        SIM_IMU_COUNT: u32 = 3, [1, 3], "";
        /// Constant gyro bias, body x (ArduPilot SITL's name; the residual after calibration).
        SIM_GYR1_BIAS_X: f64 = 0.003, [-0.5, 0.5], "rad/s";
        /// Constant gyro bias, body y.
        SIM_GYR1_BIAS_Y: f64 = -0.002, [-0.5, 0.5], "rad/s";
        /// Constant gyro bias, body z.
        SIM_GYR1_BIAS_Z: f64 = 0.004, [-0.5, 0.5], "rad/s";
        /// Constant accelerometer bias, body x.
        SIM_ACC1_BIAS_X: f64 = 0.12, [-2, 2], "m/s^2";
        /// Constant accelerometer bias, body y.
        SIM_ACC1_BIAS_Y: f64 = -0.08, [-2, 2], "m/s^2";
        /// Constant accelerometer bias, body z.
        SIM_ACC1_BIAS_Z: f64 = 0.15, [-2, 2], "m/s^2";
        /// Gyro scale-factor error, x (0.01 reads 1 % high).
        SIM_GYR1_SCALE_X: f64 = 0.005, [-0.2, 0.2], "";
        /// Gyro scale-factor error, y.
        SIM_GYR1_SCALE_Y: f64 = -0.003, [-0.2, 0.2], "";
        /// Gyro scale-factor error, z.
        SIM_GYR1_SCALE_Z: f64 = 0.004, [-0.2, 0.2], "";
        /// Accelerometer scale-factor error, x.
        SIM_ACC1_SCAL_X: f64 = 0.004, [-0.2, 0.2], "";
        /// Accelerometer scale-factor error, y.
        SIM_ACC1_SCAL_Y: f64 = -0.005, [-0.2, 0.2], "";
        /// Accelerometer scale-factor error, z.
        SIM_ACC1_SCAL_Z: f64 = 0.003, [-0.2, 0.2], "";
        /// Magnetometer hard-iron offset left after calibration, body x (ArduPilot's unit).
        SIM_MAG1_OFS_X: f64 = 8.0, [-1000, 1000], "mGauss";
        /// Magnetometer hard-iron offset, body y.
        SIM_MAG1_OFS_Y: f64 = -5.0, [-1000, 1000], "mGauss";
        /// Magnetometer hard-iron offset, body z.
        SIM_MAG1_OFS_Z: f64 = 6.0, [-1000, 1000], "mGauss";
        /// GPS receiver lag: a fix is this old when published (PX4's EKF2_GPS_DELAY assumes 110).
        SIM_GPS1_LAG_MS: f64 = 110.0, [0, 1000], "ms";
        /// GPS error that wanders (Gauss–Markov), horizontal 1σ (no SITL name has it).
        gps_wander_horizontal: f64 = 0.4, [0, 50], "m";
        /// Its vertical 1σ.
        gps_wander_vertical: f64 = 0.6, [0, 50], "m";
        /// Its correlation time.
        gps_wander_tau_s: f64 = 30.0, [0.1, 3600], "s";
        /// Magnetic declination at home (positive east).
        mag_declination_deg: f64 = 3.0, [-180, 180], "deg";
        /// Magnetic inclination at home (positive down).
        mag_inclination_deg: f64 = 63.0, [-90, 90], "deg";
        /// Magnetic field strength at home.
        mag_strength: f64 = 0.48, [0.01, 1.0], "gauss";
        /// ESC calibration: pulse width read as zero command.
        esc_pwm_min: u32 = 1000, [500, 2500], "us";
        /// ESC calibration: pulse width read as full command.
        esc_pwm_max: u32 = 2000, [500, 2500], "us";
        /// ESC signal timeout: no new pulse for this long and the ESC reacts (0: never).
        esc_timeout_ms: u32 = 100, [0, 10000], "ms";
        /// What the ESCs do after the signal timeout: "stop" the motor (real ESCs) or
        /// "hold" the last pulse width.
        esc_on_timeout: EscOnTimeout = EscOnTimeout::Stop, [0, 0], "";
    }
}

param_section! {
    /// `[estimator]`: sensor fusion (PX4 sensors, attitude_estimator_q and EKF2 parameters).
    pub struct EstimatorSection in "estimator" {
        /// Gyro low-pass cutoff.
        IMU_GYRO_CUTOFF: f32 = 40.0, [0, 1000], "Hz";
        /// Angular acceleration (D-term) low-pass cutoff.
        IMU_DGYRO_CUTOFF: f32 = 20.0, [0, 1000], "Hz";
        /// Accelerometer correction weight.
        ATT_W_ACC: f32 = 0.2, [0, 1], "1/s";
        /// Magnetometer correction weight.
        ATT_W_MAG: f32 = 0.1, [0, 1], "1/s";
        /// Gyro bias estimation weight.
        ATT_W_GYRO_BIAS: f32 = 0.1, [0, 1], "1/s";
        /// Gyro bias limit.
        ATT_BIAS_MAX: f32 = 0.05, [0, 2], "rad/s";
        /// Magnetic declination used by the estimator.
        ATT_MAG_DECL: f32 = 3.0, [-180, 180], "deg";
        /// Accelerometer noise density for the position filter.
        EKF2_ACC_NOISE: f32 = 0.35, [0.01, 10], "m/s^2";
        /// Accelerometer bias random walk.
        EKF2_ACC_B_NOISE: f32 = 0.003, [0, 1], "m/s^3";
        /// GPS position noise floor.
        EKF2_GPS_P_NOISE: f32 = 0.5, [0.01, 10], "m";
        /// GPS velocity noise floor.
        EKF2_GPS_V_NOISE: f32 = 0.3, [0.01, 5], "m/s";
        /// Barometer noise.
        EKF2_BARO_NOISE: f32 = 3.5, [0.01, 15], "m";
        /// GPS position innovation gate.
        EKF2_GPS_P_GATE: f32 = 5.0, [1, 10], "SD";
        /// GPS velocity innovation gate.
        EKF2_GPS_V_GATE: f32 = 5.0, [1, 10], "SD";
        /// Barometer innovation gate.
        EKF2_BARO_GATE: f32 = 5.0, [1, 10], "SD";
        /// Which filter estimates the state: "ekf" (the error-state EKF, PX4's EKF2 and its
        /// default) or "complementary" (attitude_estimator_q and a position Kalman filter).
        filter: EstimatorFilter = EstimatorFilter::Ekf, [0, 0], "";
        /// EKF: how far behind the filter runs (the largest sensor delay it can fuse).
        EKF2_DELAY_MAX: f32 = 200.0, [0, 300], "ms";
        /// EKF: GPS measurement delay (PX4's default, 110 ms, a real receiver's and the
        /// built-in plant's SIM_GPS1_LAG_MS; 0 for a noise-free plant).
        EKF2_GPS_DELAY: f32 = 110.0, [0, 300], "ms";
        /// EKF: barometer measurement delay.
        EKF2_BARO_DELAY: f32 = 0.0, [0, 300], "ms";
        /// EKF: magnetometer measurement delay.
        EKF2_MAG_DELAY: f32 = 0.0, [0, 300], "ms";
        /// EKF: output predictor velocity time constant.
        EKF2_TAU_VEL: f32 = 0.25, [0.01, 1], "s";
        /// EKF: output predictor position time constant.
        EKF2_TAU_POS: f32 = 0.25, [0.1, 1], "s";
        /// EKF: gyro noise.
        EKF2_GYR_NOISE: f32 = 0.015, [0.0001, 0.1], "rad/s";
        /// EKF: gyro bias random walk.
        EKF2_GYR_B_NOISE: f32 = 0.001, [0, 0.01], "rad/s^2";
        /// EKF: earth magnetic field random walk.
        EKF2_MAG_E_NOISE: f32 = 0.001, [0, 0.1], "gauss/s";
        /// EKF: body magnetic field random walk.
        EKF2_MAG_B_NOISE: f32 = 0.0001, [0, 0.1], "gauss/s";
        /// EKF: magnetometer noise.
        EKF2_MAG_NOISE: f32 = 0.05, [0.001, 1], "gauss";
        /// EKF: magnetometer innovation gate.
        EKF2_MAG_GATE: f32 = 3.0, [1, 10], "SD";
        /// EKF: how the magnetometer is fused: "automatic" (heading on the ground, 3-axis
        /// in the air), "heading" or "3d".
        EKF2_MAG_TYPE: MagFusion = MagFusion::Automatic, [0, 0], "";
        /// EKF: heading observation noise.
        EKF2_HEAD_NOISE: f32 = 0.3, [0.01, 1], "rad";
        /// EKF: heading innovation gate.
        EKF2_HDG_GATE: f32 = 2.6, [1, 10], "SD";
        /// EKF: magnetic declination (positive east).
        EKF2_MAG_DECL: f32 = 3.0, [-180, 180], "deg";
        /// EKF: position noise held without aiding.
        EKF2_NOAID_NOISE: f32 = 10.0, [0.5, 50], "m";
        /// EKF: the GPS error that averaging fixes cannot remove (a receiver's error wanders
        /// over tens of seconds), horizontal: 1σ of the three Gauss–Markov states the EKF
        /// estimates it with (the built-in plant's wander). 0: none, as PX4's EKF2 (which is
        /// then overconfident: NEES ~ 10× its dimension against the plant's wandering GPS).
        /// No PX4 name.
        gps_correlated_error_horizontal: f32 = 0.4, [0, 10], "m";
        /// EKF: the same, vertical.
        gps_correlated_error_vertical: f32 = 0.6, [0, 10], "m";
        /// EKF: how long the GPS's correlated error takes to change (its time constant; the
        /// built-in plant's `gps_wander_tau_s`).
        gps_correlated_error_tau: f32 = 30.0, [1, 3600], "s";
        /// EKF: how fast the barometer's offset from the GPS's altitude may drift (its
        /// random walk; PX4's `baro_bias_nsd` in `EKF/common.h`, a constant there, no
        /// parameter). The GPS altitude is the height reference; the barometer gives the
        /// changes of height.
        baro_bias_nsd: f32 = 0.13, [0, 2], "m/s/sqrt(Hz)";
        /// EKF: how long the GPS checks must pass before fusion starts.
        EKF2_REQ_GPS_H: f32 = 10.0, [0.1, 30], "s";
        /// EKF: without horizontal aiding this long the position is invalid.
        EKF2_NOAID_TOUT: u32 = 5000000, [500000, 10000000], "us";
        /// EKF: initial gyro bias uncertainty.
        EKF2_GBIAS_INIT: f32 = 0.1, [0, 0.2], "rad/s";
        /// EKF: initial accelerometer bias uncertainty.
        EKF2_ABIAS_INIT: f32 = 0.2, [0, 0.5], "m/s^2";
        /// EKF: accelerometer bias limit.
        EKF2_ABL_LIM: f32 = 0.4, [0, 0.8], "m/s^2";
        /// DEBUG ONLY: publish the simulator's ground truth instead of estimates.
        debug_ground_truth: bool = false, [0, 1], "";
    }
}

param_section! {
    /// `[commander]`: arming, navigator and land detector.
    pub struct CommanderSection in "commander" {
        /// Horizontal acceptance radius (2 m for multicopters, rc.mc_defaults).
        NAV_ACC_RAD: f32 = 2.0, [0.05, 200], "m";
        /// Altitude acceptance radius for multicopters.
        NAV_MC_ALT_RAD: f32 = 0.8, [0.05, 200], "m";
        /// Heading acceptance.
        MIS_YAW_ERR: f32 = 12.0, [0, 90], "deg";
        /// Disarm after landing.
        COM_DISARM_LAND: f32 = 2.0, [-1, 20], "s";
        /// Disarm when armed without takeoff.
        COM_DISARM_PRFLT: f32 = 10.0, [-1, 20], "s";
        /// Arming waits until the position estimate has been valid this long, so that home is
        /// an averaged estimate, not the first GPS fix.
        preflight_settle_time: f32 = 5.0, [0, 120], "s";
        /// In flight, the position estimate invalid this long before the position-loss
        /// failsafe acts (PX4's COM_POS_FS_DELAY).
        COM_POS_FS_DELAY: f32 = 1.0, [0, 100], "s";
        /// Land detector: maximum vertical speed.
        LNDMC_Z_VEL_MAX: f32 = 0.5, [0.1, 10], "m/s";
        /// Land detector: maximum horizontal speed.
        LNDMC_XY_VEL_MAX: f32 = 1.5, [0.1, 10], "m/s";
        /// Land detector: trigger time.
        LNDMC_TRIG_TIME: f32 = 1.0, [0.1, 10], "s";
        /// Land detector: low thrust threshold (fraction of hover − min).
        LNDMC_LOW_T_THR: f32 = 0.3, [0.1, 0.9], "";
        /// Takeoff altitude above home of a takeoff command that names none.
        MIS_TAKEOFF_ALT: f32 = 2.5, [0.5, 1000], "m";
        /// Return to launch: altitude above home to return at.
        RTL_RETURN_ALT: f32 = 60.0, [0, 1000], "m";
        /// Return to launch: altitude above home to descend to before landing.
        RTL_DESCEND_ALT: f32 = 30.0, [0, 500], "m";
        /// Offboard: the setpoint stream is lost when its newest setpoint is this old.
        COM_OF_LOSS_T: f32 = 1.0, [0, 60], "s";
        /// Offboard: what the stream's loss does after the COM_FAIL_ACT_T hold ("land",
        /// "return", "hold" or "disarm"; PX4's RC modes and Terminate need an RC link and a
        /// termination output this stack does not have).
        COM_OBL_RC_ACT: OffboardLossAction = OffboardLossAction::Land, [0, 0], "";
        /// Failsafe: how long the vehicle holds before the action (the operator may take
        /// over meanwhile).
        COM_FAIL_ACT_T: f32 = 5.0, [0, 25], "s";
        /// Geofence: what a breach does ("none", "warning", "hold", "return" or "land";
        /// PX4's Terminate needs a termination output this stack does not have).
        GF_ACTION: GeofenceAction = GeofenceAction::Hold, [0, 0], "";
        /// Geofence: largest horizontal distance from home; 0 = no bound.
        GF_MAX_HOR_DIST: f32 = 0.0, [0, 10000], "m";
        /// Geofence: largest altitude above home; 0 = no bound.
        GF_MAX_VER_DIST: f32 = 0.0, [0, 10000], "m";
        /// Geofence: act on where the vehicle would stop (its braking distance), not
        /// where it is.
        GF_PREDICT: bool = true, [0, 1], "";
        /// Return: where to ("closest": the nearest of home and the rally points; "rally":
        /// the nearest rally point, home without one; "closest_destination": as closest,
        /// there being no mission landing patterns).
        RTL_TYPE: ReturnType = ReturnType::Closest, [0, 0], "";
    }
}

param_section! {
    /// `[position]`: mc_pos_control, takeoff and mission flight task.
    pub struct PositionSection in "position" {
        /// Horizontal position P gain.
        MPC_XY_P: f32 = 0.95, [0, 2], "1/s";
        /// Vertical position P gain.
        MPC_Z_P: f32 = 1.0, [0, 2], "1/s";
        /// Horizontal velocity P gain.
        MPC_XY_VEL_P_ACC: f32 = 1.8, [1.2, 5], "1/s";
        /// Horizontal velocity I gain.
        MPC_XY_VEL_I_ACC: f32 = 0.4, [0, 60], "1/s^2";
        /// Horizontal velocity D gain.
        MPC_XY_VEL_D_ACC: f32 = 0.2, [0.1, 2], "";
        /// Vertical velocity P gain.
        MPC_Z_VEL_P_ACC: f32 = 4.0, [2, 15], "1/s";
        /// Vertical velocity I gain.
        MPC_Z_VEL_I_ACC: f32 = 2.0, [0.2, 3], "1/s^2";
        /// Vertical velocity D gain.
        MPC_Z_VEL_D_ACC: f32 = 0.0, [0, 2], "";
        /// Maximum horizontal speed.
        MPC_XY_VEL_MAX: f32 = 12.0, [0, 20], "m/s";
        /// Maximum climb speed.
        MPC_Z_VEL_MAX_UP: f32 = 3.0, [0.5, 8], "m/s";
        /// Maximum descent speed.
        MPC_Z_VEL_MAX_DN: f32 = 1.5, [0.5, 4], "m/s";
        /// Maximum tilt in flight (forced ≤ 89°).
        MPC_TILTMAX_AIR: f32 = 45.0, [20, 89], "deg";
        /// Maximum tilt before takeoff and while landing.
        MPC_TILTMAX_LND: f32 = 12.0, [10, 89], "deg";
        /// Minimum collective thrust in flight.
        MPC_THR_MIN: f32 = 0.12, [0.05, 1], "";
        /// Maximum thrust.
        MPC_THR_MAX: f32 = 1.0, [0, 1], "";
        /// Hover thrust: rtflight's airframe, the x500, hovers at 0.60 (PX4 4001_gz_x500; the
        /// parameter's own PX4 default is 0.5). The hover thrust estimator refines it.
        MPC_THR_HOVER: f32 = 0.60, [0.1, 0.8], "";
        /// Horizontal thrust margin under vertical saturation.
        MPC_THR_XY_MARG: f32 = 0.3, [0, 0.5], "";
        /// Decouple horizontal and vertical acceleration (tilt from (−a_x, −a_y, g)).
        MPC_ACC_DECOUPLE: bool = true, [0, 1], "";
        /// Mission cruise speed.
        MPC_XY_CRUISE: f32 = 5.0, [3, 20], "m/s";
        /// Mission climb speed.
        MPC_Z_V_AUTO_UP: f32 = 3.0, [0.5, 8], "m/s";
        /// Mission descent speed.
        MPC_Z_V_AUTO_DN: f32 = 1.5, [0.5, 4], "m/s";
        /// Takeoff climb speed.
        MPC_TKO_SPEED: f32 = 1.5, [1, 5], "m/s";
        /// Takeoff velocity ramp time.
        MPC_TKO_RAMP_T: f32 = 3.0, [0, 5], "s";
        /// Landing speed.
        MPC_LAND_SPEED: f32 = 0.7, [0.6, 4], "m/s";
        /// Slow-down height 1 for landing.
        MPC_LAND_ALT1: f32 = 10.0, [0, 122], "m";
        /// Slow-down height 2 for landing.
        MPC_LAND_ALT2: f32 = 5.0, [0, 122], "m";
        /// Slow-down radius around the final waypoint (PX4 v1.6.5; the seed paper's steps II–III).
        MPC_TARGET_THRE: f32 = 15.0, [1, 50], "m";
        /// Heading slew rate in missions.
        MPC_YAWRAUTO_MAX: f32 = 60.0, [0, 360], "deg/s";
        /// Velocity derivative low-pass cutoff.
        MPC_VELD_LP: f32 = 5.0, [0, 10], "Hz";
        /// Motor spool-up time after arming.
        COM_SPOOLUP_TIME: f32 = 1.0, [0, 30], "s";
        /// Use the hover thrust estimate.
        MPC_USE_HTE: bool = true, [0, 1], "";
        /// Hover thrust process noise.
        HTE_HT_NOISE: f32 = 0.0036, [0.0001, 1], "";
        /// Hover thrust estimator innovation gate.
        HTE_ACC_GATE: f32 = 3.0, [1, 10], "SD";
        /// Initial hover thrust uncertainty.
        HTE_HT_ERR_INIT: f32 = 0.1, [0, 1], "";
        /// No hover thrust update above this horizontal speed.
        HTE_VXY_THR: f32 = 10.0, [0, 20], "m/s";
        /// No hover thrust update above this vertical speed.
        HTE_VZ_THR: f32 = 2.0, [0, 10], "m/s";
        /// Thrust vector → attitude setpoint: "geometric" (PX4) or "linearized" (the seed paper's Eq. 14 baseline).
        attitude_setpoint: AttitudeSetpointConversion = AttitudeSetpointConversion::Geometric, [0, 0], "";
        /// Mission-mode setpoint generation: "step" (the waypoint itself at the step-limited
        /// speed of the seed paper's steps I–III), "v1.6.5" (the seed paper's PX4: the carrot on
        /// the unit sphere, steps I–III, the velocity slew) or "px4" (today's PX4: jerk-limited
        /// trajectories with corner speeds, FlightTaskAuto with PositionSmoothing). A mission
        /// file's `trajectory` overrides it.
        trajectory: MissionTrajectory = MissionTrajectory::Px4, [0, 0], "";
        /// Horizontal acceleration of auto trajectories (the "px4" trajectory).
        MPC_ACC_HOR: f32 = 3.0, [2, 15], "m/s^2";
        /// Jerk of auto trajectories.
        MPC_JERK_AUTO: f32 = 4.0, [1, 80], "m/s^3";
        /// Share of MPC_ACC_HOR a corner may use sideways (corner speed).
        MPC_XY_TRAJ_P: f32 = 0.5, [0.1, 1], "";
        /// Horizontal lag at which the trajectory waits for the vehicle.
        MPC_XY_ERR_MAX: f32 = 2.0, [0.1, 10], "m";
        /// Upward acceleration of auto trajectories.
        MPC_ACC_UP_MAX: f32 = 4.0, [1, 15], "m/s^2";
        /// Downward acceleration of auto trajectories.
        MPC_ACC_DOWN_MAX: f32 = 3.0, [1, 15], "m/s^2";
        /// Horizontal acceleration of the velocity setpoint (the "v1.6.5" trajectory's slew).
        MPC_ACC_HOR_MAX: f32 = 5.0, [2, 15], "m/s^2";
        /// Horizontal deceleration of the velocity setpoint while braking (PX4 v1.6.5).
        MPC_DEC_HOR_MAX: f32 = 10.0, [2, 15], "m/s^2";
        /// Speed at a 90° corner of the "v1.6.5" trajectory (PX4 v1.7 `get_vel_close`).
        MPC_CRUISE_90: f32 = 3.0, [1, 20], "m/s";
    }
}

param_section! {
    /// `[attitude]`: mc_att_control.
    pub struct AttitudeSection in "attitude" {
        /// Roll P gain.
        MC_ROLL_P: f32 = 4.0, [0, 12], "1/s";
        /// Pitch P gain.
        MC_PITCH_P: f32 = 4.0, [0, 12], "1/s";
        /// Yaw P gain.
        MC_YAW_P: f32 = 2.8, [0, 5], "1/s";
        /// Yaw weight of the tilt-prioritised attitude error.
        MC_YAW_WEIGHT: f32 = 0.4, [0, 1], "";
        /// Maximum roll rate.
        MC_ROLLRATE_MAX: f32 = 220.0, [0, 1800], "deg/s";
        /// Maximum pitch rate.
        MC_PITCHRATE_MAX: f32 = 220.0, [0, 1800], "deg/s";
        /// Maximum yaw rate.
        MC_YAWRATE_MAX: f32 = 200.0, [0, 1800], "deg/s";
    }
}

param_section! {
    /// `[rate]`: mc_rate_control.
    pub struct RateSection in "rate" {
        /// Roll rate P gain.
        MC_ROLLRATE_P: f32 = 0.15, [0.01, 0.5], "";
        /// Roll rate I gain.
        MC_ROLLRATE_I: f32 = 0.2, [0, 10], "";
        /// Roll rate D gain.
        MC_ROLLRATE_D: f32 = 0.003, [0, 0.01], "";
        /// Roll rate feed-forward.
        MC_ROLLRATE_FF: f32 = 0.0, [0, 1], "";
        /// Roll rate controller gain.
        MC_ROLLRATE_K: f32 = 1.0, [0.01, 5], "";
        /// Roll rate integrator limit.
        MC_RR_INT_LIM: f32 = 0.3, [0, 1], "";
        /// Pitch rate P gain.
        MC_PITCHRATE_P: f32 = 0.15, [0.01, 0.6], "";
        /// Pitch rate I gain.
        MC_PITCHRATE_I: f32 = 0.2, [0, 10], "";
        /// Pitch rate D gain.
        MC_PITCHRATE_D: f32 = 0.003, [0, 0.01], "";
        /// Pitch rate feed-forward.
        MC_PITCHRATE_FF: f32 = 0.0, [0, 1], "";
        /// Pitch rate controller gain.
        MC_PITCHRATE_K: f32 = 1.0, [0.01, 5], "";
        /// Pitch rate integrator limit.
        MC_PR_INT_LIM: f32 = 0.3, [0, 1], "";
        /// Yaw rate P gain.
        MC_YAWRATE_P: f32 = 0.2, [0, 0.6], "";
        /// Yaw rate I gain.
        MC_YAWRATE_I: f32 = 0.1, [0, 10], "";
        /// Yaw rate D gain.
        MC_YAWRATE_D: f32 = 0.0, [0, 0.01], "";
        /// Yaw rate feed-forward.
        MC_YAWRATE_FF: f32 = 0.0, [0, 1], "";
        /// Yaw rate controller gain.
        MC_YAWRATE_K: f32 = 1.0, [0, 5], "";
        /// Yaw rate integrator limit.
        MC_YR_INT_LIM: f32 = 0.3, [0, 1], "";
        /// Yaw torque low-pass cutoff.
        MC_YAW_TQ_CUTOFF: f32 = 2.0, [0, 10], "Hz";
    }
}

param_section! {
    /// `[actuator]`: output mapping and the stale-command failsafe.
    pub struct ActuatorSection in "actuator" {
        /// Thrust curve factor (0: linear).
        THR_MDL_FAC: f32 = 0.0, [0, 1], "";
        /// Minimum pulse width.
        PWM_MAIN_MIN: u32 = 1000, [800, 1400], "us";
        /// Maximum pulse width.
        PWM_MAIN_MAX: u32 = 2000, [1600, 2200], "us";
        /// Disarmed pulse width.
        PWM_MAIN_DIS: u32 = 1000, [0, 2200], "us";
        /// Hold the last motor command at most this long without a new one, then output
        /// the disarmed value (failsafe).
        command_timeout_ms: u32 = 100, [1, 10000], "ms";
        /// Where the outputs go: "sim" (the built-in plant) or "mavlink" (`[actuator.mavlink]`).
        backend: OutputBackend = OutputBackend::Sim, [0, 0], "";
    }
}

param_section! {
    /// `[actuator.mavlink]`: the MAVLink output backend (`[actuator] backend = "mavlink"`).
    pub struct ActuatorMavlinkSection in "actuator.mavlink" {
        /// "hil": HIL_ACTUATOR_CONTROLS with PX4's conventions, for simulators and HIL rigs;
        /// "rc-override" (experimental): RC_CHANNELS_OVERRIDE to an ArduPilot board whose
        /// motor outputs are RCIN passthrough (README "MAVLink outputs").
        protocol: OutputProtocolKind = OutputProtocolKind::Hil, [0, 0], "";
        /// The link: serial:PATH:BAUD, udpout:IP:PORT, udpin:IP:PORT, tcpout:IP:PORT or
        /// tcpin:IP:PORT.
        url: Endpoint = Endpoint::UdpOut(localhost(14560)), [0, 0], "";
        /// Our MAVLink system id (our HEARTBEAT's). 0: by protocol — hil the vehicle's own
        /// (`[gcs] MAV_SYS_ID`), rc-override 255, the ground-station id an ArduPilot board
        /// obeys out of the box (its SYSID_MYGCS default).
        system_id: u32 = 0, [0, 255], "";
        /// The actuator's component id (MAV_COMP_ID_SERVO1: another than the autopilot's 1).
        component_id: u32 = 140, [1, 255], "";
        /// Also publish the outputs to the built-in plant, so the simulated vehicle flies
        /// while the wire carries the same commands (a props-off bench).
        mirror: bool = false, [0, 1], "";
        /// The output channel (1-based) of each motor, comma-separated ("1,2,3,4"; empty: in
        /// order).
        channels: NumberList = NumberList::default(), [1, crate::MAX_OUTPUT_CHANNELS], "";
        /// rc-override: the board's system id.
        target_system: u32 = 1, [1, 255], "";
        /// rc-override: the board's component id (0: every component).
        target_component: u32 = 1, [0, 255], "";
        /// rc-override: RC_CHANNELS_OVERRIDE rate (ArduPilot reads RC at 50 Hz).
        rc_override_hz: u32 = 50, [1, 100], "Hz";
        /// rc-override: the longest RC_OVERRIDE_TIME the board may have for the outputs to
        /// count as safe (mavlink-reference.md §2.5: 0.2–0.5 s).
        max_override_time_s: f64 = 0.5, [0.05, 3.0], "s";
    }
}

param_section! {
    /// `[stack]`: which processes form the stack.
    pub struct StackSection in "stack" {
        /// "sim": the built-in plant; "mavlink-sim": the simulator bridge in its place, on
        /// PX4's simulator MAVLink API; "companion": the bridge and a MAVLink output board.
        profile: Profile = Profile::Sim, [0, 0], "";
    }
}

param_section! {
    /// `[simulator.mavlink]`: PX4's simulator MAVLink API (one TCP connection).
    pub struct SimulatorMavlinkSection in "simulator.mavlink" {
        /// Where the bridge finds the simulator (PX4 SITL's default: the simulator listens on
        /// TCP 4560).
        connect: Endpoint = Endpoint::TcpOut(localhost(4560)), [0, 0], "";
        /// Where the built-in plant serves the API (`rtflight-plant --serve-mavlink`).
        serve: Endpoint = Endpoint::TcpIn(localhost(4560)), [0, 0], "";
        /// How long the bridge tries to reach the simulator, and the simulator waits for the
        /// bridge.
        connect_timeout_s: u32 = 30, [1, 3600], "s";
    }
}

param_section! {
    /// `[sensors]`: where the sensor samples come from, and the arming checks a real
    /// sensor stream must pass (PX4's `EKF2_REQ_*` for the GPS).
    pub struct SensorsSection in "sensors" {
        /// "auto" (the profile's: the plant for "sim", the simulator otherwise), "plant",
        /// "simulator", "board" (`[sensors.board]`) or "iio" (`[sensors.iio]`); the last
        /// two in profile "companion".
        source: SensorSource = SensorSource::Auto, [0, 0], "";
        /// Least IMU rate to arm on; 0: 90 % of `[schedule] physics_hz` (the source asks for
        /// the IMU at the physics rate, and every IMU sample is a step: an IMU slower than
        /// the schedule would slow the stack's time).
        min_imu_hz: f32 = 0.0, [0, 10000], "Hz";
        /// Least barometer and magnetometer rate to arm on.
        min_baro_mag_hz: f32 = 10.0, [0.1, 1000], "Hz";
        /// Least GPS rate to arm on.
        min_gps_hz: f32 = 4.0, [0.1, 100], "Hz";
        /// A stream silent this long is missing (no arming; in flight, the stale-input
        /// failsafe of its consumer).
        max_gap_ms: u32 = 500, [10, 10000], "ms";
        /// Required horizontal position accuracy to arm (and, with the EKF, to start GPS
        /// fusion).
        EKF2_REQ_EPH: f32 = 3.0, [2, 100], "m";
        /// Required vertical position accuracy to arm (and to start GPS fusion).
        EKF2_REQ_EPV: f32 = 5.0, [2, 100], "m";
        /// Required speed accuracy to arm (and to start GPS fusion).
        EKF2_REQ_SACC: f32 = 0.5, [0.5, 5], "m/s";
        /// Required satellites to arm.
        EKF2_REQ_NSATS: u32 = 6, [4, 12], "";
    }
}

param_section! {
    /// `[sensors.board]`: the autopilot board whose sensor stream feeds the stack
    /// (`[sensors] source = "board"`). Its link also carries the MAVLink output frames of
    /// `[actuator.mavlink]`: one process owns the port.
    pub struct SensorsBoardSection in "sensors.board" {
        /// The board's link (serial:PATH:BAUD, udpin:, udpout:, tcpin:, tcpout:).
        url: Endpoint = Endpoint::Serial {
            path: "/dev/serial0".to_owned(),
            baud: 921_600,
        }, [0, 0], "";
        /// The firmware: "px4" (HIGHRES_IMU) or "ardupilot" (SCALED_IMU, SCALED_PRESSURE).
        autopilot: BoardAutopilot = BoardAutopilot::Px4, [0, 0], "";
        /// The board's system id (SYSID_THISMAV / MAV_SYS_ID).
        system_id: u32 = 1, [1, 255], "";
        /// The board's component id (the autopilot: 1).
        component_id: u32 = 1, [1, 255], "";
        /// Where `rtflight-plant --serve-board` plays the board (`rtflight fly --simulator
        /// board`): the other end of `url`.
        serve: Endpoint = Endpoint::UdpIn(localhost(14556)), [0, 0], "";
    }
}

param_section! {
    /// `[sensors.gps]`: the GPS receiver, when it is not the sensor source's own.
    pub struct SensorsGpsSection in "sensors.gps" {
        /// "auto" (the board's GPS_RAW_INT for source "board", gpsd for "iio"), "board"
        /// or "gpsd".
        source: GpsSource = GpsSource::Auto, [0, 0], "";
        /// gpsd's address (HOST:PORT; gpsd listens on 2947).
        gpsd: String = "127.0.0.1:2947".to_owned(), [0, 0], "";
        /// Where `rtflight-plant --serve-gps` (the world of `rtflight fly --simulator board`
        /// or `iio`) plays a u-blox receiver for gpsd to read (HOST:PORT, TCP; the world
        /// starts gpsd on it, listening on `gpsd`'s port).
        serve: String = "127.0.0.1:29470".to_owned(), [0, 0], "";
    }
}

param_section! {
    /// `[sensors.iio]`: the companion's own sensors through Linux Industrial I/O
    /// (`[sensors] source = "iio"`), each device chosen by its `name` in sysfs.
    pub struct SensorsIioSection in "sensors.iio" {
        /// The IIO devices' sysfs directory.
        sysfs: String = "/sys/bus/iio/devices".to_owned(), [0, 0], "";
        /// Where the devices' character nodes (`iio:deviceN`) are.
        dev: String = "/dev".to_owned(), [0, 0], "";
        /// The IMU's name (accelerometer and gyro in one device, as `inv_mpu6050` registers them; read by buffered capture
        /// with the kernel's timestamp channel).
        imu: String = "mpu9250".to_owned(), [0, 0], "";
        /// The barometer's name (`in_pressure_input`, kPa).
        baro: String = "ms5611".to_owned(), [0, 0], "";
        /// The magnetometer's name (`in_magn_*_raw` and their scale, gauss).
        mag: String = "ak8963".to_owned(), [0, 0], "";
        /// The IMU's trigger (written to `trigger/current_trigger`); empty: leave it as the
        /// driver set it.
        trigger: String = String::new(), [0, 0], "";
        /// How often the barometer is read.
        baro_hz: u32 = 50, [1, 1000], "Hz";
        /// How often the magnetometer is read.
        mag_hz: u32 = 100, [1, 1000], "Hz";
    }
}

param_section! {
    /// `[sensors.calibration]`: how the source corrects the raw samples, in PX4's names
    /// (PX4 `src/lib/sensor_calibration/`): gyro = R·(raw − offset), accelerometer =
    /// R·((raw − offset)∘scale), magnetometer = R·(S·(raw − offset)) with S the soft-iron
    /// matrix; R the board's rotation. Identity by default (a PX4 or ArduPilot board streams
    /// its own corrected samples).
    pub struct SensorsCalibrationSection in "sensors.calibration" {
        /// Board rotation (PX4's rotation enum: 0 none, 2 yaw 90°, 4 yaw 180°, 8 roll 180°, …).
        SENS_BOARD_ROT: u32 = 0, [0, 40], "";
        /// Board fine rotation about x (roll).
        SENS_BOARD_X_OFF: f32 = 0.0, [-45, 45], "deg";
        /// Board fine rotation about y (pitch).
        SENS_BOARD_Y_OFF: f32 = 0.0, [-45, 45], "deg";
        /// Board fine rotation about z (yaw).
        SENS_BOARD_Z_OFF: f32 = 0.0, [-45, 45], "deg";
        /// Gyro offset x.
        CAL_GYRO0_XOFF: f32 = 0.0, [-10, 10], "rad/s";
        /// Gyro offset y.
        CAL_GYRO0_YOFF: f32 = 0.0, [-10, 10], "rad/s";
        /// Gyro offset z.
        CAL_GYRO0_ZOFF: f32 = 0.0, [-10, 10], "rad/s";
        /// Accelerometer offset x.
        CAL_ACC0_XOFF: f32 = 0.0, [-10, 10], "m/s^2";
        /// Accelerometer offset y.
        CAL_ACC0_YOFF: f32 = 0.0, [-10, 10], "m/s^2";
        /// Accelerometer offset z.
        CAL_ACC0_ZOFF: f32 = 0.0, [-10, 10], "m/s^2";
        /// Accelerometer scale x.
        CAL_ACC0_XSCALE: f32 = 1.0, [0.1, 3], "";
        /// Accelerometer scale y.
        CAL_ACC0_YSCALE: f32 = 1.0, [0.1, 3], "";
        /// Accelerometer scale z.
        CAL_ACC0_ZSCALE: f32 = 1.0, [0.1, 3], "";
        /// Magnetometer hard-iron offset x.
        CAL_MAG0_XOFF: f32 = 0.0, [-10, 10], "gauss";
        /// Magnetometer hard-iron offset y.
        CAL_MAG0_YOFF: f32 = 0.0, [-10, 10], "gauss";
        /// Magnetometer hard-iron offset z.
        CAL_MAG0_ZOFF: f32 = 0.0, [-10, 10], "gauss";
        /// Magnetometer soft-iron diagonal x.
        CAL_MAG0_XSCALE: f32 = 1.0, [0.1, 3], "";
        /// Magnetometer soft-iron diagonal y.
        CAL_MAG0_YSCALE: f32 = 1.0, [0.1, 3], "";
        /// Magnetometer soft-iron diagonal z.
        CAL_MAG0_ZSCALE: f32 = 1.0, [0.1, 3], "";
        /// Magnetometer soft-iron off-diagonal xy.
        CAL_MAG0_XODIAG: f32 = 0.0, [-1, 1], "";
        /// Magnetometer soft-iron off-diagonal xz.
        CAL_MAG0_YODIAG: f32 = 0.0, [-1, 1], "";
        /// Magnetometer soft-iron off-diagonal yz.
        CAL_MAG0_ZODIAG: f32 = 0.0, [-1, 1], "";
    }
}

param_section! {
    /// `[logger]`: the flight logger `rtflight-logger` (PX4's `logger` module). Per-topic
    /// decimation is the table `[logger.interval_ms]`: PX4 topic name = least interval [ms]
    /// between two logged samples (PX4 `logger_topics.txt`); a topic not listed is logged at
    /// its full rate.
    pub struct LoggerSection in "logger" {
        /// `rtflight fly` writes a flight log (`fly --log FILE` or `--no-log` decide per flight).
        log_flights: bool = true, [0, 1], "";
        /// Where `fly` puts the logs it names itself (relative to the working directory).
        dir: String = "logs".to_owned(), [0, 0], "";
        /// Which topics are logged and how often: "default" (PX4's default topics and
        /// intervals, what Flight Review plots) or "full" (every sample, for replay).
        profile: LogProfile = LogProfile::Default, [0, 0], "";
        /// The logger's write buffer [KiB] between receiving and the disk: in real time, data
        /// that finds it full is dropped and counted (a ULog dropout), never waited for.
        buffer_kib: u32 = 8192, [64, 1048576], "";
        /// Logs `fly` names itself kept in `dir` at most, the new one included: the oldest
        /// are deleted when a flight opens its log (PX4's `SDLOG_DIRS_MAX`, per log). 0: no
        /// limit.
        max_logs: u32 = 0, [0, 100000], "";
        /// The logs `fly` names itself in `dir` together at most [MiB] when a flight opens
        /// its log, the oldest deleted first (the new log's growth is bounded by
        /// `min_free_mb`). 0: no limit.
        max_total_mb: u32 = 0, [0, 16777216], "MiB";
        /// Free-space floor [MiB]: a log is not written below it and stops, with a warning,
        /// when the disk falls to it, so a log never fills the disk the system runs from
        /// (PX4's logger refuses to log under 10 MiB free).
        min_free_mb: u32 = 64, [0, 16777216], "MiB";
    }
}

param_section! {
    /// `[gcs]`: the ground-station endpoint `rtflight-gcs` (PX4's `mavlink` module).
    pub struct GcsSection in "gcs" {
        /// Run the endpoint with real-time flights (`fly --operator gcs` always runs it).
        enabled: bool = true, [0, 1], "";
        /// Our system id (PX4 MAV_SYS_ID); the endpoint is component 1, the autopilot.
        MAV_SYS_ID: u32 = 1, [1, 254], "";
        /// The ground-station link: QGroundControl listens on UDP 14550 (PX4 SITL's default).
        link_0: Option<Endpoint> = Some(Endpoint::UdpOut(localhost(14550))), [0, 0], "";
        /// The API link: MAVSDK listens on UDP 14540 (PX4 SITL's onboard link).
        link_1: Option<Endpoint> = Some(Endpoint::UdpOut(localhost(14540))), [0, 0], "";
        /// A further link (UDP, TCP or serial, as the actuator's); empty: none.
        link_2: Option<Endpoint> = None, [0, 0], "";
        /// A further link; empty: none.
        link_3: Option<Endpoint> = None, [0, 0], "";
        /// System ids whose arming, mode, mission and parameter changes are accepted,
        /// comma-separated (QGroundControl 255, MAVSDK 245). Telemetry and reads are open to all.
        accept_system_ids: NumberList = NumberList(vec![245, 255]), [1, 255], "";
        /// MAVLink 2 signing key: a file holding 32 bytes, raw or as 64 hex digits; empty:
        /// signing off. When on, unsigned frames are dropped.
        signing_key_file: String = String::new(), [0, 0], "";
        /// Accept MAV_CMD_INJECT_FAILURE from an accepted ground station (PX4's gate; a
        /// ground station sets it to 1 before a failure test).
        SYS_FAILURE_EN: bool = false, [0, 1], "";
    }
}

// The configuration: every section above, in file order (its `[mixer]`, `[logger.interval_ms]`
// and `[runtime.<role>]` tables are read apart).
crate::config_sections! {
    vehicle: VehicleSection,
    stack: StackSection,
    simulator_mavlink: SimulatorMavlinkSection,
    sensors: SensorsSection,
    sensors_board: SensorsBoardSection,
    sensors_gps: SensorsGpsSection,
    sensors_iio: SensorsIioSection,
    sensors_calibration: SensorsCalibrationSection,
    gcs: GcsSection,
    logger: LoggerSection,
    schedule: ScheduleSection,
    plant: PlantSection,
    estimator: EstimatorSection,
    commander: CommanderSection,
    position: PositionSection,
    attitude: AttitudeSection,
    rate: RateSection,
    actuator: ActuatorSection,
    actuator_mavlink: ActuatorMavlinkSection,
    runtime: RuntimeSection,
}
