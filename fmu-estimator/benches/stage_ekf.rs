//! Cost of one stage-EKF sample (update with 1 or 4 channels + ZOH prediction,
//! `StageEkf::step`), pseudo-linear and full Jacobian, each with the sequential Joseph update
//! (`joseph`, the default) and the information-form joint update (`info`,
//! `UpdateForm::Information`), on simulated data.
//!
//! The data: 5000 samples (8 ms, ≈ 14 periods of the 1.2 V / 1700 Hz drive) from the exact
//! discrete model with process noise Q = 1e-2 V² on the input and measurement noise
//! σ_y = 0.1 mV on all four channels, seed 20240611; the filter starts on the truth's orbit.
//! Each configuration runs the record from its start 100 times; every chunk of 500
//! consecutive (dependent) steps is timed, and the median over the chunks is reported, with the
//! 10th and 90th percentile.
//!
//! `--dump PATH` also writes the model (Φ, Γ, Qd, R, the channels' limits, D_n, η), the data and
//! each configuration's estimates as JSON, so that `tests/bench_stage_ekf.py` runs filterpy's
//! `ExtendedKalmanFilter` on the same data and model and checks it gives the same estimates.
//! Result lines (`RESULT channels=.. jacobian=.. form=.. median_ns=..`) are for that script.
//!
//! A second column times the measurement linearisation alone (`StageSensor::derivatives`: C′
//! of all enabled channels, and C″ for the full Jacobian, as the filter's update takes them, at
//! the same a-priori angles, each call fed by the previous result so the calls form a chain
//! like the filter's): the part of the step that is the sensor model rather than the filter.
//!
//! Every configuration runs with the default linearisation (C′, C″ from the table fitted once,
//! `Linearisation::Fitted`; `linearisation=fitted` in its RESULT line) and again with the
//! reference series bank (`Linearisation::Series`, the path it replaced), timed in the same run
//! and printed as `REFERENCE …` lines (same fields; not RESULT lines, so that parsers keyed on
//! channels/jacobian/form see one row each). `default=yes` marks the StageEstimator FMU's default
//! configuration (4 channels, pseudo-linear Jacobian, information form, fitted table).
//!
//! run: `cargo bench -p fmu-estimator --bench stage_ekf [-- --dump PATH]`
#![allow(non_snake_case)]
use std::fmt::Write as _;
use std::hint::black_box;
use std::time::Instant;

use nalgebra::{Matrix2, Vector2};

use fmu_estimator::estimation::stage_ekf::{
    Estimate, Jacobian, Linearisation, StageEkf, StageModel, StageParams, StageSensor, UpdateForm,
};
use fmu_estimator::sensing::parallel_plate::{Channel, Geometry, EPS0};
use mems_core::noise::Rng;

const N: usize = 5000;
const PASSES: usize = 100;
const CHUNK: usize = 500;
const Q: f64 = 1e-2;
const R: f64 = 1e-8;

struct Config {
    use_ch: [bool; 4],
    jacobian: Jacobian,
    form: UpdateForm,
    lin: Linearisation,
}

fn form_name(f: UpdateForm) -> &'static str {
    match f {
        UpdateForm::SequentialJoseph => "joseph",
        UpdateForm::Information => "info",
    }
}

fn jac_name(j: Jacobian) -> &'static str {
    match j {
        Jacobian::PseudoLinear => "pseudo",
        Jacobian::Full => "full",
    }
}

fn list(v: impl IntoIterator<Item = f64>) -> String {
    let items: Vec<String> = v.into_iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(","))
}

/// Median, 10th and 90th percentile of `PASSES` passes over the record in chunks of `CHUNK`.
fn time_chunks(mut pass: impl FnMut(&mut Vec<f64>)) -> (f64, f64, f64) {
    let mut per_step = Vec::with_capacity(PASSES * N / CHUNK);
    for _ in 0..PASSES {
        pass(&mut per_step);
    }
    per_step.sort_by(f64::total_cmp);
    let q = |f: f64| per_step[((per_step.len() - 1) as f64 * f).round() as usize];
    (q(0.5), q(0.1), q(0.9))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dump = args.iter().position(|a| a == "--dump").and_then(|i| args.get(i + 1)).cloned();

    let params = StageParams::default();
    let Ts = 1.0 / 625e3;
    let model = StageModel::new(params, Ts, Q).expect("model");
    let geometry = Geometry::default();
    let D_n = [19.2e-6; 4];
    let eta = [-2.40752e7; 4];
    let truth_sensor = StageSensor::new(&geometry, [true; 4], D_n, eta, R, Jacobian::Full).expect("sensor");

    // steady-state orbit of the drive at t = 0 (continuous model)
    let w = 2.0 * std::f64::consts::PI * 1700.0;
    let (re, im) = (params.omega_n.powi(2) - w * w, 2.0 * params.zeta * params.omega_n * w);
    let d = re * re + im * im;
    let x0 = Vector2::new(1.2 * (-params.b_c * im / d), 1.2 * w * (params.b_c * re / d));

    // the record
    let mut rng = Rng::new(20240611);
    let mut x = x0;
    let mut u = Vec::with_capacity(N);
    let mut y = Vec::with_capacity(N);
    let mut truth = Vec::with_capacity(N);
    for k in 0..N {
        let mut yk = truth_sensor.predict_observation(&x);
        for v in yk.iter_mut() {
            *v += rng.gaussian(R.sqrt());
        }
        let uk = 1.2 * (w * k as f64 * Ts).sin();
        u.push(uk);
        y.push(yk);
        x = model.zoh.Phi * x + model.zoh.Gamma * (uk + rng.gaussian(Q.sqrt()));
        truth.push(x); // x(t_{k+1}): what the estimate after sample k describes
    }
    let init = Estimate::new(x0, Matrix2::new(1e-12, 0.0, 0.0, 1e-3));

    let mut configs = Vec::new();
    for form in [UpdateForm::SequentialJoseph, UpdateForm::Information] {
        for use_ch in [[true, false, false, false], [true; 4]] {
            for jacobian in [Jacobian::PseudoLinear, Jacobian::Full] {
                for lin in [Linearisation::Fitted, Linearisation::Series] {
                    configs.push(Config { use_ch, jacobian, form, lin });
                }
            }
        }
    }
    let mut json_configs = Vec::new();
    println!(
        "stage EKF step (update + ZOH prediction), {N} samples x {PASSES} passes, chunks of {CHUNK} dependent steps"
    );
    println!(
        "{:>9} {:>9} {:>7} {:>7} {:>12} {:>9} {:>9} {:>13} {:>14}",
        "channels", "jacobian", "update", "C', C''", "median ns", "p10", "p90", "of it C', C''", "RMSE omega"
    );
    for c in &configs {
        let sensor = StageSensor::new(&geometry, c.use_ch, D_n, eta, R, c.jacobian)
            .expect("sensor")
            .with_update_form(c.form)
            .with_linearisation(c.lin);
        let ekf = StageEkf::new(model, sensor.clone());
        let n_ch = sensor.n_channels();
        // the estimates (once, untimed) for the parity check and the RMSE
        let mut est = init;
        let mut xs = Vec::with_capacity(N);
        let mut e2 = 0.0;
        for k in 0..N {
            est = ekf.step(&est, u[k], &y[k]).expect("filter step").0;
            e2 += (est.x[1] - truth[k][1]).powi(2);
            xs.push(est);
        }
        let rmse = (e2 / N as f64).sqrt();
        // timing: the filter step
        let (median, p10, p90) = time_chunks(|out| {
            let mut est = init;
            for chunk in 0..N / CHUNK {
                let t0 = Instant::now();
                for k in chunk * CHUNK..(chunk + 1) * CHUNK {
                    est = ekf.step(black_box(&est), black_box(u[k]), black_box(&y[k])).expect("filter step").0;
                }
                out.push(t0.elapsed().as_nanos() as f64 / CHUNK as f64);
            }
            black_box(est);
        });
        // timing: the linearisation alone, at the a-priori angles the filter saw
        let prior_theta: Vec<f64> = std::iter::once(init.x[0]).chain(xs.iter().map(|e| e.x[0])).take(N).collect();
        let first = sensor.channels.iter().position(Option::is_some).expect("a channel");
        let (lin, _, _) = time_chunks(|out| {
            let mut carry = 0.0;
            for chunk in 0..N / CHUNK {
                let t0 = Instant::now();
                for th in &prior_theta[chunk * CHUNK..(chunk + 1) * CHUNK] {
                    let th = th + carry; // carry is 0 but the compiler cannot know: a chain
                    let cap = black_box(&sensor).derivatives(th);
                    carry = (cap[first].0 + cap[first].1) * 0.0;
                }
                out.push(t0.elapsed().as_nanos() as f64 / CHUNK as f64);
            }
            black_box(carry);
        });
        let fitted = c.lin == Linearisation::Fitted;
        let is_default = fitted && n_ch == 4 && c.jacobian == Jacobian::default() && c.form == UpdateForm::default();
        println!(
            "{n_ch:>9} {:>9} {:>7} {:>7} {median:>12.1} {p10:>9.1} {p90:>9.1} {lin:>13.1} {rmse:>14.4e}{}",
            jac_name(c.jacobian),
            form_name(c.form),
            if fitted { "fitted" } else { "series" },
            if is_default { "  (default)" } else { "" }
        );
        println!(
            "{} channels={n_ch} jacobian={} form={} median_ns={median:.3} p10_ns={p10:.3} p90_ns={p90:.3} linearisation_ns={lin:.3} linearisation={} default={}",
            if fitted { "RESULT" } else { "REFERENCE" },
            jac_name(c.jacobian),
            form_name(c.form),
            if fitted { "fitted" } else { "series" },
            if is_default { "yes" } else { "no" }
        );
        if !fitted {
            continue;
        }
        let mut s = String::new();
        let _ = write!(
            s,
            "{{\"use_ch\":[{}],\"jacobian\":\"{}\",\"form\":\"{}\",\"x\":[{}],\"P\":[{}]}}",
            c.use_ch.iter().map(|b| b.to_string()).collect::<Vec<_>>().join(","),
            jac_name(c.jacobian),
            form_name(c.form),
            xs.iter().map(|e| list([e.x[0], e.x[1]])).collect::<Vec<_>>().join(","),
            xs.iter().map(|e| list([e.P[(0, 0)], e.P[(0, 1)], e.P[(1, 1)]])).collect::<Vec<_>>().join(",")
        );
        json_configs.push(s);
    }
    println!("(real time at 10 MHz needs < 100 ns per step)");

    if let Some(path) = dump {
        let z = &model.zoh;
        let limits: Vec<String> = Channel::ALL
            .iter()
            .map(|&ch| {
                let l = geometry.limits(ch);
                list([l.w1, l.w2, l.w3, l.w4])
            })
            .collect();
        let json = format!(
            "{{\"Ts\":{Ts:?},\"omega_n\":{:?},\"zeta\":{:?},\"b_c\":{:?},\"Q\":{Q:?},\"R\":{R:?},\
             \"Phi\":[{},{}],\"Gamma\":{},\"Qd\":[{},{}],\
             \"eps0\":{EPS0:?},\"eps_r\":{:?},\"D_n\":{},\"eta\":{},\"limits\":[{}],\
             \"x0\":{},\"P0\":[{},{}],\"u\":{},\"y\":[{}],\"truth\":[{}],\"configs\":[{}]}}",
            params.omega_n,
            params.zeta,
            params.b_c,
            list([z.Phi[(0, 0)], z.Phi[(0, 1)]]),
            list([z.Phi[(1, 0)], z.Phi[(1, 1)]]),
            list([z.Gamma[0], z.Gamma[1]]),
            list([model.Qd[(0, 0)], model.Qd[(0, 1)]]),
            list([model.Qd[(1, 0)], model.Qd[(1, 1)]]),
            geometry.eps_r,
            list(D_n),
            list(eta),
            limits.join(","),
            list([init.x[0], init.x[1]]),
            list([init.P[(0, 0)], init.P[(0, 1)]]),
            list([init.P[(1, 0)], init.P[(1, 1)]]),
            list(u.iter().copied()),
            y.iter().map(|v| list(*v)).collect::<Vec<_>>().join(","),
            truth.iter().map(|v| list([v[0], v[1]])).collect::<Vec<_>>().join(","),
            json_configs.join(",")
        );
        std::fs::write(&path, json).unwrap_or_else(|e| panic!("cannot write {path}: {e}"));
        println!("data, model and estimates written to {path}");
    }
}
