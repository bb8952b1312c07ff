//! EKF and UKF of the case-C endomicroscope scanner with shared drive/sense electrodes
//! (SPEC §3.6, §6.1–6.4, §6.6; dissertation §5.3.2–5.3.4, Eq. 80–84, 105–107, Algorithms 1
//! and 2). Pure math, static sizes, no allocation per step.
//!
//! - [`params`]: the parameters ([`ScannerFilterParams`]) and the choice of filter and Euler step;
//! - [`model`]: the discrete process and measurement models ([`ScannerModel`], Eq. 80–84, 105);
//! - [`ekf`]: the EKF step (Algorithm 1);
//! - [`ukf`]: the UKF step (Algorithm 2) with its guard;
//! - [`streaming`]: the estimator over a record with the calibrated delay, the present-time
//!   estimate and the period metrics ([`ScannerFilter`]);
//! - `hot`: the streaming step's fast path for the common sample (explicit Euler, a finite
//!   measurement, no guard needed), tested against the general step it stands in for.
//!
//! # Measurement (Eq. 104–107) and the calibrated delay
//!
//! ```text
//! y_k = a_cir·C(θ(t_k − d)) + b_cir + v_k,   v_k ~ N(0, R)
//! ```
//!
//! with d the calibrated delay of the AMDM chain (≈ 17.6 µs = 176 samples at 10 MHz, more than
//! a quarter of a motion period: it cannot be ignored, see the tests). It is handled exactly,
//! without augmenting the state, by running the filter on the delayed time line:
//!
//! - d = (D + f)·Ts with the integer lag D = ⌊d/Ts⌋ and f ∈ [0, 1). The filter's state at
//!   step j is x(t_j); it is updated with y_{j+D} and propagated with the drive V_j, which is
//!   known (a ring of the last D + 2 drive samples, allocated once in `new`). The pair (V_j,
//!   y_{j+D}) obeys the model exactly, only shifted by D samples.
//! - The sub-sample rest f·Ts is a linear map of the state (the free dynamics to second
//!   order, δ = f·Ts ≤ Ts):
//!   `θ(t_j − δ) ≈ c·x(t_j)`, `c = [1 − ½δ²·k/J, −δ + ½δ²·b/J]`, so `ŷ = a_cir·C(c·x) + b_cir`
//!   and `H = a_cir·C′(c·x)·c`. The neglected terms are O(δ³·ω³·θ) ≈ 1e-8 rad (and the drive
//!   torque's share of θ̈, ≈ 0.2 %): far below the noise.
//! - The estimate at the present (what the FMU outputs as `theta` at t + h) is the delayed
//!   posterior propagated over the last D + 1 drive samples with the model:
//!   [`ScannerFilter::predict_ahead`], O(D) on demand (once per communication step), not
//!   per sample. Amplitude and phase ([`super::period_metrics`]) are computed on the delayed
//!   time line, where estimate and drive are aligned exactly: they are reported D samples
//!   later, not biased.
//! - During the first D samples the measurements refer to times before the start: they are
//!   not used (counted as `warmup`); the initial state is the state at the first sample.
//!
//! # Sign (SPEC §6.6)
//!
//! h is even in θ and g is odd (C′ odd, V² even): x and −x give the same measurements, and a
//! filter started at −x̂₀ produces −x̂ (the EKF bit for bit). The sign of the estimate is that
//! of the initial state; initialise from the reference at the start of the record, as the
//! dissertation did. θ = ω = 0 is a fixed point of both filters (H = 0 there and the sigma
//! points are symmetric), so that start is refused.
//!
//! A NaN measurement is missing: the step predicts only, and it is counted. An infinite
//! measurement or a non-finite drive is an error.

use serde::Serialize;

use mems_core::state_check::ensure;

pub mod ekf;
mod hot;
pub mod model;
pub mod params;
pub mod streaming;
pub mod ukf;

pub use model::{ScannerModel, UpdateInfo};
pub use params::{Euler, FilterKind, ScannerFilterParams};
pub use streaming::{FilterStats, ScannerFilter, StepReport};
pub use ukf::UkfWeights;

pub use crate::estimation::Estimate;

/// Largest lag ⌊delay/Ts⌋ accepted (the drive ring holds lag + 2 samples).
pub const MAX_LAG: usize = 1 << 20;

/// Smallest sample period accepted \[s\] (10 GHz, a thousand times the 10 MHz DAQ of case C).
/// A communication step of h costs h/Ts samples: without a floor a sample period mistyped or
/// forged in a serialized state (2.3e-17 s) turns one 0.1 µs step into 4.3e9 samples.
pub const MIN_TS: f64 = 1e-10;

/// State dimension of the UKF.
const N: f64 = 2.0;

/// The two estimates are equal bit for bit (NaN included: for states whose outputs went
/// non-finite).
pub fn same_bits(a: &Estimate, b: &Estimate) -> bool {
    a.x.iter().chain(a.P.iter()).zip(b.x.iter().chain(b.P.iter())).all(|(p, q)| p.to_bits() == q.to_bits())
}

/// `value` equals what the parameters give (`expected`) bit for bit, as serialised (so 0.0 and
/// −0.0 differ, and NaN equals NaN).
pub fn same_encoding<T: Serialize + std::fmt::Debug>(what: &str, value: &T, expected: &T) -> Result<(), String> {
    let enc = |x: &T| bincode::serialize(x).map_err(|e| format!("{what}: {e}"));
    ensure(enc(value)? == enc(expected)?, || {
        format!("{what} ({value:?}) is not what the parameters give ({expected:?})")
    })
}

#[cfg(test)]
mod tests;
