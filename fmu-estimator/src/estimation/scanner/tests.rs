use super::ukf::{chol2, is_pd2};
use super::*;
use crate::estimation::period_metrics::{score_periods, PeriodScore};
use crate::estimation::period_metrics::{Period, PeriodMetrics, PeriodMetricsConfig};
use crate::estimation::EkfError;
use crate::estimation::InitialState;
use mems_core::fma::Separate;
use mems_core::noise::Rng;
use nalgebra::{Matrix2, RowVector2, Vector2};
use std::f64::consts::PI;

const F_DR: f64 = 31.12e3;
/// the AMDM chain's calibrated phase delay with its default components (sensing::amdm)
const DELAY: f64 = 17.58e-6;

/// θ(t) = A·sin(π·f_dr·t + ψ): a steady parametric resonance at half the drive frequency.
#[derive(Clone, Copy)]
struct Truth {
    A: f64,
    psi: f64,
}

impl Truth {
    fn x(&self, t: f64) -> Vector2<f64> {
        let w = PI * F_DR;
        let (s, c) = (w * t + self.psi).sin_cos();
        Vector2::new(self.A * s, self.A * w * c)
    }
}

fn drive(t: f64) -> f64 {
    30.0 + 30.0 * (2.0 * PI * F_DR * t).sin()
}

/// Samples t_k = k·Ts: drive v_k, measurement y_k = a_cir·C(θ(t_k − d)) + b_cir + N(0, R).
struct Record {
    t: Vec<f64>,
    v: Vec<f64>,
    y: Vec<f64>,
    truth: Vec<Vector2<f64>>,
}

fn record(p: &ScannerFilterParams, tr: Truth, delay: f64, secs: f64, seed: u64) -> Record {
    let m = ScannerModel::new(*p).expect("params");
    let n = (secs / p.Ts).round() as usize;
    let mut rng = Rng::new(seed);
    let sr = p.R.sqrt();
    let mut r = Record {
        t: Vec::with_capacity(n),
        v: Vec::with_capacity(n),
        y: Vec::with_capacity(n),
        truth: Vec::with_capacity(n),
    };
    for k in 0..n {
        let t = k as f64 * p.Ts;
        r.t.push(t);
        r.v.push(drive(t));
        r.y.push(p.a_cir * m.capacitance(tr.x(t - delay)[0]) + p.b_cir + rng.gaussian(sr));
        r.truth.push(tr.x(t));
    }
    r
}

/// Everything a run produced: the delayed posteriors (index = delayed sample j), the
/// estimate's periods, the stats, the present-time estimates at the end.
struct Run {
    est: Vec<Estimate>,
    periods: Vec<Period>,
    stats: FilterStats,
    ahead: Estimate,
}

fn run(p: &ScannerFilterParams, r: &Record) -> Run {
    let mut f = ScannerFilter::new(*p, 0.0).expect("estimator");
    let mut out = Run {
        est: Vec::with_capacity(r.v.len()),
        periods: Vec::new(),
        stats: FilterStats::default(),
        ahead: f.predict_ahead(),
    };
    for k in 0..r.v.len() {
        let rep = f.step(r.v[k], r.y[k]).expect("step");
        if rep.info.is_some() {
            out.est.push(*f.delayed_estimate().expect("running").1);
        }
        if let Some(&q) = f.last_period().filter(|_| rep.period) {
            out.periods.push(q);
        }
    }
    out.stats = *f.stats();
    out.ahead = f.predict_ahead();
    out
}

/// The same metrics on the truth, sign-aligned: `sign` = −1 feeds −θ.
fn truth_periods(r: &Record, Ts: f64, sign: f64) -> Vec<Period> {
    let mut m = PeriodMetrics::new(PeriodMetricsConfig::for_sampling(Ts)).expect("config");
    r.t.iter().zip(r.v.iter()).zip(r.truth.iter()).filter_map(|((&t, &v), x)| m.push(t, v, sign * x[0])).collect()
}

/// θ RMSE of the delayed posteriors against sign·truth after `skip` samples.
fn theta_rmse(run: &Run, r: &Record, sign: f64, skip: usize) -> f64 {
    let e2: f64 = run.est.iter().zip(r.truth.iter()).skip(skip).map(|(e, x)| (e.x[0] - sign * x[0]).powi(2)).sum();
    (e2 / (run.est.len() - skip) as f64).sqrt()
}

/// Scores over the periods after `t_skip` (the convergence), paired within ¼ drive period.
fn score(run: &Run, truth: &[Period], t_skip: f64) -> PeriodScore {
    let est: Vec<Period> = run.periods.iter().filter(|q| q.t_peak > t_skip).copied().collect();
    score_periods(&est, truth, 0.25 / F_DR)
}

/// Q_θ of the tests that need a tracking filter: the value the NIS-consistency rule selects
/// on a training record (`both_filters_track_and_are_compared` re-derives and checks it).
/// Table 5.2's 1e11 leaves the filters trusting a model that grows 1.4 % per period
/// (explicit Euler) against a steady motion: they lag by ≈ 21° (printed there).
const Q_TEST: f64 = 1e14;

fn params(filter: FilterKind, delay: f64, tr: Truth, err: f64) -> ScannerFilterParams {
    let x0 = tr.x(0.0);
    let wn = (1.10e-4f64 / 1.15e-14).sqrt();
    ScannerFilterParams {
        filter,
        delay,
        // initialised from the reference at the start of the record (as the dissertation),
        // with an error of `err` (relative) in both components
        initial: InitialState {
            theta: x0[0] + err * tr.A,
            omega: x0[1] - err * tr.A * wn,
            P_theta: (0.1 * tr.A).powi(2),
            P_omega: (0.1 * tr.A * wn).powi(2),
        },
        Q_theta: Q_TEST,
        ..ScannerFilterParams::default()
    }
}

/// The structured slide of the present estimate (explicit Euler's Jacobians written out) equals
/// the generic 2×2 slide it replaces: both filters over 3 ms from a start 20 % off, at every
/// sample, x within 1e-12 of |x| + σ and P within 1e-12 relative (entry-wise, P₀₁ to
/// √(P₀₀·P₁₁)); the delayed posteriors bit for bit (the slide does not feed back).
#[test]
fn structured_present_slide_equals_the_generic_slide() {
    let tr = Truth { A: 0.0625, psi: 0.9 };
    for filter in [FilterKind::Ekf, FilterKind::Ukf] {
        let p = params(filter, DELAY, tr, 0.2);
        let r = record(&p, tr, DELAY, 3e-3, 12);
        // (both by the general step: the fast path has its own test, tests/hot.rs)
        let mut a = ScannerFilter::new(p, 0.0).expect("estimator").with_reference_step(true);
        let mut b = a.clone();
        b.reference_slide = true;
        let (mut dx, mut dp) = (0.0f64, 0.0f64);
        for k in 0..r.v.len() {
            a.step(r.v[k], r.y[k]).expect("step");
            b.step(r.v[k], r.y[k]).expect("step");
            assert!(same_bits(&a.est, &b.est), "{filter:?} sample {k}");
            let (pa, pb) = (a.present(), b.present());
            for i in 0..2 {
                let scale = pb.x[i].abs() + pb.P[(i, i)].sqrt();
                dx = dx.max((pa.x[i] - pb.x[i]).abs() / scale);
            }
            let sd = (pb.P[(0, 0)] * pb.P[(1, 1)]).sqrt();
            dp = dp
                .max(((pa.P[(0, 0)] - pb.P[(0, 0)]) / pb.P[(0, 0)]).abs())
                .max(((pa.P[(1, 1)] - pb.P[(1, 1)]) / pb.P[(1, 1)]).abs())
                .max(((pa.P[(0, 1)] - pb.P[(0, 1)]) / sd).abs());
            assert_eq!(pa.P[(0, 1)], pa.P[(1, 0)]);
        }
        eprintln!("{filter:?}: structured vs generic present slide: x {dx:.2e}, P {dp:.2e}");
        assert!(dx <= 1e-12 && dp <= 1e-12, "{filter:?}: x {dx:e} P {dp:e}");
    }
}

/// The carried Gaussian kernels (ScannerFilter::e_est, e_present: each moved from a nearby
/// angle's by a short series instead of a libm `exp`) give the estimates of the reference
/// path (`reference_kernels`: `exp` in every filter step) to ≤ 1e-12 relative — delayed
/// posterior and present estimate, x scaled by the amplitude so far + σ (|x| + σ, as the
/// slide's test scales, is ~1e-5 rad at a zero crossing of θ, where the paths differ by
/// ~1e-15 rad: 1e-14 of the amplitude), P entrywise (UKF: 2e-12) — over 20 ms (about 280
/// exact recomputations, between which the moves' rounding accumulates), from a start 20 % off,
/// with a NaN measurement; and the kernels stay within 1e-12 of `exp` at their angles.
#[test]
fn carried_kernels_equal_exp_per_step() {
    let tr = Truth { A: 0.0625, psi: 0.9 };
    for filter in [FilterKind::Ekf, FilterKind::Ukf] {
        let p = params(filter, DELAY, tr, 0.2);
        let r = record(&p, tr, DELAY, 20e-3, 13);
        // (both by the general step: the fast path has its own test, tests/hot.rs)
        let mut a = ScannerFilter::new(p, 0.0).expect("estimator").with_reference_step(true);
        let mut b = ScannerFilter::new(p, 0.0).expect("estimator").with_reference_kernels(true);
        let (mut dx, mut dp, mut de) = (0.0f64, 0.0f64, 0.0f64);
        let mut amp = [0.0f64; 2];
        let rel = |pa: &Estimate, pb: &Estimate, amp: &[f64; 2], dx: &mut f64, dp: &mut f64| {
            for (i, a) in amp.iter().enumerate() {
                let scale = a + pb.P[(i, i)].sqrt();
                *dx = dx.max((pa.x[i] - pb.x[i]).abs() / scale);
            }
            let sd = (pb.P[(0, 0)] * pb.P[(1, 1)]).sqrt();
            *dp = dp
                .max(((pa.P[(0, 0)] - pb.P[(0, 0)]) / pb.P[(0, 0)]).abs())
                .max(((pa.P[(1, 1)] - pb.P[(1, 1)]) / pb.P[(1, 1)]).abs())
                .max(((pa.P[(0, 1)] - pb.P[(0, 1)]) / sd).abs());
        };
        for k in 0..r.v.len() {
            let y = if k == 50_000 { f64::NAN } else { r.y[k] };
            a.step(r.v[k], y).expect("step");
            b.step(r.v[k], y).expect("step");
            for (a, x) in amp.iter_mut().zip(b.est.x.iter()) {
                *a = a.max(x.abs());
            }
            rel(&a.est, &b.est, &amp, &mut dx, &mut dp);
            rel(a.present(), b.present(), &amp, &mut dx, &mut dp);
            let m = a.model();
            de = de
                .max((a.e_est / m.gauss(a.est.x[0]) - 1.0).abs())
                .max((a.e_present / m.gauss(a.present.x[0]) - 1.0).abs());
        }
        assert_eq!(a.stats(), b.stats());
        eprintln!("{filter:?}: carried kernels vs exp per step: x {dx:.2e}, P {dp:.2e}, kernels {de:.2e}");
        // (the UKF's posterior P = P⁻ − K·S·Kᵀ loses about a digit to cancellation: measured
        // 1.2e-12 against the EKF's 7e-14)
        let p_tol = if filter == FilterKind::Ukf { 2e-12 } else { 1e-12 };
        assert!(dx <= 1e-12 && dp <= p_tol && de <= 1e-12, "{filter:?}: x {dx:e} P {dp:e} kernels {de:e}");
    }
}

/// The reference path of the carried kernels is the filter step with `exp`: its delayed
/// posteriors are bit for bit `ScannerModel::step`'s on the delayed pairs.
#[test]
fn reference_kernels_are_the_model_step() {
    let tr = Truth { A: 0.0625, psi: 0.9 };
    for filter in [FilterKind::Ekf, FilterKind::Ukf] {
        let p = params(filter, DELAY, tr, 0.2);
        let r = record(&p, tr, DELAY, 2e-3, 14);
        let mut b = ScannerFilter::new(p, 0.0).expect("estimator").with_reference_kernels(true);
        let m = *b.model();
        let lag = m.lag;
        let mut e = p.initial_estimate();
        for k in 0..r.v.len() {
            b.step(r.v[k], r.y[k]).expect("step");
            if k == lag {
                e = *b.delayed_estimate().expect("posterior").1;
            } else if k > lag {
                let j = k - lag;
                e = m.step(filter, &e, r.v[j - 1], r.y[k]).expect("step").0;
                assert!(same_bits(&e, b.delayed_estimate().expect("posterior").1), "{filter:?} sample {k}");
            }
        }
    }
}

/// The streaming present-time estimate equals `predict_ahead` (the exact propagation of the
/// delayed posterior over the window) at every sample, for both filters, from a start 20 %
/// off (large corrections while converging) through 3 ms of tracking: |Δθ| and |Δω| within
/// 1 % of the estimate's σ, P within 1e-3 relative (measured 2.4e-3 σ, 1.8e-3 σ, 3.4e-4 for
/// the EKF: the first-order error of the slide between the exact recomputations).
/// Also across an FMU-style rollback (copy_from) and a NaN measurement (skipped update).
#[test]
fn streaming_present_equals_predict_ahead() {
    let tr = Truth { A: 0.0625, psi: 0.9 };
    for filter in [FilterKind::Ekf, FilterKind::Ukf] {
        let p = params(filter, DELAY, tr, 0.2);
        let r = record(&p, tr, DELAY, 3e-3, 11);
        let mut f = ScannerFilter::new(p, 0.0).expect("estimator");
        let mut backup = f.clone();
        let (mut dth, mut dom, mut dp) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..r.v.len() {
            let y = if k == 20_000 { f64::NAN } else { r.y[k] };
            if k == 15_000 {
                // a rolled-back step: the state is restored and the sample replayed
                backup.copy_from(&f);
                f.step(r.v[k], r.y[k] + 1.0).expect("step");
                f.copy_from(&backup);
            }
            f.step(r.v[k], y).expect("step");
            let (a, b) = (*f.present(), f.predict_ahead());
            dth = dth.max((a.x[0] - b.x[0]).abs() / b.P[(0, 0)].sqrt());
            dom = dom.max((a.x[1] - b.x[1]).abs() / b.P[(1, 1)].sqrt());
            dp = dp.max(((a.P - b.P).abs().max() / b.P.abs().max()).abs());
        }
        println!("{filter:?}: streaming present vs predict_ahead: max |dtheta|/sigma {dth:.2e}, |domega|/sigma {dom:.2e}, |dP|/|P| {dp:.2e}");
        assert!(dth < 1e-2 && dom < 1e-2 && dp < 1e-3, "{filter:?}: {dth} {dom} {dp}");
    }
}

/// During the warm-up (the first lag samples, no measurement yet) the present estimate is
/// extended by one step per sample: bit for bit the exact recomputation over the whole window
/// (P, Φ, W and the kernel too), for both filters.
#[test]
fn warm_up_extension_is_the_exact_recomputation() {
    let tr = Truth { A: 0.0625, psi: 0.9 };
    for filter in [FilterKind::Ekf, FilterKind::Ukf] {
        let p = params(filter, DELAY, tr, 0.2);
        let r = record(&p, tr, DELAY, 1e-4, 15);
        let mut f = ScannerFilter::new(p, 0.0).expect("estimator");
        for k in 0..f.model().lag {
            f.step(r.v[k], r.y[k]).expect("step");
            let mut g = f.clone();
            g.resync_present();
            assert!(same_bits(f.present(), g.present()), "{filter:?} sample {k}");
            let bits = |m: &Matrix2<f64>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!((bits(&f.phi), bits(&f.w)), (bits(&g.phi), bits(&g.w)), "{filter:?} sample {k}");
            assert_eq!(f.e_present.to_bits(), g.e_present.to_bits(), "{filter:?} sample {k}");
        }
    }
}

/// Mean NIS of the EKF over `r` after `t_skip`.
fn mean_nis(p: &ScannerFilterParams, r: &Record, t_skip: f64) -> f64 {
    let mut f = ScannerFilter::new(*p, 0.0).expect("estimator");
    let (mut s, mut n) = (0.0, 0u64);
    for k in 0..r.v.len() {
        let rep = f.step(r.v[k], r.y[k]).expect("step");
        if let Some(i) = rep.info {
            if i.fused && r.t[k] > t_skip {
                s += i.nis;
                n += 1;
            }
        }
    }
    s / n as f64
}

const TRUTH: Truth = Truth { A: 0.0625, psi: 0.9 };

// ---- model -------------------------------------------------------------------------------

#[test]
fn model_is_eq82_and_jacobians_match_finite_differences() {
    let p = ScannerFilterParams { delay: 17.58e-6, ..ScannerFilterParams::default() };
    let m = ScannerModel::new(p).expect("model");
    let (Ts, J, k, b) = (p.Ts, p.J, p.k, p.b);
    let x = Vector2::new(0.043, -3100.0);
    let v = 47.0;
    let c1 = -2.0 * x[0] / (p.theta0 * p.theta0) * p.C0 * (-(x[0] / p.theta0).powi(2)).exp();
    let want =
        Vector2::new(x[0] + Ts * x[1], -Ts * k / J * x[0] + (1.0 - Ts * b / J) * x[1] + Ts * c1 * v * v / (2.0 * J));
    let g = m.transition(&x, v);
    assert!((g - want).abs().max() < 1e-15 * want.abs().max(), "{g} vs {want}");
    let (g2, G) = m.transition_linearized(&x, v);
    assert_eq!(g, g2);
    // C′, C″ by central differences of C
    let hth = 1e-5;
    let dc = (m.capacitance(x[0] + hth) - m.capacitance(x[0] - hth)) / (2.0 * hth);
    assert!((m.dcapacitance(x[0]) - dc).abs() < 1e-8 * dc.abs(), "{} vs {dc}", m.dcapacitance(x[0]));
    let d2 = (m.dcapacitance(x[0] + hth) - m.dcapacitance(x[0] - hth)) / (2.0 * hth);
    assert!((m.d2capacitance(x[0]) - d2).abs() < 1e-8 * d2.abs());
    // G and H by central differences
    for (i, h) in [(0usize, 1e-6), (1, 1e-2)] {
        let mut e = Vector2::zeros();
        e[i] = h;
        let dg = (m.transition(&(x + e), v) - m.transition(&(x - e), v)) / (2.0 * h);
        assert!((G.column(i) - dg).abs().max() < 1e-7 * dg.abs().max(), "G col {i}: {} vs {dg}", G.column(i));
        let (_, H) = m.measure_linearized(&x);
        let dh = (m.measure(&(x + e)) - m.measure(&(x - e))) / (2.0 * h);
        assert!((H[i] - dh).abs() < 1e-6 * dh.abs(), "H[{i}] = {} vs {dh}", H[i]);
    }
    // the semi-implicit step: ω first, θ with the new ω; its Jacobian by differences too
    let ms = ScannerModel::new(ScannerFilterParams { euler: Euler::SemiImplicit, ..p }).expect("model");
    let gs = ms.transition(&x, v);
    assert_eq!(gs[1], g[1]);
    assert!((gs[0] - (x[0] + Ts * g[1])).abs() < 1e-18);
    let (_, Gs) = ms.transition_linearized(&x, v);
    for (i, h) in [(0usize, 1e-6), (1, 1e-2)] {
        let mut e = Vector2::zeros();
        e[i] = h;
        let dg = (ms.transition(&(x + e), v) - ms.transition(&(x - e), v)) / (2.0 * h);
        assert!((Gs.column(i) - dg).abs().max() < 1e-7 * dg.abs().max(), "Gs col {i}: {} vs {dg}", Gs.column(i));
    }
    // Eq. 84
    let Q = m.Q;
    let Qw = Matrix2::new(Ts.powi(4) / 4.0, Ts.powi(3) / 2.0, Ts.powi(3) / 2.0, Ts * Ts) * 1e11;
    for (a, b) in Q.iter().zip(Qw.iter()) {
        assert!((a - b).abs() <= 1e-15 * b.abs(), "{Q} vs {Qw}");
    }
    assert!(Q.determinant().abs() <= 1e-12 * Q.norm_squared()); // rank one
                                                                // explicit Euler: det G = 1 − Ts·b/J + Ts²·k/J (> 1 here: the model's growth)
    let (_, G0) = m.transition_linearized(&x, 0.0);
    let det = 1.0 - Ts * b / J + Ts * Ts * k / J;
    assert!((G0.determinant() - det).abs() < 1e-15);
    eprintln!(
        "explicit Euler det G = 1 + {:.3e} per sample (free-oscillation growth {:.2e}/sample)",
        det - 1.0,
        det.sqrt() - 1.0
    );
    assert!(det > 1.0);
}

#[test]
fn fused_steps_equal_the_reference_compositions() {
    // ekf_step shares exp(−(θ/θ0)²) between prediction and update (CentredGaussian::term_moved); the
    // UKF evaluates its Gaussians the same way: both against the plain formulas
    for x in
        [Vector2::new(0.043, -3100.0), Vector2::new(-0.061, 200.0), Vector2::new(0.35, 9e4), Vector2::new(1e-4, 6000.0)]
    {
        for delay in [0.0, DELAY] {
            let m = ScannerModel::new(ScannerFilterParams { delay, ..ScannerFilterParams::default() }).expect("model");
            let post = Estimate::new(x, Matrix2::new(4e-8, 3e-4, 3e-4, 9.0));
            let y = m.measure(&m.transition(&x, 41.0)) - 0.02;
            let (a, ia) = m.ekf_step(&post, 41.0, y).expect("step");
            let (b, ib) = m.ekf_update(&m.ekf_predict(&post, 41.0), y).expect("reference");
            assert!((a.x - b.x).abs().max() <= 1e-14 * b.x.abs().max(), "{} vs {}", a.x, b.x);
            assert!((a.P - b.P).abs().max() <= 1e-13 * b.P.abs().max(), "{} vs {}", a.P, b.P);
            assert!((ia.nis - ib.nis).abs() <= 1e-12 * ib.nis.max(1e-300));
        }
    }
    // the UKF's measured sigma points against measure(): a sigma set with NaN y is the
    // unscented prediction, whose mean for a tiny spread is g(x)
    let m = ScannerModel::new(ScannerFilterParams { delay: DELAY, ..ScannerFilterParams::default() }).expect("model");
    let post = Estimate::new(Vector2::new(0.043, -3100.0), Matrix2::new(1e-16, 0.0, 0.0, 1e-10));
    let (u, _) = m.ukf_step(&post, 41.0, f64::NAN).expect("ukf");
    let g = m.transition(&post.x, 41.0);
    assert!((u.x - g).abs().max() <= 1e-12 * g.abs().max());
    let yv = m.measure(&g) + 0.01;
    let (_, iu) = m.ukf_step(&post, 41.0, yv).expect("ukf");
    let (_, ie) = m.ekf_step(&post, 41.0, yv).expect("ekf");
    assert!((iu.nis - ie.nis).abs() < 1e-6 * ie.nis, "{} vs {}", iu.nis, ie.nis);
}

#[test]
fn delay_splits_into_lag_and_subsample_rest() {
    let m = ScannerModel::new(ScannerFilterParams { delay: DELAY, ..ScannerFilterParams::default() }).expect("model");
    assert_eq!(m.lag, 175);
    assert!((m.frac - 0.8).abs() < 1e-6, "{}", m.frac);
    // an integer number of samples (up to rounding of delay/Ts) is exactly that lag
    for (d, lag) in [(0.0, 0usize), (3e-7, 3), (1.7e-5, 170)] {
        let m = ScannerModel::new(ScannerFilterParams { delay: d, ..ScannerFilterParams::default() }).expect("model");
        assert_eq!((m.lag, m.frac), (lag, 0.0), "delay {d}");
        assert_eq!(m.c_delay, RowVector2::new(1.0, 0.0));
    }
    // c·x(t) is θ(t − f·Ts) of the true motion to ≈ 1e-8 rad (third-order terms)
    let tr = TRUTH;
    let mut worst: f64 = 0.0;
    for i in 0..1000 {
        let t = i as f64 * 1.37e-7;
        let thb = (m.c_delay * tr.x(t))[(0, 0)];
        worst = worst.max((thb - tr.x(t - m.frac * 1e-7)[0]).abs());
    }
    eprintln!("sub-sample delay map: worst |c·x(t) − θ(t − f·Ts)| = {worst:.2e} rad");
    assert!(worst < 2e-8, "{worst:e}");
}

#[test]
fn weights_are_van_der_merwe() {
    let w = UkfWeights::merwe(1.0, 2.0, 0.0).expect("weights");
    assert_eq!((w.lambda, w.wm0, w.wc0, w.wi), (0.0, 0.0, 2.0, 0.25));
    assert!((w.gamma - 2f64.sqrt()).abs() < 1e-15);
    // NOTES.md: α = 0.1, κ = 1 gives a centre covariance weight of about −63
    let w = UkfWeights::merwe(0.1, 2.0, 1.0).expect("weights");
    assert!((w.wc0 - (-1.97 / 0.03 + 2.99)).abs() < 1e-9 && w.wc0 < -62.0, "{}", w.wc0);
    for (a, b, k) in [(1.0, 2.0, 0.0), (0.1, 2.0, 1.0), (1e-3, 2.0, 0.0), (0.5, 0.0, 3.0)] {
        let w = UkfWeights::merwe(a, b, k).expect("weights");
        assert!((w.wm0 + 4.0 * w.wi - 1.0).abs() < 1e-9, "mean weights sum to 1");
        assert!((w.wc0 + 4.0 * w.wi - (2.0 - a * a + b)).abs() < 1e-9 * w.wc0.abs().max(1.0));
    }
    assert!(UkfWeights::merwe(1.0, 2.0, -2.0).is_none());
}

#[test]
fn unscented_prediction_is_exact_for_linear_dynamics() {
    // V = 0: g is linear, so the UKF prior equals the EKF prior (the unscented transform is
    // exact for linear maps); NaN y: prediction only
    let m = ScannerModel::new(ScannerFilterParams::default()).expect("model");
    let post = Estimate::new(Vector2::new(0.031, 2500.0), Matrix2::new(4e-8, 3e-4, 3e-4, 9.0));
    for (a, b, k) in [(1.0, 2.0, 0.0), (0.5, 2.0, 1.0), (0.1, 2.0, 1.0)] {
        let m =
            ScannerModel::new(ScannerFilterParams { ukf_alpha: a, ukf_beta: b, ukf_kappa: k, ..m.params }).expect("m");
        let (u, iu) = m.ukf_step(&post, 0.0, f64::NAN).expect("ukf");
        let (e, ie) = m.ekf_step(&post, 0.0, f64::NAN).expect("ekf");
        assert!(iu.skipped_nan && ie.skipped_nan && !iu.fused && !iu.ekf_fallback);
        assert!(((u.x - e.x).component_div(&e.x)).abs().max() < 1e-12, "{} vs {}", u.x, e.x);
        for (p, q) in u.P.iter().zip(e.P.iter()) {
            // the −63 centre weight of α = 0.1 costs digits (cancellation), still far below
            assert!(
                (p - q).abs() < 1e-9 * q.abs() + 1e-12 * (e.P[(0, 0)] * e.P[(1, 1)]).sqrt(),
                "α {a}: {} vs {}",
                u.P,
                e.P
            );
        }
    }
    // with the drive the two differ only by the curvature of C′ across ±γ·σ_θ
    let (u, _) = m.ukf_step(&post, 60.0, f64::NAN).expect("ukf");
    let (e, _) = m.ekf_step(&post, 60.0, f64::NAN).expect("ekf");
    assert!((u.x - e.x).abs().max() < 1e-9 * e.x.abs().max());
}

// ---- the filters on data -----------------------------------------------------------------

#[test]
fn both_filters_track_and_are_compared() {
    // 10 MHz, R = 1.92e-4 V² (the noise of the data), delay 17.58 µs.
    // Q_θ is not tuned to the scores: it is the smallest decade in 1e11..1e17 whose EKF has
    // a mean NIS ≤ 1.05 (a consistent filter: innovations as large as it predicts) on a
    // training record (other seed, other phase); the same Q_θ then serves both filters on
    // the test record. Table 5.2's Q_θ = 1e11 is scored too.
    let tr = TRUTH;
    let train = Truth { A: 0.06, psi: -0.4 };
    let pt = params(FilterKind::Ekf, DELAY, train, 0.05);
    let rt = record(&pt, train, DELAY, 6e-3, 99);
    let mut q_sel = f64::NAN;
    for e in 11..=17 {
        let q = 10f64.powi(e);
        let nis = mean_nis(&ScannerFilterParams { Q_theta: q, ..pt }, &rt, 2e-3);
        eprintln!("training: Q_theta = 1e{e}: EKF mean NIS {nis:.3}");
        if nis <= 1.05 {
            q_sel = q;
            break;
        }
    }
    assert_eq!(q_sel, Q_TEST, "the NIS rule selects Q_TEST");

    let secs = 20e-3;
    let p0 = params(FilterKind::Ekf, DELAY, tr, 0.05);
    let r = record(&p0, tr, DELAY, secs, 2026);
    let truth = truth_periods(&r, p0.Ts, 1.0);
    let t_skip = 5e-3; // convergence excluded from the scores
    let skip = (t_skip / p0.Ts) as usize;
    let mut rows = Vec::new();
    for q in [1e11, q_sel] {
        for kind in [FilterKind::Ekf, FilterKind::Ukf] {
            let p = ScannerFilterParams { filter: kind, Q_theta: q, ..p0 };
            let out = run(&p, &r);
            let s = score(&out, &truth, t_skip);
            let th = theta_rmse(&out, &r, 1.0, skip);
            let st = out.stats;
            eprintln!(
                "Q_theta {q:.0e} {kind:?}: theta RMSE {:.3e} rad ({:.4}°), amplitude RMSE {:.4}° (bias {:+.4}°), phase RMSE {:.4}° (bias {:+.4}°) over {} periods; guard {}/{}/{}",
                th,
                th.to_degrees(),
                s.amplitude_rmse_deg,
                s.amplitude_bias_deg,
                s.phase_rmse_deg,
                s.phase_bias_deg,
                s.n_phase,
                st.cholesky_repairs,
                st.joseph_repairs,
                st.ekf_fallbacks
            );
            assert_eq!(st.warmup, 175);
            assert_eq!(st.updates, r.v.len() as u64 - 175);
            assert_eq!(st.ekf_fallbacks, 0);
            if q == q_sel {
                // tracking: every period paired, errors far below the 3.58° amplitude
                assert!(s.n_phase as f64 > 0.95 * (secs - t_skip) * F_DR / 2.0, "{kind:?}: {} periods", s.n_phase);
                assert!(th < 0.02 * tr.A, "{kind:?}: theta RMSE {th:e}");
                assert!(s.amplitude_rmse_deg < 0.05, "{kind:?}: {s:?}");
                assert!(s.phase_rmse_deg < 1.5, "{kind:?}: {s:?}");
                rows.push((th, s));
            } else {
                // Table 5.2's Q: the filter trusts the growing model and lags
                assert!(s.phase_bias_deg < -5.0, "{kind:?}: {s:?}");
            }
        }
    }
    let (e, u) = (rows[0], rows[1]);
    eprintln!(
        "UKF/EKF at Q_theta {q_sel:.0e}: theta {:.4}, amplitude {:.4}, phase {:.4} (Table 5.3: amplitude 0.63/5.04 = 0.125, phase 0.39/1.82 = 0.214)",
        u.0 / e.0,
        u.1.amplitude_rmse_deg / e.1.amplitude_rmse_deg,
        u.1.phase_rmse_deg / e.1.phase_rmse_deg
    );
    // measured: equal to a few 1e-4 (module docs: the sigma-point spread is ≈ 1e-4 rad
    // against θ0 = 0.2 rad, so both linearisations agree); the UKF must at least not lose
    assert!(u.0 <= 1.02 * e.0 && u.1.phase_rmse_deg <= 1.02 * e.1.phase_rmse_deg);
    assert!(u.1.amplitude_rmse_deg <= 1.02 * e.1.amplitude_rmse_deg);
    // the delay matters: the same UKF told delay = 0 on the delayed data
    let p = ScannerFilterParams { filter: FilterKind::Ukf, delay: 0.0, ..p0 };
    let out = run(&p, &r);
    let s = score(&out, &truth, t_skip);
    let th = theta_rmse(&out, &r, 1.0, skip);
    eprintln!(
        "UKF ignoring the 17.58 µs delay: theta RMSE {th:.3e} rad, phase RMSE {:.2}° (bias {:+.2}°) over {} periods",
        s.phase_rmse_deg, s.phase_bias_deg, s.n_phase
    );
    assert!(th > 10.0 * u.0, "{th:e}");
}

#[test]
fn present_estimate_predicts_over_the_delay() {
    let tr = TRUTH;
    let p = params(FilterKind::Ukf, DELAY, tr, 0.05);
    let r = record(&p, tr, DELAY, 8e-3, 5);
    let mut f = ScannerFilter::new(p, 0.0).expect("estimator");
    let (mut e2_now, mut e2_del, mut n) = (0.0, 0.0, 0);
    for k in 0..r.v.len() {
        f.step(r.v[k], r.y[k]).expect("step");
        if k > 50_000 && k % 97 == 0 {
            // predict_ahead is the estimate at t_{k+1}
            let now = f.predict_ahead();
            e2_now += (now.x[0] - tr.x((k + 1) as f64 * p.Ts)[0]).powi(2);
            let (tj, d) = f.delayed_estimate().expect("running");
            e2_del += (d.x[0] - tr.x(tj)[0]).powi(2);
            n += 1;
            assert!(now.P[(0, 0)] >= d.P[(0, 0)] * 0.5, "prediction adds uncertainty");
        }
    }
    let (now, del) = ((e2_now / n as f64).sqrt(), (e2_del / n as f64).sqrt());
    eprintln!("theta RMSE: delayed posterior {del:.3e} rad, present (predicted over 176 samples) {now:.3e} rad");
    assert!(now < 3.0 * del + 1e-4, "{now:e} vs {del:e}");
    assert!(now < 0.02 * tr.A);
}

#[test]
fn sign_ambiguity_wrong_sign_converges_to_minus_theta() {
    let tr = TRUTH;
    let p = params(FilterKind::Ekf, DELAY, tr, 0.0);
    let r = record(&p, tr, DELAY, 10e-3, 77);
    for kind in [FilterKind::Ekf, FilterKind::Ukf] {
        let pos = ScannerFilterParams { filter: kind, ..p };
        // the mirror start: −x̂₀ gives −x̂ (h even, g odd)
        let neg = ScannerFilterParams {
            initial: InitialState { theta: -pos.initial.theta, omega: -pos.initial.omega, ..pos.initial },
            ..pos
        };
        let a = run(&pos, &r);
        let b = run(&neg, &r);
        let mut worst: f64 = 0.0;
        for (ea, eb) in a.est.iter().zip(b.est.iter()) {
            worst = worst.max((ea.x + eb.x).abs().max() / ea.x.abs().max());
            if kind == FilterKind::Ekf {
                assert_eq!(ea.x, -eb.x, "the EKF mirrors bit for bit");
                assert_eq!(ea.P, eb.P);
            }
        }
        assert!(worst < 1e-9, "{kind:?}: {worst:e}");
        // a wrong-sign start with a 30 % amplitude error and a wide prior still locks onto −θ
        let wrong = ScannerFilterParams {
            initial: InitialState {
                theta: -0.7 * pos.initial.theta,
                omega: -0.7 * pos.initial.omega,
                P_theta: (0.3 * tr.A).powi(2),
                ..pos.initial
            },
            ..pos
        };
        let c = run(&wrong, &r);
        let skip = (3e-3 / p.Ts) as usize;
        let (minus, plus) = (theta_rmse(&c, &r, -1.0, skip), theta_rmse(&c, &r, 1.0, skip));
        // amplitude and phase do not depend on the sign once the truth is aligned (−θ_true)
        let sm = score(&c, &truth_periods(&r, p.Ts, -1.0), 3e-3);
        let sa = score(&a, &truth_periods(&r, p.Ts, 1.0), 3e-3);
        eprintln!(
            "{kind:?} wrong-sign start: theta RMSE vs −truth {minus:.2e} rad, vs truth {plus:.2e} rad; aligned amplitude/phase RMSE {:.4}°/{:.4}° (right-sign run {:.4}°/{:.4}°)",
            sm.amplitude_rmse_deg, sm.phase_rmse_deg, sa.amplitude_rmse_deg, sa.phase_rmse_deg
        );
        assert!(minus < 0.02 * tr.A && plus > 1.2 * tr.A, "{kind:?}: {minus:e} {plus:e}");
        assert!(sm.n_phase > 100 && sm.phase_rmse_deg < 1.5 && sm.amplitude_rmse_deg < 0.05, "{sm:?}");
        // unaligned scoring pairs nothing (the periods are half a motion period apart)
        assert_eq!(score(&c, &truth_periods(&r, p.Ts, 1.0), 3e-3).n_paired, 0);
    }
}

// ---- robustness --------------------------------------------------------------------------

#[test]
fn nan_is_skipped_and_counted_infinity_is_an_error_that_changes_nothing() {
    let tr = TRUTH;
    for kind in [FilterKind::Ekf, FilterKind::Ukf] {
        let p = params(kind, 3.3e-7, tr, 0.0);
        let mut r = record(&p, tr, 3.3e-7, 2e-3, 9);
        for k in (1000..r.y.len()).step_by(7) {
            r.y[k] = f64::NAN;
        }
        let n_nan = r.y.iter().filter(|y| y.is_nan()).count() as u64;
        let out = run(&p, &r);
        let st = out.stats;
        assert_eq!(st.skipped_nan, n_nan, "{kind:?}");
        assert_eq!(st.updates + st.skipped_nan + st.warmup, st.samples);
        assert_eq!(st.warmup, 3);
        assert!(theta_rmse(&out, &r, 1.0, 10_000) < 0.02 * tr.A);
        // errors leave everything as it was
        let mut f = ScannerFilter::new(p, 0.0).expect("estimator");
        for k in 0..100 {
            f.step(r.v[k], r.y[k]).expect("step");
        }
        let before = bincode::serialize(&f).expect("serialize");
        assert!(matches!(f.step(30.0, f64::INFINITY), Err(EkfError::InfiniteMeasurement { what: "y_cap", .. })));
        assert!(matches!(f.step(f64::NAN, 1.0), Err(EkfError::InfiniteMeasurement { what: "v_drive", .. })));
        assert_eq!(bincode::serialize(&f).expect("serialize"), before);
    }
}

#[test]
fn ukf_guard_repairs_or_falls_back_and_never_panics() {
    let m = ScannerModel::new(ScannerFilterParams::default()).expect("model");
    let x = Vector2::new(0.04, -3000.0);
    let y = m.measure(&x) + 0.01;
    // (1) numerically singular: the Schur complement is −1e-22 (rounding-level): repaired
    let P = Matrix2::new(1e-8, 1e-4, 1e-4, 1.0 - 1e-14);
    assert!(chol2(&P).is_none());
    let (e, i) = m.ukf_step(&Estimate::new(x, P), 30.0, y).expect("repaired");
    assert!(i.cholesky_repair && !i.ekf_fallback && i.fused, "{i:?}");
    assert!(is_pd2(&e.P));
    // (2) asymmetric but positive definite after symmetrisation: still repaired, not refused
    let P = Matrix2::new(1e-8, 2e-5, -2e-5, 1.0);
    let (_, i) = m.ukf_step(&Estimate::new(x, P), 30.0, y).expect("repaired");
    assert!(!i.ekf_fallback, "{i:?}");
    // (3) clearly indefinite: no jitter fixes it; the EKF fallback then finds the prior not
    // positive definite and reports it as a value
    let P = Matrix2::new(1e-8, 1e-3, 1e-3, 1.0);
    let r = m.ukf_step(&Estimate::new(x, P), 30.0, y);
    assert!(matches!(r, Err(EkfError::NotPositiveDefinite { .. })), "{r:?}");
    // (4) NaN covariance: an error value, no panic
    let P = Matrix2::new(f64::NAN, 0.0, 0.0, 1.0);
    assert!(m.ukf_step(&Estimate::new(x, P), 30.0, y).is_err());
    // (5) guard 2 on an inconsistent cross covariance (P_xy too large for P⁻ and S: the
    // plain P⁻ − K·S·Kᵀ = I − 4·e₁e₁ᵀ is indefinite): the Joseph form stays definite and
    // agrees with the textbook form where that one is valid
    let (xm, Pm) = (Vector2::new(0.01, 5.0), Matrix2::new(1.0, 0.0, 0.0, 1.0));
    let Pxy = Vector2::new(2.0, 0.0);
    assert!(!is_pd2(&(Pm - Pxy * Pxy.transpose() / 1.0)));
    let (e, S) = m.joseph_posterior(&xm, &Pm, &Pxy, 0.1).expect("joseph");
    assert!(is_pd2(&e.P) && (S - (4.0 + m.params.R)).abs() < 1e-12, "{} {S}", e.P);
    let Pxy = Vector2::new(3e-5, -1e-4);
    let Pm = Matrix2::new(1e-8, 1e-6, 1e-6, 1.0);
    let (e, S) = m.joseph_posterior(&xm, &Pm, &Pxy, 0.01).expect("joseph");
    let H = Pxy.transpose() * Pm.try_inverse().expect("invertible");
    assert!((S - ((H * Pm * H.transpose())[(0, 0)] + m.params.R)).abs() < 1e-15);
    let plain = Pm - Pxy * Pxy.transpose() / S;
    assert!((e.P - plain).abs().max() < 1e-12 * Pm.abs().max(), "{} vs {plain}", e.P);
    assert!(m.joseph_posterior(&xm, &Matrix2::zeros(), &Pxy, 0.0).is_none());
    // (6) the fragile weights (W₀ᶜ ≈ −63) run a whole record, guarded
    let tr = TRUTH;
    let p = ScannerFilterParams { ukf_alpha: 0.1, ukf_kappa: 1.0, ..params(FilterKind::Ukf, 0.0, tr, 0.05) };
    let r = record(&p, tr, 0.0, 5e-3, 3);
    let out = run(&p, &r);
    let st = out.stats;
    let th = theta_rmse(&out, &r, 1.0, 20_000);
    eprintln!(
        "alpha 0.1, kappa 1: theta RMSE {th:.3e} rad, cholesky repairs {}, joseph repairs {}, EKF fallbacks {}",
        st.cholesky_repairs, st.joseph_repairs, st.ekf_fallbacks
    );
    assert!(th < 0.05 * tr.A, "{th:e}");
}

#[test]
fn bad_parameters_are_refused_with_their_names() {
    let d = ScannerFilterParams::default();
    let cases: [(ScannerFilterParams, &str); 13] = [
        (ScannerFilterParams { Ts: 0.0, ..d }, "Ts"),
        (ScannerFilterParams { Ts: 2.3e-17, ..d }, "smallest sample period"),
        (ScannerFilterParams { J: -1.0, ..d }, "J"),
        (ScannerFilterParams { theta0: f64::NAN, ..d }, "theta0"),
        (ScannerFilterParams { R: 0.0, ..d }, "R"),
        (ScannerFilterParams { b: -1e-12, ..d }, "b ="),
        (ScannerFilterParams { a_cir: 0.0, ..d }, "a_cir"),
        (ScannerFilterParams { Q_theta: -1.0, ..d }, "Q_theta"),
        (ScannerFilterParams { ukf_kappa: -2.0, ..d }, "ukf_alpha^2"),
        (ScannerFilterParams { delay: -1e-9, ..d }, "delay"),
        (ScannerFilterParams { delay: 1.0, ..d }, "delay/Ts"),
        (ScannerFilterParams { initial: InitialState { theta: 0.0, omega: 0.0, ..d.initial }, ..d }, "fixed point"),
        // (the long FMI 3.0 call fuzzer: a subnormal P_omega_init made an initial estimate that its
        // own state check refused as not positive definite)
        (
            ScannerFilterParams { initial: InitialState { P_omega: 3.5e-323, ..d.initial }, ..d },
            "P_theta_init * P_omega_init",
        ),
    ];
    for (p, name) in cases {
        let e = ScannerModel::new(p).expect_err(name);
        assert!(e.contains(name), "{name}: {e}");
    }
    assert_eq!(FilterKind::from_code(2), Ok(FilterKind::Ukf));
    assert_eq!(FilterKind::from_code(1).map(FilterKind::code), Ok(1));
    assert!(FilterKind::from_code(3).is_err());
    assert!(ScannerFilter::new(d, f64::NAN).is_err());
    // θ = 0 with ω ≠ 0 is a valid start (it leaves the fixed point)
    assert!(ScannerModel::new(ScannerFilterParams {
        initial: InitialState { theta: 0.0, omega: 100.0, ..d.initial },
        ..d
    })
    .is_ok());
}

#[test]
fn restored_states_are_checked_field_by_field() {
    let tr = TRUTH;
    // lag 3 (drive window 5) with a sub-sample rest; 2000 samples: windows wrapped, periods
    let p = params(FilterKind::Ukf, 3.3e-7, tr, 0.05);
    let r = record(&p, tr, 3.3e-7, 2e-4, 4);
    let fresh = ScannerFilter::new(p, 0.0).expect("estimator");
    fresh.check_restored(&fresh, true).expect("a new estimator");
    let mut f = ScannerFilter::new(p, 1e-3).expect("estimator");
    for k in 0..r.v.len() {
        f.step(r.v[k], r.y[k]).expect("step");
        if k < 8 || k % 331 == 0 {
            f.check_restored(&fresh, true).unwrap_or_else(|e| panic!("after sample {k}: {e}"));
        }
    }
    assert!(f.last_period().is_some() && f.stats.updates > 0);
    type Forge = (&'static str, fn(&mut ScannerFilter));
    let cases: [Forge; 14] = [
        ("head = 5 is not n mod", |f| f.head = f.drive.len()),
        ("drive window length", |f| f.drive.push(0.0)),
        ("lag", |f| f.model.lag += 1),
        ("the model's constants", |f| f.model.Q[(1, 1)] *= 2.0),
        ("est.x[0] = NaN", |f| f.est.x[0] = f64::NAN),
        ("est: P", |f| f.est.P[(0, 1)] = 1.0),
        ("present.P[3] = inf", |f| f.present.P[(1, 1)] = f64::INFINITY),
        ("drive[2] = inf", |f| f.drive[2] = f64::INFINITY),
        ("stats.samples", |f| f.stats.samples += 1),
        ("stats.updates + stats.skipped_nan", |f| f.stats.skipped_nan = u64::MAX),
        ("since_sync = 1099511627776 exceeds", |f| f.since_sync = 1 << 40),
        ("e_est = ", |f| f.e_est *= 1.0 + 1e-6),
        ("e_present = ", |f| f.e_present = f.model.gauss(f.present.x[0] + 1e-3)),
        ("period metrics: angle tracker: n =", |f| {
            f.metrics = PeriodMetrics::new(PeriodMetricsConfig::for_sampling(f.model.params.Ts)).expect("metrics")
        }),
    ];
    let mut g = ScannerFilter::new(p, 2.5).expect("estimator");
    g.check_restored(&fresh, true).expect("a new estimator with another start time");
    g.phi[(0, 1)] = 1e-9;
    let e = g.check_restored(&fresh, true).expect_err("phi before the first sample");
    assert!(e.contains("before the first sample"), "{e}");
    for (what, forge) in cases {
        let mut g = f.clone();
        forge(&mut g);
        let e = g.check_restored(&fresh, true).expect_err(what);
        assert!(e.contains(what), "{what}: {e}");
    }
    // a state saved after an output went non-finite may hold a non-finite present estimate
    let mut g = f.clone();
    g.present.x[0] = f64::NAN;
    g.check_restored(&fresh, false).expect("outputs_finite = false");
    // whatever the counters say, the window loops are bounded by the drive ring (lag + 1)
    let mut g = f.clone();
    (g.model.lag, g.n) = (1 << 40, (1 << 40) - 1);
    g.head = (g.n % g.drive.len() as u64) as usize;
    let t = std::time::Instant::now();
    g.step(30.0, 1.0).expect("warm-up step of the forged state");
    let _ = g.predict_ahead();
    assert!(t.elapsed().as_secs_f64() < 0.1, "{:?}", t.elapsed());
}

#[test]
fn state_round_trips_mid_run_and_reset_restarts() {
    let tr = TRUTH;
    let p = params(FilterKind::Ukf, DELAY, tr, 0.05);
    let r = record(&p, tr, DELAY, 1e-3, 1);
    let mut f = ScannerFilter::new(p, 0.0).expect("estimator");
    let half = r.v.len() / 2;
    for k in 0..half {
        f.step(r.v[k], r.y[k]).expect("step");
    }
    let bytes = bincode::serialize(&f).expect("serialize");
    let mut g: ScannerFilter = bincode::deserialize(&bytes).expect("deserialize");
    // (compared as bytes: the learnt-mid-level NaN of the drive tracker is ≠ itself)
    assert_eq!(bincode::serialize(&g).expect("serialize"), bytes);
    for k in half..r.v.len() {
        let a = f.step(r.v[k], r.y[k]).expect("step");
        let b = g.step(r.v[k], r.y[k]).expect("step");
        assert_eq!(a, b);
    }
    assert_eq!(bincode::serialize(&f).expect("s"), bincode::serialize(&g).expect("s"));
    assert!(f.last_period().is_some());
    // reset: the same as new
    f.reset();
    let fresh = ScannerFilter::new(p, 0.0).expect("estimator");
    assert_eq!(bincode::serialize(&f).expect("s"), bincode::serialize(&fresh).expect("s"));
    assert_eq!(f.predict_ahead(), p.initial_estimate());
    assert!(f.delayed_estimate().is_none());
}

mod hot;
