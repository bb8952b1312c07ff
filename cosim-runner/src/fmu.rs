//! One loaded FMU, FMI 2.0 or FMI 3.0 co-simulation, behind one set of calls: the master
//! ([`crate::master`]) couples [`Fmu`]s and never asks which version it holds.
//!
//! The version is read from the archive's `modelDescription.xml` (`fmiVersion` "2.0" or
//! "3.0"). Both are imported with the `fmi` crate (rust-fmi 0.8.0): 2.0 through
//! `fmi::import::new::<Fmi2Import>`, 3.0 through [`fmi3_import`], which works around one
//! limitation of the crate (below). What differs between the versions is mapped here:
//!
//! | | FMI 2.0 | FMI 3.0 |
//! |---|---|---|
//! | start time | `fmi2SetupExperiment` | an argument of `fmi3EnterInitializationMode` |
//! | types | Real, Integer, Boolean, String | Float64, Int32, Boolean (C `bool`), String |
//! | instantiation | GUID | instantiation token; no event mode, no early return, no intermediate variables |
//! | `DoStep` | status only | status and `eventHandlingNeeded`, `terminateSimulation`, `earlyReturn`, `lastSuccessfulTime` |
//!
//! FMI 3.0's `fmi3DoStep` results: `terminateSimulation = true` or an early return (never
//! allowed here) stops the run with an error naming the component; `eventHandlingNeeded` cannot
//! be acted on (fixed-step co-simulation without event mode: the instance is created with
//! `eventModeUsed = false`, where the FMU must not ask for it) and is an error too.
//!
//! # The `fmi` crate's FMI 3.0 model descriptions
//!
//! fmi-schema 0.8.0 parses `Float32`/`Float64` variables strictly (`strict(unknown_attribute)`)
//! but does not declare the standard's real-variable attributes `quantity`, `unit`,
//! `displayUnit`, `relativeQuantity`, `unbounded` and `nominal` (FMI 3.0
//! `fmi3RealBaseAttributes`/`fmi3RealVariableAttributes`): any FMU whose Float64 has a `unit`,
//! ours included, fails `fmi::import::new` with `UnknownField { name: "FmiFloat64", field:
//! "unit" }`. [`fmi3_import`] extracts the archive as the crate does and gives the crate's
//! parser the model description without those attributes (the FMU on disk is unchanged; the
//! runner uses none of them).
use std::collections::HashMap;
use std::ffi::CString;
use std::io::{Cursor, Read};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as Common2, InstanceCS as Instance2};
use fmi::fmi2::schema::{Causality as Causality2, ScalarVariableElement};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS as Instance3;
use fmi::fmi3::schema::{AbstractVariableTrait, ArrayableVariableTrait, Causality as Causality3, Variable};
use fmi::fmi3::{CoSimulation as _, Common as Common3, Fmi3Error, Fmi3Model as _, Fmi3Res, GetSet as _};
use fmi::traits::FmiImport;
use quick_xml::events::{BytesStart, Event};
use quick_xml::{Reader, Writer};

/// The FMI version of an FMU, from its model description's `fmiVersion`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Version {
    Fmi2,
    Fmi3,
}

impl Version {
    /// The prefix of the version's C functions: `fmi2` or `fmi3`.
    pub fn prefix(self) -> &'static str {
        match self {
            Version::Fmi2 => "fmi2",
            Version::Fmi3 => "fmi3",
        }
    }
}

/// The type of a variable, named as in FMI 2.0 (3.0's Float64, Int32, Boolean, String).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
}

/// Variable name -> (type, value reference).
pub type VarMap = HashMap<String, (VarType, u32)>;

/// The attributes of FMI 3.0 Float32/Float64 variables that fmi-schema 0.8.0 does not declare
/// (and therefore refuses); see the module documentation.
pub const FMI3_FLOAT_ATTRIBUTES_THE_CRATE_REFUSES: [&str; 6] =
    ["quantity", "unit", "displayUnit", "relativeQuantity", "unbounded", "nominal"];

/// Reads `modelDescription.xml` of an FMU archive.
pub fn model_description_xml(fmu: &[u8]) -> Result<String, String> {
    let mut zip = zip::ZipArchive::new(Cursor::new(fmu)).map_err(|e| format!("not an FMU archive: {e}"))?;
    let mut f = zip.by_name("modelDescription.xml").map_err(|e| format!("no modelDescription.xml: {e}"))?;
    let mut xml = String::new();
    f.read_to_string(&mut xml).map_err(|e| format!("modelDescription.xml: {e}"))?;
    Ok(xml)
}

/// The `fmiVersion` of a model description: "2.0" is FMI 2.0, "3.x" FMI 3.0; anything else is
/// refused.
pub fn version_of(xml: &str) -> Result<Version, String> {
    let mut r = Reader::from_str(xml);
    loop {
        match r.read_event().map_err(|e| format!("modelDescription.xml at byte {}: {e}", r.buffer_position()))? {
            Event::Start(e) | Event::Empty(e) if e.local_name().as_ref() == b"fmiModelDescription" => {
                let v = e
                    .try_get_attribute("fmiVersion")
                    .map_err(|err| format!("modelDescription.xml: {err}"))?
                    .ok_or("modelDescription.xml: fmiModelDescription has no fmiVersion")?;
                let v = v.unescape_value().map_err(|err| format!("modelDescription.xml: fmiVersion: {err}"))?;
                return match v.as_ref() {
                    "2.0" => Ok(Version::Fmi2),
                    s if s.starts_with("3.") => Ok(Version::Fmi3),
                    s => Err(format!("fmiVersion {s:?}: the runner imports FMI 2.0 and FMI 3.0 FMUs")),
                };
            }
            Event::Start(e) => {
                return Err(format!(
                    "modelDescription.xml: the root element is {}, not fmiModelDescription",
                    String::from_utf8_lossy(e.local_name().as_ref())
                ))
            }
            Event::Eof => return Err("modelDescription.xml has no fmiModelDescription".into()),
            _ => {}
        }
    }
}

/// `xml` without the attributes of [`FMI3_FLOAT_ATTRIBUTES_THE_CRATE_REFUSES`] on its
/// `Float32`/`Float64` elements; everything else as it was.
pub fn fmi3_description_for_the_crate(xml: &str) -> Result<String, String> {
    let mut r = Reader::from_str(xml);
    let mut w = Writer::new(Vec::with_capacity(xml.len()));
    let strip = |e: &BytesStart| -> Result<Option<BytesStart<'static>>, String> {
        let n = e.local_name();
        if n.as_ref() != b"Float64" && n.as_ref() != b"Float32" {
            return Ok(None);
        }
        let mut out = BytesStart::new(String::from_utf8_lossy(e.name().as_ref()).into_owned());
        for a in e.attributes() {
            let a = a.map_err(|err| format!("modelDescription.xml: {err}"))?;
            let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
            if !FMI3_FLOAT_ATTRIBUTES_THE_CRATE_REFUSES.contains(&key.as_str()) {
                out.push_attribute(a);
            }
        }
        Ok(Some(out))
    };
    loop {
        let ev = r.read_event().map_err(|e| format!("modelDescription.xml at byte {}: {e}", r.buffer_position()))?;
        let ev = match ev {
            Event::Eof => break,
            Event::Start(e) => match strip(&e)? {
                Some(s) => Event::Start(s),
                None => Event::Start(e),
            },
            Event::Empty(e) => match strip(&e)? {
                Some(s) => Event::Empty(s),
                None => Event::Empty(e),
            },
            other => other,
        };
        w.write_event(ev).map_err(|e| format!("modelDescription.xml: {e}"))?;
    }
    String::from_utf8(w.into_inner()).map_err(|e| format!("modelDescription.xml: {e}"))
}

/// Imports an FMI 3.0 FMU with the `fmi` crate: extracted into a temporary folder as
/// `fmi::import::new` does, its model description parsed by the crate without the attributes
/// the crate refuses (module documentation).
pub fn fmi3_import(fmu: &[u8]) -> Result<Fmi3Import, String> {
    let dir =
        tempfile::Builder::new().prefix("cosim-runner-fmi3").tempdir().map_err(|e| format!("temporary folder: {e}"))?;
    let mut zip = zip::ZipArchive::new(Cursor::new(fmu)).map_err(|e| format!("not an FMU archive: {e}"))?;
    zip.extract(dir.path()).map_err(|e| format!("cannot extract: {e}"))?;
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml"))
        .map_err(|e| format!("modelDescription.xml: {e}"))?;
    let xml = fmi3_description_for_the_crate(&xml)?;
    Fmi3Import::new(dir, &xml).map_err(|e| format!("the fmi crate cannot read its model description: {e}"))
}

/// Boxed: the crate's instances carry their bindings, about 1.5 and 2.4 kB of function pointers.
enum Instance {
    V2(Box<Instance2>),
    /// the start time is kept for fmi3EnterInitializationMode
    V3(Box<Instance3>, f64),
}

/// The crate's imports own the extracted archives; they must outlive the instances.
enum Import {
    V2(#[allow(dead_code)] Fmi2Import),
    V3(#[allow(dead_code)] Fmi3Import),
}

/// One instantiated co-simulation FMU of either version.
pub struct Fmu {
    // field order matters: the instance is freed before its extraction is removed
    inst: Instance,
    _import: Import,
    pub version: Version,
    /// every variable but the independent one, by name
    pub vars: VarMap,
}

/// What a failed call returned (its status as the crate reports it), for the caller's message.
pub type Failed = String;

fn ok2(r: Result<Fmi2Res, Fmi2Error>) -> Result<(), Failed> {
    match r {
        Ok(Fmi2Res::OK | Fmi2Res::Warning) => Ok(()),
        Ok(other) => Err(format!("{other:?}")),
        Err(e) => Err(format!("{e:?}")),
    }
}

fn ok3(r: Result<Fmi3Res, Fmi3Error>) -> Result<(), Failed> {
    match r {
        Ok(Fmi3Res::OK | Fmi3Res::Warning) => Ok(()),
        Err(e) => Err(format!("{e:?}")),
    }
}

fn vars2(import: &Fmi2Import) -> VarMap {
    let mut vars = HashMap::new();
    for v in &import.model_description().model_variables.variables {
        let t = match v.elem {
            ScalarVariableElement::Real(_) => VarType::Real,
            ScalarVariableElement::Integer(_) | ScalarVariableElement::Enumeration => VarType::Integer,
            ScalarVariableElement::Boolean(_) => VarType::Boolean,
            ScalarVariableElement::String => VarType::String,
        };
        if v.causality != Causality2::Independent {
            vars.insert(v.name.clone(), (t, v.value_reference));
        }
    }
    vars
}

/// The scalar variables of the four types our FMUs use; others (Float32, the other integer types,
/// Binary, Clock) are not in the map, so a connector or parameter naming one is refused.
fn vars3(import: &Fmi3Import) -> VarMap {
    let mut vars = HashMap::new();
    for v in &import.model_description().model_variables.variables {
        let (t, a): (VarType, &dyn AbstractVariableTrait) = match v {
            // an array output (a covariance, a sensor's channels) is not an SSP connector: the
            // packages connect the scalars, and a name of an array is refused as unknown
            Variable::Float64(x) if !x.dimensions().is_empty() => continue,
            Variable::Float64(x) => (VarType::Real, x),
            Variable::Int32(x) => (VarType::Integer, x),
            Variable::Boolean(x) => (VarType::Boolean, x),
            Variable::String(x) => (VarType::String, x),
            _ => continue,
        };
        if a.causality() != Causality3::Independent {
            vars.insert(a.name().to_owned(), (t, a.value_reference()));
        }
    }
    vars
}

impl Fmu {
    /// Imports the FMU archive `bytes` (`source` names it in messages) and instantiates it for
    /// co-simulation as `name`, logging off.
    pub fn load(name: &str, source: &str, bytes: &[u8]) -> Result<Fmu, String> {
        let xml = model_description_xml(bytes).map_err(|e| format!("{name}: {source}: {e}"))?;
        let version = version_of(&xml).map_err(|e| format!("{name}: {source}: {e}"))?;
        match version {
            Version::Fmi2 => {
                let import: Fmi2Import = fmi::import::new(Cursor::new(bytes.to_vec()))
                    .map_err(|e| format!("{name}: cannot import {source}: {e}"))?;
                if import.model_description().co_simulation.is_none() {
                    return Err(format!("{name}: {source} is not a co-simulation FMU"));
                }
                let vars = vars2(&import);
                let inst = import
                    .instantiate_cs(name, false, false)
                    .map_err(|e| format!("{name}: fmi2Instantiate of {source} failed: {e}"))?;
                Ok(Fmu { inst: Instance::V2(Box::new(inst)), _import: Import::V2(import), version, vars })
            }
            Version::Fmi3 => {
                let import =
                    fmi3_import(bytes).map_err(|e| format!("{name}: cannot import {source} (FMI 3.0): {e}"))?;
                if import.model_description().co_simulation.is_none() {
                    return Err(format!("{name}: {source} is not a co-simulation FMU"));
                }
                let vars = vars3(&import);
                let inst = import.instantiate_cs(name, false, false, false, false, &[]).map_err(|e| {
                    let why = match e {
                        fmi::Error::Instantiation => " (the FMU returned NULL; its log above names the cause)",
                        _ => "",
                    };
                    format!("{name}: fmi3InstantiateCoSimulation of {source} failed: {e}{why}")
                })?;
                Ok(Fmu { inst: Instance::V3(Box::new(inst), 0.0), _import: Import::V3(import), version, vars })
            }
        }
    }

    /// The version's name of the C function `f`, named as in FMI 2.0 ("DoStep" -> "fmi2DoStep"
    /// / "fmi3DoStep"; "GetReal" -> "fmi3GetFloat64").
    pub fn function(&self, f: &str) -> String {
        let f = match (self.version, f) {
            (Version::Fmi3, "GetReal") => "GetFloat64",
            (Version::Fmi3, "SetReal") => "SetFloat64",
            (Version::Fmi3, "SetInteger") => "SetInt32",
            _ => f,
        };
        format!("{}{f}", self.version.prefix())
    }

    /// FMI 2.0: fmi2SetupExperiment(no tolerance, t0, no stop time); FMI 3.0: `t0` is kept for
    /// fmi3EnterInitializationMode.
    pub fn setup_experiment(&mut self, t0: f64) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => ok2(Common2::setup_experiment(&mut **i, None, t0, None)),
            Instance::V3(_, start) => {
                *start = t0;
                Ok(())
            }
        }
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => ok2(Common2::enter_initialization_mode(&mut **i)),
            Instance::V3(i, start) => ok3(Common3::enter_initialization_mode(&mut **i, None, *start, None)),
        }
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => ok2(Common2::exit_initialization_mode(&mut **i)),
            Instance::V3(i, _) => ok3(Common3::exit_initialization_mode(&mut **i)),
        }
    }

    pub fn terminate(&mut self) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => ok2(Common2::terminate(&mut **i)),
            Instance::V3(i, _) => ok3(Common3::terminate(&mut **i)),
        }
    }

    #[inline]
    pub fn set_real(&mut self, vr: &[u32], x: &[f64]) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => ok2(i.set_real(vr, x)),
            Instance::V3(i, _) => ok3(i.set_float64(vr, x)),
        }
    }

    #[inline]
    pub fn get_real(&mut self, vr: &[u32], x: &mut [f64]) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => ok2(i.get_real(vr, x)),
            Instance::V3(i, _) => ok3(i.get_float64(vr, x)),
        }
    }

    pub fn set_integer(&mut self, vr: &[u32], x: &[i32]) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => ok2(i.set_integer(vr, x)),
            Instance::V3(i, _) => ok3(i.set_int32(vr, x)),
        }
    }

    pub fn set_boolean(&mut self, vr: &[u32], x: &[bool]) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => {
                let v: Vec<i32> = x.iter().map(|&b| b as i32).collect();
                ok2(i.set_boolean(vr, &v))
            }
            Instance::V3(i, _) => ok3(i.set_boolean(vr, x)),
        }
    }

    pub fn set_string(&mut self, vr: &[u32], x: &[CString]) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => i.set_string(vr, x).map_err(|e| format!("{e:?}")),
            Instance::V3(i, _) => i.set_string(vr, x).map_err(|e| format!("{e:?}")),
        }
    }

    /// One communication step `[t, t + h]`, no FMU state set before `t` afterwards.
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), Failed> {
        match &mut self.inst {
            Instance::V2(i) => ok2(i.do_step(t, h, true)),
            Instance::V3(i, _) => {
                let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
                ok3(i.do_step(t, h, true, &mut event, &mut terminate, &mut early, &mut last))?;
                if terminate {
                    Err("OK with terminateSimulation = true: the FMU asks to end the simulation".into())
                } else if early {
                    Err(format!(
                        "OK with earlyReturn = true at lastSuccessfulTime = {last:?} (early return is not allowed)"
                    ))
                } else if event {
                    Err("OK with eventHandlingNeeded = true, but the runner uses no event mode".into())
                } else {
                    Ok(())
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_version() {
        let v2 = r#"<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="x"/>"#;
        let v3 = r#"<?xml version="1.0"?><!-- c --><fmiModelDescription fmiVersion="3.0" modelName="x"></fmiModelDescription>"#;
        assert_eq!(version_of(v2), Ok(Version::Fmi2));
        assert_eq!(version_of(v3), Ok(Version::Fmi3));
        assert!(version_of(&v2.replace("2.0", "1.0")).expect_err("1.0").contains("\"1.0\""));
        assert!(version_of("<other/>").is_err());
    }

    #[test]
    fn strips_only_the_refused_attributes_of_float_variables() {
        let xml = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="t">
  <UnitDefinitions><Unit name="V"/></UnitDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="x" valueReference="1" causality="output" unit="V" nominal="2" quantity="Voltage" description="a &amp; b"/>
    <Int32 name="n" valueReference="2" causality="parameter" variability="fixed" start="3"/>
    <String name="s" valueReference="3" causality="parameter" variability="fixed"><Start value="unit"/></String>
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/></ModelStructure>
</fmiModelDescription>"#;
        let out = fmi3_description_for_the_crate(xml).expect("rewrite");
        assert!(!out.contains("unit=\"V\"") && !out.contains("nominal") && !out.contains("quantity"), "{out}");
        assert!(out.contains("<Unit name=\"V\"/>") && out.contains("<Start value=\"unit\"/>"), "{out}");
        assert!(out.contains("description=\"a &amp; b\""), "{out}");
        assert_eq!(out, xml.replace(" unit=\"s\"", "").replace(" unit=\"V\" nominal=\"2\" quantity=\"Voltage\"", ""));
        use fmi::schema::traits::FmiModelDescription;
        assert!(fmi::fmi3::schema::Fmi3ModelDescription::deserialize(xml).is_err(), "the crate still refuses `unit`");
        let md = fmi::fmi3::schema::Fmi3ModelDescription::deserialize(&out).expect("the crate reads the rewrite");
        assert_eq!(md.model_variables.len(), 4);
    }
}
