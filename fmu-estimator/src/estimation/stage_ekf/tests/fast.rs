//! The defaults (information form, fitted table) against the forms they replace: the estimates of
//! the faster paths equal those of the general ones (the helpers are the parent module's).
use super::*;

/// The default sensor (information form, C′ from the fitted table; the StageEstimator FMU's
/// default with the pseudo-linear Jacobian) run over a 20 000-sample record gives the estimates
/// of the reference (sequential Joseph updates, C′, C″ from the series bank) to ≤ 1e-12 relative
/// at every sample: state relative to the orbit amplitude, P₀₀ and P₁₁ relative to themselves,
/// P₀₁ relative to √(P₀₀·P₁₁); the NIS to ≤ 1e-12 of max(NIS, 1) (a χ² value: where it is far
/// below its mean, its two formulas, ν²/S summed and Σν·(ν − H·Δx)/R, differ by the rounding
/// of ν², not relative to the tiny value). Both Jacobians, 4 channels and 1; and the
/// fitted table alone (Joseph form) and the information form alone against the reference.
#[test]
fn default_sensor_equals_the_reference_over_a_record() {
    let model = StageModel::new(StageParams::default(), TS, 1e-2).expect("model");
    let amp = Vector2::new(omega_amplitude() / (2.0 * PI * 1700.0), omega_amplitude());
    let mut worst = [0.0f64; 2];
    for (use_ch, jac) in [(ALL4, Jacobian::PseudoLinear), (ALL4, Jacobian::Full), (ONLY_1A, Jacobian::PseudoLinear)] {
        let reference = StageEkf::new(model, sensor(use_ch, 1e-8, jac));
        let default = default_sensor(use_ch, 1e-8, jac);
        assert_eq!((default.update_form, default.linearisation), (UpdateForm::Information, Linearisation::Fitted));
        let variants = [
            default.clone(),
            default.with_update_form(UpdateForm::SequentialJoseph),
            default.with_linearisation(Linearisation::Series),
        ];
        let mut rng = Rng::new(2024);
        let rec = simulate(&model, &reference.sensor, steady_state_x0(), 20_000, &mut rng);
        let init = Estimate::new(Vector2::zeros(), Matrix2::new(9e-6, 0.0, 0.0, 900.0));
        let (a, ia) = run(&reference, &rec, init);
        for s in variants {
            let (b, ib) = run(&StageEkf::new(model, s.clone()), &rec, init);
            for k in 0..a.len() {
                let sd = (a[k].P[(0, 0)] * a[k].P[(1, 1)]).sqrt();
                let dx = (a[k].x - b[k].x).component_div(&amp).abs().max();
                let dp = ((a[k].P[(0, 0)] - b[k].P[(0, 0)]) / a[k].P[(0, 0)])
                    .abs()
                    .max(((a[k].P[(1, 1)] - b[k].P[(1, 1)]) / a[k].P[(1, 1)]).abs())
                    .max(((a[k].P[(0, 1)] - b[k].P[(0, 1)]) / sd).abs());
                let dn = (ia[k].nis - ib[k].nis).abs() / ia[k].nis.max(1.0);
                assert!(
                    dx.max(dp) <= 1e-12 && dn <= 1e-12,
                    "{use_ch:?} {jac:?} {:?}/{:?} sample {k}: x {dx:e} P {dp:e} NIS {dn:e}",
                    s.update_form,
                    s.linearisation
                );
                worst = [worst[0].max(dx.max(dp)), worst[1].max(dn)];
            }
        }
    }
    eprintln!("default (information form, fitted C′) vs reference (Joseph, series) over 20000 samples: x, P {:.2e}, NIS {:.2e}", worst[0], worst[1]);
}

/// The default configuration's branch-free sample (`update_pseudo_fitted`) is bit for bit the
/// general path's (`update_general`, same form, linearisation and Jacobian) on random priors,
/// channel subsets and noise levels; with a NaN or infinite measurement it defers to the
/// general path (same result, same error).
#[test]
fn default_fast_path_is_bit_identical_to_the_general_path() {
    let mut rng = Rng::new(99);
    let mut n_fast = 0;
    for trial in 0..3000 {
        let mut use_ch = [false; 4];
        while !use_ch.iter().any(|&u| u) {
            for u in use_ch.iter_mut() {
                *u = rng.uniform() < 0.6;
            }
        }
        let R = 10f64.powf(-10.0 + 4.0 * rng.uniform());
        let s = default_sensor(use_ch, R, Jacobian::PseudoLinear);
        let st = 10f64.powf(-7.0 + 3.0 * rng.uniform());
        let sw = 10f64.powf(-2.0 + 3.0 * rng.uniform());
        let rho = 1.8 * rng.uniform() - 0.9;
        let P = Matrix2::new(st * st, rho * st * sw, rho * st * sw, sw * sw);
        let x = Vector2::new(12e-3 * rng.uniform() - 6e-3, rng.gaussian(20.0));
        let prior = Estimate::new(x, P);
        let mut y = s.predict_observation(&(x + Vector2::new(rng.gaussian(st), rng.gaussian(sw))));
        for v in y.iter_mut() {
            *v += rng.gaussian(R.sqrt());
        }
        if trial % 11 == 5 {
            y[trial % 4] = f64::NAN;
        }
        if trial % 97 == 13 {
            y[0] = f64::INFINITY;
        }
        let fast = s.update(&prior, &y);
        let general = s.update_general(&prior, &y);
        match (&fast, &general) {
            (Ok((a, ia)), Ok((b, ib))) => {
                assert!(
                    a.x.iter()
                        .chain(a.P.iter())
                        .zip(b.x.iter().chain(b.P.iter()))
                        .all(|(p, q)| p.to_bits() == q.to_bits()),
                    "trial {trial}: {a:?} vs {b:?}"
                );
                assert_eq!((ia.nis.to_bits(), ia.fused, ia.skipped_nan), (ib.nis.to_bits(), ib.fused, ib.skipped_nan));
            }
            (Err(e), Err(f)) => assert_eq!(e, f),
            _ => panic!("trial {trial}: {fast:?} vs {general:?}"),
        }
        n_fast += s.update_pseudo_fitted(&prior, &y).is_some() as usize;
    }
    assert!(n_fast > 2500, "{n_fast} of 3000 samples by the fast path");
}

/// The rank-one (Sherman–Morrison) information update of pseudo-linear rows equals the general
/// 2×2 information form it replaces to ≤ 1e-13 relative (state, covariance), on random priors,
/// gains and innovations; the NIS to ≤ 1e-9 of max(NIS, 1), the tolerance of the information
/// vs Joseph test above: both forms compute Σν·(ν − h·Δω)/R, whose bracket cancels by the
/// factor S/R of a strong update, so the last-bit differences of Δω are amplified by it.
#[test]
fn rank_one_information_update_equals_the_general_information_form() {
    use super::information::information_update_general;
    let mut rng = Rng::new(5);
    let mut worst = [0.0f64; 3];
    let mut n = 0;
    for _ in 0..4000 {
        let st = 10f64.powf(-7.0 + 3.0 * rng.uniform());
        let sw = 10f64.powf(-2.0 + 3.0 * rng.uniform());
        let rho = 1.8 * rng.uniform() - 0.9;
        let P = Matrix2::new(st * st, rho * st * sw, rho * st * sw, sw * sw);
        let prior = Estimate::new(Vector2::new(rng.gaussian(1e-3), rng.gaussian(20.0)), P);
        let R = 10f64.powf(-10.0 + 4.0 * rng.uniform());
        let mut fuse = [false; 4];
        let (mut yhat, mut y, mut H) = ([0.0; 4], [0.0; 4], [RowVector2::zeros(); 4]);
        for i in 0..4 {
            fuse[i] = rng.uniform() < 0.7;
            let h = rng.gaussian(1e-4) * 10f64.powf(rng.uniform() * 2.0 - 1.0);
            H[i] = RowVector2::new(0.0, h);
            yhat[i] = h * prior.x[1];
            y[i] = yhat[i] + rng.gaussian(R.sqrt()) + h * rng.gaussian(sw);
        }
        if !fuse.iter().any(|&f| f) {
            continue;
        }
        let (Some((a, na)), Some((b, nb))) = (
            information_update(&prior, &fuse, &yhat, &H, &y, R),
            information_update_general(&prior, &fuse, &yhat, &H, &y, R),
        ) else {
            continue;
        };
        n += 1;
        let (dx, dp) = rel_diff(&a, &b, &prior);
        let dn = (na - nb).abs() / nb.abs().max(1.0);
        assert!(dx <= 1e-13 && dp <= 1e-13 && dn <= 1e-9, "dx {dx:e} dP {dp:e} NIS {dn:e}\n{a:?}\n{b:?}");
        worst = [worst[0].max(dx), worst[1].max(dp), worst[2].max(dn)];
    }
    eprintln!(
        "rank-one vs general information form: x {:.1e}, P {:.1e}, NIS {:.1e} ({n} updates)",
        worst[0], worst[1], worst[2]
    );
    assert!(n > 3000, "{n}");
}
