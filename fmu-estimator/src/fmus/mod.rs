//! The FMUs of this crate: one file each, and the registry the shared object exports.
//! Adding an FMU: a file here with a [`Model`](fmu_export::fmi2::Model) and one line below.
use fmu_export::fmi2::Entry;

pub mod amdm_circuit;
pub mod comb_sensor;
pub mod drive_source;
pub mod estimator;
pub mod parallel_plate_sensor;
pub mod scanner_estimator;
pub mod stage_estimator;
pub mod threshold_estimator;

#[cfg(test)]
#[path = "tests/instruments.rs"]
mod instruments_tests;

/// Every FMU the `fmu-estimator-ffi` shared object provides (selected by GUID).
pub static REGISTRY: &[Entry] = &[
    Entry::of::<parallel_plate_sensor::ParallelPlateSensor>(),
    Entry::of::<comb_sensor::CombSensor>(),
    Entry::of::<amdm_circuit::AmdmCircuit>(),
    Entry::of::<stage_estimator::StageEstimator>(),
    Entry::of::<threshold_estimator::ThresholdEstimator>(),
    Entry::of::<scanner_estimator::ScannerEstimator>(),
    Entry::of::<drive_source::DriveSource>(),
];
