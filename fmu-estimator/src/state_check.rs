//! Checks of values read back from untrusted bytes (a serialized FMU state): small helpers so
//! that every model states its invariants in one line each, with messages that name the value.
//!
//! Nothing here knows about FMI; the models' `accept_state` (and the cores' `check_restored`)
//! use them.
use std::fmt::Debug;

/// `Err("<what> = <x> is not finite")` unless `x` is finite.
pub fn finite(what: &str, x: f64) -> Result<(), String> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(format!("{what} = {x} is not finite"))
    }
}

/// Every value finite.
pub fn all_finite<'a>(what: &str, xs: impl IntoIterator<Item = &'a f64>) -> Result<(), String> {
    for (i, x) in xs.into_iter().enumerate() {
        if !x.is_finite() {
            return Err(format!("{what}[{i}] = {x} is not finite"));
        }
    }
    Ok(())
}

/// `value` equals what the parameters give (`expected`, from a model built from them).
pub fn same<T: PartialEq + Debug>(what: &str, value: &T, expected: &T) -> Result<(), String> {
    if value == expected {
        Ok(())
    } else {
        Err(format!("{what} ({value:?}) is not what the parameters give ({expected:?})"))
    }
}

/// `Err(msg())` unless `ok`.
pub fn ensure(ok: bool, msg: impl FnOnce() -> String) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(msg())
    }
}

/// A time the model keeps agrees with the instance time `now` (to rounding of `n·h` sums:
/// 1e-9 relative, at least 1 ns·`scale`).
pub fn same_time(what: &str, t: f64, now: f64, scale: f64) -> Result<(), String> {
    let tol = 1e-9 * now.abs().max(scale) + 1e-12;
    ensure(t.is_finite() && (t - now).abs() <= tol, || format!("{what} = {t:?} s does not match the instance time {now:?} s"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_value() {
        assert!(finite("x", 1.0).is_ok());
        assert_eq!(finite("x", f64::NAN).expect_err("nan"), "x = NaN is not finite");
        assert!(all_finite("v", &[1.0, f64::INFINITY]).expect_err("inf").contains("v[1] = inf"));
        assert!(same("n", &3, &4).expect_err("differs").contains("(3)"));
        assert!(same_time("t", 1.0 + 1e-12, 1.0, 1e-6).is_ok());
        assert!(same_time("t", 1.0 + 1e-6, 1.0, 1e-6).is_err());
    }
}
