//! A second, independent importer: the `fmi` crate (rust-fmi 0.8) loads and steps every FMU of
//! `$FMU_DIR` (default `<workspace>/build/fmus`, FMI 2.0) and of `$FMU_DIR/fmi3` (FMI 3.0).
//!
//! For each `<Id>.fmu` the run writes `<Id>.csv` to `$FMU_IMPORT_OUT` (default
//! `<workspace>/build/import`), and for each FMI 3.0 `fmi3/<Id>.fmu` `fmi3/<Id>.csv` there, which
//! `tests/test_second_importer.py` replays through fmpy. Every FMI 3.0 FMU's run must equal its
//! FMI 2.0 twin's (the same inputs) bit for bit; this test asserts it.
//!
//! The crate's FMI 3.0 import needs two allowances, both the crate's (0.8.0), not the FMUs':
//! its model-description parser refuses the standard `unit` attribute of Float64 variables
//! (`cosim_runner::fmu::fmi3_import` gives it the description without it, the FMU unchanged;
//! `fmi3_model_descriptions_need_the_workaround` checks the refusal is still there), and its FMI 3.0
//! FMU-state functions are compiled out (`#[cfg(false)]`), so the 3.0 runs check reset but not
//! get/set/serialize state (tests/test_fmi3.py does, through fmpy). Its FMI 3.0 logger passes no
//! instance environment (messages carry the category, not the instance name), so the 3.0 parts
//! run one at a time (`FMI3`) and own every 3.0 message while they run.
//!
//! CSV layout: header `time,<Real inputs>,<Real outputs>` (model-description order); row n holds
//! the communication point t_n = n·h, the inputs set before `fmi2DoStep(t_n, h)` and the outputs
//! read after that step returned (i.e. at t_n + h). Values are printed with `{:?}`, which
//! round-trips f64 exactly.
use std::collections::HashSet;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, Once};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::schema::{Causality, ScalarVariableElement};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS as InstanceCS3;
use fmi::fmi3::schema::{AbstractVariableTrait, ArrayableVariableTrait, Causality as Causality3, Variable};
use fmi::fmi3::{CoSimulation as _, Common as Common3, Fmi3Error, Fmi3Model, Fmi3Res, GetSet};
use fmi::traits::FmiImport;

/// Number of steps, step size (a sampled FMU, one with a parameter `Ts`, steps with the
/// multiple of Ts nearest to it, as tests/fmi2_ctypes.py does), input amplitude.
const N: usize = 2000;
const H: f64 = 1e-6;
const A: f64 = 1e-3;
/// Steps re-run after fmi2Reset / after restoring an FMU state.
const N_RERUN: usize = 100;
/// Step at which the FMU state is saved during the first run.
const K_STATE: usize = 1000;

// ---- a logger that collects the FMU's messages ---------------------------------------------

/// One message the FMU sent through `fmi2CallbackLogger`.
#[derive(Clone, Debug)]
struct Msg {
    instance: String,
    level: log::Level,
    text: String,
}

/// The `fmi` crate passes its own variadic C logger to fmi2Instantiate; it formats the message
/// and forwards it to the `log` facade with target = instance name and module path "logger".
/// This `log::Log` keeps exactly those records.
struct Collector;

static MESSAGES: Mutex<Vec<Msg>> = Mutex::new(Vec::new());
static COLLECTOR: Collector = Collector;
/// Held by each FMI 3.0 part for its whole run; its instance name is the one FMI 3.0 messages
/// are filed under (the crate's 3.0 logger does not say which instance sent a message).
static FMI3: Mutex<String> = Mutex::new(String::new());
static FMI3_OWNER: Mutex<String> = Mutex::new(String::new());

impl log::Log for Collector {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        // FMI 2.0: target = instance name, module "logger"; FMI 3.0: target = category, module "fmu"
        let instance = match r.module_path() {
            Some("logger") => r.target().to_owned(),
            Some("fmu") => FMI3_OWNER.lock().unwrap_or_else(|e| e.into_inner()).clone(),
            _ => return,
        };
        let msg = Msg { instance, level: r.level(), text: r.args().to_string() };
        MESSAGES.lock().unwrap_or_else(|e| e.into_inner()).push(msg);
    }
    fn flush(&self) {}
}

fn install_logger() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        log::set_logger(&COLLECTOR).expect("no other logger is installed in this test binary");
        log::set_max_level(log::LevelFilter::Trace);
    });
}

/// Removes and returns the messages of one instance (tests run in parallel; names are unique).
fn take_messages(instance: &str) -> Vec<Msg> {
    let mut all = MESSAGES.lock().unwrap_or_else(|e| e.into_inner());
    let (mine, rest): (Vec<Msg>, Vec<Msg>) = all.drain(..).partition(|m| m.instance == instance);
    *all = rest;
    mine
}

fn problems(msgs: &[Msg]) -> Vec<&Msg> {
    msgs.iter().filter(|m| m.level <= log::Level::Warn).collect()
}

// ---- locations -----------------------------------------------------------------------------

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("workspace root")
}

fn fmu_dir() -> PathBuf {
    std::env::var_os("FMU_DIR").map(PathBuf::from).unwrap_or_else(|| workspace_root().join("build/fmus"))
}

fn out_dir() -> PathBuf {
    std::env::var_os("FMU_IMPORT_OUT").map(PathBuf::from).unwrap_or_else(|| workspace_root().join("build/import"))
}

fn fmus() -> Vec<PathBuf> {
    fmus_in(&fmu_dir())
}

/// The FMI 3.0 FMUs: `$FMU_DIR/fmi3`.
fn fmus3() -> Vec<PathBuf> {
    fmus_in(&fmu_dir().join("fmi3"))
}

fn fmus_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("FMU folder {} cannot be read ({e}); run scripts/setup.sh", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "fmu") && p.is_file())
        .collect();
    v.sort();
    assert!(!v.is_empty(), "no *.fmu in {}; run scripts/setup.sh", dir.display());
    v
}

fn stem(p: &Path) -> String {
    p.file_stem().expect("file name").to_string_lossy().into_owned()
}

// ---- the model description, read through the crate ----------------------------------------

struct Io {
    inputs: Vec<(String, u32)>,
    outputs: Vec<(String, u32)>,
    /// communication step: H, or for a sampled FMU Ts·max(1, round(H/Ts))
    h: f64,
}

fn io_of(import: &Fmi2Import) -> Io {
    let md = import.model_description();
    let pick = |c: Causality| -> Vec<(String, u32)> {
        md.model_variables
            .variables
            .iter()
            .filter(|v| v.causality == c && matches!(v.elem, ScalarVariableElement::Real(_)))
            .map(|v| (v.name.clone(), v.value_reference))
            .collect()
    };
    let ts = md.model_variables.variables.iter().find_map(|v| match &v.elem {
        ScalarVariableElement::Real(r) if v.name == "Ts" && v.causality == Causality::Parameter => r.start,
        _ => None,
    });
    let h = ts.map_or(H, |ts| ts * (H / ts).round().max(1.0));
    Io { inputs: pick(Causality::Input), outputs: pick(Causality::Output), h }
}

/// Input number i at time t.
fn input_signal(i: usize, t: f64) -> f64 {
    let f = 1000.0 * (i + 1) as f64;
    A * (2.0 * PI * f * t).sin()
}

fn ok(what: &str, r: Result<Fmi2Res, Fmi2Error>) {
    match r {
        Ok(Fmi2Res::OK) => {}
        other => panic!("{what} returned {other:?}, expected fmi2OK"),
    }
}

fn ok3(what: &str, r: Result<Fmi3Res, Fmi3Error>) {
    match r {
        Ok(Fmi3Res::OK) => {}
        other => panic!("{what} returned {other:?}, expected fmi3OK"),
    }
}

/// The three calls of a step, in either version (each panics unless the status is OK).
trait Stepper {
    /// the C functions' names: set, step, get
    const NAMES: [&'static str; 3];
    fn set(&mut self, what: &str, vr: &[u32], u: &[f64]);
    fn step(&mut self, what: &str, t: f64, h: f64);
    fn get(&mut self, what: &str, vr: &[u32], y: &mut [f64]);
}

impl Stepper for InstanceCS {
    const NAMES: [&'static str; 3] = ["fmi2SetReal", "fmi2DoStep", "fmi2GetReal"];
    fn set(&mut self, what: &str, vr: &[u32], u: &[f64]) {
        ok(what, self.set_real(vr, u));
    }
    fn step(&mut self, what: &str, t: f64, h: f64) {
        ok(what, self.do_step(t, h, true));
    }
    fn get(&mut self, what: &str, vr: &[u32], y: &mut [f64]) {
        ok(what, self.get_real(vr, y));
    }
}

impl Stepper for InstanceCS3 {
    const NAMES: [&'static str; 3] = ["fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64"];
    fn set(&mut self, what: &str, vr: &[u32], u: &[f64]) {
        ok3(what, self.set_float64(vr, u));
    }
    fn step(&mut self, what: &str, t: f64, h: f64) {
        let (mut event, mut terminate, mut early, mut last) = (true, true, true, f64::NAN);
        ok3(what, self.do_step(t, h, true, &mut event, &mut terminate, &mut early, &mut last));
        assert!(
            !event && !terminate && !early,
            "{what}: eventHandlingNeeded {event}, terminateSimulation {terminate}, earlyReturn {early}"
        );
        // the FMU's time is start + n·h, which may differ from t + h in the last bit
        assert!((last - (t + h)).abs() <= 1e-12 * (t + h).abs(), "{what}: lastSuccessfulTime {last:?}, expected t + h");
    }
    fn get(&mut self, what: &str, vr: &[u32], y: &mut [f64]) {
        ok3(what, self.get_float64(vr, y));
    }
}

/// `n` steps from step `first` on: per step the inputs, then the outputs after the step.
fn run<I: Stepper>(inst: &mut I, io: &Io, first: usize, n: usize, label: &str) -> Vec<(Vec<f64>, Vec<f64>)> {
    let vr_in: Vec<u32> = io.inputs.iter().map(|x| x.1).collect();
    let vr_out: Vec<u32> = io.outputs.iter().map(|x| x.1).collect();
    let mut rows = Vec::with_capacity(n);
    for k in first..first + n {
        let t = k as f64 * io.h;
        let u: Vec<f64> = (0..vr_in.len()).map(|i| input_signal(i, t)).collect();
        let [set, step, get] = I::NAMES;
        if !u.is_empty() {
            inst.set(&format!("{label}: {set} at step {k}"), &vr_in, &u);
        }
        inst.step(&format!("{label}: {step}({t:?}, {:?}) at step {k}", io.h), t, io.h);
        let mut y = vec![0.0; vr_out.len()];
        if !y.is_empty() {
            inst.get(&format!("{label}: {get} at step {k}"), &vr_out, &mut y);
        }
        for (j, v) in y.iter().enumerate() {
            assert!(v.is_finite(), "{label}: output {} = {v} at step {k} is not finite", io.outputs[j].0);
        }
        rows.push((u, y));
    }
    rows
}

fn initialize(inst: &mut InstanceCS, label: &str) {
    ok(&format!("{label}: fmi2SetupExperiment"), Common::setup_experiment(inst, None, 0.0, None));
    ok(&format!("{label}: fmi2EnterInitializationMode"), Common::enter_initialization_mode(inst));
    ok(&format!("{label}: fmi2ExitInitializationMode"), Common::exit_initialization_mode(inst));
}

/// Bit-for-bit comparison of two stretches of a run.
fn assert_same(label: &str, first: usize, a: &[(Vec<f64>, Vec<f64>)], b: &[(Vec<f64>, Vec<f64>)], io: &Io) {
    assert_eq!(a.len(), b.len());
    for (k, (ra, rb)) in a.iter().zip(b).enumerate() {
        for (j, (x, y)) in ra.1.iter().zip(&rb.1).enumerate() {
            assert!(
                x.to_bits() == y.to_bits(),
                "{label}: output {} at step {} differs: {x:?} (first run) vs {y:?}",
                io.outputs[j].0,
                first + k
            );
        }
    }
}

fn write_csv(path: &Path, io: &Io, rows: &[(Vec<f64>, Vec<f64>)]) {
    let mut s = String::from("time");
    for (name, _) in io.inputs.iter().chain(&io.outputs) {
        s.push(',');
        s.push_str(name);
    }
    s.push('\n');
    for (k, (u, y)) in rows.iter().enumerate() {
        let t = k as f64 * io.h;
        write!(s, "{t:?}").expect("write to String");
        for v in u.iter().chain(y) {
            write!(s, ",{v:?}").expect("write to String");
        }
        s.push('\n');
    }
    std::fs::write(path, s).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

// ---- test 1: import, run, reset, FMU state -------------------------------------------------

fn import_and_step(fmu: &Path) {
    let id = stem(fmu);
    let import: Fmi2Import = fmi::import::from_path(fmu).unwrap_or_else(|e| panic!("{id}: import failed: {e}"));
    let md = import.model_description();
    assert_eq!(md.fmi_version, "2.0", "{id}: fmiVersion");
    let cs = md.co_simulation.as_ref().unwrap_or_else(|| panic!("{id}: no <CoSimulation> element"));
    assert_eq!(cs.model_identifier, id, "{id}: modelIdentifier differs from the file name");
    let can_state = cs.can_get_and_set_fmu_state.unwrap_or(false);
    let can_serialize = cs.can_serialize_fmu_state.unwrap_or(false);
    let io = io_of(&import);
    if io.outputs.is_empty() {
        println!("{id}: NOTE no Real outputs: the run checks only the step statuses");
    }
    let names: HashSet<&str> = io.inputs.iter().chain(&io.outputs).map(|x| x.0.as_str()).collect();
    assert_eq!(names.len(), io.inputs.len() + io.outputs.len(), "{id}: duplicate variable names");
    println!(
        "{id}: GUID {}, {} Real inputs, {} Real outputs, canGetAndSetFMUstate={can_state}, canSerializeFMUstate={can_serialize}",
        md.guid,
        io.inputs.len(),
        io.outputs.len()
    );

    // instantiate with logging on: the instantiation trace must reach our logger
    let name = format!("{id}-import");
    let mut inst =
        import.instantiate_cs(&name, false, true).unwrap_or_else(|e| panic!("{id}: instantiate_cs failed: {e}"));
    let msgs = take_messages(&name);
    assert!(!msgs.is_empty(), "{id}: loggingOn=true but the logger received nothing from fmi2Instantiate");
    assert!(problems(&msgs).is_empty(), "{id}: instantiation logged problems: {msgs:?}");
    println!("{id}: instantiation logged {} message(s), e.g. {:?}", msgs.len(), msgs[0].text);
    assert_eq!(Common::get_version(&inst), "2.0");
    assert_eq!(Common::get_types_platform(&inst), "default");
    // trace off for the run (errors are still reported)
    ok(&format!("{id}: fmi2SetDebugLogging(false)"), Common::set_debug_logging(&mut inst, false, &[]));

    initialize(&mut inst, &id);
    let rows1 = run(&mut inst, &io, 0, K_STATE, &id);
    let state = if can_state {
        Some(inst.get_fmu_state().unwrap_or_else(|e| panic!("{id}: fmi2GetFMUstate failed: {e:?}")))
    } else {
        println!("{id}: NOTE canGetAndSetFMUstate is false: FMU-state checks skipped");
        None
    };
    let mut rows = rows1;
    rows.extend(run(&mut inst, &io, K_STATE, N - K_STATE, &id));
    assert_eq!(rows.len(), N);
    let msgs = take_messages(&name);
    assert!(problems(&msgs).is_empty(), "{id}: the run logged problems: {msgs:?}");

    // not an error (an output may legitimately not react to these inputs), but worth a look
    for (j, (oname, _)) in io.outputs.iter().enumerate() {
        let y0 = rows[0].1[j];
        if rows.iter().all(|r| r.1[j].to_bits() == y0.to_bits()) {
            println!("{id}: NOTE output {oname} is constant ({y0:?}) over all {N} steps");
        }
    }

    std::fs::create_dir_all(out_dir()).expect("create the CSV folder");
    let csv = out_dir().join(format!("{id}.csv"));
    write_csv(&csv, &io, &rows);
    println!("{id}: {N} steps of {:?} s OK, CSV {}", io.h, csv.display());

    // FMU state: back to step K_STATE, re-run N_RERUN steps, compare bit for bit
    if let Some(state) = &state {
        ok(&format!("{id}: fmi2SetFMUstate"), inst.set_fmu_state(state).into());
        let again = run(&mut inst, &io, K_STATE, N_RERUN, &format!("{id} (restored state)"));
        assert_same(&format!("{id} (restored state)"), K_STATE, &rows[K_STATE..K_STATE + N_RERUN], &again, &io);
        if can_serialize {
            let bytes =
                inst.serialize_fmu_state(state).unwrap_or_else(|e| panic!("{id}: fmi2SerializeFMUstate failed: {e:?}"));
            let copy = inst
                .deserialize_fmu_state(&bytes)
                .unwrap_or_else(|e| panic!("{id}: fmi2DeSerializeFMUstate failed: {e:?}"));
            ok(&format!("{id}: fmi2SetFMUstate (deserialized)"), inst.set_fmu_state(&copy).into());
            let again = run(&mut inst, &io, K_STATE, N_RERUN, &format!("{id} (deserialized state)"));
            assert_same(&format!("{id} (deserialized state)"), K_STATE, &rows[K_STATE..K_STATE + N_RERUN], &again, &io);
            println!(
                "{id}: FMU state get/set and serialize ({} bytes)/deserialize: {N_RERUN} steps bit-identical",
                bytes.len()
            );
        } else {
            println!("{id}: NOTE canSerializeFMUstate is false: serialization check skipped");
            println!("{id}: FMU state get/set: {N_RERUN} steps bit-identical");
        }
    }

    // fmi2Terminate, fmi2Reset, then the first N_RERUN steps again
    ok(&format!("{id}: fmi2Terminate"), Common::terminate(&mut inst));
    ok(&format!("{id}: fmi2Reset"), Common::reset(&mut inst));
    initialize(&mut inst, &format!("{id} (after reset)"));
    let again = run(&mut inst, &io, 0, N_RERUN, &format!("{id} (after reset)"));
    assert_same(&format!("{id} (after reset)"), 0, &rows[..N_RERUN], &again, &io);
    println!("{id}: fmi2Reset: first {N_RERUN} steps bit-identical");
    ok(&format!("{id}: fmi2Terminate"), Common::terminate(&mut inst));
    let msgs = take_messages(&name);
    assert!(problems(&msgs).is_empty(), "{id}: state/reset checks logged problems: {msgs:?}");
    drop(inst); // fmi2FreeFMUstate of the saved states, fmi2FreeInstance
}

#[test]
fn every_fmu_imports_and_steps() {
    install_logger();
    let fmus = fmus();
    // a CSV of an FMU that no longer exists would make the fmpy comparison fail: drop it
    let ids: HashSet<String> = fmus.iter().map(|p| stem(p)).collect();
    if let Ok(entries) = std::fs::read_dir(out_dir()) {
        for p in entries.filter_map(|e| e.ok().map(|e| e.path())) {
            if p.extension().is_some_and(|x| x == "csv") && !ids.contains(&stem(&p)) {
                println!("removing stale {}", p.display());
                std::fs::remove_file(&p).unwrap_or_else(|e| panic!("cannot remove {}: {e}", p.display()));
            }
        }
    }
    for fmu in &fmus {
        import_and_step(fmu);
    }
}

// ---- test 1b: every FMI 3.0 FMU, bit for bit its FMI 2.0 twin -------------------------------

/// Runs `f` as the only FMI 3.0 part: every FMI 3.0 message meanwhile is filed under `owner`.
fn fmi3_part<R>(owner: &str, f: impl FnOnce() -> R) -> R {
    let _one_at_a_time = FMI3.lock().unwrap_or_else(|e| e.into_inner());
    *FMI3_OWNER.lock().unwrap_or_else(|e| e.into_inner()) = owner.to_owned();
    let r = f();
    FMI3_OWNER.lock().unwrap_or_else(|e| e.into_inner()).clear();
    r
}

fn import3(fmu: &Path) -> Fmi3Import {
    let bytes = std::fs::read(fmu).unwrap_or_else(|e| panic!("{}: {e}", fmu.display()));
    cosim_runner::fmu::fmi3_import(&bytes).unwrap_or_else(|e| panic!("{}: FMI 3.0 import failed: {e}", fmu.display()))
}

/// The Float64 inputs and outputs (model-description order) and the step, as `io_of` for 2.0.
fn io3_of(import: &Fmi3Import) -> Io {
    let md = import.model_description();
    let pick = |c: Causality3| -> Vec<(String, u32)> {
        md.model_variables
            .variables
            .iter()
            .filter_map(|v| match v {
                // the scalars (the array outputs 3.0 adds have no 2.0 twin column; tests/test_fmi3.py)
                Variable::Float64(x) if x.causality() == c && x.dimensions().is_empty() => {
                    Some((x.name().to_owned(), x.value_reference()))
                }
                _ => None,
            })
            .collect()
    };
    let ts = md.model_variables.variables.iter().find_map(|v| match v {
        Variable::Float64(x) if x.name() == "Ts" && x.causality() == Causality3::Parameter => {
            x.start.as_ref().and_then(|s| s.0.first().copied())
        }
        _ => None,
    });
    let h = ts.map_or(H, |ts| ts * (H / ts).round().max(1.0));
    Io { inputs: pick(Causality3::Input), outputs: pick(Causality3::Output), h }
}

fn initialize3(inst: &mut InstanceCS3, label: &str) {
    ok3(&format!("{label}: fmi3EnterInitializationMode"), Common3::enter_initialization_mode(inst, None, 0.0, None));
    ok3(&format!("{label}: fmi3ExitInitializationMode"), Common3::exit_initialization_mode(inst));
}

fn import_and_step3(fmu: &Path) {
    let id = stem(fmu);
    let import = import3(fmu);
    let md = import.model_description();
    assert_eq!(md.fmi_version, "3.0", "{id}: fmiVersion");
    let cs = md.co_simulation.as_ref().unwrap_or_else(|| panic!("{id}: no <CoSimulation> element"));
    assert_eq!(cs.model_identifier, id, "{id}: modelIdentifier differs from the file name");
    assert!(!md.instantiation_token.is_empty(), "{id}: no instantiationToken");
    let io = io3_of(&import);

    // the FMI 2.0 twin: the same variables in the same order, the same step
    let twin = fmu_dir().join(format!("{id}.fmu"));
    let import2: Fmi2Import =
        fmi::import::from_path(&twin).unwrap_or_else(|e| panic!("{id}: import of its FMI 2.0 twin failed: {e}"));
    let io2 = io_of(&import2);
    assert_eq!(io.inputs.iter().map(|x| &x.0).collect::<Vec<_>>(), io2.inputs.iter().map(|x| &x.0).collect::<Vec<_>>());
    assert_eq!(
        io.outputs.iter().map(|x| &x.0).collect::<Vec<_>>(),
        io2.outputs.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    assert_eq!(io.h.to_bits(), io2.h.to_bits(), "{id}: step");
    let name2 = format!("{id}-twin");
    let mut inst2 = import2.instantiate_cs(&name2, false, false).unwrap_or_else(|e| panic!("{id}: twin: {e}"));
    initialize(&mut inst2, &format!("{id} (FMI 2.0 twin)"));
    let rows2 = run(&mut inst2, &io2, 0, N, &format!("{id} (FMI 2.0 twin)"));
    drop(inst2);
    assert!(problems(&take_messages(&name2)).is_empty(), "{id}: the FMI 2.0 twin logged problems");

    let name = format!("{id}-import3");
    fmi3_part(&name, || {
        let mut inst = import
            .instantiate_cs(&name, false, true, false, false, &[])
            .unwrap_or_else(|e| panic!("{id}: fmi3InstantiateCoSimulation failed: {e}"));
        let msgs = take_messages(&name);
        assert!(
            !msgs.is_empty(),
            "{id}: loggingOn=true but the logger received nothing from fmi3InstantiateCoSimulation"
        );
        assert!(problems(&msgs).is_empty(), "{id}: instantiation logged problems: {msgs:?}");
        assert_eq!(Common3::get_version(&inst), "3.0");
        ok3(&format!("{id}: fmi3SetDebugLogging(false)"), Common3::set_debug_logging(&mut inst, false, &[]));

        initialize3(&mut inst, &id);
        let rows = run(&mut inst, &io, 0, N, &format!("{id} (FMI 3.0)"));
        let msgs = take_messages(&name);
        assert!(problems(&msgs).is_empty(), "{id}: the FMI 3.0 run logged problems: {msgs:?}");
        for (k, (r3, r2)) in rows.iter().zip(&rows2).enumerate() {
            assert_eq!(bits(&r3.0), bits(&r2.0), "{id}: inputs of step {k} differ");
        }
        assert_same(&format!("{id} (FMI 3.0 against FMI 2.0)"), 0, &rows2, &rows, &io);
        let dir = out_dir().join("fmi3");
        std::fs::create_dir_all(&dir).expect("create the FMI 3.0 CSV folder");
        let csv = dir.join(format!("{id}.csv"));
        write_csv(&csv, &io, &rows);
        println!("{id}: FMI 3.0, {N} steps of {:?} s bit-identical to FMI 2.0, CSV {}", io.h, csv.display());
        if cs.can_get_and_set_fmu_state == Some(true) {
            println!(
                "{id}: NOTE the fmi crate 0.8.0 has no FMI 3.0 FMU-state calls (compiled out): state checks skipped"
            );
        }

        ok3(&format!("{id}: fmi3Terminate"), Common3::terminate(&mut inst));
        ok3(&format!("{id}: fmi3Reset"), Common3::reset(&mut inst));
        initialize3(&mut inst, &format!("{id} (FMI 3.0, after reset)"));
        let again = run(&mut inst, &io, 0, N_RERUN, &format!("{id} (FMI 3.0, after reset)"));
        assert_same(&format!("{id} (FMI 3.0, after reset)"), 0, &rows[..N_RERUN], &again, &io);
        ok3(&format!("{id}: fmi3Terminate"), Common3::terminate(&mut inst));
        drop(inst);
        let msgs = take_messages(&name);
        assert!(problems(&msgs).is_empty(), "{id}: FMI 3.0 reset checks logged problems: {msgs:?}");
    });
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn every_fmi3_fmu_imports_and_steps_as_its_fmi2_twin() {
    install_logger();
    let fmus3 = fmus3();
    let ids: HashSet<String> = fmus3.iter().map(|p| stem(p)).collect();
    if let Ok(entries) = std::fs::read_dir(out_dir().join("fmi3")) {
        for p in entries.filter_map(|e| e.ok().map(|e| e.path())) {
            if p.extension().is_some_and(|x| x == "csv") && !ids.contains(&stem(&p)) {
                println!("removing stale {}", p.display());
                std::fs::remove_file(&p).unwrap_or_else(|e| panic!("cannot remove {}: {e}", p.display()));
            }
        }
    }
    let twins: HashSet<String> = fmus().iter().map(|p| stem(p)).collect();
    assert_eq!(ids, twins, "the FMI 3.0 FMUs and the FMI 2.0 ones differ");
    for fmu in &fmus3 {
        import_and_step3(fmu);
    }
}

/// The crate's own FMI 3.0 import refuses our model descriptions for the `unit` attribute of
/// Float64 (fmi-schema 0.8.0 does not declare it). Our descriptions are valid FMI 3.0 (fmpy's
/// schema validation, tests/test_fmi3_descriptions.py): when an update of the crate reads them,
/// this test fails and the workaround (cosim_runner::fmu::fmi3_import) can go.
#[test]
fn fmi3_model_descriptions_need_the_workaround() {
    for fmu in fmus3() {
        let id = stem(&fmu);
        match fmi::import::from_path::<Fmi3Import>(&fmu) {
            Err(e) => {
                let msg = format!("{e:?}");
                assert!(
                    msg.contains("FmiFloat64") && msg.contains("unit"),
                    "{id}: the crate refuses it for another reason: {msg}"
                );
                println!("{id}: the fmi crate's own FMI 3.0 import refuses it: {e}");
            }
            Ok(_) => panic!("{id}: the fmi crate now reads our FMI 3.0 model description: drop the workaround"),
        }
    }
}

// ---- test 2: wrong GUID and wrong call order are errors, not crashes ------------------------

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("create dir");
    for e in std::fs::read_dir(from).expect("read dir") {
        let e = e.expect("dir entry");
        let target = to.join(e.file_name());
        if e.file_type().expect("file type").is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).expect("copy file");
        }
    }
}

fn has_error(msgs: &[Msg], needle: &str) -> bool {
    msgs.iter().any(|m| m.level == log::Level::Error && m.text.contains(needle))
}

fn misuse(fmu: &Path) {
    let id = stem(fmu);
    let import: Fmi2Import = fmi::import::from_path(fmu).unwrap_or_else(|e| panic!("{id}: import failed: {e}"));
    let io = io_of(&import);
    let guid = import.model_description().guid.clone();

    // 1. wrong GUID: the same unpacked FMU, its model description with another GUID
    let xml =
        std::fs::read_to_string(import.archive_path().join("modelDescription.xml")).expect("modelDescription.xml");
    assert!(xml.contains(&guid));
    let wrong_guid = "{00000000-0000-0000-0000-000000000000}";
    let dir = tempfile::Builder::new().prefix("fmi-import-wrong-guid").tempdir().expect("temp dir");
    copy_dir(import.archive_path(), dir.path());
    let xml = xml.replace(&guid, wrong_guid);
    std::fs::write(dir.path().join("modelDescription.xml"), &xml).expect("write modelDescription.xml");
    let wrong = Fmi2Import::new(dir, &xml).unwrap_or_else(|e| panic!("{id}: import with another GUID failed: {e}"));
    assert_eq!(wrong.model_description().guid, wrong_guid);
    let name = format!("{id}-wrong-guid");
    match wrong.instantiate_cs(&name, false, false) {
        Err(fmi::Error::Instantiation) => {}
        Err(e) => panic!("{id}: wrong GUID: expected Error::Instantiation, got {e}"),
        Ok(i) => panic!("{id}: an instance with a wrong GUID was created: {i:?}"),
    }
    let msgs = take_messages(&name);
    assert!(has_error(&msgs, "unknown fmuGUID"), "{id}: wrong GUID: no error message naming the GUID: {msgs:?}");
    println!("{id}: wrong GUID refused: {:?}", msgs[0].text);
    drop(wrong);

    // 2. wrong call order on a good instance, which must stay usable afterwards
    let name = format!("{id}-misuse");
    let mut inst =
        import.instantiate_cs(&name, false, false).unwrap_or_else(|e| panic!("{id}: instantiate_cs failed: {e}"));
    let mut y = vec![0.0; io.outputs.len()];
    let vr_out: Vec<u32> = io.outputs.iter().map(|x| x.1).collect();
    match inst.do_step(0.0, H, true) {
        Err(Fmi2Error::Error) => {}
        other => panic!("{id}: fmi2DoStep before initialization returned {other:?}, expected fmi2Error"),
    }
    match inst.get_real(&vr_out, &mut y) {
        Err(Fmi2Error::Error) => {}
        other => panic!("{id}: fmi2GetReal before fmi2EnterInitializationMode returned {other:?}, expected fmi2Error"),
    }
    match Common::exit_initialization_mode(&mut inst) {
        Err(Fmi2Error::Error) => {}
        other => panic!("{id}: fmi2ExitInitializationMode before Enter returned {other:?}, expected fmi2Error"),
    }
    match Common::terminate(&mut inst) {
        Err(Fmi2Error::Error) => {}
        other => panic!("{id}: fmi2Terminate before initialization returned {other:?}, expected fmi2Error"),
    }
    let msgs = take_messages(&name);
    assert!(
        has_error(&msgs, "fmi2DoStep: illegal call sequence"),
        "{id}: no call-sequence error for fmi2DoStep: {msgs:?}"
    );
    assert!(
        has_error(&msgs, "fmi2GetReal: illegal call sequence"),
        "{id}: no call-sequence error for fmi2GetReal: {msgs:?}"
    );
    println!("{id}: doStep before init refused: {:?}", msgs[0].text);

    // the refused calls changed nothing: the normal sequence works
    initialize(&mut inst, &format!("{id} (after misuse)"));
    match Common::enter_initialization_mode(&mut inst) {
        Err(Fmi2Error::Error) => {}
        other => panic!("{id}: a second fmi2EnterInitializationMode returned {other:?}, expected fmi2Error"),
    }
    // a communication point that does not match the FMU's time is refused too
    match inst.do_step(0.5, H, true) {
        Err(Fmi2Error::Error) => {}
        other => panic!("{id}: fmi2DoStep at a wrong communication point returned {other:?}, expected fmi2Error"),
    }
    let rows = run(&mut inst, &io, 0, 3, &format!("{id} (after misuse)"));
    assert_eq!(rows.len(), 3);
    let msgs = take_messages(&name);
    assert!(has_error(&msgs, "fmi2EnterInitializationMode: illegal call sequence"), "{id}: {msgs:?}");
    assert!(has_error(&msgs, "does not match the instance time"), "{id}: {msgs:?}");
    assert_eq!(problems(&msgs).len(), 2, "{id}: unexpected messages: {msgs:?}");
    ok(&format!("{id}: fmi2Terminate"), Common::terminate(&mut inst));
    drop(inst);
}

#[test]
fn wrong_guid_and_wrong_call_order_are_errors() {
    install_logger();
    for fmu in fmus() {
        misuse(&fmu);
    }
}

// ---- test 2b: the same for FMI 3.0: wrong instantiation token, wrong call order ---------------

fn misuse3(fmu: &Path) {
    let id = stem(fmu);
    let import = import3(fmu);
    let io = io3_of(&import);
    let token = import.model_description().instantiation_token.clone();

    // 1. wrong instantiation token: the same unpacked FMU, its description with another token
    let xml =
        std::fs::read_to_string(import.archive_path().join("modelDescription.xml")).expect("modelDescription.xml");
    assert!(xml.contains(&token));
    let wrong_token = "{00000000-0000-0000-0000-000000000000}";
    let dir = tempfile::Builder::new().prefix("fmi-import-wrong-token").tempdir().expect("temp dir");
    copy_dir(import.archive_path(), dir.path());
    let xml = xml.replace(&token, wrong_token);
    std::fs::write(dir.path().join("modelDescription.xml"), &xml).expect("write modelDescription.xml");
    let for_crate = cosim_runner::fmu::fmi3_description_for_the_crate(&xml).expect("rewrite");
    let wrong =
        Fmi3Import::new(dir, &for_crate).unwrap_or_else(|e| panic!("{id}: import with another token failed: {e}"));
    let name = format!("{id}-wrong-token");
    fmi3_part(&name, || {
        match wrong.instantiate_cs(&name, false, false, false, false, &[]) {
            Err(fmi::Error::Instantiation) => {}
            Err(e) => panic!("{id}: wrong token: expected Error::Instantiation, got {e}"),
            Ok(_) => panic!("{id}: an instance with a wrong instantiation token was created"),
        }
        let msgs = take_messages(&name);
        assert!(
            has_error(&msgs, &format!("unknown instantiationToken {wrong_token}")),
            "{id}: wrong token: no error message naming it: {msgs:?}"
        );
        println!("{id}: wrong instantiation token refused: {:?}", msgs[0].text);
    });
    drop(wrong);

    // 2. wrong call order on a good instance, which must stay usable afterwards
    let name = format!("{id}-misuse3");
    fmi3_part(&name, || {
        let mut inst = import
            .instantiate_cs(&name, false, false, false, false, &[])
            .unwrap_or_else(|e| panic!("{id}: fmi3InstantiateCoSimulation failed: {e}"));
        let (mut ev, mut term, mut early, mut last) = (false, false, false, 0.0);
        match inst.do_step(0.0, H, true, &mut ev, &mut term, &mut early, &mut last) {
            Err(Fmi3Error::Error) => {}
            other => panic!("{id}: fmi3DoStep before initialization returned {other:?}, expected fmi3Error"),
        }
        match Common3::exit_initialization_mode(&mut inst) {
            Err(Fmi3Error::Error) => {}
            other => panic!("{id}: fmi3ExitInitializationMode before Enter returned {other:?}, expected fmi3Error"),
        }
        let msgs = take_messages(&name);
        assert!(
            has_error(&msgs, "fmi3DoStep: illegal call sequence"),
            "{id}: no call-sequence error for fmi3DoStep: {msgs:?}"
        );
        assert!(
            has_error(&msgs, "fmi3ExitInitializationMode: illegal call sequence"),
            "{id}: no call-sequence error for fmi3ExitInitializationMode: {msgs:?}"
        );
        initialize3(&mut inst, &format!("{id} (FMI 3.0, after misuse)"));
        match Common3::enter_initialization_mode(&mut inst, None, 0.0, None) {
            Err(Fmi3Error::Error) => {}
            other => panic!("{id}: a second fmi3EnterInitializationMode returned {other:?}, expected fmi3Error"),
        }
        match inst.do_step(0.5, H, true, &mut ev, &mut term, &mut early, &mut last) {
            Err(Fmi3Error::Error) => {}
            other => panic!("{id}: fmi3DoStep at a wrong communication point returned {other:?}, expected fmi3Error"),
        }
        let rows = run(&mut inst, &io, 0, 3, &format!("{id} (FMI 3.0, after misuse)"));
        assert_eq!(rows.len(), 3);
        let msgs = take_messages(&name);
        assert!(has_error(&msgs, "fmi3EnterInitializationMode: illegal call sequence"), "{id}: {msgs:?}");
        assert!(has_error(&msgs, "does not match the instance time"), "{id}: {msgs:?}");
        assert_eq!(problems(&msgs).len(), 2, "{id}: unexpected messages: {msgs:?}");
        ok3(&format!("{id}: fmi3Terminate"), Common3::terminate(&mut inst));
    });
}

#[test]
fn fmi3_wrong_token_and_wrong_call_order_are_errors() {
    install_logger();
    for fmu in fmus3() {
        misuse3(&fmu);
    }
}
