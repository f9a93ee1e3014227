//! The discrete filters the PX4 control wrappers use: a first-order "alpha" low-pass
//! ([`AlphaFilter`]) and a second-order Butterworth low-pass ([`LowPassFilter2p`]).
//!
//! Mirrors PX4-Autopilot `src/lib/mathlib/math/filter/AlphaFilter.hpp` and
//! `src/lib/mathlib/math/filter/LowPassFilter2p.hpp` (templated, header-only form of current
//! `main` @ `02e73e3b`). Where they are used (px4-reference.md §4, §6):
//! - `MulticopterRateControl` low-passes the yaw torque with an [`AlphaFilter`] at
//!   `MC_YAW_TQ_CUTOFF` = 2 Hz, recomputing α = dt/(dt + τ), τ = 1/(2π f_c), every step from the
//!   measured dt ([`AlphaFilter::update_with_dt`]);
//! - `VehicleAngularVelocity` filters the gyro with a [`LowPassFilter2p`] at `IMU_GYRO_CUTOFF`
//!   = 40 Hz and the angular-acceleration (D-term) signal at `IMU_DGYRO_CUTOFF` = 20 Hz.
//!
//! Units: frequencies in Hz, intervals and time constants in seconds (the alpha filter only needs
//! both in the same unit). Samples are `f32` or [`Vec3`] (anything implementing
//! [`FilterSample`]).
//!
//! NaN convention (PX4's, kept on purpose): invalid filter parameters never produce NaN
//! coefficients — the alpha filter keeps its previous α, the Butterworth filter disables itself
//! (identity). A non-finite *sample*, however, enters the state of both filters and stays there
//! until `reset`; `LowPassFilter2p::reset` maps a non-finite value to zero.

use core::ops::{Add, Div, Mul, Sub};

use crate::math::{FLT_EPSILON, Vec3, all_finite, px4_max};
use serde::{Deserialize, Serialize};

/// A value a filter can process: closed under `+`, `−`, scaling and division by `f32`.
pub trait FilterSample:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<f32, Output = Self> + Div<f32, Output = Self>
{
    /// The zero value (PX4's value-initialised `T{}`).
    fn zero() -> Self;
    /// `true` if every component is finite (PX4 `math::isFinite`).
    fn is_all_finite(&self) -> bool;
}

impl FilterSample for f32 {
    #[inline]
    fn zero() -> Self {
        0.0
    }
    #[inline]
    fn is_all_finite(&self) -> bool {
        self.is_finite()
    }
}

impl FilterSample for Vec3 {
    #[inline]
    fn zero() -> Self {
        Vec3::zeros()
    }
    #[inline]
    fn is_all_finite(&self) -> bool {
        all_finite(self)
    }
}

/// First-order IIR low-pass ("leaky integrator"): `y ← y + α·(x − y)`, PX4 `AlphaFilter<T>`.
///
/// A default-constructed filter has α = 0 (it holds its state) and time constant 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AlphaFilter<T: FilterSample> {
    time_constant: f32,
    alpha: f32,
    filter_state: T,
}

impl<T: FilterSample> Default for AlphaFilter<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: FilterSample> AlphaFilter<T> {
    /// Filter with α = 0, time constant 0 and zero state (PX4 default constructor).
    pub fn new() -> Self {
        Self {
            time_constant: 0.0,
            alpha: 0.0,
            filter_state: T::zero(),
        }
    }

    /// Filter with the given weight `alpha` ∈ [0, 1] of the new sample.
    pub fn with_alpha(alpha: f32) -> Self {
        Self {
            alpha,
            ..Self::new()
        }
    }

    /// Filter with α = `sample_interval`/(`sample_interval` + `time_constant`) (same units).
    pub fn with_parameters(sample_interval: f32, time_constant: f32) -> Self {
        let mut f = Self::new();
        f.set_parameters(sample_interval, time_constant);
        f
    }

    /// Sets α = dt/(dt + τ) and stores τ; α is left unchanged if dt + τ ≤ `FLT_EPSILON`
    /// (or NaN). `sample_interval` dt and `time_constant` τ in the same unit.
    pub fn set_parameters(&mut self, sample_interval: f32, time_constant: f32) {
        let denominator = time_constant + sample_interval;
        if denominator > FLT_EPSILON {
            self.alpha = sample_interval / denominator;
        }
        self.time_constant = time_constant;
    }

    /// Fixed-rate design: α from `sample_freq` [Hz] and `cutoff_freq` [Hz] with
    /// τ = 1/(2π f_c). Returns `false` and changes nothing unless both are finite, positive and
    /// `cutoff_freq < sample_freq / 2`.
    pub fn set_cutoff_freq(&mut self, sample_freq: f32, cutoff_freq: f32) -> bool {
        if !(sample_freq > 0.0
            && cutoff_freq > 0.0
            && cutoff_freq < sample_freq / 2.0
            && sample_freq.is_finite()
            && cutoff_freq.is_finite())
        {
            return false;
        }
        self.set_parameters(
            1.0 / sample_freq,
            1.0 / (2.0 * core::f32::consts::PI * cutoff_freq),
        );
        true
    }

    /// Variable-rate design: stores τ = 1/(2π `cutoff_freq`) [s] for [`Self::update_with_dt`];
    /// `cutoff_freq` ≤ `FLT_EPSILON` (or NaN) gives τ = 0, i.e. no filtering.
    /// PX4 `setCutoffFreq(float cutoff_freq)`.
    pub fn set_time_constant_from_cutoff(&mut self, cutoff_freq: f32) {
        self.time_constant = if cutoff_freq > FLT_EPSILON {
            1.0 / (2.0 * core::f32::consts::PI * cutoff_freq)
        } else {
            0.0
        };
    }

    /// Sets α directly: the weight of the new sample, in [0, 1].
    pub fn set_alpha(&mut self, alpha: f32) {
        self.alpha = alpha;
    }

    /// Sets the state to `sample` (no other change).
    pub fn reset(&mut self, sample: T) {
        self.filter_state = sample;
    }

    /// Adds a sample and returns the new state `y + α·(x − y)`.
    pub fn update(&mut self, sample: T) -> T {
        self.filter_state = self.filter_state + (sample - self.filter_state) * self.alpha;
        self.filter_state
    }

    /// Recomputes α = dt/(dt + τ) from `dt` [s] and the stored τ, then updates
    /// (PX4 `update(sample, dt)`). With τ = 0 the output is the sample.
    pub fn update_with_dt(&mut self, sample: T, dt: f32) -> T {
        self.set_parameters(dt, self.time_constant);
        self.update(sample)
    }

    /// Current filter state.
    pub fn state(&self) -> T {
        self.filter_state
    }

    /// Current weight α of the new sample.
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    /// Stored time constant τ (unit of the last `set_parameters`, seconds for the cutoff setters).
    pub fn time_constant(&self) -> f32 {
        self.time_constant
    }

    /// Cutoff frequency 1/(2πτ) [Hz]; +∞ when τ = 0 (PX4 `getCutoffFreq`).
    pub fn cutoff_freq(&self) -> f32 {
        1.0 / (2.0 * core::f32::consts::PI * self.time_constant)
    }
}

/// Second-order Butterworth low-pass in direct form II, PX4 `math::LowPassFilter2p<T>`.
///
/// A default-constructed or disabled filter is the identity (b0 = 1, everything else 0) and
/// reports sample and cutoff frequency 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LowPassFilter2p<T: FilterSample> {
    delay_element_1: T,
    delay_element_2: T,
    a1: f32,
    a2: f32,
    b0: f32,
    b1: f32,
    b2: f32,
    cutoff_freq: f32,
    sample_freq: f32,
}

impl<T: FilterSample> Default for LowPassFilter2p<T> {
    fn default() -> Self {
        Self {
            delay_element_1: T::zero(),
            delay_element_2: T::zero(),
            a1: 0.0,
            a2: 0.0,
            b0: 1.0,
            b1: 0.0,
            b2: 0.0,
            cutoff_freq: 0.0,
            sample_freq: 0.0,
        }
    }
}

impl<T: FilterSample> LowPassFilter2p<T> {
    /// Filter designed for `sample_freq` [Hz] and `cutoff_freq` [Hz] (see
    /// [`Self::set_cutoff_frequency`]).
    pub fn new(sample_freq: f32, cutoff_freq: f32) -> Self {
        let mut f = Self::default();
        f.set_cutoff_frequency(sample_freq, cutoff_freq);
        f
    }

    /// Redesigns the filter and zeroes its state.
    ///
    /// Disables it (identity, frequencies 0) unless `sample_freq` and `cutoff_freq` are finite,
    /// positive and `cutoff_freq < sample_freq / 2` (Nyquist). The cutoff is floored at
    /// `0.001·sample_freq`. Bilinear transform with pre-warping: ω = tan(π f_c/f_s),
    /// c = 1 + √2·ω + ω², b0 = ω²/c, b1 = 2 b0, b2 = b0, a1 = 2(ω² − 1)/c,
    /// a2 = (1 − √2·ω + ω²)/c. Non-finite coefficients also disable the filter.
    pub fn set_cutoff_frequency(&mut self, sample_freq: f32, cutoff_freq: f32) {
        if !(sample_freq > 0.0
            && cutoff_freq > 0.0
            && cutoff_freq < sample_freq / 2.0
            && sample_freq.is_finite()
            && cutoff_freq.is_finite())
        {
            self.disable();
            return;
        }

        self.delay_element_1 = T::zero();
        self.delay_element_2 = T::zero();

        self.cutoff_freq = px4_max(cutoff_freq, sample_freq * 0.001);
        self.sample_freq = sample_freq;

        let pi = core::f32::consts::PI;
        let fr = self.sample_freq / self.cutoff_freq;
        let ohm = (pi / fr).tan();
        let cos45 = (pi / 4.0).cos();
        let c = 1.0 + 2.0 * cos45 * ohm + ohm * ohm;

        self.b0 = ohm * ohm / c;
        self.b1 = 2.0 * self.b0;
        self.b2 = self.b0;
        self.a1 = 2.0 * (ohm * ohm - 1.0) / c;
        self.a2 = (1.0 - 2.0 * cos45 * ohm + ohm * ohm) / c;

        let coefficients = [self.b0, self.b1, self.b2, self.a1, self.a2];
        if !coefficients.iter().all(|k| k.is_finite()) {
            self.disable();
        }
    }

    /// Filters one sample and returns the output. A non-finite sample poisons the state
    /// (PX4 `main` has no guard here; recover with [`Self::reset`]).
    #[inline]
    pub fn apply(&mut self, sample: T) -> T {
        let delay_element_0 =
            sample - self.delay_element_1 * self.a1 - self.delay_element_2 * self.a2;
        let output = delay_element_0 * self.b0
            + self.delay_element_1 * self.b1
            + self.delay_element_2 * self.b2;
        self.delay_element_2 = self.delay_element_1;
        self.delay_element_1 = delay_element_0;
        output
    }

    /// Filters `samples` in place, in order (PX4 `applyArray`).
    pub fn apply_array(&mut self, samples: &mut [T]) {
        for s in samples.iter_mut() {
            *s = self.apply(*s);
        }
    }

    /// Sets the state to the steady state of a constant input `sample` (non-finite → zero) and
    /// returns `apply(sample)`, which then equals `sample`.
    ///
    /// Delay elements = sample/(1 + a1 + a2) — the DC fixed point of the recursion; if that
    /// denominator is ≤ `FLT_EPSILON` in magnitude or the quotient is not finite, they are set to
    /// the sample itself.
    pub fn reset(&mut self, sample: T) -> T {
        let input = if sample.is_all_finite() {
            sample
        } else {
            T::zero()
        };
        let den = 1.0 + self.a1 + self.a2;
        if den.abs() > FLT_EPSILON {
            let d = input / den;
            if d.is_all_finite() {
                self.delay_element_1 = d;
                self.delay_element_2 = d;
            } else {
                self.delay_element_1 = input;
                self.delay_element_2 = input;
            }
        } else {
            self.delay_element_1 = input;
            self.delay_element_2 = input;
        }
        self.apply(input)
    }

    /// Turns the filter into the identity and zeroes its state and frequencies.
    pub fn disable(&mut self) {
        *self = Self::default();
    }

    /// Effective cutoff frequency [Hz] (0 when disabled).
    pub fn cutoff_freq(&self) -> f32 {
        self.cutoff_freq
    }

    /// Sample frequency [Hz] the filter was designed for (0 when disabled).
    pub fn sample_freq(&self) -> f32 {
        self.sample_freq
    }

    /// Gain |H(e^{jω})| of the designed filter at `frequency` [Hz], ω = 2π f/f_s; 1 when disabled.
    /// (rtflight addition: PX4 declares `getMagnitudeResponse` but the template never defines it.)
    pub fn magnitude_response(&self, frequency: f32) -> f32 {
        if self.sample_freq <= 0.0 {
            return 1.0;
        }
        let w = 2.0 * core::f32::consts::PI * frequency / self.sample_freq;
        let (s1, c1) = w.sin_cos();
        let (s2, c2) = (2.0 * w).sin_cos();
        // H(z) = (b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²) at z = e^{jω}.
        let num_re = self.b0 + self.b1 * c1 + self.b2 * c2;
        let num_im = -(self.b1 * s1 + self.b2 * s2);
        let den_re = 1.0 + self.a1 * c1 + self.a2 * c2;
        let den_im = -(self.a1 * s1 + self.a2 * s2);
        ((num_re * num_re + num_im * num_im) / (den_re * den_re + den_im * den_im)).sqrt()
    }
}

#[cfg(test)]
mod tests;
