//! What an FMU provides to the layer: a model struct with a variable table and four calls.
use std::any::Any;
use std::path::PathBuf;

use bincode::Options;
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::core::{self as core_state, CoreSnapshot};
use super::vars::{ArrayVar, BaseType, Causality, Kind, Var, Variability, VrMap};

/// What `fmi2Instantiate` passes on to a model.
#[derive(Clone, Debug)]
pub struct Context {
    pub instance_name: String,
    /// The FMU's `resources/` folder, decoded from the `fmuResourceLocation` URI (if given).
    pub resource_dir: Option<PathBuf>,
}

/// `DefaultExperiment` of the model description.
#[derive(Clone, Copy, Debug)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub step_size: f64,
}

/// What the layer knows of a serialized FMU state it is about to accept (its core part).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateInfo {
    /// The instance time of the state \[s\] (start + n·h of its clock): the time the next
    /// `fmi2DoStep` must start from.
    pub time: f64,
    /// The start time of the experiment \[s\] (`fmi2SetupExperiment`).
    pub start: f64,
    /// The state was saved in the Error state (an output had become non-finite).
    pub error: bool,
}

/// An FMU's model. Its state is the struct (deep-copied by `Clone`, serialised by serde), so
/// FMU states, reset and serialisation come for free; the layer owns time and the call sequence.
///
/// Contract: `do_step` validates before it changes anything, so an `Err` leaves the model as it
/// was; outputs are finite after `calculate` and `do_step`; the work of one `do_step` is bounded
/// by `h` and the model's own rates, whatever its inputs, parameters or restored state.
///
/// Serialized FMU states are untrusted input (anyone can write a header and a checksum). The
/// layer accepts one in three stages, and only then hands it to `fmi2SetFMUstate`:
/// 1. every variable of the table is checked: Reals finite (outputs too, unless the state was
///    saved in the Error state), parameters and inputs within their `min`/`max`, Integers in
///    range — as if they had been set;
/// 2. a state from before initialisation is rebuilt from this instance's pristine model with
///    the state's parameter and input values (nothing else of it is used); a later one is
///    checked against `fresh`, the same rebuild initialised ([`Model::initialize`]);
/// 3. [`Model::accept_state`] checks the rest.
pub trait Model: Clone + Send + Serialize + DeserializeOwned + 'static {
    /// `modelIdentifier`, also the name of the shared object inside the FMU.
    const MODEL_IDENTIFIER: &'static str;
    /// One-line description for the model description.
    const DESCRIPTION: &'static str;
    /// The FMU's documentation (Markdown: purpose, equations, parameters and their sources),
    /// kept in a file beside its code (`include_str!("<file>.md")`); packaging makes it the
    /// FMU's `documentation/index.html`. Its first line is `# <Id> (<role>)`.
    const DOCUMENTATION: &'static str;
    /// The suggested experiment.
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> = None;

    /// The variable table (the one source of truth of the interface).
    fn variables() -> &'static [Var<Self>];
    /// The FMI 3.0 array outputs, part of the same table (FMI 2.0 has no arrays: its interface
    /// is [`Model::variables`] alone); their 3.0 value references follow the scalars'. None by
    /// default; `fmu_export::array_table!` declares them.
    fn arrays() -> &'static [ArrayVar<Self>] {
        &[]
    }
    /// A new model at instantiation; the layer then applies every start value of the table.
    fn new(ctx: &Context) -> Result<Self, String>;
    /// `fmi2ExitInitializationMode`: check the parameters, derive what depends on them.
    /// An `Err` names the offending variable and value; the instance stays in initialisation
    /// mode so the importer can correct it.
    fn initialize(&mut self) -> Result<(), String>;
    /// Bring outputs up to date with the current inputs without advancing time
    /// (direct feedthrough). An `Err` (inputs outside the model's domain, named with their
    /// values) must leave the previous outputs in place. The default does nothing.
    fn calculate(&mut self) -> Result<(), String> {
        Ok(())
    }
    /// The sample period of a sampled model: communication steps must be integer multiples.
    fn sample_time(&self) -> Option<f64> {
        None
    }
    /// Advance from `t` to `t + h`; `n_samples` is `h / Ts` for a sampled model, else 1.
    fn do_step(&mut self, t: f64, h: f64, n_samples: u64) -> Result<(), String>;
    /// Accepts a model decoded from a serialized FMU state saved after initialisation, or
    /// refuses it with a message saying what is wrong. `self` is what the bytes decoded to (its
    /// variables already checked, see above); `fresh` is this instance's model with the state's
    /// parameter and input values, just initialised. Everything that follows from the
    /// parameters alone (designs, discretisations, sizes, loaded devices) must equal `fresh`'s;
    /// what evolves (filter states, buffers, indices, counters, the time a model keeps) must be
    /// finite, in range and consistent with itself and with `info.time`; what belongs to the
    /// instance rather than the state (its resource folder) is taken from `fresh`. An `Err`
    /// leaves the instance as it was.
    fn accept_state(&mut self, fresh: &Self, info: &StateInfo) -> Result<(), String>;
    /// A warning the last `do_step` raised, taken once: the layer logs it (category
    /// `logStatusWarning`, prefixed with the function) and the step still returns fmi2OK. The
    /// default has none.
    fn take_warning(&mut self) -> Option<String> {
        None
    }
}

/// When a set happens, for the variability rules of FMI 2.0 (section 4.2.4 / 2.2.7).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Instantiated or initialisation mode: parameters and inputs may be set.
    Setup,
    /// Between steps: inputs and tunable parameters only.
    Running,
}

/// The type-erased model, as the layer sees it. Implemented once, for [`Adapter`].
pub trait Slave: Send {
    fn identifier(&self) -> &'static str;
    fn interface_hash(&self) -> u64;
    fn count(&self, t: BaseType) -> usize;
    /// The variable behind an FMI 3.0 value reference ([`crate::fmi3::md::index_of_vr`]): its
    /// type, its FMI 2.0 value reference (what the calls below take) and its name.
    fn fmi3_ref(&self, vr: u32) -> Option<(BaseType, u32, &'static str)>;
    /// The FMI 3.0 array output of a value reference: (its index, its length, its name).
    fn fmi3_array(&self, vr: u32) -> Option<(usize, usize, &'static str)>;
    /// Writes array output `k`'s elements (row-major) into `out` (its length).
    fn get_array(&self, k: usize, out: &mut [f64]);
    fn set_real(&mut self, phase: Phase, vr: &[u32], v: &[f64]) -> Result<(), String>;
    fn set_integer(&mut self, phase: Phase, vr: &[u32], v: &[i32]) -> Result<(), String>;
    /// FMI Booleans: any non-zero integer is true.
    fn set_boolean(&mut self, phase: Phase, vr: &[u32], v: &[i32]) -> Result<(), String>;
    fn set_string(&mut self, phase: Phase, vr: &[u32], v: &[&str]) -> Result<(), String>;
    fn get_real(&self, vr: &[u32], out: &mut [f64]) -> Result<(), String>;
    fn get_integer(&self, vr: &[u32], out: &mut [i32]) -> Result<(), String>;
    fn get_boolean(&self, vr: &[u32], out: &mut [bool]) -> Result<(), String>;
    fn get_string(&self, vr: &[u32], out: &mut Vec<String>) -> Result<(), String>;
    fn initialize(&mut self) -> Result<(), String>;
    fn calculate(&mut self) -> Result<(), String>;
    fn sample_time(&self) -> Option<f64>;
    fn do_step(&mut self, t: f64, h: f64, n: u64) -> Result<(), String>;
    /// First output that is not finite, if any.
    fn nonfinite_output(&self) -> Option<(&'static str, f64)>;
    fn reset(&mut self);
    fn save(&self) -> Box<dyn Any + Send>;
    fn restore(&mut self, state: &(dyn Any + Send)) -> bool;
    fn encode(&self, state: &(dyn Any + Send), core: &CoreSnapshot) -> Result<Vec<u8>, String>;
    /// Decodes and accepts a serialized payload (untrusted bytes): the core snapshot and a
    /// model checked as [`Model`] describes.
    fn decode(&self, bytes: &[u8]) -> Result<(CoreSnapshot, Box<dyn Any + Send>), String>;
    /// [`Model::take_warning`].
    fn take_warning(&mut self) -> Option<String>;
}

/// Couples a [`Model`] to the layer: variable access by value reference with the checks of the
/// standard, and state handling.
pub struct Adapter<M: Model> {
    model: M,
    pristine: M,
    map: VrMap,
    /// the FMI 2.0 value reference of each table entry
    vr2: Vec<u32>,
    hash: u64,
    /// every Real output, for the finiteness check after each step
    outputs: Vec<RealOutput<M>>,
}

/// (name, getter) of a Real output.
type RealOutput<M> = (&'static str, fn(&M) -> f64);

impl<M: Model> Adapter<M> {
    pub fn create(ctx: &Context) -> Result<Box<dyn Slave>, String> {
        let vars = M::variables();
        if let Some(a) = M::arrays().iter().find(|a| a.is_empty() || a.len() > crate::fmi3::md::MAX_ARRAY_LEN) {
            return Err(format!(
                "array output {} has {} elements: 1 to {} are supported",
                a.name,
                a.len(),
                crate::fmi3::md::MAX_ARRAY_LEN
            ));
        }
        let mut model = M::new(ctx)?;
        for v in vars {
            v.apply_start(&mut model);
        }
        let outputs = vars
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .filter_map(|v| match v.kind {
                Kind::Real { get, .. } => Some((v.name, get)),
                _ => None,
            })
            .collect();
        Ok(Box::new(Adapter {
            pristine: model.clone(),
            model,
            map: VrMap::new(vars),
            vr2: {
                let map = VrMap::new(vars);
                vars.iter().enumerate().map(|(i, v)| map.vr_of(v.base_type(), i)).collect()
            },
            hash: super::md::interface_hash::<M>() as u64,
            outputs,
        }))
    }

    fn lookup(&self, t: BaseType, vr: u32) -> Result<&'static Var<M>, String> {
        let idx = self.map.of(t);
        match idx.get(vr as usize) {
            Some(&i) => Ok(&M::variables()[i]),
            None => Err(format!(
                "unknown value reference {vr} for type {} ({} has {} {} variables, value references 0..{})",
                t.as_str(),
                M::MODEL_IDENTIFIER,
                idx.len(),
                t.as_str(),
                idx.len().saturating_sub(1)
            )),
        }
    }

    fn settable(&self, t: BaseType, vr: u32, phase: Phase) -> Result<&'static Var<M>, String> {
        let v = self.lookup(t, vr)?;
        match (v.causality, v.variability, phase) {
            (Causality::Output, ..) | (Causality::Local, ..) => Err(format!(
                "variable {} is {} {}: it cannot be set",
                v.name,
                if v.causality == Causality::Output { "an" } else { "a" },
                v.causality.as_str()
            )),
            (Causality::Parameter, Variability::Fixed, Phase::Running) => Err(format!(
                "variable {} is a fixed parameter: it can be set only before ExitInitializationMode",
                v.name
            )),
            _ => Ok(v),
        }
    }
}

macro_rules! setter {
    ($fn:ident, $ty:ty, $bt:expr, $variant:ident, $check:expr, $conv:expr) => {
        fn $fn(&mut self, phase: Phase, vr: &[u32], v: &[$ty]) -> Result<(), String> {
            // validate everything first: a rejected call changes nothing
            for (r, x) in vr.iter().zip(v) {
                let var = self.settable($bt, *r, phase)?;
                let check: fn(&Var<M>, &$ty) -> Result<(), String> = $check;
                check(var, x)?;
            }
            for (r, x) in vr.iter().zip(v) {
                if let Kind::$variant { set, .. } = &self.lookup($bt, *r)?.kind {
                    let conv: fn(&$ty) -> _ = $conv;
                    set(&mut self.model, conv(x));
                }
            }
            Ok(())
        }
    };
}

macro_rules! getter {
    ($fn:ident, $ty:ty, $bt:expr, $variant:ident) => {
        fn $fn(&self, vr: &[u32], out: &mut [$ty]) -> Result<(), String> {
            for (r, o) in vr.iter().zip(out.iter_mut()) {
                if let Kind::$variant { get, .. } = &self.lookup($bt, *r)?.kind {
                    *o = get(&self.model);
                }
            }
            Ok(())
        }
    };
}

fn check_real<M>(v: &Var<M>, x: &f64) -> Result<(), String> {
    if !x.is_finite() {
        return Err(format!("variable {} cannot be set to {x}: values must be finite", v.name));
    }
    if let Kind::Real { min, max, unit, .. } = v.kind {
        let u = unit.unwrap_or("");
        if let Some(lo) = min {
            if *x < lo {
                return Err(format!("variable {} cannot be set to {x:e} {u}: below its minimum {lo:e}", v.name));
            }
        }
        if let Some(hi) = max {
            if *x > hi {
                return Err(format!("variable {} cannot be set to {x:e} {u}: above its maximum {hi:e}", v.name));
            }
        }
    }
    Ok(())
}

fn check_integer<M>(v: &Var<M>, x: &i32) -> Result<(), String> {
    if let Kind::Integer { min, max, .. } = v.kind {
        if min.is_some_and(|lo| *x < lo) || max.is_some_and(|hi| *x > hi) {
            return Err(format!(
                "variable {} cannot be set to {x}: allowed range {}..{}",
                v.name,
                min.map(|m| m.to_string()).unwrap_or_default(),
                max.map(|m| m.to_string()).unwrap_or_default()
            ));
        }
    }
    Ok(())
}

impl<M: Model> Slave for Adapter<M> {
    fn identifier(&self) -> &'static str {
        M::MODEL_IDENTIFIER
    }
    fn interface_hash(&self) -> u64 {
        self.hash
    }
    fn count(&self, t: BaseType) -> usize {
        self.map.of(t).len()
    }

    fn fmi3_ref(&self, vr: u32) -> Option<(BaseType, u32, &'static str)> {
        let vars = M::variables();
        let i = crate::fmi3::md::index_of_vr(vr, vars.len())?;
        Some((vars[i].base_type(), self.vr2[i], vars[i].name))
    }

    fn fmi3_array(&self, vr: u32) -> Option<(usize, usize, &'static str)> {
        let k = crate::fmi3::md::array_of_vr(vr, M::variables().len(), M::arrays().len())?;
        let a = &M::arrays()[k];
        Some((k, a.len(), a.name))
    }

    fn get_array(&self, k: usize, out: &mut [f64]) {
        (M::arrays()[k].get)(&self.model, out)
    }

    setter!(set_real, f64, BaseType::Real, Real, check_real::<M>, |x| *x);
    setter!(set_integer, i32, BaseType::Integer, Integer, check_integer::<M>, |x| *x);
    setter!(set_boolean, i32, BaseType::Boolean, Boolean, |_, _| Ok(()), |x| *x != 0);

    fn set_string(&mut self, phase: Phase, vr: &[u32], v: &[&str]) -> Result<(), String> {
        for r in vr {
            self.settable(BaseType::String, *r, phase)?;
        }
        for (r, x) in vr.iter().zip(v) {
            if let Kind::String { set, .. } = &self.lookup(BaseType::String, *r)?.kind {
                set(&mut self.model, x);
            }
        }
        Ok(())
    }

    getter!(get_real, f64, BaseType::Real, Real);
    getter!(get_integer, i32, BaseType::Integer, Integer);
    getter!(get_boolean, bool, BaseType::Boolean, Boolean);

    fn get_string(&self, vr: &[u32], out: &mut Vec<String>) -> Result<(), String> {
        out.clear();
        for r in vr {
            if let Kind::String { get, .. } = &self.lookup(BaseType::String, *r)?.kind {
                out.push(get(&self.model).to_owned());
            }
        }
        Ok(())
    }

    fn initialize(&mut self) -> Result<(), String> {
        // transactional: a refused initialisation leaves the model as it was (so a model
        // before initialisation is always its pristine self with variable values set)
        let mut m = self.model.clone();
        m.initialize()?;
        self.model = m;
        Ok(())
    }
    fn calculate(&mut self) -> Result<(), String> {
        self.model.calculate()
    }
    fn sample_time(&self) -> Option<f64> {
        self.model.sample_time()
    }
    fn do_step(&mut self, t: f64, h: f64, n: u64) -> Result<(), String> {
        self.model.do_step(t, h, n)
    }
    fn take_warning(&mut self) -> Option<String> {
        self.model.take_warning()
    }
    fn nonfinite_output(&self) -> Option<(&'static str, f64)> {
        self.outputs.iter().map(|&(name, get)| (name, get(&self.model))).find(|(_, x)| !x.is_finite())
    }
    fn reset(&mut self) {
        self.model = self.pristine.clone();
    }
    fn save(&self) -> Box<dyn Any + Send> {
        Box::new(self.model.clone())
    }
    fn restore(&mut self, state: &(dyn Any + Send)) -> bool {
        match state.downcast_ref::<M>() {
            Some(m) => {
                self.model = m.clone();
                true
            }
            None => false,
        }
    }
    fn encode(&self, state: &(dyn Any + Send), core: &CoreSnapshot) -> Result<Vec<u8>, String> {
        let m = state.downcast_ref::<M>().ok_or("the FMU state belongs to another model")?;
        let core = core_state::encode(core)?;
        bincode_options(usize::MAX).serialize(&(core, m)).map_err(|e| format!("cannot encode the FMU state: {e}"))
    }
    fn decode(&self, bytes: &[u8]) -> Result<(CoreSnapshot, Box<dyn Any + Send>), String> {
        let (core, m): (Vec<u8>, M) = bincode_options(bytes.len())
            .deserialize(bytes)
            .map_err(|e| format!("the serialized FMU state cannot be decoded: {e}"))?;
        let core = core_state::decode(&core)?;
        let m = self.accept(m, &core).map_err(|e| format!("the serialized FMU state is refused: {e}"))?;
        Ok((core, Box::new(m)))
    }
}

impl<M: Model> Adapter<M> {
    /// Stages 1 and 2 of accepting a decoded state (see [`Model`]), then the model's own check.
    fn accept(&self, decoded: M, core: &CoreSnapshot) -> Result<M, String> {
        let error = core.state == core_state::st::ERROR;
        check_values(&decoded, !error)?;
        let mut rebuilt = self.pristine.clone();
        copy_settable(&decoded, &mut rebuilt);
        if core.before_initialization() {
            // nothing but the variable values: outputs as the importer saw them are either the
            // pristine ones or those of `calculate` (a pending recalculation redoes them anyway)
            if !core.dirty && !outputs_equal(&rebuilt, &decoded) {
                rebuilt.calculate().map_err(|e| format!("its inputs are outside the model's domain: {e}"))?;
                if !outputs_equal(&rebuilt, &decoded) {
                    return Err("its outputs do not follow from its inputs and parameters".into());
                }
            }
            return Ok(rebuilt);
        }
        rebuilt.initialize().map_err(|e| format!("its parameters are not valid: {e}"))?;
        let info = StateInfo { time: core.clock.now(), start: core.clock.start, error };
        let mut m = decoded;
        m.accept_state(&rebuilt, &info)?;
        Ok(m)
    }
}

fn settable<M>(v: &Var<M>) -> bool {
    matches!(v.causality, Causality::Parameter | Causality::Input)
}

/// Stage 1: every variable value as a set would have accepted it; Reals of outputs finite.
fn check_values<M: Model>(m: &M, outputs_finite: bool) -> Result<(), String> {
    for v in M::variables() {
        match &v.kind {
            Kind::Real { get, min, max, .. } => {
                let x = get(m);
                if !x.is_finite() && (settable(v) || outputs_finite) {
                    return Err(format!("it holds {} = {x}: values must be finite", v.name));
                }
                if settable(v) {
                    if let Some(lo) = min.filter(|lo| x < *lo) {
                        return Err(format!("it holds {} = {x:e}, below its minimum {lo:e}", v.name));
                    }
                    if let Some(hi) = max.filter(|hi| x > *hi) {
                        return Err(format!("it holds {} = {x:e}, above its maximum {hi:e}", v.name));
                    }
                }
            }
            Kind::Integer { get, min, max, .. } if settable(v) => {
                let x = get(m);
                if min.is_some_and(|lo| x < lo) || max.is_some_and(|hi| x > hi) {
                    return Err(format!(
                        "it holds {} = {x}, outside its range {}..{}",
                        v.name,
                        min.map(|m| m.to_string()).unwrap_or_default(),
                        max.map(|m| m.to_string()).unwrap_or_default()
                    ));
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// The parameter and input values of `from`, set into `to` through the table.
fn copy_settable<M: Model>(from: &M, to: &mut M) {
    for v in M::variables().iter().filter(|v| settable(v)) {
        match &v.kind {
            Kind::Real { get, set, .. } => set(to, get(from)),
            Kind::Integer { get, set, .. } => set(to, get(from)),
            Kind::Boolean { get, set, .. } => set(to, get(from)),
            Kind::String { get, set, .. } => set(to, get(from)),
        }
    }
}

/// Every output of `a` equals `b`'s (Reals bit for bit).
fn outputs_equal<M: Model>(a: &M, b: &M) -> bool {
    M::variables().iter().filter(|v| v.causality == Causality::Output).all(|v| match &v.kind {
        Kind::Real { get, .. } => get(a).to_bits() == get(b).to_bits(),
        Kind::Integer { get, .. } => get(a) == get(b),
        Kind::Boolean { get, .. } => get(a) == get(b),
        Kind::String { get, .. } => get(a) == get(b),
    })
}

/// Fixed-width little-endian encoding; decoding never allocates more than the input's length
/// (a corrupt length prefix is an error, not an out-of-memory abort).
fn bincode_options(limit: usize) -> impl Options {
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .with_little_endian()
        .reject_trailing_bytes()
        .with_limit(limit as u64)
}
