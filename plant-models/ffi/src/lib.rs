//! The FMI 2.0 and FMI 3.0 entry points of the plant FMUs in `plant_models::fmus::REGISTRY`.
//! One shared object serves both models and both versions; `fmi2Instantiate` picks the model by
//! its GUID, `fmi3InstantiateCoSimulation` by its instantiation token.
fmu_export::export_fmi2!(plant_models::fmus::REGISTRY);
fmu_export::export_fmi3!(plant_models::fmus::REGISTRY);
