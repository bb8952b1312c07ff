"""Benchmark: the stage EKF step in Rust against filterpy 2.0's ExtendedKalmanFilter, on the same
data and the same model, in the same run. Not a test (pytest does not collect this file).

    source build/env.sh && python tests/bench_stage_ekf.py [--quick]

(--quick: filterpy on the first 1000 samples; `measure()` returns the figures as a dict, for
tests/bench_all.py.)

1. Runs the Rust benchmark binary (`cargo bench -p fmu-estimator --bench stage_ekf -- --dump F`),
   which simulates 5000 samples from the exact discrete model with noise, times
   `StageEkf::step` (update + ZOH prediction) for 1 and 4 channels, pseudo-linear and full
   Jacobian (median ns over chunks of 500 dependent steps), and writes the model (Phi, Gamma,
   Qd, R, the channels' electrode limits, D_n, eta), the data and its estimates to F.
2. Runs filterpy's ExtendedKalmanFilter on that data with that model: F = Phi, B = Gamma,
   Q = Qd, R = R*I, and the same measurement function h(x) = eta*C'(theta)*omega with the
   pseudo-linear or full Jacobian; C'(theta), C''(theta) of the single-axis capacitance are
   evaluated here by 24-point Gauss-Legendre quadrature of Eq. 40 differentiated under the
   integral (an independent implementation; accurate to ~1e-15). Per sample: update(z) then
   predict(u), the order of the Rust step. Median ns per step over chunks of 10 steps.
3. Checks that both produce the same estimates (relative to the motion amplitude, < 1e-8) and
   prints both medians, the ratio, and the goals (ratio >= 1000, Rust < 100 ns per step for
   10 MHz real time). Exit status 1 if the estimates differ; the goals are reported, not enforced.
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
QUICK_SAMPLES = 1000  # --quick: filterpy on this many samples
CHUNK = 10  # short chunks (~0.5 ms): the median is then robust to preemption on a busy machine


def run_rust(dump):
    cmd = ['cargo', 'bench', '-q', '-p', 'fmu-estimator', '--bench', 'stage_ekf', '--', '--dump', dump]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f'{" ".join(cmd)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}')
    results, reference = {}, {}
    for line in r.stdout.splitlines():
        for tag, into in (('RESULT ', results), ('REFERENCE ', reference)):
            if line.startswith(tag):
                kv = dict(re.findall(r'(\w+)=(\S+)', line))
                row = {k: float(v) for k, v in kv.items() if k.endswith('_ns')}
                row['default'] = kv.get('default') == 'yes'
                into[(int(kv['channels']), kv['jacobian'], kv.get('form', 'joseph'))] = row
    return results, reference, r.stdout


class SingleAxisSensor:
    """eta*C'(theta) and eta*C''(theta) of the enabled channels (Eq. 40 with theta_X = 0):
    C' = eps0 eps_r dy sec^2 a * I1,   C'' = eps0 eps_r dy (sec^4 * 2 I2 + 2 tan sec^2 * I1),
    I1 = int x/D^2 dx, I2 = int x^2/D^3 dx, D = D_n - x tan(theta), over [w1, w2]."""

    def __init__(self, d, idx, n_nodes=24):
        xg, wg = np.polynomial.legendre.leggauss(n_nodes)
        lim = np.array(d['limits'])[idx]
        w1, w2, w3, w4 = lim.T
        half = 0.5 * (w2 - w1)
        self.x = (0.5 * (w1 + w2))[:, None] + half[:, None] * xg[None, :]
        self.w = half[:, None] * wg[None, :]
        self.pre = d['eps0'] * d['eps_r'] * (w4 - w3)
        self.dn = np.array(d['D_n'])[idx][:, None]
        self.eta = np.array(d['eta'])[idx]

    def gains(self, theta):
        a = math.tan(theta)
        sec2 = 1.0 + a * a
        inv = 1.0 / (self.dn - self.x * a)
        xi = self.x * inv * inv
        i1 = np.sum(self.w * xi, axis=1)
        i2 = np.sum(self.w * xi * self.x * inv, axis=1)
        c1 = self.pre * sec2 * i1
        c2 = self.pre * (sec2 * sec2 * 2.0 * i2 + 2.0 * a * sec2 * i1)
        return self.eta * c1, self.eta * c2


def run_filterpy(d, cfg, timed, n=None):
    """filterpy on the first n samples (default all)."""
    from filterpy.kalman import ExtendedKalmanFilter
    idx = [i for i, on in enumerate(cfg['use_ch']) if on]
    m = len(idx)
    full = cfg['jacobian'] == 'full'
    sensor = SingleAxisSensor(d, idx)
    ekf = ExtendedKalmanFilter(dim_x=2, dim_z=m)
    ekf.x = np.array(d['x0'], dtype=float).reshape(2, 1)
    ekf.P = np.array(d['P0'], dtype=float)
    ekf.F = np.array(d['Phi'], dtype=float)
    ekf.B = np.array(d['Gamma'], dtype=float).reshape(2, 1)
    ekf.Q = np.array(d['Qd'], dtype=float)
    ekf.R = d['R'] * np.eye(m)

    def HJacobian(x):
        h, dh = sensor.gains(x[0, 0])
        H = np.zeros((m, 2))
        H[:, 1] = h
        if full:
            H[:, 0] = dh * x[1, 0]
        return H

    def Hx(x):
        h, _ = sensor.gains(x[0, 0])
        return (h * x[1, 0]).reshape(m, 1)

    u = np.array(d['u'])[:n]
    z = np.array(d['y'])[:n, idx].reshape(-1, m, 1)
    n = len(u)
    xs = np.empty((n, 2))
    ps = np.empty((n, 3))
    per_step = []
    for c0 in range(0, n, CHUNK):
        t0 = time.perf_counter_ns()
        for k in range(c0, min(n, c0 + CHUNK)):
            ekf.update(z[k], HJacobian, Hx)
            ekf.predict(u=u[k])
            if not timed:
                xs[k] = ekf.x[:, 0]
                ps[k] = ekf.P[0, 0], ekf.P[0, 1], ekf.P[1, 1]
        per_step.append((time.perf_counter_ns() - t0) / (min(n, c0 + CHUNK) - c0))
    return xs, ps, float(np.median(per_step))


def measure(quick=False, keep=None):
    """Runs the benchmark and returns its figures: `rows` (per configuration: channels, jacobian,
    update form, Rust and filterpy ns per step, the ratio, the Rust linearisation ns, the estimates'
    largest relative differences), `same_estimates`, `max_rel_diff`, `samples` (filterpy's),
    `filterpy`, `rust_out`. quick: filterpy on the first 1000 of the 5000 samples (the Rust
    binary always times all of them)."""
    with tempfile.TemporaryDirectory() as tmp:
        dump = keep or os.path.join(tmp, 'stage_ekf.json')
        rust, reference, rust_out = run_rust(dump)
        with open(dump) as f:
            d = json.load(f)
    n = min(len(d['u']), QUICK_SAMPLES) if quick else len(d['u'])
    truth = np.array(d['truth'])[:n]
    scale = np.sqrt(np.mean(truth ** 2, axis=0))  # RMS of theta and omega
    rows, worst = [], 0.0
    for cfg in d['configs']:
        m = sum(cfg['use_ch'])
        xs, ps, _ = run_filterpy(d, cfg, timed=False, n=n)
        dx = float(np.max(np.abs(xs - np.array(cfg['x'])[:n]) / scale))
        p_rs = np.array(cfg['P'])[:n]
        dp = float(np.max(np.abs(ps - p_rs) / np.abs(p_rs[:, [0, 0, 2]]).max(axis=1, keepdims=True)))
        worst = max(worst, dx, dp)
        _, _, py_ns = run_filterpy(d, cfg, timed=True, n=n)
        form = cfg.get('form', 'joseph')
        r = rust[(m, cfg['jacobian'], form)]
        ref = reference.get((m, cfg['jacobian'], form), {})
        rows.append(dict(channels=m, jacobian=cfg['jacobian'], form=form, rust_ns=r['median_ns'], filterpy_ns=py_ns,
                         ratio=py_ns / r['median_ns'], rust_linearisation_ns=r.get('linearisation_ns'),
                         rust_p10_ns=r.get('p10_ns'), rust_p90_ns=r.get('p90_ns'), max_dx=dx, max_dp=dp,
                         default=r['default'], series_ns=ref.get('median_ns'),
                         series_linearisation_ns=ref.get('linearisation_ns')))
    return dict(rows=rows, same_estimates=worst <= 1e-8, max_rel_diff=worst, samples=n,
                rust_samples=len(d['u']), filterpy=__import__('filterpy').__version__, rust_out=rust_out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--keep', help='keep the dumped data in this file')
    ap.add_argument('--quick', action='store_true', help=f'filterpy on the first {QUICK_SAMPLES} samples only')
    args = ap.parse_args()
    res = measure(args.quick, args.keep)
    print(res['rust_out'].rstrip())
    print(f'\nfilterpy {res["filterpy"]} ExtendedKalmanFilter vs Rust StageEkf::step, '
          f'{res["samples"]} samples, same data and model (medians per step)')
    print(f'{"channels":>8} {"jacobian":>8} {"update":>7} {"Rust ns":>9} {"filterpy ns":>12} {"ratio":>8} '
          f'{"Rust<100ns":>10} {"ratio>=1000":>11} {"max |dx|/rms":>13} {"max |dP|/P":>11}')
    for r in res['rows']:
        rs, py = r['rust_ns'], r['filterpy_ns']
        print(f'{r["channels"]:>8} {r["jacobian"]:>8} {r["form"]:>7} {rs:>9.1f} {py:>12.0f} {py / rs:>8.0f} '
              f'{"yes" if rs < 100 else "no":>10} {"yes" if py / rs >= 1000 else "no":>11} {r["max_dx"]:>13.1e} '
              f'{r["max_dp"]:>11.1e}')
    worst = res['max_rel_diff']
    if not res['same_estimates']:
        sys.exit(f'the estimates of filterpy and Rust differ by {worst:.2e} (relative): not the same filter')
    print('same estimates: filterpy and Rust agree to %.1e relative' % worst)


if __name__ == '__main__':
    main()
