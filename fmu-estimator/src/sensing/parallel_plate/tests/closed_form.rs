use super::*;

#[test]
fn limits_match_spec_table() {
    let g = geo();
    let l = g.limits(Channel::Ch1A);
    assert_eq!((l.w1, l.w2, l.w3, l.w4), (-1390e-6, -1390e-6 + 400e-6, -200e-6, 200e-6));
    let l2 = g.limits(Channel::Ch2A);
    assert_eq!((l2.w1, l2.w2), (1390e-6 - 400e-6, 1390e-6));
    let b2 = g.limits(Channel::Ch2B);
    assert!((b2.w1 - (-1390e-6 + 595e-6)).abs() < 1e-18 && (b2.w2 - (-1390e-6 + 915e-6)).abs() < 1e-18);
    let b1 = g.limits(Channel::Ch1B);
    assert!((b1.w1 - (1390e-6 - 915e-6)).abs() < 1e-18 && (b1.w2 - (1390e-6 - 595e-6)).abs() < 1e-18);
    for ch in Channel::ALL {
        let (l, m) = (g.limits(ch), g.limits(ch.mirror()));
        assert!((l.w1 + m.w2).abs() < 1e-18 && (l.w2 + m.w1).abs() < 1e-18, "{}", ch.name());
        assert_eq!(Channel::ALL[ch.index()], ch);
    }
    let names: Vec<_> = Channel::ALL.iter().map(|c| c.name()).collect();
    assert_eq!(names, ["1A", "1B", "2A", "2B"]);
}

#[test]
fn nominal_capacitance_and_gradient_at_zero() {
    let g = geo();
    for ch in Channel::ALL {
        let l = g.limits(ch);
        for eps_r in [1.0, 1.0006] {
            let c0 = EPS0 * eps_r * (l.w2 - l.w1) * (l.w4 - l.w3) / DN;
            let dy0 = c0 * 0.5 * (l.w1 + l.w2) / DN; // ε0εr A x_c / D_n²
            let (cs, ds) = capacitance_single(&l, DN, eps_r, 0.0);
            let d = capacitance_dual(&l, DN, eps_r, 0.0, 0.0);
            for (v, r) in [(cs, c0), (d.c, c0), (ds, dy0), (d.dc_dthy, dy0)] {
                assert!(rel(v, r) <= 4.0 * f64::EPSILON, "{}: {v} vs {r}", ch.name());
            }
            assert_eq!(d.dc_dthx, 0.0);
            assert!(rel(l.nominal_capacitance(DN, eps_r), c0) <= 2.0 * f64::EPSILON);
        }
    }
}

#[test]
fn closed_forms_match_quadrature_over_the_6mrad_box() {
    // Required accuracy (brief): C ≤ 1e-9 relative, ∂C/∂θ ≤ 1e-7 in the floor norm of
    // `rel_d`. Design accuracy (what this implementation achieves; ≈1e-15 measured):
    // C ≤ 1e-13, ∂C/∂θ ≤ 1e-12, and ∂C/∂θ_X ≤ 1e-12 in *plain* relative error for every
    // θ_X ≠ 0 (the reference is relatively accurate there, see capacitance_quadrature).
    // Asserting the design level too makes a regression far below the requirement fail.
    const REQ_C: f64 = 1e-9;
    const REQ_D: f64 = 1e-7;
    const DESIGN_C: f64 = 1e-13;
    const DESIGN_D: f64 = 1e-12;
    let g = geo();
    let (mut worst_c, mut worst_dx, mut worst_dy) = (0.0f64, 0.0f64, 0.0f64);
    let mut worst_single = (0.0f64, 0.0f64);
    let mut worst_dx_plain = 0.0f64; // plain |Δ|/|exact| over every nonzero reference
    for ch in Channel::ALL {
        let l = g.limits(ch);
        let gs = grad_scale(&l, DN);
        for &ty in &ANGLES {
            for &tx in &ANGLES {
                let r = capacitance_quadrature(&l, DN, 1.0, tx, ty);
                let d = capacitance_dual(&l, DN, 1.0, tx, ty);
                let ec = rel(d.c, r.c);
                let ex = rel_d(d.dc_dthx, r.dc_dthx, gs);
                let ey = rel_d(d.dc_dthy, r.dc_dthy, gs);
                let at = format!("{} at (θX, θY) = ({tx:e}, {ty:e})", ch.name());
                assert!(ec <= REQ_C, "{at}: C {} vs {} ({ec:e})", d.c, r.c);
                assert!(ex <= REQ_D, "{at}: dC/dθX {} vs {} ({ex:e})", d.dc_dthx, r.dc_dthx);
                assert!(ey <= REQ_D, "{at}: dC/dθY {} vs {} ({ey:e})", d.dc_dthy, r.dc_dthy);
                assert!(ec <= DESIGN_C && ex <= DESIGN_D && ey <= DESIGN_D, "{at}: {ec:e} {ex:e} {ey:e}");
                worst_c = worst_c.max(ec);
                worst_dx = worst_dx.max(ex);
                worst_dy = worst_dy.max(ey);
                if tx == 0.0 {
                    assert_eq!(d.dc_dthx, 0.0);
                    let (cs, dcs) = capacitance_single(&l, DN, 1.0, ty);
                    let (e1, e2) = (rel(cs, r.c), rel_d(dcs, r.dc_dthy, gs));
                    assert!(e1 <= REQ_C && e2 <= REQ_D, "{at}: single {e1:e} {e2:e}");
                    assert!(e1 <= DESIGN_C && e2 <= DESIGN_D, "{at}: single {e1:e} {e2:e}");
                    worst_single = (worst_single.0.max(e1), worst_single.1.max(e2));
                } else {
                    let e = rel(d.dc_dthx, r.dc_dthx);
                    assert!(e <= DESIGN_D, "{at}: dC/dθX plain relative {e:e}");
                    worst_dx_plain = worst_dx_plain.max(e);
                }
            }
        }
    }
    eprintln!(
        "closed vs quadrature, |θ| ≤ 6 mrad, 4 channels × {}² angles: dual C {worst_c:.2e}, \
         dC/dθX {worst_dx:.2e} (plain relative, all θX ≠ 0: {worst_dx_plain:.2e}), \
         dC/dθY {worst_dy:.2e}; single C {:.2e}, dC/dθ {:.2e}",
        ANGLES.len(),
        worst_single.0,
        worst_single.1
    );
}

/// ∂C/∂θ_X ∝ θ_X near 0; at θ_X = 1e-9 the closed form must still be *relatively* exact.
/// Reference slope: ∂²C/∂θ_X²|₀ = 2ε0 ∬ w_Y²/D³ (quadrature); ∂C/∂θ_X(θ_X) = slope·θ_X·(1 + O(θ_X²)).
#[test]
fn tiny_off_axis_gradient_is_relatively_accurate() {
    let g = geo();
    let mut worst = 0.0f64;
    for ch in Channel::ALL {
        let l = g.limits(ch);
        for ty in [0.0, 1e-9, -2e-3, 6e-3, -6e-3] {
            let a = f64::tan(ty);
            let slope = 2.0
                * EPS0
                * quad2(
                    &|x, y| {
                        let d = DN - x * a;
                        y * y / (d * d * d)
                    },
                    &l,
                    1e-14,
                );
            // the reference slope·θ_X omits the θ_X³ term: relative ≈ 130·θ_X² here
            // (Q = 10.4·tan θ_X), i.e. 1.3e-12 at 1e-7 — below the 1e-9 tolerance.
            for tx in [1e-9, -3e-12, 1e-8, -1e-7] {
                let d = capacitance_dual(&l, DN, 1.0, tx, ty);
                let e = rel(d.dc_dthx, slope * tx);
                worst = worst.max(e);
                assert!(e < 1e-9, "{} θY={ty} θX={tx}: {} vs {} ({e:e})", ch.name(), d.dc_dthx, slope * tx);
            }
        }
    }
    eprintln!("tiny-θX gradient vs quadrature slope: worst pure relative error {worst:.2e}");
}

#[test]
fn single_axis_equals_dual_axis_at_zero_off_axis() {
    let g = geo();
    for ch in Channel::ALL {
        let l = g.limits(ch);
        let mut th = -0.0135;
        while th <= 0.0135 {
            let (cs, ds) = capacitance_single(&l, DN, 1.0, th);
            let d = capacitance_dual(&l, DN, 1.0, 0.0, th);
            if cs.is_nan() {
                assert!(d.c.is_nan());
            } else {
                assert!(rel(cs, d.c) < 1e-14 && rel(ds, d.dc_dthy) < 1e-14, "{} θ={th}", ch.name());
                assert_eq!(d.dc_dthx, 0.0);
            }
            th += 1.7e-5;
        }
    }
}

#[test]
fn literal_eq41_and_eq46_agree_at_moderate_angles() {
    let g = geo();
    for ch in Channel::ALL {
        let l = g.limits(ch);
        for (tx, ty) in [(6e-3, 6e-3), (-4e-3, 5e-3), (3e-3, -6e-3), (-6e-3, -2e-3)] {
            let lit = eq41_literal(&l, DN, tx, ty);
            let d = capacitance_dual(&l, DN, 1.0, tx, ty);
            assert!(rel(d.c, lit) < 1e-8, "{} Eq41 ({tx},{ty}): {} vs {lit}", ch.name(), d.c);
        }
        for ty in [6e-3, -6e-3, 1e-3, -3e-3, 0.012] {
            let lit = eq46_literal(&l, DN, ty);
            let (c, _) = capacitance_single(&l, DN, 1.0, ty);
            assert!(rel(c, lit) < 1e-11, "{} Eq46 ({ty}): {c} vs {lit}", ch.name());
        }
    }
}

#[test]
fn derivatives_match_central_differences() {
    // Richardson-extrapolated central differences, (4·D(h/2) − D(h))/3: truncation
    // O(h⁴·C⁽⁵⁾) ≈ (h/(θ_c − |θ|))⁴ relative (θ_c ≈ 13.8 mrad contact angle), round-off
    // ≈ ε·C/h ≈ 1e-10·θ_c·|C′|/… — both < 1e-8 for h = 2e-6 at the angles below.
    fn rich(f: &dyn Fn(f64) -> f64, x: f64, h: f64) -> f64 {
        let d = |h: f64| (f(x + h) - f(x - h)) / (2.0 * h);
        (4.0 * d(0.5 * h) - d(h)) / 3.0
    }
    let g = geo();
    let h = 2e-6;
    let (mut worst, mut worst1) = (0.0f64, 0.0f64);
    for ch in Channel::ALL {
        let l = g.limits(ch);
        let gs = grad_scale(&l, DN);
        for (tx, ty) in [(0.0, 0.0), (0.0, 4e-3), (3e-3, -5e-3), (-6e-3, 6e-3), (5e-3, 1e-9), (2e-4, -6e-3)] {
            let d = capacitance_dual(&l, DN, 1.0, tx, ty);
            let fdx = rich(&|t| capacitance_dual(&l, DN, 1.0, t, ty).c, tx, h);
            let fdy = rich(&|t| capacitance_dual(&l, DN, 1.0, tx, t).c, ty, h);
            let (ex, ey) = (rel_d(d.dc_dthx, fdx, gs), rel_d(d.dc_dthy, fdy, gs));
            assert!(ex < 1e-7 && ey < 1e-7, "{} ({tx},{ty}): {ex:e} {ey:e}", ch.name());
            worst = worst.max(ex).max(ey);
        }
        for ty in [0.0, 1e-9, 3e-3, -6e-3, 0.0125, -0.013] {
            let (_, d1, d2) = capacitance_single_d2(&l, DN, 1.0, ty);
            let fd1 = rich(&|t| capacitance_single_d2(&l, DN, 1.0, t).0, ty, h);
            let fd2 = rich(&|t| capacitance_single_d2(&l, DN, 1.0, t).1, ty, h);
            let (e1, e2) = (rel(d1, fd1), rel(d2, fd2));
            assert!(e1 < 1e-7, "{} single C′({ty}): {d1} vs {fd1} ({e1:e})", ch.name());
            assert!(e2 < 1e-7, "{} single C″({ty}): {d2} vs {fd2} ({e2:e})", ch.name());
            worst1 = worst1.max(e1).max(e2);
        }
    }
    eprintln!("gradient vs Richardson central differences (h = 2e-6): dual {worst:.2e}, single C′/C″ {worst1:.2e}");
}

#[test]
fn second_derivative_matches_quadrature() {
    let g = geo();
    for ch in Channel::ALL {
        let l = g.limits(ch);
        for ty in [0.0, -3e-12, 2e-3, -6e-3, 0.0132] {
            let r = curvature_quadrature(&l, ty);
            let (_, _, d2) = capacitance_single_d2(&l, DN, 1.0, ty);
            assert!(rel(d2, r) < 1e-11, "{} C″({ty}): {d2} vs {r}", ch.name());
        }
    }
}

#[test]
fn mirror_and_off_axis_symmetry() {
    let g = geo();
    for ch in Channel::ALL {
        let (l, m) = (g.limits(ch), g.limits(ch.mirror()));
        for (tx, ty) in [(0.0, 3e-3), (1e-9, -6e-3), (4e-3, 2e-3), (-6e-3, 6e-3), (2e-3, 0.0)] {
            let d = capacitance_dual(&l, DN, 1.0, tx, ty);
            let dm = capacitance_dual(&m, DN, 1.0, tx, -ty);
            let dn = capacitance_dual(&l, DN, 1.0, -tx, ty);
            assert!(rel(d.c, dm.c) < 1e-14, "{}", ch.name());
            assert!(rel(d.dc_dthy, -dm.dc_dthy) < 1e-13, "{}", ch.name());
            assert!(rel(d.dc_dthx, dm.dc_dthx) < 1e-13, "{}", ch.name());
            assert_eq!(d.c, dn.c);
            assert_eq!(d.dc_dthx, -dn.dc_dthx);
            assert_eq!(d.dc_dthy, dn.dc_dthy);
            let (cs, ds) = capacitance_single(&l, DN, 1.0, ty);
            let (csm, dsm) = capacitance_single(&m, DN, 1.0, -ty);
            assert!(rel(cs, csm) < 1e-14 && rel(ds, -dsm) < 1e-13);
        }
    }
}

/// Kernel against direct quadrature in every regime (series, divided differences,
/// q² series, log form), both argument orders.
#[test]
fn kernel_all_regimes_match_quadrature() {
    let unit = Limits { w1: -1.0, w2: 1.0, w3: -1.0, w4: 1.0 };
    let cases = [
        (0.0, 0.0),
        (1e-9, 0.0),
        (0.3, 1e-10),
        (0.2, 0.2),
        (0.7, 0.0),   // > cut-off, q = 0: q² series
        (0.7, 1e-3),  // q² series
        (0.9, 1e-3),  // q² series (1 − p = 0.1 → frac 0.01)
        (0.9, 0.005), // log form
        (0.8, 0.05),  // log form
        (0.6, 0.3),   // divided differences
        (0.45, 0.45), // divided differences, x = 0
        (0.97, 0.02), // log form near contact
        (0.705, 0.003),
    ];
    for &(p0, q0) in &cases {
        for &(p, q) in &[(p0, q0), (q0, p0), (-p0, q0)] {
            let kk = kernel(p, q);
            let rk = 0.25 * quad2(&|s, r| 1.0 / (1.0 - s * p + r * q), &unit, 1e-15);
            // ∂k/∂P = ¼∬ σ/u², ∂k/∂Q = −¼∬ ρ/u²
            let rp = 0.25
                * quad2(
                    &|s, r| {
                        let u = 1.0 - s * p + r * q;
                        s / (u * u)
                    },
                    &unit,
                    1e-15,
                );
            let rq = -0.25
                * quad2(
                    &|s, r| {
                        let u = 1.0 - s * p + r * q;
                        r / (u * u)
                    },
                    &unit,
                    1e-15,
                );
            // k_P, k_Q are O(1) at most; below 1e-5 judge on absolute error (≤ 1e-16,
            // the quadrature's own round-off floor). Tiny-angle relative accuracy is tested
            // separately (tiny_off_axis_gradient_is_relatively_accurate).
            let floor = 1e-5;
            assert!(rel(kk.k, rk) < 1e-13, "k({p},{q}) = {} vs {rk}", kk.k);
            let ep = (p * kk.kp - rp).abs() / rp.abs().max(floor);
            let eq = (q * kk.kq - rq).abs() / rq.abs().max(floor);
            assert!(ep < 1e-11, "k_P({p},{q}) = {} vs {rp} ({ep:e})", p * kk.kp);
            assert!(eq < 1e-11, "k_Q({p},{q}) = {} vs {rq} ({eq:e})", q * kk.kq);
            assert!(kk.kp.is_finite() && kk.kq.is_finite());
        }
    }
}

#[test]
fn regime_boundaries_are_continuous() {
    let y0 = SERIES_Y_MAX.sqrt();
    for split in [0.0, 0.03, 0.3, 0.5] {
        let (p, q) = (y0 * (1.0 - split), y0 * split);
        let below = kernel_series(p * (1.0 - 1e-13), q * (1.0 - 1e-13));
        let above = kernel(p * (1.0 + 1e-13), q * (1.0 + 1e-13));
        for (a, b) in [(below.k, above.k), (below.kp, above.kp), (below.kq, above.kq)] {
            assert!(rel(a, b) < 1e-11, "split {split}: {a} vs {b}");
        }
    }
    // q/p = 0.1 and q = 0.02(1 − p) inside the closed-form regime
    let p = 0.8;
    for q in [0.1 * p, 0.02 * (1.0 - p)] {
        let lo = kernel(p, q * (1.0 - 1e-12));
        let hi = kernel(p, q * (1.0 + 1e-12));
        for (a, b) in [(lo.k, hi.k), (lo.kp, hi.kp), (lo.kq, hi.kq)] {
            assert!(rel(a, b) < 1e-10, "q {q}: {a} vs {b}");
        }
    }
    let s = kernel1(y0 * (1.0 - 1e-13));
    let c = kernel1(y0 * (1.0 + 1e-13));
    for (a, b) in [(s.a, c.a), (s.a1, c.a1), (s.a2, c.a2)] {
        assert!(rel(a, b) < 1e-11);
    }
}

#[test]
fn near_contact_closed_forms_match_quadrature() {
    let g = geo();
    for ch in Channel::ALL {
        let l = g.limits(ch);
        let gs = grad_scale(&l, DN);
        // angle at which the outer edge touches (single axis)
        let wfar = if l.w1.abs() > l.w2.abs() { l.w1 } else { l.w2 };
        let th_c = (DN / wfar).atan(); // D_n − w_far·tanθ = 0
        for f in [0.9, 0.95, 0.99] {
            for tx in [0.0, 1e-9, 1e-4, 2e-3, -5e-3] {
                let ty = f * th_c;
                let d = capacitance_dual(&l, DN, 1.0, tx, ty);
                if d.c.is_nan() {
                    continue;
                }
                let r = capacitance_quadrature(&l, DN, 1.0, tx, ty);
                assert!(rel(d.c, r.c) < 1e-11, "{} ({tx},{ty}) C", ch.name());
                assert!(rel_d(d.dc_dthy, r.dc_dthy, gs) < 1e-9, "{} ({tx},{ty}) dy", ch.name());
                assert!(rel_d(d.dc_dthx, r.dc_dthx, gs) < 1e-9, "{} ({tx},{ty}) dx", ch.name());
            }
        }
    }
}

#[test]
fn contact_and_bad_input_give_nan() {
    let l = geo().limits(Channel::Ch2A);
    let th_c = (DN / l.w2).atan();
    assert!(capacitance_dual(&l, DN, 1.0, 0.0, th_c * 1.0001).c.is_nan());
    assert!(capacitance_single(&l, DN, 1.0, th_c * 1.0001).0.is_nan());
    assert!(capacitance_single(&l, DN, 1.0, th_c * 0.999).0.is_finite());
    assert!(capacitance_dual(&l, -DN, 1.0, 0.0, 0.0).c.is_nan());
    assert!(capacitance_dual(&l, DN, 1.0, f64::NAN, 0.0).dc_dthy.is_nan());
    assert!(capacitance_single(&l, DN, 1.0, f64::NAN).1.is_nan());
    assert!(capacitance_quadrature(&l, DN, 1.0, 0.0, th_c * 1.0001).c.is_nan());
    // off-axis tilt shrinks the contact angle: |P| + |Q| < 1 is the exact criterion
    let tx = 0.004;
    for tyf in [0.95, 0.96, 0.97, 0.98] {
        let ty = th_c * tyf;
        let d = capacitance_dual(&l, DN, 1.0, tx, ty);
        let min_gap = (DN - l.w2 * ty.tan() + l.w3 * tx.tan()).min(DN - l.w2 * ty.tan() + l.w4 * tx.tan());
        assert_eq!(d.c.is_nan(), min_gap <= 0.0, "θY = {tyf}·θc: min gap {min_gap:e}");
    }
}
