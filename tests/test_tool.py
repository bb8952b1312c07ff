"""`./run identify` (memscosim.tool, issue 16) on a device a user brings: a copy of our
MicroScannerPlant whose MJCF hinge is 10 % stiffer and 30 % more damped is identified as it is
(its ring-down frequency and decay, not the nominal device's), with the drive schedule scaled by
what the ring-down shows; the JSON names every parameter's source and the SSV holds the same set;
bad arguments are refused with a message naming them and write nothing."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from memscosim import devices, fmu_path, tool
from memscosim.slave import Slave
from foreign import scaled_joint

STIFF, DAMP = 1.10, 1.30


def foreign_scanner(tmp_path, stiff=STIFF, damp=DAMP):
    """MicroScannerPlant.fmu with scanner_ch4's hinge stiffness and damping scaled (a user's own
    MJCF inside our FMU)."""
    return scaled_joint('MicroScannerPlant', 'scanner_ch4.xml', tmp_path / 'MyScanner.fmu', stiff, damp)


def free_decay(path, n=40000, h=2e-6):
    """Frequency [Hz] and zeta of a plant FMU's noise-free ring-down over the power-cut record's
    80 ms from its 0.16 rad (zero crossings and the log decrement of the peaks; the sensing comb's
    bias makes the frequency depend on the amplitude by a few 0.1 %): the truth the
    identification is compared with."""
    with Slave(path, 'truth', model='scanner_ch4', theta_start=0.16, T_noise=0.0) as pl:
        th = np.empty(n)
        for k in range(n):
            pl.step(h)
            th[k] = pl.get('theta')[0]
    up = np.nonzero((th[:-1] < 0) & (th[1:] >= 0))[0]
    tc = (up + 1 - th[up + 1] / (th[up + 1] - th[up])) * h
    f = (len(tc) - 1) / (tc[-1] - tc[0])
    peaks = np.array([th[a:b].max() for a, b in zip(up[:-1], up[1:])])
    delta = np.polyfit(np.arange(len(peaks)), np.log(peaks), 1)[0]
    return f, -delta / (2 * math.pi)


@pytest.fixture(scope='module')
def brought_b(tmp_path_factory):
    d = tmp_path_factory.mktemp('tool_b')
    plant = foreign_scanner(d)
    doc = tool.identify('b', plant, str(d / 'my_b.json'), log=lambda m: None)
    return d, plant, doc


def test_a_foreign_scanner_is_identified_as_it_is(brought_b):
    d, plant, doc = brought_b
    f_true, z_true = free_decay(plant)
    f_nom, z_nom = free_decay(fmu_path('MicroScannerPlant'))
    p = doc['parameters']
    f_id = p['omega_n'] / (2 * math.pi)
    print(f"\nforeign scanner: f_n identified {f_id:.3f} Hz, its ring-down {f_true:.3f} Hz (nominal {f_nom:.3f} Hz); "
          f"zeta {p['zeta'] - p['omega_n'] * p['Ts'] / 2:.5f}, truth {z_true:.5f} (nominal {z_nom:.5f}); schedule scale "
          f"{doc['identification']['schedule_scale']:.5f}; {doc['seconds']:.0f} s")
    assert f_true / f_nom - 1 > 0.04, 'the device differs from the nominal by several percent'
    assert abs(f_id / f_true - 1) < 1e-3                  # README: f_n within 0.1 %
    assert abs(doc['identification']['schedule_scale'] - f_true / f_nom) < 2e-3
    # the estimator's zeta is the Euler-matched one (zeta + omega_n Ts / 2): the decay's zeta is it minus that
    z_id = p['zeta'] - p['omega_n'] * p['Ts'] / 2
    assert abs(z_id / z_true - 1) < 0.05, (z_id, z_true)  # README: zeta within 5 %
    assert abs(z_true / z_nom - 1) > 0.15


def test_the_document_names_every_source_and_the_ssv_holds_the_set(brought_b):
    d, plant, doc = brought_b
    on_disk = json.load(open(d / 'my_b.json'))
    assert on_disk['parameters'] == doc['parameters'] and set(doc['sources']) == set(doc['parameters'])
    assert all(doc['sources'][k].startswith(('identified', 'design value', 'setting')) for k in doc['parameters'])
    assert doc['sources']['J'].startswith('design value') and doc['sources']['omega_n'].startswith('identified')
    assert doc['plant']['sha256'] == devices.BroughtPlant('MicroScannerPlant', plant).digest
    ssv = open(d / 'my_b.ssv').read()
    for k, v in doc['parameters'].items():
        assert f'name="estimator.{k}"' in ssv, k
    # the parameters drive the estimator FMU as they are
    with Slave(fmu_path('ThresholdEstimator'), 'check', **doc['parameters']) as e:
        assert e.get('P_theta')[0] >= 0


def test_bad_arguments_are_named_and_write_nothing(tmp_path):
    out = tmp_path / 'x.json'
    with pytest.raises(tool.ToolError, match="no input 'v_drive'"):
        tool.identify('b', fmu_path('StageEstimator'), str(out))
    with pytest.raises(tool.ToolError, match="'theta' is a Real input, case b needs a Real output"):
        tool.identify('b', fmu_path('CombSensor'), str(out))
    with pytest.raises(tool.ToolError, match="declares no variable 'stifness'"):
        tool.identify('b', fmu_path('MicroScannerPlant'), str(out), sets=['stifness=1'])
    with pytest.raises(tool.ToolError, match="T_noise=hot: not a valid Real"):
        tool.identify('b', fmu_path('MicroScannerPlant'), str(out), sets=['T_noise=hot'])
    with pytest.raises(tool.ToolError, match="'theta' is a Real output, not a parameter|is a output"):
        tool.identify('b', fmu_path('MicroScannerPlant'), str(out), sets=['theta=1'])
    with pytest.raises(tool.ToolError, match='no such file'):
        tool.identify('c', str(tmp_path / 'none.fmu'), str(out))
    assert os.listdir(tmp_path) == []
    r = subprocess.run([sys.executable, '-m', 'memscosim', 'identify', 'b', '--plant', fmu_path('MicroScannerPlant'),
                        '--out', str(out), '--set', 'stifness=1'], capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=os.path.join(os.path.dirname(__file__), '..', 'python')))
    assert r.returncode == 2 and "declares no variable 'stifness'" in r.stderr, r.stderr
    assert not out.exists()


def foreign_scanner_c(tmp_path, stiff=1.05, damp=1.30):
    """MicroScannerPlant.fmu with scanner_ch5's (case C's) hinge stiffness and damping scaled."""
    return scaled_joint('MicroScannerPlant', 'scanner_ch5.xml', tmp_path / 'MyScannerC.fmu', stiff, damp)


def bias_decay(path, amp=1e-3, v=23.76, h=1e-6, n=40000):
    """Frequency [Hz] and zeta of scanner_ch5's noise-free ring-down from `amp` under the DC bias of
    section 5.4.2 (23.76 V, the electrostatic stiffening included): what case C's ring-down measures."""
    with Slave(path, 'truth', model='scanner_ch5', theta_start=amp, T_noise=0.0) as pl:
        th = np.empty(n)
        for k in range(n):
            pl.set(v_drive=v, dv_drive=0.0)
            pl.step(h)
            th[k] = pl.get('theta')[0]
    up = np.nonzero((th[:-1] < 0) & (th[1:] >= 0))[0]
    tc = (up + 1 - th[up + 1] / (th[up + 1] - th[up])) * h
    peaks = np.array([th[a:b].max() for a, b in zip(up[:-1], up[1:])])
    delta = np.polyfit(np.arange(len(peaks)), np.log(peaks), 1)[0]
    return (len(tc) - 1) / (tc[-1] - tc[0]), -delta / (2 * math.pi)


def test_a_foreign_case_c_scanner_is_identified_as_it_is(tmp_path):
    """Case C (quick variant) on a scanner_ch5 5 % stiffer and 30 % more damped: the ring-down under
    the DC bias is found as the device's own (README: f within 0.1 %, zeta within 5 %), and the
    drive schedule is scaled by what it shows."""
    plant = foreign_scanner_c(tmp_path)
    doc = tool.identify('c', plant, str(tmp_path / 'my_c.json'), quick=True, log=lambda m: None)
    d = doc['identification']
    f_true, z_true = bias_decay(plant)
    f_nom, _ = bias_decay(fmu_path('MicroScannerPlant'))
    print(f"\nforeign case C scanner: ring-down under bias {d['f_n_bias_Hz']:.2f} Hz (truth {f_true:.2f}, nominal "
          f"{f_nom:.2f}), zeta {d['zeta_bias']:.6f} (truth {z_true:.6f}); schedule scale {d['schedule_scale']:.5f}; "
          f"{doc['seconds']:.0f} s")
    assert f_true / f_nom - 1 > 0.02
    assert abs(d['f_n_bias_Hz'] / f_true - 1) < 1e-3
    assert abs(d['zeta_bias'] / z_true - 1) < 0.05
    assert abs(d['schedule_scale'] - f_true / f_nom) < 5e-3
