//! The FMI 3.0 rendering of the same models (issue 18), beside the FMI 2.0 layer and sharing
//! its variable tables, instances and rules: the generated `modelDescription.xml` ([`md`]) and
//! the co-simulation C API ([`api`]); [`crate::export_fmi3!`] exports all of FMI 3.0's functions
//! from a `cdylib` (a shared object can export both versions: their names differ).
pub mod api;
pub mod md;

/// Defines the FMI 3.0 entry points of a shared object for the models of `registry` (a
/// `&[Entry]`), beside [`crate::export_fmi2!`]'s. Every function of the standard is exported
/// (importers bind them all); those of features these FMUs lack log and return fmi3Error.
#[macro_export]
macro_rules! export_fmi3 {
    ($registry:expr) => {
        #[allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
        mod __fmi3_exports {
            use std::os::raw::{c_char, c_void};
            use $crate::fmi2::core::Fmi3LogMessage;
            use $crate::fmi2::types::Status;
            use $crate::fmi3::api::{self, fmi3IntermediateUpdateCallback};

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetVersion() -> *const c_char {
                unsafe { api::fmi3GetVersion() }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: *mut c_void,
                on: bool,
                n: usize,
                cats: *const *const c_char,
            ) -> Status {
                unsafe { api::fmi3SetDebugLogging(c, on, n, cats) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: *const c_char,
                token: *const c_char,
                resources: *const c_char,
                visible: bool,
                logging_on: bool,
                event_mode_used: bool,
                early_return_allowed: bool,
                required: *const u32,
                n_required: usize,
                env: *mut c_void,
                log: Option<Fmi3LogMessage>,
                update: fmi3IntermediateUpdateCallback,
            ) -> *mut c_void {
                unsafe {
                    api::fmi3InstantiateCoSimulation(
                        $registry,
                        name,
                        token,
                        resources,
                        visible,
                        logging_on,
                        event_mode_used,
                        early_return_allowed,
                        required,
                        n_required,
                        env,
                        log,
                        update,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                name: *const c_char,
                _token: *const c_char,
                _resources: *const c_char,
                _visible: bool,
                _logging_on: bool,
                env: *mut c_void,
                log: Option<Fmi3LogMessage>,
            ) -> *mut c_void {
                unsafe { api::refuse_interface("fmi3InstantiateModelExchange", name, env, log) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                name: *const c_char,
                _token: *const c_char,
                _resources: *const c_char,
                _visible: bool,
                _logging_on: bool,
                env: *mut c_void,
                log: Option<Fmi3LogMessage>,
                _clock_update: Option<unsafe extern "C" fn()>,
                _lock: Option<unsafe extern "C" fn()>,
                _unlock: Option<unsafe extern "C" fn()>,
            ) -> *mut c_void {
                unsafe { api::refuse_interface("fmi3InstantiateScheduledExecution", name, env, log) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: *mut c_void) {
                unsafe { api::fmi3FreeInstance(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: *mut c_void,
                td: bool,
                tol: f64,
                t0: f64,
                sd: bool,
                t1: f64,
            ) -> Status {
                unsafe { api::fmi3EnterInitializationMode(c, td, tol, t0, sd, t1) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: *mut c_void) -> Status {
                unsafe { api::fmi3ExitInitializationMode(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: *mut c_void) -> Status {
                unsafe { api::fmi3Terminate(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: *mut c_void) -> Status {
                unsafe { api::fmi3Reset(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: *mut c_void,
                t: f64,
                h: f64,
                no_prior: bool,
                event: *mut bool,
                terminate: *mut bool,
                early: *mut bool,
                last: *mut f64,
            ) -> Status {
                unsafe { api::fmi3DoStep(c, t, h, no_prior, event, terminate, early, last) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                v: *mut f64,
                nv: usize,
            ) -> Status {
                unsafe { api::fmi3GetFloat64(c, vr, nvr, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                v: *const f64,
                nv: usize,
            ) -> Status {
                unsafe { api::fmi3SetFloat64(c, vr, nvr, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                v: *mut i32,
                nv: usize,
            ) -> Status {
                unsafe { api::fmi3GetInt32(c, vr, nvr, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                v: *const i32,
                nv: usize,
            ) -> Status {
                unsafe { api::fmi3SetInt32(c, vr, nvr, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                v: *mut bool,
                nv: usize,
            ) -> Status {
                unsafe { api::fmi3GetBoolean(c, vr, nvr, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                v: *const bool,
                nv: usize,
            ) -> Status {
                unsafe { api::fmi3SetBoolean(c, vr, nvr, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetString(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                v: *mut *const c_char,
                nv: usize,
            ) -> Status {
                unsafe { api::fmi3GetString(c, vr, nvr, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetString(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                v: *const *const c_char,
                nv: usize,
            ) -> Status {
                unsafe { api::fmi3SetString(c, vr, nvr, v, nv) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat32(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *mut f32,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3GetFloat32", "Float32", vr, nvr, api::GET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat32(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *const f32,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3SetFloat32", "Float32", vr, nvr, api::SET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt8(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *mut i8,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3GetInt8", "Int8", vr, nvr, api::GET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt8(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *const i8,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3SetInt8", "Int8", vr, nvr, api::SET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt8(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *mut u8,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3GetUInt8", "UInt8", vr, nvr, api::GET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt8(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *const u8,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3SetUInt8", "UInt8", vr, nvr, api::SET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt16(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *mut i16,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3GetInt16", "Int16", vr, nvr, api::GET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt16(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *const i16,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3SetInt16", "Int16", vr, nvr, api::SET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt16(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *mut u16,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3GetUInt16", "UInt16", vr, nvr, api::GET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt16(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *const u16,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3SetUInt16", "UInt16", vr, nvr, api::SET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt32(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *mut u32,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3GetUInt32", "UInt32", vr, nvr, api::GET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt32(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *const u32,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3SetUInt32", "UInt32", vr, nvr, api::SET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt64(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *mut i64,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3GetInt64", "Int64", vr, nvr, api::GET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt64(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *const i64,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3SetInt64", "Int64", vr, nvr, api::SET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt64(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *mut u64,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3GetUInt64", "UInt64", vr, nvr, api::GET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt64(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _v: *const u64,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3SetUInt64", "UInt64", vr, nvr, api::SET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _s: *mut usize,
                _v: *mut *const u8,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3GetBinary", "Binary", vr, nvr, api::GET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                c: *mut c_void,
                vr: *const u32,
                nvr: usize,
                _s: *const usize,
                _v: *const *const u8,
                _nv: usize,
            ) -> Status {
                unsafe { api::no_such_type(c, "fmi3SetBinary", "Binary", vr, nvr, api::SET_MASK) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(c: *mut c_void, s: *mut *mut c_void) -> Status {
                unsafe { api::fmi3GetFMUState(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(c: *mut c_void, s: *mut c_void) -> Status {
                unsafe { api::fmi3SetFMUState(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(c: *mut c_void, s: *mut *mut c_void) -> Status {
                unsafe { api::fmi3FreeFMUState(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: *mut c_void,
                s: *mut c_void,
                n: *mut usize,
            ) -> Status {
                unsafe { api::fmi3SerializedFMUStateSize(c, s, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: *mut c_void,
                s: *mut c_void,
                b: *mut u8,
                n: usize,
            ) -> Status {
                unsafe { api::fmi3SerializeFMUState(c, s, b, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: *mut c_void,
                b: *const u8,
                n: usize,
                s: *mut *mut c_void,
            ) -> Status {
                unsafe { api::fmi3DeserializeFMUState(c, b, n, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: *mut c_void) -> Status {
                unsafe { api::unsupported(c, "fmi3EnterEventMode", "no event mode (hasEventMode=\"false\")") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterStepMode(c: *mut c_void) -> Status {
                unsafe {
                    api::unsupported(
                        c,
                        "fmi3EnterStepMode",
                        "no event mode: the instance enters step mode by fmi3ExitInitializationMode",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterConfigurationMode(c: *mut c_void) -> Status {
                unsafe { api::unsupported(c, "fmi3EnterConfigurationMode", "no structural parameters") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitConfigurationMode(c: *mut c_void) -> Status {
                unsafe { api::unsupported(c, "fmi3ExitConfigurationMode", "no structural parameters") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: *mut c_void) -> Status {
                unsafe { api::unsupported(c, "fmi3EnterContinuousTimeMode", "co-simulation only (no model exchange)") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(c: *mut c_void) -> Status {
                unsafe { api::unsupported(c, "fmi3EvaluateDiscreteStates", "no event mode (hasEventMode=\"false\")") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: *mut c_void,
                _a: *mut bool,
                _b: *mut bool,
                _c3: *mut bool,
                _d: *mut bool,
                _e: *mut bool,
                _f: *mut f64,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3UpdateDiscreteStates", "no event mode (hasEventMode=\"false\")") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
                c: *mut c_void,
                _a: bool,
                _b: *mut bool,
                _c3: *mut bool,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3CompletedIntegratorStep", "co-simulation only (no model exchange)") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(c: *mut c_void, _t: f64) -> Status {
                unsafe {
                    api::unsupported(
                        c,
                        "fmi3SetTime",
                        "co-simulation only (no model exchange): time advances by fmi3DoStep",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(c: *mut c_void, _x: *const f64, _n: usize) -> Status {
                unsafe { api::unsupported(c, "fmi3SetContinuousStates", "co-simulation only (no model exchange)") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
                c: *mut c_void,
                _x: *mut f64,
                _n: usize,
            ) -> Status {
                unsafe {
                    api::unsupported(c, "fmi3GetContinuousStateDerivatives", "co-simulation only (no model exchange)")
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(c: *mut c_void, _x: *mut f64, _n: usize) -> Status {
                unsafe { api::unsupported(c, "fmi3GetEventIndicators", "co-simulation only (no model exchange)") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(c: *mut c_void, _x: *mut f64, _n: usize) -> Status {
                unsafe { api::unsupported(c, "fmi3GetContinuousStates", "co-simulation only (no model exchange)") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
                c: *mut c_void,
                _x: *mut f64,
                _n: usize,
            ) -> Status {
                unsafe {
                    api::unsupported(c, "fmi3GetNominalsOfContinuousStates", "co-simulation only (no model exchange)")
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(c: *mut c_void, _n: *mut usize) -> Status {
                unsafe {
                    api::unsupported(c, "fmi3GetNumberOfEventIndicators", "co-simulation only (no model exchange)")
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(c: *mut c_void, _n: *mut usize) -> Status {
                unsafe {
                    api::unsupported(c, "fmi3GetNumberOfContinuousStates", "co-simulation only (no model exchange)")
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ActivateModelPartition(c: *mut c_void, _clock: u32, _t: f64) -> Status {
                unsafe { api::unsupported(c, "fmi3ActivateModelPartition", "no scheduled execution") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(c: *mut c_void, _vr: *const u32, _n: usize, _v: *mut bool) -> Status {
                unsafe { api::unsupported(c, "fmi3GetClock", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _v: *const bool,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3SetClock", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalDecimal(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _i: *mut f64,
                _q: *mut i32,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3GetIntervalDecimal", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalFraction(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _counters: *mut u64,
                _r: *mut u64,
                _q: *mut i32,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3GetIntervalFraction", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftDecimal(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _s: *mut f64,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3GetShiftDecimal", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftFraction(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _counters: *mut u64,
                _r: *mut u64,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3GetShiftFraction", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalDecimal(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _i: *const f64,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3SetIntervalDecimal", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalFraction(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _counters: *const u64,
                _r: *const u64,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3SetIntervalFraction", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftDecimal(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _s: *const f64,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3SetShiftDecimal", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftFraction(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _counters: *const u64,
                _r: *const u64,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3SetShiftFraction", "no clocks") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
                c: *mut c_void,
                _u: *const u32,
                _nu: usize,
                _k: *const u32,
                _nk: usize,
                _s: *const f64,
                _ns: usize,
                _v: *mut f64,
                _nv: usize,
            ) -> Status {
                unsafe {
                    api::unsupported(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives=\"false\"")
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetAdjointDerivative(
                c: *mut c_void,
                _u: *const u32,
                _nu: usize,
                _k: *const u32,
                _nk: usize,
                _s: *const f64,
                _ns: usize,
                _v: *mut f64,
                _nv: usize,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives=\"false\"") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetOutputDerivatives(
                c: *mut c_void,
                _vr: *const u32,
                _n: usize,
                _o: *const i32,
                _v: *mut f64,
                _nv: usize,
            ) -> Status {
                unsafe { api::unsupported(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=\"0\"") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
                c: *mut c_void,
                _vr: u32,
                _n: *mut usize,
            ) -> Status {
                unsafe {
                    api::unsupported(
                        c,
                        "fmi3GetNumberOfVariableDependencies",
                        "no dependency information (the model structure lists none)",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetVariableDependencies(
                c: *mut c_void,
                _vr: u32,
                _e: *mut usize,
                _i: *mut u32,
                _ei: *mut usize,
                _k: *mut i32,
                _n: usize,
            ) -> Status {
                unsafe {
                    api::unsupported(
                        c,
                        "fmi3GetVariableDependencies",
                        "no dependency information (the model structure lists none)",
                    )
                }
            }
        }
    };
}
