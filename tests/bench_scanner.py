"""Case-C estimator benchmark: filterpy 2.0 against the Rust `scanner` bench, same data, one run.

Runs filterpy's ExtendedKalmanFilter and UnscentedKalmanFilter (MerweScaledSigmaPoints, alpha 1,
beta 2, kappa 0) on the model of `fmu-estimator/src/estimation/scanner.rs` (explicit Euler,
Eq. 82; Q = Q_theta*[[Ts^4/4, Ts^3/2], [Ts^3/2, Ts^2]]; y = a_cir*C(c.x) + b_cir with the
calibrated delay on the delayed time line, c the sub-sample back-extrapolation), then the Rust
bench binary on the same record; prints ns per step, the ratios (goal >= 1000x; < 100 ns per step
is real time at 10 MHz) and how far the two implementations' estimates are apart.

Not collected by pytest (its name does not start with test_); run it:

    source build/env.sh
    python tests/bench_scanner.py                 # builds the bench with cargo in this workspace
    python tests/bench_scanner.py --binary PATH   # or runs a bench binary built elsewhere
    python tests/bench_scanner.py --py-steps 20000 --seconds 0.02
    python tests/bench_scanner.py --quick         # 2 ms record, 1500 filterpy steps, 2 rounds

`measure()` returns the figures as a dict (tests/bench_all.py).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# SPEC 3.6 / Table 5.2 (the Rust ScannerParams defaults) and the bench's record
TS, J, K, B = 1e-7, 1.15e-14, 1.10e-4, 5.95e-12
C0, THETA0, CB = 5.71e-12, 0.2, 9.79e-12
A_CIR, B_CIR, R = -0.3574e12, 6.3945, 1.92e-4
F_DR, AMP, PSI, DELAY = 31.12e3, 0.0625, 0.9, 17.58e-6
Q_THETA = 1e14  # the NIS-consistent value of the Rust tests (Q_TEST)
WN = np.sqrt(K / J)


def model_constants(delay):
    ratio = delay / TS
    nearest = round(ratio)
    if abs(ratio - nearest) <= 1e-9 * max(ratio, 1.0):
        lag, frac = int(nearest), 0.0
    else:
        lag, frac = int(np.floor(ratio)), ratio - np.floor(ratio)
    d = frac * TS
    c = np.array([1.0 - 0.5 * d * d * K / J, -d + 0.5 * d * d * B / J])
    return lag, c


def make_record(seconds, seed):
    """v_k = 30 + 30 sin(2 pi f t), y_k = a_cir*C(theta(t_k - d)) + b_cir + N(0, R)."""
    n = int(round(seconds / TS))
    t = np.arange(n) * TS
    v = 30.0 + 30.0 * np.sin(2 * np.pi * F_DR * t)
    th = AMP * np.sin(np.pi * F_DR * (t - DELAY) + PSI)
    rng = np.random.default_rng(seed)
    y = A_CIR * (C0 * np.exp(-((th / THETA0) ** 2)) + CB) + B_CIR + rng.normal(0.0, np.sqrt(R), n)
    return v, y


def initial_state():
    x0 = np.array([AMP * np.sin(PSI), AMP * np.pi * F_DR * np.cos(PSI)])
    P0 = np.diag([(0.1 * AMP) ** 2, (0.1 * AMP * WN) ** 2])
    return x0, P0


def fx(x, dt, v=0.0):
    """Explicit Euler step of Eq. 82 (dt is unused: the model is discrete at Ts)."""
    th, om = x
    e = np.exp(-((th / THETA0) ** 2))
    dc = -2.0 * th / THETA0**2 * C0 * e
    return np.array([th + TS * om, -TS * K / J * th + (1.0 - TS * B / J) * om + TS / (2 * J) * dc * v * v])


def F_jacobian(x, v):
    th = x[0]
    s = (th / THETA0) ** 2
    d2 = -2.0 / THETA0**2 * C0 * np.exp(-s) * (1.0 - 2.0 * s)
    return np.array([[1.0, TS], [-TS * K / J + TS / (2 * J) * d2 * v * v, 1.0 - TS * B / J]])


def make_hx(c):
    def hx(x):
        thb = c @ x
        return np.array([A_CIR * (C0 * np.exp(-((thb / THETA0) ** 2)) + CB) + B_CIR])

    def H_jacobian(x):
        thb = c @ x
        dh = A_CIR * C0 * np.exp(-((thb / THETA0) ** 2)) * (-2.0 * thb / THETA0**2)
        return (dh * c).reshape(1, 2)

    return hx, H_jacobian


def q_matrix():
    return Q_THETA * np.array([[TS**4 / 4, TS**3 / 2], [TS**3 / 2, TS**2]])


def run_filterpy_ekf(v, y, steps, lag, c):
    from filterpy.kalman import ExtendedKalmanFilter

    class EulerEKF(ExtendedKalmanFilter):
        def predict_x(self, u=0):
            self.x = fx(self.x, TS, u)

    hx, H_jacobian = make_hx(c)
    f = EulerEKF(dim_x=2, dim_z=1)
    f.x, f.P = initial_state()
    f.Q, f.R = q_matrix(), np.array([[R]])
    out = np.empty((steps, 2))
    t0 = time.perf_counter()
    for j in range(steps):
        if j > 0:  # j = 0: the initial state is at t_0, update only (as the Rust estimator)
            f.F = F_jacobian(f.x, v[j - 1])
            f.predict(u=v[j - 1])
        f.update(np.array([y[j + lag]]), H_jacobian, hx)
        out[j] = f.x
    dt = time.perf_counter() - t0
    return dt / steps * 1e9, out


def run_filterpy_ukf(v, y, steps, lag, c):
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    hx, _ = make_hx(c)
    pts = MerweScaledSigmaPoints(n=2, alpha=1.0, beta=2.0, kappa=0.0)
    f = UnscentedKalmanFilter(dim_x=2, dim_z=1, dt=TS, hx=hx, fx=fx, points=pts)
    f.x, f.P = initial_state()
    f.Q, f.R = q_matrix(), np.array([[R]])
    out = np.empty((steps, 2))
    t0 = time.perf_counter()
    for j in range(steps):
        if j > 0:
            f.predict(v=v[j - 1])
        else:  # update only: the sigma points of the prior itself
            f.sigmas_f = pts.sigma_points(f.x, f.P)
        f.update(np.array([y[j + lag]]))
        out[j] = f.x
    dt = time.perf_counter() - t0
    return dt / steps * 1e9, out


def bench_binary(binary=None):
    if binary:
        return binary
    cmd = ["cargo", "bench", "-p", "fmu-estimator", "--bench", "scanner", "--no-run", "--message-format=json"]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"cargo failed:\n{res.stderr[-3000:]}")
    for line in res.stdout.splitlines():
        try:
            msg = json.loads(line)
        except json.JSONDecodeError:
            continue
        if msg.get("reason") == "compiler-artifact" and msg.get("target", {}).get("name") == "scanner" and msg.get("executable"):
            return msg["executable"]
    sys.exit("cargo built no 'scanner' bench executable")


#: --quick: record length [s], filterpy steps, timing rounds
QUICK = dict(seconds=0.002, py_steps=1500, rounds=2)


def measure(quick=False, binary=None, seconds=0.02, py_steps=10000, rounds=5, seed=2026, log=print):
    """Runs the benchmark and returns its figures: per filter ("EKF", "UKF") the filterpy ns per
    step, the Rust bare filter step (`core_ns`) and ScannerFilter::step (`step_ns`, everything the
    FMU does per sample), predict_ahead (`ahead_us`), both ratios, and how far the estimates are
    apart (`max_dtheta`, `agree`); plus the record's and filterpy's lengths and the Rust output.
    quick: QUICK's lengths instead of the arguments'."""
    if quick:
        seconds, py_steps, rounds = QUICK["seconds"], QUICK["py_steps"], QUICK["rounds"]
    lag, c = model_constants(DELAY)
    v, y = make_record(seconds, seed)
    steps = min(py_steps, len(v) - lag - 1)
    x0, P0 = initial_state()
    log(f"record: {len(v)} samples at {1e-6 / TS:.0f} MHz, delay {DELAY * 1e6:.2f} us (lag {lag}, c = {c}), "
        f"Q_theta {Q_THETA:.0e}, R {R:.3e}; filterpy times {steps} steps")

    ns_ekf_py, est_ekf_py = run_filterpy_ekf(v, y, steps, lag, c)
    ns_ukf_py, est_ukf_py = run_filterpy_ukf(v, y, steps, lag, c)

    binary = bench_binary(binary)
    with tempfile.TemporaryDirectory() as tmp:
        data, out = os.path.join(tmp, "rec.f64"), os.path.join(tmp, "est.f64")
        np.column_stack([v, y]).astype("<f8").tofile(data)
        cmd = [binary, "--data", data, "--out", out, "--delay", repr(DELAY), "--q-theta", repr(Q_THETA),
               "--theta-init", repr(float(x0[0])), "--omega-init", repr(float(x0[1])), "--p-theta", repr(float(P0[0, 0])),
               "--p-omega", repr(float(P0[1, 1])), "--rounds", str(rounds)]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            sys.exit(f"bench binary failed ({res.returncode}):\n{res.stdout}{res.stderr}")
        est_rust = np.fromfile(out, dtype="<f8").reshape(-1, 4)

    out = dict(samples=len(v), filterpy_steps=steps, rounds=rounds, rust_out=res.stdout)
    for line in res.stdout.splitlines():
        if line.startswith("RESULT "):
            kv = dict(item.split("=") for item in line.split()[1:])
            out[kv["filter"]] = dict(core_ns=float(kv["core_ns"]), step_ns=float(kv["step_ns"]),
                                     ahead_us=float(kv["ahead_us"]), general_step_ns=float(kv["step_ref_ns"]),
                                     sse2_step_ns=float(kv["step_sse2_ns"]))
    # same model, same data: the estimates agree to rounding (the EKF's Joseph form and the UKF's
    # sigma points, weights and reuse of the propagated points are the same algorithms)
    n = min(steps, len(est_rust))
    for name, ns_py, py, cols in (("EKF", ns_ekf_py, est_ekf_py, (0, 1)), ("UKF", ns_ukf_py, est_ukf_py, (2, 3))):
        r = out[name]
        r["filterpy_ns"] = ns_py
        r["ratio_core"] = ns_py / r["core_ns"]
        r["ratio_step"] = ns_py / r["step_ns"]
        r["max_dtheta"] = float(np.max(np.abs(py[:n, 0] - est_rust[:n, cols[0]])))
        r["max_domega"] = float(np.max(np.abs(py[:n, 1] - est_rust[:n, cols[1]])))
        r["compared_steps"] = n
        r["agree"] = bool(r["max_dtheta"] < 1e-5 * AMP)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--binary", help="path of a built `scanner` bench binary (default: build it with cargo)")
    ap.add_argument("--seconds", type=float, default=0.02, help="record length for Rust [s] (default 0.02)")
    ap.add_argument("--py-steps", type=int, default=10000, help="filter steps timed in filterpy (default 10000)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--quick", action="store_true",
                    help=f"short run: {QUICK['seconds']} s record, {QUICK['py_steps']} filterpy steps, {QUICK['rounds']} rounds")
    args = ap.parse_args()
    r = measure(args.quick, args.binary, args.seconds, args.py_steps, args.rounds, args.seed)
    print(f"filterpy ExtendedKalmanFilter: {r['EKF']['filterpy_ns'] / 1e3:.1f} us/step")
    print(f"filterpy UnscentedKalmanFilter (Merwe 1, 2, 0): {r['UKF']['filterpy_ns'] / 1e3:.1f} us/step")
    print(r["rust_out"], end="")

    print()
    print(f"{'filter':<6} {'filterpy':>12} {'Rust step':>11} {'Rust est.':>11} {'ratio':>9} {'ratio est.':>11} {'real time':>10}")
    for name in ("EKF", "UKF"):
        f = r[name]
        ns_py, core, step = f["filterpy_ns"], f["core_ns"], f["step_ns"]
        print(f"{name:<6} {ns_py / 1e3:>9.1f} us {core:>8.1f} ns {step:>8.1f} ns {ns_py / core:>8.0f}x {ns_py / step:>10.0f}x "
              f"{'yes' if step < 100.0 else 'NO':>10}")
    print("(Rust step: ScannerModel::{ekf,ukf}_step, the work filterpy does; Rust est.: ScannerEstimator::step with "
          "the delay ring, the period metrics and the streaming present-time estimate, all the FMU does per sample; goal >= 1000x, real time at 10 MHz < 100 ns)")
    for name in ("EKF", "UKF"):
        f = r[name]
        d_th, d_om = f["max_dtheta"], f["max_domega"]
        print(f"{name}: max |theta_filterpy - theta_rust| = {d_th:.2e} rad ({d_th / AMP:.1e} of the amplitude), "
              f"max |omega diff| = {d_om:.2e} rad/s over {f['compared_steps']} steps")
        if not f["agree"]:
            sys.exit(f"{name}: filterpy and Rust disagree ({d_th:e} rad): not the same model")


if __name__ == "__main__":
    main()
