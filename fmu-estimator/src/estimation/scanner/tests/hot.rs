//! The fast path of the streaming step ([`super::super::hot`]) against the general step it
//! replaces, and the AVX2 + FMA build of the step against the SSE2 build (the helpers are the
//! parent module's).
use super::*;
use crate::test_support::Gap;

/// Runs `a` and `b` over the record (y NaN at every `nan_every`-th sample) and returns their
/// largest gap, after checking that they counted the same events and found the same periods
/// (amplitude and phase within 1e-9 relative: a period's vertex is a fit to the estimates);
/// also the number of samples the fast path did in `a`.
fn compare(a: &mut ScannerFilter, b: &mut ScannerFilter, r: &Record, nan_every: usize) -> (Gap, u64) {
    let mut gap = Gap::default();
    let mut amp = [0.0f64; 2];
    let mut fast = 0u64;
    let mut periods = 0u64;
    for k in 0..r.v.len() {
        let y = if k % nan_every == nan_every / 2 { f64::NAN } else { r.y[k] };
        fast += a.clone().try_step_hot::<Separate>(r.v[k], y).is_some() as u64;
        let ra = a.step(r.v[k], y).expect("step");
        let rb = b.step(r.v[k], y).expect("step");
        assert_eq!(ra.period, rb.period, "sample {k}: a period completed in one run only");
        if let (true, Some(pa), Some(pb)) = (ra.period, a.last_period(), b.last_period()) {
            periods += 1;
            assert!((pa.amplitude / pb.amplitude - 1.0).abs() <= 1e-9, "sample {k}: {pa:?} vs {pb:?}");
            assert!((pa.phase_deg - pb.phase_deg).abs() <= 1e-9 * 360.0, "sample {k}: {pa:?} vs {pb:?}");
        }
        match (ra.info, rb.info) {
            (Some(ia), Some(ib)) => {
                assert_eq!((ia.fused, ia.skipped_nan), (ib.fused, ib.skipped_nan), "sample {k}");
                gap.nis(ia.nis, ib.nis);
            }
            (None, None) => {}
            other => panic!("sample {k}: {other:?}"),
        }
        if let (Some((ta, ea)), Some((tb, eb))) = (a.delayed_estimate(), b.delayed_estimate()) {
            assert_eq!(ta, tb);
            for (m, x) in amp.iter_mut().zip(eb.x.iter()) {
                *m = m.max(x.abs());
            }
            gap.add(ea, eb, &amp);
        }
        gap.add(a.present(), b.present(), &amp);
    }
    assert_eq!(a.stats(), b.stats());
    assert!(periods > 20, "{periods} periods compared");
    (gap, fast)
}

/// The fast path (explicit Euler, finite samples, plain slides; the EKF's covariance in the
/// simple form, the UKF by the model's structure) gives the estimates of the general step over
/// 20 ms of case C from a start 20 % off (large corrections first), with a missing sample in
/// every thousand: delayed posterior and present estimate within 1e-12 (x relative to the
/// amplitude + σ; P entrywise, 5e-12: the UKF's P⁻ − K·S·Kᵀ loses about a digit to
/// cancellation, measured 1.2e-12 against the EKF's 3e-14), the NIS within 1e-11 (measured
/// 1.6e-12), the same periods and counters; and it does
/// almost every sample (the rest: the first lag + 2, the NaN samples, the exact recomputations of
/// the present estimate every 4·(lag + 1) samples).
#[test]
fn fast_path_equals_the_general_step() {
    let tr = Truth { A: 0.0625, psi: 0.9 };
    for filter in [FilterKind::Ekf, FilterKind::Ukf] {
        let p = params(filter, DELAY, tr, 0.2);
        let r = record(&p, tr, DELAY, 20e-3, 21);
        let mut a = ScannerFilter::new(p, 0.0).expect("estimator");
        let mut b = ScannerFilter::new(p, 0.0).expect("estimator").with_reference_step(true);
        let (gap, fast) = compare(&mut a, &mut b, &r, 1000);
        let share = fast as f64 / r.v.len() as f64;
        eprintln!("{filter:?}: fast path vs general step: {gap:?}; fast path {:.2} % of the samples", 100.0 * share);
        assert!(gap.x <= 1e-12 && gap.p <= 5e-12 && gap.nis <= 1e-11, "{filter:?}: {gap:?}");
        assert!(share > 0.99, "{filter:?}: the fast path did {fast} of {} samples", r.v.len());
    }
}

/// The fast path declines what it does not handle, and then the general step does the sample:
/// semi-implicit Euler, the reference flags, an infinite measurement (an error that changes
/// nothing), a UKF whose covariance needs the guard.
#[test]
fn fast_path_declines_and_the_general_step_decides() {
    let tr = Truth { A: 0.0625, psi: 0.9 };
    let p = params(FilterKind::Ukf, DELAY, tr, 0.2);
    let r = record(&p, tr, DELAY, 1e-3, 22);
    let mut f = ScannerFilter::new(p, 0.0).expect("estimator");
    for k in 0..2000 {
        f.step(r.v[k], r.y[k]).expect("step");
    }
    assert!(f.clone().try_step_hot::<Separate>(r.v[2000], r.y[2000]).is_some());
    let semi = ScannerFilterParams { euler: Euler::SemiImplicit, ..p };
    let mut g = ScannerFilter::new(semi, 0.0).expect("estimator");
    for k in 0..2000 {
        g.step(r.v[k], r.y[k]).expect("step");
    }
    assert!(g.clone().try_step_hot::<Separate>(r.v[2000], r.y[2000]).is_none(), "semi-implicit Euler");
    for flagged in [
        f.clone().with_reference_step(true),
        f.clone().with_reference_slide(true),
        f.clone().with_reference_kernels(true),
    ] {
        assert!(flagged.clone().try_step_hot::<Separate>(r.v[2000], r.y[2000]).is_none());
    }
    assert!(f.clone().try_step_hot::<Separate>(r.v[2000], f64::NAN).is_none(), "NaN: the general step predicts");
    let before = f.clone();
    assert!(f.step(r.v[2000], f64::INFINITY).is_err());
    let enc = |x: &ScannerFilter| bincode::serialize(x).expect("serialize");
    assert!(enc(&f) == enc(&before), "a refused sample changed the estimator");
    // a singular covariance (perfect correlation): its Cholesky factor needs the jitter, which
    // the general step adds
    let mut h = f.clone();
    let P = h.est.P;
    let c = (P[(0, 0)] * P[(1, 1)]).sqrt() * (1.0 + 1e-15);
    h.force_estimate_for_tests(Estimate { x: h.est.x, P: Matrix2::new(P[(0, 0)], c, c, P[(1, 1)]) });
    assert!(h.clone().try_step_hot::<Separate>(r.v[2000], r.y[2000]).is_none());
    let rep = h.step(r.v[2000], r.y[2000]).expect("step");
    let info = rep.info.expect("info");
    assert!(info.cholesky_repair || info.ekf_fallback, "{info:?}");
}

/// The AVX2 + FMA build of the step (the fast path's multiply-adds fused) equals the SSE2 build
/// within the rounding of the fused operations (the bounds above; measured x 1.2e-14, P 9e-14,
/// NIS 9e-13), and the general step (which
/// fuses nothing) is the same bits in both builds — both filters, both Euler forms, with
/// missing samples. On a processor without AVX2 and FMA both runs are the SSE2 build.
#[test]
fn avx2_build_equals_the_baseline_build() {
    #[cfg(target_arch = "x86_64")]
    eprintln!(
        "AVX2 {}, FMA {}",
        std::arch::is_x86_feature_detected!("avx2"),
        std::arch::is_x86_feature_detected!("fma")
    );
    let tr = Truth { A: 0.0625, psi: 0.9 };
    for filter in [FilterKind::Ekf, FilterKind::Ukf] {
        for euler in [Euler::Explicit, Euler::SemiImplicit] {
            let p = ScannerFilterParams { euler, ..params(filter, DELAY, tr, 0.2) };
            let r = record(&p, tr, DELAY, 5e-3, 23);
            let mut a = ScannerFilter::new(p, 0.0).expect("estimator");
            let mut b = ScannerFilter::new(p, 0.0).expect("estimator").with_baseline_isa(true);
            let (gap, _) = compare(&mut a, &mut b, &r, 700);
            eprintln!("{filter:?} {euler:?}: AVX2 + FMA vs SSE2 build: {gap:?}");
            assert!(gap.x <= 1e-12 && gap.p <= 5e-12 && gap.nis <= 1e-11, "{filter:?} {euler:?}: {gap:?}");
            let mut a = ScannerFilter::new(p, 0.0).expect("estimator").with_reference_step(true);
            let mut b = a.clone().with_baseline_isa(true);
            for k in 0..r.v.len() {
                let y = if k % 700 == 350 { f64::NAN } else { r.y[k] };
                assert_eq!(a.step(r.v[k], y).expect("step"), b.step(r.v[k], y).expect("step"), "sample {k}");
                assert!(
                    same_bits(&a.est, &b.est) && same_bits(a.present(), b.present()),
                    "{filter:?} {euler:?} sample {k}"
                );
            }
        }
    }
}

/// Every state the estimator reaches, it takes back: after the estimate jumps far away and back
/// (a diverged filter, forced here), the carried kernels are those of their angles (a kernel
/// moved across such a jump is the kernel at the target, not 0·∞), and the state passes
/// `check_restored` — the FMI 3.0 call fuzzer found a ScannerEstimator state with e_present = NaN
/// at a finite present estimate, refused on restore. Both paths, both filters.
#[test]
fn states_after_a_jump_are_restorable() {
    let tr = Truth { A: 0.0625, psi: 0.9 };
    for filter in [FilterKind::Ekf, FilterKind::Ukf] {
        for general in [false, true] {
            let p = params(filter, DELAY, tr, 0.2);
            let r = record(&p, tr, DELAY, 1e-3, 24);
            let mut f = ScannerFilter::new(p, 0.0).expect("estimator").with_reference_step(general);
            let fresh = f.clone();
            for k in 0..r.v.len() {
                if k == 3000 || k == 3100 {
                    let far = if k == 3000 { 3.851579110523552e11 } else { 0.05 };
                    f.force_estimate_for_tests(Estimate { x: Vector2::new(far, 0.0), P: f.est.P });
                    f.e_est = f.model().gauss(far);
                }
                if f.step(r.v[k], r.y[k]).is_err() {
                    continue;
                }
                let m = f.model();
                for (e, th) in [(f.e_est, f.est.x[0]), (f.e_present, f.present().x[0])] {
                    let g = m.gauss(th);
                    assert!(
                        (e - g).abs() <= 1e-9 * g + 1e-300,
                        "{filter:?} general {general} sample {k}: {e:e} vs {g:e}"
                    );
                }
                if k % 50 == 0 || (3000..3300).contains(&k) {
                    let finite = f.present().x.iter().chain(f.present().P.iter()).all(|v| v.is_finite());
                    let back: ScannerFilter = bincode::deserialize(&bincode::serialize(&f).expect("ser")).expect("de");
                    back.check_restored(&fresh, finite)
                        .unwrap_or_else(|e| panic!("{filter:?} general {general} sample {k}: {e}"));
                }
            }
        }
    }
}
