//! The committed `modelDescription/PiezoStagePlant.xml` and `MicroScannerPlant.xml` are
//! generated from the variable tables (`plant-tool md modelDescription`); this test fails when
//! one differs from the generated text, so the plant interfaces cannot drift from the code.
use std::path::PathBuf;

use fmu_estimator::fmi2::md::stale_descriptions;

use plant_models::fmus::REGISTRY;

#[test]
fn committed_model_descriptions_match_the_tables() {
    let stale = stale_descriptions(REGISTRY, &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../modelDescription"));
    assert!(stale.is_empty(), "plant model descriptions out of date: {stale:?}; regenerate with `cargo run --release -p plant-models --bin plant-tool -- md modelDescription`");
}

#[test]
fn the_catalogue_names_of_spec_3_7_and_3_8_are_there_with_their_causality() {
    let want: [(&str, &[(&str, &str)]); 2] = [
        ("PiezoStagePlant", &[
            ("u_tilt_x", "input"), ("u_tilt_y", "input"), ("u_z", "input"), ("temperature", "input"), ("timestep", "parameter"),
            ("seed", "parameter"), ("theta_x", "output"), ("theta_y", "output"), ("omega_x", "output"), ("omega_y", "output"),
            ("z", "output"), ("v_z", "output"), ("gyro_x", "output"), ("gyro_y", "output"), ("gyro_z", "output"),
        ]),
        ("MicroScannerPlant", &[
            ("v_drive", "input"), ("model", "parameter"), ("theta_start", "parameter"), ("omega_start", "parameter"),
            ("timestep", "parameter"), ("theta", "output"), ("omega", "output"), ("torque", "output"), ("C_drive", "output"),
        ]),
    ];
    for (id, names) in want {
        let e = REGISTRY.iter().find(|e| e.id == id).expect("registered");
        let xml = (e.model_description)();
        for (name, causality) in names {
            let needle = format!("name=\"{name}\" valueReference=");
            let at = xml.find(&needle).unwrap_or_else(|| panic!("{id} has no variable {name}"));
            let line = &xml[at..at + xml[at..].find('>').expect("tag end")];
            assert!(line.contains(&format!("causality=\"{causality}\"")), "{id}.{name}: {line}");
        }
    }
}

#[test]
fn guids_differ_from_each_other() {
    let a = (REGISTRY[0].guid)();
    let b = (REGISTRY[1].guid)();
    assert_ne!(a, b);
    assert_eq!(a.len(), 38);
}
