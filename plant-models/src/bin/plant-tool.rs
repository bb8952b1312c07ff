//! Experiment tool of the plant FMUs (their model descriptions and FMU folders are the
//! workspace tool's: `fmu-tool md`, `fmu-tool stage`).
//!
//! ```text
//! plant-tool sweep <device> [key=value ...]           a drive schedule through MicroScannerPlant
//! plant-tool bench [seconds]                          simulated seconds per wall second
//! plant-tool bench --at plant=h[,plant=h...] [seconds] [rounds]
//!                                                     the same at given communication steps h,
//!                                                     each plant at its MJCF's own timestep,
//!                                                     with machine-readable RESULT lines
//! plant-tool version                                  the MuJoCo version linked at run time
//! ```
//!
//! `sweep` runs the FMU's own model code (the `MicroScannerPlant` struct through the FMI
//! layer's `Model` trait, without the C interface) on the MJCF of `mjcf/<device>/`, with the
//! drive `V(t) = v_offset + v_amp·sin φ(t)`, `φ = 2π∫f`, `f(t)` piecewise linear through
//! `sched=t0:f0,t1:f1,...` \[s:Hz\], `V = v_after` from `cut=<t>` on; inputs are set per
//! communication step `h` with their rate (first-order hold). It writes one row per window of
//! `window` seconds to `out` (CSV) and, if `trace=<file>`, every `decimate`-th step from
//! `trace_from` on. Keys: sched, cut, v_offset (30), v_amp (30), v_after (0), h, window, out,
//! trace, trace_from, decimate, theta_start, omega_start, T_noise, seed, V_bias, V_carrier,
//! timestep.
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use fmu_export::vars::Kind;
use fmu_export::{Context, Model};
use plant_models::fmus::{MicroScannerPlant, PiezoStagePlant};

fn set<M: Model>(m: &mut M, name: &str, value: &str) -> Result<(), String> {
    let v = M::variables()
        .iter()
        .find(|v| v.name == name)
        .ok_or_else(|| format!("{} has no variable {name}", M::MODEL_IDENTIFIER))?;
    match &v.kind {
        Kind::Real { set, .. } => set(m, value.parse::<f64>().map_err(|e| format!("{name}={value}: {e}"))?),
        Kind::Integer { set, .. } => set(m, value.parse::<i32>().map_err(|e| format!("{name}={value}: {e}"))?),
        Kind::Boolean { set, .. } => set(m, matches!(value, "1" | "true")),
        Kind::String { set, .. } => set(m, value),
    }
    Ok(())
}

fn get<M: Model>(m: &M, name: &str) -> f64 {
    match M::variables().iter().find(|v| v.name == name).map(|v| &v.kind) {
        Some(Kind::Real { get, .. }) => get(m),
        _ => f64::NAN,
    }
}

/// A model with its start values applied (what fmi2Instantiate does), reading the MJCF from
/// `resources` (a folder holding `<device>/scene.xml`).
fn instantiate<M: Model>(resources: &Path) -> Result<M, String> {
    let ctx = Context { instance_name: "plant-tool".into(), resource_dir: Some(resources.to_path_buf()) };
    let mut m = M::new(&ctx)?;
    for v in M::variables() {
        v.apply_start(&mut m);
    }
    Ok(m)
}

// ---- sweep -------------------------------------------------------------------------------

struct Schedule {
    pts: Vec<(f64, f64)>,
}

impl Schedule {
    fn parse(s: &str) -> Result<Self, String> {
        let mut pts = Vec::new();
        for p in s.split(',') {
            let (t, f) = p.split_once(':').ok_or_else(|| format!("schedule point {p:?} is not t:f"))?;
            pts.push((
                t.parse::<f64>().map_err(|e| format!("{p}: {e}"))?,
                f.parse::<f64>().map_err(|e| format!("{p}: {e}"))?,
            ));
        }
        if pts.len() < 2 || pts.windows(2).any(|w| w[1].0 <= w[0].0) || pts[0].0 != 0.0 {
            return Err("sched needs at least two points t:f starting at t = 0, times increasing".into());
        }
        Ok(Schedule { pts })
    }
    fn end(&self) -> f64 {
        self.pts[self.pts.len() - 1].0
    }
    /// Frequency and exact phase φ(t) = 2π∫₀ᵗ f.
    fn at(&self, t: f64) -> (f64, f64) {
        let mut phase = 0.0;
        for w in self.pts.windows(2) {
            let ((t0, f0), (t1, f1)) = (w[0], w[1]);
            let slope = (f1 - f0) / (t1 - t0);
            if t <= t1 {
                let u = t - t0;
                return (f0 + slope * u, phase + 2.0 * std::f64::consts::PI * (f0 * u + 0.5 * slope * u * u));
            }
            let u = t1 - t0;
            phase += 2.0 * std::f64::consts::PI * (f0 * u + 0.5 * slope * u * u);
        }
        let (tl, fl) = self.pts[self.pts.len() - 1];
        (fl, phase + 2.0 * std::f64::consts::PI * fl * (t - tl))
    }
}

fn sweep(device: &str, kv: &HashMap<String, String>) -> Result<(), String> {
    let num = |k: &str, d: f64| -> Result<f64, String> {
        kv.get(k).map_or(Ok(d), |s| s.parse::<f64>().map_err(|e| format!("{k}={s}: {e}")))
    };
    let sched = Schedule::parse(kv.get("sched").ok_or("sweep needs sched=t0:f0,t1:f1,...")?)?;
    let cut = num("cut", f64::INFINITY)?;
    let t_end = num("t_end", sched.end().max(if cut.is_finite() { cut } else { 0.0 }))?;
    let (v_off, v_amp, v_after) = (num("v_offset", 30.0)?, num("v_amp", 30.0)?, num("v_after", 0.0)?);
    let h = num("h", 2e-6)?;
    let window = num("window", 2e-3)?;
    let decimate = num("decimate", 1.0)?.max(1.0) as u64;
    let trace_from = num("trace_from", 0.0)?;
    let out = PathBuf::from(kv.get("out").ok_or("sweep needs out=<file.csv>")?);
    let mjcf = kv.get("mjcf").map(PathBuf::from).unwrap_or_else(plant_models::repo_mjcf);

    let mut m: MicroScannerPlant = instantiate(&mjcf)?;
    set(&mut m, "model", device)?;
    for k in ["theta_start", "omega_start", "T_noise", "seed", "V_bias", "V_carrier", "timestep"] {
        if let Some(v) = kv.get(k) {
            set(&mut m, k, v)?;
        }
    }
    let volts = |t: f64| -> (f64, f64, f64) {
        if t >= cut {
            return (v_after, 0.0, sched.at(t.min(sched.end())).0);
        }
        let (f, ph) = sched.at(t);
        (v_off + v_amp * ph.sin(), v_amp * ph.cos() * 2.0 * std::f64::consts::PI * f, f)
    };
    let (v0, dv0, _) = volts(0.0);
    set(&mut m, "v_drive", &v0.to_string())?;
    set(&mut m, "dv_drive", &dv0.to_string())?;
    m.initialize()?;
    m.calculate()?;

    let mut w = std::io::BufWriter::new(std::fs::File::create(&out).map_err(|e| format!("{}: {e}", out.display()))?);
    writeln!(w, "t_end_s,f_drive_hz,driven,theta_amp_rad,theta_max_rad,f_motion_hz,lock_ratio,crossings")
        .map_err(|e| e.to_string())?;
    let mut trace = match kv.get("trace") {
        Some(p) => {
            let mut f = std::io::BufWriter::new(std::fs::File::create(p).map_err(|e| format!("{p}: {e}"))?);
            writeln!(f, "t_s,v_drive_v,theta_rad,omega_rad_s,torque_nm").map_err(|e| e.to_string())?;
            Some(f)
        }
        None => None,
    };
    let n = (t_end / h).round() as u64;
    let per_window = ((window / h).round() as u64).max(1);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut crossings: Vec<f64> = Vec::new();
    let mut prev_theta = get(&m, "theta");
    let wall = Instant::now();
    for k in 0..n {
        let t = k as f64 * h;
        let (v, dv, _) = volts(t);
        m_set_real(&mut m, "v_drive", v);
        m_set_real(&mut m, "dv_drive", if t + h <= cut { dv } else { 0.0 });
        m.do_step(t, h, 1)?;
        let th = get(&m, "theta");
        lo = lo.min(th);
        hi = hi.max(th);
        if prev_theta < 0.0 && th >= 0.0 {
            // upward zero crossing, interpolated
            crossings.push(t + h * (-prev_theta) / (th - prev_theta));
        }
        prev_theta = th;
        if let Some(f) = trace.as_mut() {
            if t + h >= trace_from && (k + 1) % decimate == 0 {
                writeln!(f, "{:.9e},{:.9e},{:.12e},{:.12e},{:.9e}", t + h, v, th, get(&m, "omega"), get(&m, "torque"))
                    .map_err(|e| e.to_string())?;
            }
        }
        if (k + 1) % per_window == 0 || k + 1 == n {
            let te = t + h;
            let tc = te - 0.5 * window;
            let (_, _, f) = volts(tc.max(0.0));
            let driven = tc < cut;
            let fm = if crossings.len() >= 3 {
                (crossings.len() - 1) as f64 / (crossings[crossings.len() - 1] - crossings[0])
            } else {
                f64::NAN
            };
            writeln!(
                w,
                "{te:.9e},{f:.6},{},{:.9e},{:.9e},{fm:.6},{:.9},{}",
                driven as u8,
                0.5 * (hi - lo),
                hi.max(-lo),
                fm / (0.5 * f),
                crossings.len()
            )
            .map_err(|e| e.to_string())?;
            lo = f64::INFINITY;
            hi = f64::NEG_INFINITY;
            crossings.clear();
        }
    }
    w.flush().map_err(|e| e.to_string())?;
    let secs = wall.elapsed().as_secs_f64();
    eprintln!(
        "sweep {device}: {t_end} s simulated in {secs:.1} s wall ({:.3} sim s / wall s); wrote {}",
        t_end / secs,
        out.display()
    );
    Ok(())
}

fn m_set_real<M: Model>(m: &mut M, name: &str, x: f64) {
    if let Some(Kind::Real { set, .. }) = M::variables().iter().find(|v| v.name == name).map(|v| &v.kind) {
        set(m, x);
    }
}

// ---- bench -------------------------------------------------------------------------------

/// Wall time of `seconds` simulated at communication step `h` (a fresh instance, `params` set,
/// the `inputs` driven as amp·sin(2π·1700 Hz·t) per step); returns (wall s, the timestep parameter).
fn time_steps<M: Model>(
    params: &[(&str, &str)],
    inputs: &[(&str, f64)],
    h: f64,
    seconds: f64,
) -> Result<(f64, f64), String> {
    time_steps_in::<M>(&plant_models::repo_mjcf(), params, inputs, h, seconds)
}

/// [`time_steps`] with the MJCF folders of `resources`.
fn time_steps_in<M: Model>(
    resources: &Path,
    params: &[(&str, &str)],
    inputs: &[(&str, f64)],
    h: f64,
    seconds: f64,
) -> Result<(f64, f64), String> {
    let mut m: M = instantiate(resources)?;
    for (k, v) in params {
        set(&mut m, k, v)?;
    }
    m.initialize()?;
    let n = (seconds / h).round() as u64;
    let start = Instant::now();
    for k in 0..n {
        for (name, amp) in inputs {
            m_set_real(&mut m, name, amp * (2.0 * std::f64::consts::PI * 1700.0 * k as f64 * h).sin());
        }
        m.do_step(k as f64 * h, h, 1)?;
    }
    Ok((start.elapsed().as_secs_f64(), substep_of::<M>(&m)))
}

fn bench_one<M: Model>(
    label: &str,
    params: &[(&str, &str)],
    inputs: &[(&str, f64)],
    h: f64,
    seconds: f64,
) -> Result<(), String> {
    let (wall, substep) = time_steps::<M>(params, inputs, h, seconds)?;
    println!(
        "{label:<40} h = {h:.1e} s: {:.4} simulated s per wall s ({:.0} ns per MuJoCo step)",
        seconds / wall,
        wall / (seconds / 1.0) * 1e9 * substep
    );
    Ok(())
}

/// The path the RK4 MJCFs replaced (issue 17): each device folder copied with
/// `integrator="Euler"` and its old timestep, into a temporary resources folder.
const EULER_BASELINE: [(&str, &str); 3] = [("piezo_stage", "1.6e-7"), ("scanner_ch4", "2e-7"), ("scanner_ch5", "1e-8")];

fn euler_resources() -> Result<PathBuf, String> {
    let root = std::env::temp_dir().join(format!("plant-tool-euler-{}", std::process::id()));
    for (device, dt) in EULER_BASELINE {
        let (src, dst) = (plant_models::repo_mjcf().join(device), root.join(device));
        std::fs::create_dir_all(&dst).map_err(|e| format!("{}: {e}", dst.display()))?;
        for f in ["scene.xml".to_owned(), format!("{device}.xml")] {
            let mut text = std::fs::read_to_string(src.join(&f)).map_err(|e| format!("{f}: {e}"))?;
            if f != "scene.xml" {
                let i = text.find("<option timestep=\"").ok_or(format!("{f}: no <option timestep>"))?;
                let j = i + text[i..].find("gravity").ok_or(format!("{f}: no gravity attribute"))?;
                text.replace_range(i..j, &format!("<option timestep=\"{dt}\" integrator=\"Euler\" "));
            }
            std::fs::write(dst.join(&f), text).map_err(|e| format!("{f}: {e}"))?;
        }
    }
    Ok(root)
}

/// `bench --at`: each listed plant (piezo_stage, scanner_ch4, scanner_ch5) at communication step
/// h, its `timestep` parameter left at its start value (0: the MJCF's own `<option timestep>`),
/// best and median of `rounds` fresh instances; and, in alternate rounds, the same plant on the
/// path it replaced (`EULER_BASELINE`: semi-implicit Euler at the old timestep), so the speed-up
/// is measured side by side. One human line and one RESULT line each.
fn bench_at(spec: &str, seconds: f64, rounds: usize) -> Result<(), String> {
    let euler = euler_resources()?;
    let r = bench_at_in(spec, seconds, rounds, &euler);
    let _ = std::fs::remove_dir_all(&euler);
    r
}

fn bench_at_in(spec: &str, seconds: f64, rounds: usize, euler: &Path) -> Result<(), String> {
    for item in spec.split(',') {
        let (plant, h) = item.split_once('=').ok_or_else(|| format!("{item:?} is not plant=h"))?;
        let h = h.parse::<f64>().map_err(|e| format!("{item}: {e}"))?;
        if !(h > 0.0 && seconds >= h) {
            return Err(format!("{item}: need 0 < h <= seconds ({seconds})"));
        }
        let repo = plant_models::repo_mjcf();
        let run = |res: &Path| -> Result<(f64, f64), String> {
            match plant {
                "piezo_stage" => time_steps_in::<PiezoStagePlant>(res, &[], &[("u_tilt_y", 1.0)], h, seconds),
                "scanner_ch4" | "scanner_ch5" => {
                    time_steps_in::<MicroScannerPlant>(res, &[("model", plant)], &[("v_drive", 30.0)], h, seconds)
                }
                _ => Err(format!("unknown plant {plant:?} (piezo_stage, scanner_ch4, scanner_ch5)")),
            }
        };
        let mut walls = Vec::with_capacity(rounds);
        let mut base = Vec::with_capacity(rounds);
        let mut substep = 0.0;
        for _ in 0..rounds.max(1) {
            let (wall, s) = run(&repo)?;
            walls.push(wall);
            substep = s;
            base.push(run(euler)?.0);
        }
        walls.sort_by(f64::total_cmp);
        base.sort_by(f64::total_cmp);
        let sim = (seconds / h).round() * h;
        let (best, median) = (sim / walls[0], sim / walls[walls.len() / 2]);
        let base_best = sim / base[0];
        let old = EULER_BASELINE.iter().find(|(d, _)| *d == plant).map_or("?", |(_, dt)| dt);
        println!(
            "{plant:<12} h = {h:.1e} s, timestep {}: {best:.4} simulated s per wall s (median {median:.4} of {}); \
             Euler at {old} s (the path it replaced): {base_best:.4}, {:.1}x",
            if substep > 0.0 { format!("{substep:e} s") } else { "of the MJCF".into() },
            walls.len(),
            best / base_best
        );
        println!(
            "RESULT plant={plant} h={h:e} timestep_param={substep:e} simulated_s={sim:e} rounds={} best_wall_s={:e} sim_per_wall={best:e} sim_per_wall_median={median:e} euler_timestep={old} euler_sim_per_wall={base_best:e} speedup={:e}",
            walls.len(),
            walls[0],
            best / base_best
        );
    }
    Ok(())
}

fn substep_of<M: Model>(m: &M) -> f64 {
    get(m, "timestep").max(0.0)
}

fn bench(seconds: f64) -> Result<(), String> {
    // at the MuJoCo timestep (one substep per communication step) and at the estimator's Ts
    bench_one::<PiezoStagePlant>(
        "PiezoStagePlant (dt 1.6e-7)",
        &[("timestep", "1.6e-7")],
        &[("u_tilt_y", 1.0)],
        1.6e-7,
        seconds,
    )?;
    bench_one::<PiezoStagePlant>(
        "PiezoStagePlant (dt 1.6e-7)",
        &[("timestep", "1.6e-7")],
        &[("u_tilt_y", 1.0)],
        1.6e-6,
        seconds,
    )?;
    bench_one::<MicroScannerPlant>(
        "MicroScannerPlant scanner_ch4 (dt 2e-7)",
        &[("model", "scanner_ch4"), ("timestep", "2e-7")],
        &[("v_drive", 30.0)],
        2e-7,
        seconds,
    )?;
    bench_one::<MicroScannerPlant>(
        "MicroScannerPlant scanner_ch4 (dt 2e-7)",
        &[("model", "scanner_ch4"), ("timestep", "2e-7")],
        &[("v_drive", 30.0)],
        2e-6,
        seconds,
    )?;
    bench_one::<MicroScannerPlant>(
        "MicroScannerPlant scanner_ch5 (dt 1e-8)",
        &[("model", "scanner_ch5"), ("timestep", "1e-8")],
        &[("v_drive", 30.0)],
        1e-8,
        seconds / 10.0,
    )?;
    bench_one::<MicroScannerPlant>(
        "MicroScannerPlant scanner_ch5 (dt 1e-8)",
        &[("model", "scanner_ch5"), ("timestep", "1e-8")],
        &[("v_drive", 30.0)],
        1e-7,
        seconds / 10.0,
    )?;
    Ok(())
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    match a.as_slice() {
        ["sweep", device, rest @ ..] => {
            let mut kv = HashMap::new();
            for r in rest {
                let (k, v) = r.split_once('=').ok_or_else(|| format!("argument {r:?} is not key=value"))?;
                kv.insert(k.to_owned(), v.to_owned());
            }
            sweep(device, &kv)
        }
        ["bench"] => bench(0.01),
        ["bench", "--at", spec, rest @ ..] if rest.len() <= 2 => {
            let seconds = rest.first().map_or(Ok(0.01), |s| s.parse::<f64>().map_err(|e| format!("{s}: {e}")))?;
            let rounds = rest.get(1).map_or(Ok(3), |s| s.parse::<usize>().map_err(|e| format!("{s}: {e}")))?;
            bench_at(spec, seconds, rounds)
        }
        ["bench", s] => bench(s.parse::<f64>().map_err(|e| format!("{s}: {e}"))?),
        ["version"] => {
            println!("MuJoCo {}", plant_models::mujoco_version());
            Ok(())
        }
        _ => Err(
            "usage: plant-tool sweep <device> key=value... | bench [s] | bench --at plant=h,... [s] [rounds] | version"
                .into(),
        ),
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant-tool: {e}");
            ExitCode::FAILURE
        }
    }
}
