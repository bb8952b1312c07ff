use super::*;
use crate::test_support::synthetic::*;
use mems_core::noise::Rng;
use mems_core::profile::CapacitanceProfile;

fn design(w: usize, sigma: f64, floor: f64) -> DogDesign {
    DogDesign::new(&DogConfig::new(w, sigma, floor)).expect("valid design")
}

fn stream(d: &DogDesign, y: &[f64]) -> (Vec<Option<f64>>, Vec<(u64, Detection)>) {
    let mut s = StreamingDog::new(*d);
    let mut resp = Vec::with_capacity(y.len());
    let mut det = Vec::new();
    for (n, &v) in y.iter().enumerate() {
        if let Some(x) = s.push(v) {
            det.push((n as u64, x));
        }
        resp.push(s.response());
    }
    (resp, det)
}

/// Floor = 5 standard deviations of R under the white noise σ_n (false alarms ≈ 3e-7 per
/// sample); a rule fixed before any data are looked at.
fn floor_for(d: &DogDesign, sigma_n: f64) -> f64 {
    5.0 * sigma_n * noise_gain(&d.effective_kernel())
}

#[test]
fn design_of_the_baseline_and_its_fallbacks() {
    let d = design(400, 15.0, 0.0);
    assert_eq!(d.boxes(), &[26, 26, 26, 26]);
    assert_eq!((d.lag(), d.delay(), d.look_ahead(), d.look_behind(), d.latency()), (2, 51, 149, 200, 200));
    assert!((d.sigma_eff() - 225.25f64.sqrt()).abs() < 1e-15);
    // w = 80: 4 and 3 boxes do not fit (delay 51, 44 > 39), 2 do
    let d = design(80, 15.0, 0.0);
    assert_eq!((d.boxes(), d.lag(), d.delay(), d.look_ahead()), (&[37usize, 36][..], 1, 36, 4));
    // σ = 1.5: three boxes of 3 and one of 2, variance exactly 2.25
    let d = design(400, 1.5, 0.0);
    assert_eq!(d.boxes(), &[3, 3, 3, 2]);
    assert_eq!(d.sigma_eff(), 1.5);
    // σ = ½: a bare central difference
    let d = design(8, 0.5, 0.0);
    assert_eq!((d.boxes().len(), d.lag(), d.delay()), (0, 2, 1));
    for (w, s) in [(400, 15.0), (80, 15.0), (400, 45.0), (4000, 150.0), (400, 1.5), (100, 7.3)] {
        let d = design(w, s, 0.0);
        assert!((d.sigma_eff() / s - 1.0).abs() < 0.02, "w {w} σ {s}: σ_eff {}", d.sigma_eff());
        assert_eq!(d.delay() + d.look_ahead(), w / 2);
        assert_eq!(d.effective_kernel().len(), 2 * d.delay() + 1);
    }
    // errors name the values
    for (cfg, what) in [
        (DogConfig::new(3, 1.0, 0.0), "dog_width"),
        (DogConfig::new(MAX_WIDTH + 1, 1.0, 0.0), "dog_width"),
        (DogConfig::new(400, 0.2, 0.0), "dog_sigma"),
        (DogConfig::new(400, f64::NAN, 0.0), "dog_sigma"),
        (DogConfig::new(400, 15.0, f64::INFINITY), "dog_min_response"),
        (DogConfig::new(60, 15.0, 0.0), "does not fit"),
        (DogConfig { quantum: 0.0, ..DogConfig::new(400, 15.0, 0.0) }, "quantum"),
        (DogConfig { max_boxes: 5, ..DogConfig::new(400, 15.0, 0.0) }, "max_boxes"),
        (DogConfig { look_behind: Some(0), ..DogConfig::new(400, 15.0, 0.0) }, "look_behind"),
    ] {
        let e = DogDesign::new(&cfg).expect_err("invalid");
        assert!(e.contains(what), "{e}");
    }
}

/// The effective kernel: antisymmetric, ramp response exactly 1, its integral (the smoothing
/// kernel, recovered by a running sum) has variance σ_eff² and is close to the sampled
/// Gaussian of σ_eff: relative L2 distance < 5 % for 4 boxes (4.2 % at σ = 15; a cubic
/// B-spline), < 10 % for 2 (8.7 % at σ = 15, w = 80; a triangle), < 25 % at σ = 1.5 (23 %:
/// boxes of 2 and 3 samples against a Gaussian only 3 samples wide). The derivative kernels differ
/// more (printed: 11 % and 39 %); what matters for detection is the timing, compared in
/// `streaming_and_offline_agree_on_ycap` and through Eq. 65 in the Monte-Carlo test.
#[test]
fn effective_kernel_is_a_dog() {
    for (w, s, bound) in [(400, 15.0, 0.05), (400, 45.0, 0.05), (80, 15.0, 0.10), (400, 1.5, 0.25)] {
        let d = design(w, s, 0.0);
        let g = d.effective_kernel();
        let h = g.len() / 2;
        for i in 0..g.len() {
            assert_eq!(g[i], -g[g.len() - 1 - i]);
        }
        let ramp: f64 = g.iter().enumerate().map(|(i, &v)| -(i as f64 - h as f64) * v).sum();
        assert!((ramp - 1.0).abs() < 1e-13, "{ramp}");
        // g = (S(o) − S(o − lag))/lag ⇒ S = lag·cumsum(g) … (for lag 2, the box2∗S kernel)
        let mut cs = 0.0;
        let sm: Vec<f64> = g
            .iter()
            .map(|&v| {
                cs += v;
                cs
            })
            .collect();
        let tot: f64 = sm.iter().sum();
        let mean: f64 = sm.iter().enumerate().map(|(i, &v)| i as f64 * v).sum::<f64>() / tot;
        let var: f64 = sm.iter().enumerate().map(|(i, &v)| (i as f64 - mean).powi(2) * v).sum::<f64>() / tot;
        let var_expected = d.sigma_eff().powi(2);
        assert!((var - var_expected).abs() < 1e-9 * var_expected, "w {w} σ {s}: {var} vs {var_expected}");
        // distances to the sampled Gaussian and its derivative (σ_eff, same support)
        let se = d.sigma_eff();
        let e = |o: f64| (-o * o / (2.0 * se * se)).exp();
        let gs: Vec<f64> = (0..g.len()).map(|i| e(i as f64 - h as f64)).collect();
        let gsum: f64 = gs.iter().sum();
        let dist_s = sm.iter().zip(&gs).map(|(a, b)| (a / tot - b / gsum).powi(2)).sum::<f64>().sqrt()
            / gs.iter().map(|b| (b / gsum).powi(2)).sum::<f64>().sqrt();
        let nrm: f64 = (1..=h).map(|o| 2.0 * (o * o) as f64 * e(o as f64)).sum();
        let sd: Vec<f64> = (0..g.len()).map(|i| -(i as f64 - h as f64) * e(i as f64 - h as f64) / nrm).collect();
        let dist_d = g.iter().zip(&sd).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt() / noise_gain(&sd);
        println!(
            "w {w} σ {s}: boxes {:?} lag {} σ_eff {:.4}; smoothing kernel vs Gaussian {:.4}, g vs DOG {:.4} (relative L2)",
            d.boxes(),
            d.lag(),
            se,
            dist_s,
            dist_d
        );
        assert!(dist_s < bound, "w {w} σ {s}: relative distance {dist_s}");
    }
}

/// The stated tolerance of the module doc holds sample by sample against the direct f64
/// convolution, on noise, on a y_cap record and on a huge-amplitude record, for several
/// designs; the worst ratio of the error to its bound is printed.
#[test]
fn streaming_response_matches_direct_convolution() {
    let mut rng = Rng::new(11);
    let n = 12_000;
    let (th, om) = sinusoid(n, 0.15, 625.0, 0.3);
    let (_, ycap) = readout(&profile(), &th, &om, SIGMA_N, &mut rng);
    let noise: Vec<f64> = (0..n).map(|_| rng.gaussian(1.0)).collect();
    let huge: Vec<f64> = (0..n).map(|_| 1e5 * rng.gaussian(1.0)).collect();
    let eps = f64::EPSILON;
    for (w, s) in [(400, 15.0), (80, 15.0), (400, 45.0), (400, 1.5), (4000, 150.0)] {
        let d = design(w, s, 0.0);
        let g = d.effective_kernel();
        let kk = g.len() as f64;
        let sum_abs: f64 = g.iter().map(|v| v.abs()).sum();
        let gamma = kk * eps / (1.0 - kk * eps);
        let mut worst: f64 = 0.0;
        for y in [&ycap, &noise, &huge] {
            let direct = convolve_valid(y, &g);
            let (resp, _) = stream(&d, y);
            let h = d.delay();
            for (i, &rd) in direct.iter().enumerate() {
                let c = h + i; // crossing index; known at input c + D
                let rs = resp[c + h].expect("valid response");
                let mag: f64 = g.iter().enumerate().map(|(j, gv)| gv.abs() * y[c + h - j].abs()).sum();
                let bound = 0.5 * d.quantum() * sum_abs + 2.0 * eps * rs.abs() + gamma * mag;
                let err = (rs - rd).abs();
                assert!(err <= bound, "w {w} σ {s} c {c}: {rs} vs {rd} (err {err:e} > bound {bound:e})");
                worst = worst.max(err / bound);
            }
        }
        println!("w {w} σ {s}: worst |R_stream − R_direct| / bound = {worst:.3}");
    }
}

/// Drift-free: inputs on the quantum grid, 400 000 samples of large values; the streaming
/// response equals the exact integer convolution, bit for bit, to the last sample.
#[test]
fn streaming_is_exact_and_drift_free() {
    let d = design(400, 15.0, 0.0);
    let q = d.quantum();
    let mut rng = Rng::new(5);
    let n = 400_000;
    let qs: Vec<i64> = (0..n).map(|_| (rng.gaussian(1.0) * 1e15) as i64).collect();
    let y: Vec<f64> = qs.iter().map(|&k| k as f64 * q).collect();
    let ki = d.kernel_int();
    let div = d.divisor();
    let mut s = StreamingDog::new(d);
    for (i, &v) in y.iter().enumerate() {
        s.push(v);
        if i >= ki.len() && (i % 9973 == 0 || i + 1 == n) {
            let exact: i128 = ki.iter().enumerate().map(|(j, &k)| k * qs[i - j] as i128).sum();
            let expect = exact as f64 * (q / div);
            assert_eq!(s.response(), Some(expect), "sample {i}");
        }
    }
    assert_eq!(s.saturated(), 0);
}

/// Synthetic y_cap record of the brief (θ = 0.15 rad sin at 625 Hz, 500 kHz, σ_n = 0.0435 V):
/// streaming and offline (same effective kernel) give the same detections — same indices,
/// fractions within 1e-9 — each reported exactly `latency` samples after its crossing; every
/// true crossing is found once; the nlfilter-equivalent (sampled DOG) offline form finds the
/// same crossings, displaced by less (rms) than the noise displaces either from the truth.
#[test]
fn streaming_and_offline_agree_on_ycap() {
    for (w, s, lb) in [(400usize, 15.0, None), (80, 15.0, None), (80, 15.0, Some(200)), (400, 45.0, None)] {
        let mut rng = Rng::new(2024);
        let n = 50_000; // 100 ms, 125 crossings
        let (th, om) = sinusoid(n, 0.15, 625.0, 0.7);
        let (_, y) = readout(&profile(), &th, &om, SIGMA_N, &mut rng);
        let d0 = design(w, s, 0.0);
        let d = DogDesign::new(&DogConfig { look_behind: lb, ..DogConfig::new(w, s, floor_for(&d0, SIGMA_N)) })
            .expect("design");
        let (_, sd) = stream(&d, &y);
        let off = d.detect_offline(&y, OfflineKernel::Effective);
        assert_eq!(sd.len(), off.len(), "w {w} σ {s}");
        for ((at, a), b) in sd.iter().zip(&off) {
            assert_eq!(*at, a.index + d.latency() as u64, "latency");
            assert_eq!(a.index, b.index);
            assert!((a.frac - b.frac).abs() < 1e-9, "{} vs {}", a.frac, b.frac);
            assert!((a.response - b.response).abs() < 1e-12);
        }
        // truth: every crossing whose NMS window is inside the record is found once
        let truth = true_crossings(&th, THETA_TH);
        let lo = (d.delay() + d.look_behind()) as f64;
        let hi = (n - 1 - d.delay() - d.look_ahead()) as f64;
        let inside: Vec<f64> = truth.iter().copied().filter(|&t| t > lo + 1.0 && t < hi - 1.0).collect();
        let mut errs = Vec::new();
        for &t in &inside {
            let near: Vec<&(u64, Detection)> = sd.iter().filter(|(_, x)| (x.time_index() - t).abs() < 100.0).collect();
            assert_eq!(near.len(), 1, "w {w} σ {s}: crossing at {t}: {} detections", near.len());
            errs.push(near[0].1.time_index() - t);
        }
        assert_eq!(sd.len(), inside.len(), "no detection away from a crossing");
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        let sdv = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (errs.len() - 1) as f64).sqrt();
        // the nlfilter-equivalent
        // (its kernel is longer, 2·⌊(w−1)/2⌋ + 1 taps: compare where both are valid)
        let h = (d.sampled_kernel().len() / 2) as u64;
        let (lo_s, hi_s) = (h + d.look_behind() as u64, n as u64 - h - d.look_ahead() as u64);
        let nl = d.detect_offline(&y, OfflineKernel::SampledGaussian);
        let common: Vec<&Detection> = sd.iter().map(|(_, x)| x).filter(|x| x.index >= lo_s && x.index < hi_s).collect();
        let mut dmax: f64 = 0.0;
        let mut dsq = 0.0;
        assert_eq!(nl.len(), common.len(), "w {w} σ {s}: sampled-DOG offline count");
        for (a, b) in nl.iter().zip(&common) {
            let dd = a.time_index() - b.time_index();
            dmax = dmax.max(dd.abs());
            dsq += dd * dd;
        }
        println!(
            "w {w} σ {s}: {} detections, timing error vs truth mean {mean:+.3} sd {sdv:.3} samples; box vs sampled-DOG kernel: rms {:.3}, max {dmax:.3} samples",
            sd.len(),
            (dsq / nl.len() as f64).sqrt()
        );
        // the kernel approximation moves a detection by less than the noise does
        assert!((dsq / nl.len() as f64).sqrt() < sdv, "the two kernels disagree by more than the noise");
    }
}

/// The free decay of the power-cut-off experiment (0.15 rad → 0.019 rad in 80 ms, σ_n): at
/// w = 80, σ = 15 the default look-behind (40) answers some low-amplitude crossings twice
/// (printed); a look-behind of a quarter period (200) gives one detection per crossing, as
/// w = 400 does by default.
#[test]
fn look_behind_gives_one_detection_per_crossing_on_free_decay() {
    let n = 40_000;
    let (th, om) = decaying(n, 0.15, 624.6, 0.0066);
    let mut rng = Rng::new(99);
    let (_, y) = readout(&profile(), &th, &om, SIGMA_N, &mut rng);
    let truth = true_crossings(&th, THETA_TH);
    for (w, lb) in [(80usize, None), (80, Some(200)), (400, None)] {
        let d0 = design(w, 15.0, 0.0);
        let cfg = DogConfig { look_behind: lb, ..DogConfig::new(w, 15.0, floor_for(&d0, SIGMA_N)) };
        let d = DogDesign::new(&cfg).expect("design");
        let det = d.detect_offline(&y, OfflineKernel::Effective);
        let (lo, hi) = ((d.delay() + d.look_behind()) as f64 + 1.0, (n - d.delay() - d.look_ahead()) as f64 - 2.0);
        let inside: Vec<f64> = truth.iter().copied().filter(|&t| t > lo && t < hi).collect();
        let mut per = vec![0usize; inside.len()];
        for x in &det {
            let (i, _) = inside
                .iter()
                .enumerate()
                .map(|(i, t)| (i, (x.time_index() - t).abs()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .expect("crossings");
            per[i] += 1;
        }
        let doubles = per.iter().filter(|&&c| c > 1).count();
        let missed = per.iter().filter(|&&c| c == 0).count();
        println!(
            "w {w} look_behind {}: {} detections for {} crossings ({doubles} answered more than once, {missed} missed)",
            d.look_behind(),
            det.len(),
            inside.len()
        );
        if lb.is_some() || w == 400 {
            assert_eq!((doubles, missed), (0, 0), "w {w}");
        }
    }
}

/// NMS semantics on hand-made responses: floor (strict), first of equal maxima, look-behind
/// and look-ahead, refractory time, window validity at both ends, parabola; the streaming
/// deque gives the same as the scan.
#[test]
fn nms_rules() {
    let r = [0.0, 1.0, 3.0, 2.0, 0.0, 0.0, 5.0, 5.0, 1.0, 0.0, 2.0, 0.0, 0.0];
    let det = non_maximum_suppression(&r, 100, 1, 1, 0.5);
    let idx: Vec<u64> = det.iter().map(|d| d.index).collect();
    assert_eq!(idx, vec![102, 106, 110]); // 107 equals 106 (not first); 102 > neighbours
    assert!((det[0].frac - 0.5 * ((3.0 - 1.0) - (3.0 - 2.0)) / 3.0).abs() < 1e-15);
    assert_eq!(det[1].frac, 0.5); // tie on the right: the vertex lies half-way
    let idx = |d: Vec<Detection>| d.iter().map(|d| d.index).collect::<Vec<_>>();
    assert_eq!(idx(non_maximum_suppression(&r, 0, 1, 1, 2.0)), vec![2, 6]); // 2.0 is not > 2.0
    assert_eq!(idx(non_maximum_suppression(&r, 0, 4, 4, 0.5)), vec![6]); // 2 and 10 suppressed
    assert_eq!(idx(non_maximum_suppression(&r, 0, 4, 1, 0.5)), vec![6]); // 10: 5 is 4 back
                                                                         // refractory: the later, larger maximum 2 samples after a reported one is dropped
    let q = [0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 4.0, 0.0, 0.0, 0.0];
    assert_eq!(idx(non_maximum_suppression(&q, 0, 3, 1, 0.0)), vec![4]);
    assert_eq!(idx(non_maximum_suppression(&q, 0, 1, 1, 0.0)), vec![4, 6]);
    // a maximum within the window of either end is not reported (its window is incomplete)
    assert!(non_maximum_suppression(&[5.0, 1.0, 0.0], 0, 1, 1, 0.0).is_empty());
    assert!(non_maximum_suppression(&[0.0, 1.0, 5.0], 0, 1, 1, 0.0).is_empty());

    // the streaming deque against the scan on random responses with many ties: drive the
    // detector with a record whose response we know — use random data and compare with the
    // scan of its own responses.
    for look_behind in [None, Some(7), Some(90)] {
        let d = DogDesign::new(&DogConfig { look_behind, ..DogConfig::new(40, 2.0, 0.0) }).expect("design");
        let mut rng = Rng::new(3);
        let y: Vec<f64> = (0..20_000).map(|_| (rng.gaussian(1.0) * 4.0).round()).collect();
        let (resp, sd) = stream(&d, &y);
        let start = 2 * d.delay();
        let r: Vec<f64> = resp[start..].iter().map(|v| v.expect("valid")).collect();
        let scan =
            non_maximum_suppression(&r, (start - d.delay()) as u64, d.look_behind(), d.look_ahead(), d.min_response());
        assert_eq!(sd.len(), scan.len(), "look_behind {look_behind:?}");
        for ((_, a), b) in sd.iter().zip(&scan) {
            assert_eq!(a, b);
        }
        assert!(sd.len() > 100, "{}", sd.len());
    }
}

/// NaN holds the previous value (same rule offline), ±∞ saturates; both are counted; a
/// serialised detector continues exactly like the original; reset gives the initial state.
#[test]
fn missing_samples_state_and_reset() {
    let d = design(200, 8.0, 0.01);
    let mut rng = Rng::new(9);
    let (th, om) = sinusoid(6000, 0.15, 625.0, 0.0);
    let (_, mut y) = readout(&profile(), &th, &om, SIGMA_N, &mut rng);
    for k in (100..6000).step_by(97) {
        y[k] = f64::NAN;
    }
    y[3000] = f64::INFINITY;
    let (_, sd) = stream(&d, &y);
    let off = d.detect_offline(&y, OfflineKernel::Effective);
    assert_eq!(sd.iter().map(|(_, x)| x.index).collect::<Vec<_>>(), off.iter().map(|x| x.index).collect::<Vec<_>>());
    let mut s = StreamingDog::new(d);
    for &v in &y[..3100] {
        s.push(v);
    }
    assert_eq!(s.missing(), (100..3100).step_by(97).count() as u64);
    assert_eq!(s.saturated(), 1);
    let bytes = bincode::serialize(&s).expect("serialize");
    let mut t: StreamingDog = bincode::deserialize(&bytes).expect("deserialize");
    t.check_restored(&StreamingDog::new(d)).expect("consistent");
    assert_eq!(s, t);
    for &v in &y[3100..] {
        assert_eq!(s.push(v), t.push(v));
        assert_eq!(s.response(), t.response());
    }
    let mut u = StreamingDog::new(d);
    s.reset();
    assert_eq!(s, u);
    for &v in &y {
        assert_eq!(s.push(v), u.push(v));
    }
}

/// A restored detector is checked against a new one of its design: real states (new, while
/// the kernel fills, with wrapped rings and detections, with saturated and missing inputs)
/// pass; each forged field is refused by name. A forged deque cannot make `push` run away.
#[test]
fn restored_detector_is_checked() {
    let d = design(200, 8.0, 0.01);
    let (th, om) = sinusoid(3000, 0.15, 625.0, 0.0);
    let (_, mut y) = readout(&profile(), &th, &om, SIGMA_N, &mut Rng::new(5));
    y[700] = f64::NAN;
    y[900] = -1e300;
    let fresh = StreamingDog::new(d);
    let mut s = fresh.clone();
    let mut dets = 0;
    for (k, &v) in y.iter().enumerate() {
        dets += s.push(v).is_some() as u64;
        if k < 240 || k % 97 == 0 {
            s.check_restored(&fresh).unwrap_or_else(|e| panic!("after {k} samples: {e}"));
        }
    }
    assert!(dets >= 5 && dets <= s.max_detections() && s.missing == 1 && s.saturated == 1);
    type Forge = (&'static str, fn(&mut StreamingDog));
    let cases: [Forge; 17] = [
        ("ring masks", |s| s.mask[1] = u64::MAX),
        ("dq_mask", |s| s.dq_mask = (1 << 40) - 1),
        ("resp length", |s| s.resp = vec![0.0; 3].into_boxed_slice()),
        ("design", |s| s.design.min_response = 0.5),
        ("n = 18446744073709551615", |s| s.n = u64::MAX),
        ("missing = ", |s| s.missing = s.n + 1),
        ("last_q", |s| s.last_q += 1),
        ("acc[2] = ", |s| s.acc[2] += 1),
        ("running sum of stage 1", |s| s.ring[s.base[1] + ((s.n - 16) & s.mask[1]) as usize] += 1),
        ("ring[3] = 170141183460469231731687303715884105727", |s| s.ring[3] = i128::MAX),
        ("resp[5] = NaN", |s| s.resp[5] = f64::NAN),
        ("last_response", |s| s.last_response = Some(1.0)),
        ("dq_head = 0", |s| s.dq_head = 0),
        ("dq_head", |s| s.dq_head = s.dq_tail + 1),
        ("dq[", |s| s.dq_val[(s.dq_head & s.dq_mask) as usize] *= 0.5),
        ("dq slot", |s| s.dq_idx[0] = u64::MAX - 5),
        ("last_det = 18446744073709551610", |s| s.last_det = Some(u64::MAX - 5)),
    ];
    for (what, forge) in cases {
        let mut f = s.clone();
        forge(&mut f);
        let e = f.check_restored(&fresh).expect_err(what);
        assert!(e.contains(what), "{what}: {e}");
    }
    let mut f = s.clone();
    f.dq_tail = 1 << 60;
    f.push(0.0); // bounded by the capacity: returns
}

/// Canny's prediction (Eq. 65) against Monte Carlo of the offline detector, 3000 trials per
/// case, on the sinusoidal motion of Table 4.2 (625 Hz) with the crossing placed exactly on a
/// sample and θ_th = 0 (a symmetric edge: no bias), in the high-SNR regime where Eq. 65 (a
/// first-order result) applies: A = 0.15 rad at σ_n and 4·σ_n, A = 0.05 rad at σ_n; both
/// kernels. The variance agrees within 12 % (the sampling error of an MC variance of 3000
/// trials is 2.6 % rms); the mean is within 4 standard errors of 0. A low-SNR case where the
/// first-order formula over-predicts is printed, not asserted.
#[test]
fn canny_variance_matches_monte_carlo() {
    let p = CapacitanceProfile::Gaussian { c0: 10e-12, theta0: 0.1, cb: 5e-12, theta_th: 0.0 };
    let d = design(200, 15.0, 0.0);
    let w0 = 2.0 * std::f64::consts::PI * 625.0;
    for (kernel_kind, sigma_n, amp, check) in [
        (OfflineKernel::Effective, SIGMA_N, 0.15, true),
        (OfflineKernel::SampledGaussian, SIGMA_N, 0.15, true),
        (OfflineKernel::Effective, 4.0 * SIGMA_N, 0.15, true),
        (OfflineKernel::Effective, SIGMA_N, 0.05, true),
        (OfflineKernel::Effective, SIGMA_N, 0.02, false),
    ] {
        let g = match kernel_kind {
            OfflineKernel::Effective => d.effective_kernel(),
            OfflineKernel::SampledGaussian => d.sampled_kernel(),
        };
        let (rt, rth) = canny_sinusoid_variance(sigma_n, &g, &p, R_S, V_BIAS, amp, 625.0, TS).expect("prediction");
        let h = g.len() / 2;
        let n = 2 * h + d.look_behind() + d.look_ahead() + 41;
        let c0 = (h + d.look_behind() + 20) as f64; // the middle of the candidate range
        let clean: Vec<f64> = (0..n)
            .map(|k| {
                let ph = w0 * TS * (k as f64 - c0);
                crate::sensing::comb::comb_readout(p.eval(amp * ph.sin()).1, amp * w0 * ph.cos(), R_S, V_BIAS)
            })
            .collect();
        let mut rng = Rng::new(77);
        let trials = 3000;
        let mut errs = Vec::with_capacity(trials);
        for _ in 0..trials {
            let y: Vec<f64> = clean.iter().map(|&c| c + rng.gaussian(sigma_n)).collect();
            let det = detect_offline(&y, &g, d.look_behind(), d.look_ahead(), f64::MIN, d.quantum()).expect("detect");
            // the largest maximum; none if the peak left the candidate range (low SNR)
            if let Some(best) = det.iter().max_by(|a, b| a.response.total_cmp(&b.response)) {
                errs.push(best.time_index() - c0);
            }
        }
        let misses = trials - errs.len();
        let trials = errs.len();
        let mean = errs.iter().sum::<f64>() / trials as f64;
        let var = errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (trials - 1) as f64;
        println!(
            "{kernel_kind:?} σ_n {sigma_n:.4} A {amp}: Canny R_t = {rt:.4} samples² (R_θ = {rth:.3e} rad²), Monte Carlo {var:.4} (mean {mean:+.4}; {misses} trials without a maximum in range)"
        );
        if check {
            assert_eq!(misses, 0);
            assert!((var / rt - 1.0).abs() < 0.12, "MC {var} vs Canny {rt}");
            assert!(mean.abs() < 4.0 * (var / trials as f64).sqrt(), "mean {mean}");
        }
    }
    assert!(canny_sinusoid_variance(SIGMA_N, &d.effective_kernel(), &profile(), R_S, V_BIAS, 0.001, 625.0, TS).is_err());
    assert!(canny_timing_variance(1.0, &[0.0, 0.0, 0.0], &[1.0, 1.0, 1.0]).is_err());
    assert!(canny_timing_variance(1.0, &[1.0, 0.0], &[1.0, 1.0]).is_err());
}

/// The cascade's i128 → f64 conversion is bit for bit `as f64`: at the i64 and 2¹⁰⁶ boundaries,
/// at powers of two and their neighbours (ties to even included), and at random values of every
/// magnitude up to 2¹²⁷.
#[test]
fn i128_conversion_is_as_f64() {
    use super::streaming::i128_to_f64;
    let mut cases: Vec<i128> = vec![0, 1, -1, i128::MAX, i128::MIN, i128::MIN + 1];
    for k in 0..127 {
        let p = 1i128 << k;
        for d in [-3i128, -2, -1, 0, 1, 2, 3] {
            cases.extend([p + d, -(p + d), p.saturating_add(p >> 1).saturating_add(d)]);
        }
        // ties: p + 2^(k-53) is halfway between two f64 when k > 53
        if k > 53 {
            let half = 1i128 << (k - 53);
            cases.extend([p + half, p + 3 * half, -(p + half), p + half - 1, p + half + 1]);
        }
    }
    let mut rng = Rng::new(17);
    for _ in 0..200_000 {
        let bits = 1 + (rng.uniform() * 126.0) as u32;
        let hi = (rng.uniform() * 18446744073709551616.0) as u128;
        let lo = (rng.uniform() * 18446744073709551616.0) as u128;
        let v = (((hi << 64) | lo) >> (128 - bits)) as i128;
        cases.extend([v, -v]);
    }
    for x in cases {
        assert_eq!(i128_to_f64(x).to_bits(), (x as f64).to_bits(), "{x}");
    }
}
