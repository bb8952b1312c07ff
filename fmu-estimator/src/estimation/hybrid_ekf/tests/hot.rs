//! The fast path of the common sample ([`super::super::hot`]) against the general step it
//! replaces, its AVX2 + FMA build against the baseline build, the carried comb kernel of the
//! re-filtering, and the detector's staged push (the helpers are the parent module's).
use super::*;
use crate::test_support::Gap;
use mems_core::fma::{Fused, MulAdd, Separate};

/// The motion's scale the distances of x are relative to (0.15 rad, 600 rad/s).
const SCALE: [f64; 2] = [0.15, 600.0];

/// A random a-priori state of the motion the filter sees: |θ| ≤ 0.2 rad, |ω| ≤ 700 rad/s, a
/// covariance with σ_θ 0.03–3 mrad, σ_ω 0.1–3 rad/s and a correlation within ±0.9.
fn random_prior(rng: &mut Rng) -> Estimate {
    let (sth, som) = (3e-5 * 10f64.powf(2.0 * rng.uniform()), 0.1 * 30f64.powf(rng.uniform()));
    let rho = 0.9 * (2.0 * rng.uniform() - 1.0);
    let x = Vector2::new(0.2 * (2.0 * rng.uniform() - 1.0), 700.0 * (2.0 * rng.uniform() - 1.0));
    Estimate::new(x, Matrix2::new(sth * sth, rho * sth * som, rho * sth * som, som * som))
}

/// Both discretisations with both Jacobians, named.
fn models() -> Vec<(String, ThresholdModel)> {
    let mut out = Vec::new();
    for (sname, scheme) in [("euler", Discretisation::ForwardEuler), ("exact", Discretisation::ExactLinear)] {
        for (jname, jac) in [("pseudo-linear", Jacobian::PseudoLinear), ("full", Jacobian::Full)] {
            let m = model(scheme, CrossingFusion::AtSample, SIGMA_N, 1e-6).with_jacobian(jac);
            out.push((format!("{sname} {jname}"), m));
        }
    }
    out
}

/// One sample of each build of the fast path against the general step, at random states, with
/// and without drive: the same posterior and prior to 1e-13, the NIS to 1e-12 (ν = y − h·ω̂ is a
/// difference of nearly equal numbers: the ulp of y is ~1e-14 of ν).
#[test]
fn fast_step_equals_the_general_step() {
    fn check<A: MulAdd>(m: &ThresholdModel, name: &str) -> Gap {
        let mut rng = Rng::new(2026);
        let mut gap = Gap::default();
        for i in 0..20_000 {
            let prior = random_prior(&mut rng);
            let v = if i % 3 == 0 { 0.0 } else { 60.0 * rng.uniform() };
            let y = m.sensor.h_cap(prior.x[0]) * prior.x[1] + SIGMA_N * rng.normal();
            let want = m.step_general(&prior, v, y, None).expect("general step");
            let got = m.try_step_hot::<A>(&prior, v, y).unwrap_or_else(|| panic!("{name}: declined {prior:?}"));
            gap.add(&got.0, &want.0, &SCALE);
            gap.add(&got.1, &want.1, &SCALE);
            gap.nis(got.2.nis, want.2.nis);
            assert_eq!((got.2.fused_y, got.2.fused_theta, got.2.skipped_nan), (true, false, false));
        }
        gap
    }
    for (name, m) in models() {
        for (build, gap) in [("separate", check::<Separate>(&m, &name)), ("fused", check::<Fused>(&m, &name))] {
            println!("{name} {build}: {gap:?}");
            assert!(gap.x <= 1e-13 && gap.p <= 1e-13 && gap.nis <= 1e-12, "{name} {build}: {gap:?}");
        }
    }
}

/// The whole filter, fast path against the general step (and the AVX2 + FMA build against
/// the baseline where the processor has them), over records with fusions, missing samples and a
/// drive switched on and off: the same detections and fusions, every posterior and prior within
/// 1e-12, every NIS within 1e-11.
#[test]
fn fast_path_equals_the_general_step_over_records() {
    let mut rec = free_decay(12_000, 0.15, SIGMA_N, 5);
    for k in 0..rec.v.len() {
        rec.v[k] = if (k / 1500) % 3 == 1 { 20.0 } else { 0.0 };
        if k % 997 == 400 {
            rec.y[k] = f64::NAN;
        }
    }
    let init = initial(&rec, 5);
    for (name, m) in models() {
        let go = |reference: bool, baseline: bool| {
            let mut f = HybridEkf::new(m, dog(SIGMA_N), init, true)
                .expect("filter")
                .with_reference_step(reference)
                .with_baseline_isa(baseline);
            let out = run(&mut f, &rec);
            (out, f)
        };
        let (want, fw) = go(true, false);
        assert!(fw.counters().fused > 10 && fw.counters().missing_y > 10, "{name}: {:?}", fw.counters());
        for baseline in [false, true] {
            let (got, fg) = go(false, baseline);
            assert_eq!(fg.counters(), fw.counters(), "{name}");
            let mut gap = Gap::default();
            for (k, (a, b)) in got.iter().zip(&want).enumerate() {
                assert_eq!((a.detection, a.fused, a.refiltered), (b.detection, b.fused, b.refiltered), "{name} {k}");
                gap.add(&a.posterior, &b.posterior, &SCALE);
                gap.add(&a.prior_next, &b.prior_next, &SCALE);
                gap.nis(a.info.nis, b.info.nis);
            }
            println!("{name} baseline {baseline}: {gap:?}");
            assert!(gap.x <= 1e-12 && gap.p <= 1e-12 && gap.nis <= 1e-11, "{name} baseline {baseline}: {gap:?}");
        }
    }
}

/// The two builds differ (the check above has something to bound) where the processor has FMA.
#[test]
fn the_fused_build_rounds_differently() {
    if !mems_core::fma::has_avx2_fma() {
        return;
    }
    let rec = free_decay(2_000, 0.15, SIGMA_N, 6);
    let init = initial(&rec, 6);
    let m = model(Discretisation::ForwardEuler, CrossingFusion::AtSample, SIGMA_N, 1e-6);
    let mut a = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
    let mut b = a.clone().with_baseline_isa(true);
    let (oa, ob) = (run(&mut a, &rec), run(&mut b, &rec));
    assert!(oa.iter().zip(&ob).any(|(x, y)| x.prior_next != y.prior_next));
}

/// The kernel a carried step hands on is the kernel at its new prior's angle to the rounding of
/// that angle ((4 + 4u²) ulp: exp(−u²) moves by 2u² ulp per ulp of u): by the
/// split exp(−α²)·exp(−(2α + β)·β) without drive (and a correction within the series' range),
/// by the exponential of the new angle otherwise; and a carried step is the plain fast step
/// given the same kernel.
#[test]
fn carried_kernel_is_the_kernel_at_the_new_prior() {
    let mut rng = Rng::new(77);
    let (mut split, mut direct) = (0, 0);
    for (name, m) in models() {
        for i in 0..20_000 {
            let mut prior = random_prior(&mut rng);
            if i % 50 == 0 {
                prior.P *= 1e4; // a large correction: the series' range exceeded
            }
            let v = if i % 4 == 0 { 30.0 } else { 0.0 };
            let y = m.sensor.h_cap(prior.x[0]) * prior.x[1] + SIGMA_N * rng.normal();
            let e = m.hot_kernel::<Separate>(&prior).expect("Gaussian");
            let Some(s) = m.try_step_carried::<Separate>(&prior, e, v, y) else {
                continue;
            };
            let want = m.hot_kernel::<Separate>(&s.next).expect("Gaussian");
            let u = (s.next.x[0] - THETA_TH) / 0.1;
            let tol = (4.0 + 4.0 * u * u) * f64::EPSILON * want;
            assert!((s.kernel_next - want).abs() <= tol, "{name}: {} vs {want} (u {u})", s.kernel_next);
            let plain = m.try_step_hot::<Separate>(&prior, v, y).expect("the same sample");
            assert_eq!((plain.0, plain.1, plain.2), (s.post, s.next, s.info));
            if v == 0.0 && i % 50 != 0 {
                split += 1;
            } else {
                direct += 1;
            }
        }
    }
    assert!(split > 40_000 && direct > 15_000, "{split} {direct}");
}

/// What the fast path declines, the general step does: a missing or infinite y_cap, a drive
/// that is not finite, another profile, an a-priori covariance that is not exactly symmetric.
/// With a crossing, `step` is the general step bit for bit.
#[test]
fn the_fast_path_declines_what_it_does_not_do() {
    let m = model(Discretisation::ForwardEuler, CrossingFusion::AtSample, SIGMA_N, 1e-6);
    let mut rng = Rng::new(3);
    let prior = random_prior(&mut rng);
    let y = m.sensor.h_cap(prior.x[0]) * prior.x[1];
    assert!(m.try_step_hot::<Separate>(&prior, 0.0, y).is_some());
    for (what, v, y) in [("NaN y", 0.0, f64::NAN), ("infinite y", 0.0, f64::INFINITY), ("NaN v", f64::NAN, y)] {
        assert!(m.try_step_hot::<Separate>(&prior, v, y).is_none(), "{what}");
        let (a, b) = (m.step(&prior, v, y, None), m.step_general(&prior, v, y, None));
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}");
    }
    let mut skew = prior;
    skew.P[(1, 0)] *= 1.0 + 1e-12;
    assert!(m.try_step_hot::<Separate>(&skew, 0.0, y).is_none(), "asymmetric P");
    let logistic = logistic_profile();
    let ml = model_with(logistic, Discretisation::ForwardEuler, CrossingFusion::AtSample, SIGMA_N, 1e-6);
    assert!(ml.try_step_hot::<Separate>(&prior, 0.0, y).is_none(), "logistic profile");
    assert_eq!(ml.step(&prior, 0.0, y, None), ml.step_general(&prior, 0.0, y, None));
    for frac in [0.0, 0.3] {
        assert_eq!(m.step(&prior, 0.0, y, Some(frac)), m.step_general(&prior, 0.0, y, Some(frac)));
    }
}

/// The detector's staged push: staging changes nothing; committing it is `push`, bit for bit
/// (state and detections) over a record with missing and saturated samples; a stale stage (of
/// another sample count) is not applied.
#[test]
fn a_staged_push_is_the_push() {
    let rec = free_decay(6_000, 0.15, SIGMA_N, 8);
    let mut a = StreamingDog::new(dog(SIGMA_N));
    let mut b = a.clone();
    let mut detections = 0;
    for (k, &y) in rec.y.iter().enumerate() {
        let y = match k % 1000 {
            100 => f64::NAN,
            200 => 1e300,
            _ => y,
        };
        let before = b.clone();
        let s = b.stage(y);
        assert_eq!(b, before, "sample {k}: staging changed the detector");
        let da = a.push(y);
        assert_eq!(s.detection(), da, "sample {k}");
        b.commit(&s);
        assert_eq!(a, b, "sample {k}");
        detections += da.is_some() as usize;
        if k == 3000 {
            b.commit(&s); // staged one sample ago
            assert_eq!(a, b, "a stale stage was applied");
        }
    }
    assert!(detections >= 10 && a.missing() >= 5 && a.saturated() >= 5, "{detections}");
}
