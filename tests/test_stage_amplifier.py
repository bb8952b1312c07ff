"""PiezoStagePlant's PZT drive amplifier and case A's master, from outside (fmpy and ctypes):

- ideal by default: v_amp is the held u_tilt_y, dv_amp 0; with a bandwidth a 1 V command step
  reaches the legs as 1 - e^(-t/tau), tau = 1/(2 pi f_b), and its noise gives v_amp the rms
  amp_noise sqrt(pi f_b / 2);
- negative and non-finite amp_bandwidth / amp_noise are refused by fmi2SetReal with fmi2Error and
  a message naming the variable and the value;
- case A's master (case_a.cosim.run): with the FMU's default plant the sensor gets the command u,
  du bit for bit as before; with instruments.PZT_AMPLIFIER it gets the electrodes' voltage and
  rate at t_k as the previous step left them (the left limit: the exact recursion of the lag over
  the held command), and its drive feedthrough k_ft du_drive uses them.
(The Rust side: plant-models/tests/stage_amplifier.rs — off bit for bit against a record of the
build before the amplifier, the 1700 Hz phase lag, states, forged states.)
"""
import math

import numpy as np
import pytest

import fmi2_ctypes as F
from memscosim import fmu_path
from memscosim.case_a import cosim as C
from memscosim.instruments import PZT_AMPLIFIER
from memscosim.slave import Slave

H = 1.6e-6


def _plant(**p):
    return Slave(fmu_path('PiezoStagePlant'), 'amp', **p)


def test_ideal_by_default_and_a_command_step_lags_with_tau():
    fb = PZT_AMPLIFIER['amp_bandwidth']
    tau = 1 / (2 * math.pi * fb)
    with _plant() as ideal, _plant(amp_bandwidth=fb) as lag:
        for s in (ideal, lag):
            s.set(u_tilt_y=1.0)
        v, dv = [], []
        for _ in range(10):
            for s in (ideal, lag):
                s.step(H)
            assert tuple(ideal.get('v_amp', 'dv_amp')) == (1.0, 0.0)
            v.append(lag.get('v_amp')[0])
            dv.append(lag.get('dv_amp')[0])
        # the legs' lagged voltage moves the stage less in the first steps
        assert abs(lag.get('theta_y')[0]) < abs(ideal.get('theta_y')[0])
    t = np.arange(1, 11) * H
    assert np.allclose(v, 1 - np.exp(-t / tau), rtol=0, atol=1e-12)
    assert np.allclose(dv, np.exp(-t / tau) / tau, rtol=1e-9, atol=0)


def test_the_noise_is_the_density_the_lag_band_limits():
    fb, d = PZT_AMPLIFIER['amp_bandwidth'], 1e-5
    n = 30_000
    with _plant(amp_bandwidth=fb, amp_noise=d, seed=3) as s:
        for _ in range(500):
            s.step(H)
        v = np.empty(n)
        for k in range(n):
            s.step(H)
            v[k] = s.get('v_amp')[0]
    want = d * math.sqrt(math.pi * fb / 2)
    # 30 000 samples correlated over tau = 4 steps: the rms scatters by ~0.8 %; the held samples
    # behind the exact lag are 0.27 % below the formula at h/tau = 0.25
    assert np.sqrt(np.mean(v ** 2)) == pytest.approx(want, rel=0.04)


@pytest.mark.parametrize('name,value', [('amp_bandwidth', -1.0), ('amp_noise', -1e-6),
                                        ('amp_bandwidth', math.nan), ('amp_noise', math.inf)])
def test_bad_values_are_refused_naming_the_variable(tmp_path, name, value):
    fmu = F.FMU(fmu_path('PiezoStagePlant'), tmp_path)
    inst = fmu.instantiate('bad')
    try:
        assert inst.setup(0.0) == F.OK and inst.enter() == F.OK
        assert inst.set_real([fmu.by_name[name].vr], [value]) == F.ERROR
        recs = [r for r in inst.logger.find('fmi2SetReal', name, status=F.ERROR) if F.mentions_value(r.message, value)]
        assert recs, inst.logger.dump()
    finally:
        inst.free()


def _chain(plant, k_ft=2e-8, n=1500):
    sensor = dict(noise_sigma=0.0, noise_corner=0.0, adc_bits=0, k_ft=k_ft)
    return C.run(n * C.TS, C.sine_drive(1.0, 1700.0), plant=plant, sensor=sensor, with_estimator=False)


def test_case_a_master_gives_the_sensor_the_electrodes_when_the_plant_has_a_bandwidth():
    r = _chain(dict(C.IDEAL_DRIVE))
    assert r['u_drive'].tobytes() == r['u'].tobytes() and r['du_drive'].tobytes() == r['du'].tobytes()
    on = dict(PZT_AMPLIFIER, amp_noise=0.0)
    a = _chain(on)
    # the left limit at t_k of the lag behind the held command: x_k = u_{k-1} + (x_{k-1} - u_{k-1}) e^{-h/tau};
    # the rate the sensor gets: its average over the sample period that ends at t_k, (x_k - x_{k-1})/h
    # (the master's choice; the instantaneous left-limit rate would be (u_{k-1} - x_k)/tau)
    tau = 1 / (2 * math.pi * on['amp_bandwidth'])
    e = math.exp(-C.TS / tau)
    u = a['u']
    x = np.zeros(len(u))
    for k in range(1, len(u)):
        x[k] = u[k - 1] + (x[k - 1] - u[k - 1]) * e
    rate = np.concatenate([[0.0], np.diff(x) / C.TS])
    assert np.allclose(a['u_drive'], x, rtol=0, atol=1e-12)
    assert np.allclose(a['du_drive'], rate, rtol=1e-9, atol=1e-6)
    # the sensor's feedthrough uses them: the same plant run without the feedthrough differs by
    # k_ft du_drive
    b = _chain(on, k_ft=0.0)
    assert np.array_equal(a['truth_theta'], b['truth_theta'])
    assert np.allclose(a['y'] - b['y'], 2e-8 * a['du_drive'][:, None], rtol=1e-9, atol=1e-15)
    # in steady state the step-averaged rate is the drive's du/dt times the discrete lag and difference
    # (1 - a) z^-1 (1 - z^-1) / ((1 - a z^-1) h j w) at z = e^{j w h}, a = e^{-h/tau}: 1.00 in magnitude at
    # 1700 Hz, behind by the lag's atan(f/f_b) and a sample
    w = 2 * math.pi * 1700.0
    z1 = np.exp(-1j * w * C.TS)
    g = (1 - e) * z1 * (1 - z1) / ((1 - e * z1) * C.TS * 1j * w)
    tail = slice(500, None)
    # du_drive = Re(g DU e^{jwt}) = g.real du + g.imag (d du/dt)/w, and (d du/dt)/w = -w u
    fit = np.linalg.lstsq(np.c_[a['du'][tail], -w * u[tail]], a['du_drive'][tail], rcond=None)[0]
    print(f'\nstep-averaged rate of the lag / du at 1700 Hz: {abs(g):.4f}, {-math.degrees(np.angle(g)):.2f} deg behind '
          f'(fitted {abs(fit[0] + 1j * fit[1]):.4f}, {-math.degrees(np.angle(fit[0] + 1j * fit[1])):.2f} deg)')
    assert abs(fit[0] - g.real) < 1e-4 and abs(fit[1] - g.imag) < 1e-4, (fit, g)
