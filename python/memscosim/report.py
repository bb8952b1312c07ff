"""The main job: runs the co-simulations that exist and writes the report folder.

usage: python -m memscosim.report [--out DIR] [--quick]

Writes DIR/summary.md, DIR/index.html and DIR/run.json (versions, parameters and seeds of the
run). Each case adds its figures as it lands; today: case A's sensing circuit (Table 3.4).
"""
import argparse
import datetime
import html
import json
import math
import os
import platform
import subprocess
import sys
import time

from . import FMU_DIR, ROOT


def versions():
    import fmpy
    import numpy
    import scipy
    out = {'python': platform.python_version(), 'fmpy': fmpy.__version__, 'numpy': numpy.__version__,
           'scipy': scipy.__version__}
    try:
        import mujoco
        out['mujoco'] = mujoco.__version__
    except ImportError:
        pass
    for tool in ('rustc', 'cargo'):
        try:
            out[tool] = subprocess.run([tool, '--version'], capture_output=True, text=True).stdout.strip()
        except OSError:
            pass
    try:
        out['git'] = subprocess.run(['git', '-C', ROOT, 'rev-parse', 'HEAD'], capture_output=True, text=True).stdout.strip()
    except OSError:
        pass
    return out


def section_table_3_4():
    from .case_a import CHANNELS, table_3_4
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


SECTIONS = [('table_3_4', section_table_3_4)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default=os.path.join(ROOT, 'report'))
    ap.add_argument('--quick', action='store_true', help='CI variant (a few minutes on 2 cores)')
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    started = datetime.datetime.now(datetime.timezone.utc)
    run = {'started': started.isoformat(), 'quick': args.quick, 'fmu_dir': FMU_DIR, 'versions': versions(),
           'sections': {}}
    body = ['# Reproduction report', '',
            f'Generated {started:%Y-%m-%d %H:%M UTC}; versions, parameters and seeds in `run.json`.', '']
    for name, fn in SECTIONS:
        t0 = time.perf_counter()
        print(f'[report] {name} ...', flush=True)
        md, params = fn()
        dt = time.perf_counter() - t0
        print(f'[report] {name} done in {dt:.1f} s', flush=True)
        body += md + ['']
        run['sections'][name] = {'parameters': params, 'seconds': round(dt, 2)}
    text = '\n'.join(body) + '\n'
    with open(os.path.join(args.out, 'summary.md'), 'w') as fh:
        fh.write(text)
    with open(os.path.join(args.out, 'run.json'), 'w') as fh:
        json.dump(run, fh, indent=2)
    with open(os.path.join(args.out, 'index.html'), 'w') as fh:
        fh.write('<!doctype html><html><head><meta charset="utf-8"><title>Reproduction report</title></head>'
                 '<body><pre>' + html.escape(text) + '</pre></body></html>\n')
    print(f'[report] wrote {args.out}/summary.md')
    return 0


if __name__ == '__main__':
    sys.exit(main())
