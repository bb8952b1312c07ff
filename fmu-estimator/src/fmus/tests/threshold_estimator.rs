//! Tests of the `threshold_estimator` FMU (`super` is the FMU's module).
use super::*;
use fmu_export::fmi2::model::{Adapter, Phase};
use fmu_export::vars::{value_reference, BaseType};

fn ctx() -> Context {
    Context { instance_name: "t".into(), resource_dir: None }
}

#[test]
fn table_matches_spec_3_5() {
    let names: Vec<&str> = ThresholdEstimator::variables().iter().map(|v| v.name).collect();
    let spec = "v_drive y_cap Ts omega_n zeta J Cdr0 theta0_dr profile C0 theta0 Cb theta_th N_g N_theta R_s V_bias \
                R_cap R_theta_th Q_theta Q_omega dog_width dog_sigma dog_min_response hybrid jacobian theta_init \
                omega_init P_theta_init P_omega_init theta omega P_theta P_omega threshold_event threshold_count";
    for n in spec.split_whitespace() {
        assert!(names.contains(&n), "{n} missing");
    }
    fmu_export::vars::check_table(ThresholdEstimator::variables()).expect("valid table");
    let vr = |n: &str| value_reference(ThresholdEstimator::variables(), n).expect("exists").0;
    assert_eq!(vr("hybrid"), BaseType::Boolean);
    assert_eq!(vr("threshold_event"), BaseType::Boolean);
    assert_eq!(vr("threshold_count"), BaseType::Integer);
    assert_eq!(vr("dog_width"), BaseType::Integer);
    assert_eq!(vr("jacobian"), BaseType::Integer);
}

/// `jacobian` through the layer: 1 and 2 are accepted (1 the start value), anything else is
/// refused naming the variable and the value, and changes nothing; 2 builds the full-Jacobian
/// filter, 1 (or the start value) the pseudo-linear one, and the two differ on the same data.
#[test]
fn jacobian_is_validated_and_selects_the_y_cap_row() {
    use crate::estimation::Jacobian;
    let (_, vr_j) = value_reference(ThresholdEstimator::variables(), "jacobian").expect("jacobian");
    let mut s = Adapter::<ThresholdEstimator>::create(&ctx()).expect("create");
    let mut got = [0];
    s.get_integer(&[vr_j], &mut got).expect("get");
    assert_eq!(got, [1]);
    for bad in [0, 3, -1, i32::MAX] {
        let e = s.set_integer(Phase::Setup, &[vr_j], &[bad]).expect_err("out of range");
        assert!(e.contains("jacobian") && e.contains(&format!("{bad}")), "{e}");
        s.get_integer(&[vr_j], &mut got).expect("get");
        assert_eq!(got, [1], "a refused set changed the value");
    }
    s.set_integer(Phase::Setup, &[vr_j], &[2]).expect("2 is valid");
    s.initialize().expect("init");
    // the filters the parameters build
    let mut outs = Vec::new();
    for j in [None, Some(1), Some(2)] {
        let mut m = ThresholdEstimator::new(&ctx()).expect("new");
        (m.p.c0, m.p.theta0, m.p.initial.omega) = (10e-12, 0.1, 500.0);
        if let Some(j) = j {
            m.p.jacobian = j;
        }
        m.initialize().expect("init");
        let want = if j == Some(2) { Jacobian::Full } else { Jacobian::PseudoLinear };
        assert_eq!(m.filter.as_ref().expect("filter").model().jacobian, want);
        m.y_cap = 0.3;
        m.do_step(0.0, 20.0 * m.p.Ts, 20).expect("step");
        outs.push(m.est);
    }
    assert_eq!(outs[0], outs[1], "jacobian = 1 is the start value's filter");
    assert_ne!(outs[1], outs[2], "jacobian = 2 changes the estimate");
}

#[test]
fn initialize_names_bad_parameters() {
    type Case = (&'static str, fn(&mut M));
    let cases: [Case; 8] = [
        ("Ts", |m| m.p.Ts = 0.0),
        ("omega_n", |m| m.p.omega_n = 0.0),
        ("J", |m| m.p.J = 0.0),
        ("R_cap", |m| m.p.R_cap = 0.0),
        ("R_theta_th", |m| m.p.R_theta_th = 0.0),
        ("dog_sigma", |m| {
            m.p.dog_width = 20;
            m.p.dog_sigma = 15.0
        }),
        ("P_theta_init", |m| m.p.initial.P_theta = 0.0),
        ("N_theta", |m| {
            m.p.profile = 2;
            m.p.n_theta = 0.0
        }),
    ];
    for (name, f) in cases {
        let mut m = ThresholdEstimator::new(&ctx()).expect("new");
        f(&mut m);
        let e = m.initialize().expect_err(name);
        assert!(e.contains(name), "{name}: {e}");
    }
}

/// One step of n samples = n single-sample steps; the outputs follow the core filter.
#[test]
fn steps_follow_the_core_filter() {
    let mut m = ThresholdEstimator::new(&ctx()).expect("new");
    m.p.c0 = 10e-12;
    m.p.theta0 = 0.1;
    m.p.initial.theta = 0.0;
    m.p.initial.omega = 500.0;
    m.initialize().expect("init");
    let mut core = m.build().expect("core");
    let mut a = m.clone();
    a.y_cap = 0.3;
    a.do_step(0.0, 3.0 * a.p.Ts, 3).expect("step");
    let mut want = None;
    for _ in 0..3 {
        core.step(0.0, 0.3).expect("core step");
        want = Some(*core.prior());
    }
    assert_eq!(Some(a.est), want);
    let mut b = m.clone();
    b.y_cap = 0.3;
    for k in 0..3 {
        b.do_step(k as f64 * b.p.Ts, b.p.Ts, 1).expect("step");
    }
    assert_eq!(a.est, b.est);
    assert!(!a.event && a.count == 0 && a.last_time == -1.0);
}

#[test]
fn through_the_layer() {
    let mut s = Adapter::<ThresholdEstimator>::create(&ctx()).expect("create");
    let (_, vr_q) = value_reference(ThresholdEstimator::variables(), "Q_omega").expect("Q_omega");
    s.set_real(Phase::Setup, &[vr_q], &[4e-2]).expect("set Q_omega");
    s.initialize().expect("init");
    assert_eq!(s.sample_time(), Some(2e-6));
    let (_, vr_pt) = value_reference(ThresholdEstimator::variables(), "P_theta").expect("P_theta");
    let mut out = [0.0];
    s.get_real(&[vr_pt], &mut out).expect("get");
    assert_eq!(out[0], 1e-6);
}

fn enc(m: &M) -> Vec<u8> {
    bincode::serialize(m).expect("serialize")
}

/// The model a state of `m` decodes to, accepted as the layer would (against the same
/// parameters, just initialised) at the instance time `t`.
fn restore(m: &M, t: f64, start: f64) -> Result<M, String> {
    let mut fresh = m.clone();
    fresh.initialize().expect("init");
    let mut r: M = bincode::deserialize(&enc(m)).expect("deserialize");
    r.accept_state(&fresh, &StateInfo { time: t, start, error: false }).map(|_| r)
}

/// States the FMU produces are accepted at every point (just initialised, while the kernel
/// fills, with wrapped rings, after detections, after a latched failure; both crossing
/// models, both Jacobians) and continue bit for bit; forged outputs, filters and times are refused by name.
#[test]
fn states_are_accepted_and_forgeries_named() {
    use crate::test_support::synthetic::{self, SIGMA_N};
    let (th, om) = synthetic::sinusoid(4_000, 0.15, 625.0, 0.3);
    let (_, y) = synthetic::readout(&synthetic::profile(), &th, &om, SIGMA_N, &mut mems_core::noise::Rng::new(3));
    let start = 0.25;
    let mut last = None;
    for crossing in [2, 1] {
        let mut m = ThresholdEstimator::new(&ctx()).expect("new");
        (m.p.c0, m.p.theta0, m.p.initial.theta, m.p.initial.omega) = (10e-12, 0.1, th[0], om[0]);
        // (the peak-slope run with the full Jacobian, the Table 4.1 run with the pseudo-linear row)
        (m.p.crossing_model, m.p.crossing_fusion, m.p.jacobian) = (crossing, crossing, crossing);
        m.initialize().expect("init");
        let ts = m.p.Ts;
        let (mut k, mut i) = (0, 0);
        while k < y.len() {
            let t = start + k as f64 * ts;
            restore(&m, t, start).unwrap_or_else(|e| panic!("after {k} samples: {e}"));
            let n = [1, 7, 50][i % 3].min(y.len() - k);
            m.y_cap = y[k];
            m.do_step(t, n as f64 * ts, n as u64).expect("step");
            (k, i) = (k + n, i + 1);
        }
        assert!(m.count >= 5, "{}", m.count);
        let t = start + k as f64 * ts;
        let mut r = restore(&m, t, start).expect("after detections");
        let mut a = m.clone();
        for j in 0..100 {
            a.do_step(t + j as f64 * ts, ts, 1).expect("a");
            r.do_step(t + j as f64 * ts, ts, 1).expect("r");
        }
        assert_eq!(enc(&a), enc(&r), "continues bit for bit");
        last = Some((m, t));
    }
    // a step that fails at any of its samples changes nothing (estimator::run_samples)
    let mut p = ThresholdEstimator::new(&ctx()).expect("new");
    p.p.R_cap = 1e-300;
    p.initialize().expect("init");
    let ts = p.p.Ts;
    p.y_cap = 0.0;
    p.do_step(start, 3.0 * ts, 3).expect("fine");
    let before = enc(&p);
    p.y_cap = f64::MAX;
    p.do_step(start + 3.0 * ts, 5.0 * ts, 5).expect_err("overflow");
    p.y_cap = 0.0;
    assert_eq!(enc(&p), before, "a refused step changed the estimator");
    let mut q = restore(&p, start + 3.0 * ts, start).expect("the state after a refused step");
    assert_eq!(q.do_step(start + 3.0 * ts, ts, 1), p.do_step(start + 3.0 * ts, ts, 1));
    // forgeries (of the Threshold model's state after detections)
    let (m, t) = last.expect("ran");
    let refuse = |m: &M, t: f64, what: &str| {
        let e = restore(m, t, start).err().unwrap_or_else(|| panic!("{what}: accepted"));
        assert!(e.contains(what), "{what}: {e}");
    };
    refuse(&m, t + 10.0 * ts, "start_time + samples*Ts");
    type Forge = (&'static str, fn(&mut M));
    let cases: [Forge; 10] = [
        ("filter = None", |m| m.filter = None),
        ("start_time = ", |m| m.start_time = Some(0.3)),
        ("theta, omega", |m| m.est.x[0] += 1e-9),
        ("threshold_count = ", |m| m.count += 1),
        ("threshold_time = ", |m| m.last_time += 2.0 * m.p.Ts),
        ("threshold_angle = ", |m| m.last_angle *= 1.0 + 1e-12),
        ("dog_response = ", |m| m.response += 1e-3),
        ("filter: model", |m| {
            m.filter = Some(
                ThresholdEstimator { p: ThresholdEstimatorParams { Q_omega: 2.0 * m.p.Q_omega, ..m.p }, ..m.clone() }
                    .build()
                    .expect("other"),
            )
        }),
        ("filter: model", |m| {
            m.filter = Some(
                ThresholdEstimator { p: ThresholdEstimatorParams { jacobian: 2, ..m.p }, ..m.clone() }
                    .build()
                    .expect("other"),
            )
        }),
        ("filter: detector: design", |m| {
            m.filter = Some(
                ThresholdEstimator { p: ThresholdEstimatorParams { dog_min_response: 1.0, ..m.p }, ..m.clone() }
                    .build()
                    .expect("other"),
            )
        }),
    ];
    for (what, forge) in cases {
        let mut f = m.clone();
        forge(&mut f);
        refuse(&f, t, what);
    }
    let mut f = ThresholdEstimator::new(&ctx()).expect("new");
    f.initialize().expect("init");
    restore(&f, start, start).expect("just initialised");
    refuse(&f, start + ts, "start_time = None (no step yet), but the instance time");
    f.start_time = Some(start + ts);
    refuse(&f, start, "is not the experiment's start");
    (f.start_time, f.event) = (None, true);
    refuse(&f, start, "threshold_event = true");
}

/// Every state of runs with other designs (w = 6 with a history of exactly L + 1, w = 8192,
/// look-behind 1, σ = ½ without boxes, lag 1, plain EKF, exact discretisation, logistic
/// profile, the full Jacobian (with the plain EKF and with the logistic profile), saturating inputs, a numerical failure (the step refused, nothing changed),
/// steps of random length) is accepted and continues bit for bit.
#[test]
fn states_of_other_designs_are_accepted() {
    type Setup = fn(&mut M);
    let setups: [Setup; 6] = [
        |m| (m.p.dog_width, m.p.dog_sigma) = (6, 0.5),
        |m| (m.p.dog_width, m.p.dog_sigma, m.p.dog_min_response) = (8192, 150.0, 1e-5),
        |m| (m.p.dog_width, m.p.dog_sigma, m.p.dog_look_behind, m.p.dog_min_response) = (80, 15.0, 1, 0.0),
        |m| (m.p.dog_width, m.p.dog_sigma, m.p.hybrid, m.p.discretisation, m.p.jacobian) = (100, 7.3, false, 2, 2),
        |m| (m.p.profile, m.p.crossing_model, m.p.dog_width, m.p.dog_sigma, m.p.jacobian) = (2, 2, 40, 1.5, 2),
        |m| (m.p.dog_width, m.p.dog_sigma) = (200, 8.0),
    ];
    let mut rng = mems_core::noise::Rng::new(17);
    for (case, setup) in setups.iter().enumerate() {
        let mut m = ThresholdEstimator::new(&ctx()).expect("new");
        (m.p.c0, m.p.theta0, m.p.initial.omega) = (10e-12, 0.1, 500.0);
        setup(&mut m);
        m.initialize().unwrap_or_else(|e| panic!("case {case}: {e}"));
        let (ts, start) = (m.p.Ts, -1.0);
        let mut k = 0u64;
        for step in 0..300 {
            let n = 1 + (rng.next_u64() % if case == 1 { 800 } else { 40 }) * (rng.next_u64() % 2);
            let t = start + k as f64 * ts;
            let w = 2.0 * std::f64::consts::PI * 625.0 * k as f64 * ts;
            m.y_cap = if step % 97 == 13 || rng.uniform() < 0.01 {
                1e7 * rng.normal().signum()
            } else {
                4.0 * w.sin() + 0.05 * rng.normal()
            };
            // (a drive of 1e200 V overflows the prediction: a numerical failure)
            m.v_drive = if case == 5 && step == 200 {
                1e200
            } else if rng.uniform() < 0.5 {
                0.0
            } else {
                50.0 * rng.normal()
            };
            let mut r =
                restore(&m, t, start).unwrap_or_else(|e| panic!("case {case}, step {step}, after {k} samples: {e}"));
            if step % 50 == 49 {
                let mut a = m.clone();
                for j in 0..20u64 {
                    let tj = t + (j * 7) as f64 * ts;
                    assert_eq!(a.do_step(tj, 7.0 * ts, 7), r.do_step(tj, 7.0 * ts, 7));
                }
                assert_eq!(enc(&a), enc(&r), "case {case}: continues bit for bit");
            }
            if m.do_step(t, n as f64 * ts, n).is_ok() {
                k += n;
            }
        }
        restore(&m, start + k as f64 * ts, start).unwrap_or_else(|e| panic!("case {case}, at the end: {e}"));
        let f = m.filter.as_ref().expect("filter");
        assert!(f.counters().detections > 3, "case {case}: {:?}", f.counters());
        assert!(f.detector().saturated() > 0 || case == 5, "case {case}");
    }
}
