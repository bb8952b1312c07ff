//! The FMI 3.0 co-simulation C API over the same instances as the 2.0 layer: the instance, its
//! state machine, logging, the panic guard, time, FMU states and their checked serialisation are
//! the 2.0 layer's ([`crate::fmi2::api`], [`crate::fmi2::core`]), called with the 3.0 function
//! names. What is 3.0's own lives here: instantiation with a log-message callback and a resource
//! path, value references unique across types (translated to the table's variables,
//! [`crate::fmi3::md`]), the 3.0 C types (`bool` Booleans, `nValues`), `fmi3DoStep`'s out
//! arguments, and the functions of features these FMUs do not have (model exchange, scheduled
//! execution, event mode, clocks, configuration mode, derivatives, dependencies), which log and
//! return fmi3Error (or NULL).
//!
//! State machine (FMI 3.0 §4.2, co-simulation without event mode): Instantiated →
//! `fmi3EnterInitializationMode` → InitializationMode → `fmi3ExitInitializationMode` →
//! StepMode (`fmi3DoStep`) → `fmi3Terminate` → Terminated; `fmi3Reset` from any state; the 2.0
//! layer's states under their 3.0 names (StepMode is the 2.0 StepComplete).
#![allow(non_snake_case, non_camel_case_types, clippy::missing_safety_doc, clippy::too_many_arguments)]

use std::ffi::CString;
use std::os::raw::{c_char, c_void};
use std::path::PathBuf;

use crate::fmi2::api::{self as a2, arrays, call, cstr, instantiate, phase_of, Entry, InstantiateArgs};
use crate::fmi2::core::{mask, st, Fmi3LogMessage, Instance, Logger};
use crate::fmi2::types::Status;
use crate::fmi2::vars::BaseType;

pub type fmi3Instance = *mut c_void;
pub type fmi3InstanceEnvironment = *mut c_void;
pub type fmi3FMUState = *mut c_void;
pub type fmi3ValueReference = u32;
pub type fmi3Status = Status;
pub type fmi3String = *const c_char;
pub type fmi3Byte = u8;
pub type fmi3Binary = *const fmi3Byte;
pub type fmi3Clock = bool;
/// fmi3IntermediateUpdateCallback: accepted and never called (providesIntermediateUpdate="false").
pub type fmi3IntermediateUpdateCallback = Option<unsafe extern "C" fn()>;

pub const VERSION: &[u8] = b"3.0\0";

/// The 3.0 function `f` for a variable of `want` type: the table's (type, 2.0 value reference)
/// of each 3.0 value reference, or the error naming the first that is not a `want` variable.
fn translate(inst: &Instance, f: &str, want: BaseType, vr: &[u32], out: &mut [u32]) -> Result<(), Status> {
    for (o, &v) in out.iter_mut().zip(vr) {
        match inst.slave.fmi3_ref(v) {
            Some((t, vr2, _)) if t == want => *o = vr2,
            Some((t, _, name)) => {
                return Err(inst
                    .error(f, &format!("value reference {v} is {name}, a {} variable, not {}", type3(t), type3(want))))
            }
            // fmi3GetFloat64 reads time and the arrays itself (`get_float64`): any other function
            // that meets them is not theirs
            None if v == crate::fmi3::md::TIME_VR => {
                return Err(inst.error(
                    f,
                    &format!("value reference {v} is the independent variable time, which is only got by fmi3GetFloat64 and set by fmi3DoStep"),
                ))
            }
            None => {
                return Err(match inst.slave.fmi3_array(v) {
                    Some((_, n, name)) if f.starts_with("fmi3Set") => inst.error(
                        f,
                        &format!("value reference {v} is {name}, an output (an array of {n} Float64 values): it cannot be set"),
                    ),
                    Some((_, n, name)) => inst.error(
                        f,
                        &format!("value reference {v} is {name}, an array of {n} Float64 values, not {}", type3(want)),
                    ),
                    None => {
                        inst.error(f, &format!("value reference {v} is not a variable of {}", inst.slave.identifier()))
                    }
                })
            }
        }
    }
    Ok(())
}

fn type3(t: BaseType) -> &'static str {
    match t {
        BaseType::Real => "Float64",
        BaseType::Integer => "Int32",
        BaseType::Boolean => "Boolean",
        BaseType::String => "String",
    }
}

/// nValues must equal nValueReferences: every variable is a scalar.
fn scalars(inst: &Instance, f: &str, nvr: usize, nvalues: usize) -> Result<(), Status> {
    if nvr == nvalues {
        Ok(())
    } else {
        Err(inst.error(
            f,
            &format!("nValues {nvalues} differs from nValueReferences {nvr}: the variables this function sets or gets are scalars"),
        ))
    }
}

/// Runs `body` on the 2.0 value references of `vr` in chunks of 64 (no allocation).
fn chunks(
    inst: &mut Instance,
    f: &str,
    want: BaseType,
    vr: &[u32],
    mut body: impl FnMut(&mut Instance, usize, &[u32]) -> Result<(), String>,
) -> Status {
    let mut buf = [0u32; 64];
    for (k, chunk) in vr.chunks(64).enumerate() {
        if let Err(s) = translate(inst, f, want, chunk, &mut buf[..chunk.len()]) {
            return s;
        }
        if let Err(e) = body(inst, k * 64, &buf[..chunk.len()]) {
            return inst.error(f, &e);
        }
    }
    Status::OK
}

pub unsafe fn fmi3GetVersion() -> *const c_char {
    VERSION.as_ptr() as *const c_char
}

pub unsafe fn fmi3SetDebugLogging(c: fmi3Instance, on: bool, n: usize, categories: *const fmi3String) -> Status {
    unsafe { a2::fmi2SetDebugLogging_as("fmi3SetDebugLogging", c, on as i32, n, categories) }
}

pub unsafe fn fmi3InstantiateCoSimulation(
    registry: &[Entry],
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required: *const fmi3ValueReference,
    n_required: usize,
    env: fmi3InstanceEnvironment,
    log_message: Option<Fmi3LogMessage>,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    const F: &str = "fmi3InstantiateCoSimulation";
    let logger = Logger { callback: None, fmi3: log_message, env };
    let name = unsafe { cstr(instance_name) };
    let refuse = |msg: String| {
        let n = CString::new(name.unwrap_or("").replace('\0', "")).unwrap_or_default();
        logger.send(&n, Status::Error, "logStatusError", &format!("{F}: {msg}"));
        std::ptr::null_mut()
    };
    if event_mode_used {
        return refuse("eventModeUsed is true, but these FMUs have no event mode (hasEventMode=\"false\")".into());
    }
    if n_required != 0 {
        return refuse(format!(
            "{n_required} requiredIntermediateVariables given, but these FMUs provide no intermediate update (providesIntermediateUpdate=\"false\")"
        ));
    }
    // FMI 3.0 passes the resources folder as a path (with a trailing separator), not a URI
    let resource_dir = if resource_path.is_null() {
        Ok(None)
    } else {
        match unsafe { cstr(resource_path) } {
            Some("") => Ok(None),
            Some(p) => Ok(Some(PathBuf::from(p))),
            None => Err("resourcePath is not UTF-8".to_owned()),
        }
    };
    instantiate(
        registry,
        InstantiateArgs {
            f: F,
            instance_name: name,
            token: unsafe { cstr(token) },
            token_of: |e| (e.instantiation_token)(),
            token_name: "instantiationToken",
            resource_dir,
            logger: Logger { callback: None, fmi3: log_message, env },
            logging_on,
        },
    )
}

/// fmi3InstantiateModelExchange and fmi3InstantiateScheduledExecution: these FMUs are
/// co-simulation only; logs through `log_message` and returns NULL.
pub unsafe fn refuse_interface(
    f: &str,
    instance_name: fmi3String,
    env: fmi3InstanceEnvironment,
    log_message: Option<Fmi3LogMessage>,
) -> fmi3Instance {
    let logger = Logger { callback: None, fmi3: log_message, env };
    let n = CString::new(unsafe { cstr(instance_name) }.unwrap_or("").replace('\0', "")).unwrap_or_default();
    logger.send(&n, Status::Error, "logStatusError", &format!("{f}: not supported; these FMUs are co-simulation only"));
    std::ptr::null_mut()
}

pub unsafe fn fmi3FreeInstance(c: fmi3Instance) {
    unsafe { a2::fmi2FreeInstance_as("fmi3FreeInstance", c) }
}

pub unsafe fn fmi3EnterInitializationMode(
    c: fmi3Instance,
    _tolerance_defined: bool,
    _tolerance: f64,
    start: f64,
    stop_defined: bool,
    stop: f64,
) -> Status {
    const F: &str = "fmi3EnterInitializationMode";
    unsafe {
        call(c, F, mask::ENTER_INIT, |inst| {
            let s = a2::setup_experiment(inst, F, start, stop_defined, stop);
            if s != Status::OK {
                return s;
            }
            inst.state = st::INIT_MODE;
            inst.dirty = true;
            Status::OK
        })
    }
}

pub unsafe fn fmi3ExitInitializationMode(c: fmi3Instance) -> Status {
    unsafe { a2::fmi2ExitInitializationMode_as("fmi3ExitInitializationMode", c) }
}

pub unsafe fn fmi3Terminate(c: fmi3Instance) -> Status {
    unsafe { a2::fmi2Terminate_as("fmi3Terminate", c) }
}

pub unsafe fn fmi3Reset(c: fmi3Instance) -> Status {
    unsafe { a2::fmi2Reset_as("fmi3Reset", c) }
}

pub unsafe fn fmi3DoStep(
    c: fmi3Instance,
    t: f64,
    h: f64,
    no_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    const F: &str = "fmi3DoStep";
    if event_handling_needed.is_null()
        || terminate_simulation.is_null()
        || early_return.is_null()
        || last_successful_time.is_null()
    {
        return unsafe {
            call(c, F, mask::DO_STEP, |inst| {
                inst.error(
                    F,
                    "eventHandlingNeeded, terminateSimulation, earlyReturn and lastSuccessfulTime must not be NULL",
                )
            })
        };
    }
    let s = unsafe { a2::fmi2DoStep_as(F, c, t, h, no_prior as i32) };
    // SAFETY: checked non-null above; the importer's variables
    unsafe {
        *event_handling_needed = false;
        *terminate_simulation = false;
        *early_return = false;
        // the time reached: after a refused step the instance is where it was
        *last_successful_time = match a2::instance_time(c) {
            Some(now) => now,
            None => t,
        };
    }
    s
}

// ---- variables ---------------------------------------------------------------------------

macro_rules! get3 {
    ($name:ident, $cty:ty, $rty:ty, $want:expr, $method:ident, $conv:expr) => {
        pub unsafe fn $name(
            c: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            value: *mut $cty,
            nvalues: usize,
        ) -> Status {
            const F: &str = stringify!($name);
            unsafe {
                call(c, F, mask::GET, |inst| {
                    if let Err(s) = scalars(inst, F, nvr, nvalues) {
                        return s;
                    }
                    let (vr, value) = match arrays(inst, F, vr, nvr, value as *const $cty) {
                        Ok(x) => x,
                        Err(s) => return s,
                    };
                    if let Err(e) = inst.refresh() {
                        return inst.error(F, &e);
                    }
                    let value = value as *mut $cty;
                    chunks(inst, F, $want, vr, |inst, at, vr2| {
                        let mut tmp: [$rty; 64] = [Default::default(); 64];
                        inst.slave.$method(vr2, &mut tmp[..vr2.len()])?;
                        let out = std::slice::from_raw_parts_mut(value.add(at), vr2.len());
                        let conv: fn($rty) -> $cty = $conv;
                        for (o, x) in out.iter_mut().zip(&tmp[..vr2.len()]) {
                            *o = conv(*x);
                        }
                        Ok(())
                    })
                })
            }
        }
    };
}

/// fmi3GetFloat64: the table's Float64 scalars, the independent variable `time` (value
/// reference 0, as the Reference FMUs read it) and the array outputs (an array's elements,
/// row-major; nValues counts them).
pub unsafe fn fmi3GetFloat64(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *mut f64,
    nvalues: usize,
) -> Status {
    const F: &str = "fmi3GetFloat64";
    unsafe {
        call(c, F, mask::GET, |inst| {
            let (vr, _) = match arrays(inst, F, vr, nvr, value as *const f64) {
                Ok(x) => x,
                Err(s) => return s,
            };
            // the values the references hold: one a scalar (or time), its elements an array
            let (mut need, mut plain) = (0usize, true);
            for &v in vr {
                match inst.slave.fmi3_array(v) {
                    Some((_, n, _)) => (need, plain) = (need + n, false),
                    None => (need, plain) = (need + 1, plain && v != crate::fmi3::md::TIME_VR),
                }
            }
            if need != nvalues {
                return inst.error(
                    F,
                    &format!(
                        "nValues {nvalues} differs from the {need} values of the nValueReferences {nvr} references (one per scalar, an array's elements)"
                    ),
                );
            }
            if let Err(e) = inst.refresh() {
                return inst.error(F, &e);
            }
            if plain {
                // scalars only: straight through, 64 at a time
                return chunks(inst, F, BaseType::Real, vr, |inst, at, vr2| {
                    inst.slave.get_real(vr2, std::slice::from_raw_parts_mut(value.add(at), vr2.len()))
                });
            }
            // SAFETY: checked non-null (nvr > 0); the importer passes nValues values
            let out = std::slice::from_raw_parts_mut(value, nvalues);
            let mut at = 0;
            for &v in vr {
                if v == crate::fmi3::md::TIME_VR {
                    out[at] = inst.clock.now();
                    at += 1;
                } else if let Some((k, n, _)) = inst.slave.fmi3_array(v) {
                    inst.slave.get_array(k, &mut out[at..at + n]);
                    at += n;
                } else {
                    let mut r = [0u32];
                    if let Err(s) = translate(inst, F, BaseType::Real, &[v], &mut r) {
                        return s;
                    }
                    if let Err(e) = inst.slave.get_real(&r, &mut out[at..at + 1]) {
                        return inst.error(F, &e);
                    }
                    at += 1;
                }
            }
            Status::OK
        })
    }
}
get3!(fmi3GetInt32, i32, i32, BaseType::Integer, get_integer, |x| x);
get3!(fmi3GetBoolean, bool, bool, BaseType::Boolean, get_boolean, |x| x);

pub unsafe fn fmi3GetString(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *mut fmi3String,
    nvalues: usize,
) -> Status {
    const F: &str = "fmi3GetString";
    unsafe {
        call(c, F, mask::GET, |inst| {
            if let Err(s) = scalars(inst, F, nvr, nvalues) {
                return s;
            }
            let (vr, value) = match arrays(inst, F, vr, nvr, value as *const fmi3String) {
                Ok(x) => x,
                Err(s) => return s,
            };
            let mut vr2 = vec![0u32; vr.len()];
            if let Err(s) = translate(inst, F, BaseType::String, vr, &mut vr2) {
                return s;
            }
            let mut out = Vec::new();
            if let Err(e) = inst.slave.get_string(&vr2, &mut out) {
                return inst.error(F, &e);
            }
            inst.strings = out.into_iter().map(|s| CString::new(s.replace('\0', "")).unwrap_or_default()).collect();
            let dst = std::slice::from_raw_parts_mut(value as *mut fmi3String, vr.len());
            for (d, s) in dst.iter_mut().zip(&inst.strings) {
                *d = s.as_ptr();
            }
            Status::OK
        })
    }
}

macro_rules! set3 {
    ($name:ident, $cty:ty, $want:expr, $method:ident, $sty:ty, $conv:expr, $allowed:expr) => {
        pub unsafe fn $name(
            c: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            value: *const $cty,
            nvalues: usize,
        ) -> Status {
            const F: &str = stringify!($name);
            unsafe {
                call(c, F, $allowed, |inst| {
                    if let Err(s) = scalars(inst, F, nvr, nvalues) {
                        return s;
                    }
                    let (vr, value) = match arrays(inst, F, vr, nvr, value) {
                        Ok(x) => x,
                        Err(s) => return s,
                    };
                    let vals = std::slice::from_raw_parts(value, vr.len());
                    // one chunk at a time would apply part of a refused call: the whole call is
                    // translated first (the 2.0 adapter validates all values before applying any)
                    if vr.len() > 64 {
                        return inst.error(F, &format!("at most 64 value references per call, {} given", vr.len()));
                    }
                    let mut vr2 = [0u32; 64];
                    if let Err(s) = translate(inst, F, $want, vr, &mut vr2[..vr.len()]) {
                        return s;
                    }
                    let mut conv_vals: [$sty; 64] = [Default::default(); 64];
                    let conv: fn($cty) -> $sty = $conv;
                    for (o, x) in conv_vals.iter_mut().zip(vals) {
                        *o = conv(*x);
                    }
                    match inst.slave.$method(phase_of(inst.state), &vr2[..vr.len()], &conv_vals[..vr.len()]) {
                        Ok(()) => {
                            inst.dirty = true;
                            Status::OK
                        }
                        Err(e) => inst.error(F, &e),
                    }
                })
            }
        }
    };
}

set3!(fmi3SetFloat64, f64, BaseType::Real, set_real, f64, |x| x, mask::SET_REAL);
set3!(fmi3SetInt32, i32, BaseType::Integer, set_integer, i32, |x| x, mask::SET_OTHER);
set3!(fmi3SetBoolean, bool, BaseType::Boolean, set_boolean, i32, |x| x as i32, mask::SET_OTHER);

pub unsafe fn fmi3SetString(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *const fmi3String,
    nvalues: usize,
) -> Status {
    const F: &str = "fmi3SetString";
    unsafe {
        call(c, F, mask::SET_OTHER, |inst| {
            if let Err(s) = scalars(inst, F, nvr, nvalues) {
                return s;
            }
            let (vr, value) = match arrays(inst, F, vr, nvr, value) {
                Ok(x) => x,
                Err(s) => return s,
            };
            let mut vr2 = vec![0u32; vr.len()];
            if let Err(s) = translate(inst, F, BaseType::String, vr, &mut vr2) {
                return s;
            }
            a2::set_strings(inst, F, vr, &vr2, value)
        })
    }
}

/// Get and set of a type no variable of these FMUs has: nothing to do for no value references,
/// else the error naming the first one (and what it is).
pub unsafe fn no_such_type(
    c: fmi3Instance,
    f: &'static str,
    ty: &'static str,
    vr: *const fmi3ValueReference,
    nvr: usize,
    allowed: u32,
) -> Status {
    unsafe {
        call(c, f, allowed, |inst| {
            if nvr == 0 {
                return Status::OK;
            }
            if vr.is_null() {
                return inst.error(f, &format!("valueReferences is NULL but nValueReferences is {nvr}"));
            }
            let v = *vr;
            let what = match inst.slave.fmi3_ref(v) {
                Some((t, _, name)) => format!("{name}, a {} variable", type3(t)),
                None if v == crate::fmi3::md::TIME_VR => "the independent variable time".to_owned(),
                None => "no variable".to_owned(),
            };
            inst.error(f, &format!("value reference {v} is {what}: {} has no {ty} variables", inst.slave.identifier()))
        })
    }
}

pub const GET_MASK: u32 = mask::GET;
pub const SET_MASK: u32 = mask::SET_OTHER;

// ---- FMU states: the 2.0 layer's, under the 3.0 names ---------------------------------------

pub unsafe fn fmi3GetFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> Status {
    unsafe { a2::fmi2GetFMUstate_as("fmi3GetFMUState", c, s) }
}
pub unsafe fn fmi3SetFMUState(c: fmi3Instance, s: fmi3FMUState) -> Status {
    unsafe { a2::fmi2SetFMUstate_as("fmi3SetFMUState", c, s) }
}
pub unsafe fn fmi3FreeFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> Status {
    unsafe { a2::fmi2FreeFMUstate_as("fmi3FreeFMUState", c, s) }
}
pub unsafe fn fmi3SerializedFMUStateSize(c: fmi3Instance, s: fmi3FMUState, n: *mut usize) -> Status {
    unsafe { a2::fmi2SerializedFMUstateSize_as("fmi3SerializedFMUStateSize", c, s, n) }
}
pub unsafe fn fmi3SerializeFMUState(c: fmi3Instance, s: fmi3FMUState, b: *mut fmi3Byte, n: usize) -> Status {
    unsafe { a2::fmi2SerializeFMUstate_as("fmi3SerializeFMUState", c, s, b as *mut c_char, n) }
}
pub unsafe fn fmi3DeserializeFMUState(c: fmi3Instance, b: *const fmi3Byte, n: usize, s: *mut fmi3FMUState) -> Status {
    unsafe { a2::fmi2DeSerializeFMUstate_as("fmi3DeserializeFMUState", c, b as *const c_char, n, s) }
}

/// A function of a feature these FMUs do not have: logs `why` and returns fmi3Error (in any
/// state but Fatal, where the layer's call check answers).
pub unsafe fn unsupported(c: fmi3Instance, f: &'static str, why: &'static str) -> Status {
    unsafe { call(c, f, !st::FATAL, |inst| inst.error(f, &format!("not supported: {why}"))) }
}
