//! The FMI 3.0 `modelDescription.xml` of a model, generated from the same variable table as the
//! FMI 2.0 one ([`crate::fmi2::md`]): one source of truth, two renderings.
//!
//! What differs from the 2.0 rendering, as the 3.0 standard requires:
//! - a variable is an element of its type (`Float64`, `Int32`, `Boolean`, `String`; FMI 2.0's
//!   Real is a C double, its Integer a 32-bit int), with its attributes on it (a String's start
//!   as a `<Start value=…>` child);
//! - value references are unique across all types: a variable's is its index in the table plus
//!   one (the 2.0 layer numbers each type from 0); 0 is the independent variable `time` \[s\]
//!   that 3.0 requires (exactly one, causality `independent`), listed first;
//! - `instantiationToken` instead of `guid`: the same 128-bit interface hash, taken over the 3.0
//!   value references and this generator's version, so the 3.0 token changes with the 3.0
//!   interface and the 2.0 GUID stays what it was;
//! - the model structure lists outputs and initial unknowns by value reference;
//! - the table's array outputs ([`crate::vars::ArrayVar`]: an estimate's full covariance, a
//!   sensor's channels) are Float64 arrays with their `<Dimension start=…>`s, value references
//!   after the scalars' (FMI 2.0 has no arrays; the 2.0 rendering leaves them out);
//! - the co-simulation capabilities name 3.0's flags: no intermediate update, no early return,
//!   no event mode (the estimators sample on the communication grid; SPEC's fixed-step
//!   coupling).
use serde::Serialize;

use crate::fmi2::md::{
    guid_text, interface_hash_with, num, render, DefaultExperimentXml, LogCategoriesXml, UnitDefinitionsXml,
};
use crate::fmi2::model::Model;
use crate::fmi2::vars::{Causality, Kind};

/// Version of the generator; part of the instantiation token.
const GENERATOR_VERSION: &str = "mems-fmi3-layer-1";

/// The value reference of the independent variable `time`.
pub const TIME_VR: u32 = 0;

/// The value reference of table entry `index` in the FMI 3.0 rendering.
#[inline]
pub fn vr_of_index(index: usize) -> u32 {
    index as u32 + 1
}

/// The table entry of an FMI 3.0 value reference (None for `time` or a reference with no
/// variable).
#[inline]
pub fn index_of_vr(vr: u32, len: usize) -> Option<usize> {
    let i = (vr as usize).checked_sub(1)?;
    (i < len).then_some(i)
}

/// The most elements an array output may have (the layer copies them through a stack buffer).
pub const MAX_ARRAY_LEN: usize = 64;

/// The value reference of array output `k` of a table of `n_vars` scalars: after them.
#[inline]
pub fn array_vr(n_vars: usize, k: usize) -> u32 {
    (n_vars + 1 + k) as u32
}

/// The array output of an FMI 3.0 value reference (None if it is not one).
#[inline]
pub fn array_of_vr(vr: u32, n_vars: usize, n_arrays: usize) -> Option<usize> {
    let k = (vr as usize).checked_sub(n_vars + 1)?;
    (k < n_arrays).then_some(k)
}

/// The instantiation token, `{8-4-4-4-12}` hex digits of the 3.0 interface hash.
pub fn instantiation_token<M: Model>() -> String {
    // the array outputs join the hash through the version text (none: the text, and the token,
    // of a table without arrays stay what they were)
    let mut version = GENERATOR_VERSION.to_owned();
    let n = M::variables().len();
    for (k, a) in M::arrays().iter().enumerate() {
        version += &format!(";{}{:?}@{}:{}", a.name, a.dims, array_vr(n, k), a.unit.unwrap_or(""));
    }
    guid_text(interface_hash_with::<M>(&version, |_, i| vr_of_index(i)))
}

#[derive(Serialize)]
#[serde(rename = "fmiModelDescription")]
struct ModelDescriptionXml {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "@modelName")]
    model_name: &'static str,
    #[serde(rename = "@instantiationToken")]
    token: String,
    #[serde(rename = "@description")]
    description: &'static str,
    #[serde(rename = "@generationTool")]
    generation_tool: String,
    #[serde(rename = "@variableNamingConvention")]
    naming: &'static str,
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
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    once_per_process: bool,
    #[serde(rename = "@canGetAndSetFMUState")]
    get_set_state: bool,
    #[serde(rename = "@canSerializeFMUState")]
    serialize_state: bool,
    #[serde(rename = "@providesDirectionalDerivatives")]
    directional_derivatives: bool,
    #[serde(rename = "@providesAdjointDerivatives")]
    adjoint_derivatives: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    variable_step: bool,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    max_output_derivative_order: u32,
    #[serde(rename = "@providesIntermediateUpdate")]
    intermediate_update: bool,
    #[serde(rename = "@mightReturnEarlyFromDoStep")]
    early_return: bool,
    #[serde(rename = "@canReturnEarlyAfterIntermediateUpdate")]
    early_return_after_update: bool,
    #[serde(rename = "@hasEventMode")]
    event_mode: bool,
}

#[derive(Serialize)]
struct ModelVariablesXml {
    #[serde(rename = "$value")]
    vars: Vec<VariableXml>,
}

/// The attributes every variable element carries.
#[derive(Serialize)]
struct CommonXml {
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
}

#[derive(Serialize)]
enum VariableXml {
    Float64 {
        #[serde(flatten)]
        common: CommonXml,
        #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
        unit: Option<&'static str>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<String>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<String>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<String>,
        #[serde(rename = "Dimension", skip_serializing_if = "Vec::is_empty")]
        dims: Vec<DimensionXml>,
    },
    Int32 {
        #[serde(flatten)]
        common: CommonXml,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<String>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<String>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<String>,
    },
    Boolean {
        #[serde(flatten)]
        common: CommonXml,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<String>,
    },
    String {
        #[serde(flatten)]
        common: CommonXml,
        #[serde(rename = "Start", skip_serializing_if = "Option::is_none")]
        start: Option<StringStartXml>,
    },
}

#[derive(Serialize)]
struct DimensionXml {
    #[serde(rename = "@start")]
    start: usize,
}

#[derive(Serialize)]
struct StringStartXml {
    #[serde(rename = "@value")]
    value: String,
}

#[derive(Serialize)]
struct ModelStructureXml {
    #[serde(rename = "Output")]
    outputs: Vec<UnknownXml>,
    #[serde(rename = "InitialUnknown")]
    initial: Vec<UnknownXml>,
}

#[derive(Serialize)]
struct UnknownXml {
    #[serde(rename = "@valueReference")]
    vr: u32,
}

/// The complete FMI 3.0 `modelDescription.xml` of model `M`.
pub fn model_description<M: Model>() -> String {
    let vars = M::variables();
    let mut xml_vars = vec![VariableXml::Float64 {
        common: CommonXml {
            name: "time",
            vr: TIME_VR,
            description: "simulation time",
            causality: "independent",
            variability: "continuous",
            initial: None,
        },
        unit: Some("s"),
        min: None,
        max: None,
        start: None,
        dims: Vec::new(),
    }];
    let mut units: Vec<String> = vec!["s".to_owned()];
    let mut outputs = Vec::new();
    for (i, v) in vars.iter().enumerate() {
        let vr = vr_of_index(i);
        let start = v.has_start();
        let initial = match v.causality {
            Causality::Output => Some("calculated"),
            Causality::Parameter | Causality::Local => Some("exact"),
            Causality::Input => None,
        };
        if v.causality == Causality::Output {
            outputs.push(vr);
        }
        let common = CommonXml {
            name: v.name,
            vr,
            description: v.description,
            causality: v.causality.as_str(),
            variability: v.variability.as_str(),
            initial,
        };
        xml_vars.push(match &v.kind {
            Kind::Real { start: s, unit, min, max, .. } => {
                units.extend(unit.map(str::to_owned));
                VariableXml::Float64 {
                    common,
                    unit: *unit,
                    min: min.map(num),
                    max: max.map(num),
                    start: start.then(|| num(*s)),
                    dims: Vec::new(),
                }
            }
            Kind::Integer { start: s, min, max, .. } => VariableXml::Int32 {
                common,
                min: min.map(|x| x.to_string()),
                max: max.map(|x| x.to_string()),
                start: start.then(|| s.to_string()),
            },
            Kind::Boolean { start: s, .. } => VariableXml::Boolean { common, start: start.then(|| s.to_string()) },
            Kind::String { start: s, .. } => {
                VariableXml::String { common, start: start.then(|| StringStartXml { value: (*s).to_owned() }) }
            }
        });
    }
    // the array outputs, after the scalars
    for (k, a) in M::arrays().iter().enumerate() {
        let vr = array_vr(vars.len(), k);
        outputs.push(vr);
        units.extend(a.unit.map(str::to_owned));
        xml_vars.push(VariableXml::Float64 {
            common: CommonXml {
                name: a.name,
                vr,
                description: a.description,
                causality: "output",
                variability: "continuous",
                initial: Some("calculated"),
            },
            unit: a.unit,
            min: None,
            max: None,
            start: None,
            dims: a.dims.iter().map(|&start| DimensionXml { start }).collect(),
        });
    }
    let md = ModelDescriptionXml {
        fmi_version: "3.0",
        model_name: M::MODEL_IDENTIFIER,
        token: instantiation_token::<M>(),
        description: M::DESCRIPTION,
        generation_tool: format!("fmu-estimator {}", env!("CARGO_PKG_VERSION")),
        naming: "flat",
        co_simulation: CoSimulationXml {
            model_identifier: M::MODEL_IDENTIFIER,
            needs_execution_tool: false,
            once_per_process: false,
            get_set_state: true,
            serialize_state: true,
            directional_derivatives: false,
            adjoint_derivatives: false,
            variable_step: true,
            max_output_derivative_order: 0,
            intermediate_update: false,
            early_return: false,
            early_return_after_update: false,
            event_mode: false,
        },
        units: UnitDefinitionsXml::of(units),
        // the 2.0 layer's categories, their statuses named as 3.0 names them
        log_categories: LogCategoriesXml::of(|d| d.replace("fmi2", "fmi3")),
        default_experiment: DefaultExperimentXml::of::<M>(),
        variables: ModelVariablesXml { vars: xml_vars },
        structure: ModelStructureXml {
            outputs: outputs.iter().map(|&vr| UnknownXml { vr }).collect(),
            initial: outputs.iter().map(|&vr| UnknownXml { vr }).collect(),
        },
    };
    render(&md)
}

/// Writes `<dir>/<Id>.xml`, the FMI 3.0 model description, for every FMU of a registry (the
/// committed copies under `modelDescription/fmi3/`); returns the files written.
pub fn write_descriptions(registry: &[crate::Entry], dir: &std::path::Path) -> Result<Vec<std::path::PathBuf>, String> {
    crate::fmi2::md::write_generated(registry, dir, |e| (e.model_description_fmi3)())
}

/// The FMUs of a registry whose committed FMI 3.0 `<dir>/<Id>.xml` is missing or differs from
/// the text generated from their variable tables (the drift check).
pub fn stale_descriptions(registry: &[crate::Entry], dir: &std::path::Path) -> Vec<String> {
    crate::fmi2::md::stale_generated(registry, dir, |e| (e.model_description_fmi3)())
}
