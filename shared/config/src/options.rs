//! The configuration's options that are a choice among names (each a
//! [`named_enum!`](rtflight_laws::named_enum) with one spelling per value, read and printed
//! through [`ParamValue`](crate::params::ParamValue)), and what each choice means.

use rtflight_laws::model::VehicleModel;

rtflight_laws::named_enum! {
    /// The simulated airframe (`[plant] model`): PX4's simulator vehicle models
    /// (px4-reference.md §8).
    #[derive(Debug, Default)]
    pub enum Airframe: "airframe" {
        /// gz x500 (PX4 4001_gz_x500): 2.06 kg, k_f 8.54858e-6, ω = 150 + 850 u.
        #[default]
        X500 => "x500",
        /// Gazebo classic iris.
        Iris => "iris",
        /// PX4's SIH quadrotor X.
        SihQuadx => "sih_quadx",
    }
}

impl Airframe {
    /// The vehicle model of the preset.
    pub fn model(self) -> VehicleModel {
        match self {
            Self::X500 => VehicleModel::x500(),
            Self::Iris => VehicleModel::iris(),
            Self::SihQuadx => VehicleModel::sih_quadx(),
        }
    }
}

rtflight_laws::named_enum! {
    /// What a simulated ESC does once its signal stops (`[plant] esc_on_timeout`).
    #[derive(Debug, Default)]
    pub enum EscOnTimeout: "ESC signal-loss action" {
        /// Stop the motor (what real ESCs do by default).
        #[default]
        Stop => "stop",
        /// Hold the last pulse width.
        Hold => "hold",
    }
}

rtflight_laws::named_enum! {
    /// Which topics the flight logger writes, and how often (`[logger] profile`; PX4's
    /// `SDLOG_PROFILE`, `logger/logged_topics.cpp`). `[logger.interval_ms]` changes single
    /// topics on top of either.
    #[derive(Debug, Default)]
    pub enum LogProfile: "logging profile" {
        /// PX4's default topics at PX4's default intervals (`add_default_topics`): what
        /// Flight Review plots, at a few MB per flight minute.
        #[default]
        Default => "default",
        /// Every topic at its full rate: what `rtflight log replay` needs to replay a loop bit
        /// for bit (PX4's estimator-replay and high-rate profiles together).
        Full => "full",
    }
}

rtflight_laws::named_enum! {
    /// Which processes form a stack (`[stack] profile`).
    #[derive(Debug, Default)]
    pub enum Profile: "stack profile" {
        /// The built-in plant over iceoryx2.
        #[default]
        Sim => "sim",
        /// The simulator bridge in the plant's place, on PX4's simulator MAVLink API.
        MavlinkSim => "mavlink-sim",
        /// A companion computer: the bridge feeds the sensors, the actuator drives a MAVLink
        /// output board; no built-in plant.
        Companion => "companion",
    }
}

impl Profile {
    /// The sensor source `[sensors] source = "auto"` means.
    pub const fn default_source(self) -> SensorSource {
        match self {
            Self::Sim => SensorSource::Plant,
            Self::MavlinkSim | Self::Companion => SensorSource::Simulator,
        }
    }

    /// The sources the profile takes.
    pub const fn sources(self) -> &'static [SensorSource] {
        match self {
            Self::Sim => &[SensorSource::Plant],
            Self::MavlinkSim => &[SensorSource::Simulator],
            Self::Companion => &[
                SensorSource::Simulator,
                SensorSource::Board,
                SensorSource::Iio,
            ],
        }
    }
}

impl SensorSource {
    /// The binary that takes the source's (the plant role's) place.
    pub const fn binary(self) -> &'static str {
        match self {
            Self::Auto | Self::Plant => "rtflight-plant",
            Self::Simulator | Self::Board | Self::Iio => "rtflight-bridge",
        }
    }
}

rtflight_laws::named_enum! {
    /// Where the actuator's outputs go (`[actuator] backend`).
    #[derive(Debug, Default)]
    pub enum OutputBackend: "output backend" {
        /// The built-in plant.
        #[default]
        Sim => "sim",
        /// A MAVLink output link (`[actuator.mavlink]`).
        Mavlink => "mavlink",
    }
}

rtflight_laws::named_enum! {
    /// What the MAVLink output backend speaks (`[actuator.mavlink] protocol`).
    #[derive(Debug, Default)]
    pub enum OutputProtocolKind: "output protocol" {
        /// HIL_ACTUATOR_CONTROLS with PX4's conventions, for simulators and HIL rigs.
        #[default]
        Hil => "hil",
        /// RC_CHANNELS_OVERRIDE to an ArduPilot board whose motor outputs are RCIN
        /// passthrough (experimental).
        RcOverride => "rc-override",
    }
}

rtflight_laws::named_enum! {
    /// Where the sensor samples come from (`[sensors] source`): the source process in the
    /// plant's seat; nothing above it knows which.
    #[derive(Debug, Default)]
    pub enum SensorSource: "sensor source" {
        /// The profile's: the built-in plant for "sim", a simulator on PX4's simulator
        /// MAVLink API for "mavlink-sim" and "companion".
        #[default]
        Auto => "auto",
        /// The built-in plant (profile "sim").
        Plant => "plant",
        /// A simulator or HIL rig on PX4's simulator MAVLink API (`[simulator.mavlink]`).
        Simulator => "simulator",
        /// An autopilot board's sensor stream over MAVLink (`[sensors.board]`); the board
        /// link also carries the MAVLink output frames (profile "companion").
        Board => "board",
        /// The companion's own Linux IIO sensors (`[sensors.iio]`): an IMU in buffered
        /// capture, a barometer and a magnetometer read from sysfs; the GPS from gpsd
        /// (profile "companion").
        Iio => "iio",
    }
}

rtflight_laws::named_enum! {
    /// Where the GPS fixes come from (`[sensors.gps] source`).
    #[derive(Debug, Default)]
    pub enum GpsSource: "GPS source" {
        /// The sensor source's own: the board's GPS_RAW_INT for "board", gpsd for "iio",
        /// the plant's or the simulator's otherwise.
        #[default]
        Auto => "auto",
        /// The autopilot board's GPS_RAW_INT (`[sensors] source = "board"`).
        Board => "board",
        /// gpsd's JSON protocol (`[sensors.gps] gpsd`), for a receiver on the companion.
        Gpsd => "gpsd",
    }
}

rtflight_laws::named_enum! {
    /// Which autopilot firmware streams the board's sensors (`[sensors.board] autopilot`).
    #[derive(Debug, Default)]
    pub enum BoardAutopilot: "autopilot" {
        /// PX4: HIGHRES_IMU (SI units, `fields_updated`) and GPS_RAW_INT.
        #[default]
        Px4 => "px4",
        /// ArduPilot: SCALED_IMU (mG, mrad/s, mgauss), SCALED_PRESSURE and GPS_RAW_INT.
        ArduPilot => "ardupilot",
    }
}
