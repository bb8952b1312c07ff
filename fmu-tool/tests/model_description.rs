//! The committed `modelDescription/<Id>.xml` (FMI 2.0) and `modelDescription/fmi3/<Id>.xml`
//! (FMI 3.0) files are generated from the variable tables (`fmu-tool md modelDescription`);
//! this test fails when one differs from the generated text,
//! so the interface can never drift from the code. Every FMU of every registry of the workspace
//! (`fmu_tool::REGISTRIES`: no list kept by hand).
use std::path::PathBuf;

use fmu_export::fmi2::md::stale_descriptions;
use fmu_tool::{all, REGISTRIES};

fn committed() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../modelDescription")
}

#[test]
fn committed_model_descriptions_match_the_tables() {
    for reg in REGISTRIES {
        let stale = stale_descriptions(reg.entries, &committed());
        assert!(stale.is_empty(), "{}: model descriptions out of date: {stale:?}; regenerate with `cargo run --release -p fmu-tool -- md modelDescription`", reg.crate_name);
        let stale = fmu_export::fmi3::md::stale_descriptions(reg.entries, &committed().join("fmi3"));
        assert!(stale.is_empty(), "{}: FMI 3.0 model descriptions out of date: {stale:?}; regenerate with `cargo run --release -p fmu-tool -- md modelDescription`", reg.crate_name);
    }
}

#[test]
fn no_stray_committed_descriptions() {
    for dir in [committed(), committed().join("fmi3")] {
        for f in std::fs::read_dir(&dir).expect("modelDescription/ and modelDescription/fmi3/ exist") {
            let name = f.expect("dir entry").file_name().to_string_lossy().into_owned();
            if let Some(id) = name.strip_suffix(".xml") {
                assert!(all().any(|(_, e)| e.id == id), "{}/{name} has no FMU in a registry", dir.display());
            }
        }
    }
}

/// (name, value reference, element) of every variable of an FMI 3.0 description, and the value
/// references its model structure lists as outputs.
/// (name, value reference, element, number of `<Dimension>`s) of a variable.
type Var3 = (String, u32, String, usize);

/// The variables of an FMI 3.0 description, and its outputs' value references.
fn fmi3_variables(xml: &str) -> (Vec<Var3>, Vec<u32>) {
    let mut reader = quick_xml::Reader::from_str(xml);
    let (mut vars, mut outputs) = (Vec::new(), Vec::new());
    let mut in_variables = false;
    loop {
        match reader.read_event().expect("well-formed XML") {
            quick_xml::events::Event::Eof => break,
            quick_xml::events::Event::End(t) if t.name().as_ref() == b"ModelVariables" => in_variables = false,
            quick_xml::events::Event::Start(t) | quick_xml::events::Event::Empty(t) => {
                let tag = String::from_utf8_lossy(t.name().as_ref()).into_owned();
                let attr = |key: &[u8]| {
                    t.attributes()
                        .map(|a| a.expect("attribute"))
                        .find(|a| a.key.as_ref() == key)
                        .map(|a| String::from_utf8_lossy(&a.value).into_owned())
                };
                if tag == "ModelVariables" {
                    in_variables = true;
                } else if in_variables && ["Float64", "Int32", "Boolean", "String"].contains(&tag.as_str()) {
                    let vr = attr(b"valueReference").expect("valueReference").parse().expect("integer vr");
                    vars.push((attr(b"name").expect("name"), vr, tag, 0));
                } else if in_variables && tag == "Dimension" {
                    vars.last_mut().expect("a Dimension inside a variable").3 += 1;
                } else if tag == "Output" {
                    outputs.push(attr(b"valueReference").expect("valueReference").parse().expect("integer vr"));
                }
            }
            _ => {}
        }
    }
    (vars, outputs)
}

#[test]
fn fmi3_descriptions_list_the_same_variables_with_unique_value_references() {
    for (_, e) in all() {
        let (v2, v3) = ((e.model_description)(), (e.model_description_fmi3)());
        let (vars, outputs) = fmi3_variables(&v3);
        // the same names in the same order as the 2.0 description, each type's element
        let names2: Vec<String> = v2
            .lines()
            .filter_map(|l| l.trim().strip_prefix("<ScalarVariable name=\""))
            .map(|r| r.split('"').next().expect("name").to_owned())
            .collect();
        // the independent variable first (value reference 0), then the table's variables
        assert_eq!(vars[0], ("time".to_owned(), 0, "Float64".to_owned(), 0), "{}", e.id);
        let names3: Vec<String> = vars[1..=names2.len()].iter().map(|v| v.0.clone()).collect();
        assert_eq!(names3, names2, "{}: FMI 3.0 variables differ from the 2.0 ones", e.id);
        // the scalars are scalars; after them only the array outputs (Float64 with dimensions)
        assert!(vars[..=names2.len()].iter().all(|v| v.3 == 0), "{}", e.id);
        let arrays = &vars[names2.len() + 1..];
        assert!(arrays.iter().all(|v| v.2 == "Float64" && v.3 > 0 && outputs.contains(&v.1)), "{}: {arrays:?}", e.id);
        let vrs: Vec<u32> = vars.iter().map(|v| v.1).collect();
        assert_eq!(vrs, (0..vars.len() as u32).collect::<Vec<_>>(), "{}: FMI 3.0 value references", e.id);
        assert!(
            !outputs.is_empty() && outputs.iter().all(|&vr| vr > 0 && (vr as usize) < vars.len()),
            "{}: outputs {outputs:?}",
            e.id
        );
        assert!(v3.contains("fmiVersion=\"3.0\"") && v3.contains("instantiationToken=\"{"), "{}", e.id);
        assert!(!v3.contains(&(e.guid)()), "{}: the 3.0 token must not be the 2.0 GUID", e.id);
    }
}

#[test]
fn identifiers_are_unique_across_registries() {
    let mut seen = std::collections::HashSet::new();
    for (reg, e) in all() {
        assert!(seen.insert(e.id), "{} is registered twice (again by {})", e.id, reg.crate_name);
    }
}

#[test]
fn guids_are_unique_and_well_formed() {
    let mut seen = std::collections::HashSet::new();
    for (_, e) in all() {
        let g = (e.guid)();
        assert_eq!(g.len(), 38, "{g}");
        assert!(g.starts_with('{') && g.ends_with('}'));
        assert!(seen.insert(g), "duplicate GUID for {}", e.id);
    }
}

#[test]
fn descriptions_parse_and_list_every_variable_once_with_consecutive_value_references() {
    for (_, e) in all() {
        let xml = (e.model_description)();
        let mut reader = quick_xml::Reader::from_str(&xml);
        let mut per_type: std::collections::HashMap<String, Vec<u32>> = Default::default();
        let mut names = std::collections::HashSet::new();
        let mut current: Option<u32> = None;
        loop {
            match reader.read_event().expect("well-formed XML") {
                quick_xml::events::Event::Eof => break,
                quick_xml::events::Event::Start(t) | quick_xml::events::Event::Empty(t) => {
                    let tag = String::from_utf8_lossy(t.name().as_ref()).into_owned();
                    if tag == "ScalarVariable" {
                        for a in t.attributes() {
                            let a = a.expect("attribute");
                            let v = String::from_utf8_lossy(&a.value).into_owned();
                            match a.key.as_ref() {
                                b"name" => assert!(names.insert(v.clone()), "{} lists {v} twice", e.id),
                                b"valueReference" => current = Some(v.parse().expect("integer vr")),
                                _ => {}
                            }
                        }
                    } else if ["Real", "Integer", "Boolean", "String"].contains(&tag.as_str()) {
                        if let Some(vr) = current.take() {
                            per_type.entry(tag).or_default().push(vr);
                        }
                    }
                }
                _ => {}
            }
        }
        for (t, vrs) in per_type {
            let expect: Vec<u32> = (0..vrs.len() as u32).collect();
            assert_eq!(vrs, expect, "{}: {t} value references", e.id);
        }
    }
}
