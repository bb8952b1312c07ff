//! A second, independent FMI 2.0 importer: the `fmi` crate (rust-fmi 0.8) loads and steps every
//! FMU of `$FMU_DIR` (default `<workspace>/build/fmus`).
//!
//! For each `<Id>.fmu` the run writes `<Id>.csv` to `$FMU_IMPORT_OUT` (default
//! `<workspace>/build/import`), which `tests/test_second_importer.py` replays through fmpy.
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

impl log::Log for Collector {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        if r.module_path() == Some("logger") {
            let msg = Msg { instance: r.target().to_owned(), level: r.level(), text: r.args().to_string() };
            MESSAGES.lock().unwrap_or_else(|e| e.into_inner()).push(msg);
        }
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
    let dir = fmu_dir();
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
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

/// `n` steps from step `first` on: per step the inputs, then the outputs after the step.
fn run(inst: &mut InstanceCS, io: &Io, first: usize, n: usize, label: &str) -> Vec<(Vec<f64>, Vec<f64>)> {
    let vr_in: Vec<u32> = io.inputs.iter().map(|x| x.1).collect();
    let vr_out: Vec<u32> = io.outputs.iter().map(|x| x.1).collect();
    let mut rows = Vec::with_capacity(n);
    for k in first..first + n {
        let t = k as f64 * io.h;
        let u: Vec<f64> = (0..vr_in.len()).map(|i| input_signal(i, t)).collect();
        if !u.is_empty() {
            ok(&format!("{label}: fmi2SetReal at step {k}"), inst.set_real(&vr_in, &u));
        }
        ok(&format!("{label}: fmi2DoStep({t:?}, {:?}) at step {k}", io.h), inst.do_step(t, io.h, true));
        let mut y = vec![0.0; vr_out.len()];
        if !y.is_empty() {
            ok(&format!("{label}: fmi2GetReal at step {k}"), inst.get_real(&vr_out, &mut y));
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
