"""Case A figures that need only the sensing circuit: Table 3.4, off-axis rejection (SPEC §4.5)."""
import math

import numpy as np

from .. import fmu_path
from ..slave import Slave

CHANNELS = ['1A', '1B', '2A', '2B']
TABLE_3_4 = {0.01: 99.98, 0.10: 99.98, 0.50: 99.90}


def r_off(y_single, y_dual, ratio):
    """Eq. 56-57: R_off = 1 - (E_y / RMS(y_single)) / (theta_off / theta_main)."""
    e = np.sqrt(np.mean((y_single - y_dual) ** 2))
    return 1.0 - (e / np.sqrt(np.mean(y_single ** 2))) / ratio


def off_axis_run(ratio, phi, periods=10, per_period=200, f=1700.0, amp=3e-3):
    """The same tilt through the single-axis (axes=1) and dual-axis (axes=2) sensor FMUs:
    main axis amp*sin(wt), off axis ratio*amp*sin(wt+phi). Returns (y_single, y_dual), N x 4."""
    path = fmu_path('ParallelPlateSensor')
    w = 2 * math.pi * f
    h = 1.0 / (f * per_period)
    ys, yd = [], []
    # the electrodes' rejection, as Eq. 56-57 define it: noise-free and before any converter
    # (an 8 mV, 13-bit recording quantises the 0.1 % off-axis residual to a few LSB)
    analog = dict(adc_bits=0, noise_sigma=0.0)
    with Slave(path, 'single', axes=1, **analog) as single, Slave(path, 'dual', axes=2, **analog) as dual:
        for k in range(periods * per_period):
            t = k * h
            u = dict(theta_y=amp * math.sin(w * t), omega_y=amp * w * math.cos(w * t),
                     theta_x=ratio * amp * math.sin(w * t + phi),
                     omega_x=ratio * amp * w * math.cos(w * t + phi))
            for s, out in ((single, ys), (dual, yd)):
                s.set(**u)
                out.append(s.get(*['y_' + c for c in CHANNELS]))
                s.step(h)
    return np.array(ys), np.array(yd)


def table_3_4(phases=(0.0, math.pi / 2)):
    """Rows (phase, ratio, dissertation %, [R_off % per channel])."""
    rows = []
    for phi in phases:
        for ratio, ref in TABLE_3_4.items():
            ys, yd = off_axis_run(ratio, phi)
            rows.append((phi, ratio, ref, [100 * r_off(ys[:, i], yd[:, i], ratio) for i in range(4)]))
    return rows


def section(out_dir, quick=False, scheduler=None, workers=None):
    """The report's Table 3.4 section (no files): (markdown lines, parameters)."""
    rows = table_3_4()
    md = ['## Case A — off-axis signal rejection (Table 3.4)', '',
          'Single-axis vs dual-axis sensor model through the `ParallelPlateSensor` FMU (fmpy), main axis '
          '±3 mrad at 1700 Hz, off-axis at the given ratio and phase; R_off by Eq. 56–57. The dissertation '
          'reports one figure per ratio (its outer channels); ours per channel.', '',
          '| phase [rad] | off/main | dissertation | ' + ' | '.join(f'R_off {c}' for c in CHANNELS) + ' |',
          '|---|---|---|' + '---|' * len(CHANNELS)]
    for phi, ratio, ref, r in rows:
        md.append(f'| {phi:.3f} | {100 * ratio:.0f} % | {ref:.2f} % | ' + ' | '.join(f'{x:.3f} %' for x in r) + ' |')
    params = {'main_amplitude_rad': 3e-3, 'frequency_Hz': 1700.0, 'periods': 10, 'samples_per_period': 200,
              'phases_rad': [0.0, math.pi / 2], 'ratios': [0.01, 0.10, 0.50], 'noise': 'none (noise_sigma = 0)'}
    return md, params
