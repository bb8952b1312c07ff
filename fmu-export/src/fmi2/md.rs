//! `modelDescription.xml` and the GUID, generated from the variable table (serde + quick-xml).
use serde::Serialize;

use super::model::Model;
use super::vars::{BaseType, Causality, Kind, VrMap};

/// Version of the generator; part of the interface hash, so a change of the layer's conventions
/// changes every GUID.
const GENERATOR_VERSION: &str = "mems-fmi2-layer-1";

/// Log categories every FMU declares.
pub const LOG_CATEGORIES: [(&str, &str); 4] = [
    ("logStatusWarning", "Warnings (fmi2Warning)"),
    ("logStatusError", "Errors (fmi2Error): wrong call sequence, invalid arguments, refused values"),
    ("logStatusFatal", "Fatal errors (fmi2Fatal): internal failures; the instance can only be freed"),
    ("logAll", "Everything, including a trace of the calls"),
];

/// 128-bit FNV-1a over the interface: identifier, and every variable's name, type, value
/// reference, causality, variability and unit (start values and descriptions are not part of
/// the interface).
pub fn interface_hash<M: Model>() -> u128 {
    let map = VrMap::new(M::variables());
    interface_hash_with::<M>(GENERATOR_VERSION, |t, i| map.vr_of(t, i))
}

/// [`interface_hash`] for a layer `version` and its value references `vr(type, index)` (the
/// FMI 3.0 layer's are the table's indices: [`crate::fmi3::md`]).
pub(crate) fn interface_hash_with<M: Model>(version: &str, vr: impl Fn(BaseType, usize) -> u32) -> u128 {
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    let mut h: u128 = 0x6c62272e07bb014262b821756295c58d;
    let mut eat = |s: &str| {
        for b in s.bytes().chain(std::iter::once(0u8)) {
            h ^= b as u128;
            h = h.wrapping_mul(PRIME);
        }
    };
    eat(version);
    eat(M::MODEL_IDENTIFIER);
    let vars = M::variables();
    for (i, v) in vars.iter().enumerate() {
        let t = v.base_type();
        eat(v.name);
        eat(t.as_str());
        eat(&vr(t, i).to_string());
        eat(v.causality.as_str());
        eat(v.variability.as_str());
        if let Kind::Real { unit: Some(u), .. } = v.kind {
            eat(u);
        }
    }
    h
}

/// The GUID, `{8-4-4-4-12}` hex digits of the interface hash.
pub fn guid<M: Model>() -> String {
    guid_text(interface_hash::<M>())
}

/// `{8-4-4-4-12}` hex digits of a 128-bit hash.
pub(crate) fn guid_text(h: u128) -> String {
    let x = format!("{h:032x}");
    format!("{{{}-{}-{}-{}-{}}}", &x[0..8], &x[8..12], &x[12..16], &x[16..20], &x[20..32])
}

#[derive(Serialize)]
#[serde(rename = "fmiModelDescription")]
struct ModelDescriptionXml {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "@modelName")]
    model_name: &'static str,
    #[serde(rename = "@guid")]
    guid: String,
    #[serde(rename = "@description")]
    description: &'static str,
    #[serde(rename = "@generationTool")]
    generation_tool: String,
    #[serde(rename = "@variableNamingConvention")]
    naming: &'static str,
    #[serde(rename = "@numberOfEventIndicators")]
    event_indicators: u32,
    #[serde(rename = "CoSimulation")]
    co_simulation: CoSimulationXml,
    #[serde(rename = "UnitDefinitions", skip_serializing_if = "UnitDefinitionsXml::is_empty")]
    units: UnitDefinitionsXml,
    #[serde(rename = "LogCategories")]
    log_categories: LogCategoriesXml,
    #[serde(rename = "DefaultExperiment", skip_serializing_if = "Option::is_none")]
    default_experiment: Option<DefaultExperimentXml>,
    #[serde(rename = "ModelVariables")]
    variables: ModelVariablesXml,
    #[serde(rename = "ModelStructure")]
    structure: ModelStructureXml,
}

#[derive(Serialize)]
struct CoSimulationXml {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'static str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    variable_step: bool,
    #[serde(rename = "@canInterpolateInputs")]
    interpolate_inputs: bool,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    max_output_derivative_order: u32,
    #[serde(rename = "@canRunAsynchronuously")]
    asynchronous: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions")]
    no_memory_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate")]
    get_set_state: bool,
    #[serde(rename = "@canSerializeFMUstate")]
    serialize_state: bool,
    #[serde(rename = "@providesDirectionalDerivative")]
    directional_derivative: bool,
}

// ---- the pieces both versions' descriptions share (crate::fmi3::md uses them) ----------------

#[derive(Serialize)]
pub(crate) struct UnitDefinitionsXml {
    #[serde(rename = "Unit")]
    units: Vec<UnitXml>,
}
impl UnitDefinitionsXml {
    /// The unit definitions of these unit names: each once, sorted.
    pub(crate) fn of(mut names: Vec<String>) -> Self {
        names.sort();
        names.dedup();
        UnitDefinitionsXml { units: names.into_iter().map(|name| UnitXml { name }).collect() }
    }
    pub(crate) fn is_empty(&self) -> bool {
        self.units.is_empty()
    }
}

#[derive(Serialize)]
struct UnitXml {
    #[serde(rename = "@name")]
    name: String,
}

#[derive(Serialize)]
pub(crate) struct LogCategoriesXml {
    #[serde(rename = "Category")]
    categories: Vec<CategoryXml>,
}
impl LogCategoriesXml {
    /// [`LOG_CATEGORIES`], each description as `describe` renders it for the version.
    pub(crate) fn of(describe: impl Fn(&str) -> String) -> Self {
        LogCategoriesXml {
            categories: LOG_CATEGORIES
                .iter()
                .map(|&(name, description)| CategoryXml { name, description: describe(description) })
                .collect(),
        }
    }
}

#[derive(Serialize)]
struct CategoryXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@description")]
    description: String,
}

#[derive(Serialize)]
pub(crate) struct DefaultExperimentXml {
    #[serde(rename = "@startTime")]
    start: String,
    #[serde(rename = "@stopTime")]
    stop: String,
    #[serde(rename = "@stepSize")]
    step: String,
}
impl DefaultExperimentXml {
    pub(crate) fn of<M: Model>() -> Option<Self> {
        M::DEFAULT_EXPERIMENT.map(|d| DefaultExperimentXml {
            start: num(d.start_time),
            stop: num(d.stop_time),
            step: num(d.step_size),
        })
    }
}

/// The text of a model description: the XML declaration and `md` serialised, indented by two.
pub(crate) fn render(md: &impl Serialize) -> String {
    let mut body = String::new();
    let mut ser = quick_xml::se::Serializer::new(&mut body);
    ser.indent(' ', 2);
    // Serialising plain structs of strings and numbers cannot fail; if it ever did, the
    // generator (a build-time tool) reports it in the text and the drift test fails.
    if let Err(e) = md.serialize(ser) {
        return format!("<!-- model description generation failed: {e} -->\n");
    }
    format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n")
}

#[derive(Serialize)]
struct ModelVariablesXml {
    #[serde(rename = "ScalarVariable")]
    vars: Vec<ScalarVariableXml>,
}

#[derive(Serialize)]
struct ScalarVariableXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@valueReference")]
    vr: u32,
    #[serde(rename = "@description")]
    description: &'static str,
    #[serde(rename = "@causality")]
    causality: &'static str,
    #[serde(rename = "@variability")]
    variability: &'static str,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    initial: Option<&'static str>,
    #[serde(rename = "Real", skip_serializing_if = "Option::is_none")]
    real: Option<RealXml>,
    #[serde(rename = "Integer", skip_serializing_if = "Option::is_none")]
    integer: Option<IntegerXml>,
    #[serde(rename = "Boolean", skip_serializing_if = "Option::is_none")]
    boolean: Option<StartXml>,
    #[serde(rename = "String", skip_serializing_if = "Option::is_none")]
    string: Option<StartXml>,
}

#[derive(Serialize)]
struct RealXml {
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<String>,
    #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
    unit: Option<&'static str>,
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    min: Option<String>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    max: Option<String>,
}

#[derive(Serialize)]
struct IntegerXml {
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<String>,
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    min: Option<String>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    max: Option<String>,
}

#[derive(Serialize)]
struct StartXml {
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<String>,
}

#[derive(Serialize)]
struct ModelStructureXml {
    #[serde(rename = "Outputs")]
    outputs: UnknownsXml,
    #[serde(rename = "InitialUnknowns")]
    initial: UnknownsXml,
}

#[derive(Serialize)]
struct UnknownsXml {
    #[serde(rename = "Unknown")]
    unknowns: Vec<UnknownXml>,
}

#[derive(Serialize)]
struct UnknownXml {
    #[serde(rename = "@index")]
    index: usize,
}

/// Shortest text that parses back to the same f64 (Rust's `{:?}` is round-trip exact).
pub(crate) fn num(x: f64) -> String {
    let s = format!("{x:?}");
    s.strip_suffix(".0").map(str::to_owned).unwrap_or(s)
}

/// The complete `modelDescription.xml` of model `M`.
pub fn model_description<M: Model>() -> String {
    let vars = M::variables();
    let map = VrMap::new(vars);
    let mut units: Vec<String> = Vec::new();
    let mut xml_vars = Vec::new();
    let mut outputs = Vec::new();
    for (i, v) in vars.iter().enumerate() {
        let t = v.base_type();
        let start = v.has_start();
        let initial = match v.causality {
            Causality::Output => Some("calculated"),
            Causality::Parameter => Some("exact"),
            Causality::Local => Some("exact"),
            Causality::Input => None,
        };
        if v.causality == Causality::Output {
            outputs.push(UnknownXml { index: i + 1 });
        }
        let mut sv = ScalarVariableXml {
            name: v.name,
            vr: map.vr_of(t, i),
            description: v.description,
            causality: v.causality.as_str(),
            variability: v.variability.as_str(),
            initial,
            real: None,
            integer: None,
            boolean: None,
            string: None,
        };
        match &v.kind {
            Kind::Real { start: s, unit, min, max, .. } => {
                units.extend(unit.map(str::to_owned));
                sv.real =
                    Some(RealXml { start: start.then(|| num(*s)), unit: *unit, min: min.map(num), max: max.map(num) });
            }
            Kind::Integer { start: s, min, max, .. } => {
                sv.integer = Some(IntegerXml {
                    start: start.then(|| s.to_string()),
                    min: min.map(|x| x.to_string()),
                    max: max.map(|x| x.to_string()),
                })
            }
            Kind::Boolean { start: s, .. } => sv.boolean = Some(StartXml { start: start.then(|| s.to_string()) }),
            Kind::String { start: s, .. } => sv.string = Some(StartXml { start: start.then(|| (*s).to_owned()) }),
        }
        xml_vars.push(sv);
    }
    let initial = outputs.iter().map(|u| UnknownXml { index: u.index }).collect();
    let md = ModelDescriptionXml {
        fmi_version: "2.0",
        model_name: M::MODEL_IDENTIFIER,
        guid: guid::<M>(),
        description: M::DESCRIPTION,
        generation_tool: format!("fmu-estimator {}", env!("CARGO_PKG_VERSION")),
        naming: "flat",
        event_indicators: 0,
        co_simulation: CoSimulationXml {
            model_identifier: M::MODEL_IDENTIFIER,
            needs_execution_tool: false,
            variable_step: true,
            interpolate_inputs: false,
            max_output_derivative_order: 0,
            asynchronous: false,
            once_per_process: false,
            no_memory_functions: true,
            get_set_state: true,
            serialize_state: true,
            directional_derivative: false,
        },
        units: UnitDefinitionsXml::of(units),
        log_categories: LogCategoriesXml::of(str::to_owned),
        default_experiment: DefaultExperimentXml::of::<M>(),
        variables: ModelVariablesXml { vars: xml_vars },
        structure: ModelStructureXml {
            outputs: UnknownsXml { unknowns: outputs },
            initial: UnknownsXml { unknowns: initial },
        },
    };
    render(&md)
}

/// Writes `<dir>/<Id>.xml` for every FMU of a registry (the committed copies under
/// `modelDescription/`); returns the files written.
pub fn write_descriptions(registry: &[super::Entry], dir: &std::path::Path) -> Result<Vec<std::path::PathBuf>, String> {
    write_generated(registry, dir, |e| (e.model_description)())
}

/// Writes `<dir>/<Id>.xml` = `text(entry)` for every FMU of a registry.
pub(crate) fn write_generated(
    registry: &[super::Entry],
    dir: &std::path::Path,
    text: impl Fn(&super::Entry) -> String,
) -> Result<Vec<std::path::PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    for e in registry {
        let p = dir.join(format!("{}.xml", e.id));
        std::fs::write(&p, text(e)).map_err(|err| format!("{}: {err}", p.display()))?;
        written.push(p);
    }
    Ok(written)
}

/// The FMUs of a registry whose committed `<dir>/<Id>.xml` is missing or differs from the text
/// generated from their variable tables (the drift check), with the reason.
pub fn stale_descriptions(registry: &[super::Entry], dir: &std::path::Path) -> Vec<String> {
    stale_generated(registry, dir, |e| (e.model_description)())
}

/// The FMUs of a registry whose `<dir>/<Id>.xml` is missing or differs from `text(entry)`.
pub(crate) fn stale_generated(
    registry: &[super::Entry],
    dir: &std::path::Path,
    text: impl Fn(&super::Entry) -> String,
) -> Vec<String> {
    registry
        .iter()
        .filter_map(|e| match std::fs::read_to_string(dir.join(format!("{}.xml", e.id))) {
            Ok(t) if t == text(e) => None,
            Ok(_) => Some(format!("{} differs", e.id)),
            Err(err) => Some(format!("{} missing ({err})", e.id)),
        })
        .collect()
}
