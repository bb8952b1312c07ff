//! Per-period amplitude and phase of the case-C scanner, computed causally (SPEC §6.4;
//! dissertation §5.3.1 and §5.5.3, Eq. 78–79 and 109–110, Table 5.3). Pure math, no FMI
//! types, no allocation per sample (the two small sample rings are allocated once in `new`).
//!
//! The same [`PeriodMetrics`] runs on a filter's estimate and on the ground truth, so the
//! scores of [`score_periods`] compare like with like.
//!
//! # Definitions
//!
//! The mirror moves at half the drive frequency (parametric resonance): one motion period
//! T_m spans two drive periods T_dr. For each motion period, delimited by two consecutive
//! maxima of θ,
//!
//! ```text
//! amplitude = (θ_max − θ_min) / 2            θ_max: the period's closing maximum,
//!                                            θ_min: the minimum between the two maxima
//! Δt        = t_peak − t_drive               t_drive: the last maximum of the drive voltage
//!                                            at or before t_peak (the "prior drive peak")
//! T_m       = 2·(t_drive − t_drive,prev)     from the two drive maxima before t_peak
//! phase_deg = 360° · Δt / T_m   ∈ [0°, 180°)
//! ```
//!
//! The 360° is the 2π that Eq. 79 omits (SPEC §6.4 erratum): a timing error δt is a phase
//! error 360°·δt/T_m, so two samples at 10 MHz of a 15.5 kHz motion are 1.12° and the 0.18°
//! target is ≈ 32 ns. T_m comes from the drive (the known, noise-free input), not from the
//! angle peaks: the factor that turns time into phase is then the same for every signal fed
//! with the same drive, and all of the phase error is timing error of the angle peak.
//!
//! # Sign (SPEC §6.6)
//!
//! Both numbers are invariant to θ → −θ: the maximum of −θ is the minimum of θ, half a motion
//! period = one drive period later, and so is the prior drive peak, so Δt is unchanged (in
//! steady state); the half peak-to-peak is unchanged. The period *times* are not: the periods
//! of −θ are delimited by the minima of θ. [`score_periods`] pairs periods by time, so to score
//! an estimate that converged to −θ, feed the truth metrics −θ_true (the same code on the
//! aligned truth); the tests do so.
//!
//! # The parts
//!
//! - [`peak_tracker`]: causal extremum location of one signal ([`PeakTracker`]);
//! - [`metrics`]: the per-period amplitude and phase from the angle's and the drive's
//!   extrema ([`PeriodMetrics`]);
//! - [`score`]: the errors of estimated periods against the truth's ([`score_periods`]).
#![allow(non_snake_case)]

pub mod metrics;
pub mod peak_tracker;
pub mod score;

pub use metrics::{Period, PeriodMetrics, PeriodMetricsConfig};
pub use peak_tracker::{Extremum, PeakTracker, PeakTrackerConfig, MAX_HALF_WIDTH};
pub use score::{score_periods, PeriodScore};

#[cfg(test)]
mod tests;
