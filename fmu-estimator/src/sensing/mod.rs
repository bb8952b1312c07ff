//! Sensing-circuit models (pure math, no FMI).
pub mod amdm;
pub mod comb;
pub mod filters;
pub mod parallel_plate;
pub mod recorder;
