use super::*;

/// Scale of C″: ε0·εr·A·w_max²/D_n³ (|C″| at θ = 0 is 2·ε0εr·A·(x_c² + Δx²/12)/D_n³).
fn grad2_scale(lim: &Limits, d_n: f64) -> f64 {
    let wmax = lim.w1.abs().max(lim.w2.abs());
    EPS0 * lim.area().abs() * wmax * wmax / (d_n * d_n * d_n)
}

fn bank_of(g: &Geometry, use_ch: [bool; 4], d_n: [f64; 4]) -> SingleAxisBank {
    let mut chs = [None; 4];
    for (i, ch) in Channel::ALL.into_iter().enumerate() {
        if use_ch[i] {
            chs[i] = Some((g.limits(ch), d_n[i]));
        }
    }
    SingleAxisBank::new(chs, g.eps_r)
}

/// Dense grid of |θ| ≤ 6 mrad plus exact zero and tiny angles.
fn bank_angles() -> Vec<f64> {
    let mut v: Vec<f64> = ANGLES.to_vec();
    v.extend([f64::MIN_POSITIVE, -5e-324, 1e-300, 1e-15, -2e-13, 6e-3, -6e-3]);
    let n = 1200;
    for i in 0..=n {
        v.push(-6e-3 + 12e-3 * i as f64 / n as f64);
    }
    v
}

#[test]
fn bank_matches_capacitance_single_d2() {
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for eps_r in [1.0, 1.0006] {
        let g = Geometry { eps_r, ..geo() };
        for d_n in [[DN; 4], [19.2e-6, 18.7e-6, 19.9e-6, 19.4e-6]] {
            let bank = bank_of(&g, [true; 4], d_n);
            assert_eq!(bank.n_channels(), 4);
            for th in bank_angles() {
                // every angle of the box runs the fixed-degree series on every channel
                assert_eq!(bank.eval_lanes::<4>(th).1, 0b1111, "θ = {th:e}");
                let out = bank.eval(th);
                for (i, ch) in Channel::ALL.into_iter().enumerate() {
                    let l = g.limits(ch);
                    let (c, d1, d2) = capacitance_single_d2(&l, d_n[i], eps_r, th);
                    let (bc, b1, b2) = out[i];
                    let ec = rel(bc, c);
                    let e1 = rel_d(b1, d1, grad_scale(&l, d_n[i]));
                    let e2 = rel_d(b2, d2, grad2_scale(&l, d_n[i]));
                    assert!(
                        ec <= 1e-13 && e1 <= 1e-12 && e2 <= 1e-12,
                        "{} θ = {th:e}: C {ec:e}, C′ {e1:e}, C″ {e2:e}",
                        ch.name()
                    );
                    // plain relative too (C′ is O(1)·G at every angle here, C″ likewise)
                    assert!(rel(b1, d1) <= 1e-12 && rel(b2, d2) <= 1e-12);
                    worst = (worst.0.max(ec), worst.1.max(e1), worst.2.max(e2));
                }
            }
        }
    }
    eprintln!(
        "SingleAxisBank vs capacitance_single_d2, |θ| ≤ 6 mrad: C {:.2e}, C′ {:.2e}, C″ {:.2e}",
        worst.0, worst.1, worst.2
    );
}

#[test]
fn bank_falls_back_outside_the_series_region() {
    let g = geo();
    let bank = bank_of(&g, [true; 4], [DN; 4]);
    let mut n_fallback = 0;
    let mut th = -0.0145;
    while th <= 0.0145 {
        let out = bank.eval(th);
        let mask = bank.eval_lanes::<4>(th).1;
        for (i, ch) in Channel::ALL.into_iter().enumerate() {
            let l = g.limits(ch);
            let r = capacitance_single_d2(&l, DN, 1.0, th);
            let b = out[i];
            if mask & (1 << i) == 0 {
                n_fallback += 1;
                // the fallback *is* capacitance_single_d2 (NaN beyond contact included)
                assert!(
                    (b.0 == r.0 || (b.0.is_nan() && r.0.is_nan()))
                        && (b.1 == r.1 || (b.1.is_nan() && r.1.is_nan()))
                        && (b.2 == r.2 || (b.2.is_nan() && r.2.is_nan())),
                    "{} θ = {th}",
                    ch.name()
                );
            } else {
                assert!(rel(b.0, r.0) < 1e-13 && rel(b.1, r.1) < 1e-12 && rel(b.2, r.2) < 1e-12);
            }
        }
        th += 1.3e-5;
    }
    assert!(n_fallback > 100);
    // beyond contact, non-finite input
    let th_c = (DN / g.limits(Channel::Ch2A).w2).atan();
    let o = bank.eval(th_c * 1.0001);
    assert!(o[2].0.is_nan() && o[2].1.is_nan() && o[2].2.is_nan());
    assert!(o[0].1.is_finite()); // 1A opens its gap at positive θ
    for t in [f64::NAN, f64::INFINITY, -f64::INFINITY] {
        assert!(bank.eval(t).iter().all(|v| v.0.is_nan() && v.1.is_nan() && v.2.is_nan()));
    }
    let bad = bank_of(&g, [true; 4], [DN, f64::NAN, DN, f64::INFINITY]);
    let o = bad.eval(1e-3);
    assert!(o[1].1.is_nan() && o[3].1.is_nan() && o[0].1.is_finite() && o[2].1.is_finite());
    let bad_eps = SingleAxisBank::new([Some((g.limits(Channel::Ch1A), DN)), None, None, None], f64::NAN);
    assert!(bad_eps.eval(1e-3)[0].0.is_nan());
}

#[test]
fn bank_subsets_are_packed_and_give_the_same_values() {
    let g = geo();
    let d_n = [19.2e-6, 18.7e-6, 19.9e-6, 19.4e-6];
    let full = bank_of(&g, [true; 4], d_n);
    for mask in 0u32..16 {
        let use_ch = [mask & 1 != 0, mask & 2 != 0, mask & 4 != 0, mask & 8 != 0];
        let b = bank_of(&g, use_ch, d_n);
        assert_eq!(b.n_channels(), mask.count_ones() as usize);
        for th in [0.0, 1e-9, -2e-3, 5.5e-3, 0.0125, 0.02] {
            let (o, f) = (b.eval(th), full.eval(th));
            for i in 0..4 {
                if use_ch[i] {
                    // bit-identical: same arithmetic per lane whatever the lane count
                    assert_eq!(o[i].0.to_bits(), f[i].0.to_bits());
                    assert_eq!(o[i].1.to_bits(), f[i].1.to_bits());
                    assert_eq!(o[i].2.to_bits(), f[i].2.to_bits());
                } else {
                    assert!(o[i].0.is_nan() && o[i].1.is_nan() && o[i].2.is_nan());
                }
            }
        }
    }
}

#[test]
fn bank_matches_quadrature() {
    let g = geo();
    let bank = bank_of(&g, [true; 4], [DN; 4]);
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for ty in [0.0, 1e-9, -3e-12, 1e-4, -1e-3, 2e-3, -4.5e-3, 6e-3, -6e-3, 0.0132] {
        let out = bank.eval(ty);
        for (i, ch) in Channel::ALL.into_iter().enumerate() {
            let l = g.limits(ch);
            let r = capacitance_quadrature(&l, DN, 1.0, 0.0, ty);
            let r2 = curvature_quadrature(&l, ty);
            let (ec, e1, e2) = (
                rel(out[i].0, r.c),
                rel_d(out[i].1, r.dc_dthy, grad_scale(&l, DN)),
                rel_d(out[i].2, r2, grad2_scale(&l, DN)),
            );
            assert!(ec < 1e-13 && e1 < 1e-12 && e2 < 1e-11, "{} θ = {ty}: {ec:e} {e1:e} {e2:e}", ch.name());
            worst = (worst.0.max(ec), worst.1.max(e1), worst.2.max(e2));
        }
    }
    eprintln!("SingleAxisBank vs quadrature: C {:.2e}, C′ {:.2e}, C″ {:.2e}", worst.0, worst.1, worst.2);
}

#[test]
fn tan_small_matches_libm() {
    let mut worst = 0.0f64;
    let n = 20000;
    for i in 0..=n {
        let th = -0.025 + 0.05 * i as f64 / n as f64;
        for th in [th, th * 1e-3, th * 1e-9] {
            let (a, r) = (tan_small(th), th.tan());
            let e = rel(a, r);
            worst = worst.max(e);
            assert!(e <= 3.0 * f64::EPSILON, "θ = {th:e}: {a:e} vs {r:e} ({e:e})");
        }
    }
    assert_eq!(tan_small(0.0), 0.0);
    assert!(tan_small(f64::NAN).is_nan() && tan_small(f64::INFINITY).is_nan());
    eprintln!("tan_small vs f64::tan: worst {:.2} ulp-relative", worst / f64::EPSILON);
}

/// The fixed degree is enough up to BANK_S_MAX: each series' tail past BANK_TERMS terms is
/// below 2e-17 of its sum there; and the coefficients are those of kernel1's series.
#[test]
#[allow(clippy::needless_range_loop)]
fn bank_series_truncation_bound() {
    let s = BANK_S_MAX;
    let series: [&dyn Fn(usize) -> f64; 3] =
        [&|n| 1.0 / (2 * n + 1) as f64, &|n| (2 * (n + 1)) as f64 / (2 * n + 3) as f64, &|n| {
            ((2 * n + 1) * (2 * n + 2)) as f64 / (2 * n + 3) as f64
        }];
    let tabs = [&BANK_CA, &BANK_CA1, &BANK_CA2];
    for (c, tab) in series.iter().zip(tabs) {
        let (mut head, mut tail) = (0.0, 0.0);
        for n in 0..400 {
            let t = c(n) * s.powi(n as i32);
            if n < BANK_TERMS {
                assert_eq!(tab[n], c(n));
                head += t;
            } else {
                tail += t;
            }
        }
        assert!(tail < 2e-17 * head, "tail {:e}", tail / head);
    }
    let k = kernel1(s.sqrt());
    let est = |tab: &[f64; BANK_TERMS]| {
        let s2 = s * s;
        estrin10(tab, s, s2, s2 * s2, s2 * s2 * s2 * s2)
    };
    assert!(rel(est(&BANK_CA), k.a) < 1e-15);
    assert!(rel(est(&BANK_CA1), k.a1) < 1e-15);
    assert!(rel(est(&BANK_CA2), k.a2) < 1e-15);
}
