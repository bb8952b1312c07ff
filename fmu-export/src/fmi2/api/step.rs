//! Stepping, the status functions, and the optional functions no FMU supports (they log and
//! return fmi2Error).
#![allow(clippy::missing_safety_doc)]
use super::super::core::{mask, st};
use super::super::types::*;
use super::call;

// ---- unsupported optional functions ------------------------------------------------------

pub unsafe fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _u: *const fmi2ValueReference,
    _nu: usize,
    _k: *const fmi2ValueReference,
    _nk: usize,
    _dk: *const f64,
    _du: *mut f64,
) -> Status {
    unsafe {
        call(c, "fmi2GetDirectionalDerivative", mask::DIRECTIONAL_DERIVATIVE, |inst| {
            inst.error("fmi2GetDirectionalDerivative", "not supported (providesDirectionalDerivative=\"false\")")
        })
    }
}

pub unsafe fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _o: *const fmi2Integer,
    _v: *const f64,
) -> Status {
    unsafe {
        call(c, "fmi2SetRealInputDerivatives", mask::INPUT_DERIVATIVES, |inst| {
            inst.error(
                "fmi2SetRealInputDerivatives",
                "not supported (canInterpolateInputs=\"false\"); pass rates as the explicit inputs these FMUs declare",
            )
        })
    }
}

pub unsafe fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _o: *const fmi2Integer,
    _v: *mut f64,
) -> Status {
    unsafe {
        call(c, "fmi2GetRealOutputDerivatives", mask::OUTPUT_DERIVATIVES, |inst| {
            inst.error("fmi2GetRealOutputDerivatives", "not supported (maxOutputDerivativeOrder=\"0\")")
        })
    }
}

pub unsafe fn fmi2CancelStep(c: fmi2Component) -> Status {
    unsafe {
        call(c, "fmi2CancelStep", mask::CANCEL_STEP, |inst| {
            inst.error(
                "fmi2CancelStep",
                "not supported: fmi2DoStep always completes synchronously (canRunAsynchronuously=\"false\")",
            )
        })
    }
}

// ---- stepping ----------------------------------------------------------------------------

pub(crate) unsafe fn fmi2DoStep_as(
    f: &'static str,
    c: fmi2Component,
    t: f64,
    h: f64,
    _no_prior: fmi2Boolean,
) -> Status {
    unsafe {
        call(c, f, mask::DO_STEP, |inst| {
            let F = f;
            if !(h.is_finite() && h > 0.0) {
                return inst.error(F, &format!("communicationStepSize must be positive and finite, got {h}"));
            }
            if !t.is_finite() || !inst.clock.matches(t, h) {
                return inst.error(
                    F,
                    &format!("currentCommunicationPoint {t:?} does not match the instance time {:?}", inst.clock.now()),
                );
            }
            let n = match inst.slave.sample_time() {
                Some(ts) if !(ts.is_finite() && ts > 0.0) => {
                    return inst.error(F, &format!("the sample time Ts = {ts:?} is not a positive finite number"));
                }
                Some(ts) => {
                    let k = (h / ts).round();
                    // written so that NaN fails; at most 2^40 samples per step
                    if !(k >= 1.0 && k <= (1u64 << 40) as f64 && (h - k * ts).abs() <= 1e-9 * h) {
                        return inst.error(F, &format!(
                            "communicationStepSize {h:?} is not a positive integer multiple of the sample time Ts = {ts:?} (h/Ts = {:?}, relative tolerance 1e-9)", h / ts
                        ));
                    }
                    k as u64
                }
                None => 1,
            };
            let now = inst.clock.now();
            // a model validates before it changes anything: a refused step loses nothing
            if let Err(e) = inst.slave.do_step(now, h, n) {
                return inst.error(F, &e);
            }
            inst.clock.advance(h);
            inst.dirty = false;
            if let Some(w) = inst.slave.take_warning() {
                inst.log(Status::Warning, &format!("{F}: {w}"));
            }
            if let Some((name, x)) = inst.slave.nonfinite_output() {
                inst.state = st::ERROR;
                return inst.error(F, &format!("output {name} evaluated to {x} at t = {:?}", inst.clock.now()));
            }
            Status::OK
        })
    }
}

pub unsafe fn fmi2DoStep(c: fmi2Component, t: f64, h: f64, _no_prior: fmi2Boolean) -> Status {
    unsafe { fmi2DoStep_as("fmi2DoStep", c, t, h, _no_prior) }
}

pub unsafe fn fmi2GetStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Status) -> Status {
    unsafe {
        call(c, "fmi2GetStatus", mask::STATUS, |inst| {
            if value.is_null() {
                return inst.error("fmi2GetStatus", "value is NULL");
            }
            if kind == fmi2DoStepStatus {
                *value = Status::OK;
                return Status::OK;
            }
            inst.log(Status::Discard, &format!("fmi2GetStatus: status kind {kind} is not provided"));
            Status::Discard
        })
    }
}

pub unsafe fn fmi2GetRealStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut f64) -> Status {
    unsafe {
        call(c, "fmi2GetRealStatus", mask::STATUS, |inst| {
            if value.is_null() {
                return inst.error("fmi2GetRealStatus", "value is NULL");
            }
            if kind == fmi2LastSuccessfulTime {
                *value = inst.clock.now();
                return Status::OK;
            }
            inst.log(Status::Discard, &format!("fmi2GetRealStatus: status kind {kind} is not provided"));
            Status::Discard
        })
    }
}

pub unsafe fn fmi2GetIntegerStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Integer) -> Status {
    unsafe {
        call(c, "fmi2GetIntegerStatus", mask::STATUS, |inst| {
            let _ = value;
            inst.log(Status::Discard, &format!("fmi2GetIntegerStatus: status kind {kind} is not provided"));
            Status::Discard
        })
    }
}

pub unsafe fn fmi2GetBooleanStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Boolean) -> Status {
    unsafe {
        call(c, "fmi2GetBooleanStatus", mask::STATUS, |inst| {
            if value.is_null() {
                return inst.error("fmi2GetBooleanStatus", "value is NULL");
            }
            if kind == fmi2Terminated {
                *value = fmi2False;
                return Status::OK;
            }
            inst.log(Status::Discard, &format!("fmi2GetBooleanStatus: status kind {kind} is not provided"));
            Status::Discard
        })
    }
}

pub unsafe fn fmi2GetStringStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2String) -> Status {
    unsafe {
        call(c, "fmi2GetStringStatus", mask::STATUS, |inst| {
            let _ = value;
            inst.log(Status::Discard, &format!("fmi2GetStringStatus: status kind {kind} is not provided"));
            Status::Discard
        })
    }
}
