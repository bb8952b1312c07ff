//! The FMI 2.0 entry points of every FMU in `fmu_estimator::fmus::REGISTRY`.
//! One shared object serves all of them: `fmi2Instantiate` picks the model by its GUID.
fmu_export::export_fmi2!(fmu_estimator::fmus::REGISTRY);
