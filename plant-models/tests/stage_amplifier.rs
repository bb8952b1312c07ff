//! PiezoStagePlant's PZT drive amplifiers through the FMU layer (`fmu_export`'s Adapter, the
//! repository's MJCF as the resources):
//! - off (its defaults) the plant is bit for bit the one before the amplifier existed (a record
//!   written by that build, `data/piezo_stage_record.txt`), and the stage's held-drive path and its
//!   per-substep path agree bit for bit on an ideal amplifier's voltages;
//! - with a bandwidth f_b the steady-state mobility at 1700 Hz (tilt over command) turns by the
//!   lag's phase atan(f/f_b) and shrinks by its gain;
//! - the noise gives v_amp the rms amp_noise·sqrt(π f_b/2);
//! - states with the amplifiers on round-trip bit for bit; a forged amplifier and bad parameter
//!   values are refused, naming them.
use std::f64::consts::PI;
use std::path::PathBuf;

use fmu_export::fmi2::core::{st, Clock, CoreSnapshot};
use fmu_export::fmi2::model::{Adapter, Phase, Slave};
use fmu_export::vars::{value_reference, BaseType};
use fmu_export::{Context, Model};
use mems_core::amplifier::Amplifier;
use plant_models::fmus::PiezoStagePlant;
use plant_models::gyro::GyroParams;
use plant_models::stage::{Stage, StageConfig};

type M = PiezoStagePlant;

const OUTS: [&str; 9] = ["theta_x", "theta_y", "omega_x", "omega_y", "z", "v_z", "gyro_x", "gyro_y", "gyro_z"];

fn record_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests").join("data").join("piezo_stage_record.txt")
}

fn slave(reals: &[(&str, f64)], ints: &[(&str, i32)], bools: &[(&str, bool)]) -> Result<Box<dyn Slave>, String> {
    let ctx = Context { instance_name: "t".into(), resource_dir: Some(plant_models::repo_mjcf()) };
    let mut s = Adapter::<M>::create(&ctx)?;
    for (n, x) in reals {
        let (_, vr) = value_reference(M::variables(), n).ok_or(format!("no {n}"))?;
        s.set_real(Phase::Setup, &[vr], &[*x])?;
    }
    for (n, x) in ints {
        let (_, vr) = value_reference(M::variables(), n).ok_or(format!("no {n}"))?;
        s.set_integer(Phase::Setup, &[vr], &[*x])?;
    }
    for (n, x) in bools {
        let (_, vr) = value_reference(M::variables(), n).ok_or(format!("no {n}"))?;
        s.set_boolean(Phase::Setup, &[vr], &[*x as i32])?;
    }
    s.initialize()?;
    Ok(s)
}

fn real(s: &dyn Slave, n: &str) -> f64 {
    let (t, vr) = value_reference(M::variables(), n).expect("variable");
    assert_eq!(t, BaseType::Real);
    let mut y = [0.0];
    s.get_real(&[vr], &mut y).expect("get");
    y[0]
}

fn set(s: &mut dyn Slave, n: &str, x: f64) {
    let (_, vr) = value_reference(M::variables(), n).expect("variable");
    s.set_real(Phase::Running, &[vr], &[x]).expect("set");
}

/// The recorded runs: settings, then per step the inputs (three drives, one of them at times
/// -0.0, and the temperature), steps of three lengths (1.6 us, whole substeps; 1 us and 3.3 us,
/// a shortened last substep), every output as its bits after each step.
fn recorded_runs() -> Vec<Vec<[u64; 9]>> {
    type Setting = (Vec<(&'static str, f64)>, Vec<(&'static str, i32)>, Vec<(&'static str, bool)>);
    let settings: [Setting; 2] = [
        (vec![], vec![], vec![]),
        (
            vec![("stiffness_scale", 1.07), ("gyro_noise", 3e-3)],
            vec![("seed", 5), ("device_seed", 3)],
            vec![("offaxis_compensation", false)],
        ),
    ];
    let mut runs = Vec::new();
    for (reals, ints, bools) in settings {
        let mut s = slave(&reals, &ints, &bools).expect("init");
        let mut t = 0.0;
        let mut rows = Vec::new();
        for k in 0..600 {
            let h = [1.6e-6, 1e-6, 3.3e-6][k % 3];
            let w = 2.0 * std::f64::consts::PI * 1700.0;
            set(s.as_mut(), "u_tilt_y", 2.0 * (w * t).sin());
            set(s.as_mut(), "u_tilt_x", if k % 7 == 0 { -0.0 } else { 0.3 * (0.37 * w * t).cos() });
            set(s.as_mut(), "u_z", if k < 300 { 0.0 } else { -1.5 });
            set(s.as_mut(), "temperature", 22.9 + 1e-3 * k as f64);
            s.do_step(t, h, 1).expect("step");
            t += h;
            rows.push(OUTS.map(|o| real(s.as_ref(), o).to_bits()));
        }
        runs.push(rows);
    }
    runs
}

fn write_record(runs: &[Vec<[u64; 9]>]) -> String {
    let mut text = String::from("# PiezoStagePlant outputs (bits, hex) of tests/stage_amplifier.rs's recorded_runs\n");
    for (i, rows) in runs.iter().enumerate() {
        text.push_str(&format!("run {i}\n"));
        for r in rows {
            let line: Vec<String> = r.iter().map(|b| format!("{b:016x}")).collect();
            text.push_str(&line.join(" "));
            text.push('\n');
        }
    }
    text
}

/// Set `WRITE_STAGE_RECORD=1` to write the record (written by the build before the amplifier; again
/// when the stage moved from Euler at 1.6e-7 s to RK4 at 1.6e-6 s, and when it took its RK4 steps itself,
/// issue 17).
#[test]
fn the_plant_with_its_defaults_is_bit_for_bit_the_recorded_one() {
    let got = write_record(&recorded_runs());
    if std::env::var("WRITE_STAGE_RECORD").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(record_path().parent().expect("dir")).expect("mkdir");
        std::fs::write(record_path(), &got).expect("write record");
    }
    let want = std::fs::read_to_string(record_path()).expect("the record");
    if let Some((i, (a, b))) = got.lines().zip(want.lines()).enumerate().find(|(_, (a, b))| a != b) {
        panic!("line {i} of the record differs:\n got  {a}\n want {b}");
    }
    assert_eq!(got.lines().count(), want.lines().count());
}

#[test]
fn held_voltages_and_an_ideal_amplifiers_per_substep_voltages_give_the_same_stage() {
    // the two code paths of PiezoStagePlant::do_step: Stage::advance (held u, amplifier off) and
    // Stage::advance_with (the amplifier's voltage at every substep) on an ideal, noiseless one
    let gyro = GyroParams {
        rate: 7994.0,
        phase: 37e-6,
        sf: [1.0; 3],
        sf_tc: 0.0,
        cross: [[0.0; 3]; 3],
        bias: [0.0; 3],
        bias_tc: 0.0,
        noise: 1e-3,
        full_scale: 0.0,
        lsb: 0.0,
    };
    let cfg = StageConfig { timestep: None, compensation: true, stiffness_scale: 1.0, gyro, seed: 3, device_seed: 0 };
    let mut held = Stage::load(&plant_models::repo_mjcf().join("piezo_stage"), cfg, 0.0).expect("loads");
    let mut per_substep = held.clone();
    let mut amps = [0, 1, 2].map(|c| Amplifier::new(0.0, 0.0, 10 + c, 0.0).expect("amp"));
    let mut t = 0.0f64;
    for k in 0..400 {
        let h = [1.6e-6, 1e-6, 3.3e-6][k % 3];
        let u = [0.3 * (1e4 * t).cos() + 0.1, 2.0 * (1.07e4 * t).sin() + 0.5, if k < 200 { 0.25 } else { -1.5 }];
        held.advance(t, h, u, 22.9).expect("held");
        let segs = [0, 1, 2].map(|c| amps[c].begin(u[c], 0.0, h));
        per_substep.advance_with(t, h, 22.9, |s| segs.map(|g| g.at(s))).expect("per substep");
        for (a, g) in amps.iter_mut().zip(&segs) {
            a.finish(g, h);
        }
        t += h;
        for i in 0..6 {
            assert_eq!(held.q(i).to_bits(), per_substep.q(i).to_bits(), "step {k}, q{i}");
            assert_eq!(held.v(i).to_bits(), per_substep.v(i).to_bits(), "step {k}, v{i}");
        }
        assert_eq!(held.gyro.output.map(f64::to_bits), per_substep.gyro.output.map(f64::to_bits), "step {k}");
    }
}

/// Least-squares fit of `y = A cos(wt) + B sin(wt) + C` over the samples: the complex amplitude
/// A − jB (`y = Re(Z e^{jwt})`) as (re, im).
fn phasor(t: &[f64], y: &[f64], w: f64) -> (f64, f64) {
    let mut n = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    for (&tk, &yk) in t.iter().zip(y) {
        let b = [(w * tk).cos(), (w * tk).sin(), 1.0];
        for i in 0..3 {
            r[i] += b[i] * yk;
            for j in 0..3 {
                n[i][j] += b[i] * b[j];
            }
        }
    }
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&n);
    let solve = |col: usize| {
        let mut m = n;
        for i in 0..3 {
            m[i][col] = r[i];
        }
        det(&m) / d
    };
    (solve(0), -solve(1))
}

/// The MJCF's timestep (RK4): one step per communication step.
const DT: f64 = 1.6e-6;
const F_DRIVE: f64 = 1700.0;

/// theta_y's phasor in steady state for the command u_tilt_y = sin(2π·1700 t) (ramped in over
/// 10 ms by a raised cosine), held over steps of 1.6 us; fitted over the last 20 ms of 150
/// (34 periods), when the start transient (time constant 1/(ζ ω_n) = 18.6 ms) has fallen to
/// about 1e-3 of the forced response.
fn tilt_phasor(bandwidth: f64) -> (f64, f64) {
    let h = 1.6e-6;
    let (n, ramp, fit) = (93_750, 6_250, 12_500);
    let mut s = slave(&[("amp_bandwidth", bandwidth), ("timestep", DT)], &[], &[]).expect("init");
    let w = 2.0 * PI * F_DRIVE;
    let (mut ts, mut ys) = (Vec::with_capacity(fit), Vec::with_capacity(fit));
    for k in 0..n {
        let t = k as f64 * h;
        let env = 0.5 * (1.0 - (PI * (k.min(ramp) as f64) / ramp as f64).cos());
        set(s.as_mut(), "u_tilt_y", env * (w * t).sin());
        s.do_step(t, h, 1).expect("step");
        if k >= n - fit {
            ts.push(t + h);
            ys.push(real(s.as_ref(), "theta_y"));
        }
    }
    phasor(&ts, &ys, w)
}

#[test]
fn a_bandwidth_turns_the_1700_hz_mobility_by_the_lags_phase() {
    // The stage and the amplifier are linear and time-invariant, so the mobility with the
    // amplifier is the ideal one times the amplifier's response L = 1/(1 + j f/f_b): MuJoCo's RK4
    // evaluates the legs' forces at every stage from the amplifier's continuous output (its
    // closed form within the step), so nothing is held over a step. (With Euler at 1.6e-7 s the
    // output was held over each substep, a further sinc(ω dt/2)·e^{-jω dt/2}: 0.049 deg; that
    // term is gone, and the prediction below holds without it.) What is left of the start transient in
    // the fit window (~1e-3 of the forced response, see tilt_phasor) leaks into the fitted
    // phasor, but passes through the amplifier like the forced response (at 1714.5 Hz instead of
    // 1700 Hz: L differs by 6e-4 rad between the two), so it cancels in the ratio to 6e-4 of
    // itself: ~1e-6 rad. (With a 60 ms run, the transient at 0.1, this was 0.004 deg.) The
    // tolerances, 5e-4 deg (9e-6 rad) and 1e-5 relative, are far below the lag (3.9 deg and
    // 0.23 % at 25 kHz) and above what the fit leaves.
    let ideal = tilt_phasor(0.0);
    let mag0 = ideal.0.hypot(ideal.1);
    println!("ideal mobility at 1700 Hz: {:.6e} rad/V, phase {:.4} deg", mag0, ideal.1.atan2(ideal.0).to_degrees());
    for fb in [25e3, 5e3] {
        let lag = tilt_phasor(fb);
        // ratio lag / ideal
        let re = (lag.0 * ideal.0 + lag.1 * ideal.1) / (mag0 * mag0);
        let im = (lag.1 * ideal.0 - lag.0 * ideal.1) / (mag0 * mag0);
        let phase = -im.atan2(re).to_degrees();
        let gain = re.hypot(im);
        let want_phase = (F_DRIVE / fb).atan().to_degrees();
        let want_gain = 1.0 / (1.0 + (F_DRIVE / fb).powi(2)).sqrt();
        println!(
            "f_b {fb:.0} Hz: phase lag {phase:.5} deg (predicted atan(f/f_b) {want_phase:.5}), gain {gain:.7} (predicted {want_gain:.7})"
        );
        assert!((phase - want_phase).abs() < 5e-4, "f_b {fb}: lag {phase} deg, predicted {want_phase}");
        assert!((gain / want_gain - 1.0).abs() < 1e-5, "f_b {fb}: gain {gain}, predicted {want_gain}");
    }
}

#[test]
fn the_noise_gives_v_amp_the_rms_of_the_density_the_lag_band_limits() {
    // u = 0: v_amp is the noise alone. Per step the input sample has sigma = d sqrt(1/(2h)); behind
    // the lag, sampled at the steps' ends, x_{k+1} = a x_k + (1 - a) n_k (a = e^{-h/tau}), whose
    // variance sigma^2 (1 - a)/(1 + a) tends to d^2 pi f_b / 2 for h << tau (here h/tau = 0.25:
    // 0.27 % below). The estimate of N = 100 000 correlated samples scatters by
    // sqrt(2 (1 + a^2) / (1 - a^2) / N) / 2 = 0.45 % in rms: the tolerance, 2 %, is over four of
    // those plus the 0.27 %.
    let (h, fb, d, n) = (1.6e-6, 25e3, 1e-5, 100_000);
    let mut s = slave(&[("amp_bandwidth", fb), ("amp_noise", d)], &[("seed", 4)], &[]).expect("init");
    let (mut sum, mut sum_dv, mut moved) = (0.0, 0.0, 0.0f64);
    for k in 0..(n + 1000) {
        s.do_step(k as f64 * h, h, 1).expect("step");
        if k >= 1000 {
            sum += real(s.as_ref(), "v_amp").powi(2);
            sum_dv += real(s.as_ref(), "dv_amp").powi(2);
            moved = moved.max(real(s.as_ref(), "theta_y").abs());
        }
    }
    let rms = (sum / n as f64).sqrt();
    let want = d * (PI * fb / 2.0).sqrt();
    let tau = 1.0 / (2.0 * PI * fb);
    let a = (-h / tau).exp();
    let exact = d * (0.5 / h).sqrt() * ((1.0 - a) / (1.0 + a)).sqrt();
    println!(
        "v_amp rms {:.4} mV, predicted amp_noise sqrt(pi f_b / 2) = {:.4} mV (ratio {:.4}); of the held samples behind \
         the exact lag {:.4} mV (ratio {:.4}); dv_amp rms {:.4} V/s; theta_y moved up to {moved:.2e} rad",
        rms * 1e3,
        want * 1e3,
        rms / want,
        exact * 1e3,
        rms / exact,
        (sum_dv / n as f64).sqrt()
    );
    assert!((rms / want - 1.0).abs() < 0.02, "{rms} vs {want}");
    assert!(moved > 0.0, "the legs get the noise");
    // ideal with noise: the held sample itself, sigma = d sqrt(1/(2h)), and no rate
    let mut s = slave(&[("amp_noise", d)], &[("seed", 4)], &[]).expect("init");
    let mut sum = 0.0;
    for k in 0..20_000 {
        s.do_step(k as f64 * h, h, 1).expect("step");
        sum += real(s.as_ref(), "v_amp").powi(2);
        assert_eq!(real(s.as_ref(), "dv_amp"), 0.0);
    }
    let rms = (sum / 20_000.0).sqrt();
    assert!((rms / (d * (0.5 / h).sqrt()) - 1.0).abs() < 0.03, "ideal with noise: {rms}");
}

fn running(reals: &[(&str, f64)], h: f64, steps: u64) -> (Box<dyn Slave>, CoreSnapshot) {
    let mut s = slave(reals, &[("seed", 9)], &[]).expect("init");
    let mut clock = Clock::new(0.0);
    for k in 0..steps {
        set(s.as_mut(), "u_tilt_y", (1e4 * k as f64 * h).sin());
        set(s.as_mut(), "u_tilt_x", 0.2);
        s.do_step(clock.now(), h, 1).expect("step");
        clock.advance(h);
    }
    (s, CoreSnapshot { state: st::STEP_COMPLETE, clock, dirty: false, stop_time: None })
}

const AMP_ON: [(&str, f64); 2] = [("amp_bandwidth", 25_123.0), ("amp_noise", 2e-5)];

#[test]
fn states_with_the_amplifiers_on_round_trip_bit_for_bit() {
    let h = 1.6e-6;
    let (mut a, core) = running(&AMP_ON, h, 300);
    // through bytes into a fresh instance
    let bytes = a.encode(a.save().as_ref(), &core).expect("encode");
    let (_, m) = a.decode(&bytes).expect("its own state");
    let (mut b, _) = running(&AMP_ON, h, 0);
    assert!(b.restore(m.as_ref()));
    // and in memory (fmi2GetFMUstate / fmi2SetFMUstate) after a detour
    let saved = a.save();
    let mut outs_a = Vec::new();
    let step = |s: &mut Box<dyn Slave>, k: u64| {
        let t = core.clock.now() + k as f64 * h;
        set(s.as_mut(), "u_tilt_y", (1e4 * t).sin());
        s.do_step(t, h, 1).expect("step");
        OUTS.iter().chain(&["v_amp", "dv_amp"]).map(|o| real(s.as_ref(), o).to_bits()).collect::<Vec<_>>()
    };
    for k in 0..300 {
        outs_a.push(step(&mut a, k));
    }
    for (k, want) in outs_a.iter().enumerate() {
        assert_eq!(&step(&mut b, k as u64), want, "restored from bytes, step {k}");
    }
    assert!(a.restore(saved.as_ref()));
    for (k, want) in outs_a.iter().enumerate() {
        assert_eq!(&step(&mut a, k as u64), want, "restored in memory, step {k}");
    }
    // the noise and the lag were on: v_amp is not the command
    assert!(outs_a.iter().any(|o| f64::from_bits(o[9]) != 0.0 && f64::from_bits(o[10]) != 0.0));
}

#[test]
fn a_forged_amplifier_is_refused_naming_it() {
    let (a, core) = running(&AMP_ON, 1.6e-6, 20);
    let bytes = a.encode(a.save().as_ref(), &core).expect("encode");
    // the parameter comes first, then the three amplifiers' copies of it: change the second's
    let pat = 25_123.0f64.to_le_bytes();
    let at: Vec<usize> = (0..bytes.len() - 8).filter(|&i| bytes[i..i + 8] == pat).collect();
    assert_eq!(at.len(), 4, "the parameter and three amplifiers");
    let mut forged = bytes.clone();
    forged[at[2]..at[2] + 8].copy_from_slice(&26_000.0f64.to_le_bytes());
    let Err(e) = a.decode(&forged) else { panic!("a forged bandwidth was accepted") };
    assert!(e.contains("u_tilt_y") && e.contains("amp_bandwidth"), "{e}");
}

#[test]
fn bad_amplifier_parameters_are_refused_naming_them() {
    for (name, x) in [("amp_bandwidth", -1.0), ("amp_noise", -2e-6), ("amp_bandwidth", 2e9)] {
        let e = slave(&[(name, x)], &[], &[]).err().expect("refused");
        assert!(e.contains(name) && e.contains(&format!("{x:e}")), "{e}");
    }
    for (name, x) in [("amp_bandwidth", f64::NAN), ("amp_noise", f64::INFINITY), ("amp_noise", f64::NEG_INFINITY)] {
        let e = slave(&[(name, x)], &[], &[]).err().expect("refused");
        assert!(e.contains(name) && e.contains(&format!("{x}")), "{e}");
    }
}

#[test]
fn with_the_amplifiers_ideal_v_amp_is_the_held_command_and_its_rate_zero() {
    let (mut s, _) = running(&[], 1.6e-6, 0);
    set(s.as_mut(), "u_tilt_y", 1.25);
    s.calculate().expect("calc");
    assert_eq!((real(s.as_ref(), "v_amp"), real(s.as_ref(), "dv_amp")), (1.25, 0.0));
    // a lag settled at its initial command, then a 1 V step: 1 - e^{-t/tau} and e^{-t/tau}/tau
    let (fb, h) = (25e3, 1.6e-6);
    let tau = 1.0 / (2.0 * PI * fb);
    let mut s = slave(&[("amp_bandwidth", fb)], &[], &[]).expect("init");
    assert_eq!((real(s.as_ref(), "v_amp"), real(s.as_ref(), "dv_amp")), (0.0, 0.0));
    set(s.as_mut(), "u_tilt_y", 1.0);
    s.calculate().expect("calc");
    assert_eq!(real(s.as_ref(), "v_amp"), 0.0);
    assert!((real(s.as_ref(), "dv_amp") - 1.0 / tau).abs() < 1e-9 / tau);
    for k in 1..20 {
        s.do_step((k - 1) as f64 * h, h, 1).expect("step");
        let e = (-(k as f64) * h / tau).exp();
        assert!((real(s.as_ref(), "v_amp") - (1.0 - e)).abs() < 1e-12);
        assert!((real(s.as_ref(), "dv_amp") - e / tau).abs() < 1e-9 / tau);
    }
}
