//! The FMI 2.0 and FMI 3.0 entry points of every FMU in `fmu_estimator::fmus::REGISTRY`.
//! One shared object serves all of them and both versions: `fmi2Instantiate` picks the model by
//! its GUID, `fmi3InstantiateCoSimulation` by its instantiation token.
fmu_export::export_fmi2!(fmu_estimator::fmus::REGISTRY);
fmu_export::export_fmi3!(fmu_estimator::fmus::REGISTRY);
