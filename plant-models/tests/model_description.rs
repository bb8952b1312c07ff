//! The plant FMUs' interfaces: the catalogue names of SPEC §3.7–3.8 with their causality. (The
//! drift of the committed model descriptions is checked for every FMU by fmu-tool's tests.)
use plant_models::fmus::REGISTRY;

#[test]
fn the_catalogue_names_of_spec_3_7_and_3_8_are_there_with_their_causality() {
    let want: [(&str, &[(&str, &str)]); 2] = [
        (
            "PiezoStagePlant",
            &[
                ("u_tilt_x", "input"),
                ("u_tilt_y", "input"),
                ("u_z", "input"),
                ("temperature", "input"),
                ("timestep", "parameter"),
                ("seed", "parameter"),
                ("theta_x", "output"),
                ("theta_y", "output"),
                ("omega_x", "output"),
                ("omega_y", "output"),
                ("z", "output"),
                ("v_z", "output"),
                ("gyro_x", "output"),
                ("gyro_y", "output"),
                ("gyro_z", "output"),
            ],
        ),
        (
            "MicroScannerPlant",
            &[
                ("v_drive", "input"),
                ("model", "parameter"),
                ("theta_start", "parameter"),
                ("omega_start", "parameter"),
                ("timestep", "parameter"),
                ("theta", "output"),
                ("omega", "output"),
                ("torque", "output"),
                ("C_drive", "output"),
            ],
        ),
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
