//! Command line of the runner.
//!
//! ```text
//! cosim-runner run <package.ssp> [--stop-time T] [--step H] [--master spec|jacobi|parallel]
//!                  [--set component.variable=value]... [--out results.csv] [--decimate N]
//!                  [--log]
//! cosim-runner info <package.ssp>
//! ```
//! The package's FMUs may be FMI 2.0 or FMI 3.0 co-simulation FMUs, mixed (each one's
//! `fmiVersion` decides). `run` prints one summary line on stdout: steps, simulated time, wall time of the stepping
//! loop and the throughput (simulated seconds per wall second). FMU messages (warnings and
//! errors; with `--log` all) go to stderr.
use std::path::Path;
use std::process::ExitCode;

use cosim_runner::{run, Algorithm, Options, Package};

struct StderrLog {
    all: bool,
}

impl log::Log for StderrLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        self.all || m.level() <= log::Level::Warn
    }
    fn log(&self, r: &log::Record) {
        // the fmi crate forwards an FMI 2.0 FMU's logger with target = instance name, module
        // "logger"; an FMI 3.0 FMU's with target = the log category, module "fmu" (the crate
        // passes no instanceEnvironment, so the message does not say which instance sent it)
        let from_fmu = matches!(r.module_path(), Some("logger" | "fmu"));
        if from_fmu && self.enabled(r.metadata()) {
            eprintln!("[{}] {}: {}", r.level(), r.target(), r.args());
        }
    }
    fn flush(&self) {}
}

const USAGE: &str = "usage: cosim-runner run <package.ssp> [--stop-time T] [--step H] [--master spec|jacobi|parallel] \
[--set component.variable=value]... [--out results.csv] [--decimate N] [--log]\n       cosim-runner info <package.ssp>";

fn main() -> ExitCode {
    match main_() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("cosim-runner: {e}");
            ExitCode::FAILURE
        }
    }
}

fn main_() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (cmd, rest) = args.split_first().ok_or(USAGE)?;
    let (path, rest) = rest.split_first().ok_or(USAGE)?;
    let mut opt = Options { decimate: 1, ..Options::default() };
    let mut out: Option<String> = None;
    let mut all = false;
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        let mut val = || it.next().cloned().ok_or_else(|| format!("{a} needs a value\n{USAGE}"));
        match a.as_str() {
            "--stop-time" => opt.stop_time = Some(val()?.parse().map_err(|e| format!("--stop-time: {e}"))?),
            "--step" => opt.step_size = Some(val()?.parse().map_err(|e| format!("--step: {e}"))?),
            "--master" => opt.algorithm = Some(Algorithm::parse(&val()?)?),
            "--set" => {
                let v = val()?;
                let (k, x) =
                    v.split_once('=').ok_or_else(|| format!("--set {v}: expected component.variable=value"))?;
                opt.overrides.push((k.to_owned(), x.to_owned()));
            }
            "--out" => out = Some(val()?),
            "--decimate" => opt.decimate = val()?.parse().map_err(|e| format!("--decimate: {e}"))?,
            "--log" => all = true,
            other => return Err(format!("unknown argument {other}\n{USAGE}")),
        }
    }
    let logger: &'static StderrLog = Box::leak(Box::new(StderrLog { all }));
    log::set_logger(logger).map_err(|e| e.to_string())?;
    log::set_max_level(log::LevelFilter::Trace);

    let pkg = Package::open(Path::new(path))?;
    match cmd.as_str() {
        "info" => {
            let s = &pkg.system;
            println!("system {} (start {} s, stop {:?} s, master {:?})", s.name, s.start_time, s.stop_time, s.master);
            for c in &s.components {
                let k: Vec<String> = c.connectors.iter().map(|k| format!("{}:{:?}", k.name, k.kind)).collect();
                println!("  component {} <- {}: {}", c.name, c.source, k.join(" "));
            }
            for x in &s.connections {
                println!(
                    "  {}.{} -> {}.{}",
                    x.start_element.as_deref().unwrap_or(""),
                    x.start_connector,
                    x.end_element.as_deref().unwrap_or(""),
                    x.end_connector
                );
            }
            println!("  {} parameters", s.parameters.len());
            Ok(())
        }
        "run" => {
            if out.is_none() {
                opt.decimate = 0;
            }
            let r = run(&pkg, &opt)?;
            if let Some(p) = &out {
                let f = std::fs::File::create(p).map_err(|e| format!("{p}: {e}"))?;
                let mut w = std::io::BufWriter::new(f);
                r.write_csv(&mut w).map_err(|e| format!("{p}: {e}"))?;
            }
            println!(
                "{} {:?}: {} steps of {:?} s, {:.6} s simulated in {:.6} s wall: {:.6e} simulated s per wall s{}",
                pkg.system.name,
                r.algorithm,
                r.steps,
                r.step_size,
                r.simulated,
                r.wall_seconds,
                r.throughput(),
                out.map(|p| format!(", {} rows to {p}", r.rows())).unwrap_or_default()
            );
            Ok(())
        }
        _ => Err(USAGE.into()),
    }
}
