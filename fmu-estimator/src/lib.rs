//! Sensing circuits and motion estimators for MEMS devices with unconventional capacitive
//! sensors, and their FMUs.
//!
//! - [`sensing`], [`estimation`]: the math. Nothing in them knows about FMI (what they share with
//!   the plants — noise, capacitance profiles, quadrature, state checks — is `mems-core`'s).
//! - [`fmus`]: one small file per FMU that maps its variable table onto the math, and the
//!   registry of all FMUs this crate exports through the FMI layer of `fmu-export`.
#![allow(non_snake_case)]

pub mod estimation;
pub mod fmus;
pub mod sensing;
#[cfg(test)]
mod test_support;
