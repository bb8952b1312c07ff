//! Tests of the `drive_source` FMU (`super` is the FMU's module).
use super::*;

fn source() -> DriveSource {
    let mut m = DriveSource::new(&Context { instance_name: "t".into(), resource_dir: None }).expect("new");
    for v in DriveSource::variables() {
        v.apply_start(&mut m);
    }
    m
}

#[test]
fn a_restored_source_is_checked_against_its_clock_and_waveform() {
    let mut m = source();
    m.amplitude = 1.2;
    m.initialize().expect("init");
    let fresh = m.clone();
    let h = 1.6e-6;
    for k in 0..100u64 {
        m.do_step(k as f64 * h, h, 1).expect("step");
    }
    let info = StateInfo { time: 100.0 * h, start: 0.0, error: false };
    m.clone().accept_state(&fresh, &info).expect("its own state");
    let refused = |f: &dyn Fn(&mut DriveSource), needle: &str| {
        let mut b = m.clone();
        f(&mut b);
        let e = b.accept_state(&fresh, &info).expect_err(needle);
        assert!(e.contains(needle), "{needle}: {e}");
    };
    refused(&|b| b.n += 1, "source time");
    refused(&|b| b.n = u64::MAX, "impossible");
    refused(&|b| b.u += 1e-9, "waveform");
    refused(&|b| b.knots.push((1.0, 2.0, 3.0)), "knots");
}

#[test]
fn a_schedule_of_many_knots_is_looked_up_in_log_time() {
    let mut m = source();
    m.waveform = 2;
    m.schedule = (0..100_000).map(|i| format!("{}:{}", i as f64 * 1e-3, 1000 + i % 7)).collect::<Vec<_>>().join(",");
    m.initialize().expect("init");
    // the binary search finds the segment the linear scan found
    for t in [0.0, 0.0005, 1.2345, 99.9985, 150.0] {
        let j = m.knots.iter().position(|k| k.0 > t).unwrap_or(m.knots.len());
        let (f, _) = m.schedule_at(t);
        let want = if j == m.knots.len() {
            m.knots[j - 1].1
        } else {
            let (a, b) = (m.knots[j - 1], m.knots[j]);
            a.1 + (b.1 - a.1) / (b.0 - a.0) * (t - a.0)
        };
        assert_eq!(f.to_bits(), want.to_bits(), "t = {t}");
    }
}

#[test]
fn sine_is_the_python_drive_bit_for_bit() {
    let mut m = source();
    m.amplitude = 1.2;
    m.frequency = 1700.0;
    m.initialize().expect("init");
    let h = 1.6e-6;
    let w = 2.0 * PI * 1700.0;
    assert_eq!((m.u, m.du), (0.0, 1.2 * w));
    for k in 0..1000u64 {
        m.do_step(k as f64 * h, h, 1).expect("step");
        let t = (k + 1) as f64 * h;
        assert_eq!(m.u.to_bits(), (1.2 * (w * t).sin()).to_bits());
        assert_eq!(m.du.to_bits(), (1.2 * w * (w * t).cos()).to_bits());
    }
}

#[test]
fn schedule_phase_is_the_integral_and_the_cut_holds() {
    let mut m = source();
    m.waveform = 2;
    m.amplitude = 30.0;
    m.offset = 30.0;
    m.schedule = "0:31750, 0.045:31150,0.065:31100".into();
    m.t_cut = 0.08;
    m.v_after = 23.76;
    m.initialize().expect("init");
    // the phase is 2π∫f: compare with a fine trapezoid sum, and f is continuous at knots
    let n = 200_000;
    let (mut integral, mut prev) = (0.0, m.schedule_at(0.0).0);
    for i in 1..=n {
        let t = 0.07 * i as f64 / n as f64;
        let f = m.schedule_at(t).0;
        integral += 0.5 * (f + prev) * 0.07 / n as f64;
        prev = f;
    }
    let phi = m.schedule_at(0.07).1;
    assert!((phi - 2.0 * PI * integral).abs() < 1e-6, "{phi} vs {}", 2.0 * PI * integral);
    assert!((m.schedule_at(0.045 - 1e-12).0 - 31150.0).abs() < 1e-6);
    assert_eq!(m.schedule_at(0.1).0, 31100.0);
    // du is the derivative of u (central difference)
    let t = 0.0371;
    let d = (m.eval(t + 1e-10).0 - m.eval(t - 1e-10).0) / 2e-10;
    assert!((d - m.eval(t).1).abs() < 1e-4 * m.eval(t).1.abs().max(1.0), "{d} vs {}", m.eval(t).1);
    assert_eq!(m.eval(0.08), (23.76, 0.0, 31100.0));
    assert!(m.eval(0.0799).0 != 23.76);
}

#[test]
fn time_counts_from_the_start_and_a_bad_schedule_is_refused() {
    let mut m = source();
    m.amplitude = 2.0;
    m.frequency = 1000.0;
    m.phase = 0.3;
    m.initialize().expect("init");
    assert_eq!(m.u, 2.0 * 0.3f64.sin());
    m.do_step(1e4, 1e-6, 1).expect("a late start is the waveform's origin");
    assert_eq!(m.u, 2.0 * (2.0 * PI * 1000.0 * 1e-6 + 0.3).sin());
    for bad in ["", "1:100,2:200", "0:100,0:200", "0:100,x:1", "0:-5", "0:100;1:200"] {
        let mut m = source();
        m.waveform = 2;
        m.schedule = bad.into();
        let e = m.initialize().expect_err(bad);
        assert!(e.contains("schedule"), "{bad}: {e}");
    }
}
