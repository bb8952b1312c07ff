"""Case A's pipeline in its default world: the stage behind the PZT drive amplifier
(`instruments.PZT_AMPLIFIER`, 25 kHz, 5 uV/sqrt(Hz); `case_a.cosim.PLANT_DEFAULTS`), which the
estimator's model does not have. The other case A tests run the ideal drive (where the model
holds); this one checks what the amplifier does and that the pipeline copes:

- the drive the DAQ records and the estimator takes (the amplified driving voltage, dissertation
  section 3.6.1) lags the command by the amplifier's atan(f/f_b) plus the DAC's half step;
- identified on the device's own records, the estimator stays within bounds stated from what we
  measured on the nominal device (omega RMSE 0.029 rad/s, alpha 0.99866, SF stage - LDV +571 ppm
  at 22.9 C): |alpha - 1| < 3e-3 (3 times the ideal drive's bound), RMSE < 1 % of the amplitude,
  |SF error| < 1000 ppm. With the command as the estimator's input instead (the amplifier's 3.9 deg
  unmodelled) we measured -3182 ppm and alpha 1.0030: the measured drive is what keeps it there.
"""
import math

import numpy as np
import pytest

from memscosim.case_a.calib import calibrate
from memscosim.case_a.cosim import PLANT_DEFAULTS, TS
from memscosim.case_a.ident import identify, evaluate


def _phase(x, f, ts, t0=0.0):
    t = t0 + np.arange(len(x)) * ts
    w = 2 * math.pi * f
    (a, b, _), *_ = np.linalg.lstsq(np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)]), x, rcond=None)
    return math.atan2(a, b)          # x = A sin(w t + phase)


@pytest.fixture(scope='module')
def pipeline():
    p, rep = identify(22.9, write=False, verbose=False)
    ev = evaluate(p, temperature=22.9, freq=rep['f_drive'])
    cal = calibrate(dict(estimator=p, ldv_delay=rep['ldv_delay'], ldv_bias=rep['ldv_bias'], f_drive=rep['f_drive']),
                    22.9, amps=(1.0, 1.15, 1.3))
    print(f"\ncase A behind the PZT amplifier {PLANT_DEFAULTS}: omega RMSE {ev['rmse']:.4f} rad/s of {ev['amp']:.2f}, "
          f"alpha {ev['alpha']:.5f}; SF stage {cal['sf_stage']:.6f} vs LDV {cal['sf_ldv']:.6f} ({cal['ppm']:+.0f} ppm)")
    return p, rep, ev, cal


def test_the_recorded_drive_lags_the_command(pipeline):
    p, rep, ev, cal = pipeline
    exp = ev['exp']
    f = exp['freq']
    lag = _phase(exp['u_command'], f, TS) - _phase(exp['u'], f, TS)
    expect = math.atan(f / PLANT_DEFAULTS['amp_bandwidth']) + math.pi * f * TS
    print(f"recorded drive behind the command: {math.degrees(lag):.4f} deg (atan(f/f_b) + half a step: "
          f"{math.degrees(expect):.4f} deg)")
    assert abs(lag - expect) < math.radians(0.05)


def test_the_estimator_copes_with_the_amplifier(pipeline):
    p, rep, ev, cal = pipeline
    assert ev['rmse'] < 0.01 * ev['amp']
    assert abs(ev['alpha'] - 1) < 3e-3
    assert abs(cal['ppm']) < 1000
