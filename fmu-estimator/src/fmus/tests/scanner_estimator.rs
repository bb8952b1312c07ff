//! Tests of the `scanner_estimator` FMU (`super` is the FMU's module).
use super::*;
use fmu_export::fmi2::model::{Adapter, Phase};
use fmu_export::vars::{value_reference, BaseType};
use std::f64::consts::PI;

fn ctx() -> Context {
    Context { instance_name: "t".into(), resource_dir: None }
}

fn vr(name: &str) -> u32 {
    value_reference(ScannerEstimator::variables(), name).expect("variable exists").1
}

#[test]
fn table_has_spec_3_6_names() {
    let names: Vec<&str> = ScannerEstimator::variables().iter().map(|v| v.name).collect();
    for want in "v_drive y_cap Ts J k b C0 theta0 Cb a_cir b_cir Q_theta R filter ukf_alpha ukf_beta ukf_kappa delay \
                 theta_init omega_init P_theta_init P_omega_init theta omega P_theta P_omega amplitude_deg phase_deg"
        .split_whitespace()
    {
        assert!(names.contains(&want), "{want} missing");
    }
    fmu_export::vars::check_table(ScannerEstimator::variables()).expect("valid table");
    assert_eq!(value_reference(ScannerEstimator::variables(), "filter").expect("filter").0, BaseType::Integer);
    assert_eq!(value_reference(ScannerEstimator::variables(), "period_count").expect("count").0, BaseType::Integer);
}

#[test]
fn initialize_names_bad_parameters() {
    type Case = (&'static str, fn(&mut M));
    let cases: [Case; 6] = [
        ("Ts", |m| m.p.Ts = 0.0),
        ("filter", |m| m.filter = 3),
        ("euler", |m| m.euler = 0),
        ("theta0", |m| m.p.theta0 = 0.0),
        ("delay", |m| m.p.delay = -1e-6),
        ("fixed point", |m| {
            m.p.initial.theta = 0.0;
            m.p.initial.omega = 0.0
        }),
    ];
    for (name, f) in cases {
        let mut m = ScannerEstimator::new(&ctx()).expect("new");
        f(&mut m);
        let e = m.initialize().expect_err(name);
        assert!(e.contains(name), "{name}: {e}");
    }
}

/// A steady motion θ = A·sin(π f t + ψ) read through the lumped model with a delay.
fn feed(m: &mut M, n: usize, h_samples: u64, delay: f64) -> Vec<(f64, f64)> {
    let (A, psi, f) = (0.04, 0.4, 31.12e3);
    let Ts = m.p.Ts;
    let (C0, th0, Cb, a_cir, b_cir) = (m.p.C0, m.p.theta0, m.p.Cb, m.p.a_cir, m.p.b_cir);
    let c = move |th: f64| C0 * (-(th / th0).powi(2)).exp() + Cb;
    let mut out = Vec::new();
    let mut t = 0.0;
    let mut k = 0usize;
    while k < n {
        let tk = k as f64 * Ts;
        let th = A * (PI * f * (tk - delay) + psi).sin();
        m.v_drive = 30.0 + 30.0 * (2.0 * PI * f * tk).sin();
        m.y_cap = a_cir * c(th) + b_cir;
        m.theta_ref = A * (PI * f * tk + psi).sin();
        let h = h_samples as f64 * Ts;
        m.do_step(t, h, h_samples).expect("step");
        t += h;
        k += h_samples as usize;
        let tn = k as f64 * Ts;
        out.push((m.present.x[0], A * (PI * f * tn + psi).sin()));
    }
    out
}

#[test]
fn tracks_a_steady_motion_and_scores_the_reference_with_the_same_code() {
    for filter in [1, 2] {
        let mut m = ScannerEstimator::new(&ctx()).expect("new");
        m.filter = filter;
        m.p.Q_theta = 1e14;
        m.p.delay = 3.3e-6;
        m.p.initial.theta = 0.04 * 0.4f64.sin();
        m.p.initial.omega = 0.04 * PI * 31.12e3 * 0.4f64.cos();
        m.score_reference = true;
        m.initialize().expect("init");
        let out = feed(&mut m, 40_000, 1, 3.3e-6);
        let err = out[20_000..].iter().map(|(e, t)| (e - t).powi(2)).sum::<f64>() / 20_000.0;
        assert!(err.sqrt() < 1e-3, "filter {filter}: present theta RMSE {:e}", err.sqrt());
        assert!(m.est_periods.count > 10 && m.ref_periods.count > 10, "{:?} {:?}", m.est_periods, m.ref_periods);
        // noise-free lumped data: the estimate's last period matches the reference's
        // (the explicit-Euler model lags by ≈ 1° at Q_theta = 1e14: scanner.rs module docs)
        assert!(
            (m.est_periods.amplitude_deg - m.ref_periods.amplitude_deg).abs() < 0.05,
            "{:?} {:?}",
            m.est_periods,
            m.ref_periods
        );
        assert!(
            (m.est_periods.phase_deg - m.ref_periods.phase_deg).abs() < 2.0,
            "{:?} {:?}",
            m.est_periods,
            m.ref_periods
        );
        assert!((m.t_delayed - (40_000 - 1 - 33) as f64 * 1e-7).abs() < 1e-12, "{}", m.t_delayed);
    }
}

#[test]
fn multi_sample_steps_equal_single_samples() {
    let mk = || {
        let mut m = ScannerEstimator::new(&ctx()).expect("new");
        m.p.Q_theta = 1e14;
        m.initialize().expect("init");
        m
    };
    let (mut a, mut b) = (mk(), mk());
    feed(&mut a, 3000, 1, 0.0);
    feed(&mut b, 3000, 3, 0.0);
    // b holds inputs over 3 samples: different data; compare b with a per-sample run of the
    // same held inputs instead
    let mut c = mk();
    let Ts = c.p.Ts;
    let (A, psi, f) = (0.04, 0.4, 31.12e3);
    let (C0, th0, Cb, a_cir, b_cir) = (c.p.C0, c.p.theta0, c.p.Cb, c.p.a_cir, c.p.b_cir);
    let cap = move |th: f64| C0 * (-(th / th0).powi(2)).exp() + Cb;
    let mut t = 0.0;
    for k in (0..3000).step_by(3) {
        let tk = k as f64 * Ts;
        c.v_drive = 30.0 + 30.0 * (2.0 * PI * f * tk).sin();
        c.y_cap = a_cir * cap(A * (PI * f * tk + psi).sin()) + b_cir;
        for _ in 0..3 {
            c.do_step(t, Ts, 1).expect("step");
            t += Ts;
        }
    }
    assert_eq!(b.present, c.present);
    assert_eq!(b.delayed, c.delayed);
    assert!(a.present.x[0].is_finite());
}

#[test]
fn a_failing_sample_rolls_the_whole_step_back() {
    let mut m = ScannerEstimator::new(&ctx()).expect("new");
    m.filter = 1;
    m.initialize().expect("init");
    feed(&mut m, 300, 1, 0.0);
    let snap =
        |m: &M| bincode::serialize(&(&m.core, &m.present, &m.delayed, m.n, m.nis, &m.est_periods)).expect("serialize");
    let before = snap(&m);
    // an indefinite covariance makes the EKF update fail
    if let Some(c) = m.core.as_mut() {
        c.force_estimate_for_tests(Estimate::new(
            c.delayed_estimate().expect("running").1.x,
            nalgebra::Matrix2::new(1e-8, 1e-3, 1e-3, 1.0),
        ));
    }
    let forced = snap(&m);
    assert!(forced != before);
    let e = m.do_step(300e-7, 5e-7, 5).expect_err("indefinite");
    assert!(e.contains("EKF sample 1 of 5") && e.contains("refused"), "{e}");
    assert!(snap(&m) == forced, "the refused step changed the state");
}

/// `m` serialised by the layer as saved in state `word` at time `start + clock_n·Ts`, then
/// decoded and accepted as `fmi2DeSerializeFMUstate` does; with the bytes.
fn through_layer_at(m: &M, word: u32, start: f64, clock_n: u64) -> Result<(M, Vec<u8>), String> {
    use fmu_export::fmi2::core::{Clock, CoreSnapshot};
    let s = Adapter::<M>::create(&ctx())?;
    let core = CoreSnapshot {
        state: word,
        clock: Clock { start, anchor: start, h: m.p.Ts, n: clock_n },
        dirty: false,
        stop_time: None,
    };
    let bytes = s.encode(m as &(dyn std::any::Any + Send), &core)?;
    let (_, b) = s.decode(&bytes)?;
    let b = b.downcast_ref::<M>().expect("a ScannerEstimator").clone();
    assert_eq!(s.encode(&b as &(dyn std::any::Any + Send), &core)?, bytes, "decode -> encode is not the identity");
    Ok((b, bytes))
}

fn through_layer(m: &M, word: u32, clock_n: u64) -> Result<(M, Vec<u8>), String> {
    through_layer_at(m, word, 0.0, clock_n)
}

fn configured(filter: i32, score_reference: bool, delay: f64) -> M {
    let mut m = ScannerEstimator::new(&ctx()).expect("new");
    (m.filter, m.score_reference, m.p.delay, m.p.Q_theta) = (filter, score_reference, delay, 1e14);
    m.initialize().expect("init");
    m
}

#[test]
fn produced_states_are_accepted_and_continue_bit_identically() {
    use fmu_export::fmi2::core::st;
    let bytes = |m: &M| bincode::serialize(m).expect("serialize");
    for (filter, reference, delay, h) in [(2, true, 3.3e-6, 3), (1, false, 0.0, 1), (2, false, 1.23e-7, 7)] {
        let mut m = configured(filter, reference, delay);
        let mut checkpoints = vec![m.clone()];
        for (samples, h) in [(21, 1), (3000, h), (700, h)] {
            feed(&mut m, samples, h, delay);
            checkpoints.push(m.clone());
        }
        assert!(m.est_periods.count > 0 && (m.ref_periods.count > 0) == reference, "{:?}", m.est_periods);
        // a refused step (infinite measurement) leaves the rollback copies behind
        m.y_cap = f64::INFINITY;
        m.do_step(0.0, 5e-7, 5).expect_err("infinite y_cap");
        m.y_cap = 0.0;
        checkpoints.push(m.clone());
        for a in &checkpoints {
            for word in [st::STEP_COMPLETE, st::TERMINATED] {
                let (b, _) =
                    through_layer(a, word, a.n).unwrap_or_else(|e| panic!("filter {filter}, n = {}: {e}", a.n));
                assert_eq!(bytes(&b), bytes(a));
            }
            let (mut a, mut b) = (a.clone(), through_layer(a, st::STEP_COMPLETE, a.n).expect("accepted").0);
            let (ra, rb) = (feed(&mut a, 400, h, delay), feed(&mut b, 400, h, delay));
            assert!(ra.iter().zip(&rb).all(|(p, q)| p.0.to_bits() == q.0.to_bits()), "filter {filter}: outputs differ");
            assert_eq!(bytes(&a), bytes(&b), "filter {filter}: the states differ after the continuation");
        }
    }
    // a state saved after an output went non-finite (v_drive = 1e200 overflows the present
    // estimate's propagation) is accepted in the Error state only
    let mut m = configured(2, false, 0.0);
    feed(&mut m, 50, 1, 0.0);
    m.v_drive = 1e200;
    m.do_step(0.0, 1e-7, 1).expect("the step itself succeeds");
    assert!(!m.present.x[1].is_finite() || !m.present.P[(1, 1)].is_finite(), "{:?}", m.present);
    through_layer(&m, st::ERROR, m.n).expect("Error state");
    through_layer(&m, st::STEP_COMPLETE, m.n).expect_err("non-finite outputs");
    // an experiment that starts at 2.5 s: a refused first step changes nothing, not even
    // the anchor of the sample clock; the first good step anchors it there
    let mut m = configured(2, true, 3.3e-6);
    let y0 = m.y_cap;
    let before = bytes(&m);
    m.y_cap = f64::INFINITY;
    m.do_step(2.5, 1e-7, 1).expect_err("infinite y_cap");
    m.y_cap = y0;
    assert_eq!(bytes(&m), before, "a refused first step changed the estimator");
    m.y_cap = 6.0;
    for k in 0..50 {
        m.do_step(2.5 + k as f64 * 1e-7, 1e-7, 1).expect("step");
    }
    through_layer_at(&m, st::STEP_COMPLETE, 2.5, 50).expect("50 samples after 2.5 s");
}

#[test]
fn forged_states_are_refused_naming_the_field() {
    use fmu_export::fmi2::core::st;
    let mut m = configured(2, true, 3.3e-6);
    feed(&mut m, 3000, 1, 3.3e-6);
    let n = m.n;
    type Forge = (&'static str, fn(&mut M));
    let cases: [Forge; 9] = [
        ("the parameters", |m| m.p.filter = FilterKind::Ekf),
        ("estimator: the model's constants", |m| {
            if let Some(c) = m.core.as_mut() {
                *c = Core::new(ScannerFilterParams { R: 2.0 * m.p.R, ..m.p }, 0.0).expect("core");
            }
        }),
        ("n = 3001 samples, but the estimator consumed 3000", |m| m.n += 1),
        ("t_start = 1e-6 s, but the estimator's is 0.0 s", |m| m.t_start = 1e-6),
        ("reference metrics: angle tracker: n = 0 samples, but 3000 were fed", |m| {
            m.reference = PeriodMetrics::new(PeriodMetricsConfig::for_sampling(m.p.Ts)).ok();
        }),
        ("present = ", |m| m.present.x[0] += 1e-9),
        ("delayed = ", |m| m.t_delayed += 1e-7),
        ("nis = -1e0", |m| m.nis = -1.0),
        ("the period outputs", |m| m.est_periods.count += 1),
    ];
    for (what, forge) in cases {
        let mut g = m.clone();
        forge(&mut g);
        let e = through_layer(&g, st::STEP_COMPLETE, n).map(|_| ()).expect_err(what);
        assert!(e.contains(what), "{what}: {e}");
    }
    // a counter inconsistent with the instance time: the state claims one more step of h
    let e = through_layer(&m, st::STEP_COMPLETE, n + 1).map(|_| ()).expect_err("time");
    assert!(e.contains("t_start + n*Ts") && e.contains("does not match the instance time"), "{e}");
    through_layer(&m, st::STEP_COMPLETE, n).expect("the unforged state");
}

#[test]
fn through_the_layer_steps_are_checked_against_ts() {
    let mut s = Adapter::<ScannerEstimator>::create(&ctx()).expect("create");
    s.set_real(Phase::Setup, &[vr("Q_theta")], &[1e14]).expect("set");
    s.initialize().expect("init");
    assert_eq!(s.sample_time(), Some(1e-7));
    let mut out = [0.0];
    s.get_real(&[vr("theta")], &mut out).expect("get");
    assert_eq!(out[0], 0.05);
}
