use super::peak_tracker::Lobe;
use super::*;
use mems_core::noise::Rng;
use std::f64::consts::PI;

const F_DR: f64 = 31.12e3;

/// V = 30 + 30·sin(2π·f_dr·t), θ = A·sin(π·f_dr·t + ψ) sampled at fs from t0 for `secs`.
fn run(fs: f64, A: f64, psi: f64, t0: f64, secs: f64, noise: f64, cfg: PeriodMetricsConfig) -> Vec<Period> {
    let mut m = PeriodMetrics::new(cfg).expect("config");
    let mut rng = Rng::new(11);
    let n = (secs * fs) as usize;
    let mut out = Vec::new();
    for k in 0..n {
        let t = t0 + k as f64 / fs;
        let v = 30.0 + 30.0 * (2.0 * PI * F_DR * t).sin();
        let th = A * (PI * F_DR * t + psi).sin() + rng.gaussian(noise);
        if let Some(p) = m.push(t, v, th) {
            // causality: a period is reported after its peak, never before
            assert!(p.t_peak <= t, "reported at {t} before its peak {}", p.t_peak);
            out.push(p);
        }
    }
    out
}

/// The exact phase of θ = A·sin(π f t + ψ) against V's peaks, in [0°, 180°).
fn exact_phase(psi: f64) -> f64 {
    // θ peaks at π f t + ψ = π/2 + 2πm; V peaks at 2π f t = π/2 + 2πn
    let t_dr = 1.0 / F_DR;
    let t_p = (0.5 * PI - psi) / (PI * F_DR);
    let t_d = 0.25 * t_dr;
    360.0 * (t_p - t_d).rem_euclid(t_dr) / (2.0 * t_dr)
}

#[test]
fn recovers_known_amplitude_and_phase_of_a_sinusoid() {
    // psi chosen so that no peak falls on a sample: the parabola has to interpolate
    for &(fs, hw_note) in &[(10e6, "10 MHz"), (2e6, "2 MHz"), (1e6, "1 MHz")] {
        for &psi in &[0.3137, 1.9, -2.4] {
            let A = 0.0625;
            let cfg = PeriodMetricsConfig::for_sampling(1.0 / fs);
            let p = run(fs, A, psi, 1.234567e-6, 3e-3, 0.0, cfg);
            assert!(p.len() >= 44, "{hw_note}: {} periods in 3 ms", p.len());
            let want = exact_phase(psi);
            let (mut ea, mut ep): (f64, f64) = (0.0, 0.0);
            for q in &p[1..] {
                ea = ea.max((q.amplitude - A).abs() / A);
                let d = (q.phase_deg - want + 90.0).rem_euclid(180.0) - 90.0;
                ep = ep.max(d.abs());
                // T_m from two drive peaks (three-point parabola, ωTs = 2π/64 at 2 MHz)
                let tm_tol = if fs >= 10e6 { 1e-6 } else { 5e-4 };
                assert!((q.motion_period * F_DR - 2.0).abs() < tm_tol, "{}", q.motion_period * F_DR);
            }
            eprintln!("{hw_note}, psi {psi}: phase {want:.4}°, worst amplitude error {ea:.1e} (rel), phase {ep:.1e}°");
            // 10 MHz: 17-point fit, value bias ≈ A·(ω·0.8 µs)⁴/24-ish (measured 1.7e-7);
            // 1–2 MHz: three-/five-point parabola at 64–128 samples per motion period
            // (measured ≤ 1.7e-6 and ≤ 6e-3°). Tolerances ≈ 5× the measured worst case.
            let (ta, tp) = if fs >= 10e6 { (1e-6, 3e-4) } else { (1e-5, 3e-2) };
            assert!(ea < ta, "{hw_note}: amplitude error {ea:e} >= {ta:e}");
            assert!(ep < tp, "{hw_note}: phase error {ep:e}° >= {tp:e}°");
        }
    }
}

#[test]
fn sign_flip_keeps_amplitude_and_phase() {
    let cfg = PeriodMetricsConfig::for_sampling(1e-7);
    let a = run(10e6, 0.06, 0.7, 0.0, 2e-3, 0.0, cfg);
    let b = run(10e6, 0.06, 0.7 + PI, 0.0, 2e-3, 0.0, cfg); // −θ
    assert!(a.len() > 20 && b.len() > 20);
    for (p, q) in a[1..].iter().zip(b[1..].iter()) {
        assert!((p.amplitude - q.amplitude).abs() < 1e-9);
        assert!((p.phase_deg - q.phase_deg).abs() < 1e-4, "{} vs {}", p.phase_deg, q.phase_deg);
        // the periods of −θ close half a motion period (one drive period) later or earlier
        let dt = (q.t_peak - p.t_peak).rem_euclid(2.0 / F_DR);
        assert!((dt * F_DR - 1.0).abs() < 1e-6, "{dt}");
    }
    let s = score_periods(&a, &a, 1.0 / (4.0 * F_DR));
    assert_eq!((s.n_paired, s.amplitude_rmse_deg, s.phase_rmse_deg), (a.len(), 0.0, 0.0));
    // unaligned (−θ against θ) nothing pairs within a quarter drive period
    assert_eq!(score_periods(&b, &a, 1.0 / (4.0 * F_DR)).n_paired, 0);
}

#[test]
fn noise_averages_in_the_window_fit() {
    // white noise of 1e-4 rad per sample (≈ the size of an estimate's jitter is far less;
    // this is a stress case): the 17-point fit beats the three-point parabola
    let psi = 0.4;
    let want = exact_phase(psi);
    let mut rmse = [0.0; 2];
    for (i, h) in [1usize, 8].into_iter().enumerate() {
        let mut cfg = PeriodMetricsConfig::for_sampling(1e-7);
        cfg.angle.half_width = h;
        cfg.angle.hysteresis_min = 2e-3;
        let p = run(10e6, 0.06, psi, 0.0, 10e-3, 1e-4, cfg);
        let e2: f64 =
            p[1..].iter().map(|q| ((q.phase_deg - want + 90.0).rem_euclid(180.0) - 90.0).powi(2)).sum::<f64>()
                / (p.len() - 1) as f64;
        rmse[i] = e2.sqrt();
    }
    eprintln!("phase RMSE with 1e-4 rad noise: 3-point {:.3}°, 17-point {:.3}°", rmse[0], rmse[1]);
    // theory for the 17-point fit: σ_τ = σ/√(Σ τ²)/(2|c2|) = 1e-4/√408/(2·2.87e-6) ≈ 0.86
    // samples ≈ 0.48°, plus the bias of centring on a noise-selected sample
    assert!(rmse[1] < 0.5 * rmse[0], "{rmse:?}");
    assert!(rmse[1] < 1.0, "{rmse:?}");
}

#[test]
fn dc_drive_gives_amplitude_without_phase() {
    let mut m = PeriodMetrics::new(PeriodMetricsConfig::for_sampling(1e-7)).expect("config");
    let mut got = Vec::new();
    for k in 0..400_000 {
        let t = k as f64 * 1e-7;
        if let Some(p) = m.push(t, 23.76, 0.05 * (2.0 * PI * 15.5e3 * t).cos()) {
            got.push(p);
        }
    }
    assert!(got.len() > 500, "{}", got.len());
    for p in &got {
        assert!(p.phase_deg.is_nan() && p.t_drive_peak.is_nan());
        assert!((p.amplitude - 0.05).abs() < 1e-8);
    }
    assert_eq!(m.count(), got.len() as u64);
    assert_eq!(m.last().map(|p| p.index), Some(got.len() as u64 - 1));
    m.reset();
    assert!(m.last().is_none() && m.count() == 0);
}

#[test]
fn first_partial_lobe_is_not_a_peak() {
    // the record starts just after a maximum, going down: no maximum may be reported there
    let mut t = PeakTracker::new(PeakTrackerConfig {
        half_width: 1,
        hysteresis_frac: 0.25,
        hysteresis_min: 1e-3,
        mid_init: 0.0,
    })
    .expect("config");
    let mut ext = Vec::new();
    for k in 0..2000 {
        let tt = k as f64 * 1e-6;
        if let Some(e) = t.push(tt, (2.0 * PI * 1e3 * tt + 0.1).cos()) {
            ext.push(e);
        }
    }
    assert!(!ext[0].is_max, "{:?}", ext[0]);
    assert!((ext[0].t - (PI - 0.1) / (2.0 * PI * 1e3)).abs() < 1e-9, "{:?}", ext[0]);
    // alternating, with exact values
    for w in ext.windows(2) {
        assert_ne!(w[0].is_max, w[1].is_max);
    }
    for e in &ext {
        assert!((e.value.abs() - 1.0).abs() < 1e-9);
    }
    // non-finite samples are ignored
    assert!(t.push(1.0, f64::NAN).is_none());
}

#[test]
fn restored_metrics_are_checked_field_by_field() {
    let fresh = PeriodMetrics::new(PeriodMetricsConfig::for_sampling(1e-7)).expect("config");
    let time_of = |i: u64| 2e-3 + i as f64 * 1e-7;
    fresh.check_restored(&fresh, 0, &time_of).expect("new");
    let mut m = fresh.clone();
    for k in 0..5000u64 {
        let t = time_of(k);
        m.push(t, 30.0 + 30.0 * (2.0 * PI * F_DR * t).sin(), 0.06 * (PI * F_DR * t + 0.4).sin());
        if k < 40 || k % 499 == 0 {
            m.check_restored(&fresh, k + 1, &time_of).unwrap_or_else(|e| panic!("after sample {k}: {e}"));
        }
    }
    assert!(m.count() > 2 && !m.drive_peaks[2].is_nan());
    type Forge = (&'static str, fn(&mut PeriodMetrics));
    let cases: [Forge; 14] = [
        ("angle tracker: configuration", |m| m.angle.cfg.half_width += 1),
        ("drive tracker: ring length 3", |m| {
            m.drive.ring.pop();
        }),
        ("angle tracker: ring position pos = 18", |m| m.angle.pos = m.angle.ring.len()),
        ("angle tracker: n = 5001 samples", |m| m.angle.n += 1),
        ("in the ring is not finite", |m| m.angle.ring[3].1 = f64::NAN),
        ("not at its time", |m| m.drive.ring[3].0 += 1e-12),
        ("phase_deg", |m| m.last.as_mut().expect("a period").motion_period *= 1.5),
        ("angle tracker: best_n", |m| m.angle.best_n = m.angle.n),
        ("angle tracker: levels", |m| m.angle.mid += 1e-9),
        ("drive tracker: lobe Learning", |m| m.drive.lobe = Lobe::Learning),
        ("is before the peak ahead of it", |m| m.drive_peaks.swap(2, 3)),
        ("last period: t_peak", |m| m.last.as_mut().expect("a period").t_peak = 1.0),
        ("the last period has index", |m| m.count += 1),
        ("last_max.is_max", |m| m.last_max.as_mut().expect("a maximum").is_max = false),
    ];
    for (what, forge) in cases {
        let mut g = m.clone();
        forge(&mut g);
        let e = g.check_restored(&fresh, 5000, &time_of).expect_err(what);
        assert!(e.contains(what), "{what}: {e}");
    }
}

#[test]
fn bad_configuration_is_refused() {
    let good = PeriodMetricsConfig::for_sampling(1e-7);
    assert_eq!(good.angle.half_width, 8);
    assert_eq!(PeriodMetricsConfig::for_sampling(1e-6).angle.half_width, 1);
    for bad in [
        PeakTrackerConfig { half_width: 0, ..good.angle },
        PeakTrackerConfig { hysteresis_frac: 1.0, ..good.angle },
        PeakTrackerConfig { hysteresis_min: 0.0, ..good.angle },
        PeakTrackerConfig { mid_init: f64::INFINITY, ..good.angle },
    ] {
        assert!(PeriodMetrics::new(PeriodMetricsConfig { angle: bad, ..good }).is_err(), "{bad:?}");
    }
}

#[test]
fn scoring_pairs_by_time_and_wraps_phase() {
    let mk = |t: f64, a: f64, ph: f64| Period {
        index: 0,
        t_peak: t,
        theta_max: a,
        t_trough: t - 1.0,
        theta_min: -a,
        amplitude: a,
        t_drive_peak: f64::NAN,
        motion_period: 64e-6,
        phase_deg: ph,
    };
    let truth = [mk(0.0, 0.06, 179.0), mk(64e-6, 0.06, 10.0), mk(128e-6, 0.06, 10.0)];
    let d1 = 0.001f64.to_radians();
    let est = [mk(1e-6, 0.06 + d1, 1.0), mk(64e-6, 0.06 - d1, 13.0), mk(500e-6, 0.06, 10.0)];
    let s = score_periods(&est, &truth, 16e-6);
    assert_eq!((s.n_paired, s.n_phase), (2, 2));
    assert!((s.amplitude_rmse_deg - 0.001).abs() < 1e-12 && s.amplitude_bias_deg.abs() < 1e-12);
    // errors +2° (1 vs 179, wrapped) and +3°
    assert!((s.phase_rmse_deg - (6.5f64).sqrt()).abs() < 1e-12, "{s:?}");
    assert!((s.phase_bias_deg - 2.5).abs() < 1e-12);
    assert_eq!(score_periods(&[], &truth, 1.0).n_paired, 0);
    assert!(score_periods(&est, &[], 1.0).phase_rmse_deg.is_nan());
}
