//! Sensor calibration and the at-rest checks, as PX4 applies and judges them.
//!
//! - [`Rotation`]: PX4's sensor/board rotation enum (`src/lib/conversion/rotation.h`,
//!   `get_rot_matrix`: the DCM of (roll, pitch, yaw) in degrees), and the board rotation
//!   with its fine offsets (`sensor_calibration/Utilities.cpp`,
//!   `get_board_rotation_matrix`: offsets · SENS_BOARD_ROT).
//! - [`SensorCalibration`]: the corrections of `sensor_calibration/Gyroscope.hpp`,
//!   `Accelerometer.hpp` and `Magnetometer.hpp` — gyro R·(raw − offset), accelerometer
//!   R·((raw − offset)∘scale), magnetometer R·(S·(raw − offset)) with S the soft-iron matrix
//!   (diagonal `CAL_MAG0_*SCALE`, off-diagonal `CAL_MAG0_*ODIAG`).
//! - [`AtRest`]: whether the vehicle is still over the last window, the accelerometer's
//!   magnitude (PX4's preflight accelerometer check refuses outside 4–15 m/s²), the field
//!   strength, and the mean gyro rate PX4's `gyro_calibration` module re-estimates the
//!   offsets from while disarmed at rest.
//!
//! Pure, allocation-free and clock-free: the source feeds samples with their times.

use crate::math::{Mat3, Vec3};
use crate::model::{ImuSample, MagSample};
use crate::stages::ArmingCheck;

/// PX4's rotations: (roll, pitch, yaw) [deg], indexed by the enum's value.
const PX4_ROTATIONS: [(f32, f32, f32); 41] = [
    (0.0, 0.0, 0.0),
    (0.0, 0.0, 45.0),
    (0.0, 0.0, 90.0),
    (0.0, 0.0, 135.0),
    (0.0, 0.0, 180.0),
    (0.0, 0.0, 225.0),
    (0.0, 0.0, 270.0),
    (0.0, 0.0, 315.0),
    (180.0, 0.0, 0.0),
    (180.0, 0.0, 45.0),
    (180.0, 0.0, 90.0),
    (180.0, 0.0, 135.0),
    (0.0, 180.0, 0.0),
    (180.0, 0.0, 225.0),
    (180.0, 0.0, 270.0),
    (180.0, 0.0, 315.0),
    (90.0, 0.0, 0.0),
    (90.0, 0.0, 45.0),
    (90.0, 0.0, 90.0),
    (90.0, 0.0, 135.0),
    (270.0, 0.0, 0.0),
    (270.0, 0.0, 45.0),
    (270.0, 0.0, 90.0),
    (270.0, 0.0, 135.0),
    (0.0, 90.0, 0.0),
    (0.0, 270.0, 0.0),
    (0.0, 180.0, 90.0),
    (0.0, 180.0, 270.0),
    (90.0, 90.0, 0.0),
    (180.0, 90.0, 0.0),
    (270.0, 90.0, 0.0),
    (90.0, 180.0, 0.0),
    (270.0, 180.0, 0.0),
    (90.0, 270.0, 0.0),
    (180.0, 270.0, 0.0),
    (270.0, 270.0, 0.0),
    (90.0, 180.0, 90.0),
    (90.0, 0.0, 270.0),
    (90.0, 68.0, 293.0),
    (0.0, 315.0, 0.0),
    (90.0, 315.0, 0.0),
];

/// The DCM of 3-2-1 Euler angles [rad] (PX4 `matrix::Dcm(Euler)`): body → reference.
pub fn dcm_from_euler(roll: f32, pitch: f32, yaw: f32) -> Mat3 {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    Mat3::new(
        cp * cy,
        sr * sp * cy - cr * sy,
        cr * sp * cy + sr * sy,
        cp * sy,
        sr * sp * sy + cr * cy,
        cr * sp * sy - sr * cy,
        -sp,
        sr * cp,
        cr * cp,
    )
}

/// A sensor or board rotation: sensor axes → body FRD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation(pub Mat3);

impl Rotation {
    /// PX4's rotation `index` (`SENS_BOARD_ROT`, `CAL_*_ROT`); `None` past the table.
    pub fn from_px4(index: u32) -> Option<Self> {
        let (r, p, y) = *PX4_ROTATIONS.get(index as usize)?;
        Some(Self(dcm_from_euler(
            r.to_radians(),
            p.to_radians(),
            y.to_radians(),
        )))
    }

    /// The board rotation: `SENS_BOARD_ROT` after the fine offsets `SENS_BOARD_{X,Y,Z}_OFF`
    /// [deg].
    pub fn board(index: u32, x_off: f32, y_off: f32, z_off: f32) -> Option<Self> {
        let offsets = dcm_from_euler(x_off.to_radians(), y_off.to_radians(), z_off.to_radians());
        Some(Self(offsets * Self::from_px4(index)?.0))
    }
}

/// The corrections a source applies to its raw samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorCalibration {
    /// Sensor axes → body.
    pub rotation: Mat3,
    /// `CAL_GYRO0_{X,Y,Z}OFF` [rad/s].
    pub gyro_offset: Vec3,
    /// `CAL_ACC0_{X,Y,Z}OFF` [m/s²].
    pub accel_offset: Vec3,
    /// `CAL_ACC0_{X,Y,Z}SCALE`.
    pub accel_scale: Vec3,
    /// `CAL_MAG0_{X,Y,Z}OFF` [gauss].
    pub mag_offset: Vec3,
    /// Soft iron: diagonal `CAL_MAG0_{X,Y,Z}SCALE`, off-diagonal `CAL_MAG0_{X,Y,Z}ODIAG`
    /// (xy, xz, yz), symmetric.
    pub mag_soft_iron: Mat3,
}

impl Default for SensorCalibration {
    fn default() -> Self {
        Self {
            rotation: Mat3::identity(),
            gyro_offset: Vec3::zeros(),
            accel_offset: Vec3::zeros(),
            accel_scale: Vec3::new(1.0, 1.0, 1.0),
            mag_offset: Vec3::zeros(),
            mag_soft_iron: Mat3::identity(),
        }
    }
}

impl SensorCalibration {
    /// The soft-iron matrix of PX4's diagonal and off-diagonal terms.
    pub fn soft_iron(diagonal: Vec3, xy: f32, xz: f32, yz: f32) -> Mat3 {
        Mat3::new(
            diagonal.x, xy, xz, //
            xy, diagonal.y, yz, //
            xz, yz, diagonal.z,
        )
    }

    /// The IMU sample in body axes, corrected.
    pub fn imu(&self, raw: &ImuSample) -> ImuSample {
        ImuSample {
            gyro: self.rotation * (raw.gyro - self.gyro_offset),
            accel: self.rotation * (raw.accel - self.accel_offset).component_mul(&self.accel_scale),
        }
    }

    /// The magnetometer sample in body axes, corrected.
    pub fn mag(&self, raw: &MagSample) -> MagSample {
        MagSample {
            field: self.rotation * (self.mag_soft_iron * (raw.field - self.mag_offset)),
        }
    }

    /// The gyro offset after `residual` — a mean body rate measured at rest with this
    /// calibration — is taken out (the offset is in sensor axes, the residual in body axes).
    pub fn with_gyro_residual_removed(&self, residual: Vec3) -> Self {
        Self {
            gyro_offset: self.gyro_offset + self.rotation.transpose() * residual,
            ..*self
        }
    }
}

/// The at-rest judgement's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtRestLimits {
    /// Still: the gyro's standard deviation over the window below this [rad/s].
    pub gyro_std: f32,
    /// Still: the accelerometer's standard deviation below this [m/s²].
    pub accel_std: f32,
    /// PX4's preflight accelerometer range at rest [m/s²] (`PreFlightCheck`: 4–15).
    pub accel_magnitude: (f32, f32),
    /// The magnetic field strength a vehicle on the earth reads [gauss].
    pub mag_strength: (f32, f32),
    /// The window [ns].
    pub window_ns: u64,
}

impl Default for AtRestLimits {
    fn default() -> Self {
        Self {
            gyro_std: 0.05,
            accel_std: 0.5,
            accel_magnitude: (4.0, 15.0),
            mag_strength: (0.15, 1.0),
            window_ns: 1_000_000_000,
        }
    }
}

/// Sums over one window.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Moments {
    n: u32,
    gyro: Vec3,
    gyro_sq: Vec3,
    accel: Vec3,
    accel_sq: Vec3,
}

impl Moments {
    fn add(&mut self, s: &ImuSample) {
        self.n += 1;
        self.gyro += s.gyro;
        self.gyro_sq += s.gyro.component_mul(&s.gyro);
        self.accel += s.accel;
        self.accel_sq += s.accel.component_mul(&s.accel);
    }

    fn mean_std(sum: Vec3, sq: Vec3, n: f32) -> (Vec3, f32) {
        let mean = sum / n;
        let var = (sq / n - mean.component_mul(&mean)).map(|v| v.max(0.0));
        (mean, var.sum().sqrt())
    }
}

/// What the last whole window said.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stillness {
    /// Both standard deviations within the limits.
    pub still: bool,
    /// Mean body rate [rad/s].
    pub gyro_mean: Vec3,
    /// Gyro standard deviation (all axes) [rad/s].
    pub gyro_std: f32,
    /// Mean specific force [m/s²].
    pub accel_mean: Vec3,
    /// Accelerometer standard deviation (all axes) [m/s²].
    pub accel_std: f32,
    /// Samples in the window.
    pub samples: u32,
}

/// The at-rest judge: IMU samples in windows, and the last magnetometer sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtRest {
    limits: AtRestLimits,
    window_start_ns: Option<u64>,
    current: Moments,
    last: Option<Stillness>,
    /// Consecutive still windows.
    still_windows: u32,
    mag_strength: Option<f32>,
}

impl AtRest {
    /// A judge that has seen nothing.
    pub fn new(limits: AtRestLimits) -> Self {
        Self {
            limits,
            window_start_ns: None,
            current: Moments::default(),
            last: None,
            still_windows: 0,
            mag_strength: None,
        }
    }

    /// Takes one corrected IMU sample at `now_ns`; `Some` when it closed a window.
    pub fn imu(&mut self, sample: &ImuSample, now_ns: u64) -> Option<Stillness> {
        if !(sample.gyro.iter().all(|v| v.is_finite())
            && sample.accel.iter().all(|v| v.is_finite()))
        {
            return None;
        }
        let start = *self.window_start_ns.get_or_insert(now_ns);
        self.current.add(sample);
        if now_ns.saturating_sub(start) < self.limits.window_ns || self.current.n < 2 {
            return None;
        }
        let m = self.current;
        let n = m.n as f32;
        let (gyro_mean, gyro_std) = Moments::mean_std(m.gyro, m.gyro_sq, n);
        let (accel_mean, accel_std) = Moments::mean_std(m.accel, m.accel_sq, n);
        let still = gyro_std < self.limits.gyro_std && accel_std < self.limits.accel_std;
        let s = Stillness {
            still,
            gyro_mean,
            gyro_std,
            accel_mean,
            accel_std,
            samples: m.n,
        };
        self.still_windows = if still { self.still_windows + 1 } else { 0 };
        self.last = Some(s);
        self.current = Moments::default();
        self.window_start_ns = Some(now_ns);
        Some(s)
    }

    /// Takes one corrected magnetometer sample.
    pub fn mag(&mut self, sample: &MagSample) {
        let strength = sample.field.norm();
        if strength.is_finite() {
            self.mag_strength = Some(strength);
        }
    }

    /// Consecutive still windows up to the last one.
    pub fn still_windows(&self) -> u32 {
        self.still_windows
    }

    /// Starts over (the calibration changed: what was measured does not hold).
    pub fn restart(&mut self) {
        *self = Self::new(self.limits);
    }

    /// The failing at-rest check with its detail, or `None` (also before the first window,
    /// which the rate checks already hold arming for).
    pub fn failing(&self) -> Option<(ArmingCheck, Stillness, &'static str)> {
        let s = self.last?;
        let l = &self.limits;
        if !s.still {
            return Some((ArmingCheck::NotStill, s, "the vehicle is moving"));
        }
        let g = s.accel_mean.norm();
        if !(l.accel_magnitude.0..=l.accel_magnitude.1).contains(&g) {
            return Some((
                ArmingCheck::SensorImplausible,
                s,
                "accelerometer magnitude out of range",
            ));
        }
        if let Some(m) = self.mag_strength
            && !(l.mag_strength.0..=l.mag_strength.1).contains(&m)
        {
            return Some((
                ArmingCheck::SensorImplausible,
                s,
                "magnetic field strength out of range",
            ));
        }
        None
    }

    /// The last magnetic field strength [gauss].
    pub fn mag_strength(&self) -> Option<f32> {
        self.mag_strength
    }

    /// The limits.
    pub fn limits(&self) -> &AtRestLimits {
        &self.limits
    }
}

#[cfg(test)]
#[path = "calibration_tests.rs"]
mod tests;

/// Why a calibration could not finish.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CalibrationRefused {
    /// The vehicle moved while it had to be still (PX4: "Motion, retrying" then refused).
    Moved(Stillness),
}

impl std::fmt::Display for CalibrationRefused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Moved(s) => write!(
                f,
                "the vehicle moved (gyro σ {:.3} rad/s, accelerometer σ {:.2} m/s² over {} samples): hold it still",
                s.gyro_std, s.accel_std, s.samples
            ),
        }
    }
}

/// Gyro calibration at rest (PX4 `gyro_calibration.cpp`): the mean raw rate over
/// `duration_ns` of stillness is the offset, in sensor axes; any window that is not still
/// refuses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroCalibrator {
    at_rest: AtRest,
    duration_ns: u64,
    start_ns: Option<u64>,
    sum: Vec3,
    n: u32,
}

impl GyroCalibrator {
    /// A calibration over `duration_ns` of stillness.
    pub fn new(limits: AtRestLimits, duration_ns: u64) -> Self {
        Self {
            at_rest: AtRest::new(limits),
            duration_ns,
            start_ns: None,
            sum: Vec3::zeros(),
            n: 0,
        }
    }

    /// Takes one raw sample; `Ok(Some(offset))` once done.
    pub fn accept(
        &mut self,
        raw: &ImuSample,
        now_ns: u64,
    ) -> Result<Option<Vec3>, CalibrationRefused> {
        if !raw.gyro.iter().all(|v| v.is_finite()) {
            return Ok(None);
        }
        let start = *self.start_ns.get_or_insert(now_ns);
        if let Some(w) = self.at_rest.imu(raw, now_ns)
            && !w.still
        {
            return Err(CalibrationRefused::Moved(w));
        }
        self.sum += raw.gyro;
        self.n += 1;
        if now_ns.saturating_sub(start) >= self.duration_ns && self.at_rest.still_windows() > 0 {
            return Ok(Some(self.sum / self.n as f32));
        }
        Ok(None)
    }
}

/// The six sides of PX4's accelerometer calibration, by the axis that points down (reads
/// −g) or up (+g).
pub const ACCEL_SIDES: [&str; 6] = [
    "level (z down)",
    "upside down (z up)",
    "left side down (y down)",
    "right side down (y up)",
    "nose down (x down)",
    "nose up (x up)",
];

/// Accelerometer calibration on six sides (PX4 `accelerometer_calibration.cpp`): on each
/// side held still for two windows, the mean reading; per axis, with m₋ the reading when it
/// points down and m₊ up, offset = (m₊ + m₋)/2 and scale = 2g/(m₊ − m₋), so that
/// (raw − offset)·scale reads ∓g on the two sides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelCalibrator {
    at_rest: AtRest,
    /// Mean reading per side, once measured.
    sides: [Option<Vec3>; 6],
    g: f32,
}

impl AccelCalibrator {
    /// A calibration against gravity `g` [m/s²].
    pub fn new(limits: AtRestLimits, g: f32) -> Self {
        Self {
            at_rest: AtRest::new(limits),
            sides: [None; 6],
            g,
        }
    }

    /// Which side a still mean reading is on, if one axis is within 30 % of g and the
    /// others within 30 % of 0 (PX4's `detect_orientation` tolerances are of this order).
    pub fn side_of(&self, mean: Vec3) -> Option<usize> {
        let g = self.g;
        (0..3).find_map(|axis| {
            let others_small = (0..3)
                .filter(|a| *a != axis)
                .all(|a| mean[a].abs() < 0.3 * g);
            if !others_small || (mean[axis].abs() - g).abs() > 0.3 * g {
                return None;
            }
            // Down-pointing axis reads −g: sides 0, 2, 4 are z, y, x down.
            let down = mean[axis] < 0.0;
            let base = 2 * (2 - axis);
            Some(base + usize::from(!down))
        })
    }

    /// Takes one raw sample; a side newly measured is returned.
    pub fn accept(&mut self, raw: &ImuSample, now_ns: u64) -> Option<usize> {
        let w = self.at_rest.imu(raw, now_ns)?;
        if !w.still || self.at_rest.still_windows() < 2 {
            return None;
        }
        let side = self.side_of(w.accel_mean)?;
        if self.sides[side].is_some() {
            return None;
        }
        self.sides[side] = Some(w.accel_mean);
        Some(side)
    }

    /// The sides measured.
    pub fn measured(&self) -> [bool; 6] {
        self.sides.map(|s| s.is_some())
    }

    /// Offsets and scales, sensor axes, once all six sides are measured.
    pub fn result(&self) -> Option<(Vec3, Vec3)> {
        let s: [Vec3; 6] = [
            self.sides[0]?,
            self.sides[1]?,
            self.sides[2]?,
            self.sides[3]?,
            self.sides[4]?,
            self.sides[5]?,
        ];
        let mut offset = Vec3::zeros();
        let mut scale = Vec3::zeros();
        for axis in 0..3 {
            let base = 2 * (2 - axis);
            let (down, up) = (s[base][axis], s[base + 1][axis]);
            offset[axis] = (down + up) / 2.0;
            scale[axis] = 2.0 * self.g / (up - down);
        }
        Some((offset, scale))
    }
}
