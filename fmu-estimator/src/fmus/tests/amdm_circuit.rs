//! The layer's stages of accepting a serialized state, on this FMU: the variable values as a
//! set would have checked them, a state from before initialisation rebuilt from its values
//! only, a later one checked by `accept_state`.
use super::*;
use fmu_export::fmi2::core::{st, Clock, CoreSnapshot};
use fmu_export::fmi2::model::{Adapter, Phase, Slave};
use fmu_export::vars::value_reference;

const H: f64 = 1e-7;

fn running(steps: u64) -> (Box<dyn Slave>, CoreSnapshot) {
    let ctx = Context { instance_name: "t".into(), resource_dir: None };
    let mut s = Adapter::<AmdmCircuit>::create(&ctx).expect("create");
    s.initialize().expect("init");
    let (_, vr) = value_reference(AmdmCircuit::variables(), "omega").expect("omega");
    s.set_real(Phase::Running, &[vr], &[3.0]).expect("set omega");
    let mut clock = Clock::new(0.0);
    for _ in 0..steps {
        s.do_step(clock.now(), H, 1).expect("step");
        clock.advance(H);
    }
    (s, CoreSnapshot { state: st::STEP_COMPLETE, clock, dirty: false, stop_time: None })
}

fn forged(s: &dyn Slave, core: &CoreSnapshot, f: impl FnOnce(&mut AmdmCircuit)) -> Result<(), String> {
    let saved = s.save();
    let mut m = saved.downcast_ref::<AmdmCircuit>().expect("this model").clone();
    f(&mut m);
    s.decode(&s.encode(&m, core)?).map(|_| ())
}

#[test]
fn a_real_state_round_trips_and_continues_bit_for_bit() {
    let (mut a, core) = running(30);
    let bytes = a.encode(a.save().as_ref(), &core).expect("encode");
    let (core2, m) = a.decode(&bytes).expect("its own state");
    assert_eq!(core2, core);
    let (mut b, _) = running(0);
    assert!(b.restore(m.as_ref()));
    let (mut ya, mut yb) = ([0.0; 4], [0.0; 4]);
    for k in 0..20 {
        let t = core.clock.now() + k as f64 * H;
        a.do_step(t, H, 1).expect("a");
        b.do_step(t, H, 1).expect("b");
        a.get_real(&[0, 1, 2, 3], &mut ya).expect("get");
        b.get_real(&[0, 1, 2, 3], &mut yb).expect("get");
        assert_eq!(ya.map(f64::to_bits), yb.map(f64::to_bits));
    }
}

#[test]
fn forged_values_and_parts_are_refused() {
    let (s, core) = running(30);
    let needle = |r: Result<(), String>, n: &str| {
        let e = r.expect_err(n);
        assert!(e.contains(n), "{n}: {e}");
    };
    // stage 1: a parameter beyond its declared maximum (20 MHz x 2^16: one step took 23 s)
    needle(forged(s.as_ref(), &core, |m| m.p.f_internal = 20e6 * 65536.0), "f_internal");
    needle(forged(s.as_ref(), &core, |m| m.theta = f64::NAN), "theta");
    // stage 2: the parameters must initialise
    needle(forged(s.as_ref(), &core, |m| m.p.f_lp = 0.9 * m.p.f_c * 2.0), "its parameters are not valid");
    // stage 3: the chain against the one the parameters build, and the instance time
    needle(forged(s.as_ref(), &core, |m| m.chain = None), "no AMDM chain");
    let mut later = core;
    later.clock.n += 1000;
    needle(forged(s.as_ref(), &later, |_| {}), "grid index");
    needle(forged(s.as_ref(), &core, |m| m.nodes.y += 1.0), "output nodes");
    needle(
        forged(s.as_ref(), &core, |m| {
            m.noise_sigma = 0.0;
            m.noise = 1.0
        }),
        "without noise",
    );
}

/// A time beyond the grid's exact range (a forged clock of 1.2e225 s once made the grid
/// index saturate at i64::MAX and the sample loop wrap around for ever) is refused at once.
#[test]
fn a_step_beyond_the_grid_range_is_refused_not_run() {
    let (s, core) = running(0);
    let saved = s.save();
    let mut m = saved.downcast_ref::<AmdmCircuit>().expect("this model").clone();
    for t in [1.2e225, 1e9, -1e9] {
        let e = m.do_step(t, H, 1).expect_err("beyond the grid");
        assert!(e.contains("beyond the time range"), "{e}");
    }
    m.do_step(4e8, H, 1).expect("within the range at 20 MHz");
    assert_eq!(core.clock.now(), 0.0);
    // the chain itself, called directly, returns its last nodes instead of looping
    let mut chain = m.chain.clone().expect("initialised");
    let before = chain.nodes();
    assert_eq!(chain.advance(1.2e225, H, 0.0, 0.0, 0.0, 0.0, &|_| (1e-11, 0.0)), before);
}

#[test]
fn a_state_from_before_initialisation_is_rebuilt_from_its_values() {
    let (s, _) = running(0);
    let pre = CoreSnapshot { state: st::INIT_MODE, clock: Clock::new(0.0), dirty: true, stop_time: None };
    let saved = s.save();
    let mut m = saved.downcast_ref::<AmdmCircuit>().expect("this model").clone();
    m.seed = 7; // a variable: kept
    let bytes = s.encode(&m, &pre).expect("encode");
    let (_, back) = s.decode(&bytes).expect("accepted");
    let back = back.downcast_ref::<AmdmCircuit>().expect("this model");
    assert_eq!(back.seed, 7);
    assert!(back.chain.is_none(), "nothing but the variable values is taken from such a state");
    // a clock that has advanced cannot be from before initialisation
    let mut moved = pre;
    moved.clock.n = 3;
    moved.clock.h = H;
    assert!(s.decode(&s.encode(&m, &moved).expect("encode")).is_err());
}

#[test]
fn forged_instrument_states_are_refused() {
    let (s, core) = running(30);
    let needle = |r: Result<(), String>, n: &str| {
        let e = r.expect_err(n);
        assert!(e.contains(n), "{n}: {e}");
    };
    needle(forged(s.as_ref(), &core, |m| m.y_cap += 1e-3), "y_cap");
    needle(
        forged(s.as_ref(), &core, |m| m.recorder = Recorder::new(1, 0.013856, 10.0, 0, 0.0, 1).expect("r")),
        "the converter",
    );
    needle(
        forged(s.as_ref(), &core, |m| m.recorder = Recorder::new(2, 0.013856, 10.0, 16, 5.0, 1).expect("r")),
        "1/f banks",
    );
}

#[test]
fn y_cap_off_is_the_node_plus_the_noise_bit_for_bit() {
    let ctx = Context { instance_name: "t".into(), resource_dir: None };
    let mut m = AmdmCircuit::new(&ctx).expect("new");
    for v in AmdmCircuit::variables() {
        v.apply_start(&mut m);
    }
    m.noise_corner = 0.0;
    m.adc_bits = 0;
    m.omega = 3.0;
    m.initialize().expect("init");
    for k in 0..50 {
        m.do_step(k as f64 * H, H, 1).expect("step");
        assert_eq!(m.y_cap.to_bits(), (m.nodes.y + m.noise).to_bits());
    }
}
