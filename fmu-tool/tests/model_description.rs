//! The committed `modelDescription/<Id>.xml` files are generated from the variable tables
//! (`fmu-tool md modelDescription`); this test fails when one differs from the generated text,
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
    }
}

#[test]
fn no_stray_committed_descriptions() {
    for f in std::fs::read_dir(committed()).expect("modelDescription/ exists") {
        let name = f.expect("dir entry").file_name().to_string_lossy().into_owned();
        if let Some(id) = name.strip_suffix(".xml") {
            assert!(all().any(|(_, e)| e.id == id), "modelDescription/{name} has no FMU in a registry");
        }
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
