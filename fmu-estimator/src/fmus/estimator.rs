//! What the three estimator FMUs (`StageEstimator`, `ThresholdEstimator`, `ScannerEstimator`)
//! share, written once: the rows of the a-priori state and of the estimate they output, and the
//! one sample loop with its one rule for a failed sample.
//!
//! **The rule.** A communication step of n samples either takes all n or changes nothing: an
//! `Err` leaves the model as it was (the [`fmu_export::Model`] contract), whatever sample fails.
//! A core's single sample is transactional by itself ([`SampledCore`]: it computes, then
//! commits), so a one-sample step (h = Ts, the co-simulations' case) needs no copy; a step of
//! several samples first copies the core into a backup of the same sizes (no allocation) and
//! restores it if a later sample fails. The FMU's outputs of the step (`O`, plain values) are
//! restored alike.
pub use crate::estimation::{Estimate, InitialState};
use fmu_export::vars::{real_output, real_output_array, real_param, ArrayVar, Var};

/// An estimator FMU, as the shared rows see it.
pub trait EstimatorFmu: 'static {
    fn initial(&self) -> &InitialState;
    fn initial_mut(&mut self) -> &mut InitialState;
    /// The estimate the outputs `theta`, `omega`, `P_theta`, `P_omega` show (at t + h).
    fn estimate(&self) -> &Estimate;
}

/// `impl EstimatorFmu for $fmu` with its initial state at `self.$($init).+` and the estimate it
/// outputs at `self.$est`: `estimator_fmu!(StageEstimator, p.initial, est);`.
macro_rules! estimator_fmu {
    ($fmu:ty, $($init:ident).+, $est:ident) => {
        impl $crate::fmus::estimator::EstimatorFmu for $fmu {
            fn initial(&self) -> &$crate::estimation::InitialState {
                &self.$($init).+
            }
            fn initial_mut(&mut self) -> &mut $crate::estimation::InitialState {
                &mut self.$($init).+
            }
            fn estimate(&self) -> &$crate::estimation::Estimate {
                &self.$est
            }
        }
    };
}
pub(crate) use estimator_fmu;

/// `theta_init`, `omega_init`, `P_theta_init`, `P_omega_init`, with start values `d`.
pub fn initial_state_rows<M: EstimatorFmu>(d: InitialState) -> [Var<M>; 4] {
    [
        real_param(
            "theta_init",
            d.theta,
            "rad",
            "a-priori angle at the start time",
            |m: &M| m.initial().theta,
            |m, x| m.initial_mut().theta = x,
        ),
        real_param(
            "omega_init",
            d.omega,
            "rad/s",
            "a-priori angular velocity at the start time",
            |m: &M| m.initial().omega,
            |m, x| m.initial_mut().omega = x,
        ),
        real_param(
            "P_theta_init",
            d.P_theta,
            "rad2",
            "a-priori variance of the angle at the start time",
            |m: &M| m.initial().P_theta,
            |m, x| m.initial_mut().P_theta = x,
        )
        .bounds(Some(0.0), None),
        real_param(
            "P_omega_init",
            d.P_omega,
            "rad2/s2",
            "a-priori variance of the angular velocity at the start time",
            |m: &M| m.initial().P_omega,
            |m, x| m.initial_mut().P_omega = x,
        )
        .bounds(Some(0.0), None),
    ]
}

/// `theta`, `omega`, `P_theta`, `P_omega`: the estimate at t + h (`theta` described by `what`).
pub fn estimate_rows<M: EstimatorFmu>(what: &'static str) -> [Var<M>; 4] {
    [
        real_output("theta", "rad", what, |m: &M| m.estimate().x[0]),
        real_output("omega", "rad/s", "estimated angular velocity at t + h", |m: &M| m.estimate().x[1]),
        real_output("P_theta", "rad2", "variance of the angle estimate", |m: &M| m.estimate().P[(0, 0)]),
        real_output("P_omega", "rad2/s2", "variance of the angular-velocity estimate", |m: &M| m.estimate().P[(1, 1)]),
    ]
}

/// The FMI 3.0 array outputs of an estimate: `x` = (theta, omega) and `P`, its full 2x2
/// covariance (row-major; the off-diagonal, the angle-rate covariance, has no FMI 2.0 scalar).
pub fn estimate_arrays<M: EstimatorFmu>() -> Vec<ArrayVar<M>> {
    vec![
        real_output_array("x", None, &[2], "the estimate (theta [rad], omega [rad/s]) at t + h: the outputs theta, omega as one array", |m: &M, out| {
            out.copy_from_slice(m.estimate().x.as_slice())
        }),
        real_output_array(
            "P",
            None,
            &[2, 2],
            "covariance of (theta, omega) at t + h, row-major: P_theta [rad2], the angle-rate covariance [rad2/s] twice, P_omega [rad2/s2]",
            |m: &M, out| {
                let p = &m.estimate().P;
                out.copy_from_slice(&[p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]])
            },
        ),
    ]
}

/// A core stepped one sample at a time whose sample, when it fails, leaves it as it was.
pub trait SampledCore {
    /// Becomes a copy of `src` (a core of the same parameters) without allocating.
    fn copy_from(&mut self, src: &Self);
}

impl SampledCore for Estimate {
    fn copy_from(&mut self, src: &Self) {
        *self = *src;
    }
}

/// The one sample loop (see the module doc for its rule): `sample(core, out, k)` takes sample
/// k of `n`; on an `Err` at any sample, `core` and `out` are as they were before the step.
/// `backup` is the copy a step of several samples makes first (made at the first such step,
/// then reused: no allocation after it).
pub fn run_samples<C: SampledCore + Clone, O: Copy>(
    core: &mut C,
    backup: &mut Option<C>,
    out: &mut O,
    n: u64,
    mut sample: impl FnMut(&mut C, &mut O, u64) -> Result<(), String>,
) -> Result<(), String> {
    if n > 1 {
        match backup {
            Some(b) => b.copy_from(core),
            None => *backup = Some(core.clone()),
        }
    }
    let saved = *out;
    for k in 0..n {
        if let Err(e) = sample(core, out, k) {
            if let (true, Some(b)) = (k > 0, backup.as_ref()) {
                core.copy_from(b);
            }
            *out = saved;
            return Err(e);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    /// A core that counts samples and fails at a given one (without changing, as the contract
    /// asks).
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct Counter(u64);
    type Backup = Option<Counter>;
    impl SampledCore for Counter {
        fn copy_from(&mut self, src: &Self) {
            *self = *src;
        }
    }

    #[test]
    fn a_failed_sample_leaves_core_and_outputs_as_they_were() {
        for n in [1u64, 2, 5] {
            for fail_at in 0..n {
                let (mut core, mut backup, mut out): (_, Backup, _) = (Counter(10), None, 0.5f64);
                let r = run_samples(&mut core, &mut backup, &mut out, n, |c, o, k| {
                    if k == fail_at {
                        return Err(format!("sample {k}"));
                    }
                    c.0 += 1;
                    *o += 1.0;
                    Ok(())
                });
                assert_eq!(r, Err(format!("sample {fail_at}")));
                assert_eq!((core, out), (Counter(10), 0.5), "n {n}, failing at {fail_at}");
            }
            let (mut core, mut backup, mut out): (_, Backup, _) = (Counter(10), None, 0.0f64);
            run_samples(&mut core, &mut backup, &mut out, n, |c, o, _| {
                c.0 += 1;
                *o += 1.0;
                Ok(())
            })
            .expect("no failure");
            assert_eq!((core, out), (Counter(10 + n), n as f64));
        }
    }

    #[test]
    fn the_initial_state_names_a_bad_variance() {
        let s = InitialState { theta: 0.0, omega: 0.0, P_theta: 0.0, P_omega: 1.0 };
        assert!(s.validate().expect_err("P_theta").contains("P_theta_init"));
        let s = InitialState { P_theta: 1.0, P_omega: -1.0, ..s };
        assert!(s.validate().expect_err("P_omega").contains("P_omega_init"));
        assert_eq!(InitialState { P_omega: 2.0, ..s }.estimate().P, Matrix2::new(1.0, 0.0, 0.0, 2.0));
    }
}
