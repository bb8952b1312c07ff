//! What the sensing circuits, the estimators and the MuJoCo plants share. Pure math, no FMI.
//!
//! - [`adc`]: the data-acquisition converter (quantisation to its LSB, clipping at full scale);
//! - [`amplifier`]: the drive amplifier (first-order low-pass with output noise, exact over a step);
//! - `alloc_count` (feature `test-support`, for tests and benchmarks only): a per-thread
//!   allocation counter to prove that hot paths allocate nothing;
//! - [`device`]: fabricated devices, drawn from the tolerances of a design by `device_seed`;
//! - [`fma`]: the two roundings of a·b + c the filters' fast paths are compiled with;
//! - [`flicker`]: 1/f noise with a corner above a white floor (an octave bank of Gauss–Markov
//!   processes, seeded and serialisable);
//! - [`noise`]: seeded, serialisable noise (xoshiro256++, polar Gaussian);
//! - [`profile`]: capacitance profiles C(θ) of comb electrodes with their derivatives (Gaussian,
//!   logistic-gain comb, Gaussian sums, quadratic);
//! - [`quadrature`]: adaptive Gauss–Kronrod (G7–K15) reference integrals;
//! - [`state_check`]: one-line checks of values read back from untrusted bytes (FMU states).
#![allow(non_snake_case)]

pub mod adc;
#[cfg(feature = "test-support")]
pub mod alloc_count;
pub mod amplifier;
pub mod device;
pub mod flicker;
pub mod fma;
pub mod noise;
pub mod profile;
pub mod quadrature;
pub mod state_check;
