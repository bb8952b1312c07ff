"""Benchmark: the case-B estimation core in Rust (streaming DOG detector, EKF step, hybrid EKF
step) against filterpy 2.0's ExtendedKalmanFilter on the same data and the same model, in the
same run. Not a test (pytest does not collect this file: no test_ prefix, logic under __main__).

    source build/env.sh && python tests/bench_threshold.py

1. Runs the Rust benchmark binary (`cargo bench -p fmu-estimator --bench threshold`) with
   THRESHOLD_BENCH_OUT set: it times the streaming derivative-of-Gaussian detector at
   w = 80, 400, 4000 (sigma = 15, where w = 80 fits only 2 boxes, and sigma = 5, 4 boxes at
   every width) beside the direct convolution of the offline form, the bare
   EKF step (update + prediction) and HybridEkf::step (detector + EKF, without and with late
   fusion), best of 7 rounds of 400 000 samples, and writes the model and an 80 ms free-decay
   record (500 kHz, 0.15 rad, y_cap with sigma_n = 0.0435 V) with the Rust plain EKF's
   posteriors.
2. Runs filterpy's ExtendedKalmanFilter on that record with that model, implemented here from
   the parameters: Eq. 70 (forward Euler) x+ = Phi x + Gamma a(theta, V), F = the Jacobian at the
   posterior, Q = diag(Q_theta, Q_omega); y = h_cap(theta) omega with the pseudo-linear
   H = [0, h_cap(theta-)], h_cap = -R_s V_bias dC_s/dtheta of the Gaussian comb profile. Per
   sample: update(z) then predict(), the order of the Rust step. Median ns per step over chunks
   of 10 steps.
3. Checks that both give the same estimates (max |dx| relative to the RMS of the truth and
   max |dP| relative to P, < 1e-8), and prints the Rust numbers, filterpy's, and the ratios.
   Exit status 1 if the estimates differ or the detector cost is not flat in w (max/min > 1.5
   between widths with the same number of boxes).

Options: --manifest-path (another Cargo.toml whose package `fmu-estimator` carries the bench),
--keep DIR (keep the dumped record), --quick (filterpy on the first 4000 samples). `measure()`
returns the figures as a dict (tests/bench_all.py).
"""
import argparse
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
QUICK_SAMPLES = 4000  # --quick: filterpy on this many samples
CHUNK = 10  # short chunks (~0.3 ms): the median is robust to preemption on a busy machine


def run_rust(out_dir, manifest):
    cmd = ['cargo', 'bench', '-q', '-p', 'fmu-estimator', '--bench', 'threshold']
    if manifest:
        cmd += ['--manifest-path', manifest]
    env = dict(os.environ, THRESHOLD_BENCH_OUT=out_dir)
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f'{" ".join(cmd)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}')
    results = []
    for line in r.stdout.splitlines():
        if line.startswith('RESULT '):
            name = line.split()[1]
            kv = dict(re.findall(r'(\w+)=(\S+)', line))
            results.append((name, kv))
    return results, r.stdout


def read_params(path):
    p = {}
    for line in Path(path).read_text().splitlines():
        k, v = line.split('=', 1)
        try:
            p[k] = float(v)
        except ValueError:
            p[k] = v
    return p


class Model:
    """The estimator's model, written independently of the Rust code from its parameters."""

    def __init__(self, p):
        if p['scheme'] != 'ForwardEuler':
            raise ValueError(f'this script implements Eq. 70 only, got {p["scheme"]}')
        ts, wn, z = p['Ts'], p['omega_n'], p['zeta']
        self.phi = np.array([[1.0, ts], [-wn * wn * ts, 1.0 - 2.0 * z * wn * ts]])
        self.gamma = np.array([[0.0], [ts]])
        self.p = p

    def drive(self, theta, v):
        """a = dC_dr/dtheta V^2 / (2J) and da/dtheta for C_dr = Cdr0 exp(-(theta/theta0_dr)^2)."""
        if v == 0.0:
            return 0.0, 0.0
        p = self.p
        t0 = p['theta0_dr']
        u = theta / t0
        e = p['cdr0'] * math.exp(-u * u)
        k = v * v / (2.0 * p['J'])
        return k * (-2.0 * u * e / t0), k * ((4.0 * u * u - 2.0) * e / (t0 * t0))

    def h_cap(self, theta):
        p = self.p
        u = (theta - p['theta_th']) / p['theta0']
        dc = -2.0 * u / p['theta0'] * p['C0'] * math.exp(-u * u)
        return -p['R_s'] * p['V_bias'] * dc


def run_filterpy(model, v, y, p, record):
    from filterpy.kalman import ExtendedKalmanFilter

    class DrivenEKF(ExtendedKalmanFilter):
        """x- = Phi x+ + Gamma a(theta+, V): the nonlinear prediction of Eq. 70."""

        def predict_x(self, u=0):
            a, _ = model.drive(self.x[0, 0], u)
            self.x = model.phi @ self.x + model.gamma * a

    ekf = DrivenEKF(dim_x=2, dim_z=1)
    ekf.x = np.array([[p['theta_init']], [p['omega_init']]])
    ekf.P = np.diag([p['P_theta_init'], p['P_omega_init']])
    ekf.Q = np.diag([p['Q_theta'], p['Q_omega']])
    ekf.R = np.array([[p['R_cap']]])

    def HJacobian(x):
        return np.array([[0.0, model.h_cap(x[0, 0])]])

    def Hx(x):
        return np.array([[model.h_cap(x[0, 0]) * x[1, 0]]])

    n = len(y)
    xs = np.empty((n, 2))
    ps = np.empty((n, 3))
    per_step = []
    for c0 in range(0, n, CHUNK):
        t0 = time.perf_counter_ns()
        for k in range(c0, min(n, c0 + CHUNK)):
            ekf.update(np.array([[y[k]]]), HJacobian, Hx)
            if record:
                xs[k] = ekf.x[:, 0]
                ps[k] = ekf.P[0, 0], ekf.P[0, 1], ekf.P[1, 1]
            _, da = model.drive(ekf.x[0, 0], v[k])
            ekf.F = model.phi + model.gamma @ np.array([[da, 0.0]])
            ekf.predict(u=v[k])
        per_step.append((time.perf_counter_ns() - t0) / (min(n, c0 + CHUNK) - c0))
    return xs, ps, float(np.median(per_step))


def measure(quick=False, manifest=None, keep=None):
    """Runs the benchmark and returns its figures: `filterpy_ns` and `ekf_step_ns` (the bare Rust
    EKF step; `ekf_general_ns` the general step it stands in for) with their `ratio`;
    `hybrid_general_ns`, `hybrid_baseline_ns` (the FMU's default w 400 with fusion by the general
    step and in the baseline build, same run); `hybrid` (per w and late fusion on/off, HybridEkf::step ns and
    the ratio filterpy/this), `dog` (per sigma and w: streaming and direct ns per sample, boxes,
    detections), `flatness` (max/min of the streaming cost over widths with the same boxes), the
    estimates' differences and `problems` (what main reports as failures). quick: filterpy on
    the first QUICK_SAMPLES samples (the Rust binary's work is fixed)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = keep or tmp
        os.makedirs(out, exist_ok=True)
        rust, rust_out = run_rust(out, manifest)
        p = read_params(os.path.join(out, 'threshold_params.txt'))
        d = np.genfromtxt(os.path.join(out, 'threshold_data.csv'), delimiter=',', names=True)
    if quick:
        d = d[:QUICK_SAMPLES]
    model = Model(p)
    v, y = d['v_drive'], d['y_cap']
    xs, ps, _ = run_filterpy(model, v, y, p, record=True)
    truth = np.stack([d['theta'], d['omega']], axis=1)
    scale = np.sqrt(np.mean(truth ** 2, axis=0))
    rs_x = np.stack([d['ekf_theta'], d['ekf_omega']], axis=1)
    rs_p = np.stack([d['ekf_P00'], d['ekf_P01'], d['ekf_P11']], axis=1)
    dx = float(np.max(np.abs(xs - rs_x) / scale))
    dp = float(np.max(np.abs(ps - rs_p) / np.abs(rs_p[:, [0, 0, 2]]).max(axis=1, keepdims=True)))
    _, _, py_ns = run_filterpy(model, v, y, p, record=False)

    dog = [dict(sigma=float(kv['sigma']), w=int(kv['w']), ns_per_sample=float(kv['ns_per_sample']),
                direct_ns_per_sample=float(kv['direct_ns_per_sample']), n_boxes=int(kv['n_boxes']),
                detections_per_pass=int(kv['detections_per_pass']))
           for name, kv in rust if name == 'dog_stream']
    ekf_ns = next(float(kv['ns_per_step']) for name, kv in rust if name == 'ekf_step')
    ekf_general_ns = next(float(kv['general_ns_per_step']) for name, kv in rust if name == 'ekf_step')
    variants = next(kv for name, kv in rust if name == 'hybrid_variants')
    hyb = [dict(w=int(kv['w']), hybrid=bool(int(kv['hybrid'])), ns_per_step=float(kv['ns_per_step']),
                fused_per_pass=int(kv['fused_per_pass']), ratio=py_ns / float(kv['ns_per_step']))
           for name, kv in rust if name == 'hybrid_step']
    groups = {}
    for r in dog:
        groups.setdefault((r['sigma'], r['n_boxes']), []).append(r['ns_per_sample'])
    flatness = [dict(sigma=sigma, n_boxes=nb, widths=len(ns), max_over_min=max(ns) / min(ns))
                for (sigma, nb), ns in sorted(groups.items()) if len(ns) > 1]
    problems = [f'the streaming detector cost grows with w (sigma {f["sigma"]:g}: max/min {f["max_over_min"]:.2f})'
                for f in flatness if f['max_over_min'] > 1.5]
    if dx > 1e-8 or dp > 1e-8:
        problems.append(f'the estimates of filterpy and Rust differ (dx {dx:.2e}, dP {dp:.2e}): not the same filter')
    import filterpy
    return dict(filterpy_ns=py_ns, ekf_step_ns=ekf_ns, ekf_general_ns=ekf_general_ns,
                hybrid_general_ns=float(variants['general_ns_per_step']),
                hybrid_baseline_ns=float(variants['baseline_ns_per_step']),
                ratio=py_ns / ekf_ns, hybrid=hyb, dog=dog, flatness=flatness,
                max_dx=dx, max_dp=dp, same_estimates=dx <= 1e-8 and dp <= 1e-8, problems=problems, samples=len(y),
                filterpy=filterpy.__version__, rust_out=rust_out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--manifest-path', help='Cargo.toml of the package carrying the bench')
    ap.add_argument('--keep', help='keep the dumped record in this directory')
    ap.add_argument('--quick', action='store_true', help=f'filterpy on the first {QUICK_SAMPLES} samples only')
    args = ap.parse_args()
    r = measure(args.quick, args.manifest_path, args.keep)
    print(r['rust_out'].rstrip())
    py_ns, ekf_ns = r['filterpy_ns'], r['ekf_step_ns']
    print(f'\nfilterpy {r["filterpy"]} ExtendedKalmanFilter vs Rust, {r["samples"]} samples, same data and model')
    print(f'  filterpy EKF predict+update (median of chunks of {CHUNK}): {py_ns:10.0f} ns per step')
    print(f'  Rust ThresholdModel::step (update + predict):           {ekf_ns:10.1f} ns per step'
          f'   ratio {py_ns / ekf_ns:8.0f}')
    for h in sorted(r['hybrid'], key=lambda h: (h['w'], h['hybrid'])):
        print(f'  Rust HybridEkf::step w={h["w"]:<5} hybrid={int(h["hybrid"])}: {h["ns_per_step"]:8.1f} ns per step'
              f'   ratio filterpy/this {h["ratio"]:8.0f}')
    print('  streaming DOG detector, ns per sample, beside the direct convolution of the offline form:')
    for g in sorted(r['dog'], key=lambda g: (g['sigma'], g['w'])):
        ns, dn = g['ns_per_sample'], g['direct_ns_per_sample']
        print(f'    sigma={g["sigma"]:<4g} w={g["w"]:<5} boxes={g["n_boxes"]}  streaming {ns:7.2f}   direct {dn:9.1f}'
              f'   direct/streaming {dn / ns:7.1f}   detections per 80 ms {g["detections_per_pass"]}')
    for f in r['flatness']:
        print(f'  flatness, sigma={f["sigma"]:g} with {f["n_boxes"]} boxes over {f["widths"]} widths: '
              f'max/min = {f["max_over_min"]:.2f}')
    print(f'  same estimates: max |dx|/rms = {r["max_dx"]:.1e}, max |dP|/P = {r["max_dp"]:.1e}')
    if r['problems']:
        sys.exit('\n'.join(r['problems']))


if __name__ == '__main__':
    main()
