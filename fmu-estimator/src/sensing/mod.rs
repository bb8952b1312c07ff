//! Sensing-circuit models (pure math, no FMI).
pub mod parallel_plate;
