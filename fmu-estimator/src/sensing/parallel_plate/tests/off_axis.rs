use super::*;

#[test]
fn off_axis_rejection_metric() {
    let s = [1.0, -2.0, 3.0, 0.5];
    assert_eq!(off_axis_rejection(&s, &s, 0.1), 1.0);
    // y_dual = 1.01·y_single → E/RMS = 0.01 → R = 1 − 0.01/0.5 = 0.98
    let d: Vec<f64> = s.iter().map(|v| 1.01 * v).collect();
    assert!((off_axis_rejection(&s, &d, 0.5) - 0.98).abs() < 1e-14);
    assert!(off_axis_rejection(&[], &[], 0.1).is_nan());
    assert!(off_axis_rejection(&[0.0, 0.0], &[1.0, 1.0], 0.1).is_nan());
}

/// One period of the SPEC §4.5 experiment; returns R_off as a fraction.
fn r_off(l: &Limits, ratio: f64, phase: f64) -> f64 {
    const N: usize = 4000;
    let amp = 0.003;
    let w = 2.0 * PI * 1700.0;
    let mut ys = vec![0.0; N];
    let mut yd = vec![0.0; N];
    for i in 0..N {
        let t = i as f64 / (N as f64 * 1700.0);
        let (thy, wy) = (amp * (w * t).sin(), amp * w * (w * t).cos());
        let (thx, wx) = (ratio * amp * (w * t + phase).sin(), ratio * amp * w * (w * t + phase).cos());
        let d = capacitance_dual(l, DN, 1.0, thx, thy);
        let (_, dcs) = capacitance_single(l, DN, 1.0, thy);
        yd[i] = ETA * (d.dc_dthx * wx + d.dc_dthy * wy);
        ys[i] = ETA * dcs * wy;
    }
    off_axis_rejection(&ys, &yd, ratio)
}

#[test]
fn off_axis_rejection_reproduces_spec_4_5() {
    let g = geo();
    let phases = [(0.0, "0"), (PI / 4.0, "π/4"), (PI / 2.0, "π/2"), (3.0 * PI / 4.0, "3π/4")];
    let ratios = [0.01, 0.10, 0.50];
    eprintln!("R_off [%], θY = 3 mrad·sin(2π·1700t), θX = ratio·3 mrad·sin(2π·1700t + φ), D_n = 19.2 µm");
    for &(ph, name) in &phases {
        for ch in Channel::ALL {
            let l = g.limits(ch);
            let r: Vec<f64> = ratios.iter().map(|&k| 100.0 * r_off(&l, k, ph)).collect();
            eprintln!("  φ = {name:>4}  {}:  1 %: {:.4}   10 %: {:.4}   50 %: {:.4}", ch.name(), r[0], r[1], r[2]);
            if matches!(ch, Channel::Ch1A | Channel::Ch2A) {
                assert!((r[1] - 99.98).abs() <= 0.03, "{} φ={name} 10 %: {}", ch.name(), r[1]);
                assert!((r[2] - 99.90).abs() <= 0.03, "{} φ={name} 50 %: {}", ch.name(), r[2]);
                assert!(r[0] > r[1] && r[1] > r[2]);
            } else {
                // inner channels reject less (SPEC §4.5: ≈ 99.97 % / 99.82 % at 10/50 %)
                let lo = g.limits(Channel::Ch1A);
                assert!(r[2] < 100.0 * r_off(&lo, 0.5, ph));
            }
        }
    }
    // mirror channels give identical numbers
    for &(ph, _) in &phases {
        let a = r_off(&g.limits(Channel::Ch1A), 0.1, ph);
        let b = r_off(&g.limits(Channel::Ch2A), 0.1, ph);
        assert!((a - b).abs() < 1e-9);
    }
    // readout amplitude for the record
    let l = g.limits(Channel::Ch1A);
    let (_, dc) = capacitance_single(&l, DN, 1.0, 0.0);
    eprintln!(
        "  (|y| peak at θ≈0 on 1A: η·C′·ω = {:.3e} V with C′ = {:.4e} F/rad, ω = {:.2} rad/s)",
        (ETA * dc * 0.003 * 2.0 * PI * 1700.0).abs(),
        dc,
        0.003 * 2.0 * PI * 1700.0
    );
}

#[test]
fn cut_off_in_angle_terms() {
    // where y = (|P|+|Q|)² = 1/2 falls for the default geometry (single axis), vs contact
    let g = geo();
    for ch in [Channel::Ch1A, Channel::Ch2B] {
        let l = g.limits(ch);
        let (dx, xc) = (l.w2 - l.w1, 0.5 * (l.w1 + l.w2));
        // P = a·Δx/(2(D_n − a x_c)) = ±1/√2 with a of the sign of x_c (closing the gap)
        let pc = SERIES_Y_MAX.sqrt();
        let a = xc.signum() * 2.0 * pc * DN / (dx + 2.0 * pc * xc.abs());
        let contact = DN / (xc + 0.5 * dx * xc.signum());
        let (th, thc) = (a.atan(), contact.atan());
        let dcn = DN - a * xc;
        assert!(((a * dx / (2.0 * dcn)).abs() - pc).abs() < 1e-12);
        eprintln!(
            "{}: series/closed cut-off at |θY| = {:.3} mrad, contact at {:.3} mrad ({:.1} %)",
            ch.name(),
            th.abs() * 1e3,
            thc.abs() * 1e3,
            100.0 * th / thc
        );
        assert!(th.abs() > 0.006);
    }
}
