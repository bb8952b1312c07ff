//! Cost of the case-B estimation core: the streaming derivative-of-Gaussian crossing detector
//! (ns per sample at w = 80, 400, 4000 for σ = 15 — w = 80 fits only 2 boxes — and for σ = 5,
//! 4 boxes at every width: flat in w), beside the direct convolution of
//! the offline (`nlfilter`) form (which grows with w); the bare EKF step (update + predict, the
//! quantity filterpy's `ExtendedKalmanFilter` is compared with); and the full
//! `HybridEkf::step` (detector + EKF, with and without late fusion, whose re-filtering costs
//! ⌊w/2⌋ extra steps per crossing); for the FMU's default (w 400, fusion) and the bare step also
//! the general step the fast path stands in for, and the baseline build (no AVX2/FMA), same run. Best of several rounds; every timed loop is checked to
//! allocate nothing (a counting global allocator).
//!
//! Data: 80 ms of free oscillation after the power cut-off (500 kHz, 0.15 rad decaying at
//! ζ = 0.0066, 624.6 Hz), y_cap through the Gaussian comb profile with σ_n = 0.0435 V — the
//! synthetic record of the library tests.
//!
//! run: `cargo bench -p fmu-estimator --bench threshold`. With `THRESHOLD_BENCH_OUT=<dir>` it
//! also writes `<dir>/threshold_params.txt` (model, key = value) and `<dir>/threshold_data.csv`
//! (drive, y_cap, truth and the plain EKF's posterior x̂⁺, P⁺ per sample) for
//! `tests/bench_threshold.py`, which
//! runs filterpy's EKF on the same data and model and prints the ratios.
#![allow(non_snake_case)]

use std::hint::black_box;
use std::io::Write;
use std::time::Instant;

use fmu_estimator::estimation::dog::{convolve_valid, noise_gain, DogConfig, DogDesign, StreamingDog};
use fmu_estimator::estimation::hybrid_ekf::{
    CombSensorModel, CrossingFusion, Discretisation, Estimate, HybridEkf, ProcessModel, ScannerProcessParams,
    ThresholdModel,
};
use fmu_estimator::sensing::comb::comb_readout;
use mems_core::alloc_count::{allocations, Counting};
use mems_core::noise::Rng;
use mems_core::profile::CapacitanceProfile;
use nalgebra::{Matrix2, Vector2};

/// Counts the allocations of the timed loops (they must make none).
#[global_allocator]
static A: Counting = Counting;

const TS: f64 = 2e-6;
const N: usize = 40_000;
const WN: f64 = 2.0 * std::f64::consts::PI * 624.6;
const ZETA: f64 = 0.0066;
const Q_OMEGA: f64 = 2.5e-3;
const SIGMA_N: f64 = 0.0435;
const R_S: f64 = 10e6;
const V_BIAS: f64 = 10.0;
const ROUNDS: usize = 7;
/// R_θ,th of the library test's calibration at σ_n (detection-error mean square) \[rad²\]
const R_THETA_TH: f64 = 7.7e-6;

fn profile() -> CapacitanceProfile {
    CapacitanceProfile::Gaussian { c0: 10e-12, theta0: 0.1, cb: 5e-12, theta_th: 0.0037 }
}

/// Free decay: exact transition of the tilt mode plus a torque disturbance, y_cap with noise.
fn record(seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let s = ZETA * WN;
    let wd = WN * (1.0 - ZETA * ZETA).sqrt();
    let e = (-s * TS).exp();
    let (sn, cs) = (wd * TS).sin_cos();
    let F = Matrix2::new(e * (cs + s * sn / wd), e * sn / wd, -WN * WN * e * sn / wd, e * (cs - s * sn / wd));
    let mut rng = Rng::new(seed);
    let p = profile();
    let mut x = Vector2::new(0.15, 0.0);
    let (mut th, mut om, mut y) = (Vec::with_capacity(N), Vec::with_capacity(N), Vec::with_capacity(N));
    for _ in 0..N {
        th.push(x[0]);
        om.push(x[1]);
        x = F * x + Vector2::new(0.0, rng.gaussian(Q_OMEGA.sqrt()));
    }
    for k in 0..N {
        y.push(comb_readout(p.eval(th[k]).1, om[k], R_S, V_BIAS) + rng.gaussian(SIGMA_N));
    }
    (th, om, y)
}

fn design(w: usize, sigma: f64) -> DogDesign {
    let d0 = DogDesign::new(&DogConfig::new(w, sigma, 0.0)).expect("design");
    let floor = 5.0 * SIGMA_N * noise_gain(&d0.effective_kernel());
    DogDesign::new(&DogConfig::new(w, sigma, floor)).expect("design")
}

fn model() -> ThresholdModel {
    let p = ScannerProcessParams { omega_n: WN, zeta: ZETA, J: 1e-12, cdr0: 30e-12, theta0_dr: 0.2 };
    let process = ProcessModel::new(p, TS, 0.0, Q_OMEGA, Discretisation::ForwardEuler).expect("process");
    let sensor = CombSensorModel::new(profile(), R_S, V_BIAS, SIGMA_N * SIGMA_N, R_THETA_TH).expect("sensor");
    ThresholdModel::new(process, sensor, CrossingFusion::AtSample)
}

fn init(th: &[f64], om: &[f64]) -> Estimate {
    Estimate::new(Vector2::new(th[0], om[0]), Matrix2::new(1e-6, 0.0, 0.0, 1.0))
}

/// Best of `ROUNDS` of `f` (which processes `per_round` items), in ns per item; asserts that
/// the timed calls allocate nothing.
fn best_ns(per_round: usize, what: &str, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..ROUNDS {
        let a0 = allocations();
        let t = Instant::now();
        f();
        let dt = t.elapsed().as_secs_f64();
        let a1 = allocations();
        assert_eq!(a1, a0, "{what}: {} allocations in the timed loop", a1 - a0);
        best = best.min(dt * 1e9 / per_round as f64);
    }
    best
}

fn main() {
    let (th, om, y) = record(7);
    let passes = 10; // 400 000 samples per round
    println!("threshold bench: {N} samples (80 ms at 500 kHz) x {passes} passes per round, best of {ROUNDS}");

    // --- detector, streaming vs direct ------------------------------------------------------
    // σ = 15 as asked (w = 80 fits only 2 boxes, so it is cheaper), and σ = 5 (4 boxes at every
    // width: the same work per sample, only the window changes)
    for (w, sigma) in [(80usize, 15.0), (400, 15.0), (4000, 15.0), (80, 5.0), (400, 5.0), (4000, 5.0)] {
        let d = design(w, sigma);
        let mut s = StreamingDog::new(d);
        let mut count = 0u64;
        let ns = best_ns(N * passes, "streaming DOG", || {
            for _ in 0..passes {
                for &v in &y {
                    if black_box(s.push(black_box(v))).is_some() {
                        count += 1;
                    }
                }
            }
        });
        // the offline form's direct convolution (allocates its output: not checked)
        let g = d.sampled_kernel();
        let mut direct = f64::INFINITY;
        for _ in 0..3 {
            let t = Instant::now();
            black_box(convolve_valid(black_box(&y), &g));
            direct = direct.min(t.elapsed().as_secs_f64() * 1e9 / (N - g.len() + 1) as f64);
        }
        println!(
            "RESULT dog_stream w={w} sigma={sigma} n_boxes={} boxes={:?} delay={} look_ahead={} ns_per_sample={ns:.2} detections_per_pass={} direct_ns_per_sample={direct:.1}",
            d.boxes().len(),
            d.boxes(),
            d.delay(),
            d.look_ahead(),
            count / (ROUNDS * passes) as u64
        );
    }

    // --- bare EKF step (update + predict), the filterpy comparison ---------------------------
    let m = model();
    let x0 = init(&th, &om);
    let mut sink = 0.0;
    let ns_ekf = best_ns(N * passes, "EKF step", || {
        for _ in 0..passes {
            let mut e = x0;
            for &v in &y {
                let (post, next, _) = m.step(&e, 0.0, black_box(v), None).expect("step");
                sink += post.x[0];
                e = next;
            }
        }
    });
    black_box(sink);
    // the general step (Table 4.1 as written) the fast path stands in for, same data
    let ns_general = best_ns(N * passes, "EKF general step", || {
        for _ in 0..passes {
            let mut e = x0;
            for &v in &y {
                let (post, next, _) = m.step_general(&e, 0.0, black_box(v), None).expect("step");
                sink += post.x[0];
                e = next;
            }
        }
    });
    black_box(sink);
    println!("RESULT ekf_step scheme=ForwardEuler ns_per_step={ns_ekf:.2} general_ns_per_step={ns_general:.2}");

    // --- the full filter ------------------------------------------------------------------------
    for w in [80usize, 400, 4000] {
        for hybrid in [false, true] {
            let mut f = HybridEkf::new(m, design(w, 15.0), x0, hybrid).expect("filter");
            let mut fused = 0;
            let ns = best_ns(N * passes, "HybridEkf::step", || {
                for _ in 0..passes {
                    f.reset(None).expect("reset");
                    for &v in &y {
                        let o = f.step(0.0, black_box(v)).expect("step");
                        fused += o.fused as u64;
                    }
                }
            });
            println!(
                "RESULT hybrid_step w={w} hybrid={} ns_per_step={ns:.2} fused_per_pass={}",
                hybrid as u8,
                fused / (ROUNDS * passes) as u64
            );
        }
    }
    // the FMU's default (w 400, late fusion) by the general step and in the baseline build, the
    // same run
    let variant = |reference: bool, baseline: bool| {
        let mut f = HybridEkf::new(m, design(400, 15.0), x0, true)
            .expect("filter")
            .with_reference_step(reference)
            .with_baseline_isa(baseline);
        let mut fused = 0u64;
        let ns = best_ns(N * passes, "HybridEkf::step variant", || {
            for _ in 0..passes {
                f.reset(None).expect("reset");
                for &v in &y {
                    fused += f.step(0.0, black_box(v)).expect("step").fused as u64;
                }
            }
        });
        black_box(fused);
        ns
    };
    let (ns_gen, ns_base) = (variant(true, false), variant(false, true));
    println!("RESULT hybrid_variants w=400 general_ns_per_step={ns_gen:.2} baseline_ns_per_step={ns_base:.2}");

    // --- data for the filterpy comparison ------------------------------------------------------
    if let Ok(dir) = std::env::var("THRESHOLD_BENCH_OUT") {
        let p = *m.process.params();
        let mut pf = std::fs::File::create(format!("{dir}/threshold_params.txt")).expect("params file");
        let CapacitanceProfile::Gaussian { c0, theta0, cb, theta_th } = profile() else { unreachable!() };
        writeln!(
            pf,
            "Ts={TS:e}\nomega_n={:e}\nzeta={:e}\nJ={:e}\ncdr0={:e}\ntheta0_dr={:e}\nQ_theta={:e}\nQ_omega={:e}\nC0={c0:e}\ntheta0={theta0:e}\nCb={cb:e}\ntheta_th={theta_th:e}\nR_s={R_S:e}\nV_bias={V_BIAS:e}\nR_cap={:e}\ntheta_init={:e}\nomega_init={:e}\nP_theta_init={:e}\nP_omega_init={:e}\nscheme=ForwardEuler",
            p.omega_n, p.zeta, p.J, p.cdr0, p.theta0_dr, m.process.Q_theta, m.process.Q_omega, m.sensor.R_cap,
            x0.x[0], x0.x[1], x0.P[(0, 0)], x0.P[(1, 1)]
        )
        .expect("write params");
        let mut df =
            std::io::BufWriter::new(std::fs::File::create(format!("{dir}/threshold_data.csv")).expect("data file"));
        writeln!(df, "v_drive,y_cap,theta,omega,ekf_theta,ekf_omega,ekf_P00,ekf_P01,ekf_P11").expect("write");
        let mut e = x0;
        for k in 0..N {
            let (post, next, _) = m.step(&e, 0.0, y[k], None).expect("step");
            let P = &post.P;
            writeln!(
                df,
                "0,{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
                y[k],
                th[k],
                om[k],
                post.x[0],
                post.x[1],
                P[(0, 0)],
                P[(0, 1)],
                P[(1, 1)]
            )
            .expect("write");
            e = next;
        }
        println!("RESULT data dir={dir}");
    }
}
