//! The FMI 2.0 entry points of the plant FMUs in `plant_models::fmus::REGISTRY`. One shared
//! object serves both; `fmi2Instantiate` picks the model by its GUID.
fmu_export::export_fmi2!(plant_models::fmus::REGISTRY);
