"""Python side of the Rust co-simulation runner (`cosim-runner/`): run an SSP package and read
its results.

    from memscosim import runner
    res = runner.run('build/ssp/case_a.ssp', stop_time=0.01)          # SPEC §2 ordering
    res['estimator.theta'], res['plant.theta_y'], res['time']

Columns are `time` and `<component>.<connector>` (see cosim-runner/src/master.rs for what row k
holds). Values are parsed from the runner's shortest round-trip decimal, so they are the
runner's f64s bit for bit.
"""
import os
import re
import subprocess
import tempfile

import numpy as np

from . import ROOT

BINARY = os.path.join(ROOT, 'target', 'release', 'cosim-runner')


def binary():
    if not os.path.exists(BINARY):
        raise FileNotFoundError(f'{BINARY} missing: run ./run setup (or cargo build --release -p cosim-runner)')
    return BINARY


def read_csv(path):
    with open(path) as fh:
        cols = fh.readline().strip().split(',')
    raw = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
    return {c: raw[:, i] for i, c in enumerate(cols)}


def run(ssp, stop_time=None, step=None, master=None, settings=None, decimate=1, record=True):
    """Runs the package; returns (results dict or None, summary dict with steps, simulated,
    wall, throughput). `settings`: {'component.variable': value} applied after the package's
    parameter set."""
    cmd = [binary(), 'run', str(ssp)]
    if stop_time is not None:
        cmd += ['--stop-time', repr(float(stop_time))]
    if step is not None:
        cmd += ['--step', repr(float(step))]
    if master is not None:
        cmd += ['--master', master]
    for k, v in (settings or {}).items():
        v = ('true' if v else 'false') if isinstance(v, bool) else repr(v) if isinstance(v, float) else str(v)
        cmd += ['--set', f'{k}={v}']
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, 'run.csv')
        if record:
            cmd += ['--out', out, '--decimate', str(decimate)]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f'cosim-runner failed ({p.returncode}): {p.stderr.strip()}')
        res = read_csv(out) if record else None
    m = re.search(r'(\d+) steps of \S+ s, (\S+) s simulated in (\S+) s wall: (\S+) simulated', p.stdout)
    summary = dict(steps=int(m.group(1)), simulated=float(m.group(2)), wall=float(m.group(3)),
                   throughput=float(m.group(4)), stdout=p.stdout.strip(), stderr=p.stderr.strip())
    return res, summary
