use super::*;
use crate::estimation::dog::{noise_gain, DogConfig};
use crate::estimation::dog::{Detection, DogDesign, StreamingDog};
use crate::estimation::EkfError;
use crate::test_support::synthetic::{self, R_S, SIGMA_N, THETA_TH, TS, V_BIAS};
use mems_core::noise::Rng;
use mems_core::profile::CapacitanceProfile;
use nalgebra::{Matrix2, RowVector2, Vector2};
use std::f64::consts::PI;

const WN: f64 = 2.0 * PI * 624.6;
const ZETA: f64 = 0.0066;
/// Truth's torque disturbance per sample \[(rad/s)²\]: 0.88 mrad rms of driven motion in the
/// stationary state (σ_θ² = Q_ω/Ts/(4ζωn³)); the filters are told this value.
const Q_OMEGA: f64 = 2.5e-3;

fn params() -> ScannerProcessParams {
    // SPEC §5.1 feasible point: J = 1e-12 kg·m², 30 pF, θ0_dr = 0.2 rad
    ScannerProcessParams { omega_n: WN, zeta: ZETA, J: 1e-12, cdr0: 30e-12, theta0_dr: 0.2 }
}

fn model(scheme: Discretisation, fusion: CrossingFusion, sigma_n: f64, R_th: f64) -> ThresholdModel {
    model_with(synthetic::profile(), scheme, fusion, sigma_n, R_th)
}

fn model_with(
    profile: CapacitanceProfile,
    scheme: Discretisation,
    fusion: CrossingFusion,
    sigma_n: f64,
    R_th: f64,
) -> ThresholdModel {
    let p = ProcessModel::new(params(), TS, 0.0, Q_OMEGA, scheme).expect("process");
    let s = CombSensorModel::new(profile, R_S, V_BIAS, sigma_n * sigma_n, R_th).expect("sensor");
    ThresholdModel::new(p, s, fusion)
}

fn dog(sigma_n: f64) -> DogDesign {
    let d0 = DogDesign::new(&DogConfig::new(400, 15.0, 0.0)).expect("design");
    let floor = 5.0 * sigma_n * noise_gain(&d0.effective_kernel());
    DogDesign::new(&DogConfig::new(400, 15.0, floor)).expect("design")
}

/// Closed-form Φ of the free oscillation (independent of `zoh`).
fn phi_exact(Ts: f64) -> Matrix2<f64> {
    let s = ZETA * WN;
    let wd = WN * (1.0 - ZETA * ZETA).sqrt();
    let e = (-s * Ts).exp();
    let (sn, cs) = (wd * Ts).sin_cos();
    Matrix2::new(e * (cs + s * sn / wd), e * sn / wd, -WN * WN * e * sn / wd, e * (cs - s * sn / wd))
}

/// Free oscillation after the cut-off: exact transition plus the torque disturbance.
struct Record {
    theta: Vec<f64>,
    omega: Vec<f64>,
    v: Vec<f64>,
    y: Vec<f64>,
}

fn free_decay(n: usize, theta0: f64, sigma_n: f64, seed: u64) -> Record {
    free_decay_with(&synthetic::profile(), n, theta0, sigma_n, seed)
}

/// The same through another comb profile.
fn free_decay_with(profile: &CapacitanceProfile, n: usize, theta0: f64, sigma_n: f64, seed: u64) -> Record {
    let mut rng = Rng::new(seed);
    let F = phi_exact(TS);
    let mut x = Vector2::new(theta0, 0.0);
    let (mut th, mut om) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        th.push(x[0]);
        om.push(x[1]);
        x = F * x + Vector2::new(0.0, rng.gaussian(Q_OMEGA.sqrt()));
    }
    let (_, y) = synthetic::readout(profile, &th, &om, sigma_n, &mut rng);
    Record { theta: th, omega: om, v: vec![0.0; n], y }
}

/// A logistic-gain comb profile with its threshold at θ_th (Eq. 74–75).
fn logistic_profile() -> CapacitanceProfile {
    CapacitanceProfile::Logistic {
        n_g: 3.4e-3,
        n_theta: 200.0,
        theta_th: THETA_TH,
        c0: 1e-12,
        cb: 5e-12,
        r_s: R_S,
        v_bias: V_BIAS,
    }
}

fn initial(rec: &Record, seed: u64) -> Estimate {
    // from the reference at the start of the record (SPEC §6.6), with its uncertainty
    let mut rng = Rng::new(seed ^ 0x5EED);
    let P0 = Matrix2::new(1e-6, 0.0, 0.0, 1.0);
    Estimate::new(Vector2::new(rec.theta[0] + 1e-3 * rng.normal(), rec.omega[0] + rng.normal()), P0)
}

/// A step's output with the prediction it leaves, x̂⁻(t_{k+1}) ([`HybridEkf::prior`] after it).
struct Out {
    step: StepOutput,
    prior_next: Estimate,
}

impl std::ops::Deref for Out {
    type Target = StepOutput;
    fn deref(&self) -> &StepOutput {
        &self.step
    }
}

fn run(f: &mut HybridEkf, rec: &Record) -> Vec<Out> {
    rec.v.iter().zip(&rec.y).map(|(&v, &y)| Out { step: f.step(v, y).expect("step"), prior_next: *f.prior() }).collect()
}

#[test]
fn jacobian_matches_finite_differences() {
    for scheme in [Discretisation::ForwardEuler, Discretisation::ExactLinear] {
        let p = ProcessModel::new(params(), TS, 0.0, 0.0, scheme).expect("process");
        for &(th, om, v) in &[(0.05, 100.0, 40.0), (-0.13, -300.0, 60.0), (0.0, 10.0, 0.0), (0.3, 0.0, 25.0)] {
            let x = Vector2::new(th, om);
            let (_, G) = p.transition(&x, v);
            for j in 0..2 {
                let h = if j == 0 { 1e-6 } else { 1e-3 };
                let mut dx = Vector2::zeros();
                dx[j] = h;
                let fd = (p.transition(&(x + dx), v).0 - p.transition(&(x - dx), v).0) / (2.0 * h);
                for i in 0..2 {
                    let scale = G.column(j).abs().max().max(1e-300);
                    assert!(
                        (fd[i] - G[(i, j)]).abs() <= 1e-7 * scale,
                        "{scheme:?} ({th},{om},{v}) G[{i}{j}] {} vs {}",
                        G[(i, j)],
                        fd[i]
                    );
                }
            }
        }
        // the drive torque matches ½·dC/dθ·V² by a finite difference of C_dr
        let pr = params();
        let c = |t: f64| pr.cdr0 * (-(t / pr.theta0_dr).powi(2)).exp();
        let (a, _) = pr.drive_acceleration(0.07, 50.0);
        let fd = (c(0.07 + 1e-7) - c(0.07 - 1e-7)) / 2e-7 * 2500.0 / (2.0 * pr.J);
        assert!((a - fd).abs() < 1e-6 * a.abs(), "{a} vs {fd}");
    }
}

/// Over 80 ms of free decay from 0.15 rad: `ExactLinear` follows the closed form to 1e-9;
/// forward Euler (Eq. 70) ends too large by the predicted factor e^{ωn²·Ts·t/2} (to 1 %):
/// the numerical anti-damping of the module doc.
#[test]
fn discretisation_decay() {
    let n = 40_000;
    let exact = phi_exact(TS);
    let x0 = Vector2::new(0.15, 0.0);
    let energy = |x: &Vector2<f64>| (x[0] * x[0] + x[1] * x[1] / (WN * WN)).sqrt();
    let mut xe = x0;
    for _ in 0..n {
        xe = exact * xe;
    }
    for scheme in [Discretisation::ExactLinear, Discretisation::ForwardEuler] {
        let p = ProcessModel::new(params(), TS, 0.0, 0.0, scheme).expect("process");
        let mut x = x0;
        for _ in 0..n {
            x = p.transition(&x, 0.0).0;
        }
        let ratio = energy(&x) / energy(&xe);
        let t = n as f64 * TS;
        println!(
            "{scheme:?}: amplitude after {t} s = {:.5} rad, exact {:.5} rad, ratio {ratio:.4}",
            energy(&x),
            energy(&xe)
        );
        match scheme {
            Discretisation::ExactLinear => {
                assert!((x - xe).abs().max() < 1e-9 * energy(&xe) * WN)
            }
            Discretisation::ForwardEuler => {
                let predicted = (WN * WN * TS * t / 2.0).exp();
                assert!((ratio / predicted - 1.0).abs() < 0.01, "ratio {ratio} vs predicted {predicted}");
            }
        }
    }
}

/// The sequential scalar updates equal the joint update of Table 4.1 (K = P⁻Hᵀ(HP⁻Hᵀ + R)⁻¹,
/// Joseph form, innovation ν = Y − ŷ(x̂⁻)) to 1e-12 relative, for both fusion modes and both
/// Jacobians (the full one's y_cap row is [h_cap′·ω̂⁻, h_cap], so `Y − H·x̂⁻` is not its
/// innovation); NaN y leaves only the angle row.
#[test]
fn sequential_update_is_table_4_1() {
    for jac in [Jacobian::PseudoLinear, Jacobian::Full] {
        for fusion in [CrossingFusion::AtSample, CrossingFusion::SubSample] {
            let m = model(Discretisation::ForwardEuler, fusion, SIGMA_N, 2e-7).with_jacobian(jac);
            let prior = Estimate::new(Vector2::new(0.004, 350.0), Matrix2::new(3e-6, 1e-4, 1e-4, 40.0));
            let (y, frac) = (0.31, -0.27);
            let (post, info) = m.update(&prior, y, Some(frac)).expect("update");
            assert!(info.fused_theta && info.fused_y);
            let h = m.sensor.h_cap(prior.x[0]);
            let h10 = if jac == Jacobian::Full { m.sensor.h_cap_slope(prior.x[0]) * prior.x[1] } else { 0.0 };
            let h01 = if fusion == CrossingFusion::SubSample { frac * TS } else { 0.0 };
            let H = Matrix2::new(1.0, h01, h10, h);
            let R = Matrix2::new(m.sensor.R_theta_th, 0.0, 0.0, m.sensor.R_cap);
            let Y = Vector2::new(THETA_TH, y);
            let Y_pred = Vector2::new(prior.x[0] + h01 * prior.x[1], h * prior.x[1]);
            let nu = Y - Y_pred;
            let S = H * prior.P * H.transpose() + R;
            let K = prior.P * H.transpose() * S.try_inverse().expect("S invertible");
            let x = prior.x + K * nu;
            let A = Matrix2::identity() - K * H;
            let P = A * prior.P * A.transpose() + K * R * K.transpose();
            let nis = (nu.transpose() * S.try_inverse().expect("inv") * nu)[(0, 0)];
            for i in 0..2 {
                assert!(
                    (post.x[i] - x[i]).abs() <= 1e-12 * x[i].abs().max(1e-3),
                    "{jac:?} {fusion:?} x{i}: {} vs {}",
                    post.x[i],
                    x[i]
                );
                for j in 0..2 {
                    let sc = (P[(i, i)] * P[(j, j)]).sqrt();
                    assert!((post.P[(i, j)] - P[(i, j)]).abs() <= 1e-12 * sc, "{jac:?} {fusion:?} P{i}{j}");
                }
            }
            assert!((info.nis - nis).abs() <= 1e-10 * nis);
            let (p2, i2) = m.update(&prior, f64::NAN, Some(frac)).expect("update");
            assert!(i2.skipped_nan && i2.fused_theta && !i2.fused_y);
            assert!(p2.P[(0, 0)] < prior.P[(0, 0)]);
            // the y_cap row alone
            let (p3, i3) = m.update(&prior, y, None).expect("update");
            let Hy = RowVector2::new(h10, h);
            let s3 = (Hy * prior.P * Hy.transpose())[(0, 0)] + m.sensor.R_cap;
            let x3 = prior.x + prior.P * Hy.transpose() * ((y - h * prior.x[1]) / s3);
            assert!((p3.x - x3).abs().max() <= 1e-12 * 350.0 && i3.fused_y && !i3.fused_theta, "{jac:?}");
        }
    }
}

/// The y_cap row of each form: the full Jacobian is a central difference of h_cap(θ)·ω in both
/// components (to 1e-6 relative in θ, step 1e-7 rad; 1e-9 in ω, where y is linear), for the
/// Gaussian profile of the tests, a sharp one (θ0 = 0.02 rad) and the logistic gain, at angles
/// on the flanks, near the maximum and far out; the pseudo-linear row is exactly
/// [0, h_cap(θ̂⁻)] (Table 4.1); both predict h_cap(θ̂⁻)·ω̂⁻.
#[test]
fn y_cap_rows_match_finite_differences() {
    let profiles = [
        synthetic::profile(),
        CapacitanceProfile::Gaussian { c0: 2e-12, theta0: 0.02, cb: 5e-12, theta_th: THETA_TH },
        logistic_profile(),
    ];
    for prof in profiles {
        let s = CombSensorModel::new(prof, R_S, V_BIAS, SIGMA_N * SIGMA_N, 1e-6).expect("sensor");
        let g = |th: f64, om: f64| s.h_cap(th) * om;
        for &(th, om) in
            &[(0.05, 100.0), (-0.13, -300.0), (THETA_TH + 1e-4, 600.0), (0.004, -20.0), (0.012, 450.0), (0.3, 7.0)]
        {
            let x = Vector2::new(th, om);
            let (yp, H) = s.y_cap_row(&x, Jacobian::Full).expect("finite");
            let (yq, Hp) = s.y_cap_row(&x, Jacobian::PseudoLinear).expect("finite");
            assert_eq!(yp.to_bits(), yq.to_bits());
            assert_eq!(yp.to_bits(), (s.h_cap(th) * om).to_bits());
            assert_eq!((Hp[0].to_bits(), Hp[1].to_bits()), (0.0f64.to_bits(), s.h_cap(th).to_bits()));
            assert_eq!(H[1].to_bits(), Hp[1].to_bits());
            let (dt, dw) = (1e-7, 1e-3);
            let fd_th = (g(th + dt, om) - g(th - dt, om)) / (2.0 * dt);
            let fd_om = (g(th, om + dw) - g(th, om - dw)) / (2.0 * dw);
            // (the rounding of g itself, ε·|g|/δ, bounds what a difference can resolve)
            let tol = 1e-6 * H[0].abs() + 100.0 * f64::EPSILON * g(th, om).abs() / dt;
            assert!((H[0] - fd_th).abs() <= tol, "{prof:?} ({th}, {om}): ∂y/∂θ {} vs {fd_th}", H[0]);
            assert!(
                (H[1] - fd_om).abs() <= 1e-9 * H[1].abs().max(1e-300),
                "{prof:?} ({th}, {om}): ∂y/∂ω {} vs {fd_om}",
                H[1]
            );
        }
    }
}

/// The streaming filter, which learns each crossing `latency` samples late and re-filters, is
/// exactly the offline filter told the same crossings at their samples in advance (to 1e-12
/// of the scale, both discretisations, fusion modes and Jacobians): every step's output where no
/// crossing is pending, and the whole history ring at the end. Fusing one sample too late
/// (what the check would catch) differs by far more.
#[test]
fn late_fusion_equals_filter_told_in_advance() {
    let rec = free_decay(20_000, 0.15, SIGMA_N, 31);
    let d = dog(SIGMA_N);
    let L = d.latency() as u64;
    for (scheme, fusion, jac) in [
        (Discretisation::ForwardEuler, CrossingFusion::AtSample, Jacobian::PseudoLinear),
        (Discretisation::ExactLinear, CrossingFusion::SubSample, Jacobian::PseudoLinear),
        (Discretisation::ForwardEuler, CrossingFusion::SubSample, Jacobian::Full),
    ] {
        let m = model(scheme, fusion, SIGMA_N, 1e-6).with_jacobian(jac);
        let init = initial(&rec, 31);
        let mut f = HybridEkf::new(m, d, init, true).expect("filter");
        let out = run(&mut f, &rec);
        let dets: Vec<Detection> = out.iter().filter_map(|o| o.detection).collect();
        assert!(dets.len() > 40, "{} detections", dets.len());
        assert_eq!(f.counters().fused, dets.len() as u64);
        let off = filter_offline(&m, &init, &rec.v, &rec.y, &dets).expect("offline");
        let close = |a: &Estimate, b: &Estimate| {
            (a.x[0] - b.x[0]).abs() <= 1e-12 * 0.15
                && (a.x[1] - b.x[1]).abs() <= 1e-12 * 600.0
                && (a.P - b.P).abs().max() <= 1e-12 * b.P.abs().max()
        };
        let mut compared = 0;
        for (k, o) in out.iter().enumerate() {
            let pending = dets.iter().any(|c| c.index <= k as u64 && k as u64 - c.index < L);
            if !pending {
                assert!(close(&o.posterior, &off[k].0), "{scheme:?} k {k}: {:?} vs {:?}", o.posterior, off[k].0);
                assert!(close(&o.prior_next, &off[k].1));
                compared += 1;
            }
        }
        assert!(compared > rec.y.len() / 2, "{compared}");
        let n = rec.y.len() as u64;
        for j in n - L..n {
            let hp = f.history_prior(j).expect("in the ring");
            assert!(close(&hp, &off[j as usize - 1].1), "history {j}");
        }
        // the check has teeth: one sample late is far off, so is the plain filter
        let late: Vec<Detection> = dets.iter().map(|c| Detection { index: c.index + 1, ..*c }).collect();
        let off_late = filter_offline(&m, &init, &rec.v, &rec.y, &late).expect("offline");
        let plain = filter_offline(&m, &init, &rec.v, &rec.y, &[]).expect("offline");
        let dmax = |o: &[(Estimate, Estimate)]| {
            o.iter().zip(&off).map(|(a, b)| (a.0.x[0] - b.0.x[0]).abs()).fold(0.0, f64::max)
        };
        println!("{scheme:?} {fusion:?} {jac:?}: {compared} steps identical; max |Δθ| if fused one sample late {:.2e}, if never {:.2e}", dmax(&off_late), dmax(&plain));
        assert!(dmax(&off_late) > 1e-6 && dmax(&plain) > 1e-5);
    }
}

/// The peak-slope crossing angle: the first-order formula of the module doc, and where the
/// noise-free DOG detector (σ = 15 kernel) actually fires on an undamped oscillation at ωn.
#[test]
fn detection_angle_predicts_the_noise_free_detector() {
    let m = model(Discretisation::ExactLinear, CrossingFusion::SubSample, SIGMA_N, 1e-6)
        .with_crossing(CrossingModel::PeakSlope);
    let d = DogDesign::new(&DogConfig::new(400, 15.0, 0.0)).expect("design");
    for amp in [0.15, 0.05, 0.02] {
        let pred = m.sensor.detection_angle(amp);
        let first = THETA_TH - 3.0 * THETA_TH / (4.0 + 6.0 * amp * amp / 0.01);
        let x = Vector2::new(0.0, amp * WN);
        assert_eq!(m.crossing_angle(&x), pred);
        let n = 8000;
        let (th, om): (Vec<f64>, Vec<f64>) = (0..n)
            .map(|k| {
                let p = WN * TS * k as f64 + 0.3;
                (amp * p.sin(), amp * WN * p.cos())
            })
            .unzip();
        let y: Vec<f64> = th.iter().zip(&om).map(|(&t, &w)| m.sensor.h_cap(t) * w).collect();
        let det = d.detect_offline(&y, crate::estimation::dog::OfflineKernel::Effective);
        assert!(det.len() >= 8, "{} detections", det.len());
        let mut worst: f64 = 0.0;
        for x in &det {
            let (j, f) = if x.frac >= 0.0 { (x.index as usize, x.frac) } else { (x.index as usize - 1, 1.0 + x.frac) };
            let at = th[j] + f * (th[j + 1] - th[j]);
            worst = worst.max((at - pred).abs());
        }
        println!(
            "A = {amp}: peak-slope angle {:+.4} mrad (first order {:+.4}), noise-free detections within {:.4} mrad of it; θ_th = {:+.4} mrad",
            pred * 1e3,
            first * 1e3,
            worst * 1e3,
            THETA_TH * 1e3
        );
        assert!((pred - first).abs() < 0.15 * (first - THETA_TH).abs());
        // the kernel's smoothing (σ = 15 samples) leaves less than a sixth of the bias removed
        assert!(worst < 0.16 * (pred - THETA_TH).abs(), "{worst}");
    }
    // degenerate amplitudes fall back to θ_th
    assert_eq!(m.sensor.detection_angle(0.001), THETA_TH);
    assert_eq!(m.sensor.detection_angle(f64::NAN), THETA_TH);
}

/// `hybrid = false` is the plain EKF: identical to the offline filter told no crossing.
#[test]
fn plain_mode_is_the_ekf_without_crossings() {
    let rec = free_decay(5_000, 0.15, SIGMA_N, 4);
    let m = model(Discretisation::ForwardEuler, CrossingFusion::AtSample, SIGMA_N, 1e-6);
    let init = initial(&rec, 4);
    // (the baseline build: ThresholdModel::step's fast path, the same arithmetic, the same bits)
    let mut f = HybridEkf::new(m, dog(SIGMA_N), init, false).expect("filter").with_baseline_isa(true);
    let out = run(&mut f, &rec);
    let off = filter_offline(&m, &init, &rec.v, &rec.y, &[]).expect("offline");
    assert!(out.iter().any(|o| o.detection.is_some()));
    assert!(out.iter().all(|o| !o.fused && o.refiltered == 0));
    for (o, r) in out.iter().zip(&off) {
        assert_eq!(o.posterior, r.0);
        assert_eq!(o.prior_next, r.1);
    }
}

/// R_θ,th from detection-error statistics on an independent calibration record (seed 1000),
/// as the dissertation did: the mean square of θ(t_c) − θ_th at the fused instant (bias
/// included). Returns (R_θ,th, mean error, detections).
fn calibrate_R_theta_th(sigma_n: f64, fusion: CrossingFusion) -> (f64, f64, usize) {
    let cal = free_decay(40_000, 0.15, sigma_n, 1000);
    let mut det = crate::estimation::dog::StreamingDog::new(dog(sigma_n));
    let mut e = Vec::new();
    for &y in &cal.y {
        if let Some(dd) = det.push(y) {
            let c = dd.index as usize;
            let th = match fusion {
                CrossingFusion::AtSample => cal.theta[c],
                CrossingFusion::SubSample => {
                    let (j, f) = if dd.frac >= 0.0 { (c, dd.frac) } else { (c - 1, 1.0 + dd.frac) };
                    cal.theta[j] + f * (cal.theta[j + 1] - cal.theta[j])
                }
            };
            e.push(th - THETA_TH);
        }
    }
    let n = e.len();
    (e.iter().map(|v| v * v).sum::<f64>() / n as f64, e.iter().sum::<f64>() / n as f64, n)
}

/// θ RMSE per segment (4 × 20 ms) and overall, and θ_RMSE,th (50 samples from each fusion).
fn rmse_table(outs: &[Vec<(f64, bool)>; 2], theta: &[Vec<f64>]) -> ([[f64; 5]; 2], [f64; 2]) {
    let mut se = [[0.0f64; 5]; 2];
    let mut cnt = [0usize; 5];
    let mut se_th = [0.0f64; 2];
    let mut n_th = 0usize;
    for (t, th) in theta.iter().enumerate() {
        let n = th.len();
        for k in 0..n {
            for (i, o) in outs.iter().enumerate() {
                let e = (o[t * n + k].0 - th[k]).powi(2);
                se[i][k * 4 / n] += e;
                se[i][4] += e;
            }
            cnt[k * 4 / n] += 1;
            cnt[4] += 1;
            if outs[1][t * n + k].1 {
                for j in k..(k + 50).min(n) {
                    for (i, o) in outs.iter().enumerate() {
                        se_th[i] += (o[t * n + j].0 - th[j]).powi(2);
                    }
                    n_th += 1;
                }
            }
        }
    }
    let mut r = [[0.0; 5]; 2];
    for i in 0..2 {
        for s in 0..5 {
            r[i][s] = (se[i][s] / cnt[s] as f64).sqrt();
        }
    }
    (r, [(se_th[0] / n_th.max(1) as f64).sqrt(), (se_th[1] / n_th.max(1) as f64).sqrt()])
}

fn print_table(title: &str, r: &[[f64; 5]; 2], th: &[f64; 2]) -> f64 {
    let red: Vec<f64> = (0..5).map(|s| 100.0 * (r[0][s] - r[1][s]) / r[0][s]).collect();
    println!(
        "{title}\n            seg 1    seg 2    seg 3    seg 4  | overall  | θ_RMSE,th\n  EKF     {:.5}  {:.5}  {:.5}  {:.5}  | {:.5}  | {:.5}\n  HYB     {:.5}  {:.5}  {:.5}  {:.5}  | {:.5}  | {:.5}\n  red. %  {:+6.1}   {:+6.1}   {:+6.1}   {:+6.1}   | {:+6.1}   | {:+6.1}",
        r[0][0], r[0][1], r[0][2], r[0][3], r[0][4], th[0],
        r[1][0], r[1][1], r[1][2], r[1][3], r[1][4], th[1],
        red[0], red[1], red[2], red[3], red[4], 100.0 * (th[0] - th[1]) / th[0]
    );
    red[4]
}

/// HYB (DOG detections, late fusion) against the plain EKF on 4 synthetic power-cut-off
/// records (the dissertation used 10; 4 keep the debug build quick): 80 ms of free decay from
/// 0.15 rad (SNR max|y|/σ_n ≈ 100 → 10 over the four segments), at σ_n and at 10·σ_n (the
/// dissertation's noise factors, §4.5.1), both discretisations, Table 4.1 fusion; causal
/// outputs x̂⁺(t_k) as the filter emits them. R_cap = σ_n², Q = the truth's, R_θ,th calibrated
/// on an independent record; nothing tuned.
///
/// What it shows (printed): on data whose model the filter knows, the gain is small
/// (≈ 0–1 %): the DOG detections' angle error (≈ 2.8 mrad rms at σ_n, dominated by the bias of
/// the maximum of dy/dt when θ_th ≠ 0, module doc of `dog`) is 5–12× the plain EKF's own θ
/// error at σ_n (5.7 mrad against 0.5–3.5 mrad at 10·σ_n), so Kalman weighting all but
/// ignores them. Asserted: fusing them never costs more
/// than 1 % of θ RMSE (calibrated R). The oracle test below shows when threshold fusion pays.
#[test]
fn hybrid_vs_plain_ekf_on_free_decay() {
    let trials = 4u64;
    let fusion = CrossingFusion::AtSample;
    for scheme in [Discretisation::ForwardEuler, Discretisation::ExactLinear] {
        for (label, sigma_n) in [("σ_n", SIGMA_N), ("10·σ_n", 10.0 * SIGMA_N)] {
            let (R_th, bias, ncal) = calibrate_R_theta_th(sigma_n, fusion);
            let m = model(scheme, fusion, sigma_n, R_th);
            let mut outs: [Vec<(f64, bool)>; 2] = [Vec::new(), Vec::new()];
            let mut theta = Vec::new();
            for t in 0..trials {
                let rec = free_decay(40_000, 0.15, sigma_n, 7 + t);
                let init = initial(&rec, 7 + t);
                // the plain EKF (`hybrid = false` is this filter: see the test above)
                let plain = filter_offline(&m, &init, &rec.v, &rec.y, &[]).expect("offline");
                outs[0].extend(plain.iter().map(|o| (o.0.x[0], false)));
                let mut f = HybridEkf::new(m, dog(sigma_n), init, true).expect("filter");
                outs[1].extend(run(&mut f, &rec).iter().map(|o| (o.posterior.x[0], o.fused)));
                theta.push(rec.theta);
            }
            let (r, th) = rmse_table(&outs, &theta);
            let red = print_table(
                &format!("{scheme:?} {label}: R_θ,th = {R_th:.2e} rad² (rms {:.2e}, bias {bias:+.2e} rad, {ncal} calibration detections)", R_th.sqrt()),
                &r,
                &th,
            );
            assert!(red > -1.0, "{scheme:?} {label}: HYB costs {:.1} % of θ RMSE", -red);
        }
    }
}

/// The fusion path with accurate crossings (an oracle: the true crossing instants from the
/// truth, fused with the sub-sample row, R_θ,th = 1e-10 rad²) on 3 records per case: HYB
/// beats the plain EKF overall at σ_n and at 10·σ_n, and by more at 10·σ_n, for both
/// discretisations. Together with the test above: threshold sensing pays when the detections
/// are more accurate than the continuous channel's estimate — more so at low SNR.
#[test]
fn fusion_of_accurate_crossings_pays_more_at_low_snr() {
    for scheme in [Discretisation::ForwardEuler, Discretisation::ExactLinear] {
        let mut red = Vec::new();
        for (label, sigma_n) in [("σ_n", SIGMA_N), ("10·σ_n", 10.0 * SIGMA_N)] {
            let m = model(scheme, CrossingFusion::SubSample, sigma_n, 1e-10);
            let mut outs: [Vec<(f64, bool)>; 2] = [Vec::new(), Vec::new()];
            let mut theta = Vec::new();
            for t in 0..2u64 {
                let rec = free_decay(40_000, 0.15, sigma_n, 50 + t);
                let init = initial(&rec, 50 + t);
                let oracle: Vec<Detection> = synthetic::true_crossings(&rec.theta, THETA_TH)
                    .into_iter()
                    .map(|tc| {
                        let i = tc.round();
                        Detection { index: i as u64, frac: tc - i, response: f64::NAN }
                    })
                    .collect();
                for (i, c) in [&[][..], &oracle[..]].into_iter().enumerate() {
                    let o = filter_offline(&m, &init, &rec.v, &rec.y, c).expect("offline");
                    let fused: Vec<bool> = {
                        let mut f = vec![false; o.len()];
                        for d in c {
                            f[d.index as usize] = true;
                        }
                        f
                    };
                    outs[i].extend(o.iter().zip(fused).map(|(e, f)| (e.0.x[0], f)));
                }
                theta.push(rec.theta);
            }
            let (r, th) = rmse_table(&outs, &theta);
            red.push(print_table(&format!("oracle crossings, {scheme:?} {label}"), &r, &th));
        }
        assert!(red[0] > 0.0 && red[1] > 0.0, "{scheme:?}: {red:?}");
        assert!(red[1] > red[0], "{scheme:?}: reduction at 10·σ_n {} not above σ_n {}", red[1], red[0]);
    }
}

/// NaN y is skipped and counted (the filter and the offline reference agree); invalid inputs
/// are errors that change nothing; a numerical failure poisons the filter until reset; a
/// serialised filter continues exactly like the original.
#[test]
fn errors_missing_samples_and_state() {
    let mut rec = free_decay(6_000, 0.15, SIGMA_N, 8);
    for k in (50..6_000).step_by(31) {
        rec.y[k] = f64::NAN;
    }
    let m = model(Discretisation::ForwardEuler, CrossingFusion::AtSample, SIGMA_N, 1e-6);
    let init = initial(&rec, 8);
    let mut f = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
    let mut g = f.clone();
    for k in 0..3_000 {
        f.step(rec.v[k], rec.y[k]).expect("step");
        if k == 1_000 {
            // invalid inputs: errors, nothing changed
            assert!(matches!(f.step(f64::NAN, 0.0), Err(EkfError::InfiniteMeasurement { what: "v_drive", .. })));
            assert!(matches!(f.step(0.0, f64::INFINITY), Err(EkfError::InfiniteMeasurement { what: "y_cap", .. })));
        }
    }
    for k in 0..3_000 {
        g.step(rec.v[k], rec.y[k]).expect("step");
    }
    // (== would fail on the NaN samples in the history: compare the encodings)
    let enc = |x: &HybridEkf| bincode::serialize(x).expect("serialize");
    assert_eq!(enc(&f), enc(&g));
    assert_eq!(f.counters().missing_y, (50..3_000).step_by(31).count() as u64);
    assert_eq!(f.detector().missing(), f.counters().missing_y);
    // save and restore mid-run
    let bytes = bincode::serialize(&f).expect("serialize");
    let mut h: HybridEkf = bincode::deserialize(&bytes).expect("deserialize");
    h.check_restored(&HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter")).expect("consistent");
    for k in 3_000..6_000 {
        assert_eq!(f.step(rec.v[k], rec.y[k]).expect("f"), h.step(rec.v[k], rec.y[k]).expect("h"));
    }
    let dets: Vec<Detection> = {
        let mut t = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
        run(&mut t, &rec).iter().filter_map(|o| o.detection).collect()
    };
    let off = filter_offline(&m, &init, &rec.v, &rec.y, &dets).expect("offline with NaN");
    assert!((off.last().expect("n > 0").1.x - f.prior().x).abs().max() <= 1e-12 * 600.0);
    // numerical failure: an absurd sample with a tiny R_cap overflows the state
    let ms = model(Discretisation::ForwardEuler, CrossingFusion::AtSample, 1e-150, 1e-6);
    let mut p = HybridEkf::new(ms, dog(SIGMA_N), init, true).expect("filter");
    p.step(0.0, 1.0).expect("fine");
    let before = p.clone();
    let e = p.step(0.0, f64::MAX).expect_err("overflow");
    assert_eq!(p.step(0.0, f64::MAX).expect_err("the same sample fails alike"), e);
    assert_eq!(p, before, "a failed sample changes nothing");
    p.step(0.0, 0.0).expect("a good sample after a failed one");
    p.reset(None).expect("reset");
    p.step(0.0, 0.0).expect("usable after reset");
    // constructors name the value
    assert!(CombSensorModel::new(synthetic::profile(), R_S, V_BIAS, 0.0, 1e-6).expect_err("invalid").contains("R_cap"));
    assert!(ProcessModel::new(params(), -1.0, 0.0, 0.0, Discretisation::ExactLinear)
        .expect_err("invalid")
        .contains("Ts"));
    assert!(ProcessModel::new(ScannerProcessParams { J: 0.0, ..params() }, TS, 0.0, 0.0, Discretisation::ForwardEuler)
        .expect_err("invalid")
        .contains("J"));
    let bad = Estimate::new(Vector2::zeros(), Matrix2::new(1.0, 0.0, 0.0, -1.0));
    assert!(HybridEkf::new(m, dog(SIGMA_N), bad, true).is_err());
}

/// A restored filter is checked against a new one from the same parameters: real states
/// (early, wrapped, after fusions, hybrid or not, after a latched failure) pass and continue
/// bit for bit (a failed one refuses with the same error); each forged field is named.
#[test]
fn restored_filter_is_checked() {
    let rec = free_decay(3_000, 0.15, SIGMA_N, 11);
    let m = model(Discretisation::ExactLinear, CrossingFusion::SubSample, SIGMA_N, 1e-6);
    let init = initial(&rec, 11);
    let enc = |x: &HybridEkf| bincode::serialize(x).expect("serialize");
    let mut early = None;
    for hybrid in [true, false] {
        let fresh = HybridEkf::new(m, dog(SIGMA_N), init, hybrid).expect("filter");
        let mut f = fresh.clone();
        for k in 0..rec.y.len() {
            if k < 300 || k % 101 == 0 {
                f.check_restored(&fresh).unwrap_or_else(|e| panic!("after {k} samples: {e}"));
            }
            if k == 100 {
                early = Some(f.clone());
            }
            f.step(rec.v[k], rec.y[k]).expect("step");
        }
        assert!(f.counters().detections >= 5 && f.counters().fused == hybrid as u64 * f.counters().detections);
        let mut g: HybridEkf = bincode::deserialize(&enc(&f)).expect("decode");
        g.check_restored(&fresh).expect("round trip");
        for k in 0..500 {
            assert_eq!(f.step(0.0, rec.y[k]), g.step(0.0, rec.y[k]));
        }
    }
    // a failed sample changes nothing (the detector's push taken back), with or without a
    // fusion in it, and the filter goes on as if it had not been tried
    let mf = model(Discretisation::ForwardEuler, CrossingFusion::AtSample, 1e-150, 1e-6);
    let fresh = HybridEkf::new(mf, dog(SIGMA_N), init, true).expect("filter");
    let mut p = fresh.clone();
    p.step(0.0, 1.0).expect("fine");
    let before = p.clone();
    let before_bytes = enc(&p);
    p.step(0.0, f64::MAX).expect_err("overflow");
    assert_eq!(p, before, "a failed sample changed the filter");
    assert_eq!(enc(&p), before_bytes, "a failed sample changed the saved state");
    p.check_restored(&fresh).expect("a filter after a failed sample");
    let mut q = before.clone();
    for k in 0..300 {
        assert_eq!(p.step(rec.v[k], rec.y[k]), q.step(rec.v[k], rec.y[k]), "sample {k}");
    }
    let fresh = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
    let mut f = fresh.clone();
    let mut failed_in_fusion = 0;
    for k in 0..3_000 {
        let mut g = f.clone();
        let o = f.step(rec.v[k], rec.y[k]).expect("step");
        if o.refiltered > 0 {
            // the same sample with a drive that overflows the prediction: the detector reports,
            // the re-filtering runs, the last prediction fails
            let before = enc(&g);
            if g.step(1e200, rec.y[k]).is_err() {
                assert_eq!(enc(&g), before, "a failed sample with a fusion changed the filter (sample {k})");
                failed_in_fusion += 1;
            }
        }
    }
    assert!(failed_in_fusion >= 2, "{failed_in_fusion} failed samples with a fusion tried");
    // forgeries
    let fresh = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
    let mut f = fresh.clone();
    for k in 0..1_000 {
        f.step(rec.v[k], rec.y[k]).expect("step");
    }
    type Forge = (&'static str, fn(&mut HybridEkf));
    let cases: [Forge; 14] = [
        ("model", |f| f.model.process.Q_omega *= 2.0),
        ("hist_v length", |f| f.hist_v = vec![0.0; 3].into_boxed_slice()),
        ("mask", |f| f.mask = u64::MAX),
        ("detector: design", |f| {
            f.detector = StreamingDog::new(DogDesign::new(&DogConfig::new(400, 15.0, 0.5)).expect("design"))
        }),
        ("hist_v[7] = NaN", |f| f.hist_v[7] = f64::NAN),
        ("hist_y[9] = inf", |f| f.hist_y[9] = f64::INFINITY),
        ("hist_prior[3]: P is not symmetric", |f| f.hist_prior[3].P[(0, 1)] = 1.0),
        ("prior: covariance lost positive definiteness", |f| f.prior.P = Matrix2::new(1.0, 2.0, 2.0, 1.0)),
        ("is not the detector's input", |f| f.hist_y[((f.counters.samples - 1) & f.mask) as usize] += 1e-3),
        ("counters.samples", |f| f.counters.samples += 1),
        ("counters.missing_y", |f| f.counters.missing_y += 1),
        ("counters.detections", |f| f.counters.detections += 100),
        ("counters.fused", |f| f.counters.fused -= 1),
        ("counters.refiltered_steps", |f| f.counters.refiltered_steps += 1),
    ];
    for (what, forge) in cases {
        let mut g = f.clone();
        forge(&mut g);
        let e = g.check_restored(&fresh).expect_err(what);
        assert!(e.contains(what), "{what}: {e}");
    }
    let mut g = early.expect("taken");
    g.hist_v[250] = 1.0;
    let e = g.check_restored(&HybridEkf::new(m, dog(SIGMA_N), init, false).expect("filter")).expect_err("slot");
    assert!(e.contains("history slot 250"), "{e}");
}

/// A sample of the streaming filter allocates nothing, with either Jacobian, with or without a
/// late fusion (re-filtering) in it.
#[test]
fn steps_do_not_allocate() {
    use crate::test_support::alloc_count::allocations;
    let rec = free_decay(6_000, 0.15, SIGMA_N, 5);
    let init = initial(&rec, 5);
    for jac in [Jacobian::PseudoLinear, Jacobian::Full] {
        let m = model(Discretisation::ForwardEuler, CrossingFusion::SubSample, SIGMA_N, 1e-6)
            .with_jacobian(jac)
            .with_crossing(CrossingModel::PeakSlope);
        let mut f = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
        let before = allocations();
        let mut fused = 0;
        for k in 0..rec.y.len() {
            fused += f.step(rec.v[k], rec.y[k]).expect("step").fused as u32;
        }
        assert_eq!(allocations(), before, "{jac:?}: the step allocated");
        assert!(fused > 10, "{jac:?}: {fused} fusions");
    }
}

/// θ RMSE (whole record, first 5 ms), mean NIS of the fused y_cap rows, mean NEES of x̂⁺ and
/// the records that end more than 10 mrad off, of the streaming hybrid filter over `records`
/// free decays from 0.15 rad at σ_n through `prof` (exact discretisation, the model known), the
/// initial estimate drawn from N(truth, diag(p_theta, 1)).
fn consistency(prof: CapacitanceProfile, p_theta: f64, jac: Jacobian, records: u64) -> [f64; 5] {
    let m = model_with(prof, Discretisation::ExactLinear, CrossingFusion::AtSample, SIGMA_N, 1e-6).with_jacobian(jac);
    let (mut se, mut se5, mut n, mut n5) = (0.0, 0.0, 0, 0);
    let (mut nis, mut n_nis, mut nees, mut off) = (0.0, 0, 0.0, 0);
    for seed in 0..records {
        let rec = free_decay_with(&prof, 20_000, 0.15, SIGMA_N, 100 + seed);
        let mut rng = Rng::new(900 + seed);
        let x0 = Vector2::new(rec.theta[0] + p_theta.sqrt() * rng.normal(), rec.omega[0] + rng.normal());
        let init = Estimate::new(x0, Matrix2::new(p_theta, 0.0, 0.0, 1.0));
        let mut f = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
        let mut last = 0.0;
        for k in 0..rec.y.len() {
            let o = f.step(rec.v[k], rec.y[k]).expect("step");
            let e = o.posterior.x[0] - rec.theta[k];
            (se, n) = (se + e * e, n + 1);
            if k < 2_500 {
                (se5, n5) = (se5 + e * e, n5 + 1);
            }
            if o.info.fused_y {
                (nis, n_nis) = (nis + o.info.nis, n_nis + 1);
            }
            nees += o.posterior.nees(&Vector2::new(rec.theta[k], rec.omega[k]));
            last = e;
        }
        off += (last.abs() > 0.01) as u32;
    }
    [(se / n as f64).sqrt(), (se5 / n5 as f64).sqrt(), nis / n_nis as f64, nees / n as f64, off as f64]
}

/// What the full Jacobian changes (10 records of 40 ms each, the hybrid streaming filter;
/// printed). Where Table 4.1's row is at its worst — a sharp comb peak (θ0 = 0.02 rad, C0 = 2
/// pF: the tests' peak gain with 5× its curvature) and a large initial angle variance (P_θ =
/// 1e-4 rad², the initial angle drawn from it) — the pseudo-linear filter is inconsistent and
/// often does not recover within the record; the full form is consistent and converges.
/// Measured (this build): pseudo-linear θ RMSE 55 mrad, mean NIS 188, 4 of 10 records end
/// more than 10 mrad off; full 0.66 mrad, NIS 1.004, NEES 2.1, none off. On the tests' profile (θ0 =
/// 0.1 rad) with the FMU's P_θ = 1e-6 rad² the full form is better too: θ RMSE 0.12 against
/// 0.25 mrad, NIS 1.004 against 1.044, NEES 2.0 against 3.5.
///
/// Asserted (bounds with a wide margin to the measured values): with the full form mean NIS
/// within 0.1 of 1, mean NEES below 3, no record off, θ RMSE at most half the pseudo-linear's
/// on the sharp peak and not above it on the tests' profile.
#[test]
fn full_jacobian_on_a_sharp_comb_peak_with_a_large_P_theta() {
    let sharp = CapacitanceProfile::Gaussian { c0: 2e-12, theta0: 0.02, cb: 5e-12, theta_th: THETA_TH };
    for (label, prof, p_theta, ratio) in [
        ("θ0 = 0.02 rad, P_θ = 1e-4 rad²", sharp, 1e-4, 0.5),
        ("θ0 = 0.1 rad, P_θ = 1e-6 rad²", synthetic::profile(), 1e-6, 1.0),
    ] {
        let [pl, fu] = [Jacobian::PseudoLinear, Jacobian::Full].map(|j| consistency(prof, p_theta, j, 10));
        for (name, r) in [("pseudo-linear", pl), ("full", fu)] {
            println!(
                "{label}, {name}: θ RMSE {:.3e} rad (first 5 ms {:.3e}), mean NIS {:.3}, mean NEES {:.3}, {} of 10 records end > 10 mrad off",
                r[0], r[1], r[2], r[3], r[4]
            );
        }
        assert!((fu[2] - 1.0).abs() < 0.1 && fu[3] < 3.0 && fu[4] == 0.0, "{label}: full form {fu:?}");
        assert!(fu[0] <= ratio * pl[0], "{label}: full θ RMSE {} vs pseudo-linear {}", fu[0], pl[0]);
    }
}

mod hot;
mod reference;
