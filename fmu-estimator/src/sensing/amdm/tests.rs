use super::params::design_filters;
use super::*;
use std::f64::consts::PI;

const F_DR: f64 = 31.1e3;
const F_M: f64 = 0.5 * F_DR;
const THETA_A: f64 = 0.06;
/// Quadratic profile of Eq. 85: C_s = a_s·θ² + b_s, 16 pF at θ = 0, 10 pF at θ = 0.06 rad.
const B_S: f64 = 16e-12;
const A_S: f64 = -6e-12 / (THETA_A * THETA_A);

fn quad(theta: f64) -> (f64, f64) {
    (A_S * theta * theta + B_S, 2.0 * A_S * theta)
}

fn theta_of(t: f64) -> (f64, f64) {
    let w = 2.0 * PI * F_M;
    (THETA_A * (w * t).sin(), THETA_A * w * (w * t).cos())
}

/// Drive of SPEC §6.1: V_dr = 30 + 30·sin(2π·31.1e3·t), and its derivative.
fn drive(t: f64) -> (f64, f64) {
    let w = 2.0 * PI * F_DR;
    (30.0 + 30.0 * (w * t).sin(), 30.0 * w * (w * t).cos())
}

/// Runs the chain with exact inputs sampled at t_k = n·h, calls `out(t_k + h, nodes)`.
fn run<C: Fn(f64) -> (f64, f64), M: Fn(f64) -> (f64, f64), O: FnMut(f64, Nodes)>(
    p: &AmdmParams,
    h: f64,
    t_end: f64,
    motion: &M,
    cap: &C,
    mut out: O,
) {
    let mut chain = AmdmChain::new(p).expect("valid parameters");
    let n = (t_end / h).round() as i64;
    for i in 0..n {
        let t = i as f64 * h;
        let (th, om) = motion(t);
        let (v, dv) = drive(t);
        let nodes = chain.advance(t, h, th, om, v, dv, cap);
        out((i + 1) as f64 * h, nodes);
    }
}

/// Least-squares fit y ≈ a·x + b; returns (a, b, rms residual, max |residual|).
fn fit_line(x: &[f64], y: &[f64]) -> (f64, f64, f64, f64) {
    let n = x.len() as f64;
    let (sx, sy) = (x.iter().sum::<f64>(), y.iter().sum::<f64>());
    let (mx, my) = (sx / n, sy / n);
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(u, v)| (u - mx) * (v - my)).sum();
    let a = sxy / sxx;
    let b = my - a * mx;
    let res: Vec<f64> = x.iter().zip(y).map(|(u, v)| v - a * u - b).collect();
    let rms = (res.iter().map(|r| r * r).sum::<f64>() / n).sqrt();
    let max = res.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    (a, b, rms, max)
}

/// Amplitudes of the lines at f, 2f, 3f in a record, by a least-squares fit of
/// c0 + Σ_{m=1}^{3} (a_m·cos(2πmft) + b_m·sin(2πmft)) (exact for any record length, unlike a
/// DFT bin when the record is not a whole number of periods and carries a large mean).
fn line_amplitudes(t: &[f64], y: &[f64], f: f64) -> [f64; 3] {
    const N: usize = 7;
    let basis = |ti: f64| -> [f64; N] {
        let w = 2.0 * PI * f * ti;
        [1.0, w.cos(), w.sin(), (2.0 * w).cos(), (2.0 * w).sin(), (3.0 * w).cos(), (3.0 * w).sin()]
    };
    let mut a = [[0.0f64; N + 1]; N];
    for (&ti, &yi) in t.iter().zip(y) {
        let b = basis(ti);
        for r in 0..N {
            for c in 0..N {
                a[r][c] += b[r] * b[c];
            }
            a[r][N] += b[r] * yi;
        }
    }
    // Gaussian elimination with partial pivoting.
    for col in 0..N {
        let piv = (col..N).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs())).expect("non-empty");
        a.swap(col, piv);
        let pivot_row = a[col];
        for (r, row) in a.iter_mut().enumerate() {
            if r != col {
                let fct = row[col] / pivot_row[col];
                for (v, pv) in row.iter_mut().zip(pivot_row.iter()).skip(col) {
                    *v -= fct * pv;
                }
            }
        }
    }
    let x: [f64; N] = core::array::from_fn(|i| a[i][N] / a[i][i]);
    [x[1].hypot(x[2]), x[3].hypot(x[4]), x[5].hypot(x[6])]
}

#[test]
fn parameter_validation() {
    let ok = AmdmParams::default();
    assert!(ok.validate().is_ok());
    assert!(AmdmChain::new(&ok).is_ok());
    let bad = |f: fn(&mut AmdmParams)| {
        let mut p = AmdmParams::default();
        f(&mut p);
        AmdmChain::new(&p).is_err()
    };
    assert!(bad(|p| p.f_internal = 1.9e6)); // 4·f_c > f_internal
    assert!(bad(|p| p.f_c = 0.0));
    assert!(bad(|p| p.f_hp = 600e3)); // above the carrier
    assert!(bad(|p| p.f_lp = 600e3));
    assert!(bad(|p| p.f_lp = 0.0));
    assert!(bad(|p| p.n_hp = 0));
    assert!(bad(|p| p.n_lp = 9));
    assert!(bad(|p| p.r_f = f64::NAN));
    assert!(bad(|p| p.f_internal = -20e6));
    // A bypassed high-pass ignores its (otherwise invalid) design.
    let p = AmdmParams { hp_bypass: true, n_hp: 0, ..AmdmParams::default() };
    assert!(AmdmChain::new(&p).is_ok());
    assert!(lumped_model(&ok, (10e-12, 16e-12), 0.0).is_err());
    assert!(chain_delay(&AmdmParams { n_lp: 0, ..ok.clone() }, F_DR).is_nan());
}

/// The default values reproduce the dissertation's lumped gain (a_cir = −0.3574 V/pF,
/// b_cir = 6.3945 V) within 0.1 % for C_s ∈ [10, 16] pF at f_dr = 31.1 kHz.
#[test]
fn default_lumped_gain_near_dissertation() {
    let p = AmdmParams::default();
    let m = lumped_model(&p, (10e-12, 16e-12), F_DR).expect("valid");
    println!(
        "lumped (defaults, C_s 10–16 pF): a_cir = {:.5} V/pF, b_cir = {:.5} V, delay = {:.4} µs (phase), chain_delay (group) = {:.4} µs, ripple_2f = {:.3} mV, |M·L1| = {:.6}",
        m.a_cir * 1e-12,
        m.b_cir,
        m.delay * 1e6,
        chain_delay(&p, F_DR) * 1e6,
        m.ripple_2f * 1e3,
        m.line_gain
    );
    let m0 = lumped_model(&AmdmParams { v_offset: 0.0, ..p.clone() }, (10e-12, 16e-12), F_DR).expect("valid");
    println!("  without the output offset: b_cir = {:.5} V", m0.b_cir);
    for range in [(12.5e-12, 15.8e-12), (14.84e-12, 15.5e-12)] {
        let m = lumped_model(&p, range, F_DR).expect("valid");
        println!(
            "  C_s range {:?} pF: a_cir = {:.5} V/pF, b_cir = {:.5} V",
            (range.0 * 1e12, range.1 * 1e12),
            m.a_cir * 1e-12,
            m.b_cir
        );
    }
    assert!((m.a_cir / -0.3574e12 - 1.0).abs() < 1e-3);
    assert!((m.b_cir - 6.3945).abs() < 6.4e-3);
    // Phase delay vs the group-delay sum: both positive, phase delay the smaller here.
    assert!(m.delay > 0.0 && m.delay < chain_delay(&p, F_DR));
    assert!((chain_phase_delay(&p, F_DR) - m.delay).abs() < 1e-15);
}

/// V_o1 is the exact derivative of R_f·V·(C_s + C_p) along the extrapolated inputs
/// (Eq. 92–93): compared with a central difference (step 1e-12 s, tolerance 1e-6 of the
/// node's scale) at a few internal samples.
#[test]
fn v_o1_is_derivative_of_charge() {
    let p = AmdmParams::default();
    let mut chain = AmdmChain::new(&p).expect("valid");
    let (t_k, h) = (3.3e-6, 1e-6);
    let (th, om) = theta_of(t_k);
    let (v, dv) = drive(t_k);
    let nodes = chain.advance(t_k, h, th, om, v, dv, &quad);
    let (j, tau) = chain.last_sample().expect("started");
    assert_eq!(j, 86); // last grid point ≤ 4.3 µs at 20 MHz
    assert!((tau - 4.3e-6).abs() < 1e-18);
    let q = |t: f64| {
        let s = t - t_k;
        let vv = v + dv * s + p.v_c0 * (2.0 * PI * p.f_c * t).sin();
        p.r_f * vv * (quad(th + om * s).0 + p.c_p)
    };
    let d = 1e-12;
    let fd = (q(tau + d) - q(tau - d)) / (2.0 * d);
    assert!((fd - nodes.v_o1).abs() < 1e-6 * 10.0, "{fd} vs {}", nodes.v_o1);
    // V_o3 is the square law of V_o2.
    assert!((nodes.v_o3 - (p.a_d * nodes.v_o2 + p.b_d * nodes.v_o2 * nodes.v_o2)).abs() < 1e-12);
}

/// Grid bookkeeping: steps of h = 0.1 µs process exactly two samples and end on t_k + h;
/// steps shorter than one sample return the last nodes; a rounding-perturbed master time
/// neither skips nor repeats a sample; the result equals one long step.
#[test]
fn internal_grid_is_global() {
    let p = AmdmParams::default();
    let inputs = |t: f64| {
        let (th, om) = theta_of(t);
        let (v, dv) = drive(t);
        (th, om, v, dv)
    };
    // Reference: one step per internal sample.
    let mut a = AmdmChain::new(&p).expect("valid");
    let dt = 1.0 / p.f_internal;
    let mut ya = [0.0; 400];
    for (i, y) in ya.iter_mut().enumerate() {
        let t = i as f64 * dt;
        let (th, om, v, dv) = inputs(t);
        *y = a.advance(t, dt, th, om, v, dv, &quad).y;
        assert_eq!(a.last_sample().map(|s| s.0), Some(i as i64 + 1));
    }
    // Same inputs held over 2-sample steps from exactly-known times: after the first step the
    // extrapolated inputs differ, so compare bookkeeping only, plus a perturbed-time run.
    let mut b = AmdmChain::new(&p).expect("valid");
    let mut c = AmdmChain::new(&p).expect("valid");
    let h = 1e-7;
    let mut t_acc = 0.0;
    for i in 0..200 {
        let t = i as f64 * h;
        let (th, om, v, dv) = inputs(t);
        let yb = b.advance(t, h, th, om, v, dv, &quad).y;
        assert_eq!(b.last_sample().map(|s| s.0), Some(2 * (i as i64 + 1)));
        // Master that accumulates t += h (rounding drift) sees the same samples.
        let (th, om, v, dv) = inputs(t_acc);
        let yc = c.advance(t_acc, h, th, om, v, dv, &quad).y;
        t_acc += h;
        assert!(c.last_sample().map(|s| s.0).expect("started") > 2 * i as i64);
        let _ = (yb, yc);
    }
    assert_eq!(c.last_sample().map(|s| s.0), Some(400));
    // Sub-sample steps: 0.02 µs (= 0.4 samples) — nodes change only on steps containing a
    // grid point.
    let mut d = AmdmChain::new(&p).expect("valid");
    let hs = 0.4 * dt;
    let mut last = d.nodes();
    let mut processed = 0;
    for i in 0..100 {
        let t = i as f64 * hs;
        let (th, om, v, dv) = inputs(t);
        let before = d.last_sample().map_or(0, |s| s.0);
        let n = d.advance(t, hs, th, om, v, dv, &quad);
        if d.last_sample().map_or(0, |s| s.0) == before {
            assert_eq!(n, last);
        } else {
            processed += 1;
        }
        last = n;
    }
    assert_eq!(processed, 40);
    // One long step of 400 samples with constant extrapolated inputs equals 400 one-sample
    // steps fed with the same (extrapolated) inputs.
    let (th0, om0, v0, dv0) = inputs(0.0);
    let mut e = AmdmChain::new(&p).expect("valid");
    let ye = e.advance(0.0, 400.0 * dt, th0, om0, v0, dv0, &quad).y;
    let mut f = AmdmChain::new(&p).expect("valid");
    let mut yf = 0.0;
    for i in 0..400 {
        let t = i as f64 * dt;
        yf = f.advance(t, dt, th0 + om0 * t, om0, v0 + dv0 * t, dv0, &quad).y;
    }
    assert!((ye - yf).abs() < 1e-12, "{ye} vs {yf}");
    let _ = ya;
}

/// Simulated chain vs lumped model: C_s = a_s·θ² + b_s (Eq. 85, 10–16 pF),
/// θ = 0.06·sin(2π·15.55 kHz·t), drive 30 + 30·sin(2π·31.1 kHz·t), h = 0.1 µs, 2.5 ms at
/// 20 MHz. After 0.5 ms (filters settled) fit y ≈ a·C_s(θ(t − d)) + b by least squares over
/// a delay grid (coarse 50 ns over one drive period with a < 0, then 0.5 ns), on an integer
/// number (62) of drive periods so the neglected 2·f_dr term is orthogonal to the fit.
/// Tolerances: a and b within 1e-3 relative of the lumped prediction (the remaining
/// differences — extrapolation bias ~1e-4, drive leak 2e-5 — are smaller), d within 2 ns of
/// the lumped phase delay, and the residual is the predicted 2·f_dr ripple (max within
/// 10 % + 0.2 mV, rms ≈ ripple/√2).
#[test]
fn simulation_matches_lumped_model() {
    let p = AmdmParams::default();
    let h = 1e-7;
    let (t0, n_per) = (0.5e-3, 62.0);
    let t1 = t0 + n_per / F_DR;
    let mut ts = Vec::new();
    let mut ys = Vec::new();
    run(&p, h, 2.5e-3, &theta_of, &quad, |t, nd| {
        if t > t0 && t <= t1 {
            ts.push(t);
            ys.push(nd.y);
        }
    });
    let cs = |d: f64| -> Vec<f64> { ts.iter().map(|t| quad(theta_of(t - d).0).0).collect() };
    let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
    let period = 1.0 / F_DR;
    let mut d = 0.0;
    while d < period {
        let (a, b, rms, _) = fit_line(&cs(d), &ys);
        if a < 0.0 && rms < best.0 {
            best = (rms, d, a, b);
        }
        d += 50e-9;
    }
    let d0 = best.1;
    let mut d = d0 - 50e-9;
    while d <= d0 + 50e-9 {
        let (a, b, rms, _) = fit_line(&cs(d), &ys);
        if a < 0.0 && rms < best.0 {
            best = (rms, d, a, b);
        }
        d += 0.5e-9;
    }
    let (rms, d_fit, a_fit, b_fit) = best;
    let (_, _, _, max_res) = fit_line(&cs(d_fit), &ys);
    let m = lumped_model(&p, (10e-12, 16e-12), F_DR).expect("valid");
    println!(
        "fit: a_cir = {:.5} V/pF (lumped {:.5}), b_cir = {:.5} V (lumped {:.5}), delay = {:.4} µs (lumped phase {:.4}, group chain_delay {:.4}); residual rms {:.3} mV, max {:.3} mV (ripple_2f {:.3} mV); dissertation −0.3574 V/pF, 6.3945 V",
        a_fit * 1e-12,
        m.a_cir * 1e-12,
        b_fit,
        m.b_cir,
        d_fit * 1e6,
        m.delay * 1e6,
        chain_delay(&p, F_DR) * 1e6,
        rms * 1e3,
        max_res * 1e3,
        m.ripple_2f * 1e3
    );
    assert!((a_fit / m.a_cir - 1.0).abs() < 1e-3);
    assert!((b_fit - m.b_cir).abs() < 1e-3 * m.b_cir.abs());
    let dd = (d_fit - m.delay).rem_euclid(period);
    assert!(dd.min(period - dd) < 2e-9, "delay {d_fit} vs {}", m.delay);
    assert!(max_res < 1.1 * m.ripple_2f + 2e-4);
    assert!((rms / (m.ripple_2f / 2f64.sqrt()) - 1.0).abs() < 0.1);
}

/// Step-size independence: h = 0.1, 0.5 and 1 µs, outputs compared at the common instants
/// t = m·1 µs after 0.3 ms. The only h dependence is the input extrapolation (module doc),
/// and its effect on y is bounded by
///
/// ```text
/// e(h) = |a_cir|·max|C_s'·θ̈|·h²/6  +  |lp_gain·b_d|·S²/12,   S = R_f·C_t,max·max|V̈_dr|·h
/// ```
///
/// The first term: within a step θ_ext − θ = −½θ̈s², the carrier amplitude follows
/// C_s(θ_ext), and the low-pass (40 kHz ≪ 1/h) averages s²/2 over the step to h²/6
/// (max|C_s'θ̈| = 2|a_s|·Ω²·θ_a² for the quadratic profile). The second: the held dV_dr/dt
/// leaves a sawtooth of height S in V_o1 whose harmonics at m/h pass the high-pass; their
/// square (mean square S²/12) reaches y through b_d, while their products with the carrier
/// land at |m/h ± f_c| ≥ 500 kHz and are removed. e(1 µs) ≈ 6.8 + 2.4 mV, e ∝ h².
/// Asserted: max|y_h1 − y_h2| ≤ 1.2·(e(h1) + e(h2)).
#[test]
fn step_size_agreement() {
    let p = AmdmParams::default();
    let t_end: f64 = 2e-3;
    let hs: [f64; 3] = [1e-7, 5e-7, 1e-6];
    let n_common = (t_end / 1e-6).round() as usize;
    let mut recs = [vec![0.0; n_common + 1], vec![0.0; n_common + 1], vec![0.0; n_common + 1]];
    for (rec, &h) in recs.iter_mut().zip(hs.iter()) {
        let per = (1e-6 / h).round() as i64;
        let mut i = 0i64;
        run(&p, h, t_end, &theta_of, &quad, |_, nd| {
            i += 1;
            if i % per == 0 {
                rec[(i / per) as usize] = nd.y;
            }
        });
    }
    let m = lumped_model(&p, (10e-12, 16e-12), F_DR).expect("valid");
    let w = 2.0 * PI * F_M;
    let cth_max = 2.0 * A_S.abs() * w * w * THETA_A * THETA_A;
    let vdd = 30.0 * (2.0 * PI * F_DR).powi(2);
    let e = |h: f64| {
        let s = p.r_f * (B_S + p.c_p) * vdd * h;
        m.a_cir.abs() * cth_max * h * h / 6.0 + (p.lp_gain * p.b_d).abs() * s * s / 12.0
    };
    let start = 300; // 0.3 ms
    for (i1, i2) in [(0, 1), (0, 2), (1, 2)] {
        let diff = recs[i1][start..].iter().zip(&recs[i2][start..]).fold(0.0f64, |mx, (a, b)| mx.max((a - b).abs()));
        let bound = e(hs[i1]) + e(hs[i2]);
        println!(
            "h = {:.1} µs vs {:.1} µs: max |Δy| = {:.4} mV, predicted bound e(h1)+e(h2) = {:.4} mV (ratio {:.2})",
            hs[i1] * 1e6,
            hs[i2] * 1e6,
            diff * 1e3,
            bound * 1e3,
            diff / bound
        );
        assert!(diff <= 1.2 * bound, "{diff} > 1.2·{bound}");
    }
}

/// Drive feedthrough at y with θ ≡ 0 (C_s = 13 pF constant), with and without the
/// high-pass, as the amplitudes of the f_dr and 2·f_dr lines over 62 drive periods after
/// 0.5 ms. Predicted (module doc): without the high-pass the drive current
/// I = R_f·C_t·30·ω_dr·cos(ω_dr t) reaches y through a_d at f_dr,
/// |lp_gain·a_d·L_1|·I, and through b_d at 2·f_dr, |lp_gain·b_d·L_2|·I²/2; with the high-pass
/// the f_dr line is |H_HP(f_dr)| times smaller and the 2·f_dr line |H_HP(f_dr)|² times.
/// With the high-pass the 2·f_dr line is instead dominated by an artefact of the input
/// extrapolation: dV_dr/dt is held at dv_k over a step of two internal samples
/// (h = 0.1 µs at 20 MHz), which leaves ±R_f·C_t·V̈_dr(t)·Δt/2 (Δt = 1/f_internal)
/// alternating at f_internal/2; the high-pass passes it and the square law folds it to
/// |lp_gain·b_d·L_2|·(R_f·C_t·30·ω_dr²·Δt/2)²/2 at 2·f_dr (≈ 0.45 µV). Both asserted to 2 %.
#[test]
fn drive_feedthrough() {
    let c_const = 13e-12;
    let cap = move |_: f64| (c_const, 0.0);
    let still = |_: f64| (0.0, 0.0);
    let (t0, n_per) = (0.5e-3, 62.0);
    let t1 = t0 + n_per / F_DR;
    for bypass in [false, true] {
        let p = AmdmParams { hp_bypass: bypass, ..AmdmParams::default() };
        let mut ts = Vec::new();
        let mut ys = Vec::new();
        run(&p, 1e-7, t1 + 1e-6, &still, &cap, |t, nd| {
            if t > t0 && t <= t1 + 1e-12 {
                ts.push(t);
                ys.push(nd.y);
            }
        });
        let [a1, a2, _] = line_amplitudes(&ts, &ys, F_DR);
        let (hp, lp) = design_filters(&p).expect("valid");
        let g = hp.response(F_DR, p.f_internal).0;
        let i_dr = p.r_f * (c_const + p.c_p) * 30.0 * 2.0 * PI * F_DR;
        let p1 = (p.lp_gain * p.a_d * lp.response(F_DR, p.f_internal).0).abs() * g * i_dr;
        let l2 = (p.lp_gain * p.b_d * lp.response(2.0 * F_DR, p.f_internal).0).abs();
        let hold = p.r_f * (c_const + p.c_p) * 30.0 * (2.0 * PI * F_DR).powi(2) / p.f_internal / 2.0;
        let p2 = l2 * ((g * i_dr).powi(2) + hold * hold) / 2.0;
        println!(
            "feedthrough ({}): |y(f_dr)| = {:.4e} V (predicted {:.4e}), |y(2 f_dr)| = {:.4e} V (predicted {:.4e})",
            if bypass { "high-pass bypassed" } else { "with high-pass" },
            a1,
            p1,
            a2,
            p2
        );
        assert!((a1 / p1 - 1.0).abs() < 0.02);
        assert!((a2 / p2 - 1.0).abs() < 0.02);
        if bypass {
            assert!(a1 > 0.5);
        } else {
            assert!(a1 < 1e-4 && a2 < 1e-6);
        }
    }
}

/// The ring-down readout of Eq. 108 in both extrapolation orders: V = 23.76 V, no carrier,
/// θ = 0.06·sin(2π·15.55 kHz·t), h = 0.1 µs, 10 motion periods. The capacitance integrated
/// from the *sampled* V_o1 (one value per step, trapezoid rule, as the DAQ of the
/// identification sees it), ∫V_o1 dt/(R_f·V), against C_s(θ(t)) − C_s(θ(h)):
///
/// - order 1: the end-of-step sample lags by h/2 in its ω factor (charge-conserving hold
///   included; without it the lag would be h), so the integral drifts at
///   −(h/2)·⟨C_s'·θ̈⟩ = (h/2)·a_s·Ω²·θ_a²: −1.84 pF over 10 periods, asserted within 2 %;
/// - order 2: the drift is below 1e-3 of that (O(h²)), and the shape error stays below
///   1e-3 of the 6 pF swing.
#[test]
fn ringdown_readout_drift() {
    let v_bias = 23.76;
    let h = 1e-7;
    let n = (10.0 / F_M / h).round() as usize;
    let w = 2.0 * PI * F_M;
    let predicted_order1 = 0.5 * h * A_S * w * w * THETA_A * THETA_A * (n as f64 * h);
    for order in [1usize, 2] {
        let p = AmdmParams { v_c0: 0.0, input_order: order, ..AmdmParams::default() };
        let mut chain = AmdmChain::new(&p).expect("valid");
        let (mut integral, mut prev_v, mut sum_v) = (0.0, None, 0.0);
        let (mut max_dev, mut dev_end) = (0.0f64, 0.0);
        for i in 0..n {
            let t = i as f64 * h;
            let (th, om) = theta_of(t);
            let v_o1 = chain.advance(t, h, th, om, v_bias, 0.0, &quad).v_o1;
            if let Some(pv) = prev_v {
                integral += 0.5 * h * (pv + v_o1);
            }
            prev_v = Some(v_o1);
            sum_v += v_o1;
            let dev = integral / (p.r_f * v_bias) - (quad(theta_of(t + h).0).0 - quad(theta_of(h).0).0);
            max_dev = max_dev.max(dev.abs());
            dev_end = dev;
        }
        println!(
            "input_order {order}: drift over 10 periods {:.4e} pF (order-1 prediction {:.4} pF), max |dev| {:.3e} pF, mean V_o1 {:.3e} mV",
            dev_end * 1e12,
            predicted_order1 * 1e12,
            max_dev * 1e12,
            sum_v / n as f64 * 1e3
        );
        if order == 1 {
            assert!((dev_end / predicted_order1 - 1.0).abs() < 0.02);
        } else {
            assert!(dev_end.abs() < 1e-3 * predicted_order1.abs());
            assert!(max_dev < 1e-3 * 6e-12);
        }
    }
}

/// reset() restores the fresh state; a serialized/deserialized chain continues identically
/// (FMU state save/restore).
#[test]
fn reset_and_serde_roundtrip() {
    let p = AmdmParams::default();
    let mut a = AmdmChain::new(&p).expect("valid");
    let step = |c: &mut AmdmChain, i: usize| {
        let t = i as f64 * 1e-7;
        let (th, om) = theta_of(t);
        let (v, dv) = drive(t);
        c.advance(t, 1e-7, th, om, v, dv, &quad)
    };
    let first: Vec<Nodes> = (0..50).map(|i| step(&mut a, i)).collect();
    let bytes = bincode::serialize(&a).expect("serialize");
    let mut b: AmdmChain = bincode::deserialize(&bytes).expect("deserialize");
    assert_eq!(a, b);
    for i in 50..150 {
        assert_eq!(step(&mut a, i), step(&mut b, i));
    }
    a.reset();
    assert_eq!(a.last_sample(), None);
    assert_eq!(a.nodes(), Nodes::default());
    let again: Vec<Nodes> = (0..50).map(|i| step(&mut a, i)).collect();
    assert_eq!(first, again);
}

/// A chain read back from bytes is checked against the one its parameters build and the
/// instance time; each forged part is refused by name.
#[test]
fn restored_chain_is_checked() {
    let p = AmdmParams::default();
    let fresh = AmdmChain::new(&p).expect("valid");
    let mut a = fresh.clone();
    fresh.check_restored(&fresh, 0.0).expect("a fresh chain");
    for i in 0..50 {
        let t = i as f64 * 1e-7;
        let (th, om) = theta_of(t);
        let (v, dv) = drive(t);
        a.advance(t, 1e-7, th, om, v, dv, &quad);
    }
    let now = 50.0 * 1e-7;
    a.check_restored(&fresh, now).expect("its own state");
    let refused = |f: &dyn Fn(&mut AmdmChain), t: f64, needle: &str| {
        let mut b = a.clone();
        f(&mut b);
        let e = b.check_restored(&fresh, t).expect_err(needle);
        assert!(e.contains(needle), "{needle}: {e}");
    };
    refused(&|_| {}, 2.0 * now, "grid index");
    refused(&|b| b.k = -(1 << 40), now, "grid index");
    refused(&|b| b.p.f_lp *= 1.0001, now, "parameters");
    refused(&|b| b.lp.coef_mut()[0][1] *= 1.0001, now, "low-pass");
    refused(&|b| b.hp.state_mut()[2][0] = f64::INFINITY, now, "high-pass filter state");
    refused(&|b| b.car = (0.6, 0.9), now, "unit phasor");
    refused(&|b| b.rot.0 += 1e-12, now, "carrier rotation");
    refused(&|b| b.q_end = None, now, "end charge");
    refused(&|b| b.q_end = Some((now + 1e-6, 0.0)), now, "end time");
    refused(&|b| b.nodes.y = f64::NAN, now, "nodes");
    refused(&|b| b.started = false, now, "not at rest");
}

/// The carrier recurrence (exact every 64 samples, rotated in between) agrees with the
/// exact phasor to 1e-13 over long runs.
#[test]
fn carrier_phasor_accuracy() {
    let p = AmdmParams::default();
    let mut c = AmdmChain::new(&p).expect("valid");
    let flat = |_: f64| (13e-12, 0.0);
    let mut worst: f64 = 0.0;
    let t_start = 12.345; // far from t = 0: the phase comes from the integer counter
    for i in 0..2000 {
        let t = t_start + i as f64 * 1e-7;
        c.advance(t, 1e-7, 0.0, 0.0, 0.0, 0.0, &flat);
        let (j, _) = c.last_sample().expect("started");
        let (es, ec) = c.carrier_exact(j);
        worst = worst.max((es - c.car.0).abs()).max((ec - c.car.1).abs());
    }
    assert!(worst < 1e-13, "{worst}");
}

/// Speed at 20 MHz internal rate (print only): simulated seconds per wall-clock second with
/// the Gaussian profile of Table 5.2 as the closure and h = 0.1 µs.
#[test]
fn speed_report() {
    let p = AmdmParams::default();
    let gauss = |th: f64| {
        let u = th / 0.2;
        let g = 5.71e-12 * (-u * u).exp();
        (g + 9.79e-12, -2.0 * u / 0.2 * g)
    };
    for h in [1e-7f64, 1e-6] {
        let n = (20e-3 / h).round() as usize; // 20 ms simulated = 4e5 internal samples
                                              // Inputs are prepared outside the timed loop (the harness's sin/cos are not the chain).
        let inputs: Vec<[f64; 5]> = (0..n)
            .map(|i| {
                let t = i as f64 * h;
                let (th, om) = theta_of(t);
                let (v, dv) = drive(t);
                [t, th, om, v, dv]
            })
            .collect();
        let mut chain = AmdmChain::new(&p).expect("valid");
        let start = std::time::Instant::now();
        let mut acc = 0.0;
        for u in &inputs {
            acc += chain.advance(u[0], h, u[1], u[2], u[3], u[4], &gauss).y;
        }
        let wall = start.elapsed().as_secs_f64();
        let sim = n as f64 * h;
        println!(
            "speed (h = {:.1} µs): {:.3} simulated s per wall s at 20 MHz internal ({:.1} ns per internal sample, checksum {acc:.3})",
            h * 1e6,
            sim / wall,
            wall / (sim * p.f_internal) * 1e9
        );
        assert!(acc.is_finite());
    }
}
