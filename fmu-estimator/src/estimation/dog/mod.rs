//! Threshold-crossing detector of case B: a first-order derivative-of-Gaussian (DOG) filter on
//! y_cap, non-maximum suppression (NMS) and a detection floor (dissertation §4.2.2, §4.4.1,
//! Eq. 65; SPEC §5.3). Pure math: no FMI types.
//!
//! # What a crossing looks like
//!
//! y_cap = h_cap(θ)·ω with h_cap = −R_s·V_bias·dC_s/dθ changing sign at the threshold angle θ_th
//! (the capacitance maximum). In either direction of motion y_cap goes from negative to positive
//! there, fast: a crossing is a *rising edge* of y_cap, and the detector looks for local maxima
//! of its smoothed derivative
//!
//! ```text
//! R[c] = Σ_o g[o]·y[c − o],   o = −h … h   (a centred convolution; R is in units of y per sample)
//! ```
//!
//! that stand above the floor `min_response`. Every kernel here is normalised so that a ramp of
//! slope a (units of y per sample) gives R = a: `Σ_o (−o)·g[o] = 1`, `Σ_o g[o] = 0`.
//!
//! # Non-maximum suppression (the same rule in both forms)
//!
//! With a look-behind b and a look-ahead a, sample c is a detection iff R\[c\] > `min_response`,
//!
//! ```text
//! R[c] > R[j] for c − b ≤ j < c,     R[c] ≥ R[j] for c < j ≤ c + a,     no detection in [c − b, c)
//! ```
//!
//! (c is the *first* maximum of its window, and a refractory time b follows each detection: one
//! response per edge even when a is short — a detection that has been reported cannot be taken
//! back, so the first wins), and every R\[j\] of the window is *valid* (its whole kernel support
//! lies inside the record). The detector uses a = ⌊w/2⌋ − D (what is left of the latency after
//! the kernel delay D of [`streaming`]) and by default b = ⌊w/2⌋ (the window of width w reaches that far
//! back; `look_behind` overrides it — it costs no latency).
//!
//! Responses to white noise have a maximum every ≈ 4σ on average (Rice: 2π·√(λ₂/λ₄) = 3.97σ for
//! the DOG), so a short look-ahead alone would answer one edge several times. Crossings of the
//! 625 Hz motion at 500 kHz are ≈ 400 samples apart, twice the refractory time at w = 400. At
//! small w the default b can be shorter than a low-amplitude response peak (whose flat top spans
//! ≈ a sixth of the period): at w = 80, σ = 15 the free-decay record of the tests gets duplicate
//! detections ≈ 42 samples apart in its last third; a look-behind of a quarter period avoids them.
//!
//! The sub-sample refinement is the vertex of the parabola through R\[c−1\], R\[c\], R\[c+1\]: with
//! p = R\[c\] − R\[c−1\] > 0, q = R\[c\] − R\[c+1\] ≥ 0, `frac = ½·(p − q)/(p + q)` ∈ (−½, ½\]; the
//! crossing is estimated at sample `index + frac`.
//!
//! # The parts
//!
//! - [`design`]: the validated configuration ([`DogConfig`] → [`DogDesign`]: the box cascade, its
//!   delay and the NMS windows);
//! - [`offline`]: the offline form (direct convolution and NMS over a whole record);
//! - [`streaming`]: the causal O(1) form ([`StreamingDog`]), exact in integer arithmetic;
//! - [`canny`]: Canny's timing-error variance (Eq. 65).
//!
//! Note on bias (a property of the method, not of this implementation): the detector finds the
//! maximum of dy/dt, which is exactly at θ_th only for a symmetric edge. With the spring
//! equilibrium at 0 ≠ θ_th the acceleration skews the edge: for a small amplitude and a locally
//! linear h_cap the maximum of dy/dt = κ·(ω² − ωn²·θ·(θ − θ_th)) lies at θ = θ_th/4. With the
//! curvature of a Gaussian profile (width θ0) and amplitude A, to first order in θ_th, the
//! detected angle is θ_th + x with
//!
//! ```text
//! x ≈ −3·θ_th / (4 + 6·A²/θ0²)      (both directions of motion; −0.63 mrad at A = 0.15 rad,
//!                                     −2.6 mrad at A = 0.02 rad for θ_th = 3.7 mrad, θ0 = 0.1 rad)
//! ```
//!
//! (noise-free detection with the σ = 15 kernel: −0.57 and −2.60 mrad). It enters R_θ,th when
//! that is taken from detection-error statistics, as a bias.
#![allow(non_snake_case)]

use serde::{Deserialize, Serialize};

pub mod canny;
pub mod design;
pub mod offline;
pub mod streaming;

pub use canny::{canny_sinusoid_variance, canny_timing_variance};
pub use design::{DogConfig, DogDesign};
pub use offline::{
    convolve_valid, detect_offline, noise_gain, non_maximum_suppression, sampled_dog_kernel, sanitize, OfflineKernel,
};
pub use streaming::StreamingDog;

/// Largest width w accepted (window and ring sizes are allocated from it once).
pub const MAX_WIDTH: usize = 8192;
/// Most box filters in the cascade.
pub const MAX_BOXES: usize = 4;
/// Smallest σ accepted \[samples\] (σ = ½ is a bare central difference).
pub const MIN_SIGMA: f64 = 0.5;
/// Default input quantum Δ = 2⁻⁴⁰ (≈ 9.1e-13 in the units of y; a power of two, so y/Δ is exact).
pub const DEFAULT_QUANTUM: f64 = 1.0 / (1u64 << 40) as f64;
/// Saturation of the quantised input, |q| ≤ 2⁶² (fits i64; sums stay below 2¹¹⁵).
const CLIP: i64 = 1 << 62;
/// Most samples a restored detector may have seen (2⁶², 290 000 years at 500 kHz): every index
/// sum of [`StreamingDog::push`] stays far from overflow.
pub const MAX_SAMPLES: u64 = 1 << 62;

/// One detected crossing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Sample index of the crossing (the NMS maximum of R).
    pub index: u64,
    /// Sub-sample refinement (parabolic vertex) in (−½, ½\]: the crossing is at `index + frac`.
    pub frac: f64,
    /// R at `index` \[y per sample\].
    pub response: f64,
}

impl Detection {
    /// `index + frac` \[samples\].
    pub fn time_index(&self) -> f64 {
        self.index as f64 + self.frac
    }
}

#[cfg(test)]
mod tests;
