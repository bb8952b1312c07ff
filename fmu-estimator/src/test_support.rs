//! What the unit tests of this crate share (compiled for `cargo test` only):
//!
//! - [`alloc_count`]: the test binary's global allocator (`mems_core::alloc_count`), counting per
//!   thread, for the tests that prove a hot path allocates nothing;
//! - [`synthetic`]: synthetic case-B records (comb profile, y_cap of a motion, true crossings),
//!   used by the tests of the DOG detector, of the hybrid EKF and of the ThresholdEstimator FMU;
//! - [`Gap`]: the largest distance between two runs of a two-state filter (the fast paths'
//!   tests against the general steps they replace).
//!
//! The reference quadrature the closed forms are checked against is `mems_core::quadrature`
//! (the library's own reference `capacitance_quadrature` uses it too).

/// The test binary's allocation counter (`mems_core::alloc_count`, this thread only, so that
/// tests running in parallel do not disturb each other): a hot path that must not allocate is
/// called between two readings of [`allocations`](alloc_count::allocations).
pub use mems_core::alloc_count;

#[global_allocator]
static A: alloc_count::Counting = alloc_count::Counting;

/// Largest distance between the estimates of two runs of a two-state filter: x relative to a
/// scale of the motion plus σ (|x| alone is ~0 at a zero crossing), P₀₀ and P₁₁ relative to
/// themselves, P₀₁ relative to √(P₀₀·P₁₁); and the NIS relative to max(NIS, 1).
#[derive(Default, Debug)]
pub struct Gap {
    pub x: f64,
    pub p: f64,
    pub nis: f64,
}

impl Gap {
    /// `a` against the reference `b`, x relative to `scale` (θ, ω) plus σ; `a`'s P must be
    /// symmetric.
    pub fn add(&mut self, a: &crate::estimation::Estimate, b: &crate::estimation::Estimate, scale: &[f64; 2]) {
        for (i, m) in scale.iter().enumerate() {
            self.x = self.x.max((a.x[i] - b.x[i]).abs() / (m + b.P[(i, i)].sqrt()));
        }
        let sd = (b.P[(0, 0)] * b.P[(1, 1)]).sqrt();
        self.p = self
            .p
            .max(((a.P[(0, 0)] - b.P[(0, 0)]) / b.P[(0, 0)]).abs())
            .max(((a.P[(1, 1)] - b.P[(1, 1)]) / b.P[(1, 1)]).abs())
            .max(((a.P[(0, 1)] - b.P[(0, 1)]) / sd).abs());
        assert_eq!(a.P[(0, 1)], a.P[(1, 0)], "P is not symmetric");
    }

    /// The NIS `a` against the reference `b`.
    pub fn nis(&mut self, a: f64, b: f64) {
        self.nis = self.nis.max((a - b).abs() / b.max(1.0));
    }
}

pub mod synthetic {
    //! Synthetic case-B records: the comb profile of the tests, y_cap of a given motion, sinusoidal
    //! and free-decay motions at 500 kHz, the true threshold crossings.
    use crate::sensing::comb::comb_readout;
    use mems_core::noise::Rng;
    use mems_core::profile::CapacitanceProfile;

    pub const FS: f64 = 500e3;
    pub const TS: f64 = 1.0 / FS;
    pub const R_S: f64 = 10e6;
    pub const V_BIAS: f64 = 10.0;
    pub const SIGMA_N: f64 = 0.0435;
    pub const THETA_TH: f64 = 0.0037;

    /// Gaussian comb profile of the tests: C0 = 10 pF, θ0 = 0.1 rad, Cb = 5 pF, θ_th = 3.7 mrad
    /// (|y_cap| ≈ 4.5 V ≈ 100·σ_n at 0.15 rad and 625 Hz).
    pub fn profile() -> CapacitanceProfile {
        CapacitanceProfile::Gaussian { c0: 10e-12, theta0: 0.1, cb: 5e-12, theta_th: THETA_TH }
    }

    /// y_cap of the truth (θ, ω) through `profile`, plus white noise σ_n.
    pub fn readout(
        p: &CapacitanceProfile,
        theta: &[f64],
        omega: &[f64],
        sigma_n: f64,
        rng: &mut Rng,
    ) -> (Vec<f64>, Vec<f64>) {
        let clean: Vec<f64> =
            theta.iter().zip(omega).map(|(&t, &w)| comb_readout(p.eval(t).1, w, R_S, V_BIAS)).collect();
        let noisy = clean.iter().map(|&c| c + rng.gaussian(sigma_n)).collect();
        (clean, noisy)
    }

    /// θ = A·sin(2π·f·t + φ) and ω at t = k·Ts.
    pub fn sinusoid(n: usize, amp: f64, f: f64, phase: f64) -> (Vec<f64>, Vec<f64>) {
        let w = 2.0 * std::f64::consts::PI * f;
        let th = (0..n).map(|k| amp * (w * k as f64 * TS + phase).sin()).collect();
        let om = (0..n).map(|k| amp * w * (w * k as f64 * TS + phase).cos()).collect();
        (th, om)
    }

    /// Free decay θ = A·e^{−ζωn·t}·cos(ωd·t) at t = k·Ts (ωn = 2π·f) and ω.
    pub fn decaying(n: usize, amp: f64, f: f64, zeta: f64) -> (Vec<f64>, Vec<f64>) {
        let wn = 2.0 * std::f64::consts::PI * f;
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let (mut th, mut om) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for k in 0..n {
            let t = k as f64 * TS;
            let (s, c) = (wd * t).sin_cos();
            let e = amp * (-zeta * wn * t).exp();
            th.push(e * c);
            om.push(e * (-zeta * wn * c - wd * s));
        }
        (th, om)
    }

    /// Crossings of θ_th in the truth: (sample before the crossing) + linear-interpolation fraction.
    pub fn true_crossings(theta: &[f64], th: f64) -> Vec<f64> {
        let mut out = Vec::new();
        for k in 0..theta.len().saturating_sub(1) {
            let (a, b) = (theta[k] - th, theta[k + 1] - th);
            if (a < 0.0 && b >= 0.0) || (a > 0.0 && b <= 0.0) {
                out.push(k as f64 + a / (a - b));
            }
        }
        out
    }
}

mod tests {
    use super::alloc_count::allocations;

    /// The counter sees this thread's allocations (so that "0 allocations" proves something).
    #[test]
    fn the_allocation_counter_counts() {
        let before = allocations();
        let v = std::hint::black_box(vec![1u8; 100]);
        assert!(allocations() > before && v.len() == 100);
    }
}
