"""Fabricated devices (SPEC §3.9, `device_seed`) through the FMUs, from outside: every plant and
circuit FMU declares the fixed Integer parameter `device_seed` (default 0, the nominal design);
0 set explicitly is bit for bit the default; a seed gives one device, the same on every run; two
seeds give two devices; a scanner drawn from its tolerances rings at its own frequency, within
what its tolerance table allows (mjcf/<device>/README.md); a negative seed is fmi2Error naming it.
(That the plant and its circuit draw the same electrodes for one seed is checked from Rust:
fmu-estimator/tests/devices.rs; the draws themselves: plant-models/tests/devices.rs.)"""
import math

import numpy as np
import pytest

import fmi2_ctypes as F
from fmi2_ctypes import ERROR, OK
from memscosim import plants as P
from test_plants import Plant, fmu_file

DEVICE_FMUS = ['PiezoStagePlant', 'MicroScannerPlant', 'ParallelPlateSensor', 'CombSensor', 'AmdmCircuit']


@pytest.fixture(scope='module')
def fmus(tmp_path_factory):
    return {i: F.FMU(fmu_file(i), tmp_path_factory.mktemp(i)) for i in DEVICE_FMUS}


@pytest.mark.parametrize('ident', DEVICE_FMUS)
def test_device_seed_is_a_fixed_integer_parameter_defaulting_to_the_design(fmus, ident):
    v = fmus[ident].by_name['device_seed']
    assert (v.access, v.causality, v.variability, v.start, v.min) == ('Integer', 'parameter', 'fixed', 0, 0)


# a short run of each FMU with inputs that exercise its device: (params, inputs, value(k), outputs, h, n)
def _case(ident):
    if ident == 'PiezoStagePlant':
        return ({}, ['u_tilt_y'], lambda k: (math.sin(2 * math.pi * 1714.5 * k * 1.6e-6),), ['theta_y', 'theta_x', 'z'], 1.6e-6, 600)
    if ident == 'MicroScannerPlant':
        return (dict(model='scanner_ch4', theta_start=1e-3, T_noise=0.0), ['v_drive'], lambda k: (20.0,), ['theta', 'torque', 'C_drive'], 2e-6, 400)
    if ident == 'ParallelPlateSensor':
        return (dict(eta=-2.4e7, k_ft=2e-8, noise_sigma=0.0), ['theta_y', 'omega_y', 'du_drive'],
                lambda k: (1e-4 * math.sin(k / 20), 5e-3 * math.cos(k / 20), 1e3), ['y_1A', 'y_1B', 'y_2A', 'y_2B', 'C_1A'], 1.6e-6, 50)
    if ident == 'CombSensor':
        return (dict(noise_sigma=0.0, k_ft=1e-8), ['theta', 'omega', 'dv_drive'],
                lambda k: (0.02 * math.sin(k / 10), 3.0, 1e4), ['y_cap', 'C_s'], 2e-6, 50)
    return (dict(noise_sigma=0.0, C1=3e-12, theta1=0.03, C0=3e-12, theta0=0.2), ['theta', 'omega', 'v_drive'],
            lambda k: (0.02 * math.sin(k / 50), 0.0, 30.0), ['y_cap', 'v_o1'], 1e-7, 300)


def _run(fmus, ident, **extra):
    params, inputs, value, outputs, h, n = _case(ident)
    p = Plant(fmus[ident], ident, **params, **extra)
    try:
        return p.run(n, h, inputs, outputs, value)
    finally:
        p.free()


@pytest.mark.parametrize('ident', DEVICE_FMUS)
def test_a_seed_is_one_device_and_zero_is_the_design(fmus, ident):
    default = _run(fmus, ident)
    assert np.array_equal(_run(fmus, ident, device_seed=0), default)
    a = _run(fmus, ident, device_seed=4)
    assert np.array_equal(_run(fmus, ident, device_seed=4), a), 'a seed must give the same device every time'
    b = _run(fmus, ident, device_seed=5)
    for r in (a, b):
        dev = np.max(np.abs(r - default), axis=0) / np.maximum(np.max(np.abs(default), axis=0), 1e-300)
        # every output that depends on the device moves, by no more than the tolerances allow
        assert np.all(dev > 1e-6), (ident, dev)
        assert np.all(dev < 1.0), (ident, dev)
    assert not np.array_equal(a, b)
    print(f'\n{ident}: max relative output change of devices 4 and 5 against the design: '
          + ', '.join(f'{x:.2e}' for x in np.max(np.abs(a - default), axis=0) / np.max(np.abs(default), axis=0)))


def test_a_fabricated_scanner_rings_at_its_own_frequency(fmus):
    """scanner_ch4 without bias: the ring-down frequency is sqrt(k/J)/2pi of the device; the
    stiffness (5 %) and inertia (2 %) tolerances spread it by about 2.7 % (1 sigma)."""
    h, n = 2e-6, 6000
    f = {}
    for seed in (0, 1, 2, 3):
        p = Plant(fmus['MicroScannerPlant'], f'ring{seed}', model='scanner_ch4', theta_start=1e-3, V_bias=0.0, T_noise=0.0,
                  device_seed=seed)
        r = p.run(n, h, ['v_drive'], ['theta'], lambda k: (0.0,))[:, 0]
        p.free()
        f[seed] = P.fit_ringdown((np.arange(n) + 1) * h, r)['f_n']
    print('\nscanner_ch4 ring-down by device: ' + ', '.join(f'seed {s}: {x:.3f} Hz' for s, x in f.items()))
    assert abs(f[0] / 624.6 - 1) < 1e-3
    for s in (1, 2, 3):
        assert 1e-4 < abs(f[s] / f[0] - 1) < 3 * math.hypot(0.05, 0.02) / 2 * 1.05, (s, f[s], f[0])


@pytest.mark.parametrize('ident', DEVICE_FMUS)
def test_a_negative_device_seed_is_refused_with_its_value(fmus, ident):
    inst = fmus[ident].instantiate('neg')
    try:
        assert inst.setup(0.0) == OK and inst.enter() == OK
        vr = fmus[ident].by_name['device_seed'].vr
        assert inst.set('Integer', [vr], [-3]) == ERROR
        rec = inst.logger.find('device_seed', status=ERROR)
        assert rec and F.mentions_value(rec[-1].message, -3), inst.logger.dump()
    finally:
        inst.free()
