//! The plant FMUs: one file each, and the registry the plant shared object exports
//! (`plant-models/ffi`: `fmu_export::export_fmi2!(plant_models::fmus::REGISTRY)`).
use fmu_export::fmi2::Entry;

pub mod micro_scanner_plant;
pub mod piezo_stage_plant;
pub mod slot;

pub use micro_scanner_plant::MicroScannerPlant;
pub use piezo_stage_plant::PiezoStagePlant;

/// Every FMU of the plant shared object (selected by GUID).
pub static REGISTRY: &[Entry] = &[Entry::of::<PiezoStagePlant>(), Entry::of::<MicroScannerPlant>()];

/// The MJCF device folders each FMU carries under `resources/`.
pub fn devices(id: &str) -> &'static [&'static str] {
    match id {
        "PiezoStagePlant" => &["piezo_stage"],
        "MicroScannerPlant" => &["scanner_ch4", "scanner_ch5"],
        _ => &[],
    }
}
