use super::logistic::*;
use super::*;
use crate::quadrature::integrate_rel;
use std::f64::consts::LN_2;

const R_S: f64 = 10e6;
const V_BIAS: f64 = 10.0;
const THETA_TH: f64 = 0.0037;
/// Baseline angle normalisation N0 [1/rad] (module doc), swept ×0.2, ×1, ×5.
const N0: f64 = 200.0;
/// N_g [V·s/rad]: ĥ saturates at ±6.25 mV·s/rad, which at the 0.15 rad, 625 Hz motion of
/// Table 4.2 (ω ≤ 589 rad/s) gives |y_cap| ≈ 3.7 V ≈ 85·σ_n.
const N_G: f64 = 0.0125;

fn gaussian() -> CapacitanceProfile {
    CapacitanceProfile::Gaussian { c0: 10e-12, theta0: 0.1, cb: 5e-12, theta_th: THETA_TH }
}

fn logistic(n_theta: f64) -> CapacitanceProfile {
    CapacitanceProfile::Logistic {
        n_g: N_G,
        n_theta,
        theta_th: THETA_TH,
        c0: 10e-12,
        cb: 10e-12,
        r_s: R_S,
        v_bias: V_BIAS,
    }
}

fn profiles() -> Vec<CapacitanceProfile> {
    vec![
        gaussian(),
        CapacitanceProfile::Gaussian { c0: 5.71e-12, theta0: 0.2, cb: 9.79e-12, theta_th: THETA_TH },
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
        u * (0.5 + u * (-1.0 / 12.0 + u * (1.0 / 45.0 + u * (-17.0 / 2520.0 + u * (31.0 / 14175.0)))))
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
            CapacitanceProfile::Gaussian { c0, cb, .. } | CapacitanceProfile::Logistic { c0, cb, .. } => c0 + cb,
            _ => unreachable!("comb profiles only"),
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
        let grid: Vec<f64> = (0..=2000).map(|i| THETA_TH - 0.2 + 0.4 * i as f64 / 2000.0).collect();
        let dmax = grid.iter().map(|&t| p.eval(t).1.abs()).fold(0.0, f64::max);
        let d2max = grid.iter().map(|&t| p.eval2(t).2.abs()).fold(0.0, f64::max);
        for &t in &grid {
            let (_, c1, c2) = p.eval2(t);
            let fd1 = (p.eval(t + d).0 - p.eval(t - d).0) / (2.0 * d);
            let fd2 = (p.eval(t + d).1 - p.eval(t - d).1) / (2.0 * d);
            assert!((fd1 - c1).abs() <= 2e-7 * dmax, "{p:?} θ={t}: {c1} vs {fd1}");
            assert!((fd2 - c2).abs() <= 2e-7 * d2max, "{p:?} θ={t}: {c2} vs {fd2}");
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
        thetas.extend([THETA_TH + 1e-6, THETA_TH - 1e-6, THETA_TH + 1e-3, THETA_TH - 1e-3]);
        for th in thetas {
            if th == THETA_TH {
                continue;
            }
            let q = integrate_rel(&gain, THETA_TH, th, 1e-11, 30);
            let closed = logistic_gain_integral(N_G, n, th - THETA_TH);
            let rel = ((closed - q) / q).abs();
            worst = worst.max(rel);
            assert!(rel < 1e-9, "N_θ={n} θ={th}: closed {closed} vs quadrature {q}");
            let c_q = 10e-12 + 10e-12 - q / (R_S * V_BIAS);
            let c = p.eval(th).0;
            assert!(((c - c_q) / c_q).abs() < 1e-12);
            // Readout of Eq. 71 with this C′ (h = −R_s·V_bias·C′) is the modelled gain ĥ itself.
            let h = -R_S * V_BIAS * p.eval(th).1;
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
            assert!(c.is_finite() && d.is_finite() && d2.is_finite(), "N={n} θ={th}");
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
    assert!(CapacitanceProfile::Gaussian { c0: 1e-12, theta0: 0.0, cb: 0.0, theta_th: 0.0 }.validate().is_err());
    assert!(CapacitanceProfile::Logistic {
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
    let q: CapacitanceProfile = bincode::deserialize(&bytes).expect("deserialize");
    assert_eq!(p, q);
}

/// A two-Gaussian sum with centres and the quadratic: derivatives against central differences,
/// the plants' order against the circuits' (equal to rounding), −½·C″(0) as the stiffness.
#[test]
fn sums_and_quadratic() {
    let t = |a: f64, c: f64, w: f64| GaussianTerm { amplitude: a, center: c, width: w };
    let sum = GaussianSum::new(9.79e-12, &[t(3e-12, 0.0, 0.03), t(3e-12, 0.01, 0.2)]).expect("valid");
    let p = CapacitanceProfile::Sum(sum);
    let q = CapacitanceProfile::Quadratic { a_s: -1.5e-9, b_s: 15.5e-12 };
    let d = 1e-6;
    for th in (0..=400).map(|i| -0.3 + 0.6 * i as f64 / 400.0) {
        for pr in [p, q] {
            let (c, c1, c2) = pr.eval2(th);
            let fd1 = (pr.eval(th + d).0 - pr.eval(th - d).0) / (2.0 * d);
            let fd2 = (pr.eval(th + d).1 - pr.eval(th - d).1) / (2.0 * d);
            assert!((fd1 - c1).abs() <= 1e-7 * 2e-9, "{pr:?} θ={th}: {c1} vs {fd1}");
            assert!((fd2 - c2).abs() <= 1e-6 * 3e-8, "{pr:?} θ={th}: {c2} vs {fd2}");
            assert!(c.is_finite());
        }
        let (c, c1, _) = p.eval2(th);
        assert!((sum.capacitance(th) - c).abs() <= 4.0 * f64::EPSILON * c.abs());
        assert!((sum.slope(th) - c1).abs() <= 8.0 * f64::EPSILON * 2e-10);
    }
    assert!((sum.stiffness_per_v2() + 0.5 * p.eval2(0.0).2).abs() <= 1e-15 * sum.stiffness_per_v2().abs());
    // −½C''(0) of a centred Gaussian is C/w²
    let g = GaussianSum::new(0.0, &[t(2e-12, 0.0, 0.1)]).expect("valid");
    assert!((g.stiffness_per_v2() - 2e-12 / 0.01).abs() < 1e-20);
    assert_eq!(q.eval2(0.0), (15.5e-12, 0.0, -3e-9));
    assert!(p.theta_th().is_nan() && q.theta_th().is_nan());
    assert!(p.validate().is_ok() && q.validate().is_ok());
    assert!(CapacitanceProfile::Quadratic { a_s: f64::NAN, b_s: 0.0 }.validate().is_err());
    // terms: 1 to MAX_TERMS, positive finite widths, finite values and base
    assert!(GaussianSum::new(0.0, &[]).is_err());
    assert!(GaussianSum::new(0.0, &[t(1.0, 0.0, 1.0); MAX_TERMS + 1]).is_err());
    assert!(GaussianSum::new(0.0, &[t(1.0, 0.0, 0.0)]).is_err());
    assert!(GaussianSum::new(f64::NAN, &[t(1.0, 0.0, 1.0)]).is_err());
    assert!(GaussianSum::new(0.0, &[t(1.0, f64::INFINITY, 1.0)]).is_err());
    assert_eq!(GaussianSum::new(1.0, &[t(1.0, 0.0, 1.0); MAX_TERMS]).expect("full").terms().len(), MAX_TERMS);
    let bytes = bincode::serialize(&p).expect("serialize");
    assert_eq!(bincode::deserialize::<CapacitanceProfile>(&bytes).expect("deserialize"), p);
}

/// The angles the bit-for-bit comparisons run over: signed zeros, subnormals, tiny and huge
/// values, and 20 000 pseudo-random angles over ±1 rad and ±50 rad.
fn test_angles() -> Vec<f64> {
    let mut v =
        vec![0.0, -0.0, 5e-324, -5e-324, 1e-300, -1e-300, 1e-12, -3e-9, 0.0037, 0.2, -0.2, 1.0, 30.0, -700.0, 1e10];
    let mut rng = crate::noise::Rng::new(7);
    for i in 0..20_000 {
        let s = if i % 2 == 0 { 1.0 } else { 50.0 };
        v.push(s * (2.0 * rng.uniform() - 1.0));
    }
    v
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

/// The profile code this module replaced, copied verbatim from its five places (the comb sensor,
/// the AMDM circuit FMU, the hybrid EKF's drive, the plants' MJCF profile, the scanner filters),
/// against the methods that now serve each of them: equal bit for bit at every test angle.
#[test]
fn the_former_implementations_bit_for_bit() {
    let angles = test_angles();
    // 1. sensing::comb::CombProfile::eval2, Gaussian
    let (c0, theta0, cb, theta_th) = (10e-12, 0.1, 5e-12, 0.0037);
    let old_comb = |theta: f64| {
        let u = (theta - theta_th) / theta0;
        let g = c0 * (-u * u).exp();
        (g + cb, -2.0 * u * g / theta0, (4.0 * u * u - 2.0) * g / (theta0 * theta0))
    };
    let comb = CapacitanceProfile::Gaussian { c0, theta0, cb, theta_th };
    // 2. fmus::amdm_circuit::Profile::eval (kind 1 with and without the second Gaussian, kind 2)
    let old_amdm = |th: f64, c0: f64, theta0: f64, c1: f64, theta1: f64, cb: f64| {
        let u0 = th / theta0;
        let g0 = c0 * (-u0 * u0).exp();
        let (g1, d1) = if c1 != 0.0 {
            let u1 = th / theta1;
            let g1 = c1 * (-u1 * u1).exp();
            (g1, -2.0 * u1 * g1 / theta1)
        } else {
            (0.0, 0.0)
        };
        (g0 + g1 + cb, -2.0 * u0 * g0 / theta0 + d1)
    };
    let amdm = |c0: f64, theta0: f64, c1: f64, theta1: f64, cb: f64| {
        let t = |a: f64, w: f64| GaussianTerm { amplitude: a, center: 0.0, width: w };
        CapacitanceProfile::Sum(GaussianSum::new(cb, &[t(c0, theta0), t(c1, theta1)]).expect("valid"))
    };
    let amdm_cases = [
        (5.71e-12, 0.2, 0.0, 0.03, 9.79e-12),
        (3e-12, 0.2, 3e-12, 0.03, 9.79e-12),
        (3e-12, 0.2, -1e-12, 0.05, 0.0),
        (0.0, 0.2, 2e-12, 0.03, 0.0),
    ];
    let (a_s, b_s) = (-1.5e-9, 15.5e-12);
    let quad = CapacitanceProfile::Quadratic { a_s, b_s };
    // 3. estimation::hybrid_ekf::ScannerParams::drive_acceleration (v ≠ 0)
    let (cdr0, t0, J, v) = (30e-12, 0.2, 1e-12, 57.3);
    let old_drive = |theta: f64| {
        let u = theta / t0;
        let e = cdr0 * (-u * u).exp();
        let k = v * v / (2.0 * J);
        (k * (-2.0 * u * e / t0), k * ((4.0 * u * u - 2.0) * e / (t0 * t0)))
    };
    let drive_term = GaussianTerm { amplitude: cdr0, center: 0.0, width: t0 };
    // 4. plant_models::profile::GaussianSum::{c, dc, stiffness_per_v2}
    let terms = [(3e-12, 0.0, 0.03), (3e-12, 0.01, 0.2), (1.5e-12, -0.02, 0.35)];
    let plant_cb = 9.79e-12;
    let old_c = |theta: f64| {
        plant_cb
            + terms
                .iter()
                .map(|&(c, center, width)| {
                    let u = (theta - center) / width;
                    c * (-u * u).exp()
                })
                .sum::<f64>()
    };
    let old_dc = |theta: f64| -> f64 {
        terms
            .iter()
            .map(|&(c, center, width)| {
                let u = (theta - center) / width;
                -2.0 * c * u / width * (-u * u).exp()
            })
            .sum()
    };
    let old_stiffness: f64 = terms
        .iter()
        .map(|&(c, center, width)| {
            let u = -center / width;
            -0.5 * c * (4.0 * u * u - 2.0) / (width * width) * (-u * u).exp()
        })
        .sum();
    let plant = GaussianSum::new(plant_cb, &terms.map(|(a, c, w)| GaussianTerm { amplitude: a, center: c, width: w }))
        .expect("valid");
    assert!(same(plant.stiffness_per_v2(), old_stiffness));
    // 5. estimation::scanner::ScannerModel (C0, θ0, Cb, a_cir, b_cir of Table 5.2)
    let (C0, th0, Cb, a_cir, b_cir) = (5.71e-12, 0.2, 9.79e-12, -0.3574e12, 6.3945);
    let inv_t0sq = 1.0 / (th0 * th0);
    let (aC0, y_bias) = (a_cir * C0, a_cir * Cb + b_cir);
    let gauss = |theta: f64| (-(theta * theta) * inv_t0sq).exp();
    let cap = CentredGaussian::new(C0, th0, Cb);
    let meas = cap.scaled(a_cir, b_cir);
    assert!(
        same(cap.inv_w2, inv_t0sq)
            && same(meas.inv_w2, inv_t0sq)
            && same(meas.amplitude, aC0)
            && same(meas.base, y_bias)
    );
    assert!(same(cap.slope_coefficient(), -2.0 * inv_t0sq * C0));
    for &th in &angles {
        let (a, b) = (old_comb(th), comb.eval2(th));
        assert!(same(a.0, b.0) && same(a.1, b.1) && same(a.2, b.2), "comb θ={th:e}");
        for &(c0, theta0, c1, theta1, cb) in &amdm_cases {
            let (a, b) = (old_amdm(th, c0, theta0, c1, theta1, cb), amdm(c0, theta0, c1, theta1, cb).eval(th));
            assert!(same(a.0, b.0) && same(a.1, b.1), "AMDM {c0:e} {c1:e} θ={th:e}");
        }
        let b = quad.eval(th);
        assert!(same(a_s * th * th + b_s, b.0) && same(2.0 * a_s * th, b.1), "quadratic θ={th:e}");
        let (a, (_, d1, d2)) = (old_drive(th), drive_term.eval2(th));
        let k = v * v / (2.0 * J);
        assert!(same(a.0, k * d1) && same(a.1, k * d2), "drive θ={th:e}");
        assert!(same(old_c(th), plant.capacitance(th)) && same(old_dc(th), plant.slope(th)), "plant θ={th:e}");
        // scanner: kernel, C, C′, C″, the linearised transition's (C′, C″), ŷ and H, the EKF's and
        // the UKF's moved kernels
        let e = gauss(th);
        assert!(same(e, cap.kernel(th)) && same(C0 * e + Cb, cap.value(th)), "scanner C θ={th:e}");
        assert!(same(-2.0 * th * inv_t0sq * C0 * gauss(th), cap.slope(th)), "scanner C′ θ={th:e}");
        let s = th * th * inv_t0sq;
        assert!(same(-2.0 * inv_t0sq * C0 * (-s).exp() * (1.0 - 2.0 * s), cap.curvature(th)), "scanner C″ θ={th:e}");
        let ce = C0 * e;
        let (c1, c2) = cap.slope_curvature_from_kernel(th, e);
        assert!(
            same(-2.0 * th * inv_t0sq * ce, c1) && same(-2.0 * inv_t0sq * ce * (1.0 - 2.0 * s), c2),
            "scanner G θ={th:e}"
        );
        assert!(same(aC0 * gauss(th) + y_bias, meas.value(th)), "scanner ŷ θ={th:e}");
        let eh = aC0 * gauss(th);
        let (yh, dh) = meas.value_and_slope(th);
        assert!(same(eh + y_bias, yh) && same(-2.0 * th * inv_t0sq * eh, dh), "scanner H θ={th:e}");
        // (a move whose exponent is beyond the series' range gives the kernel at the target by
        // exp: the former e·exp(x) could be 0·∞ after a jump, found by the FMI 3.0 call fuzzer)
        let moved = |e: f64, x: f64, to: f64| if x.abs() <= EXP_SERIES_RANGE { e * exp_series(x) } else { gauss(to) };
        for thb in [th * (1.0 - 1e-4), th + 1e-5, th - 3e-4, -th] {
            let x = -(thb - th) * (thb + th) * inv_t0sq;
            let eb = if x.abs() <= EXP_SERIES_RANGE { aC0 * e * exp_series(x) } else { aC0 * gauss(thb) };
            assert!(same(eb, meas.term_moved(e, th, thb)), "scanner ŷ moved θ={th:e} → {thb:e}");
            assert!(same(moved(e, x, thb), meas.kernel_moved(e, th, thb)), "scanner kernel moved θ={th:e} → {thb:e}");
            assert!(same(-2.0 * thb * inv_t0sq * eb, meas.slope_of_term(thb, eb)));
        }
        for u in [1e-4, 3.7e-3, 0.0, 1e-9] {
            let inv = inv_t0sq;
            let ep = moved(e, -(2.0 * th + u) * u * inv, th + u);
            let em = moved(e, (2.0 * th - u) * u * inv, th + -u);
            assert!(
                same(ep, cap.kernel_offset(e, th, u)) && same(em, cap.kernel_offset(e, th, -u)),
                "scanner sigma points θ={th:e} u={u:e}"
            );
        }
    }
}

/// exp_series agrees with libm to 2 ulp over its range, and a kernel move meets the kernel by
/// `exp` at the range's edge (the series inside, `exp` of the target beyond).
#[test]
fn exp_series_matches_libm() {
    for i in -1000..=1000 {
        let t = i as f64 / 1000.0 / 256.0;
        assert!((exp_series(t) - t.exp()).abs() <= 2.0 * f64::EPSILON * t.exp(), "{t}");
        let f = exp_series_with::<crate::fma::Fused>(t);
        assert!((f - t.exp()).abs() <= 2.0 * f64::EPSILON * t.exp(), "{t} (fused)");
    }
    let g = CentredGaussian::new(1.0, 0.2, 0.0);
    let from = 0.06;
    for to in [0.06125, 0.06135] {
        // exponents −(to − from)(to + from)/θ0² = −3.79e-3 (inside) and −4.10e-3 (beyond 2⁻⁸)
        let k = g.kernel_moved(g.kernel(from), from, to);
        assert!((k - g.kernel(to)).abs() <= 4.0 * f64::EPSILON * g.kernel(to), "{to}: {k:e}");
    }
}

/// A kernel moved across a jump (an exponent beyond the series' range) is the kernel at the
/// target, not the carried kernel times a huge factor: from θ = 3.9e11 rad (kernel 0) back to
/// 0.06 rad it is exp(−(0.06/θ0)²), where e·exp(x) was 0·∞ = NaN (the FMI 3.0 call fuzzer: a
/// serialized state of a diverged ScannerEstimator was refused on restore).
#[test]
fn kernel_moves_survive_jumps() {
    let g = CentredGaussian::new(5.71e-12, 0.2, 9.79e-12);
    let (far, near) = (3.851579110523552e11, 0.06);
    let e_far = g.kernel(far);
    assert_eq!(e_far, 0.0);
    assert_eq!(g.kernel_moved(e_far, far, near), g.kernel(near));
    // (θ + d with d = near − far is near only to the rounding of far)
    assert_eq!(g.kernel_offset(e_far, far, near - far), g.kernel(far + (near - far)));
    assert_eq!(g.term_moved(e_far, far, near), g.amplitude * g.kernel(near));
    // within the range, the move is the series (no exp)
    let e = g.kernel(near);
    assert_eq!(g.kernel_moved(e, near, near + 1e-4), e * exp_series(-(1e-4) * (2.0 * near + 1e-4) * g.inv_w2));
}

/// exp_poly against libm over its whole range, in both roundings of its multiply-adds: at most
/// 1 ulp apart (relative 2.3e-16) at 200 001 evenly spaced points and 10⁶ random ones, exact at
/// 0, and libm's value beyond the range (subnormal, overflowing, infinite and NaN arguments).
#[test]
fn exp_poly_matches_libm() {
    use crate::fma::Fused;
    let mut worst: f64 = 0.0;
    let mut check = |x: f64| {
        let b = x.exp();
        for a in [exp_poly(x), exp_poly_with::<Fused>(x)] {
            let rel = ((a - b) / b).abs();
            worst = worst.max(rel);
            assert!(rel <= 2.3e-16, "exp_poly({x:e}) = {a:e}, libm {b:e}: relative {rel:e}");
        }
    };
    for i in -100_000..=100_000 {
        check(i as f64 * (EXP_POLY_RANGE / 100_000.0));
    }
    let mut rng = crate::noise::Rng::new(17);
    for _ in 0..1_000_000 {
        check((2.0 * rng.uniform() - 1.0) * EXP_POLY_RANGE);
        check((2.0 * rng.uniform() - 1.0) * 1e-3);
    }
    println!("exp_poly: worst relative difference to libm {worst:e}");
    assert_eq!(exp_poly(0.0), 1.0);
    assert_eq!(exp_poly(-0.0), 1.0);
    for x in [-708.5, -745.0, -800.0, 709.5, 710.0, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(exp_poly(x).to_bits(), x.exp().to_bits(), "{x}");
    }
    assert!(exp_poly(f64::NAN).is_nan());
}
