//! Cost per sample of the case-C scanner estimators (`estimation::scanner`): EKF and UKF, as
//! the bare filter step (`ScannerModel::{ekf,ukf}_step`: predict + update on an estimate
//! value) and as the streaming `ScannerFilter::step` (drive ring for the 17.58 µs delay,
//! period metrics, the streaming present-time estimate — everything the FMU does per sample;
//! its fast path, in the AVX2 + FMA build where the processor has them), beside the same step
//! by the reference paths (the general step) and in the SSE2 build,
//! plus the exact `predict_ahead` over the delay that the streaming one replaces. Real time at 10 MHz
//! needs < 100 ns per sample on one core. A counting allocator checks that no timed loop
//! allocates (the binary exits with status 1 if one does).
//!
//! Data: by default a synthetic record made here (θ = 0.0625·sin(π·31.12 kHz·t + 0.9),
//! drive 30 + 30·sin(2π·31.12 kHz·t), y = a_cir·C(θ(t − d)) + b_cir + N(0, 1.92e-4) at
//! 10 MHz, d = 17.58 µs). `tests/bench_scanner.py` passes its own record instead, so that
//! filterpy and this binary run the same data, and reads back the estimates:
//!
//! ```text
//! --data PATH     little-endian f64 pairs (v_k, y_k), one per sample
//! --out PATH      writes little-endian f64 quadruples (θ_EKF, ω_EKF, θ_UKF, ω_UKF) of the
//!                 delayed posteriors, one per filter step
//! --delay S --q-theta Q --theta-init RAD --omega-init RAD/S --p-theta RAD2 --p-omega RAD2/S2
//! --rounds N      timing rounds (best is reported), default 5
//! ```
//!
//! run: `cargo bench -p fmu-estimator --bench scanner` (harness = false; other arguments,
//! such as cargo's `--bench`, are ignored)
use std::cell::{Cell, RefCell};
use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Instant;

use fmu_estimator::estimation::scanner::{FilterKind, ScannerFilter, ScannerFilterParams, ScannerModel};
use fmu_estimator::estimation::InitialState;
use mems_core::alloc_count::{allocations, Counting};
use mems_core::noise::Rng;

// ---- allocation counter (mems_core::alloc_count: the timed loops must make no allocation) -----

#[global_allocator]
static A: Counting = Counting;

// ---- arguments and data -----------------------------------------------------------------------

struct Args {
    data: Option<String>,
    out: Option<String>,
    params: ScannerFilterParams,
    rounds: usize,
}

fn parse_args() -> Result<Args, String> {
    const F_DR: f64 = 31.12e3;
    let (a, psi) = (0.0625f64, 0.9f64);
    let w = PI * F_DR;
    let wn = (1.10e-4f64 / 1.15e-14).sqrt();
    let mut p = ScannerFilterParams {
        delay: 17.58e-6,
        Q_theta: 1e14,
        initial: InitialState {
            theta: a * psi.sin(),
            omega: a * w * psi.cos(),
            P_theta: (0.1 * a).powi(2),
            P_omega: (0.1 * a * wn).powi(2),
        },
        ..ScannerFilterParams::default()
    };
    let mut args = Args { data: None, out: None, params: p, rounds: 5 };
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < argv.len() {
        let key = argv[i].as_str();
        let val = || argv.get(i + 1).cloned().ok_or_else(|| format!("{key} needs a value"));
        let num = || -> Result<f64, String> { val()?.parse::<f64>().map_err(|e| format!("{key}: {e}")) };
        let mut used = true;
        match key {
            "--data" => args.data = Some(val()?),
            "--out" => args.out = Some(val()?),
            "--delay" => p.delay = num()?,
            "--q-theta" => p.Q_theta = num()?,
            "--theta-init" => p.initial.theta = num()?,
            "--omega-init" => p.initial.omega = num()?,
            "--p-theta" => p.initial.P_theta = num()?,
            "--p-omega" => p.initial.P_omega = num()?,
            "--rounds" => args.rounds = (num()? as usize).max(1),
            _ => used = false, // cargo's --bench and anything else
        }
        i += if used { 2 } else { 1 };
    }
    args.params = p;
    Ok(args)
}

/// (v_k, y_k) of the default record: 20 ms at 10 MHz.
fn default_record(p: &ScannerFilterParams) -> Result<Vec<(f64, f64)>, String> {
    const F_DR: f64 = 31.12e3;
    let m = ScannerModel::new(*p)?;
    let mut rng = Rng::new(2026);
    let n = (20e-3 / p.Ts).round() as usize;
    Ok((0..n)
        .map(|k| {
            let t = k as f64 * p.Ts;
            let th = 0.0625 * (PI * F_DR * (t - p.delay) + 0.9).sin();
            let v = 30.0 + 30.0 * (2.0 * PI * F_DR * t).sin();
            (v, p.a_cir * m.capacitance(th) + p.b_cir + rng.gaussian(p.R.sqrt()))
        })
        .collect())
}

fn read_record(path: &str) -> Result<Vec<(f64, f64)>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    if bytes.len() % 16 != 0 {
        return Err(format!("{path}: {} bytes is not a whole number of (v, y) f64 pairs", bytes.len()));
    }
    let f = |c: &[u8]| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]));
    Ok(bytes.chunks_exact(16).map(|c| (f(&c[..8]), f(&c[8..]))).collect())
}

// ---- timing -----------------------------------------------------------------------------------

/// Samples per timed chunk: short enough (≈ 2 ms) that some chunks run without being
/// preempted on a loaded machine; the best chunk is reported, and the mean over all.
const CHUNK: usize = 20_000;

/// Times `rounds` passes of `step(i)` over i in 0..n: (best chunk, mean) ns per call and the
/// allocations made.
fn time<F: FnMut(usize)>(rounds: usize, n: usize, mut reset: impl FnMut(), mut step: F) -> (f64, f64, u64) {
    let mut best = f64::INFINITY;
    let (mut total, mut calls) = (0.0, 0usize);
    let a0 = allocations();
    for _ in 0..rounds {
        reset();
        let mut i = 0;
        while i < n {
            let end = (i + CHUNK).min(n);
            let t0 = Instant::now();
            for j in i..end {
                step(j);
            }
            let dt = t0.elapsed().as_secs_f64() * 1e9;
            if end - i == CHUNK || n < CHUNK {
                best = best.min(dt / (end - i) as f64);
            }
            total += dt;
            calls += end - i;
            i = end;
        }
    }
    (best, total / calls as f64, allocations() - a0)
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("scanner bench: {e}");
            std::process::exit(2);
        }
    };
    let p = args.params;
    let rec = match args.data.as_deref().map_or_else(|| default_record(&p), read_record) {
        Ok(r) if r.len() > 1000 => r,
        Ok(r) => {
            eprintln!("scanner bench: record of {} samples is too short", r.len());
            std::process::exit(2);
        }
        Err(e) => {
            eprintln!("scanner bench: {e}");
            std::process::exit(2);
        }
    };
    let n = rec.len();
    let mut bad_alloc = false;
    println!(
        "scanner bench: {n} samples at {:.0} MHz, delay {:.2} us, Q_theta {:.1e}, R {:.3e}, best of {} rounds",
        1e-6 / p.Ts,
        p.delay * 1e6,
        p.Q_theta,
        p.R,
        args.rounds
    );
    let mut out_rows: Vec<[f64; 4]> = Vec::new();
    for kind in [FilterKind::Ekf, FilterKind::Ukf] {
        let pk = ScannerFilterParams { filter: kind, ..p };
        let model = match ScannerModel::new(pk) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("scanner bench: {e}");
                std::process::exit(2);
            }
        };
        let name = match kind {
            FilterKind::Ekf => "EKF",
            FilterKind::Ukf => "UKF",
        };
        // bare filter step on the delayed pairs (V_{j−1}, y_{j+lag}) — what filterpy does
        let lag = model.lag;
        let steps = n - lag - 1;
        let init = pk.initial_estimate();
        let e = Cell::new(init);
        let failed = Cell::new(0u64);
        let (ns_core, ns_core_mean, a_core) = time(
            args.rounds,
            steps,
            || e.set(init),
            |i| {
                let j = i + 1;
                let (v, _) = rec[j - 1];
                let (_, y) = rec[j + lag];
                match model.step(kind, &e.get(), black_box(v), black_box(y)) {
                    Ok((next, _)) => e.set(next),
                    Err(_) => failed.set(failed.get() + 1),
                }
            },
        );
        black_box(e.get());
        // the streaming estimator (ring buffer, metrics), as the FMU will call it; the same with
        // the reference paths the faster ones replaced (the general step), and in the SSE2 build
        // (the reference of the AVX2 + FMA build): same run, for the ratios
        let stream = |f: &mut ScannerFilter| {
            let cell = RefCell::new(f);
            time(
                args.rounds,
                n,
                || cell.borrow_mut().reset(),
                |i| {
                    let (v, y) = rec[i];
                    if cell.borrow_mut().step(black_box(v), black_box(y)).is_err() {
                        failed.set(failed.get() + 1);
                    }
                },
            )
        };
        let new_filter = |reference: bool, sse2: bool| match ScannerFilter::new(pk, 0.0) {
            Ok(s) => s.with_reference_slide(reference).with_reference_kernels(reference).with_baseline_isa(sse2),
            Err(e) => {
                eprintln!("scanner bench: {e}");
                std::process::exit(2);
            }
        };
        let mut est = new_filter(false, false);
        let (ns_stream, ns_stream_mean, a_stream) = stream(&mut est);
        let (ns_ref, _, a_ref) = stream(&mut new_filter(true, false));
        let (ns_sse2, _, a_sse2) = stream(&mut new_filter(false, true));
        bad_alloc |= a_ref + a_sse2 > 0;
        let st = *est.stats();
        // predict_ahead (lag + 1 model steps), once per call
        let mut acc = 0.0;
        let (ns_ahead, _, a_ahead) = time(args.rounds, 2000, || (), |_| acc += black_box(&est).predict_ahead().x[0]);
        black_box(acc);
        let amp = est.last_period().map_or(f64::NAN, |q| q.amplitude_deg());
        let phase = est.last_period().map_or(f64::NAN, |q| q.phase_deg);
        println!(
            "rust {name}: filter step {ns_core:.1} ns/sample (mean {ns_core_mean:.1}), ScannerFilter::step {ns_stream:.1} ns/sample (mean {ns_stream_mean:.1}; real time at 10 MHz: {}), predict_ahead over {} samples {:.2} us/call",
            if ns_stream < 100.0 { "yes" } else { "NO" },
            lag + 1,
            ns_ahead * 1e-3
        );
        println!(
            "rust {name}: allocations in the timed loops {a_core}/{a_stream}/{a_ahead}; failed steps {}; updates {}, warmup {}, NaN {}, guard {}/{}/{}; last period amplitude {amp:.4} deg, phase {phase:.3} deg",
            failed.get(),
            st.updates,
            st.warmup,
            st.skipped_nan, st.cholesky_repairs, st.joseph_repairs, st.ekf_fallbacks
        );
        println!(
            "rust {name}: ScannerFilter::step by the reference paths (the general step, generic present slide, exp per filter step) {ns_ref:.1} ns/sample; the SSE2 build {ns_sse2:.1} ns/sample"
        );
        println!(
            "RESULT filter={name} core_ns={ns_core:.3} step_ns={ns_stream:.3} ahead_us={:.4} step_ref_ns={ns_ref:.3} step_sse2_ns={ns_sse2:.3}",
            ns_ahead * 1e-3
        );
        bad_alloc |= a_core + a_stream + a_ahead > 0;
        if args.out.is_some() {
            // the delayed posteriors of one more (untimed) run, for the comparison
            est.reset();
            let mut col = Vec::with_capacity(n);
            for &(v, y) in rec.iter() {
                if let Ok(r) = est.step(v, y) {
                    if r.info.is_some() {
                        col.push(est.delayed_estimate().map_or([f64::NAN; 2], |(_, e)| [e.x[0], e.x[1]]));
                    }
                }
            }
            if out_rows.is_empty() {
                out_rows = col.iter().map(|c| [c[0], c[1], f64::NAN, f64::NAN]).collect();
            } else {
                for (r, c) in out_rows.iter_mut().zip(col.iter()) {
                    r[2] = c[0];
                    r[3] = c[1];
                }
            }
        }
    }
    if let Some(path) = args.out {
        let bytes: Vec<u8> = out_rows.iter().flat_map(|r| r.iter().flat_map(|v| v.to_le_bytes())).collect();
        if let Err(e) = std::fs::write(&path, bytes) {
            eprintln!("scanner bench: {path}: {e}");
            std::process::exit(2);
        }
    }
    if bad_alloc {
        eprintln!("scanner bench: a timed loop allocated");
        std::process::exit(1);
    }
}
