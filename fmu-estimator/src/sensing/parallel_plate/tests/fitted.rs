use super::*;
use crate::sensing::parallel_plate::fitted::*;

fn fitted_of(g: &Geometry, use_ch: [bool; 4], d_n: [f64; 4], with_d2: bool) -> FittedBank {
    let mut chs = [None; 4];
    for (i, ch) in Channel::ALL.into_iter().enumerate() {
        if use_ch[i] {
            chs[i] = Some((g.limits(ch), d_n[i]));
        }
    }
    FittedBank::new(chs, g.eps_r, with_d2)
}

/// Angles over the whole table [−θ_s, θ_s] and past it: a uniform grid of 40 001 points,
/// geometric sequences towards both ends (r = θ_s − |θ| from θ_s/2 down to θ_s·2⁻¹³, 100 per
/// octave), every piece boundary and its neighbours one ulp either side, the cut-off
/// r = θ_s/256 and its neighbours, ±θ_s/2, 0, tiny angles.
fn table_angles(ts: f64) -> Vec<f64> {
    let cut = ts * (-(OUTER_OCTAVES as f64) - 1.0).exp2();
    let mut v = vec![0.0, -0.0, 1e-300, -1e-15, 1e-9, f64::MIN_POSITIVE];
    let n = 40_000;
    for i in 0..=n {
        v.push(-ts + 2.0 * ts * i as f64 / n as f64);
    }
    for i in 0..=1300 {
        let r = ts * (-1.0 - i as f64 / 100.0).exp2();
        v.extend([ts - r, r - ts]);
    }
    let w = ts / CENTRAL_PIECES as f64;
    let mut bounds: Vec<f64> = (0..=CENTRAL_PIECES).map(|i| -0.5 * ts + i as f64 * w).collect();
    for oct in 0..=OUTER_OCTAVES {
        for m in 0..OUTER_PER_OCTAVE {
            let r = ts * (-2.0 - oct as f64).exp2() * (1.0 + m as f64 / OUTER_PER_OCTAVE as f64);
            bounds.extend([ts - r, r - ts]);
        }
    }
    bounds.extend([ts - cut, cut - ts, ts, -ts]);
    for b in bounds.into_iter().filter(|b| *b != 0.0) {
        let up = f64::from_bits(b.to_bits() + 1);
        let down = f64::from_bits(b.to_bits() - 1);
        v.extend([b, up, down]);
    }
    v
}

/// The fitted C′ and C″ equal the closed form to ≤ 1e-12 relative at every angle of the
/// stage's admissible range (the table, its ends and the closed-form rest up to contact),
/// for the default geometry, a perturbed permittivity, unequal gaps (θ_s then set by the
/// smallest), and channel subsets; past the table the closed form itself (bit for bit).
#[test]
fn fitted_bank_matches_the_closed_form_over_the_admissible_range() {
    let mut worst = [[0.0f64; 2]; 3]; // central, outer, closed-form rest
    let mut counts = [0usize; 3];
    for eps_r in [1.0, 1.0006] {
        let g = Geometry { eps_r, ..geo() };
        for d_n in [[DN; 4], [19.2e-6, 18.7e-6, 19.9e-6, 19.4e-6]] {
            for use_ch in
                [[true; 4], [true, false, false, false], [false, true, false, true], [false, false, true, false]]
            {
                let bank = fitted_of(&g, use_ch, d_n, true);
                let bank1 = fitted_of(&g, use_ch, d_n, false);
                let ts = bank.theta_s().expect("a table");
                // θ_s: the first electrode edge of the enabled channels to touch
                let want = Channel::ALL
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| use_ch[*i])
                    .map(|(i, &ch)| {
                        let l = g.limits(ch);
                        (d_n[i] / l.w1.abs().max(l.w2.abs())).atan()
                    })
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(ts, want);
                for th in table_angles(ts) {
                    let out = bank.eval_d12(th);
                    let out1 = bank1.eval_d1(th);
                    let region = if th.abs() < 0.5 * ts {
                        0
                    } else if ts - th.abs() >= ts * (-(OUTER_OCTAVES as f64) - 1.0).exp2() {
                        1
                    } else {
                        2
                    };
                    for (i, ch) in Channel::ALL.into_iter().enumerate() {
                        if !use_ch[i] {
                            assert!(out[i].0.is_nan() && out[i].1.is_nan() && out1[i].is_nan());
                            continue;
                        }
                        let (_, d1, d2) = capacitance_single_d2(&g.limits(ch), d_n[i], eps_r, th);
                        if !d1.is_finite() {
                            // contact (only at |θ| = θ_s, on the channel that touches there)
                            assert!(th.abs() >= ts, "{} θ = {th:e}: closed form {d1:e}", ch.name());
                            assert!(out[i].0.is_nan() && out[i].1.is_nan() && out1[i].is_nan());
                            continue;
                        }
                        assert_eq!(out[i].0.to_bits(), out1[i].to_bits(), "C′ with and without C″");
                        let (e1, e2) = (rel(out[i].0, d1), rel(out[i].1, d2));
                        assert!(
                            e1 <= 1e-12 && e2 <= 1e-12,
                            "{} eps_r {eps_r} D_n {d_n:?} θ = {th:e} (θ_s {ts:e}): C′ {e1:e}, C″ {e2:e}",
                            ch.name()
                        );
                        if region == 2 {
                            assert_eq!((out[i].0.to_bits(), out[i].1.to_bits()), (d1.to_bits(), d2.to_bits()));
                        }
                        worst[region] = [worst[region][0].max(e1), worst[region][1].max(e2)];
                        counts[region] += 1;
                    }
                }
                // past the table, up to and beyond contact: the closed form itself
                for th in [1.01 * ts, -1.01 * ts, 1.5 * ts, -2.0 * ts, 0.3, -0.3, f64::NAN, f64::INFINITY] {
                    let out = bank.eval_d12(th);
                    for (i, ch) in Channel::ALL.into_iter().enumerate() {
                        if use_ch[i] {
                            let (_, d1, d2) = capacitance_single_d2(&g.limits(ch), d_n[i], eps_r, th);
                            assert_eq!((out[i].0.to_bits(), out[i].1.to_bits()), (d1.to_bits(), d2.to_bits()));
                        }
                    }
                }
            }
        }
    }
    eprintln!(
        "FittedBank vs capacitance_single_d2: central C′ {:.1e} C″ {:.1e} ({} points), outer C′ {:.1e} C″ {:.1e} ({}), closed-form rest {:.1e} {:.1e} ({})",
        worst[0][0], worst[0][1], counts[0], worst[1][0], worst[1][1], counts[1], worst[2][0], worst[2][1], counts[2]
    );
}

/// The fit is bounded work: a fixed number of closed-form evaluations per channel, well
/// under a millisecond per channel (measured as the best of a few builds to be robust to a
/// loaded machine); and a bank with non-finite parameters has no table (closed form: NaN).
#[test]
fn fitted_bank_build_is_bounded() {
    let g = geo();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t0 = std::time::Instant::now();
        let b = fitted_of(&g, [true; 4], [DN; 4], true);
        best = best.min(t0.elapsed().as_secs_f64());
        assert!(b.theta_s().is_some());
    }
    eprintln!("FittedBank::new, 4 channels with C″: {:.3} ms", best * 1e3);
    assert!(best < 20e-3, "building the table took {:.3} ms", best * 1e3);
    let bad = fitted_of(&g, [true; 4], [f64::NAN, DN, DN, DN], true);
    assert!(bad.theta_s().is_none());
    assert!(bad.eval_d12(1e-3)[0].0.is_nan() && bad.eval_d1(1e-3)[0].is_nan());
    let bad_eps = FittedBank::new([Some((g.limits(Channel::Ch1A), DN)), None, None, None], f64::NAN, false);
    assert!(bad_eps.theta_s().is_none() && bad_eps.eval_d1(0.0)[0].is_nan());
}
