"""The instruments of issue 15 through the FMUs, from outside (fmpy):

- the three circuit FMUs (ParallelPlateSensor, CombSensor, AmdmCircuit) with their instruments off
  (`noise_corner = 0`, `adc_bits = 0`) give bit for bit the records of the FMUs built before
  these parameters existed (tests/data/instruments_off.json, written by tests/instrument_records.py
  from commit 2f72fc8);
- with the defaults the recorded output is on the converter's LSB grid and within half an LSB
  plus the 1/f part of the off record (the white stream is the same);
- the converter clips at its end codes and counts the clipped samples in `adc_clipped`;
- the 1/f part has the spectrum S_w (1 + f_c/f) (Welch estimate against the formula);
- a communication step other than the first is refused with an error (the 1/f bank is built
  for one step) and the instance loses nothing;
- MicroScannerPlant's drive amplifier: ideal by default (v_amp = the command, dv_amp its rate),
  with a bandwidth the power cut decays with tau = 1/(2 pi f_b), and a settled drive gives the
  torque of the ideal amplifier.
(The Rust side: mems_core::{adc, flicker, amplifier} and fmu-estimator's fmus/tests/instruments.rs.)
"""
import json
import math
import os

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from memscosim import fmu_path
from memscosim.slave import Slave

import instrument_records as IR

DATA = os.path.join(os.path.dirname(__file__), 'data', 'instruments_off.json')
OFF = dict(noise_corner=0.0, adc_bits=0)


@pytest.mark.parametrize('name', list(IR.CASES))
def test_off_is_bit_for_bit_the_fmu_before_the_instruments(name):
    ref = json.load(open(DATA))[name]
    got = IR.record(fmu_path, name, OFF)
    assert got == ref, f'{name}: the first differing step is {next(i for i, (a, b) in enumerate(zip(got, ref)) if a != b)}'


DEFAULT_LSB = {'ParallelPlateSensor': 2 * 8e-3 / 2 ** 13, 'CombSensor': 2 * 2.0 / 2 ** 16, 'AmdmCircuit': 2 * 5.0 / 2 ** 16}


@pytest.mark.parametrize('name', list(IR.CASES))
def test_defaults_record_on_the_lsb_grid_near_the_off_record(name):
    lsb = DEFAULT_LSB[name]
    off = np.array([[float.fromhex(x) for x in r] for r in json.load(open(DATA))[name]])
    on = np.array([[float.fromhex(x) for x in r] for r in IR.record(fmu_path, name)])
    k = on / lsb
    assert np.allclose(k, np.round(k), rtol=0, atol=1e-6), 'recorded values are codes times the LSB'
    sigma = IR.CASES[name][1]['noise_sigma']
    # the 1/f part of a 10 Hz corner: ~24 octaves of variance S_w f_c ln 2 each, about 0.023 sigma
    # in all at these steps, far below the white noise
    assert np.max(np.abs(on - off)) < 0.5 * lsb + 0.15 * sigma, np.max(np.abs(on - off))
    assert np.std(on - off) < 0.5 * lsb + 0.05 * sigma


def test_the_converter_clips_at_its_end_codes_and_counts():
    h = 2e-6
    with Slave(fmu_path('CombSensor'), 'clip', noise_sigma=0.0, adc_bits=8, adc_range=0.1, C0=1.7e-12, theta0=0.1) as s:
        lsb = 0.2 / 256
        ys = []
        for k in range(800):                 # one period of the motion
            w = 2 * math.pi * 625.0
            s.set(theta=0.1 * math.sin(w * k * h), omega=0.1 * w * math.cos(w * k * h))
            ys.append(s.get('y_cap')[0])
            s.step(h)
        clipped = s.fmu.getInteger([s.vr['adc_clipped']])[0]
    ys = np.array(ys)
    assert ys.max() == pytest.approx(0.1 - lsb, abs=1e-15) and ys.min() == pytest.approx(-0.1, abs=1e-15)
    at_ends = int(np.sum((ys >= 0.1 - lsb) | (ys <= -0.1)))
    assert clipped > 0 and abs(clipped - at_ends) <= 2, (clipped, at_ends)


def test_the_one_over_f_part_has_the_stated_spectrum():
    from scipy.signal import welch
    h, n, sigma, fc = 1e-4, 1 << 17, 1.0, 200.0
    with Slave(fmu_path('CombSensor'), 'flicker', noise_sigma=sigma, noise_corner=fc, adc_bits=0, seed=11) as s:
        y = np.empty(n)
        for k in range(n):
            s.step(h)
            y[k] = s.get('y_cap')[0]
    f, p = welch(y, fs=1 / h, nperseg=1 << 13)
    sw = 2 * sigma ** 2 * h
    band = (f > 5.0) & (f < 500.0)
    ratio = p[band] / (sw * (1 + fc / f[band]))
    assert abs(np.median(ratio) - 1) < 0.08, np.median(ratio)
    # white at the top: the 1/f part has fallen far below the floor
    top = (f > 2000) & (f < 4000)
    assert abs(np.median(p[top] / sw) - 1) < 0.15


def test_a_changed_step_is_refused_and_loses_nothing():
    with Slave(fmu_path('CombSensor'), 'steps', noise_sigma=0.0435, noise_corner=10.0) as s:
        s.step(2e-6)
        y0 = s.get('y_cap')[0]
        with pytest.raises(FMICallException):
            s.fmu.doStep(currentCommunicationPoint=2e-6, communicationStepSize=4e-6)
        assert s.get('y_cap')[0] == y0


def _plant(**p):
    return Slave(fmu_path('MicroScannerPlant'), 'amp', model='scanner_ch4', T_noise=0.0, **p)


def test_the_plant_amplifier_is_ideal_by_default_and_decays_with_tau_at_a_cut():
    h, fb = 2e-6, 100e3
    tau = 1 / (2 * math.pi * fb)
    with _plant() as ideal, _plant(amp_bandwidth=fb) as lag:
        for s in (ideal, lag):
            s.set(v_drive=40.0, dv_drive=0.0)
            for _ in range(50):          # settle the amplifier (50 steps = 63 tau)
                s.step(h)
        va, dva = ideal.get('v_amp', 'dv_amp')
        assert (va, dva) == (40.0, 0.0)
        assert lag.get('v_amp')[0] == pytest.approx(40.0, rel=1e-12)
        assert lag.get('torque')[0] == pytest.approx(ideal.get('torque')[0], rel=1e-9)
        ideal.set(v_drive=10.0, dv_drive=5e5)
        assert tuple(ideal.get('v_amp', 'dv_amp')) == (10.0, 5e5)
        lag.set(v_drive=0.0, dv_drive=0.0)        # the cut
        v = [lag.get('v_amp')[0]]
        dv = [lag.get('dv_amp')[0]]
        for _ in range(3):
            lag.step(h)
            v.append(lag.get('v_amp')[0])
            dv.append(lag.get('dv_amp')[0])
    t = np.arange(4) * h
    assert np.allclose(v, 40.0 * np.exp(-t / tau), rtol=1e-9, atol=1e-12)
    assert np.allclose(dv, -40.0 / tau * np.exp(-t / tau), rtol=1e-9, atol=1e-6)
