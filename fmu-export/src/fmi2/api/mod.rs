//! The FMI 2.0 functions, once for every model. The exported `extern "C"` symbols (see
//! [`crate::export_fmi2`]) forward here. Every entry is guarded: null and foreign handles are
//! refused, the call sequence is checked, and a panic becomes fmi2Fatal plus a log message.
#![allow(clippy::missing_safety_doc)]
use std::cell::RefCell;
use std::ffi::{CStr, CString};
use std::os::raw::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::Once;

use super::core::{mask, st, Categories, Clock, Instance, Logger, INSTANCE_MAGIC};
use super::model::{Context, Phase, Slave};
use super::types::*;
use super::vars::BaseType;

mod state;
mod step;
pub use state::*;
pub use step::*;

/// A model the binary provides: its identifier, GUID and constructor.
pub struct Entry {
    pub id: &'static str,
    pub guid: fn() -> String,
    pub create: fn(&Context) -> Result<Box<dyn Slave>, String>,
    pub model_description: fn() -> String,
    /// The FMI 3.0 model description of the same variable table ([`crate::fmi3::md`]).
    pub model_description_fmi3: fn() -> String,
    /// The FMI 3.0 instantiation token ([`crate::fmi3::md::instantiation_token`]).
    pub instantiation_token: fn() -> String,
    /// [`super::Model::DOCUMENTATION`].
    pub documentation: &'static str,
}

impl Entry {
    pub const fn of<M: super::Model>() -> Entry {
        Entry {
            id: M::MODEL_IDENTIFIER,
            guid: super::md::guid::<M>,
            create: super::model::Adapter::<M>::create,
            model_description: super::md::model_description::<M>,
            model_description_fmi3: crate::fmi3::md::model_description::<M>,
            instantiation_token: crate::fmi3::md::instantiation_token::<M>,
            documentation: M::DOCUMENTATION,
        }
    }
}

thread_local! {
    static IN_FMU: RefCell<u32> = const { RefCell::new(0) };
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}
static HOOK: Once = Once::new();

/// Panics inside an FMU call are reported through the importer's logger, not printed to the
/// host's stderr: a hook (installed once, delegating to the previous hook outside FMU calls)
/// keeps the message and location for the fmi2Fatal log entry.
fn install_panic_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let inside = IN_FMU.with(|d| *d.borrow() > 0);
            if inside {
                let msg = if let Some(s) = info.payload().downcast_ref::<&str>() {
                    (*s).to_owned()
                } else if let Some(s) = info.payload().downcast_ref::<String>() {
                    s.clone()
                } else {
                    "panic".to_owned()
                };
                let loc = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
                LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("{msg}{loc}")));
            } else {
                previous(info)
            }
        }));
    });
}

fn guarded<R>(f: impl FnOnce() -> R) -> Result<R, String> {
    install_panic_hook();
    IN_FMU.with(|d| *d.borrow_mut() += 1);
    let r = catch_unwind(AssertUnwindSafe(f));
    IN_FMU.with(|d| *d.borrow_mut() -= 1);
    r.map_err(|_| LAST_PANIC.with(|p| p.borrow_mut().take()).unwrap_or_else(|| "panic".to_owned()))
}

/// The instance behind a handle, or None for null and foreign pointers.
unsafe fn instance<'a>(c: fmi2Component) -> Option<&'a mut Instance> {
    if c.is_null() || !(c as usize).is_multiple_of(std::mem::align_of::<Instance>()) {
        return None;
    }
    // SAFETY: non-null, aligned handles are ours from fmi2Instantiate (the standard forbids
    // passing anything else); the magic word catches a stale or foreign handle in most cases.
    let inst = unsafe { &mut *(c as *mut Instance) };
    (inst.magic == INSTANCE_MAGIC).then_some(inst)
}

/// The communication time of the instance behind a handle (None for null and foreign pointers).
pub(crate) unsafe fn instance_time(c: fmi2Component) -> Option<f64> {
    unsafe { instance(c) }.map(|i| i.clock.now())
}

/// Runs `f` on the instance if the call is allowed in its state; panics become fmi2Fatal.
pub(crate) unsafe fn call(
    c: fmi2Component,
    fname: &str,
    allowed: u32,
    f: impl FnOnce(&mut Instance) -> Status,
) -> Status {
    let Some(inst) = (unsafe { instance(c) }) else {
        return Status::Error;
    };
    if inst.state == st::FATAL && allowed & st::FATAL == 0 {
        let free = if fname.starts_with("fmi3") { "fmi3FreeInstance" } else { "fmi2FreeInstance" };
        inst.log(Status::Fatal, &format!("{fname}: the instance had a fatal error; only {free} is allowed"));
        return Status::Fatal;
    }
    if inst.state & allowed == 0 {
        let msg = format!(
            "illegal call sequence: called in state {}, allowed in {}",
            st::name(inst.state),
            st::names(allowed)
        );
        // (FMI 3.0 names the state between steps StepMode and has no StepFailed)
        let msg = if fname.starts_with("fmi3") {
            msg.replace("StepComplete", "StepMode").replace(", StepFailed", "")
        } else {
            msg
        };
        return inst.error(fname, &msg);
    }
    let p: *mut Instance = inst;
    match guarded(|| f(unsafe { &mut *p })) {
        Ok(s) => s,
        Err(msg) => {
            // SAFETY: `p` is still our instance; the panicking closure no longer borrows it.
            let inst = unsafe { &mut *p };
            inst.state = st::FATAL;
            inst.log(Status::Fatal, &format!("{fname}: internal error (panic: {msg}); the instance is unusable"));
            Status::Fatal
        }
    }
}

pub(crate) unsafe fn cstr<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        // SAFETY: the standard passes NUL-terminated strings.
        unsafe { CStr::from_ptr(p) }.to_str().ok()
    }
}

/// `file:///a/b%20c/` → `/a/b c/` (also `file:/a`, `file://localhost/a`); plain paths pass.
pub fn resource_path(uri: &str) -> Option<PathBuf> {
    let rest = if let Some(r) = uri.strip_prefix("file://localhost/") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file:///") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file:/") {
        format!("/{r}")
    } else if uri.starts_with('/') {
        uri.to_owned()
    } else {
        return None;
    };
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    Some(PathBuf::from(String::from_utf8(out).ok()?))
}

pub unsafe fn fmi2GetTypesPlatform() -> *const c_char {
    TYPES_PLATFORM.as_ptr() as *const c_char
}

pub unsafe fn fmi2GetVersion() -> *const c_char {
    VERSION.as_ptr() as *const c_char
}

/// What an instantiation function was given, decoded (FMI 2.0 and 3.0 differ in the
/// arguments, not in what is done with them).
pub(crate) struct InstantiateArgs<'a> {
    /// the function, for messages
    pub f: &'static str,
    pub instance_name: Option<&'a str>,
    /// the GUID (2.0) or instantiation token (3.0) and the registry's function that gives it
    pub token: Option<&'a str>,
    pub token_of: fn(&Entry) -> String,
    pub token_name: &'static str,
    /// the resource folder, already decoded (None: not given); Err: the undecodable argument
    pub resource_dir: Result<Option<PathBuf>, String>,
    pub logger: Logger,
    pub logging_on: bool,
}

/// Creates an instance of the registry entry whose token matches (the shared half of
/// fmi2Instantiate and fmi3InstantiateCoSimulation): null after logging the reason.
pub(crate) fn instantiate(registry: &[Entry], a: InstantiateArgs) -> *mut std::os::raw::c_void {
    let f = a.f;
    let r = guarded(|| -> Result<Box<Instance>, (CString, String)> {
        let name_s = a.instance_name.unwrap_or("").to_owned();
        // the instance name is passed to the logger as a plain string (not a format): NULs only
        let name = CString::new(name_s.replace('\0', "")).unwrap_or_default();
        if name_s.is_empty() {
            return Err((name, format!("{f}: instanceName must be a non-empty string")));
        }
        let Some(token) = a.token else {
            return Err((name, format!("{f}: {} is NULL", a.token_name)));
        };
        let Some(entry) = registry.iter().find(|e| (a.token_of)(e) == token) else {
            let known: Vec<String> = registry.iter().map(|e| format!("{} {}", e.id, (a.token_of)(e))).collect();
            return Err((
                name,
                format!("{f}: unknown {} {token}; this binary provides {}", a.token_name, known.join(", ")),
            ));
        };
        let resource_dir = a.resource_dir.clone().map_err(|e| (name.clone(), format!("{f}: {e}")))?;
        let ctx = Context { instance_name: name_s.clone(), resource_dir };
        let slave = (entry.create)(&ctx).map_err(|e| (name.clone(), format!("{f}: {e}")))?;
        Ok(Box::new(Instance {
            magic: INSTANCE_MAGIC,
            name,
            logger: Logger { callback: a.logger.callback, fmi3: a.logger.fmi3, env: a.logger.env },
            categories: Categories::new(a.logging_on),
            state: st::INSTANTIATED,
            clock: Clock::new(0.0),
            dirty: true,
            stop_time: None,
            slave,
            strings: Vec::new(),
        }))
    });
    match r {
        Ok(Ok(inst)) => {
            inst.trace(f, || format!("{} instantiated", inst.slave.identifier()));
            Box::into_raw(inst) as *mut std::os::raw::c_void
        }
        Ok(Err((name, msg))) => {
            a.logger.send(&name, Status::Error, "logStatusError", &msg);
            std::ptr::null_mut()
        }
        Err(panic) => {
            a.logger.send(
                &CString::default(),
                Status::Fatal,
                "logStatusFatal",
                &format!("{f}: internal error (panic: {panic})"),
            );
            std::ptr::null_mut()
        }
    }
}

// the seven arguments of the standard's fmi2Instantiate, plus the registry
#[allow(clippy::too_many_arguments)]
pub unsafe fn fmi2Instantiate(
    registry: &[Entry],
    instance_name: fmi2String,
    fmu_type: std::os::raw::c_int,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-null callback struct from the importer.
    let functions = unsafe { &*functions };
    let logger = Logger { callback: functions.logger, fmi3: None, env: functions.componentEnvironment };
    if fmu_type != fmi2CoSimulation {
        let name = CString::new(unsafe { cstr(instance_name) }.unwrap_or("").replace('\0', "")).unwrap_or_default();
        logger.send(&name, Status::Error, "logStatusError", &format!("fmi2Instantiate: fmuType {fmu_type} is not supported; these FMUs are co-simulation only (fmi2CoSimulation = 1)"));
        return std::ptr::null_mut();
    }
    let resource_dir = match unsafe { cstr(resource_location) } {
        Some(uri) if !uri.is_empty() => {
            resource_path(uri).map(Some).ok_or_else(|| format!("fmuResourceLocation {uri} is not a file URI"))
        }
        _ => Ok(None),
    };
    instantiate(
        registry,
        InstantiateArgs {
            f: "fmi2Instantiate",
            instance_name: unsafe { cstr(instance_name) },
            token: unsafe { cstr(guid) },
            token_of: |e| (e.guid)(),
            token_name: "fmuGUID",
            resource_dir,
            logger,
            logging_on: logging_on != 0,
        },
    ) as fmi2Component
}

pub(crate) unsafe fn fmi2FreeInstance_as(f: &'static str, c: fmi2Component) {
    let mut ours = false;
    unsafe {
        call(c, f, mask::FREE_INSTANCE, |inst| {
            inst.trace(f, || "freed".into());
            inst.magic = 0;
            ours = true;
            Status::OK
        })
    };
    if ours {
        // SAFETY: the handle came from Box::into_raw in fmi2Instantiate and is freed once
        // (its magic word is cleared, so a second free is refused above).
        let _ = guarded(|| drop(unsafe { Box::from_raw(c as *mut Instance) }));
    }
}

pub unsafe fn fmi2FreeInstance(c: fmi2Component) {
    unsafe { fmi2FreeInstance_as("fmi2FreeInstance", c) }
}

pub(crate) unsafe fn fmi2SetDebugLogging_as(
    f: &'static str,

    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> Status {
    unsafe {
        call(c, f, mask::SET_DEBUG_LOGGING, |inst| {
            let on = on != 0;
            if n == 0 {
                let keep = inst.categories;
                inst.categories = Categories { warning: on, all: on, ..keep };
                return Status::OK;
            }
            if categories.is_null() {
                return inst.error(f, &format!("categories is NULL but nCategories is {n}"));
            }
            let cats = std::slice::from_raw_parts(categories, n);
            let mut next = inst.categories;
            for &p in cats {
                match cstr(p) {
                    Some(name) if next.set(name, on) => {}
                    other => {
                        return inst.error(f, &format!(
                            "unknown log category {:?}; known: logStatusWarning, logStatusError, logStatusFatal, logAll",
                            other.unwrap_or("NULL")
                        ))
                    }
                }
            }
            inst.categories = next;
            Status::OK
        })
    }
}

pub unsafe fn fmi2SetDebugLogging(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> Status {
    unsafe { fmi2SetDebugLogging_as("fmi2SetDebugLogging", c, on, n, categories) }
}

/// fmi2SetupExperiment's work (also the first half of fmi3EnterInitializationMode).
pub(crate) fn setup_experiment(inst: &mut Instance, f: &str, start: f64, stop_defined: bool, stop: f64) -> Status {
    if !start.is_finite() {
        return inst.error(f, &format!("startTime must be finite, got {start}"));
    }
    if stop_defined && !(stop.is_finite() && stop >= start) {
        return inst.error(f, &format!("stopTime {stop} must be finite and not before startTime {start}"));
    }
    inst.clock = Clock::new(start);
    inst.stop_time = stop_defined.then_some(stop);
    Status::OK
}

pub unsafe fn fmi2SetupExperiment(
    c: fmi2Component,
    _tol_defined: fmi2Boolean,
    _tol: f64,
    start: f64,
    stop_defined: fmi2Boolean,
    stop: f64,
) -> Status {
    unsafe {
        call(c, "fmi2SetupExperiment", mask::SETUP_EXPERIMENT, |inst| {
            setup_experiment(inst, "fmi2SetupExperiment", start, stop_defined != 0, stop)
        })
    }
}

pub(crate) unsafe fn fmi2EnterInitializationMode_as(f: &'static str, c: fmi2Component) -> Status {
    unsafe {
        call(c, f, mask::ENTER_INIT, |inst| {
            inst.state = st::INIT_MODE;
            inst.dirty = true;
            Status::OK
        })
    }
}

pub unsafe fn fmi2EnterInitializationMode(c: fmi2Component) -> Status {
    unsafe { fmi2EnterInitializationMode_as("fmi2EnterInitializationMode", c) }
}

pub(crate) unsafe fn fmi2ExitInitializationMode_as(f: &'static str, c: fmi2Component) -> Status {
    unsafe {
        call(c, f, mask::EXIT_INIT, |inst| {
            if let Err(e) = inst.slave.initialize() {
                return inst.error(f, &e);
            }
            inst.dirty = true;
            if let Err(e) = inst.refresh() {
                return inst.error(f, &e);
            }
            inst.state = st::STEP_COMPLETE;
            Status::OK
        })
    }
}

pub unsafe fn fmi2ExitInitializationMode(c: fmi2Component) -> Status {
    unsafe { fmi2ExitInitializationMode_as("fmi2ExitInitializationMode", c) }
}

pub(crate) unsafe fn fmi2Terminate_as(f: &'static str, c: fmi2Component) -> Status {
    unsafe {
        call(c, f, mask::TERMINATE, |inst| {
            inst.state = st::TERMINATED;
            Status::OK
        })
    }
}

pub unsafe fn fmi2Terminate(c: fmi2Component) -> Status {
    unsafe { fmi2Terminate_as("fmi2Terminate", c) }
}

pub(crate) unsafe fn fmi2Reset_as(f: &'static str, c: fmi2Component) -> Status {
    unsafe {
        call(c, f, mask::RESET, |inst| {
            inst.slave.reset();
            inst.state = st::INSTANTIATED;
            inst.clock = Clock::new(0.0);
            inst.stop_time = None;
            inst.dirty = true;
            inst.strings.clear();
            Status::OK
        })
    }
}

pub unsafe fn fmi2Reset(c: fmi2Component) -> Status {
    unsafe { fmi2Reset_as("fmi2Reset", c) }
}

/// Shared argument checks of the get/set functions.
pub(crate) unsafe fn arrays<'a, T>(
    inst: &Instance,
    f: &str,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const T,
) -> Result<(&'a [u32], *const T), Status> {
    if nvr == 0 {
        return Ok((&[], value));
    }
    if vr.is_null() {
        return Err(inst.error(f, &format!("vr[] is NULL but nvr is {nvr}")));
    }
    if value.is_null() {
        return Err(inst.error(f, &format!("value[] is NULL but nvr is {nvr}")));
    }
    if nvr > (1 << 28) {
        return Err(inst.error(f, &format!("nvr {nvr} is not a plausible array length")));
    }
    // SAFETY: the importer passes nvr valid value references.
    Ok((unsafe { std::slice::from_raw_parts(vr, nvr) }, value))
}

pub(crate) fn phase_of(state: u32) -> Phase {
    if state == st::STEP_COMPLETE {
        Phase::Running
    } else {
        Phase::Setup
    }
}

macro_rules! get_fn {
    ($name:ident, $cty:ty, $rty:ty, $method:ident, $conv:expr) => {
        pub unsafe fn $name(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut $cty) -> Status {
            unsafe {
                call(c, stringify!($name), mask::GET, |inst| {
                    let (vr, value) = match arrays(inst, stringify!($name), vr, nvr, value as *const $cty) {
                        Ok(x) => x,
                        Err(s) => return s,
                    };
                    if let Err(e) = inst.refresh() {
                        return inst.error(stringify!($name), &e);
                    }
                    let mut tmp: [$rty; 64] = [Default::default(); 64];
                    for (k, chunk) in vr.chunks(64).enumerate() {
                        if let Err(e) = inst.slave.$method(chunk, &mut tmp[..chunk.len()]) {
                            return inst.error(stringify!($name), &e);
                        }
                        let out = std::slice::from_raw_parts_mut((value as *mut $cty).add(k * 64), chunk.len());
                        let conv: fn($rty) -> $cty = $conv;
                        for (o, x) in out.iter_mut().zip(&tmp[..chunk.len()]) {
                            *o = conv(*x);
                        }
                    }
                    Status::OK
                })
            }
        }
    };
}

get_fn!(fmi2GetReal, f64, f64, get_real, |x| x);
get_fn!(fmi2GetInteger, fmi2Integer, i32, get_integer, |x| x);
get_fn!(fmi2GetBoolean, fmi2Boolean, bool, get_boolean, |x| x as fmi2Boolean);

pub unsafe fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> Status {
    unsafe {
        call(c, "fmi2GetString", mask::GET, |inst| {
            let (vr, value) = match arrays(inst, "fmi2GetString", vr, nvr, value as *const fmi2String) {
                Ok(x) => x,
                Err(s) => return s,
            };
            let mut out = Vec::new();
            if let Err(e) = inst.slave.get_string(vr, &mut out) {
                return inst.error("fmi2GetString", &e);
            }
            inst.strings = out.into_iter().map(|s| CString::new(s.replace('\0', "")).unwrap_or_default()).collect();
            let dst = std::slice::from_raw_parts_mut(value as *mut fmi2String, vr.len());
            for (d, s) in dst.iter_mut().zip(&inst.strings) {
                *d = s.as_ptr();
            }
            Status::OK
        })
    }
}

macro_rules! set_fn {
    ($name:ident, $cty:ty, $method:ident, $allowed:expr) => {
        pub unsafe fn $name(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *const $cty) -> Status {
            unsafe {
                call(c, stringify!($name), $allowed, |inst| {
                    let (vr, value) = match arrays(inst, stringify!($name), vr, nvr, value) {
                        Ok(x) => x,
                        Err(s) => return s,
                    };
                    // the whole call is validated before anything is applied (in the adapter)
                    let vals = std::slice::from_raw_parts(value, vr.len());
                    match inst.slave.$method(phase_of(inst.state), vr, vals) {
                        Ok(()) => {
                            inst.dirty = true;
                            Status::OK
                        }
                        Err(e) => inst.error(stringify!($name), &e),
                    }
                })
            }
        }
    };
}

set_fn!(fmi2SetReal, f64, set_real, mask::SET_REAL);
set_fn!(fmi2SetInteger, fmi2Integer, set_integer, mask::SET_OTHER);
set_fn!(fmi2SetBoolean, fmi2Boolean, set_boolean, mask::SET_OTHER);

pub unsafe fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> Status {
    unsafe {
        call(c, "fmi2SetString", mask::SET_OTHER, |inst| {
            let (vr, value) = match arrays(inst, "fmi2SetString", vr, nvr, value) {
                Ok(x) => x,
                Err(s) => return s,
            };
            set_strings(inst, "fmi2SetString", vr, vr, value)
        })
    }
}

/// The body of fmi2SetString and fmi3SetString once the references are checked: the strings
/// decoded (each named by the caller's reference `vr[i]` if NULL or not UTF-8), then set on
/// the table's references `vr2`.
pub(crate) unsafe fn set_strings(
    inst: &mut Instance,
    f: &str,
    vr: &[u32],
    vr2: &[u32],
    value: *const fmi2String,
) -> Status {
    // SAFETY: the caller checked `value` non-null for a non-empty `vr`; the importer passes
    // vr.len() strings
    let raw = if vr.is_empty() { &[][..] } else { unsafe { std::slice::from_raw_parts(value, vr.len()) } };
    let mut vals = Vec::with_capacity(raw.len());
    for (i, &p) in raw.iter().enumerate() {
        match unsafe { cstr(p) } {
            Some(s) => vals.push(s),
            None => return inst.error(f, &format!("value[{i}] (value reference {}) is NULL or not UTF-8", vr[i])),
        }
    }
    match inst.slave.set_string(phase_of(inst.state), vr2, &vals) {
        Ok(()) => {
            inst.dirty = true;
            Status::OK
        }
        Err(e) => inst.error(f, &e),
    }
}

/// Counts of variables per type (for tests and tools).
pub fn counts(s: &dyn Slave) -> [usize; 4] {
    [s.count(BaseType::Real), s.count(BaseType::Integer), s.count(BaseType::Boolean), s.count(BaseType::String)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_uris() {
        assert_eq!(resource_path("file:///tmp/a%20b/resources/"), Some(PathBuf::from("/tmp/a b/resources/")));
        assert_eq!(resource_path("file:/tmp/x"), Some(PathBuf::from("/tmp/x")));
        assert_eq!(resource_path("file://localhost/tmp/x"), Some(PathBuf::from("/tmp/x")));
        assert_eq!(resource_path("/plain/path"), Some(PathBuf::from("/plain/path")));
        assert_eq!(resource_path("http://example.org/x"), None);
        assert_eq!(resource_path("file:///bad%zz"), None);
        assert_eq!(resource_path("file:///end%2"), Some(PathBuf::from("/end%2")));
    }
}
