//! Amplitude-modulation/demodulation (AMDM) sensing chain of the case-C endomicroscope scanner
//! (dissertation §5.3.3, Fig. 5.2, Eq. 85–107; SPEC §3.3, §6.1, §6.2, §7). The same comb
//! electrodes drive and sense: a 500 kHz carrier is summed onto the drive, the motion
//! modulates the carrier's amplitude through C_s(θ), and the chain
//! TIA → high-pass → square-law detector → low-pass recovers y_cap ≈ a_cir·C_s(θ) + b_cir.
//! Pure math: no FMI types, no allocation anywhere in this module's non-test code.
//!
//! - [`params`]: the component values ([`AmdmParams`]) and the filters they make;
//! - [`chain`]: the chain integrated on the internal grid ([`AmdmChain`]);
//! - [`lumped`]: the lumped model y ≈ a_cir·C_s + b_cir of Eq. 85–104 ([`lumped_model`]).
//!
//! # Why an output offset (`v_offset`) is needed to reach the dissertation's a_cir, b_cir
//!
//! The dissertation identified a_cir = −0.3574 V/pF and b_cir = 6.3945 V on hardware, i.e. a
//! positive output (y ≈ 0.7…2.8 V for C_s = 16…10 pF) that *falls* with C_s. Without an offset
//! the chain gives y = k·LPF(|Z_H|²) (plus the small ripple), whose sign is the sign of k
//! (|Z_H|² > 0) and whose slope in C_s has the sign of k·b_t. With b_t = C̄ + C_p > 0 (any
//! non-negative parasitic) a falling output needs k < 0, and then y < 0: the published pair
//! cannot come out of Eq. 92–103 alone. (Its zero crossing −b_cir/a_cir = 17.9 pF would need
//! C_p ≈ −23 pF, i.e. a compensation capacitor fed with the inverted carrier — a different
//! circuit.) Real output stages have an offset/level shift; the model therefore has
//! y = lp_gain·LPF(V_o3) + v_offset, with an inverting output stage (lp_gain < 0).

pub mod chain;
pub mod lumped;
pub mod params;

pub use chain::{AmdmChain, Nodes};
pub use lumped::{chain_delay, chain_phase_delay, lumped_gain, lumped_model, LumpedModel};
pub use params::AmdmParams;

#[cfg(test)]
mod tests;
