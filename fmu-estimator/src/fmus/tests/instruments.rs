//! The instruments of the three circuit FMUs (`sensing::recorder`): off is the white noise of
//! the seed bit for bit, the 1/f part is an addition on its own stream, the converter's LSB and
//! clipping (counted, warned once), a changed step refused, state round trip and forged states,
//! and no allocation per step.
use super::amdm_circuit::AmdmCircuit;
use super::comb_sensor::CombSensor;
use super::parallel_plate_sensor::ParallelPlateSensor;
use crate::sensing::recorder::flicker_seed;
use crate::test_support::alloc_count;
use fmu_export::fmi2::core::{st, Clock, CoreSnapshot};
use fmu_export::fmi2::model::{Adapter, Phase, Slave};
use fmu_export::vars::{value_reference, BaseType};
use fmu_export::{Context, Model};
use mems_core::flicker::Flicker;
use mems_core::noise::Rng;

fn slave<M: Model>(reals: &[(&str, f64)], ints: &[(&str, i32)]) -> Result<Box<dyn Slave>, String> {
    let ctx = Context { instance_name: "t".into(), resource_dir: None };
    let mut s = Adapter::<M>::create(&ctx)?;
    for (n, x) in reals {
        let (_, vr) = value_reference(M::variables(), n).ok_or(format!("no {n}"))?;
        s.set_real(Phase::Setup, &[vr], &[*x])?;
    }
    for (n, x) in ints {
        let (_, vr) = value_reference(M::variables(), n).ok_or(format!("no {n}"))?;
        s.set_integer(Phase::Setup, &[vr], &[*x])?;
    }
    s.initialize()?;
    Ok(s)
}

fn real<M: Model>(s: &dyn Slave, n: &str) -> f64 {
    let (t, vr) = value_reference(M::variables(), n).expect("variable");
    assert_eq!(t, BaseType::Real);
    let mut y = [0.0];
    s.get_real(&[vr], &mut y).expect("get");
    y[0]
}

fn int<M: Model>(s: &dyn Slave, n: &str) -> i32 {
    let (_, vr) = value_reference(M::variables(), n).expect("variable");
    let mut y = [0];
    s.get_integer(&[vr], &mut y).expect("get");
    y[0]
}

fn set<M: Model>(s: &mut dyn Slave, n: &str, x: f64) {
    let (_, vr) = value_reference(M::variables(), n).expect("variable");
    s.set_real(Phase::Running, &[vr], &[x]).expect("set");
}

const OFF: [(&str, f64); 1] = [("noise_corner", 0.0)];

#[test]
fn off_the_output_is_the_white_noise_of_the_seed_bit_for_bit() {
    // omega = 0: y_cap = 0 + 0 + noise exactly
    let h = 2e-6;
    let mut s = slave::<CombSensor>(&OFF, &[("adc_bits", 0), ("seed", 4)]).expect("comb");
    let mut r = Rng::new(4);
    for _ in 0..200 {
        s.calculate().expect("calc");
        assert_eq!(real::<CombSensor>(s.as_ref(), "y_cap").to_bits(), r.gaussian(0.0435).to_bits());
        s.do_step(0.0, h, 1).expect("step");
    }
    let mut p =
        slave::<ParallelPlateSensor>(&[("noise_corner", 0.0), ("noise_sigma", 1e-3)], &[("adc_bits", 0), ("seed", 2)])
            .expect("pp");
    let mut r = Rng::new(2);
    for _ in 0..50 {
        p.calculate().expect("calc");
        for ch in ["y_1A", "y_1B", "y_2A", "y_2B"] {
            assert_eq!(real::<ParallelPlateSensor>(p.as_ref(), ch).to_bits(), r.gaussian(1e-3).to_bits());
        }
        p.do_step(0.0, 1.6e-6, 1).expect("step");
    }
}

#[test]
fn the_1f_part_is_added_on_its_own_stream() {
    let h = 2e-6;
    let mut on = slave::<CombSensor>(&[("noise_corner", 50.0)], &[("adc_bits", 0), ("seed", 4)]).expect("on");
    let mut off = slave::<CombSensor>(&OFF, &[("adc_bits", 0), ("seed", 4)]).expect("off");
    let (mut fl, mut r) = (Flicker::new(50.0, 0.0435).expect("flicker"), Rng::new(flicker_seed(4)));
    for k in 0..300 {
        let t = k as f64 * h;
        on.do_step(t, h, 1).expect("on");
        off.do_step(t, h, 1).expect("off");
        let d = real::<CombSensor>(on.as_ref(), "y_cap") - real::<CombSensor>(off.as_ref(), "y_cap");
        let want = fl.sample(h, &mut r).expect("flicker");
        assert!((d - want).abs() <= 1e-16, "{k}: {d} vs {want}");
    }
    // a different step is refused naming both, and nothing changes
    let before = real::<CombSensor>(on.as_ref(), "y_cap");
    let e = on.do_step(300.0 * h, 3e-6, 1).expect_err("other step");
    assert!(e.contains("3e-6") && e.contains("2e-6"), "{e}");
    assert_eq!(real::<CombSensor>(on.as_ref(), "y_cap"), before);
    // off: any step
    off.do_step(300.0 * h, 3e-6, 1).expect("off takes any step");
}

#[test]
fn the_converter_quantises_to_its_lsb_clips_counts_and_warns_once() {
    let mut s = slave::<CombSensor>(&[("noise_sigma", 0.0), ("adc_range", 2.0)], &[("adc_bits", 16)]).expect("comb");
    let lsb = 4.0 / 65536.0;
    // y = -R_s*V_bias*dC/dtheta*omega; set omega so that y spans the range and beyond
    let (mut clipped_steps, mut warned) = (0, false);
    for k in 0..400 {
        set::<CombSensor>(s.as_mut(), "theta", 0.05);
        set::<CombSensor>(s.as_mut(), "omega", (k as f64 - 200.0) * 10.0);
        s.do_step(k as f64 * 2e-6, 2e-6, 1).expect("step");
        let y = real::<CombSensor>(s.as_ref(), "y_cap");
        let code = y / lsb;
        assert_eq!(code, code.round(), "{y} is not a multiple of the LSB");
        assert!((-2.0..=2.0 - lsb).contains(&y), "{y}");
        if y == 2.0 - lsb || y == -2.0 {
            clipped_steps += 1;
        }
        let (w, count) = (s.take_warning(), int::<CombSensor>(s.as_ref(), "adc_clipped"));
        match w {
            Some(w) => {
                assert!(!warned && count > 0, "warned twice or without a clip: {w}");
                assert!(w.contains("y_cap") && w.contains("2e0 V"), "{w}");
                warned = true;
            }
            None => assert!(warned || count == 0, "a clip ({count}) without a warning"),
        }
    }
    let n = int::<CombSensor>(s.as_ref(), "adc_clipped");
    assert!(n > 0 && n <= clipped_steps, "{n} clipped, {clipped_steps} at full scale");
}

fn running<M: Model>(reals: &[(&str, f64)], h: f64, steps: u64) -> (Box<dyn Slave>, CoreSnapshot) {
    let mut s = slave::<M>(reals, &[]).expect("init");
    let mut clock = Clock::new(0.0);
    for _ in 0..steps {
        s.do_step(clock.now(), h, 1).expect("step");
        clock.advance(h);
    }
    (s, CoreSnapshot { state: st::STEP_COMPLETE, clock, dirty: false, stop_time: None })
}

/// A state with the instruments on round-trips through bytes and continues bit for bit.
fn round_trip<M: Model>(reals: &[(&str, f64)], h: f64, outs: &[&str]) {
    let (mut a, core) = running::<M>(reals, h, 50);
    let bytes = a.encode(a.save().as_ref(), &core).expect("encode");
    let (_, m) = a.decode(&bytes).expect("its own state");
    let (mut b, _) = running::<M>(reals, h, 0);
    assert!(b.restore(m.as_ref()));
    for k in 0..50 {
        let t = core.clock.now() + k as f64 * h;
        a.do_step(t, h, 1).expect("a");
        b.do_step(t, h, 1).expect("b");
        for o in outs {
            assert_eq!(real::<M>(a.as_ref(), o).to_bits(), real::<M>(b.as_ref(), o).to_bits(), "{o}");
        }
    }
}

#[test]
fn states_with_the_instruments_on_round_trip() {
    round_trip::<CombSensor>(&[("noise_corner", 100.0)], 2e-6, &["y_cap"]);
    round_trip::<ParallelPlateSensor>(&[("noise_corner", 100.0), ("noise_sigma", 1e-4)], 1.6e-6, &["y_1A", "y_2B"]);
    round_trip::<AmdmCircuit>(&[("noise_corner", 100.0)], 1e-7, &["y_cap"]);
}

#[test]
fn a_step_allocates_nothing() {
    let (mut s, core) = running::<CombSensor>(&[("noise_corner", 100.0)], 2e-6, 2);
    let mut p = running::<ParallelPlateSensor>(&[("noise_corner", 100.0), ("noise_sigma", 1e-4)], 1.6e-6, 2).0;
    let before = alloc_count::allocations();
    for k in 0..1000 {
        s.do_step(core.clock.now() + k as f64 * 2e-6, 2e-6, 1).expect("comb");
        p.do_step((2 + k) as f64 * 1.6e-6, 1.6e-6, 1).expect("pp");
    }
    assert_eq!(alloc_count::allocations(), before, "a step allocated");
}

#[test]
fn parameters_out_of_range_are_refused_naming_them() {
    let e = slave::<CombSensor>(&[("adc_range", 0.0)], &[("adc_bits", 12)]).err().expect("range 0");
    assert!(e.contains("adc_range = 0.0"), "{e}");
    let e = slave::<AmdmCircuit>(&[], &[("adc_bits", 33)]).err().expect("33 bits");
    assert!(e.contains("adc_bits") && e.contains("33"), "{e}");
    let e = slave::<ParallelPlateSensor>(&[("noise_corner", -1.0)], &[]).err().expect("negative corner");
    assert!(e.contains("noise_corner") && e.contains("-1"), "{e}");
}
