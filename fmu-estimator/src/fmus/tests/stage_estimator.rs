//! Tests of the `stage_estimator` FMU (`super` is the FMU's module).
use super::*;
use fmu_export::fmi2::model::{Adapter, Phase};
use fmu_export::vars::{value_reference, BaseType};

fn ctx() -> Context {
    Context { instance_name: "t".into(), resource_dir: None }
}

fn vr(name: &str) -> (BaseType, u32) {
    value_reference(StageEstimator::variables(), name).expect("variable exists")
}

#[test]
fn table_matches_spec_3_4() {
    let names: Vec<&str> = StageEstimator::variables().iter().map(|v| v.name).collect();
    let want = "u_drive y_1A y_1B y_2A y_2B Ts omega_n zeta b_c use_1A D_n_1A eta_1A use_1B D_n_1B eta_1B \
                use_2A D_n_2A eta_2A use_2B D_n_2B eta_2B W S_A S_B D_W eps_r Q R jacobian update_form theta_init omega_init \
                P_theta_init P_omega_init theta omega P_theta P_omega nis";
    assert_eq!(names, want.split_whitespace().collect::<Vec<_>>());
    fmu_export::vars::check_table(StageEstimator::variables()).expect("valid table");
    assert_eq!(vr("Ts").0, BaseType::Real);
    assert_eq!(vr("use_2B").0, BaseType::Boolean);
    assert_eq!(vr("jacobian").0, BaseType::Integer);
}

#[test]
fn initialize_names_bad_parameters() {
    type Case = (&'static str, fn(&mut M));
    let cases: [Case; 9] = [
        ("Ts", |m| m.p.Ts = 0.0),
        ("omega_n", |m| m.p.omega_n = 0.0),
        ("use_1A", |m| m.p.use_ch = [false; 4]),
        ("D_n_2A", |m| m.p.D_n[2] = 0.0),
        ("eta_1B", |m| m.p.eta[1] = 0.0),
        ("R", |m| m.p.R = 0.0),
        ("P_omega_init", |m| m.p.initial.P_omega = 0.0),
        ("theta_init", |m| m.p.initial.theta = 0.02),
        ("W/2", |m| m.p.geometry.W = 1e-3),
    ];
    for (name, f) in cases {
        let mut m = StageEstimator::new(&ctx()).expect("new");
        f(&mut m);
        let e = m.initialize().expect_err(name);
        assert!(e.contains(name), "{name}: {e}");
    }
    // a disabled channel's parameters do not matter
    let mut m = StageEstimator::new(&ctx()).expect("new");
    m.p.use_ch[3] = false;
    m.p.D_n[3] = 0.0;
    m.initialize().expect("valid");
}

#[test]
fn outputs_describe_t_plus_h_and_failed_steps_change_nothing() {
    let mut m = StageEstimator::new(&ctx()).expect("new");
    m.initialize().expect("init");
    let init = m.est;
    m.u_drive = 0.8;
    m.y = [1e-4, 4e-5, -1e-4, -4e-5];
    // one step of 3 samples = three single-sample EKF steps with the same inputs
    let ekf = m.ekf.clone().expect("initialised");
    let mut want = init;
    for _ in 0..3 {
        want = ekf.step(&want, 0.8, &m.y).expect("step").0;
    }
    let mut a = m.clone();
    a.do_step(0.0, 3.0 * a.p.Ts, 3).expect("step");
    assert_eq!(a.est, want);
    let mut b = m.clone();
    for k in 0..3 {
        b.do_step(k as f64 * b.p.Ts, b.p.Ts, 1).expect("step");
    }
    assert_eq!(b.est, want);
    assert!(a.nis > 0.0 && a.nis.is_finite());
    // a failing sample (prior beyond plate contact) refuses the step and keeps the estimate
    let mut c = m.clone();
    c.est.x[0] = 0.02;
    let before = c.est;
    let e = c.do_step(0.0, c.p.Ts, 1).expect_err("outside the sensor model");
    assert!(e.contains("sample 1 of 1") && e.contains("channel 2A"), "{e}"); // θ > 0 closes the gap at w_X > 0
    assert_eq!(c.est, before);
}

#[test]
fn through_the_layer_the_step_is_checked_against_ts() {
    let mut s = Adapter::<StageEstimator>::create(&ctx()).expect("create");
    let (_, vr_q) = vr("Q");
    s.set_real(Phase::Setup, &[vr_q], &[4e-2]).expect("set Q");
    s.initialize().expect("init");
    assert_eq!(s.sample_time(), Some(1.0 / 625e3));
    let (_, vr_pt) = vr("P_theta");
    let mut out = [0.0];
    s.get_real(&[vr_pt], &mut out).expect("get");
    assert_eq!(out[0], 9e-6);
}
