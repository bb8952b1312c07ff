//! The fixed-step master: FMUs of an SSP system loaded with the `fmi` crate, coupled by the
//! system's connections, stepped on the grid `t_k = t0 + k·h`.
//!
//! Two algorithms, both deterministic (the same package, parameters and seeds give the same
//! bits):
//!
//! - [`Algorithm::Spec`] — the ordering of SPEC §2 and of the project's fmpy masters
//!   (`python/memscosim/case_a/cosim.py`): at each communication point every output describes
//!   `t_k`. Outputs of components without direct feedthrough were read after their previous
//!   step (or after initialisation); then the feedthrough components (the annotation's
//!   `mc:Feedthrough`, algebraic sensing circuits) get their inputs and are read, in
//!   topological order; then every other component gets its inputs; then every component is
//!   stepped over `[t_k, t_k + h]` (each consumes the inputs set at `t_k`: zero-order hold) and
//!   the non-feedthrough outputs are read (they now describe `t_{k+1}`). No connection delays
//!   a signal by a step.
//! - [`Algorithm::Jacobi`] — what `fmpy.ssp.simulate_ssp` (fmpy 0.3.32) does, reproduced call
//!   for call so that both give the same bits: every connector starts at 0.0; per step, each
//!   component in document order gets its inputs, is stepped and read; then all connections
//!   copy outputs to inputs (every connection is one step late); time advances by a running
//!   sum `t += h` while `t < stop`.
//! - [`Algorithm::Parallel`] — the parallel schedule of the FMU Manipulation Toolbox's C
//!   container (`fmucontainer` 2.0, its default): in initialisation mode the outputs are read
//!   and copied along the connections into the inputs; after initialisation every output is
//!   read and copied again (connectors start at the outputs of `t_0`, not at 0.0);
//!   per step every component gets its inputs from those copies and is stepped over
//!   `[t_k, t_k + h]`, then every output is read and copied (every connection is one step
//!   late, as in Jacobi). `t_k = t_0 + k·h`.
//!
//! Recorded row k (one per step, `decimate` thins them): `time` = `t_k`, then every connector
//! of every component in document order, with the value it held when step k had been taken:
//! inputs as set for step k; outputs as read last (Spec: feedthrough outputs at `t_k`, the
//! others at `t_{k+1}`; Jacobi: as fmpy records them; Parallel: inputs as set for step k,
//! outputs at `t_{k+1}`).
//!
//! The stepping loop allocates nothing: value buffers are sized once, rows go into one
//! preallocated vector.
use std::collections::HashMap;
use std::ffi::CString;
use std::io::Write;
use std::time::Instant;

use crate::fmu::{Failed, Fmu, VarType};
use crate::ssp::{Kind, Package, Value};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algorithm {
    Spec,
    Jacobi,
    Parallel,
}

impl Algorithm {
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "spec" => Ok(Algorithm::Spec),
            "jacobi" | "fmpy-ssp" => Ok(Algorithm::Jacobi),
            "parallel" | "container" => Ok(Algorithm::Parallel),
            other => Err(format!("unknown master algorithm {other:?} (spec | jacobi | parallel)")),
        }
    }
}

/// What to run; `None` fields come from the package (annotation, DefaultExperiment).
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub stop_time: Option<f64>,
    pub step_size: Option<f64>,
    pub algorithm: Option<Algorithm>,
    /// `component.variable=value` settings applied after the package's parameter sets
    pub overrides: Vec<(String, String)>,
    /// keep every n-th row (1: all; 0: none — for throughput runs)
    pub decimate: usize,
}

struct Component {
    /// the FMU, FMI 2.0 or 3.0 (crate::fmu); its variables in `fmu.vars`
    fmu: Fmu,
    name: String,
    feedthrough: bool,
    in_vr: Vec<u32>,
    /// slot of each input connector
    in_slot: Vec<usize>,
    /// slot each input takes its value from
    in_src: Vec<usize>,
    in_buf: Vec<f64>,
    out_vr: Vec<u32>,
    out_slot: Vec<usize>,
    out_buf: Vec<f64>,
}

/// The result of a run: column names and the recorded rows (row-major).
#[derive(Clone, Debug)]
pub struct Run {
    pub columns: Vec<String>,
    pub data: Vec<f64>,
    pub steps: u64,
    pub simulated: f64,
    pub wall_seconds: f64,
    pub algorithm: Algorithm,
    pub step_size: f64,
}

impl Run {
    pub fn rows(&self) -> usize {
        self.data.len() / self.columns.len().max(1)
    }
    /// Simulated seconds per wall-clock second of the stepping loop.
    pub fn throughput(&self) -> f64 {
        self.simulated / self.wall_seconds
    }
    /// CSV: header `time,<component>.<connector>,…`; values printed with `{:?}`, which
    /// round-trips every f64 exactly.
    pub fn write_csv(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "{}", self.columns.join(","))?;
        for row in self.data.chunks(self.columns.len()) {
            let mut first = true;
            for x in row {
                if !first {
                    w.write_all(b",")?;
                }
                first = false;
                write!(w, "{x:?}")?;
            }
            w.write_all(b"\n")?;
        }
        Ok(())
    }
}

/// OK and Warning go on (a warning reached the log already); anything else stops the run.
fn status(what: impl FnOnce() -> String, r: Result<(), Failed>) -> Result<(), String> {
    r.map_err(|e| format!("{} failed: {e} (the FMU's log above names the cause)", what()))
}

fn set_value(c: &mut Component, var: &str, value: &Value) -> Result<(), String> {
    let &(t, vr) = c.fmu.vars.get(var).ok_or_else(|| format!("{}: the FMU has no variable {var}", c.name))?;
    let what = || format!("{}: setting {var} = {value:?}", c.name);
    match (t, value) {
        (VarType::Real, Value::Real(x)) => status(what, c.fmu.set_real(&[vr], &[*x])),
        (VarType::Real, Value::Integer(x)) => status(what, c.fmu.set_real(&[vr], &[*x as f64])),
        (VarType::Integer, Value::Integer(x)) => status(what, c.fmu.set_integer(&[vr], &[*x])),
        (VarType::Boolean, Value::Boolean(x)) => status(what, c.fmu.set_boolean(&[vr], &[*x])),
        (VarType::String, Value::String(s)) => {
            let cs = CString::new(s.as_str()).map_err(|_| format!("{}: {var}: a string with a NUL byte", c.name))?;
            status(what, c.fmu.set_string(&[vr], &[cs]))
        }
        _ => Err(format!("{}: {var} is {t:?} but the parameter set gives {value:?}", c.name)),
    }
}

/// Parses a command-line value for variable `var` of component `c`.
fn parse_override(c: &Component, var: &str, s: &str) -> Result<Value, String> {
    let &(t, _) = c.fmu.vars.get(var).ok_or_else(|| format!("{}: the FMU has no variable {var}", c.name))?;
    let bad = |e: &dyn std::fmt::Display| format!("{}.{var}={s}: {e}", c.name);
    Ok(match t {
        VarType::Real => Value::Real(s.parse().map_err(|e| bad(&e))?),
        VarType::Integer => Value::Integer(s.parse().map_err(|e| bad(&e))?),
        VarType::Boolean => Value::Boolean(match s {
            "true" | "1" => true,
            "false" | "0" => false,
            _ => return Err(bad(&"not a Boolean (true/false)")),
        }),
        VarType::String => Value::String(s.to_owned()),
    })
}

/// Runs the system of `pkg`.
pub fn run(pkg: &Package, opt: &Options) -> Result<Run, String> {
    let sys = &pkg.system;
    let algorithm = match opt.algorithm {
        Some(a) => a,
        None => Algorithm::parse(sys.master.algorithm.as_deref().unwrap_or("spec"))?,
    };
    let h = opt
        .step_size
        .or(sys.master.step_size)
        .ok_or("no step size: neither --step nor the master annotation's stepSize")?;
    if !(h.is_finite() && h > 0.0) {
        return Err(format!("step size {h} must be positive"));
    }
    let t0 = sys.start_time;
    let stop =
        opt.stop_time.or(sys.stop_time).ok_or("no stop time: neither --stop-time nor DefaultExperiment/@stopTime")?;
    for f in &sys.master.feedthrough {
        if !sys.components.iter().any(|c| &c.name == f) {
            return Err(format!("mc:Feedthrough names {f}, which is not a component"));
        }
    }

    // slots: one per connector, document order (fmpy's find_connectors order)
    let mut columns = vec!["time".to_owned()];
    let mut slot_of: HashMap<(String, String), usize> = HashMap::new();
    let mut kind_of: Vec<Kind> = Vec::new();
    for c in &sys.components {
        for k in &c.connectors {
            slot_of.insert((c.name.clone(), k.name.clone()), kind_of.len());
            kind_of.push(k.kind.clone());
            columns.push(format!("{}.{}", c.name, k.name));
        }
    }
    // the source slot of every input connector
    let mut src_of: HashMap<usize, usize> = HashMap::new();
    for (ci, c) in sys.components.iter().enumerate() {
        for k in c.connectors.iter().filter(|k| k.kind == Kind::Input) {
            let me = (Some(c.name.as_str()), k.name.as_str());
            let other = sys.connections.iter().find_map(|x| {
                let s = (x.start_element.as_deref(), x.start_connector.as_str());
                let e = (x.end_element.as_deref(), x.end_connector.as_str());
                if e == me {
                    Some(s)
                } else if s == me {
                    Some(e)
                } else {
                    None
                }
            });
            let (el, con) = other.ok_or_else(|| format!("input {}.{} is not connected", c.name, k.name))?;
            let el = el.ok_or_else(|| format!("input {}.{} is connected to the system boundary", c.name, k.name))?;
            let s = *slot_of.get(&(el.to_owned(), con.to_owned())).ok_or_else(|| {
                format!("connection to {}.{}: {el}.{con} is not a declared connector", c.name, k.name)
            })?;
            if kind_of[s] != Kind::Output {
                return Err(format!("input {}.{} is connected to {el}.{con}, which is not an output", c.name, k.name));
            }
            src_of.insert(slot_of[&(sys.components[ci].name.clone(), k.name.clone())], s);
        }
    }

    // load and instantiate
    let mut comps: Vec<Component> = Vec::new();
    for c in &sys.components {
        let fmu = Fmu::load(&c.name, &c.source, pkg.file(&c.source)?)?;
        let mut comp = Component {
            fmu,
            name: c.name.clone(),
            feedthrough: sys.master.feedthrough.contains(&c.name),
            in_vr: Vec::new(),
            in_slot: Vec::new(),
            in_src: Vec::new(),
            in_buf: Vec::new(),
            out_vr: Vec::new(),
            out_slot: Vec::new(),
            out_buf: Vec::new(),
        };
        for k in &c.connectors {
            let &(t, vr) = comp
                .fmu
                .vars
                .get(&k.name)
                .ok_or_else(|| format!("{}: connector {} is not a variable of {}", c.name, k.name, c.source))?;
            let slot = slot_of[&(c.name.clone(), k.name.clone())];
            match k.kind {
                Kind::Input | Kind::Output if t != VarType::Real => {
                    return Err(format!("{}.{}: only Real connectors are coupled (it is {t:?})", c.name, k.name));
                }
                Kind::Input => {
                    comp.in_vr.push(vr);
                    comp.in_slot.push(slot);
                    comp.in_src.push(src_of[&slot]);
                }
                Kind::Output => {
                    comp.out_vr.push(vr);
                    comp.out_slot.push(slot);
                }
                _ => {
                    return Err(format!(
                        "{}.{}: connector kind {:?} is not coupled by the runner",
                        c.name, k.name, k.kind
                    ))
                }
            }
        }
        comp.in_buf = vec![0.0; comp.in_vr.len()];
        comp.out_buf = vec![0.0; comp.out_vr.len()];
        comps.push(comp);
    }

    // parameters: the package's sets, then the overrides; before initialisation (as fmpy.ssp)
    let index: HashMap<String, usize> = comps.iter().enumerate().map(|(i, c)| (c.name.clone(), i)).collect();
    let split = |full: &str| -> Result<(usize, String), String> {
        let (c, v) =
            full.split_once('.').ok_or_else(|| format!("parameter {full}: expected <component>.<variable>"))?;
        let i = *index.get(c).ok_or_else(|| format!("parameter {full}: no component {c}"))?;
        Ok((i, v.to_owned()))
    };
    let mut settings: Vec<(usize, String, Value)> = Vec::new();
    for p in &sys.parameters {
        let (i, v) = split(&p.name)?;
        settings.push((i, v, p.value.clone()));
    }
    for (k, s) in &opt.overrides {
        let (i, v) = split(k)?;
        let val = parse_override(&comps[i], &v, s)?;
        settings.push((i, v, val));
    }
    for c in comps.iter_mut() {
        let name = c.name.clone();
        let f = c.fmu.function("SetupExperiment");
        status(|| format!("{name}: {f}"), c.fmu.setup_experiment(t0))?;
    }
    for (i, v, val) in &settings {
        set_value(&mut comps[*i], v, val)?;
    }
    if algorithm == Algorithm::Parallel {
        // the container's initialisation: every component in initialisation mode, the outputs
        // read there copied along the connections into the inputs, then every one leaves it
        for c in comps.iter_mut() {
            let name = c.name.clone();
            let f = c.fmu.function("EnterInitializationMode");
            status(|| format!("{name}: {f}"), c.fmu.enter_initialization_mode())?;
        }
        let mut init = vec![0.0f64; kind_of.len()];
        for c in comps.iter_mut() {
            read_outputs(c, &mut init, t0)?;
        }
        for c in comps.iter_mut() {
            for i in 0..c.in_slot.len() {
                init[c.in_slot[i]] = init[c.in_src[i]];
            }
            write_inputs(c, &mut init, false, t0)?;
        }
        for c in comps.iter_mut() {
            let name = c.name.clone();
            let f = c.fmu.function("ExitInitializationMode");
            status(|| format!("{name}: {f}"), c.fmu.exit_initialization_mode())?;
        }
    } else {
        for c in comps.iter_mut() {
            let name = c.name.clone();
            let f = c.fmu.function("EnterInitializationMode");
            status(|| format!("{name}: {f}"), c.fmu.enter_initialization_mode())?;
            let f = c.fmu.function("ExitInitializationMode");
            status(|| format!("{name}: {f}"), c.fmu.exit_initialization_mode())?;
        }
    }

    let ncol = columns.len();
    let mut slots = vec![0.0f64; kind_of.len()];
    let wall = Instant::now();
    let (data, steps, simulated) = match algorithm {
        Algorithm::Spec => run_spec(&mut comps, &mut slots, t0, stop, h, opt.decimate, ncol)?,
        Algorithm::Jacobi => run_jacobi(&mut comps, &mut slots, t0, stop, h, opt.decimate, ncol)?,
        Algorithm::Parallel => run_parallel(&mut comps, &mut slots, t0, stop, h, opt.decimate, ncol)?,
    };
    let wall_seconds = wall.elapsed().as_secs_f64();
    for c in comps.iter_mut() {
        let name = c.name.clone();
        let f = c.fmu.function("Terminate");
        status(|| format!("{name}: {f}"), c.fmu.terminate())?;
    }
    Ok(Run { columns, data, steps, simulated, wall_seconds, algorithm, step_size: h })
}

fn read_outputs(c: &mut Component, slots: &mut [f64], t: f64) -> Result<(), String> {
    if c.out_vr.is_empty() {
        return Ok(());
    }
    if let Err(e) = c.fmu.get_real(&c.out_vr, &mut c.out_buf) {
        return Err(format!("{}: {} at t = {t:?} returned {e}", c.name, c.fmu.function("GetReal")));
    }
    for (s, x) in c.out_slot.iter().zip(&c.out_buf) {
        slots[*s] = *x;
    }
    Ok(())
}

/// Inputs from their sources' slots (Spec) or from their own slots (Jacobi).
fn write_inputs(c: &mut Component, slots: &mut [f64], from_source: bool, t: f64) -> Result<(), String> {
    if c.in_vr.is_empty() {
        return Ok(());
    }
    for i in 0..c.in_vr.len() {
        let x = if from_source { slots[c.in_src[i]] } else { slots[c.in_slot[i]] };
        c.in_buf[i] = x;
        slots[c.in_slot[i]] = x;
    }
    c.fmu
        .set_real(&c.in_vr, &c.in_buf)
        .map_err(|e| format!("{}: {} at t = {t:?} returned {e}", c.name, c.fmu.function("SetReal")))
}

fn step(c: &mut Component, t: f64, h: f64) -> Result<(), String> {
    c.fmu.do_step(t, h).map_err(|e| format!("{}: {}({t:?}, {h:?}) returned {e}", c.name, c.fmu.function("DoStep")))
}

fn record(data: &mut Vec<f64>, t: f64, slots: &[f64]) {
    data.push(t);
    data.extend_from_slice(slots);
}

/// Feedthrough components in an order where each comes after the feedthrough components it
/// reads from; an algebraic loop is an error.
fn feedthrough_order(comps: &[Component]) -> Result<Vec<usize>, String> {
    let ft: Vec<usize> = (0..comps.len()).filter(|&i| comps[i].feedthrough).collect();
    let owner = |slot: usize| comps.iter().position(|c| c.out_slot.contains(&slot));
    let mut done: Vec<usize> = Vec::new();
    while done.len() < ft.len() {
        let next = ft.iter().copied().find(|&i| {
            !done.contains(&i)
                && comps[i].in_src.iter().all(|&s| match owner(s) {
                    Some(o) => !comps[o].feedthrough || done.contains(&o),
                    None => true,
                })
        });
        match next {
            Some(i) => done.push(i),
            None => {
                let names: Vec<&str> =
                    ft.iter().filter(|i| !done.contains(i)).map(|&i| comps[i].name.as_str()).collect();
                return Err(format!("algebraic loop between the feedthrough components {names:?}"));
            }
        }
    }
    Ok(done)
}

fn run_spec(
    comps: &mut [Component],
    slots: &mut [f64],
    t0: f64,
    stop: f64,
    h: f64,
    decimate: usize,
    ncol: usize,
) -> Result<(Vec<f64>, u64, f64), String> {
    let n = ((stop - t0) / h).round() as u64;
    let order = feedthrough_order(comps)?;
    let rest: Vec<usize> = (0..comps.len()).filter(|i| !comps[*i].feedthrough).collect();
    let mut data = Vec::with_capacity((n as usize).checked_div(decimate).map_or(0, |r| (r + 1) * ncol));
    for c in comps.iter_mut().filter(|c| !c.feedthrough) {
        read_outputs(c, slots, t0)?; // x(t_0)
    }
    for k in 0..n {
        let t = t0 + k as f64 * h;
        for &i in &order {
            write_inputs(&mut comps[i], slots, true, t)?;
            read_outputs(&mut comps[i], slots, t)?;
        }
        for &i in &rest {
            write_inputs(&mut comps[i], slots, true, t)?;
        }
        for c in comps.iter_mut() {
            step(c, t, h)?;
        }
        for &i in &rest {
            read_outputs(&mut comps[i], slots, t + h)?;
        }
        if decimate > 0 && k % decimate as u64 == 0 {
            record(&mut data, t, slots);
        }
    }
    Ok((data, n, n as f64 * h))
}

fn run_jacobi(
    comps: &mut [Component],
    slots: &mut [f64],
    t0: f64,
    stop: f64,
    h: f64,
    decimate: usize,
    ncol: usize,
) -> Result<(Vec<f64>, u64, f64), String> {
    // fmpy.ssp.simulate_ssp: connector values start at 0.0, time is a running sum
    let est = ((stop - t0) / h).ceil().max(0.0) as usize + 1;
    let mut data = Vec::with_capacity(est.checked_div(decimate).map_or(0, |r| (r + 1) * ncol));
    let links: Vec<(usize, usize)> =
        comps.iter().flat_map(|c| c.in_src.iter().copied().zip(c.in_slot.iter().copied())).collect();
    let mut time = t0;
    let mut k: u64 = 0;
    while time < stop {
        for c in comps.iter_mut() {
            write_inputs(c, slots, false, time)?;
            step(c, time, h)?;
            read_outputs(c, slots, time + h)?;
        }
        for &(src, dst) in &links {
            slots[dst] = slots[src];
        }
        if decimate > 0 && k % decimate as u64 == 0 {
            record(&mut data, time, slots);
        }
        time += h;
        k += 1;
    }
    Ok((data, k, time - t0))
}

fn run_parallel(
    comps: &mut [Component],
    slots: &mut [f64],
    t0: f64,
    stop: f64,
    h: f64,
    decimate: usize,
    ncol: usize,
) -> Result<(Vec<f64>, u64, f64), String> {
    let n = ((stop - t0) / h).round() as u64;
    let mut data = Vec::with_capacity((n as usize).checked_div(decimate).map_or(0, |r| (r + 1) * ncol));
    let links: Vec<(usize, usize)> =
        comps.iter().flat_map(|c| c.in_src.iter().copied().zip(c.in_slot.iter().copied())).collect();
    let copy = |slots: &mut [f64]| {
        for &(src, dst) in &links {
            slots[dst] = slots[src];
        }
    };
    for c in comps.iter_mut() {
        read_outputs(c, slots, t0)?; // the outputs of t_0, after initialisation
    }
    copy(slots);
    for k in 0..n {
        let t = t0 + k as f64 * h;
        for c in comps.iter_mut() {
            write_inputs(c, slots, false, t)?;
        }
        for c in comps.iter_mut() {
            step(c, t, h)?;
        }
        for c in comps.iter_mut() {
            read_outputs(c, slots, t + h)?;
        }
        copy(slots);
        if decimate > 0 && k % decimate as u64 == 0 {
            record(&mut data, t, slots);
        }
    }
    Ok((data, n, n as f64 * h))
}
