//! The plants' integration converges at their MJCF timesteps: each plant at its default timestep
//! against a reference ten times finer (the same integrator, the same communication points),
//! ring-down frequency and decay rate, forced response amplitude and phase, within 1e-4
//! relative (phases within 1e-4 rad). This is the test that chose the MJCF timesteps (RK4,
//! the custom forcing evaluated at every stage by MuJoCo's passive-force callback): a timestep
//! that fails it is too coarse for the physics. The figures are printed (`--nocapture`).
//!
//! It also checks the path the RK4 timesteps replaced — semi-implicit Euler at the old, fine
//! timesteps (1.6e-7 s, 2e-7 s, 1e-8 s) — against the same reference: the new default is at
//! least as accurate as the old one was.
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use plant_models::gyro::GyroParams;
use plant_models::scanner::{Scanner, ScannerConfig};
use plant_models::stage::{Stage, StageConfig};

const TOL: f64 = 1e-4;

fn mjcf(device: &str) -> PathBuf {
    plant_models::repo_mjcf().join(device)
}

/// The device folder with its integrator and timestep replaced (the path the RK4 defaults
/// replaced).
fn euler_device(device: &str, timestep: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("plant-models-conv-{}-{device}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let name = format!("{device}.xml");
    for f in ["scene.xml", name.as_str()] {
        let mut text = std::fs::read_to_string(mjcf(device).join(f)).expect("read MJCF");
        if f == name {
            let i = text.find("<option timestep=\"").expect("an <option timestep>");
            let j = i + text[i..].find("gravity").expect("option attributes");
            text.replace_range(i..j, &format!("<option timestep=\"{timestep}\" integrator=\"Euler\" "));
        }
        std::fs::write(dir.join(f), text).expect("write MJCF");
    }
    dir
}

/// Frequency [Hz] from the upward zero crossings (linear interpolation between samples) and
/// decay rate σ [1/s] from a least-squares line through the log of the half-period peaks
/// (parabolic interpolation of |x| around each sample maximum).
fn ringdown(dt: f64, x: &[f64]) -> (f64, f64) {
    let mut ups = Vec::new();
    for k in 1..x.len() {
        if x[k - 1] < 0.0 && x[k] >= 0.0 {
            ups.push((k - 1) as f64 * dt + dt * x[k - 1] / (x[k - 1] - x[k]));
        }
    }
    assert!(ups.len() > 20, "only {} periods", ups.len());
    let f = (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0]);
    let mut pts = Vec::new();
    for k in 1..x.len() - 1 {
        let (a, b, c) = (x[k - 1].abs(), x[k].abs(), x[k + 1].abs());
        if b > a && b >= c && x[k - 1].signum() == x[k].signum() && x[k + 1].signum() == x[k].signum() {
            let den = a - 2.0 * b + c;
            let s = if den != 0.0 { 0.5 * (a - c) / den } else { 0.0 };
            let peak = b - 0.25 * (a - c) * s;
            pts.push(((k as f64 + s) * dt, peak.ln()));
        }
    }
    let n = pts.len() as f64;
    let (mt, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxy: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mt) * (p.0 - mt)).sum();
    (f, -sxy / sxx)
}

/// Amplitude and phase [rad] of the component at `f` of samples `x` taken every `dt` from time
/// `t0` (the window should hold whole periods).
fn lockin(t0: f64, dt: f64, f: f64, x: &[f64]) -> (f64, f64) {
    let (mut c, mut s) = (0.0, 0.0);
    for (k, &v) in x.iter().enumerate() {
        let ph = 2.0 * PI * f * (t0 + k as f64 * dt);
        c += v * ph.cos();
        s += v * ph.sin();
    }
    let n = x.len() as f64;
    let (c, s) = (2.0 * c / n, 2.0 * s / n);
    ((c * c + s * s).sqrt(), s.atan2(c))
}

fn check(what: &str, got: f64, reference: f64, tol: f64) -> f64 {
    let e = (got / reference - 1.0).abs();
    println!("{what}: {got:.10e} vs reference {reference:.10e}: {e:.2e} relative");
    assert!(e <= tol, "{what}: {got:e} vs the finer reference {reference:e}: {e:e} > {tol:e}");
    e
}

fn check_phase(what: &str, got: f64, reference: f64) {
    let d = (got - reference + PI).rem_euclid(2.0 * PI) - PI;
    println!("{what}: {got:.8} vs reference {reference:.8} rad: {:.2e} rad", d.abs());
    assert!(d.abs() <= TOL, "{what}: {got} vs {reference} rad");
}

fn scanner_cfg(timestep: Option<f64>, theta0: f64) -> ScannerConfig {
    ScannerConfig {
        timestep,
        theta_start: theta0,
        omega_start: 0.0,
        v_bias: 10.0,
        v_carrier: 0.0,
        t_noise: 0.0,
        seed: 1,
        device_seed: 0,
    }
}

/// θ every `h` from a scanner in `dir` with drive `v(t)` (first-order hold per step).
fn scanner_run(dir: &Path, timestep: Option<f64>, theta0: f64, h: f64, n: usize, v: impl Fn(f64) -> f64) -> Vec<f64> {
    let mut s = Scanner::load(dir, scanner_cfg(timestep, theta0)).expect("loads");
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * h;
        let (v0, v1) = (v(t), v(t + h));
        s.advance(t, h, v0, (v1 - v0) / h).expect("steps");
        out.push(s.theta());
    }
    out
}

/// One scanner: ring-down (drive off) and a parametric drive at twice the mode (the cases'
/// excitation: the symmetric comb's torque is proportional to θ), at the MJCF timestep and ten
/// times finer. `periods` of the mode each.
fn scanner_converges(device: &str, v_amp: f64, periods: f64, theta0: f64) {
    let dir = mjcf(device);
    let probe = Scanner::load(&dir, scanner_cfg(None, theta0)).expect("loads");
    let dt = probe.timestep();
    let (wn, _) = probe.dev.modal();
    let fmode = wn / (2.0 * PI);
    let n = (periods / (fmode * dt)).round() as usize;
    println!("{device}: timestep {dt:e} s, omega*dt {:.4}, {n} steps", wn * dt);
    let off = |_: f64| 0.0;
    let (f, sigma) = ringdown(dt, &scanner_run(&dir, None, theta0, dt, n, off));
    let (fr, sr) = ringdown(dt, &scanner_run(&dir, Some(dt / 10.0), theta0, dt, n, off));
    check(&format!("{device} ring-down frequency"), f, fr, TOL);
    check(&format!("{device} ring-down decay rate"), sigma, sr, TOL);
    // parametric drive: V = v_amp·sin(2π f_v t) puts the torque's modulation at 2 f_v; f_v
    // the measured ring-down frequency, so the mode is pumped at its parametric resonance
    let fv = fr;
    let drive = move |t: f64| v_amp * (2.0 * PI * fv * t).sin();
    let x = scanner_run(&dir, None, theta0, dt, n, drive);
    let xr = scanner_run(&dir, Some(dt / 10.0), theta0, dt, n, drive);
    let w = ((20.0 / (fv * dt)).round() as usize).min(n / 2);
    let t0 = (n - w) as f64 * dt;
    let (a, p) = lockin(t0, dt, fv, &x[n - w..]);
    let (ar, pr) = lockin(t0, dt, fv, &xr[n - w..]);
    let (a0, _) = lockin(t0, dt, fv, &scanner_run(&dir, None, theta0, dt, n, off)[n - w..]);
    assert!((a / a0 - 1.0).abs() > 0.01, "{device}: the drive does not act ({a:e} vs {a0:e} undriven)");
    check(&format!("{device} driven amplitude"), a, ar, TOL);
    check_phase(&format!("{device} driven phase"), p, pr);
}

#[test]
fn scanner_ch4_converges_at_its_timestep() {
    scanner_converges("scanner_ch4", 30.0, 120.0, 0.01);
}

#[test]
fn scanner_ch5_converges_at_its_timestep() {
    scanner_converges("scanner_ch5", 60.0, 120.0, 0.01);
}

fn gyro() -> GyroParams {
    GyroParams {
        rate: 7994.0,
        phase: 37e-6,
        sf: [1.0, 1.0, 1.0],
        sf_tc: 0.0,
        cross: [[0.0; 3]; 3],
        bias: [0.0; 3],
        bias_tc: 0.0,
        noise: 0.0,
        full_scale: 0.0,
        lsb: 0.0,
    }
}

/// (ry every `h`, the gyro's Y samples) of the stage in `dir` driven by `u_y(t)` held per step.
fn stage_run(
    dir: &Path,
    timestep: Option<f64>,
    h: f64,
    n: usize,
    u: impl Fn(f64) -> f64,
    ry0: f64,
) -> (Vec<f64>, Vec<f64>) {
    let cfg = StageConfig { timestep, compensation: true, stiffness_scale: 1.0, gyro: gyro(), seed: 1, device_seed: 0 };
    let mut s = Stage::load(dir, cfg, 0.0).expect("loads");
    if ry0 != 0.0 {
        // a ring-down from rest at ry0: one held step of a large torque, then the drive off,
        // would also do; setting the state is exact
        s.set_initial(&[(4, ry0)]).expect("initial state");
    }
    let mut ry = Vec::with_capacity(n);
    let mut gy = Vec::new();
    for k in 0..n {
        let t = k as f64 * h;
        let before = s.gyro.samples();
        s.advance(t, h, [0.0, u(t), 0.0], 22.9).expect("steps");
        ry.push(s.q(4));
        if s.gyro.samples() > before {
            gy.push(s.gyro.output[1]);
        }
    }
    (ry, gy)
}

#[test]
fn piezo_stage_converges_at_its_timestep() {
    let dir = mjcf("piezo_stage");
    let cfg =
        StageConfig { timestep: None, compensation: true, stiffness_scale: 1.0, gyro: gyro(), seed: 1, device_seed: 0 };
    let probe = Stage::load(&dir, cfg, 0.0).expect("loads");
    let dt = probe.timestep();
    let modes = probe.dev.modes();
    let wmax = modes.iter().map(|m| m.0).fold(0.0, f64::max);
    let f_ry = modes[4].0 / (2.0 * PI);
    println!("piezo_stage: timestep {dt:e} s, omega_max*dt {:.4}", wmax * dt);
    // ring-down of the main tilt mode, 100 periods
    let n = (100.0 / (f_ry * dt)).round() as usize;
    let (x, _) = stage_run(&dir, None, dt, n, |_| 0.0, 1e-3);
    let (xr, _) = stage_run(&dir, Some(dt / 10.0), dt, n, |_| 0.0, 1e-3);
    let (f, sigma) = ringdown(dt, &x);
    let (fr, sr) = ringdown(dt, &xr);
    check("piezo_stage ry ring-down frequency", f, fr, TOL);
    check("piezo_stage ry ring-down decay rate", sigma, sr, TOL);
    // forced at case A's 1700 Hz (whole periods at the estimator's 625 kHz: 1700 Hz · 1.6 µs),
    // 40 ms; amplitude and phase of ry and of the gyro's Y samples over the last 10 ms
    let fd = 1700.0;
    let u = move |t: f64| (2.0 * PI * fd * t).sin();
    let n = (0.04 / dt).round() as usize;
    let (x, g) = stage_run(&dir, None, dt, n, u, 0.0);
    let (xr, gr) = stage_run(&dir, Some(dt / 10.0), dt, n, u, 0.0);
    let w = (0.01 / dt).round() as usize;
    let t0 = (n - w) as f64 * dt;
    let (a, p) = lockin(t0, dt, fd, &x[n - w..]);
    let (ar, pr) = lockin(t0, dt, fd, &xr[n - w..]);
    check("piezo_stage forced ry amplitude", a, ar, TOL);
    check_phase("piezo_stage forced ry phase", p, pr);
    // the gyro: samples at its own clock, the true rate interpolated between MuJoCo steps
    assert_eq!(g.len(), gr.len());
    let rate = 7994.0;
    let m = (0.01 * rate) as usize;
    let k0 = g.len() - m;
    let tg0 = 37e-6 + k0 as f64 / rate;
    let (ga, gp) = lockin(tg0, 1.0 / rate, fd, &g[k0..]);
    let (gra, grp) = lockin(tg0, 1.0 / rate, fd, &gr[k0..]);
    check("piezo_stage gyro amplitude at 1700 Hz", ga, gra, 1e-6);
    check_phase("piezo_stage gyro phase at 1700 Hz", gp, grp);
}

/// The semi-implicit Euler path at the old timesteps, against the same fine references: the
/// RK4 defaults are at least as accurate as what they replaced (printed for the record).
#[test]
fn the_replaced_euler_path_is_no_more_accurate() {
    for (device, old, theta0) in [("scanner_ch4", "2e-7", 0.01), ("scanner_ch5", "1e-8", 0.01)] {
        let rk4 = mjcf(device);
        let euler = euler_device(device, old);
        let probe = Scanner::load(&rk4, scanner_cfg(None, theta0)).expect("loads");
        let dt = probe.timestep();
        let fmode = probe.dev.modal().0 / (2.0 * PI);
        let n = (60.0 / (fmode * dt)).round() as usize;
        let (f_new, s_new) = ringdown(dt, &scanner_run(&rk4, None, theta0, dt, n, |_| 0.0));
        let (f_old, s_old) = ringdown(dt, &scanner_run(&euler, None, theta0, dt, n, |_| 0.0));
        let (f_ref, s_ref) = ringdown(dt, &scanner_run(&rk4, Some(dt / 10.0), theta0, dt, n, |_| 0.0));
        let e = |a: f64, b: f64| (a / b - 1.0).abs();
        println!(
            "{device}: frequency error RK4 {:.2e} vs Euler({old}) {:.2e}; decay error RK4 {:.2e} vs Euler {:.2e}",
            e(f_new, f_ref),
            e(f_old, f_ref),
            e(s_new, s_ref),
            e(s_old, s_ref)
        );
        assert!(
            e(f_new, f_ref) <= e(f_old, f_ref).max(TOL / 10.0) && e(s_new, s_ref) <= e(s_old, s_ref).max(TOL / 10.0)
        );
        let _ = std::fs::remove_dir_all(&euler);
    }
}

/// The scanners' own RK4 steps (a linear oscillator, as MuJoCo reports the hinge) against
/// `mj_step` with the forcing from the passive-force callback: the same trajectory to rounding,
/// with the thermal torque on (the same noise samples), through a drive at the case's rate.
#[test]
fn the_scanners_own_rk4_is_mujocos() {
    for (device, h, fv, n) in [("scanner_ch4", 2e-6, 1290.0, 20_000), ("scanner_ch5", 1e-7, 31_600.0, 40_000)] {
        let dir = mjcf(device);
        let mut cfg = scanner_cfg(None, 0.01);
        cfg.t_noise = 300.0;
        let mut fast = Scanner::load(&dir, cfg).expect("loads");
        let mut slow = Scanner::load(&dir, cfg).expect("loads");
        assert!(fast.steps_itself(), "{device}: MuJoCo should report a linear oscillator");
        slow.use_mj_step();
        let mut worst: f64 = 0.0;
        let mut amp: f64 = 0.0;
        for k in 0..n {
            let t = k as f64 * h;
            let v = |t: f64| 30.0 + 30.0 * (2.0 * PI * fv * t).sin();
            let (v0, v1) = (v(t), v(t + h));
            fast.advance(t, h, v0, (v1 - v0) / h).expect("steps");
            slow.advance(t, h, v0, (v1 - v0) / h).expect("steps");
            worst = worst.max((fast.theta() - slow.theta()).abs());
            amp = amp.max(slow.theta().abs());
            assert_eq!(fast.sim().time().to_bits(), slow.sim().time().to_bits());
        }
        println!("{device}: own RK4 vs mj_step over {n} steps: max |dtheta| {worst:.3e} rad of {amp:.3e}");
        assert!(worst <= 1e-12 * amp, "{device}: {worst:e} of {amp:e}");
    }
}

/// The stage reads the gyro's true rate at the end of a step from MuJoCo's kinematics alone
/// (`Sim::site_rate`): the same bits as the gyro sensor after a full `mj_forward`.
#[test]
fn the_end_of_step_rate_is_the_gyro_sensors() {
    let cfg = StageConfig {
        timestep: None,
        compensation: false,
        stiffness_scale: 1.0,
        gyro: gyro(),
        seed: 1,
        device_seed: 0,
    };
    let mut s = Stage::load(&mjcf("piezo_stage"), cfg, 0.0).expect("loads");
    let h = 1.6e-6;
    for k in 0..2000 {
        let t = k as f64 * h;
        s.advance(t, h, [0.3 * (5000.0 * t).cos(), (2.0 * PI * 1700.0 * t).sin(), 0.2], 22.9).expect("steps");
    }
    let fast = s.true_rate().expect("kinematics");
    let mut sim = s.sim().clone();
    sim.forward().expect("forward");
    let adr = sim.sensor("imu_gyro", 3).expect("sensor");
    let full = [0, 1, 2].map(|i| sim.sensordata(adr + i));
    assert!(full.iter().any(|w| w.abs() > 1e-3), "the stage should be moving: {full:?}");
    assert_eq!(fast.map(f64::to_bits), full.map(f64::to_bits), "{fast:?} vs {full:?}");
}

/// The stage's own RK4 steps against `mj_step`'s RK4 with the forcing from the passive-force
/// callback: each stage's acceleration from MuJoCo's functions (mass matrix, bias and passive
/// forces: `advance_own`), and from the rigid body's closed form (`advance_rigid`, the default:
/// MuJoCo's dynamics checked at load). Both tilt axes and the vertical driven at once (so the
/// gyroscopic coupling acts), a fabricated device, 20 ms through `advance_with` (the forces at
/// every stage's time): the trajectories and the gyro's samples agree to rounding (1e-12 of
/// their amplitudes).
#[test]
fn the_stages_own_rk4_is_mujocos() {
    let cfg = StageConfig {
        timestep: None,
        compensation: false,
        stiffness_scale: 1.02,
        gyro: gyro(),
        seed: 1,
        device_seed: 3,
    };
    let dir = mjcf("piezo_stage");
    let mut closed = Stage::load(&dir, cfg, 0.0).expect("loads");
    assert!(closed.closed_form(), "MuJoCo's dynamics of the stage should be the rigid body's closed form");
    let mut fast = Stage::load(&dir, cfg, 0.0).expect("loads");
    fast.use_mujoco_dynamics();
    assert!(
        fast.steps_itself() && !fast.closed_form(),
        "the stage MJCF is an unconstrained chain of slides and hinges"
    );
    let mut slow = Stage::load(&dir, cfg, 0.0).expect("loads");
    slow.use_mj_step();
    let h = 1.6e-6;
    let (mut worst, mut cworst, mut amp) = ([0.0f64; 6], [0.0f64; 6], [0.0f64; 6]);
    let (mut gworst, mut cgworst, mut gamp) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..12_500 {
        let t = k as f64 * h;
        let u = move |s: f64| {
            let t = t + s;
            [
                3.0 * (2.0 * PI * 1716.0 * t).sin(),
                3.0 * (2.0 * PI * 1714.5 * t).cos(),
                2.0 * (2.0 * PI * 1002.0 * t).sin(),
            ]
        };
        closed.advance_with(t, h, 22.9, u).expect("steps");
        fast.advance_with(t, h, 22.9, u).expect("steps");
        slow.advance_with(t, h, 22.9, u).expect("steps");
        for j in 0..6 {
            worst[j] = worst[j].max((fast.q(j) - slow.q(j)).abs());
            cworst[j] = cworst[j].max((closed.q(j) - slow.q(j)).abs());
            amp[j] = amp[j].max(slow.q(j).abs());
        }
        for a in 0..3 {
            gworst = gworst.max((fast.gyro.output[a] - slow.gyro.output[a]).abs());
            cgworst = cgworst.max((closed.gyro.output[a] - slow.gyro.output[a]).abs());
            gamp = gamp.max(slow.gyro.output[a].abs());
        }
        assert_eq!(fast.sim().time().to_bits(), slow.sim().time().to_bits());
        assert_eq!(closed.sim().time().to_bits(), slow.sim().time().to_bits());
    }
    let e = |x: [f64; 6]| x.map(|v| format!("{v:.2e}")).join(" ");
    println!(
        "stage own RK4 (MuJoCo's functions) vs mj_step, 20 ms: max |dq| [{}] of [{}]; gyro {gworst:.3e} of {gamp:.3e}",
        e(worst),
        e(amp)
    );
    println!("stage own RK4 (closed form) vs mj_step, 20 ms: max |dq| [{}]; gyro {cgworst:.3e}", e(cworst));
    for j in [2, 3, 4, 5] {
        assert!(worst[j] <= 1e-12 * amp[j], "joint {j}: {:e} of {:e}", worst[j], amp[j]);
        assert!(cworst[j] <= 1e-12 * amp[j], "closed form, joint {j}: {:e} of {:e}", cworst[j], amp[j]);
    }
    assert!(gworst <= 1e-12 * gamp, "gyro {gworst:e} of {gamp:e}");
    assert!(cgworst <= 1e-12 * gamp, "closed form, gyro {cgworst:e} of {gamp:e}");
}
