//! Comb-finger sensing capacitance of the case-B micro-scanner (dissertation §4.3.1 and §4.5.2,
//! Eq. 63–64, 71, 74–75; SPEC §3.2, §5.2). Pure math: no FMI types, no allocation.
//!
//! # Readout (Eq. 71)
//!
//! A DC transimpedance stage with feedback resistance R_s and electrode bias V_bias turns the
//! motion current V_bias·dC_s/dt into
//!
//! ```text
//! y_cap = −R_s·V_bias·(dC_s/dθ)·ω = h_cap(θ)·ω,      h_cap(θ) = −R_s·V_bias·dC_s/dθ   (71)
//! ```
//!
//! ([`comb_readout`]). C_s has its maximum at the threshold angle θ_th (0.0037 rad identified,
//! §4.4.2), where h_cap changes sign: that zero crossing is what the threshold detector finds.
//!
//! # Profiles ([`CombProfile`])
//!
//! **Gaussian** (the dissertation's fit, §4.4.2 and [64]; centred at θ_th per SPEC §5.2):
//!
//! ```text
//! C_s(θ) = C0·exp(−((θ − θ_th)/θ0)²) + Cb
//! dC_s/dθ = −2·(θ − θ_th)/θ0² · C0·exp(−((θ − θ_th)/θ0)²)
//! ```
//!
//! **Logistic gain** (Eq. 74, written about θ_th as SPEC §5.2 says — the dump's Eq. 74 is centred
//! at 0 because it is stated in the threshold frame):
//!
//! ```text
//! ĥ_cap(θ) = N_g·(1/(1 + e^{−N_θ·(θ − θ_th)}) − ½) = ½·N_g·tanh(N_θ·(θ − θ_th)/2)      (74)
//! ```
//!
//! N_g [V·s/rad] is the gain normalisation (ĥ saturates at ±N_g/2), N_θ [1/rad] the angle
//! normalisation (the slope at θ_th is dĥ/dθ = N_g·N_θ/4). **N_θ here is an absolute slope
//! parameter in 1/rad.** The dissertation sweeps "N_θ from 0.2 to 5" around the identified
//! baseline (Fig. 4.6b, 4.7) without stating the baseline's value or unit; this module reads
//! those numbers as *multipliers* of a baseline N0 and leaves N0 to the caller (the tests use
//! N0 = 200 /rad, a logistic core of width ≈ 4/N0 = 20 mrad, i.e. the gain saturates a few
//! θ_th away from the threshold, as in Fig. 4.7).
//!
//! The capacitance is the integral of the gain (Eq. 75), fixed by C_s(θ_th) = C0 + Cb (SPEC):
//!
//! ```text
//! C_s(θ) = C0 + Cb − 1/(R_s·V_bias) · ∫_{θ_th}^{θ} ĥ_cap(s) ds                          (75)
//! ```
//!
//! With x = θ − θ_th and u = N_θ·x, the softplus primitive ∫(σ(N s) − ½) ds =
//! (ln(1 + e^{N x}) − ln 2)/N − x/2 collapses to
//!
//! ```text
//! ∫_0^x ĥ_cap = N_g·ln cosh(N_θ·x/2) / N_θ        (ln(1+eᵘ) − ln 2 − u/2 = ln cosh(u/2))
//! ```
//!
//! which is ≥ 0 on both sides of θ_th (for N_g·N_θ > 0), so C_s(θ_th) = C0 + Cb is the
//! maximum, and dC_s/dθ = −ĥ_cap/(R_s·V_bias), hence h_cap = ĥ_cap exactly. Note that the
//! logistic capacitance is not bounded: beyond the core (|x| ≫ 1/N_θ) it falls linearly,
//! C_s ≈ C0 + Cb − N_g·(|x|/2 − ln 2/N_θ)/(R_s·V_bias); it is a local model of the threshold
//! region, as in the dissertation.
//!
//! **Numerics of ln cosh v** ([`ln_cosh`]): a Taylor series
//! v²/2 − v⁴/12 + v⁶/45 − 17v⁸/2520 + 31v¹⁰/14175 for |v| < 0.05 (truncation < 2e-16
//! relative), ½·ln1p(sinh²v) for 0.05 ≤ |v| < 20 (no cancellation: every step is relatively
//! accurate), and |v| − ln 2 + ln1p(e^{−2|v|}) beyond (no overflow). The integral itself is
//! formed as N_g·(x/2)·(ln cosh v)/v so that neither a tiny nor a huge N_θ under- or overflows.
//! The gain uses tanh, its slope sech² = 4e^{−2|v|}/(1 + e^{−2|v|})². All values stay finite for
//! |N_θ·x| far beyond 1e4.

use serde::{Deserialize, Serialize};
use std::f64::consts::LN_2;

/// Sensing-capacitance profile of the comb electrodes (SPEC §5.2). All fields SI.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum CombProfile {
    /// C_s = C0·exp(−((θ − θ_th)/θ0)²) + Cb.
    Gaussian {
        /// Peak capacitance above the bias, C0 \[F\].
        c0: f64,
        /// Angular width θ0 \[rad\] (> 0).
        theta0: f64,
        /// Capacitance bias Cb \[F\].
        cb: f64,
        /// Threshold angle θ_th \[rad\] (the maximum).
        theta_th: f64,
    },
    /// Logistic gain ĥ = N_g·(σ(N_θ·(θ − θ_th)) − ½) of Eq. 74, C_s from its integral (Eq. 75)
    /// with C_s(θ_th) = C0 + Cb.
    Logistic {
        /// Gain normalisation N_g \[V·s/rad\]; ĥ saturates at ±N_g/2.
        n_g: f64,
        /// Angle normalisation N_θ \[1/rad\] (absolute; see module doc).
        n_theta: f64,
        /// Threshold angle θ_th \[rad\].
        theta_th: f64,
        /// C0 \[F\]: with Cb, the peak capacitance C0 + Cb at θ_th.
        c0: f64,
        /// Cb \[F\].
        cb: f64,
        /// Transimpedance feedback resistance R_s \[Ω\] (10 MΩ in Table 4.2).
        r_s: f64,
        /// Electrode bias V_bias \[V\] (10 V in Table 4.2).
        v_bias: f64,
    },
}

/// ln cosh v for any finite v, accurate to a few ulp relative (module doc); even in v.
pub fn ln_cosh(v: f64) -> f64 {
    let a = v.abs();
    if a < 0.05 {
        let u = a * a;
        u * (0.5
            + u * (-1.0 / 12.0 + u * (1.0 / 45.0 + u * (-17.0 / 2520.0 + u * (31.0 / 14175.0)))))
    } else if a < 20.0 {
        let s = a.sinh();
        0.5 * (s * s).ln_1p()
    } else {
        a - LN_2 + (-2.0 * a).exp().ln_1p()
    }
}

/// (ln cosh v)/v, odd in v, 0 at v = 0; no underflow for tiny |v|.
fn ln_cosh_over(v: f64) -> f64 {
    let a = v.abs();
    if a < 0.05 {
        let u = a * a;
        v * (0.5
            + u * (-1.0 / 12.0 + u * (1.0 / 45.0 + u * (-17.0 / 2520.0 + u * (31.0 / 14175.0)))))
    } else {
        ln_cosh(v) / v
    }
}

/// The logistic sensor gain of Eq. 74 at x = θ − θ_th: ĥ = N_g·(1/(1+e^{−N_θ·x}) − ½)
/// = ½·N_g·tanh(N_θ·x/2) \[V·s/rad\].
pub fn logistic_gain(n_g: f64, n_theta: f64, x: f64) -> f64 {
    0.5 * n_g * (0.5 * n_theta * x).tanh()
}

/// dĥ/dθ of Eq. 74 at x = θ − θ_th: N_g·N_θ·σ·(1 − σ) = ¼·N_g·N_θ·sech²(N_θ·x/2).
pub fn logistic_gain_slope(n_g: f64, n_theta: f64, x: f64) -> f64 {
    let e = (-(n_theta * x).abs()).exp();
    n_g * n_theta * e / ((1.0 + e) * (1.0 + e))
}

/// ∫_0^x ĥ(s) ds of Eq. 74–75 in closed form: N_g·ln cosh(N_θ·x/2)/N_θ \[V·s\]
/// (= N_g·(x/2)·(ln cosh v)/v with v = N_θ·x/2; 0 for N_θ = 0, the limit).
pub fn logistic_gain_integral(n_g: f64, n_theta: f64, x: f64) -> f64 {
    n_g * 0.5 * x * ln_cosh_over(0.5 * n_theta * x)
}

impl CombProfile {
    /// (C_s \[F\], dC_s/dθ \[F/rad\]) at θ.
    #[inline]
    pub fn eval(&self, theta: f64) -> (f64, f64) {
        let (c, d, _) = self.eval2(theta);
        (c, d)
    }

    /// (C_s, dC_s/dθ, d²C_s/dθ²) at θ — the curvature is what a full EKF Jacobian of
    /// y = h_cap(θ)·ω needs (∂y/∂θ = −R_s·V_bias·C_s''·ω).
    ///
    /// Gaussian: with u = (θ − θ_th)/θ0, g = C0·e^{−u²}:
    /// C = g + Cb, C' = −2u·g/θ0, C'' = (4u² − 2)·g/θ0².
    /// Logistic: C = C0 + Cb − ∫ĥ/(R_s·V_bias), C' = −ĥ/(R_s·V_bias), C'' = −ĥ'/(R_s·V_bias).
    #[inline]
    pub fn eval2(&self, theta: f64) -> (f64, f64, f64) {
        match *self {
            CombProfile::Gaussian {
                c0,
                theta0,
                cb,
                theta_th,
            } => {
                let u = (theta - theta_th) / theta0;
                let g = c0 * (-u * u).exp();
                (
                    g + cb,
                    -2.0 * u * g / theta0,
                    (4.0 * u * u - 2.0) * g / (theta0 * theta0),
                )
            }
            CombProfile::Logistic {
                n_g,
                n_theta,
                theta_th,
                c0,
                cb,
                r_s,
                v_bias,
            } => {
                let x = theta - theta_th;
                let k = 1.0 / (r_s * v_bias);
                (
                    c0 + cb - k * logistic_gain_integral(n_g, n_theta, x),
                    -k * logistic_gain(n_g, n_theta, x),
                    -k * logistic_gain_slope(n_g, n_theta, x),
                )
            }
        }
    }

    /// The threshold angle θ_th, where C_s is maximal and dC_s/dθ = 0.
    pub fn theta_th(&self) -> f64 {
        match *self {
            CombProfile::Gaussian { theta_th, .. } | CombProfile::Logistic { theta_th, .. } => {
                theta_th
            }
        }
    }

    /// Checks that every field is finite and the profile is well posed (θ0 > 0;
    /// R_s·V_bias ≠ 0). C_s has its maximum at θ_th when C0 > 0 (Gaussian) or N_g·N_θ > 0
    /// (logistic); other signs are accepted (a minimum at θ_th).
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            CombProfile::Gaussian {
                c0,
                theta0,
                cb,
                theta_th,
            } => {
                if ![c0, theta0, cb, theta_th].iter().all(|v| v.is_finite()) {
                    return Err(format!(
                        "Gaussian comb profile needs finite C0, theta0, Cb, theta_th; got {c0}, {theta0}, {cb}, {theta_th}"
                    ));
                }
                if theta0 <= 0.0 {
                    return Err(format!(
                        "Gaussian comb profile needs theta0 > 0, got {theta0}"
                    ));
                }
                Ok(())
            }
            CombProfile::Logistic {
                n_g,
                n_theta,
                theta_th,
                c0,
                cb,
                r_s,
                v_bias,
            } => {
                if ![n_g, n_theta, theta_th, c0, cb, r_s, v_bias]
                    .iter()
                    .all(|v| v.is_finite())
                {
                    return Err(format!(
                        "logistic comb profile needs finite N_g, N_theta, theta_th, C0, Cb, R_s, V_bias; got {n_g}, {n_theta}, {theta_th}, {c0}, {cb}, {r_s}, {v_bias}"
                    ));
                }
                if r_s * v_bias == 0.0 {
                    return Err(format!(
                        "logistic comb profile needs R_s·V_bias ≠ 0, got R_s = {r_s}, V_bias = {v_bias}"
                    ));
                }
                Ok(())
            }
        }
    }
}

/// Transimpedance readout of Eq. 71: y_cap = −R_s·V_bias·(dC_s/dθ)·ω \[V\].
#[inline]
pub fn comb_readout(dc_dtheta: f64, omega: f64, r_s: f64, v_bias: f64) -> f64 {
    -r_s * v_bias * dc_dtheta * omega
}

#[cfg(test)]
mod tests {
    use super::*;
    use mems_core::quadrature::integrate_rel;

    const R_S: f64 = 10e6;
    const V_BIAS: f64 = 10.0;
    const THETA_TH: f64 = 0.0037;
    /// Baseline angle normalisation N0 [1/rad] (module doc), swept ×0.2, ×1, ×5.
    const N0: f64 = 200.0;
    /// N_g [V·s/rad]: ĥ saturates at ±6.25 mV·s/rad, which at the 0.15 rad, 625 Hz motion of
    /// Table 4.2 (ω ≤ 589 rad/s) gives |y_cap| ≈ 3.7 V ≈ 85·σ_n.
    const N_G: f64 = 0.0125;

    fn gaussian() -> CombProfile {
        CombProfile::Gaussian {
            c0: 10e-12,
            theta0: 0.1,
            cb: 5e-12,
            theta_th: THETA_TH,
        }
    }

    fn logistic(n_theta: f64) -> CombProfile {
        CombProfile::Logistic {
            n_g: N_G,
            n_theta,
            theta_th: THETA_TH,
            c0: 10e-12,
            cb: 10e-12,
            r_s: R_S,
            v_bias: V_BIAS,
        }
    }

    fn profiles() -> Vec<CombProfile> {
        vec![
            gaussian(),
            CombProfile::Gaussian {
                c0: 5.71e-12,
                theta0: 0.2,
                cb: 9.79e-12,
                theta_th: THETA_TH,
            },
            logistic(0.2 * N0),
            logistic(N0),
            logistic(5.0 * N0),
        ]
    }

    #[test]
    fn ln_cosh_branches() {
        // Even, 0 at 0, continuous across the branch switches (each side evaluated by the
        // neighbouring formula too), asymptote for huge v.
        assert_eq!(ln_cosh(0.0), 0.0);
        for &v in &[1e-300, 1e-8, 0.01, 0.3, 3.0, 30.0, 5e3] {
            assert_eq!(ln_cosh(v), ln_cosh(-v));
        }
        let ser = |a: f64| {
            let u = a * a;
            u * (0.5
                + u * (-1.0 / 12.0
                    + u * (1.0 / 45.0 + u * (-17.0 / 2520.0 + u * (31.0 / 14175.0)))))
        };
        let mid = |a: f64| 0.5 * (a.sinh() * a.sinh()).ln_1p();
        let asy = |a: f64| a - LN_2 + (-2.0 * a).exp().ln_1p();
        for &a in &[0.049, 0.05, 0.051] {
            assert!((ser(a) - mid(a)).abs() <= 4e-16 * mid(a));
        }
        for &a in &[19.9, 20.0, 20.1] {
            assert!((asy(a) - mid(a)).abs() <= 4e-16 * mid(a));
        }
        assert!((ln_cosh(1e-8) - 5e-17).abs() < 1e-31);
        assert!((ln_cosh(5e3) - (5e3 - LN_2)).abs() < 1e-12);
        // ln cosh(1) = 0.4337808304830271 (reference value).
        assert!((ln_cosh(1.0) - 0.433_780_830_483_027_1).abs() < 1e-16);
    }

    /// C is maximal at θ_th on a dense grid over ±0.2 rad, equals C0 + Cb there, and dC/dθ = 0.
    #[test]
    fn maximum_at_threshold() {
        for p in profiles() {
            let (c_th, d_th) = p.eval(THETA_TH);
            assert_eq!(d_th, 0.0, "{p:?}");
            let peak = match p {
                CombProfile::Gaussian { c0, cb, .. } | CombProfile::Logistic { c0, cb, .. } => {
                    c0 + cb
                }
            };
            assert_eq!(c_th, peak);
            let n = 40_000;
            for i in 0..=n {
                let th = THETA_TH - 0.2 + 0.4 * i as f64 / n as f64;
                let (c, d) = p.eval(th);
                assert!(c <= c_th, "{p:?}: C({th}) = {c} > C(θ_th) = {c_th}");
                // The slope sign says the same: rising below θ_th, falling above.
                if th > THETA_TH + 1e-12 {
                    assert!(d < 0.0);
                } else if th < THETA_TH - 1e-12 {
                    assert!(d > 0.0);
                }
            }
        }
    }

    /// dC/dθ and d²C/dθ² match central differences with δ = 1e-6 rad. The truncation error is
    /// δ²/6·|C'''| (≤ 1e-12·0.17·N_θ²·max|C'| for the logistic, ≤ 1e-12·12/θ0²·max|C'| for
    /// the Gaussian) and the rounding error ≈ 2ε·|C|/δ ≈ 1e-20 F/rad; the tolerance
    /// 2e-7·max|C'| (resp. 2e-7·max|C''| for the curvature, from differences of C') covers
    /// both with margin up to N_θ = 1000 /rad.
    #[test]
    fn derivatives_match_finite_differences() {
        let d = 1e-6;
        for p in profiles() {
            let grid: Vec<f64> = (0..=2000)
                .map(|i| THETA_TH - 0.2 + 0.4 * i as f64 / 2000.0)
                .collect();
            let dmax = grid.iter().map(|&t| p.eval(t).1.abs()).fold(0.0, f64::max);
            let d2max = grid.iter().map(|&t| p.eval2(t).2.abs()).fold(0.0, f64::max);
            for &t in &grid {
                let (_, c1, c2) = p.eval2(t);
                let fd1 = (p.eval(t + d).0 - p.eval(t - d).0) / (2.0 * d);
                let fd2 = (p.eval(t + d).1 - p.eval(t - d).1) / (2.0 * d);
                assert!(
                    (fd1 - c1).abs() <= 2e-7 * dmax,
                    "{p:?} θ={t}: {c1} vs {fd1}"
                );
                assert!(
                    (fd2 - c2).abs() <= 2e-7 * d2max,
                    "{p:?} θ={t}: {c2} vs {fd2}"
                );
            }
        }
    }

    /// The closed-form logistic integral equals an adaptive Gauss–Kronrod integral of the
    /// gain of Eq. 74 (evaluated in its literal logistic form) to 1e-9 relative over
    /// θ ∈ [−0.2, 0.2], for N_θ ∈ {0.2, 1, 5}·N0; and C_s built from it to 1e-12 relative.
    #[test]
    fn logistic_capacitance_is_integral_of_gain() {
        for &n in &[0.2 * N0, N0, 5.0 * N0] {
            let p = logistic(n);
            let gain = |s: f64| N_G * (1.0 / (1.0 + (-n * (s - THETA_TH)).exp()) - 0.5);
            let mut worst: f64 = 0.0;
            let mut thetas: Vec<f64> = (0..=400).map(|i| -0.2 + 0.4 * i as f64 / 400.0).collect();
            thetas.extend([
                THETA_TH + 1e-6,
                THETA_TH - 1e-6,
                THETA_TH + 1e-3,
                THETA_TH - 1e-3,
            ]);
            for th in thetas {
                if th == THETA_TH {
                    continue;
                }
                let q = integrate_rel(&gain, THETA_TH, th, 1e-11, 30);
                let closed = logistic_gain_integral(N_G, n, th - THETA_TH);
                let rel = ((closed - q) / q).abs();
                worst = worst.max(rel);
                assert!(
                    rel < 1e-9,
                    "N_θ={n} θ={th}: closed {closed} vs quadrature {q}"
                );
                let c_q = 10e-12 + 10e-12 - q / (R_S * V_BIAS);
                let c = p.eval(th).0;
                assert!(((c - c_q) / c_q).abs() < 1e-12);
                // Readout of Eq. 71 with this C' is the modelled gain ĥ itself.
                let h = comb_readout(p.eval(th).1, 1.0, R_S, V_BIAS);
                assert!((h - gain(th)).abs() <= 1e-12 * N_G);
            }
            println!("logistic N_θ = {n} /rad: worst relative error of ∫ĥ vs GK quadrature = {worst:.2e}");
        }
    }

    /// Values stay finite (and on the asymptote) for |N_θ·(θ − θ_th)| up to 1e4 and far
    /// beyond; N_θ → 0 gives the flat limit.
    #[test]
    fn finite_for_extreme_slopes() {
        for &n in &[5e4, -5e4, 1e6, 1e-300, 0.0] {
            let p = logistic(n);
            for i in 0..=400 {
                let th = THETA_TH - 0.2 + 0.4 * i as f64 / 400.0;
                let (c, d, d2) = p.eval2(th);
                assert!(
                    c.is_finite() && d.is_finite() && d2.is_finite(),
                    "N={n} θ={th}"
                );
            }
        }
        // |N x| = 1e4: C = C0 + Cb − N_g·(|x|/2 − ln2/N)/(R_s V_bias), ĥ = ±N_g/2.
        let n = 5e4;
        let x = 0.2;
        let p = logistic(n);
        let (c, d) = p.eval(THETA_TH + x);
        let c_asym = 20e-12 - N_G * (x / 2.0 - LN_2 / n) / (R_S * V_BIAS);
        assert!(((c - c_asym) / c_asym).abs() < 1e-14);
        assert!((d + N_G / 2.0 / (R_S * V_BIAS)).abs() < 1e-25);
        let (c, _) = logistic(0.0).eval(0.1);
        assert_eq!(c, 20e-12);
    }

    #[test]
    fn gaussian_closed_form_and_validation() {
        let p = gaussian();
        let (c, d, d2) = p.eval2(THETA_TH + 0.1);
        let e = (-1.0f64).exp();
        assert!((c - (10e-12 * e + 5e-12)).abs() < 1e-26);
        assert!((d - (-2.0 / 0.1 * 10e-12 * e)).abs() < 1e-24);
        assert!((d2 - (2.0 / 0.01 * 10e-12 * e)).abs() < 1e-22);
        assert!(p.validate().is_ok());
        assert!(logistic(N0).validate().is_ok());
        assert!(CombProfile::Gaussian {
            c0: 1e-12,
            theta0: 0.0,
            cb: 0.0,
            theta_th: 0.0
        }
        .validate()
        .is_err());
        assert!(CombProfile::Logistic {
            n_g: 1.0,
            n_theta: 1.0,
            theta_th: 0.0,
            c0: 0.0,
            cb: 0.0,
            r_s: 0.0,
            v_bias: 10.0
        }
        .validate()
        .is_err());
        assert_eq!(p.theta_th(), THETA_TH);
        let bytes = bincode::serialize(&p).expect("serialize");
        let q: CombProfile = bincode::deserialize(&bytes).expect("deserialize");
        assert_eq!(p, q);
        assert_eq!(comb_readout(-2e-11, 3.0, R_S, V_BIAS), 6e-3);
    }
}
