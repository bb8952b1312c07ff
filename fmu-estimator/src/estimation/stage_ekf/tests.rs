use super::information::information_update;
use super::*;
use crate::estimation::scalar_update_joseph;
use crate::sensing::parallel_plate::Geometry;
use crate::test_support::alloc_count;
use mems_core::noise::Rng;
use nalgebra::{Matrix2, RowVector2, Vector2};
use nalgebra::{Matrix4, SMatrix, Vector4};
use std::f64::consts::PI;

const TS: f64 = 1.0 / 625e3;

// ---- helpers -----------------------------------------------------------------------------

/// Reference: ẋ = A·x + B·u from 0 to Ts for x(0) = e₁, e₂ (columns of Φ) and for x(0) = 0,
/// u = 1 (Γ), by classical RK4 (4th order, local error ≈ (ωn·h)⁵/120) with ωn·h ≤ 1e-3 and
/// compensated (Kahan) accumulation of the increments: truncation < 1e-17 per step, so
/// what is left is rounding, ≈ 1e-14 relative.
fn zoh_rk4(p: &StageParams, Ts: f64) -> Zoh {
    let A = p.A();
    let B = p.B();
    // step bound from the fastest eigenvalue, ≤ ωn·(1 + 2ζ)
    let n = ((p.omega_n * (1.0 + 2.0 * p.zeta) * Ts / 1e-3).ceil() as usize).max(16);
    let h = Ts / n as f64;
    let run = |x0: Vector2<f64>, u: f64| {
        let f = |x: &Vector2<f64>| A * x + B * u;
        let mut x = x0;
        let mut comp = Vector2::zeros();
        for _ in 0..n {
            let k1 = f(&x);
            let k2 = f(&(x + k1 * (h / 2.0)));
            let k3 = f(&(x + k2 * (h / 2.0)));
            let k4 = f(&(x + k3 * h));
            let dx = (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0) - comp;
            let t = x + dx;
            comp = (t - x) - dx;
            x = t;
        }
        x
    };
    let c1 = run(Vector2::new(1.0, 0.0), 0.0);
    let c2 = run(Vector2::new(0.0, 1.0), 0.0);
    let g = run(Vector2::zeros(), 1.0);
    Zoh { Phi: Matrix2::from_columns(&[c1, c2]), Gamma: g }
}

/// Largest difference of two discretisations in the balanced coordinates z = [ωn·θ, ω],
/// input scaled by b_c/ωn (all entries O(1) there): an absolute error relative to 1.
fn zoh_diff(p: &StageParams, a: &Zoh, b: &Zoh) -> f64 {
    let wn = p.omega_n;
    let S = Matrix2::new(wn, 0.0, 0.0, 1.0);
    let Si = Matrix2::new(1.0 / wn, 0.0, 0.0, 1.0);
    let dP = S * (a.Phi - b.Phi) * Si;
    let dG = S * (a.Gamma - b.Gamma) * (wn / p.b_c);
    dP.abs().max().max(dG.abs().max())
}

/// The reference sensor: sequential Joseph updates, C′, C″ from the series bank (the forms
/// the tests below were written for; the defaults, information form and fitted table, are
/// compared with it in `default_sensor_…` tests).
fn sensor(use_ch: [bool; 4], R: f64, jac: Jacobian) -> StageSensor {
    default_sensor(use_ch, R, jac)
        .with_update_form(UpdateForm::SequentialJoseph)
        .with_linearisation(Linearisation::Series)
}

/// The sensor as `StageSensor::new` makes it (the defaults).
fn default_sensor(use_ch: [bool; 4], R: f64, jac: Jacobian) -> StageSensor {
    StageSensor::new(&Geometry::default(), use_ch, [19.2e-6; 4], [-2.40752e7; 4], R, jac).expect("valid sensor")
}

const ALL4: [bool; 4] = [true; 4];
const ONLY_1A: [bool; 4] = [true, false, false, false];

/// u = 1.2 V·sin(2π·1700 Hz·t).
fn drive(k: usize) -> f64 {
    1.2 * (2.0 * PI * 1700.0 * k as f64 * TS).sin()
}

/// Amplitude of ω on the steady-state orbit of the drive above \[rad/s\].
fn omega_amplitude() -> f64 {
    let p = StageParams::default();
    let w = 2.0 * PI * 1700.0;
    let (re, im) = (p.omega_n * p.omega_n - w * w, 2.0 * p.zeta * p.omega_n * w);
    1.2 * w * p.b_c / (re * re + im * im).sqrt()
}

/// The steady-state orbit of the continuous model at t = 0 for the drive above.
fn steady_state_x0() -> Vector2<f64> {
    let p = StageParams::default();
    let w = 2.0 * PI * 1700.0;
    // θ = Im(G·1.2·e^{iwt}), G = b_c/(ωn² − w² + 2iζωn w)
    let (re, im) = (p.omega_n * p.omega_n - w * w, 2.0 * p.zeta * p.omega_n * w);
    let d = re * re + im * im;
    let (gr, gi) = (p.b_c * re / d, -p.b_c * im / d);
    Vector2::new(1.2 * gi, 1.2 * w * gr)
}

/// Simulated experiment from the exact discrete model with noise: truth x_k, drive u_k and
/// measurements y_k (channels of `truth_sensor`), x_{k+1} = Φx_k + Γ(u_k + w_k).
struct Record {
    x: Vec<Vector2<f64>>,
    u: Vec<f64>,
    y: Vec<[f64; 4]>,
}

fn simulate(model: &StageModel, truth_sensor: &StageSensor, x0: Vector2<f64>, n: usize, rng: &mut Rng) -> Record {
    let (sq, sr) = (model.Q.sqrt(), truth_sensor.R.sqrt());
    let mut x = x0;
    let mut r = Record { x: Vec::with_capacity(n + 1), u: Vec::with_capacity(n), y: Vec::with_capacity(n) };
    for k in 0..n {
        let mut y = truth_sensor.predict_observation(&x);
        for v in y.iter_mut() {
            *v += rng.gaussian(sr);
        }
        let u = drive(k);
        r.x.push(x);
        r.u.push(u);
        r.y.push(y);
        x = model.zoh.Phi * x + model.zoh.Gamma * (u + rng.gaussian(sq));
    }
    r.x.push(x);
    r
}

/// Runs the filter over a record; returns the a-priori estimates x̂⁻(t_{k+1}) (index k) and
/// the update infos.
fn run(ekf: &StageEkf, rec: &Record, init: Estimate) -> (Vec<Estimate>, Vec<UpdateInfo>) {
    let mut est = init;
    let mut out = Vec::with_capacity(rec.u.len());
    let mut infos = Vec::with_capacity(rec.u.len());
    for k in 0..rec.u.len() {
        let (e, info) = ekf.step(&est, rec.u[k], &rec.y[k]).expect("filter step");
        est = e;
        out.push(e);
        infos.push(info);
    }
    (out, infos)
}

fn draw_initial(rng: &mut Rng, mean: Vector2<f64>, P0: &Matrix2<f64>) -> Vector2<f64> {
    let L = P0.cholesky().expect("P0 positive definite").l();
    mean + L * Vector2::new(rng.normal(), rng.normal())
}

// ---- discretisation ----------------------------------------------------------------------

#[test]
fn zoh_matches_closed_form_and_rk4_reference() {
    let mut worst_cf: f64 = 0.0;
    let mut worst_rk: f64 = 0.0;
    for &zeta in &[0.0, 0.005, 0.3, 0.95, 1.0, 2.5] {
        for &Ts in &[1e-8, TS, 1e-5, 1e-4, 1e-3, 7.3e-3] {
            let p = StageParams { zeta, ..StageParams::default() };
            let z = zoh(&p, Ts).expect("zoh");
            let rk = zoh_rk4(&p, Ts);
            let d_rk = zoh_diff(&p, &z, &rk);
            assert!(d_rk < 1e-12, "zeta {zeta} Ts {Ts}: series vs RK4 {d_rk:e}\n{z:?}\n{rk:?}");
            worst_rk = worst_rk.max(d_rk);
            if let Some(cf) = zoh_closed_form(&p, Ts) {
                let d_cf = zoh_diff(&p, &z, &cf);
                // the closed form's own rounding grows with the number of periods in Ts
                let tol = 1e-14 * (1.0 + p.omega_n * Ts);
                assert!(d_cf < tol, "zeta {zeta} Ts {Ts}: series vs closed form {d_cf:e} > {tol:e}");
                worst_cf = worst_cf.max(d_cf / (1.0 + p.omega_n * Ts));
            } else {
                assert!(zeta >= 1.0);
            }
        }
    }
    // the default case, relative to each entry
    let p = StageParams::default();
    let z = zoh(&p, TS).expect("zoh");
    let cf = zoh_closed_form(&p, TS).expect("underdamped");
    for (a, b) in z.Phi.iter().chain(z.Gamma.iter()).zip(cf.Phi.iter().chain(cf.Gamma.iter())) {
        assert!(((a - b) / b).abs() < 1e-13, "{a} vs {b}");
    }
    eprintln!(
        "ZOH by series: vs closed form {worst_cf:.1e} (per unit of 1 + wn*Ts), vs RK4 {worst_rk:.1e} (balanced coordinates); default Phi = {:?}, Gamma = {:?}",
        z.Phi.as_slice(),
        z.Gamma.as_slice()
    );
}

#[test]
fn zoh_properties() {
    let p = StageParams::default();
    let z = zoh(&p, TS).expect("zoh");
    // semigroup: two half steps make a full step (exactness, not just an approximation)
    let h = zoh(&p, TS / 2.0).expect("zoh");
    let two = Zoh { Phi: h.Phi * h.Phi, Gamma: h.Phi * h.Gamma + h.Gamma };
    assert!(zoh_diff(&p, &z, &two) < 1e-15 * 8.0, "{}", zoh_diff(&p, &z, &two));
    // det Φ = e^{tr A·Ts} = e^{−2ζωn·Ts}
    let det = z.Phi.determinant();
    let want = (-2.0 * p.zeta * p.omega_n * TS).exp();
    assert!((det - want).abs() < 1e-15, "{det} vs {want}");
    // DC: a constant input settles at θ = b_c·u/ωn²: (I − Φ)⁻¹·Γ = [b_c/ωn², 0]
    let dc = (Matrix2::identity() - z.Phi).try_inverse().expect("invertible") * z.Gamma;
    assert!((dc[0] / (p.b_c / (p.omega_n * p.omega_n)) - 1.0).abs() < 1e-9, "{dc}");
    assert!(dc[1].abs() < 1e-9 * p.b_c / p.omega_n);
    // b_c = 0: no input path; bad parameters are refused with their names
    assert_eq!(zoh(&StageParams { b_c: 0.0, ..p }, TS).expect("zoh").Gamma, Vector2::zeros());
    assert!(zoh(&p, 0.0).expect_err("must fail").contains("Ts"));
    assert!(zoh(&p, f64::NAN).expect_err("must fail").contains("Ts"));
    assert!(zoh(&StageParams { omega_n: -1.0, ..p }, TS).expect_err("must fail").contains("omega_n"));
    assert!(zoh(&StageParams { zeta: -0.1, ..p }, TS).expect_err("must fail").contains("zeta"));
    assert!(zoh(&p, 1e300).is_err());
}

#[test]
fn process_noise_enters_through_the_input() {
    let m = StageModel::new(StageParams::default(), TS, 0.04).expect("model");
    let G = m.zoh.Gamma;
    assert_eq!(m.Qd, G * G.transpose() * 0.04);
    assert!(m.Qd.determinant().abs() <= 1e-30 * m.Qd.norm_squared()); // rank one
    assert!(StageModel::new(StageParams::default(), TS, -1.0).is_err());
}

// ---- measurement model -------------------------------------------------------------------

#[test]
fn jacobians_match_finite_differences() {
    for jac in [Jacobian::PseudoLinear, Jacobian::Full] {
        let s = sensor(ALL4, 1e-8, jac);
        let x = Vector2::new(1.7e-3, -12.0);
        for c in s.channels.iter().flatten() {
            let (yhat, H) = s.linearize(c, &x).expect("in domain");
            let f = |x: Vector2<f64>| s.linearize(c, &x).expect("in domain").0;
            let (ht, hw) = (1e-7, 1e-3);
            let dth = (f(x + Vector2::new(ht, 0.0)) - f(x - Vector2::new(ht, 0.0))) / (2.0 * ht);
            let dom = (f(x + Vector2::new(0.0, hw)) - f(x - Vector2::new(0.0, hw))) / (2.0 * hw);
            assert!((H[1] - dom).abs() < 1e-9 * dom.abs());
            match jac {
                Jacobian::Full => assert!((H[0] - dth).abs() < 1e-6 * dth.abs(), "{} vs {dth}", H[0]),
                Jacobian::PseudoLinear => assert_eq!(H[0], 0.0),
            }
            assert_eq!(yhat, H[1] * x[1]);
        }
    }
}

#[test]
fn sequential_update_equals_joint_update() {
    for jac in [Jacobian::PseudoLinear, Jacobian::Full] {
        let s = sensor(ALL4, 2e-8, jac);
        let prior = Estimate::new(Vector2::new(1.2e-3, 15.0), Matrix2::new(4e-12, 3e-9, 3e-9, 4e-4));
        let y = [1.5e-3, 6.1e-4, -1.4e-3, -7.3e-4];
        let (post, info) = s.update(&prior, &y).expect("update");
        // joint: stacked H (4×2), S = H P Hᵀ + R I, K = P Hᵀ S⁻¹, Joseph form
        let mut H = SMatrix::<f64, 4, 2>::zeros();
        let mut yhat = Vector4::zeros();
        for (i, c) in s.channels.iter().enumerate() {
            let (yh, h) = s.linearize(c.as_ref().expect("enabled"), &prior.x).expect("domain");
            H.set_row(i, &h);
            yhat[i] = yh;
        }
        let Rm = Matrix4::identity() * s.R;
        let S = H * prior.P * H.transpose() + Rm;
        let Si = S.try_inverse().expect("S invertible");
        let K = prior.P * H.transpose() * Si;
        let nu = Vector4::from_column_slice(&y) - yhat;
        let x = prior.x + K * nu;
        let A = Matrix2::identity() - K * H;
        let P = A * prior.P * A.transpose() + K * Rm * K.transpose();
        let nis = (nu.transpose() * Si * nu)[(0, 0)];
        assert!(((post.x - x).component_div(&x)).abs().max() < 1e-12, "{jac:?}: {} vs {}", post.x, x);
        for (a, b) in post.P.iter().zip(P.iter()) {
            assert!((a - b).abs() < 1e-10 * b.abs() + 1e-13 * P.diagonal().max(), "{jac:?}: P {post:?} vs {P}");
        }
        assert!((info.nis - nis).abs() < 1e-10 * nis, "{} vs {nis}", info.nis);
        assert_eq!((info.fused, info.skipped_nan), (4, 0));
    }
}

/// The update takes C′, C″ from the SingleAxisBank; the same update with every channel
/// linearised by capacitance_single_d2 (`linearize`) gives the same posterior to ≤ 1e-13
/// (state relative to the orbit amplitude, covariance entries relative to themselves and
/// P₀₁ to √(P₀₀·P₁₁)) one update at a time along a simulated run, and ≤ 1e-12 after 3000
/// samples of the two filters running side by side.
#[test]
fn update_from_the_bank_equals_the_update_from_capacitance_single_d2() {
    fn reference(s: &StageSensor, prior: &Estimate, y: &[f64; 4]) -> Estimate {
        let x0 = prior.x;
        let mut est = *prior;
        for (i, c) in s.channels.iter().enumerate() {
            let Some(c) = c else { continue };
            if y[i].is_nan() {
                continue;
            }
            let (yhat, H) = s.linearize(c, &x0).expect("in domain");
            let nu = y[i] - yhat - (H * (est.x - x0))[(0, 0)];
            est = scalar_update_joseph(&est, &H, nu, s.R, CHANNEL_LABELS[i]).expect("update").0;
        }
        est
    }
    let model = StageModel::new(StageParams::default(), TS, 1e-2).expect("model");
    let amp = Vector2::new(omega_amplitude() / (2.0 * PI * 1700.0), omega_amplitude());
    let mut worst = [0.0f64; 2];
    for (use_ch, jac) in
        [(ALL4, Jacobian::Full), (ONLY_1A, Jacobian::PseudoLinear), ([false, true, false, true], Jacobian::Full)]
    {
        let s = sensor(use_ch, 1e-8, jac);
        let mut rng = Rng::new(41);
        let rec = simulate(&model, &s, steady_state_x0(), 3000, &mut rng);
        let init = Estimate::new(steady_state_x0(), Matrix2::new(1e-12, 0.0, 0.0, 1e-3));
        let (mut a, mut b) = (init, init);
        let diff = |p: &Estimate, q: &Estimate| {
            let dx = (p.x - q.x).component_div(&amp).abs().max();
            let sd = (q.P[(0, 0)] * q.P[(1, 1)]).sqrt();
            let dp = ((p.P[(0, 0)] - q.P[(0, 0)]) / q.P[(0, 0)])
                .abs()
                .max(((p.P[(1, 1)] - q.P[(1, 1)]) / q.P[(1, 1)]).abs())
                .max(((p.P[(0, 1)] - q.P[(0, 1)]) / sd).abs());
            dx.max(dp)
        };
        for k in 0..rec.u.len() {
            // one update from the same prior
            let (post, _) = s.update(&a, &rec.y[k]).expect("update");
            let r = reference(&s, &a, &rec.y[k]);
            let e1 = diff(&post, &r);
            assert!(e1 <= 1e-13, "{use_ch:?} {jac:?} sample {k}: {e1:e}");
            worst[0] = worst[0].max(e1);
            // the two filters run side by side
            a = model.predict(&post, rec.u[k]);
            b = model.predict(&reference(&s, &b, &rec.y[k]), rec.u[k]);
        }
        worst[1] = worst[1].max(diff(&a, &b));
        assert!(diff(&a, &b) <= 1e-12, "{use_ch:?} {jac:?} after the run: {:e}", diff(&a, &b));
    }
    eprintln!(
        "bank vs capacitance_single_d2 in the update: one update {:.2e}, after 3000 samples {:.2e}",
        worst[0], worst[1]
    );
}

/// Relative difference of two estimates: state entries relative to |x| + σ of `prior`,
/// P₀₀ and P₁₁ relative to themselves, P₀₁ relative to √(P₀₀·P₁₁).
fn rel_diff(p: &Estimate, q: &Estimate, prior: &Estimate) -> (f64, f64) {
    let dx = (0..2).map(|i| (p.x[i] - q.x[i]).abs() / (q.x[i].abs() + prior.P[(i, i)].sqrt())).fold(0.0, f64::max);
    let sd = (q.P[(0, 0)] * q.P[(1, 1)]).sqrt();
    let dp = ((p.P[(0, 0)] - q.P[(0, 0)]) / q.P[(0, 0)])
        .abs()
        .max(((p.P[(1, 1)] - q.P[(1, 1)]) / q.P[(1, 1)]).abs())
        .max(((p.P[(0, 1)] - q.P[(0, 1)]) / sd).abs());
    (dx, dp)
}

/// The information-form update equals the sequential Joseph update to ≤ 1e-12 relative
/// (state, covariance) on random priors (σ_θ 1e-7…1e-4 rad, σ_ω 1e-2…10 rad/s, |ρ| ≤ 0.9),
/// random channel subsets, R 1e-10…1e-6 V², both Jacobians; the NIS to ≤ 1e-9 relative.
#[test]
fn information_update_equals_sequential_joseph_update() {
    let mut rng = Rng::new(1234);
    let mut worst = [0.0f64; 3];
    let mut n_info = 0;
    for trial in 0..4000 {
        let jac = if trial % 2 == 0 { Jacobian::PseudoLinear } else { Jacobian::Full };
        let mut use_ch = [false; 4];
        while !use_ch.iter().any(|&u| u) {
            for u in use_ch.iter_mut() {
                *u = rng.uniform() < 0.6;
            }
        }
        let R = 10f64.powf(-10.0 + 4.0 * rng.uniform());
        let seq = sensor(use_ch, R, jac);
        let inf = seq.with_update_form(UpdateForm::Information);
        let st = 10f64.powf(-7.0 + 3.0 * rng.uniform());
        let sw = 10f64.powf(-2.0 + 3.0 * rng.uniform());
        let rho = 1.8 * rng.uniform() - 0.9;
        let P = Matrix2::new(st * st, rho * st * sw, rho * st * sw, sw * sw);
        let x = Vector2::new(6e-3 * rng.uniform() - 3e-3, rng.gaussian(20.0));
        let prior = Estimate::new(x, P);
        let truth = x + Vector2::new(rng.gaussian(st), rng.gaussian(sw));
        let mut y = seq.predict_observation(&truth);
        for v in y.iter_mut() {
            *v += rng.gaussian(R.sqrt());
        }
        if trial % 7 == 3 {
            y[trial % 4] = f64::NAN;
        }
        let (a, ia) = seq.update(&prior, &y).expect("sequential update");
        let (b, ib) = inf.update(&prior, &y).expect("information update");
        assert_eq!((ia.fused, ia.skipped_nan), (ib.fused, ib.skipped_nan));
        if ia.fused == 0 {
            assert_eq!(a, b);
            continue;
        }
        // the sample really went the information way
        let cap = seq.bank.eval(x[0]);
        let (mut fuse, mut yhat, mut H) = ([false; 4], [0.0; 4], [RowVector2::zeros(); 4]);
        for i in 0..4 {
            if let Some(c) = &seq.channels[i] {
                if !y[i].is_nan() {
                    (yhat[i], H[i]) = seq.linearize_with(c, cap[i].1, cap[i].2, &x).expect("domain");
                    fuse[i] = true;
                }
            }
        }
        if information_update(&prior, &fuse, &yhat, &H, &y, R).is_some() {
            n_info += 1;
        }
        let (dx, dp) = rel_diff(&b, &a, &prior);
        let dn = (ib.nis - ia.nis).abs() / ia.nis.max(1e-300);
        assert!(dx <= 1e-12 && dp <= 1e-12, "trial {trial} {use_ch:?} {jac:?}: dx {dx:e} dP {dp:e}\n{a:?}\n{b:?}");
        assert!(dn <= 1e-9, "trial {trial}: NIS {} vs {}", ib.nis, ia.nis);
        assert_eq!(b.P, b.P.transpose());
        worst = [worst[0].max(dx), worst[1].max(dp), worst[2].max(dn)];
    }
    eprintln!("information vs sequential Joseph update: x {:.2e}, P {:.2e}, NIS {:.2e} ({n_info} of 4000 samples by the information form)", worst[0], worst[1], worst[2]);
    assert!(n_info > 3000, "{n_info}");
}

/// The two update forms run side by side over 20 000 samples (both Jacobians, 4 and 1
/// channels) agree to ≤ 1e-9 relative at the end and at every sample.
#[test]
fn information_and_sequential_filters_agree_over_a_long_run() {
    let model = StageModel::new(StageParams::default(), TS, 1e-2).expect("model");
    let mut worst: f64 = 0.0;
    for (use_ch, jac) in [(ALL4, Jacobian::Full), (ALL4, Jacobian::PseudoLinear), (ONLY_1A, Jacobian::Full)] {
        let seq = StageEkf::new(model, sensor(use_ch, 1e-8, jac));
        let inf = StageEkf::new(model, sensor(use_ch, 1e-8, jac).with_update_form(UpdateForm::Information));
        let mut rng = Rng::new(77);
        let rec = simulate(&model, &seq.sensor, steady_state_x0(), 20_000, &mut rng);
        let init = Estimate::new(Vector2::zeros(), Matrix2::new(9e-6, 0.0, 0.0, 900.0));
        let (a, ia) = run(&seq, &rec, init);
        let (b, ib) = run(&inf, &rec, init);
        let amp =
            Estimate::new(Vector2::new(omega_amplitude() / (2.0 * PI * 1700.0), omega_amplitude()), Matrix2::zeros());
        for k in 0..a.len() {
            let sd = (a[k].P[(0, 0)] * a[k].P[(1, 1)]).sqrt();
            let dx = (a[k].x - b[k].x).component_div(&amp.x).abs().max();
            let dp = ((a[k].P[(0, 0)] - b[k].P[(0, 0)]) / a[k].P[(0, 0)])
                .abs()
                .max(((a[k].P[(1, 1)] - b[k].P[(1, 1)]) / a[k].P[(1, 1)]).abs())
                .max(((a[k].P[(0, 1)] - b[k].P[(0, 1)]) / sd).abs());
            let dn = (ia[k].nis - ib[k].nis).abs() / ia[k].nis.max(1e-300);
            let e = dx.max(dp);
            assert!(e <= 1e-9, "{use_ch:?} {jac:?} sample {k}: {e:e}");
            assert!(dn <= 1e-8, "{use_ch:?} {jac:?} sample {k}: NIS {} vs {}", ia[k].nis, ib[k].nis);
            worst = worst.max(e);
        }
    }
    eprintln!("information vs sequential filter over 20000 samples: worst {worst:.2e}");
}

#[test]
fn information_update_falls_back_to_joseph() {
    let s = sensor(ALL4, 1e-8, Jacobian::Full);
    let inf = s.with_update_form(UpdateForm::Information);
    let y = [4e-4, 1e-4, -3e-4, -1e-4];
    // a prior correlated to 1 − ρ² < 1e-6: the sequential path, bit for bit
    let (st, sw) = (1e-5, 1.0);
    let rho = 1.0 - 1e-8;
    let prior = Estimate::new(Vector2::new(5e-4, 3.0), Matrix2::new(st * st, rho * st * sw, rho * st * sw, sw * sw));
    assert_eq!(s.update(&prior, &y), inf.update(&prior, &y));
    // an indefinite prior: the same error as the sequential path
    let bad = Estimate { P: Matrix2::new(1e-10, 0.0, 0.0, -1.0), ..prior };
    assert_eq!(s.update(&bad, &y), inf.update(&bad, &y));
    assert!(inf.update(&bad, &y).is_err());
    // all channels missing: the prior
    assert_eq!(inf.update(&prior, &[f64::NAN; 4]).expect("update").0, prior);
    assert_eq!(s.update_form, UpdateForm::SequentialJoseph);
}

#[test]
fn nan_sample_is_skipped_and_counted() {
    let s4 = sensor(ALL4, 1e-8, Jacobian::Full);
    let s3 = sensor([true, false, true, true], 1e-8, Jacobian::Full);
    let prior = Estimate::new(Vector2::new(5e-4, 3.0), Matrix2::new(1e-10, 1e-8, 1e-8, 1e-2));
    let y = [4e-4, f64::NAN, -3e-4, -1e-4];
    let (a, ia) = s4.update(&prior, &y).expect("update");
    let (b, ib) = s3.update(&prior, &y).expect("update");
    assert_eq!(a, b, "skipping 1B must equal not having it");
    assert_eq!((ia.fused, ia.skipped_nan), (3, 1));
    assert_eq!((ib.fused, ib.skipped_nan), (3, 0));
    assert_eq!(ia.nis, ib.nis);
    // all missing: the posterior is the prior, NIS 0, four counted
    let (c, ic) = s4.update(&prior, &[f64::NAN; 4]).expect("update");
    assert_eq!(c, prior);
    assert_eq!((ic.fused, ic.skipped_nan, ic.nis), (0, 4, 0.0));
    // a disabled channel's NaN is neither used nor counted
    let (_, id) = s3.update(&prior, &[4e-4, f64::NAN, -3e-4, f64::NAN]).expect("update");
    assert_eq!((id.fused, id.skipped_nan), (2, 1));
    // over a run: counted per step, the filter goes on
    let model = StageModel::new(StageParams::default(), TS, 1e-2).expect("model");
    let ekf = StageEkf::new(model, s4.clone());
    let mut rng = Rng::new(7);
    let mut rec = simulate(&model, &s4, steady_state_x0(), 2000, &mut rng);
    let mut n_nan = 0;
    for k in (0..2000).step_by(7) {
        rec.y[k][k % 4] = f64::NAN;
        n_nan += 1;
    }
    let init = Estimate::new(steady_state_x0(), Matrix2::new(1e-8, 0.0, 0.0, 1.0));
    let (est, infos) = run(&ekf, &rec, init);
    assert_eq!(infos.iter().map(|i| i.skipped_nan as usize).sum::<usize>(), n_nan);
    assert!(est.iter().all(|e| e.x.iter().all(|v| v.is_finite())));
}

#[test]
fn faults_are_error_values() {
    let s = sensor(ALL4, 1e-8, Jacobian::Full);
    let ok = Estimate::new(Vector2::new(0.0, 1.0), Matrix2::new(1e-10, 0.0, 0.0, 1.0));
    let ekf = StageEkf::new(StageModel::new(StageParams::default(), TS, 1e-2).expect("model"), s.clone());
    // infinite measurement
    let e = ekf.step(&ok, 0.0, &[f64::INFINITY, 0.0, 0.0, 0.0]).expect_err("must fail");
    assert!(matches!(e, EkfError::InfiniteMeasurement { what: "channel 1A", .. }), "{e}");
    // a-priori angle beyond plate contact (≈ 13.8 mrad for the outer channels)
    let far = Estimate { x: Vector2::new(0.02, 0.0), ..ok };
    let e = ekf.step(&far, 0.0, &[0.0; 4]).expect_err("must fail");
    assert!(matches!(e, EkfError::OutsideMeasurementDomain { .. }), "{e}");
    assert!(e.to_string().contains("2e-2"), "{e}");
    // indefinite prior covariance
    let bad = Estimate { P: Matrix2::new(1e-10, 0.0, 0.0, -1.0), ..ok };
    assert!(ekf.step(&bad, 0.0, &[0.0; 4]).is_err());
    // non-finite state
    let nan = Estimate { x: Vector2::new(0.0, f64::NAN), ..ok };
    assert!(ekf.step(&nan, 0.0, &[f64::NAN; 4]).is_err());
    // an indefinite covariance with no update to catch it: the prediction check does
    let sing = Estimate { P: Matrix2::new(1.0, 2.0, 2.0, 1.0), ..ok };
    let e = StageEkf::new(StageModel::new(StageParams::default(), TS, 0.0).expect("model"), s)
        .step(&sing, 0.0, &[f64::NAN; 4])
        .expect_err("must fail");
    assert!(matches!(e, EkfError::NotPositiveDefinite { after: "the prediction", .. }), "{e}");
    // sensor configuration errors
    let g = Geometry::default();
    assert!(StageSensor::new(&g, [false; 4], [19.2e-6; 4], [-2.4e7; 4], 1e-8, Jacobian::Full).is_err());
    assert!(StageSensor::new(&g, ALL4, [0.0; 4], [-2.4e7; 4], 1e-8, Jacobian::Full)
        .expect_err("must fail")
        .contains("D_n"));
    assert!(StageSensor::new(&g, ALL4, [19.2e-6; 4], [0.0; 4], 1e-8, Jacobian::Full)
        .expect_err("must fail")
        .contains("eta"));
    assert!(StageSensor::new(&g, ALL4, [19.2e-6; 4], [-2.4e7; 4], 0.0, Jacobian::Full)
        .expect_err("must fail")
        .contains("R"));
}

#[test]
fn step_does_not_allocate() {
    for (use_ch, jac, form) in [
        (ONLY_1A, Jacobian::PseudoLinear, UpdateForm::SequentialJoseph),
        (ALL4, Jacobian::PseudoLinear, UpdateForm::SequentialJoseph),
        (ALL4, Jacobian::Full, UpdateForm::SequentialJoseph),
        (ALL4, Jacobian::Full, UpdateForm::Information),
    ] {
        for s in [sensor(use_ch, 1e-8, jac).with_update_form(form), default_sensor(use_ch, 1e-8, jac)] {
            let ekf = StageEkf::new(StageModel::new(StageParams::default(), TS, 1e-2).expect("model"), s);
            let mut est = Estimate::new(Vector2::new(1e-3, 5.0), Matrix2::new(1e-10, 0.0, 0.0, 1.0));
            let y = [2e-4, 1e-4, -2e-4, -1e-4];
            let before = alloc_count::allocations();
            for k in 0..1000 {
                est = ekf.step(&est, drive(k), &y).expect("step").0;
            }
            assert_eq!(alloc_count::allocations(), before, "the EKF step allocated");
        }
    }
}

// ---- the filter on simulated data --------------------------------------------------------

struct Stats {
    nees: f64,
    nis_per_dof: f64,
    nees_run_se: f64,
    rmse_theta: f64,
    rmse_omega: f64,
    rms_sd_omega: f64,
}

/// Monte Carlo: `runs` records of `n` samples from the exact discrete model with process
/// and measurement noise; the truth starts at x ~ N(x̂₀, P₀), so the filter is consistent
/// from the first sample. NEES of x̂⁻(t_{k+1}) against x_{k+1} and NIS of each update over
/// all samples; RMSEs and the filter's σ over the samples from `skip` on.
#[allow(clippy::too_many_arguments)]
fn monte_carlo(
    use_ch: [bool; 4],
    jac: Jacobian,
    Q: f64,
    R: f64,
    R_filter: f64,
    runs: usize,
    n: usize,
    skip: usize,
    seed: u64,
) -> Stats {
    let model = StageModel::new(StageParams::default(), TS, Q).expect("model");
    let truth = sensor(use_ch, R, jac);
    let ekf = StageEkf::new(model, sensor(use_ch, R_filter, jac));
    let m = truth.n_channels() as f64;
    let P0 = Matrix2::new(1e-8, 0.0, 0.0, 1e-2);
    let mut rng = Rng::new(seed);
    let (mut nees_sum, mut nis_sum, mut count) = (0.0, 0.0, 0usize);
    let (mut e2t, mut e2w, mut pw, mut n_rmse) = (0.0, 0.0, 0.0, 0usize);
    let mut run_means = Vec::with_capacity(runs);
    for _ in 0..runs {
        let x0 = draw_initial(&mut rng, steady_state_x0(), &P0);
        let rec = simulate(&model, &truth, x0, n, &mut rng);
        let (est, infos) = run(&ekf, &rec, Estimate::new(steady_state_x0(), P0));
        let mut run_nees = 0.0;
        for k in 0..n {
            let truth = rec.x[k + 1];
            let nees = est[k].nees(&truth);
            run_nees += nees;
            nis_sum += infos[k].nis;
            if k >= skip {
                let e = truth - est[k].x;
                e2t += e[0] * e[0];
                e2w += e[1] * e[1];
                pw += est[k].P[(1, 1)];
                n_rmse += 1;
            }
        }
        nees_sum += run_nees;
        count += n;
        run_means.push(run_nees / n as f64);
    }
    let mean = nees_sum / count as f64;
    let var = run_means.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (runs - 1) as f64;
    Stats {
        nees: mean,
        nis_per_dof: nis_sum / count as f64 / m,
        nees_run_se: (var / runs as f64).sqrt(),
        rmse_theta: (e2t / n_rmse as f64).sqrt(),
        rmse_omega: (e2w / n_rmse as f64).sqrt(),
        rms_sd_omega: (pw / n_rmse as f64).sqrt(),
    }
}

/// NEES/NIS consistency on data from the exact discrete model (Q = 1e-2 V², σ_y = 0.1 mV,
/// the 1.2 V / 1700 Hz drive). 2000 runs × 600 samples, each truth drawn from the filter's
/// prior: NEES is χ²(2) per sample but correlated over the filter's memory (longer than a run),
/// so its mean has a standard error of ≈ 0.03 (printed, from the run-to-run spread); NIS is
/// white, its mean per channel has a standard error ≈ √(2/(1.2e6·m)) ≤ 0.0013.
/// Tolerances: mean NEES in 2 ± 0.15, mean NIS per channel in 1 ± 0.03 (both ≥ 4 standard
/// errors); a filter that assumes R/2 lands far outside (checked last).
#[test]
fn nees_and_nis_are_consistent_with_the_covariance() {
    for (use_ch, jac) in [(ALL4, Jacobian::Full), (ONLY_1A, Jacobian::Full), (ALL4, Jacobian::PseudoLinear)] {
        let s = monte_carlo(use_ch, jac, 1e-2, 1e-8, 1e-8, 2000, 600, 0, 11);
        eprintln!(
            "{} ch {jac:?}: mean NEES {:.4} (run SE {:.4}), mean NIS/m {:.4}, RMSE theta {:.3e} rad omega {:.3e} rad/s (filter sd {:.3e})",
            use_ch.iter().filter(|&&u| u).count(),
            s.nees,
            s.nees_run_se,
            s.nis_per_dof,
            s.rmse_theta,
            s.rmse_omega,
            s.rms_sd_omega
        );
        assert!((s.nees - 2.0).abs() < 0.15, "NEES {}", s.nees);
        assert!((s.nis_per_dof - 1.0).abs() < 0.03, "NIS/m {}", s.nis_per_dof);
    }
    // a filter that assumes half the true measurement noise is caught by the same test
    let s = monte_carlo(ALL4, Jacobian::Full, 1e-2, 1e-8, 0.5e-8, 100, 600, 0, 12);
    eprintln!("R_filter = R/2: mean NEES {:.3}, mean NIS/m {:.3}", s.nees, s.nis_per_dof);
    assert!((s.nis_per_dof - 1.0).abs() > 0.3, "the consistency check cannot see a wrong R: {}", s.nis_per_dof);
}

/// No slow divergence: 100 runs × 20 000 samples (32 ms, 54 drive periods), 4 channels,
/// full Jacobian. The estimation error is narrow-band at the drive frequency with a
/// coherence time of thousands of samples (a single record's NEES can sit at 4–8 for a few
/// ms), so the segment means of 100 runs scatter by ≈ ±15 %: each segment's mean NEES must
/// lie in 2 ± 0.5 and the NIS per channel in 1 ± 0.02.
#[test]
fn nees_stays_consistent_over_long_runs() {
    let model = StageModel::new(StageParams::default(), TS, 1e-2).expect("model");
    let truth = sensor(ALL4, 1e-8, Jacobian::Full);
    let ekf = StageEkf::new(model, sensor(ALL4, 1e-8, Jacobian::Full));
    let P0 = Matrix2::new(1e-12, 0.0, 0.0, 1e-3);
    let mut rng = Rng::new(5);
    let segs = [0usize, 2000, 5000, 10_000, 20_000];
    let (runs, n) = (100, 20_000);
    let mut nees = [0.0; 4];
    let mut nis = [0.0; 4];
    for _ in 0..runs {
        let x0 = draw_initial(&mut rng, steady_state_x0(), &P0);
        let rec = simulate(&model, &truth, x0, n, &mut rng);
        let (est, infos) = run(&ekf, &rec, Estimate::new(steady_state_x0(), P0));
        for s in 0..4 {
            for k in segs[s]..segs[s + 1] {
                nees[s] += est[k].nees(&rec.x[k + 1]);
                nis[s] += infos[k].nis;
            }
        }
    }
    for s in 0..4 {
        let m = (runs * (segs[s + 1] - segs[s])) as f64;
        nees[s] /= m;
        nis[s] /= 4.0 * m;
    }
    eprintln!("samples {segs:?}: mean NEES {nees:.3?}, mean NIS per channel {nis:.4?}");
    for s in 0..4 {
        assert!((nees[s] - 2.0).abs() < 0.5, "segment {s}: NEES {}", nees[s]);
        assert!((nis[s] - 1.0).abs() < 0.02, "segment {s}: NIS {}", nis[s]);
    }
}

/// Four channels carry more information than one (the inner ones ≈ 0.43× the gain of the
/// outer ones, so ≈ 2.4× the Fisher information of 1A alone). With σ_y = 1 mV (SNR ≈ 2.4 at
/// the peak) and Q = 1 V² the steady-state ω error falls by ≈ 16 % (the DARE linearised at
/// θ = 0 gives σ_ω 0.206 → 0.174 rad/s; on the ±2 mrad orbit, where the gains vary by ±30 %,
/// this test measures ≈ 22 %): asserted > 8 %, 100 runs × 4000 samples after the first
/// 1000; each RMSE agrees with the filter's own σ within 10 %.
#[test]
fn four_channels_give_lower_error_than_one() {
    let one = monte_carlo(ONLY_1A, Jacobian::Full, 1.0, 1e-6, 1e-6, 100, 4000, 1000, 21);
    let four = monte_carlo(ALL4, Jacobian::Full, 1.0, 1e-6, 1e-6, 100, 4000, 1000, 21);
    eprintln!(
        "RMSE omega: 1 channel {:.4e} (sd {:.4e}), 4 channels {:.4e} (sd {:.4e}) rad/s; theta {:.3e} / {:.3e} rad",
        one.rmse_omega, one.rms_sd_omega, four.rmse_omega, four.rms_sd_omega, one.rmse_theta, four.rmse_theta
    );
    assert!(four.rmse_omega < 0.92 * one.rmse_omega);
    assert!(four.rmse_theta < one.rmse_theta);
    for s in [&one, &four] {
        assert!((s.rmse_omega / s.rms_sd_omega - 1.0).abs() < 0.1);
    }
}

/// Both Jacobians converge from a wrong start (estimate at rest, truth on its 2 mrad /
/// 21 rad/s orbit, P₀ covering it): after 2 ms the ω error is below 0.5 % of the amplitude
/// and within 30 % of the filter's σ, the θ error has fallen by more than 50× from the
/// start; the two linearisations then agree within 10 %.
#[test]
fn pseudo_linear_and_full_jacobian_both_converge() {
    let model = StageModel::new(StageParams::default(), TS, 1e-2).expect("model");
    let truth = sensor(ALL4, 1e-8, Jacobian::Full);
    let mut rng = Rng::new(31);
    let x0 = steady_state_x0();
    let n = 10_000;
    let rec = simulate(&model, &truth, x0, n, &mut rng);
    let amp = omega_amplitude();
    let init = Estimate::new(Vector2::zeros(), Matrix2::new(9e-6, 0.0, 0.0, 900.0));
    let mut rmse = [0.0; 2];
    for (j, jac) in [Jacobian::PseudoLinear, Jacobian::Full].into_iter().enumerate() {
        let ekf = StageEkf::new(model, sensor(ALL4, 1e-8, jac));
        let (est, _) = run(&ekf, &rec, init);
        let start = 1250; // 2 ms
        let (mut e2, mut e2t, mut p) = (0.0, 0.0, 0.0);
        for k in start..n {
            e2 += (rec.x[k + 1][1] - est[k].x[1]).powi(2);
            e2t += (rec.x[k + 1][0] - est[k].x[0]).powi(2);
            p += est[k].P[(1, 1)];
        }
        let m = (n - start) as f64;
        rmse[j] = (e2 / m).sqrt();
        let rmse_t = (e2t / m).sqrt();
        let sd = (p / m).sqrt();
        let e0 = (rec.x[1][0] - est[0].x[0]).abs();
        eprintln!(
            "{jac:?}: first-sample theta error {e0:.3e} rad; after 2 ms RMSE theta {rmse_t:.3e} rad, omega {:.3e} rad/s (filter sd {sd:.3e}, amplitude {amp:.2})",
            rmse[j]
        );
        assert!(rmse[j] < 5e-3 * amp, "{jac:?} did not converge: RMSE {}", rmse[j]);
        assert!(rmse[j] < 1.3 * sd && rmse[j] > 0.7 * sd, "{jac:?}: RMSE {} vs sd {sd}", rmse[j]);
        assert!(e0 > 50.0 * rmse_t, "{jac:?}: theta error {e0} -> {rmse_t}");
    }
    assert!((rmse[0] / rmse[1] - 1.0).abs() < 0.1, "{rmse:?}");
}

// ---- the defaults (information form, fitted table) against the forms they replace: tests/fast.rs
mod fast;
