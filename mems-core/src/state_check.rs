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

/// `value` is bit for bit what the parameters give (`expected`): compared through its bincode
/// encoding, so that NaN fields (a disabled channel's, say) compare equal to themselves.
pub fn same_bits<T: serde::Serialize>(what: &str, value: &T, expected: &T) -> Result<(), String> {
    match (bincode::serialize(value), bincode::serialize(expected)) {
        (Ok(a), Ok(b)) if a == b => Ok(()),
        (Ok(_), Ok(_)) => Err(format!("{what} is not what the parameters give")),
        (Err(e), _) | (_, Err(e)) => Err(format!("{what} cannot be compared: {e}")),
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

/// A time the model keeps agrees with the instance time `now`, to the rounding of sums of
/// steps: 1e-8 relative to the larger of `|now|` and `scale` (pass the magnitude of the
/// absolute times involved, e.g. the start time, and the step: a time since the start computed
/// as a difference of absolute times carries their rounding).
pub fn same_time(what: &str, t: f64, now: f64, scale: f64) -> Result<(), String> {
    let tol = 1e-8 * now.abs().max(scale.abs()) + 1e-12;
    ensure(t.is_finite() && (t - now).abs() <= tol, || {
        format!("{what} = {t:?} s does not match the instance time {now:?} s")
    })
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
        assert!(same_bits("v", &[f64::NAN, 1.0], &[f64::NAN, 1.0]).is_ok());
        assert!(same_bits("v", &[f64::NAN, 1.0], &[f64::NAN, 2.0]).is_err());
        assert!(same_time("t", 1.0 + 1e-12, 1.0, 1e-6).is_ok());
        assert!(same_time("t", 1.0 + 1e-6, 1.0, 1e-6).is_err());
        assert!(same_time("t", 1e-4 + 2e-11, 1e-4, 1e5).is_ok(), "rounding of a large start time");
    }
}
