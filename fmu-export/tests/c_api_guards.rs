//! Two guards of the layer, through the C API of both versions, on a model of this test's own
//! (no FMU of the workspace does this on purpose):
//! - the panic guard: a model that panics inside `do_step` makes the call return Fatal (never
//!   unwinding into the importer), the FMI 3.0 logger is told the panic's message, and afterwards
//!   the instance refuses everything with Fatal except being freed; other instances go on;
//! - every state the FMU hands out it takes back: a step whose output is non-finite puts the
//!   instance in the Error state, where the state is saved only if the model would accept it
//!   restored (this model does not accept a NaN output, as the AMDM circuit does not accept a NaN
//!   filter state: the call fuzzer found that case).
use std::ffi::{CStr, CString};
use std::os::raw::{c_char, c_void};
use std::sync::Mutex;

use fmu_export::fmi2::api as a2;
use fmu_export::fmi2::types::fmi2CallbackFunctions;
use fmu_export::fmi3::api as a3;
use fmu_export::vars::{real_input, real_output, Var};
use fmu_export::{Context, Entry, Model, StateInfo, Status};
use serde::{Deserialize, Serialize};

#[derive(Clone, Serialize, Deserialize)]
struct Panicky {
    u: f64,
    y: f64,
}

fn vars() -> Vec<Var<Panicky>> {
    vec![
        real_input(
            "u",
            0.0,
            "1",
            "input; 13 makes the next step panic, 7 its output NaN",
            |m: &Panicky| m.u,
            |m, x| m.u = x,
        ),
        real_output("y", "1", "the input of the last step", |m: &Panicky| m.y),
    ]
}

impl Model for Panicky {
    const MODEL_IDENTIFIER: &'static str = "Panicky";
    const DESCRIPTION: &'static str = "a model whose do_step panics on u = 13";
    const DOCUMENTATION: &'static str = "# Panicky (test model)\n";
    fmu_export::variable_table!(Panicky, vars);

    fn new(_ctx: &Context) -> Result<Self, String> {
        Ok(Panicky { u: 0.0, y: 0.0 })
    }
    fn initialize(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn do_step(&mut self, _t: f64, _h: f64, _n: u64) -> Result<(), String> {
        if self.u == 13.0 {
            panic!("deliberate panic in do_step");
        }
        self.y = if self.u == 7.0 { f64::NAN } else { self.u };
        Ok(())
    }
    fn accept_state(&mut self, _fresh: &Self, _info: &StateInfo) -> Result<(), String> {
        if self.y.is_finite() {
            Ok(())
        } else {
            Err(format!("y = {} is not finite", self.y))
        }
    }
}

static REGISTRY: &[Entry] = &[Entry::of::<Panicky>()];

/// The messages the FMI 3.0 logger received (status, message).
static LOG3: Mutex<Vec<(Status, String)>> = Mutex::new(Vec::new());

unsafe extern "C" fn log3(_env: *mut c_void, status: Status, _category: *const c_char, message: *const c_char) {
    // SAFETY: the layer passes a valid NUL-terminated message
    let m = unsafe { CStr::from_ptr(message) }.to_string_lossy().into_owned();
    LOG3.lock().expect("the log").push((status, m));
}

/// A co-simulation instance of the test model through fmi2Instantiate, no logger, initialised.
unsafe fn ready2(name: &str) -> *mut c_void {
    let name = CString::new(name).expect("no NUL");
    let guid = CString::new((REGISTRY[0].guid)()).expect("no NUL");
    let cb = fmi2CallbackFunctions::default();
    unsafe {
        let c = a2::fmi2Instantiate(REGISTRY, name.as_ptr(), 1, guid.as_ptr(), std::ptr::null(), &cb, 0, 0);
        assert!(!c.is_null());
        assert_eq!(a2::fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), Status::OK);
        assert_eq!(a2::fmi2EnterInitializationMode(c), Status::OK);
        assert_eq!(a2::fmi2ExitInitializationMode(c), Status::OK);
        c
    }
}

/// The same through fmi3InstantiateCoSimulation, logging to [`LOG3`].
unsafe fn ready3(name: &str) -> *mut c_void {
    let name = CString::new(name).expect("no NUL");
    let token = CString::new((REGISTRY[0].instantiation_token)()).expect("no NUL");
    unsafe {
        let c = a3::fmi3InstantiateCoSimulation(
            REGISTRY,
            name.as_ptr(),
            token.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(log3),
            None,
        );
        assert!(!c.is_null());
        assert_eq!(a3::fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0), Status::OK);
        assert_eq!(a3::fmi3ExitInitializationMode(c), Status::OK);
        c
    }
}

#[test]
fn a_panic_in_fmi2_do_step_is_fatal_and_only_free_is_allowed() {
    let vr = [0u32];
    unsafe {
        let (c, other) = (ready2("p2"), ready2("p2-other"));
        assert_eq!(a2::fmi2DoStep(c, 0.0, 1e-3, 1), Status::OK);
        assert_eq!(a2::fmi2SetReal(c, vr.as_ptr(), 1, [13.0].as_ptr()), Status::OK);
        assert_eq!(a2::fmi2DoStep(c, 1e-3, 1e-3, 1), Status::Fatal, "the panic must come back as fmi2Fatal");
        let mut y = [0.0];
        assert_eq!(a2::fmi2GetReal(c, [1u32].as_ptr(), 1, y.as_mut_ptr()), Status::Fatal);
        assert_eq!(a2::fmi2DoStep(c, 1e-3, 1e-3, 1), Status::Fatal);
        assert_eq!(a2::fmi2Reset(c), Status::Fatal);
        // the other instance goes on
        assert_eq!(a2::fmi2SetReal(other, vr.as_ptr(), 1, [2.0].as_ptr()), Status::OK);
        assert_eq!(a2::fmi2DoStep(other, 0.0, 1e-3, 1), Status::OK);
        assert_eq!(a2::fmi2GetReal(other, [0u32].as_ptr(), 1, y.as_mut_ptr()), Status::OK);
        a2::fmi2FreeInstance(c);
        a2::fmi2FreeInstance(other);
    }
}

#[test]
fn a_panic_in_fmi3_do_step_is_fatal_logged_and_only_free_is_allowed() {
    let (u, y) = (1u32, 2u32); // FMI 3.0 references: table index + 1
    let (mut e, mut term, mut early, mut last) = (false, false, false, 0.0);
    unsafe {
        let c = ready3("p3");
        assert_eq!(a3::fmi3SetFloat64(c, [u].as_ptr(), 1, [13.0].as_ptr(), 1), Status::OK);
        let s = a3::fmi3DoStep(c, 0.0, 1e-3, true, &mut e, &mut term, &mut early, &mut last);
        assert_eq!(s, Status::Fatal, "the panic must come back as fmi3Fatal");
        {
            let log = LOG3.lock().expect("the log");
            assert!(
                log.iter().any(|(st, m)| *st == Status::Fatal
                    && m.contains("fmi3DoStep")
                    && m.contains("deliberate panic in do_step")),
                "no fatal message naming the panic: {log:?}"
            );
        }
        let mut v = [0.0];
        assert_eq!(a3::fmi3GetFloat64(c, [y].as_ptr(), 1, v.as_mut_ptr(), 1), Status::Fatal);
        assert_eq!(a3::fmi3Reset(c), Status::Fatal);
        assert!(LOG3.lock().expect("the log").iter().any(|(_, m)| m.contains("only fmi3FreeInstance is allowed")));
        a3::fmi3FreeInstance(c);
    }
}

#[test]
fn in_the_error_state_a_state_that_would_not_be_restored_is_not_saved() {
    let (mut e, mut term, mut early, mut last) = (false, false, false, 0.0);
    unsafe {
        let c = ready3("e3");
        // a state saved before the error
        let mut before: *mut c_void = std::ptr::null_mut();
        assert_eq!(a3::fmi3GetFMUState(c, &mut before), Status::OK);
        assert_eq!(a3::fmi3SetFloat64(c, [1u32].as_ptr(), 1, [7.0].as_ptr(), 1), Status::OK);
        let s = a3::fmi3DoStep(c, 0.0, 1e-3, true, &mut e, &mut term, &mut early, &mut last);
        assert_eq!(s, Status::Error, "a NaN output is an error");
        let mut st: *mut c_void = std::ptr::null_mut();
        assert_eq!(a3::fmi3GetFMUState(c, &mut st), Status::Error, "a state it would refuse was saved");
        assert!(st.is_null());
        assert!(LOG3.lock().expect("the log").iter().any(|(_, m)| m.contains("fmi3GetFMUState")
            && m.contains("in the Error state")
            && m.contains("y = NaN is not finite")));
        // the state saved before the error brings the instance back
        assert_eq!(a3::fmi3SetFMUState(c, before), Status::OK);
        assert_eq!(a3::fmi3SetFloat64(c, [1u32].as_ptr(), 1, [2.0].as_ptr(), 1), Status::OK);
        assert_eq!(a3::fmi3DoStep(c, 0.0, 1e-3, true, &mut e, &mut term, &mut early, &mut last), Status::OK);
        assert_eq!(a3::fmi3FreeFMUState(c, &mut before), Status::OK);
        a3::fmi3FreeInstance(c);
    }
    // the same rule under the 2.0 names
    unsafe {
        let c = ready2("e2");
        assert_eq!(a2::fmi2SetReal(c, [0u32].as_ptr(), 1, [7.0].as_ptr()), Status::OK);
        assert_eq!(a2::fmi2DoStep(c, 0.0, 1e-3, 1), Status::Error);
        let mut st: *mut c_void = std::ptr::null_mut();
        assert_eq!(a2::fmi2GetFMUstate(c, &mut st), Status::Error);
        assert_eq!(a2::fmi2Reset(c), Status::OK);
        a2::fmi2FreeInstance(c);
    }
}
