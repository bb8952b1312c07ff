//! Sensing circuits and motion estimators for MEMS devices with unconventional capacitive
//! sensors, and the FMI 2.0 co-simulation layer they are exported through.
//!
//! - [`sensing`], [`noise`]: the math. Nothing in them knows about FMI.
//! - [`fmi2`]: the one FMI 2.0 co-simulation layer (C API, call-sequence state machine, logging,
//!   FMU state, model-description generation). It knows nothing about any model.
//! - [`fmus`]: one small file per FMU that maps its variable table onto the math, and the
//!   registry of all FMUs this crate exports.
#![allow(non_snake_case)]

pub mod estimation;
pub mod fmi2;
pub mod fmus;
pub mod noise;
pub mod sensing;
pub mod state_check;
