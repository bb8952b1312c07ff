"""Short records of the three circuit FMUs (ParallelPlateSensor, CombSensor, AmdmCircuit) with
noise, under a sinusoidal motion: the reference of `test_instruments.py`'s "off is bit for bit
what it was" (tests/data/instruments_off.json was written by this script from the FMUs built
before the instrument parameters existed, commit 2f72fc8, with `python tests/instrument_records.py
DIR_OF_FMUS OUT.json`)."""
import json
import math
import sys

from memscosim.slave import Slave

CASES = {
    'ParallelPlateSensor': (1.6e-6, dict(noise_sigma=1e-4, k_ft=2e-8, seed=3),
                            lambda t: dict(theta_y=2e-3 * math.sin(2 * math.pi * 1700 * t),
                                           omega_y=2e-3 * 2 * math.pi * 1700 * math.cos(2 * math.pi * 1700 * t),
                                           theta_x=1e-4, du_drive=100.0 * math.cos(2 * math.pi * 1700 * t)),
                            ['y_1A', 'y_1B', 'y_2A', 'y_2B']),
    'CombSensor': (2e-6, dict(C0=1.7e-12, theta0=0.1, noise_sigma=0.0435, seed=5),
                   lambda t: dict(theta=0.1 * math.sin(2 * math.pi * 625 * t),
                                  omega=0.1 * 2 * math.pi * 625 * math.cos(2 * math.pi * 625 * t)),
                   ['y_cap']),
    'AmdmCircuit': (1e-7, dict(noise_sigma=0.013856, seed=9),
                    lambda t: dict(theta=0.05 * math.sin(2 * math.pi * 15.5e3 * t),
                                   omega=0.05 * 2 * math.pi * 15.5e3 * math.cos(2 * math.pi * 15.5e3 * t),
                                   v_drive=30.0, dv_drive=0.0),
                    ['y_cap']),
}
STEPS = 400


def record(path_of, name, extra=None):
    h, params, inputs, outs = CASES[name]
    p = dict(params, **(extra or {}))
    rows = []
    with Slave(path_of(name), name, **p) as s:
        for k in range(STEPS):
            s.set(**inputs(k * h))
            rows.append([v.hex() for v in s.get(*outs)])
            s.step(h)
    return rows


if __name__ == '__main__':
    d, out = sys.argv[1], sys.argv[2]
    recs = {n: record(lambda m: f'{d}/{m}.fmu', n) for n in CASES}
    json.dump(recs, open(out, 'w'), indent=0)
