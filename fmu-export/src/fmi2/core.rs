//! Instance lifetime, the call-sequence state machine, logging and time.
use std::ffi::CString;
use std::os::raw::c_void;

use serde::{Deserialize, Serialize};

use super::model::Slave;
use super::types::*;

/// States of the FMI 2.0 co-simulation state machine, as bits for the masks below.
pub mod st {
    pub const INSTANTIATED: u32 = 1 << 1;
    pub const INIT_MODE: u32 = 1 << 2;
    pub const STEP_COMPLETE: u32 = 1 << 3;
    pub const STEP_FAILED: u32 = 1 << 5;
    pub const TERMINATED: u32 = 1 << 7;
    pub const ERROR: u32 = 1 << 8;
    pub const FATAL: u32 = 1 << 9;

    pub fn name(s: u32) -> &'static str {
        match s {
            INSTANTIATED => "Instantiated",
            INIT_MODE => "InitializationMode",
            STEP_COMPLETE => "StepComplete",
            STEP_FAILED => "StepFailed",
            TERMINATED => "Terminated",
            ERROR => "Error",
            FATAL => "Fatal",
            _ => "unknown",
        }
    }

    /// The states of a mask, for messages.
    pub fn names(mask: u32) -> String {
        let all = [INSTANTIATED, INIT_MODE, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR];
        all.iter().filter(|&&s| mask & s != 0).map(|&s| name(s)).collect::<Vec<_>>().join(", ")
    }
}

/// Where each function may be called (FMI 2.0 standard, section 4.2.4 state machine).
pub mod mask {
    use super::st::*;
    const ANY: u32 = INSTANTIATED | INIT_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
    pub const SET_DEBUG_LOGGING: u32 = ANY;
    /// any state at all: an instance can always be freed
    pub const FREE_INSTANCE: u32 = u32::MAX;
    pub const SETUP_EXPERIMENT: u32 = INSTANTIATED;
    pub const ENTER_INIT: u32 = INSTANTIATED;
    pub const EXIT_INIT: u32 = INIT_MODE;
    pub const TERMINATE: u32 = STEP_COMPLETE | STEP_FAILED;
    pub const RESET: u32 = ANY;
    pub const GET: u32 = INIT_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
    pub const SET_REAL: u32 = INSTANTIATED | INIT_MODE | STEP_COMPLETE;
    pub const SET_OTHER: u32 = INSTANTIATED | INIT_MODE | STEP_COMPLETE;
    pub const FMU_STATE: u32 = ANY;
    pub const DIRECTIONAL_DERIVATIVE: u32 = INIT_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
    pub const INPUT_DERIVATIVES: u32 = INSTANTIATED | INIT_MODE | STEP_COMPLETE;
    pub const OUTPUT_DERIVATIVES: u32 = STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
    pub const DO_STEP: u32 = STEP_COMPLETE;
    pub const CANCEL_STEP: u32 = STEP_COMPLETE;
    pub const STATUS: u32 = STEP_COMPLETE | STEP_FAILED | TERMINATED;
}

/// Log categories of [`super::md::LOG_CATEGORIES`], as switches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Categories {
    pub warning: bool,
    pub error: bool,
    pub fatal: bool,
    pub all: bool,
}

impl Categories {
    /// `loggingOn` switches debug logging (warnings and the call trace); errors and fatal
    /// errors are always reported unless their categories are switched off explicitly.
    pub fn new(logging_on: bool) -> Self {
        Categories { warning: logging_on, error: true, fatal: true, all: logging_on }
    }
    pub fn set(&mut self, name: &str, on: bool) -> bool {
        match name {
            "logStatusWarning" => self.warning = on,
            "logStatusError" => self.error = on,
            "logStatusFatal" => self.fatal = on,
            "logAll" => *self = Categories { warning: on, error: on, fatal: on, all: on },
            _ => return false,
        }
        true
    }
}

/// An FMI 3.0 importer's `fmi3LogMessageCallback` (instance environment, status, category,
/// message: a plain string, not a format).
pub type Fmi3LogMessage = unsafe extern "C" fn(
    env: *mut c_void,
    status: Status,
    category: *const std::os::raw::c_char,
    message: *const std::os::raw::c_char,
);

/// The importer's logger, with its environment: an FMI 2.0 `fmi2CallbackLogger` (instance
/// name, printf-style format) or an FMI 3.0 `fmi3LogMessageCallback`.
pub struct Logger {
    pub callback: Option<fmi2CallbackLogger>,
    pub fmi3: Option<Fmi3LogMessage>,
    pub env: *mut c_void,
}

// The environment pointer belongs to the importer; the standard has it passed back unchanged.
unsafe impl Send for Logger {}

/// Turns a message into the logger's format argument: `%` doubled, NUL bytes removed.
pub fn printf_safe(msg: &str) -> CString {
    let escaped: String = msg.replace('%', "%%").chars().filter(|&c| c != '\0').collect();
    CString::new(escaped).unwrap_or_default()
}

impl Logger {
    /// Sends one message. The message is passed as a complete format string with every `%`
    /// doubled, so printf-style loggers print it verbatim, as do loggers that do not format.
    pub fn send(&self, instance: &CString, status: Status, category: &str, msg: &str) {
        if let Some(cb) = self.fmi3 {
            let cat = CString::new(category.replace('\0', "")).unwrap_or_default();
            let m = CString::new(msg.replace('\0', "")).unwrap_or_default();
            // SAFETY: the callback comes from fmi3InstantiateCoSimulation; both strings are
            // valid NUL-terminated strings for the duration of the call.
            unsafe { cb(self.env, status, cat.as_ptr(), m.as_ptr()) };
            return;
        }
        if let Some(cb) = self.callback {
            let cat = CString::new(category.replace('\0', "")).unwrap_or_default();
            let m = printf_safe(msg);
            // SAFETY: the callback comes from the importer's fmi2CallbackFunctions; all
            // pointers are valid NUL-terminated strings for the duration of the call.
            unsafe { cb(self.env, instance.as_ptr(), status, cat.as_ptr(), m.as_ptr()) };
        }
    }
}

/// Communication time as `anchor + n·h`: no accumulated rounding while `h` stays the same.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    pub start: f64,
    pub anchor: f64,
    pub h: f64,
    pub n: u64,
}

impl Clock {
    pub fn new(start: f64) -> Self {
        Clock { start, anchor: start, h: 0.0, n: 0 }
    }
    pub fn now(&self) -> f64 {
        self.anchor + self.n as f64 * self.h
    }
    pub fn advance(&mut self, h: f64) {
        if h.to_bits() != self.h.to_bits() {
            self.anchor = self.now();
            self.h = h;
            self.n = 0;
        }
        self.n += 1;
    }
    /// Does the importer's communication point match our time? Tolerance 1e-9 relative to
    /// the larger of |t| and the step, but never more than 1e-3 of the step (a point a step
    /// off is refused at any time), and never less than 4 ulp of t (the rounding of t0 + n·h).
    pub fn matches(&self, t: f64, h: f64) -> bool {
        let now = self.now();
        let tol = (1e-9 * now.abs().max(h)).min(1e-3 * h).max(4.0 * f64::EPSILON * now.abs());
        (t - now).abs() <= tol
    }

    /// A clock read from untrusted bytes is plausible: finite, non-negative step.
    pub fn is_valid(&self) -> bool {
        self.start.is_finite()
            && self.anchor.is_finite()
            && self.h.is_finite()
            && self.h >= 0.0
            && self.now().is_finite()
    }
}

/// What of the core is part of an FMU state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoreSnapshot {
    pub state: u32,
    pub clock: Clock,
    pub dirty: bool,
    pub stop_time: Option<f64>,
}

pub const INSTANCE_MAGIC: u64 = 0x4D45_4D53_464D_5532; // "MEMSFMU2"
pub const STATE_MAGIC: u64 = 0x4D45_4D53_5354_4154; // "MEMSSTAT"

/// One FMU instance: everything lives here, nothing in globals.
pub struct Instance {
    pub magic: u64,
    pub name: CString,
    pub logger: Logger,
    pub categories: Categories,
    pub state: u32,
    pub clock: Clock,
    pub dirty: bool,
    pub stop_time: Option<f64>,
    pub slave: Box<dyn Slave>,
    /// Strings handed out by fmi2GetString stay valid until the next call.
    pub strings: Vec<CString>,
}

impl CoreSnapshot {
    /// A snapshot read from untrusted bytes holds a state a saved instance can be in.
    pub fn validate(&self) -> Result<(), String> {
        use st::*;
        if ![INSTANTIATED, INIT_MODE, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR].contains(&self.state) {
            return Err(format!("the serialized state holds an invalid state-machine word {:#x}", self.state));
        }
        let c = &self.clock;
        if !c.is_valid() || self.stop_time.is_some_and(|t| !t.is_finite()) {
            return Err("the serialized state holds a non-finite or negative time".into());
        }
        // n·h stays exact enough to be a time: at most 2^53 steps of one size
        if c.n > 1u64 << 53 || (c.n > 0 && c.h == 0.0) {
            return Err(format!("the serialized state holds an impossible clock ({} steps of {:e} s)", c.n, c.h));
        }
        if self.before_initialization() && (c.n != 0 || c.anchor.to_bits() != c.start.to_bits()) {
            return Err(format!(
                "the serialized state is from before initialisation but its clock has advanced (t = {:e} s, start {:e} s)",
                c.now(), c.start
            ));
        }
        Ok(())
    }

    /// Saved in Instantiated or InitializationMode (the model is not initialised).
    pub fn before_initialization(&self) -> bool {
        self.state == st::INSTANTIATED || self.state == st::INIT_MODE
    }
}

fn core_options() -> impl bincode::Options {
    use bincode::Options;
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .with_little_endian()
        .reject_trailing_bytes()
        .with_limit(1 << 16)
}

/// The core snapshot's part of a serialized FMU state.
pub fn encode(s: &CoreSnapshot) -> Result<Vec<u8>, String> {
    use bincode::Options;
    core_options().serialize(s).map_err(|e| e.to_string())
}

/// Reads and validates the core snapshot of a serialized FMU state (untrusted bytes).
pub fn decode(b: &[u8]) -> Result<CoreSnapshot, String> {
    use bincode::Options;
    let core: CoreSnapshot =
        core_options().deserialize(b).map_err(|e| format!("the serialized core state cannot be decoded: {e}"))?;
    core.validate()?;
    Ok(core)
}

impl Instance {
    pub fn log(&self, status: Status, msg: &str) {
        let (on, cat) = match status {
            Status::OK | Status::Pending => (self.categories.all, "logAll"),
            Status::Warning | Status::Discard => (self.categories.warning, "logStatusWarning"),
            Status::Error => (self.categories.error, "logStatusError"),
            Status::Fatal => (self.categories.fatal, "logStatusFatal"),
        };
        if on {
            self.logger.send(&self.name, status, cat, msg);
        }
    }

    /// Logs an error of function `f` and returns fmi2Error.
    pub fn error(&self, f: &str, msg: &str) -> Status {
        self.log(Status::Error, &format!("{f}: {msg}"));
        Status::Error
    }

    pub fn trace(&self, f: &str, msg: impl FnOnce() -> String) {
        if self.categories.all {
            self.log(Status::OK, &format!("{f}: {}", msg()));
        }
    }

    pub fn snapshot(&self) -> CoreSnapshot {
        CoreSnapshot { state: self.state, clock: self.clock, dirty: self.dirty, stop_time: self.stop_time }
    }

    pub fn apply(&mut self, s: &CoreSnapshot) {
        self.state = s.state;
        self.clock = s.clock;
        self.dirty = s.dirty;
        self.stop_time = s.stop_time;
    }

    /// Brings outputs up to date with the inputs (direct feedthrough) before a get.
    pub fn refresh(&mut self) -> Result<(), String> {
        if self.dirty {
            self.slave.calculate()?;
            self.dirty = false;
            if let Some((name, x)) = self.slave.nonfinite_output() {
                return Err(format!("output {name} evaluated to {x}"));
            }
        }
        Ok(())
    }
}

/// A saved FMU state (fmi2GetFMUstate): the model's deep copy and the core's snapshot.
pub struct SavedState {
    pub magic: u64,
    pub interface: u64,
    pub core: CoreSnapshot,
    pub model: Box<dyn std::any::Any + Send>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_is_start_plus_n_h_without_drift() {
        let mut c = Clock::new(0.25);
        for _ in 0..1_000_000 {
            c.advance(1e-7);
        }
        assert_eq!(c.now(), 0.25 + 1_000_000.0 * 1e-7);
        // the importer's t0 + n·h matches exactly; a naive running sum would have drifted
        let mut naive = 0.25f64;
        for _ in 0..1_000_000 {
            naive += 1e-7;
        }
        assert_ne!(naive, c.now());
        assert!(c.matches(0.25 + 1_000_000.0 * 1e-7, 1e-7));
        assert!(c.matches(naive, 1e-7), "a master that sums steps is still accepted");
        assert!(!c.matches(c.now() + 1e-7, 1e-7));
    }

    #[test]
    fn a_step_off_is_refused_at_large_times() {
        for t0 in [1e4, 1e6, 1e9] {
            let mut c = Clock::new(t0);
            c.advance(1e-5);
            assert!(c.matches(t0 + 1e-5, 1e-5));
            assert!(!c.matches(t0 + 2e-5, 1e-5), "t0 = {t0}");
            assert!(!c.matches(t0, 1e-5), "t0 = {t0}");
        }
    }

    #[test]
    fn clock_changes_step_size_from_the_current_time() {
        let mut c = Clock::new(0.0);
        c.advance(0.1);
        c.advance(0.1);
        c.advance(0.05);
        assert!((c.now() - 0.25).abs() < 1e-15);
        assert_eq!(c.anchor, 0.2);
    }

    #[test]
    fn printf_safe_doubles_percent_and_drops_nul() {
        assert_eq!(printf_safe("50% of %s\0x").as_bytes(), b"50%% of %%sx");
    }

    #[test]
    fn categories() {
        let mut c = Categories::new(false);
        assert!(c.error && c.fatal && !c.warning && !c.all);
        assert!(c.set("logStatusWarning", true));
        assert!(c.warning);
        assert!(!c.set("logNothing", true));
        assert!(c.set("logAll", false));
        assert_eq!(c, Categories { warning: false, error: false, fatal: false, all: false });
    }
}
