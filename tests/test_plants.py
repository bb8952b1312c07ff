"""The MuJoCo plant FMUs (PiezoStagePlant, MicroScannerPlant; plant-models/, mjcf/) from outside:
modal identification, cross-validation against Python's `mujoco` and against scipy, parametric
resonance (shortened sweeps; the full figures: `python -m memscosim.plant_sweeps`), the FMUs'
packaging (MuJoCo's errors, a clean environment, readelf). Speed is a benchmark, not a test:
`target/release/plant-tool bench`.

Every number the issue asks to show is printed (run with `-s` to see them).
"""
import ctypes
import math
import os
import shutil
import subprocess
import sys
import zipfile
from ctypes import c_double
from pathlib import Path

import numpy as np
import pytest

import fmi2_ctypes as F
from fmi2_ctypes import ERROR, OK
from memscosim import FMU_DIR, ROOT
from memscosim import plants as P

STAGE, SCANNER = 'PiezoStagePlant', 'MicroScannerPlant'
TWO_PI = 2 * math.pi


def fmu_file(ident):
    p = Path(FMU_DIR) / f'{ident}.fmu'
    if not p.exists():
        pytest.fail(f'{p} missing: run scripts/setup.sh')
    return p


@pytest.fixture(scope='module')
def fmus(tmp_path_factory):
    return {i: F.FMU(fmu_file(i), tmp_path_factory.mktemp(i)) for i in (STAGE, SCANNER)}


class Plant:
    """An initialised plant instance with fast stepping through ctypes."""

    def __init__(self, fmu, name='plant', **params):
        self.fmu = fmu
        self.inst = fmu.instantiate(name)
        self.vr = {v.name: (v.access, v.vr) for v in fmu.vars}
        assert self.inst.setup(0.0) == OK and self.inst.enter() == OK
        for k, v in params.items():
            t, vr = self.vr[k]
            assert self.inst.set(t, [vr], [v]) == OK, (k, v, self.inst.logger.dump())
        s = self.inst.exit()
        assert s == OK, self.inst.logger.dump()
        self.t = 0.0
        self.k = 0
        self.h = None

    def run(self, n, h, inputs, outputs, value=None):
        """n steps of h; `value(k) -> tuple` of the `inputs` at step k (None: not set).
        Returns the outputs after every step, shape (n, len(outputs))."""
        lib, c = self.inst.lib, self.inst.c
        in_vr = (ctypes.c_uint * max(1, len(inputs)))(*[self.vr[i][1] for i in inputs])
        out_vr = (ctypes.c_uint * len(outputs))(*[self.vr[o][1] for o in outputs])
        vin = (c_double * max(1, len(inputs)))()
        vout = (c_double * len(outputs))()
        res = np.empty((n, len(outputs)))
        if self.h != h:
            self.t0, self.k, self.h = self.t, 0, h
        for i in range(n):
            if inputs:
                vin[:] = value(i)
                assert lib.fmi2SetReal(c, in_vr, len(inputs), vin) == OK
            s = lib.fmi2DoStep(c, self.t0 + self.k * h, h, 1)
            if s != OK:
                raise AssertionError(f'doStep at k={self.k}: {s}\n{self.inst.logger.dump()}')
            self.k += 1
            lib.fmi2GetReal(c, out_vr, len(outputs), vout)
            res[i] = vout[:]
        self.t = self.t0 + self.k * h
        return res

    def free(self):
        self.inst.free()


def rel(a, b):
    """max |a − b| / max |b| per column."""
    scale = np.maximum(np.max(np.abs(b), axis=0), 1e-300)
    return np.max(np.abs(a - b), axis=0) / scale


# ---- modal identification ------------------------------------------------------------------------
STAGE_MODES = [('u_tilt_y', 'theta_y', 1714.5), ('u_tilt_x', 'theta_x', 1716.0), ('u_z', 'z', 1002.0)]
ZETA_STAGE = 0.005
B_C = 3782.5


def test_stage_modal_identification_static_gain_and_off_axis(fmus):
    """Ring-down after a 0.2 ms pulse, fitted with c + A e^(−σt) cos(ω_d t + φ): every driven mode's
    frequency within 0.1 % and damping ratio within 2 %; the tilt static gain (1 V step, the fitted
    offset times ω_n²) within 1 % of b_c; the off-axis tilt fraction at 1700 Hz with and without
    the stage's compensation, against the prediction from the README's drive equations."""
    fmu = fmus[STAGE]
    h = 1.6e-6
    print('\nPiezoStagePlant modal identification (ring-down fit through the FMU, h = 1.6 us):')
    fitted = {}
    for u, y, f_t in STAGE_MODES:
        p = Plant(fmu, 'modal', gyro_noise=0.0)
        pulse = int(round(2e-4 / h))
        p.run(pulse, h, [u], [y], lambda k: (5.0,))
        p.run(int(2e-4 / h), h, [u], [y], lambda k: (0.0,))
        n = int(round(25e-3 / h))
        r = p.run(n, h, [u], [y], lambda k: (0.0,))[:, 0]
        p.free()
        fit = P.fit_ringdown(np.arange(n) * h, r)
        fitted[y] = fit
        print(f'  {y:8s} f_n = {fit["f_n"]:9.3f} Hz (target {f_t:7.1f}, {100 * (fit["f_n"] / f_t - 1):+.4f} %)   '
              f'zeta = {fit["zeta"]:.6f} (target {ZETA_STAGE}, {100 * (fit["zeta"] / ZETA_STAGE - 1):+.3f} %)')
        assert abs(fit['f_n'] / f_t - 1) < 1e-3
        assert abs(fit['zeta'] / ZETA_STAGE - 1) < 0.02

    # static gain: 1 V step on the main axis
    p = Plant(fmu, 'static', gyro_noise=0.0)
    n = int(round(40e-3 / h))
    r = p.run(n, h, ['u_tilt_y'], ['theta_y'], lambda k: (1.0,))[:, 0]
    p.free()
    fit = P.fit_ringdown(np.arange(n) * h, r)
    b_c = fit['c'] * (TWO_PI * fitted['theta_y']['f_n']) ** 2
    print(f'  tilt static gain: theta_static = {fit["c"]:.6e} rad/V, b_c = theta_static*omega_n^2 = {b_c:.2f} '
          f'rad/s^2/V (target {B_C}, {100 * (b_c / B_C - 1):+.4f} %)')
    assert abs(b_c / B_C - 1) < 0.01

    # off-axis fraction at 1700 Hz, 1 V, soft start (raised cosine over 20 ms)
    f = 1700.0
    n = int(round(80e-3 / h))
    ramp = int(round(20e-3 / h))

    def drive(k):
        t = k * h
        w = 0.5 * (1 - math.cos(math.pi * min(k, ramp) / ramp))
        return (w * math.sin(TWO_PI * f * t),)
    m, _ = P.load('piezo_stage')
    psi, resid = P.numeric(m, 'pzt_misalignment')[0], P.numeric(m, 'compensation_residual')[0]

    def H(fn, z):
        wn, w = TWO_PI * fn, TWO_PI * f
        return 1.0 / abs(complex(wn * wn - w * w, 2 * z * wn * w))
    fx, fy = fitted['theta_x']['f_n'], fitted['theta_y']['f_n']
    out = {}
    for comp in (False, True):
        p = Plant(fmu, 'offaxis', gyro_noise=0.0, offaxis_compensation=comp)
        r = p.run(n, h, ['u_tilt_y'], ['theta_x', 'theta_y'], drive)
        p.free()
        tail = slice(n - int(round(20e-3 / h)), n)
        t = np.arange(n)[tail] * h
        ax, _ = P.sine_amplitude(t, r[tail, 0], f)
        ay, _ = P.sine_amplitude(t, r[tail, 1], f)
        # README: tau_rx/tau_ry = tan(psi)*(residual if compensated), both tilt inertias equal
        pred = math.tan(psi) * (resid if comp else 1.0) * H(fx, ZETA_STAGE) / H(fy, ZETA_STAGE)
        out[comp] = ax / ay
        print(f'  off-axis tilt / main-axis tilt at 1700 Hz, compensation {"on " if comp else "off"}: '
              f'{100 * ax / ay:.4f} % (main {ay:.4e} rad; README prediction {100 * pred:.4f} %)')
        assert abs(out[comp] / pred - 1) < 0.02
    assert out[True] <= 1e-3 < out[False]


def test_all_six_stage_modes_in_python_mujoco():
    """The same MJCF in Python's mujoco: every joint given an initial velocity, free decay, each
    joint's trace fitted (the in-plane modes have no drive, so the FMU cannot show them)."""
    import mujoco
    m, d = P.load('piezo_stage')
    targets = dict(x=3000.0, y=3000.0, z=1002.0, rx=1716.0, ry=1714.5, rz=2500.0)
    dofs = [int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in targets]
    d.qvel[:] = [1e-6, 1e-6, 1e-6, 1e-3, 1e-3, 1e-3]
    n = int(round(20e-3 / m.opt.timestep))
    every = 5
    rec = np.empty((n // every, 6))
    for i in range(n):
        mujoco.mj_step(m, d)
        if i % every == every - 1:
            rec[i // every] = [d.qpos[m.jnt_qposadr[j]] for j in range(6)]
    t = (np.arange(n // every) + 1) * every * m.opt.timestep
    print('\nPiezoStagePlant MJCF, all six joint modes (Python mujoco ring-down):')
    for k, (j, f_t) in enumerate(targets.items()):
        fit = P.fit_ringdown(t, rec[:, k])
        print(f'  {j:3s} f_n = {fit["f_n"]:9.3f} Hz ({100 * (fit["f_n"] / f_t - 1):+.4f} %)  '
              f'zeta = {fit["zeta"]:.6f} ({100 * (fit["zeta"] / ZETA_STAGE - 1):+.3f} %)')
        assert abs(fit['f_n'] / f_t - 1) < 1e-3 and abs(fit['zeta'] / ZETA_STAGE - 1) < 0.02
    assert dofs == list(range(6))


SCANNER_MODES = {'scanner_ch4': (624.6, 0.0066, 2e-5, 0.12), 'scanner_ch5': (None, None, 2e-6, 3e-3)}
#: Table 5.2 (J, the identified k, b) and Table 5.1's ring-down bias
J5, K5, B5, V_RINGDOWN = 1.15e-14, 1.10e-4, 5.95e-12, 23.76


def test_scanner_modal_identification(fmus):
    """Small-amplitude ring-down (1 mrad, no drive, no bias, no thermal noise) through the FMU: the
    torsion mode within 0.1 % and 2 % of its target (ch4: 624.6 Hz, 0.0066 from the dissertation;
    ch5: the mechanics alone, sqrt(k_mech/J)/2pi and b/(2 sqrt(k_mech J)) with J, b of Table 5.2 and
    k_mech = k − 23.76²·Σ Cᵢ/wᵢ², the stiffness behind Table 5.2's k identified under the 23.76 V bias:
    mjcf/scanner_ch5/README.md)."""
    ks = P.identified_stiffness('scanner_ch5')
    assert (ks['k_identified'], ks['V_bias']) == (K5, V_RINGDOWN)
    k_mech = K5 - V_RINGDOWN ** 2 * ks['kappa']
    assert abs(ks['k_joint'] / k_mech - 1) < 1e-12, ks
    print(f'\nMicroScannerPlant modal identification (ring-down fit through the FMU): scanner_ch5 k_mech = '
          f'{K5:g} - {V_RINGDOWN}^2 * {ks["kappa"]:.6e} = {k_mech:.10e} N m (MJCF {ks["k_joint"]:.10e})')
    for dev, (f_t, z_t, h, dur) in SCANNER_MODES.items():
        if f_t is None:
            f_t, z_t = math.sqrt(k_mech / J5) / TWO_PI, B5 / (2 * math.sqrt(k_mech * J5))
        p = Plant(fmus[SCANNER], dev, model=dev, theta_start=1e-3, V_bias=0.0, T_noise=0.0)
        n = int(round(dur / h))
        r = p.run(n, h, ['v_drive'], ['theta'], lambda k: (0.0,))[:, 0]
        p.free()
        fit = P.fit_ringdown((np.arange(n) + 1) * h, r)
        print(f'  {dev}: f_n = {fit["f_n"]:10.4f} Hz (target {f_t:.4f}, {100 * (fit["f_n"] / f_t - 1):+.5f} %)   '
              f'zeta = {fit["zeta"]:.6f} (target {z_t:.6f}, {100 * (fit["zeta"] / z_t - 1):+.4f} %)')
        assert abs(fit['f_n'] / f_t - 1) < 1e-3 and abs(fit['zeta'] / z_t - 1) < 0.02


@pytest.fixture(scope='module')
def ch5_climb(tmp_path_factory):
    """scanner_ch5 as in the dissertation's experiments (section 5.4.2): 0–60 V swept down from
    31.75 kHz (1 mrad start) through 31.15 → 31.10 kHz, held 5 ms at 31.10 kHz, then the drive
    switched from AC to the 23.76 V DC bias and 15 ms of ring-down recorded at 1 MHz."""
    d = tmp_path_factory.mktemp('ch5')
    rows = P.run_sweep('scanner_ch5', d / 'ch5.csv', trace=d / 'ch5_trace.csv',
                       sched='0:31750,0.045:31150,0.065:31100,0.07:31100', cut=0.07, t_end=0.085, v_after=V_RINGDOWN,
                       h=1e-7, window=5e-4, theta_start=1e-3, trace_from=0.07, decimate=10)
    return rows, np.genfromtxt(d / 'ch5_trace.csv', delimiter=',', names=True)


def test_ch5_ringdown_under_bias_recovers_table_5_2_k(fmus, ch5_climb):
    """The dissertation identified k from a ring-down under Table 5.1's 23.76 V DC bias on the same
    electrodes; the plant, identified that way, gives Table 5.2's 1.10e-4 N m within 1 %:
    (a) small signal through the FMU (1 mrad, v_drive = 23.76 V held, no noise): the effective
    stiffness J·ω_n² = k_mech + 23.76²·Σ Cᵢ/wᵢ², and ζ = b/(2 sqrt(k J)) of Table 5.2;
    (b) as the experiment did it: the free oscillation after the AC drive at 31.10 kHz is switched to
    the DC bias, from about 0.04 rad, fitted over 10 ms with a linear spring and damper (the
    amplitude-dependent comb stiffness makes this fit a little softer than (a))."""
    h, dur = 2e-6, 3e-3
    p = Plant(fmus[SCANNER], 'rd-bias', model='scanner_ch5', theta_start=1e-3, V_bias=0.0, T_noise=0.0)
    n = int(round(dur / h))
    r = p.run(n, h, ['v_drive'], ['theta'], lambda k: (V_RINGDOWN,))[:, 0]
    p.free()
    fit = P.fit_ringdown((np.arange(n) + 1) * h, r)
    k_a = J5 * (TWO_PI * fit['f_n']) ** 2
    z_t = B5 / (2 * math.sqrt(K5 * J5))
    print(f'\nscanner_ch5 ring-down under {V_RINGDOWN} V DC bias: (a) small signal: f_n = {fit["f_n"]:.4f} Hz, '
          f'k = J w^2 = {k_a:.6e} N m ({100 * (k_a / K5 - 1):+.4f} % vs Table 5.2), zeta = {fit["zeta"]:.6f} '
          f'({100 * (fit["zeta"] / z_t - 1):+.3f} % vs {z_t:.6f}), offset {fit["c"]:.1e} rad')
    assert abs(k_a / K5 - 1) < 0.01
    assert abs(fit['zeta'] / z_t - 1) < 0.02
    assert abs(fit['c']) < 1e-6
    _, tr = ch5_climb
    s = tr['t_s'] <= tr['t_s'][0] + 10e-3
    fit = P.fit_ringdown(tr['t_s'][s], tr['theta_rad'][s])
    k_b = J5 * (TWO_PI * fit['f_n']) ** 2
    a0, a1 = np.abs(tr['theta_rad'][s][:100]).max(), np.abs(tr['theta_rad'][s][-100:]).max()
    print(f'  (b) after the drive at 31.10 kHz, {a0:.4f} -> {a1:.4f} rad in 10 ms: f_n = {fit["f_n"]:.4f} Hz, '
          f'k = {k_b:.6e} N m ({100 * (k_b / K5 - 1):+.3f} % vs Table 5.2), zeta = {fit["zeta"]:.6f}, '
          f'b = 2 zeta w J = {2 * fit["zeta"] * TWO_PI * fit["f_n"] * J5:.4e} N m s')
    assert a0 > 0.03
    assert abs(k_b / K5 - 1) < 0.01
    assert np.all(tr['v_drive_v'][1:] == V_RINGDOWN)  # row 0: the last AC step, ending at the switch


# ---- cross-validation (a): Python's mujoco with the forcing written again -----------------------
def test_cross_validation_against_python_mujoco(fmus):
    """10 000 communication steps of each plant FMU against the same MJCF stepped from Python's
    mujoco with the forcing (and the thermal noise's generator, the gyro model) written again in
    plants.py: agreement to 1e-9 of each output's range (in practice bit for bit)."""
    print('\ncross-validation against Python mujoco, max |FMU - Python| / max |Python| per output:')
    N = 10_000
    # scanner_ch4: drive inside the tongue, thermal noise, first-order hold of the drive
    for dev, h, f, th0 in (('scanner_ch4', 2e-6, 1290.0, 0.01), ('scanner_ch5', 1e-7, 31600.0, 1e-3)):
        p = Plant(fmus[SCANNER], dev, model=dev, theta_start=th0, seed=11)
        py = P.PyScanner(dev, theta_start=th0, seed=11)

        def vin(k):
            ph = TWO_PI * f * k * h
            return 30 + 30 * math.sin(ph), 30 * TWO_PI * f * math.cos(ph)
        fmu_out = p.run(N, h, ['v_drive', 'dv_drive'], ['theta', 'omega'], vin)
        p.free()
        ref = np.empty((N, 2))
        for k in range(N):
            v, dv = vin(k)
            py.advance(k * h, h, v, dv)
            ref[k] = py.theta, py.omega
        e = rel(fmu_out, ref)
        print(f'  {dev}: theta {e[0]:.3e}  omega {e[1]:.3e}  ({N} steps of {h:g} s, max |theta| {np.abs(ref[:, 0]).max():.3e} rad)')
        assert np.all(e <= 1e-9)
    # stage: both tilt drives and the vertical drive, temperature drift, the full gyro model
    h = 1.6e-6
    p = Plant(fmus[STAGE], 'xval', seed=5, offaxis_compensation=False)
    py = P.PyStage(compensation=False, gyro=P.GYRO_DEFAULTS, seed=5)
    outs = ['theta_x', 'theta_y', 'omega_x', 'omega_y', 'z', 'v_z', 'gyro_x', 'gyro_y', 'gyro_z']

    def uin(k):
        t = k * h
        return 0.3 * math.sin(TWO_PI * 1716 * t), math.sin(TWO_PI * 1700 * t), 0.5 * math.sin(TWO_PI * 1002 * t), 22.9 + 1e3 * t
    fmu_out = p.run(N, h, ['u_tilt_x', 'u_tilt_y', 'u_z', 'temperature'], outs, uin)
    p.free()
    ref = np.empty((N, len(outs)))
    for k in range(N):
        u = uin(k)
        py.advance(k * h, h, u[:3], u[3])
        ref[k] = [py.q(3), py.q(4), py.v(3), py.v(4), py.q(2), py.v(2)] + py.output
    e = rel(fmu_out, ref)
    print('  PiezoStagePlant: ' + '  '.join(f'{o} {x:.1e}' for o, x in zip(outs, e)))
    assert np.all(e <= 1e-9)


# ---- cross-validation (b): the README's equations through scipy --------------------------------
def _ode_check(device, fmu, V, t_end, dt, theta0, params, label, fv):
    """FMU at communication step = MuJoCo timestep (RK4, the forcing evaluated at every stage;
    the drive held over each step at its value at the step's midpoint) vs solve_ivp (DOP853,
    rtol 1e-12) of the README equation with the continuous drive. What is left is derived from
    the scheme and the input: RK4's phase error (ω dt)⁴/120 per radian, and the midpoint hold of
    a drive at f_v, whose mean square (what the comb's torque sees) is off by (ω_v dt)²/24
    relative — an error of the pumping itself, which the parametric response integrates over
    the ω t radians:
        tol_θ(t) = 2·A·ω t·[(ω dt)⁴/120 + (ω_v dt)²/24],   tol_ω = ω_max·tol_θ,
    with ω the highest small-signal frequency the drive can produce (ω² = (k + k_e,max)/J)."""
    c = P.scanner_constants(device)
    J, k = c['J'], c['k']
    ke = max(V(t) ** 2 for t in np.linspace(0, t_end, 2001)) * sum(C / w ** 2 for C, _, w in c['drive'].terms)
    if c['sense'] is not None:
        ke += params.get('V_bias', 10.0) ** 2 * sum(C / w ** 2 for C, _, w in c['sense'].terms)
    w = math.sqrt((k + ke) / J)
    n = int(round(t_end / dt))
    p = Plant(fmu, label, model=device, theta_start=theta0, T_noise=0.0, timestep=dt, **params)
    out = p.run(n, dt, ['v_drive'], ['theta', 'omega'], lambda i: (V((i + 0.5) * dt),))
    p.free()
    vb = params.get('V_bias', 10.0)
    sol = P.scanner_ode(device, V, t_end + dt, theta0=theta0, omega0=0.0, V_bias=vb)
    tn = (np.arange(n) + 1) * dt
    th_ode, om_ode = sol.sol(tn)
    A = np.abs(th_ode).max()
    wv = TWO_PI * fv
    tol = 2 * A * w * t_end * ((w * dt) ** 4 / 120 + (wv * dt) ** 2 / 24)
    e_th = np.abs(out[:, 0] - th_ode).max()
    e_om = np.abs(out[:, 1] - om_ode).max()
    return e_th, e_om, tol, w * tol, A


def test_cross_validation_against_scipy(fmus):
    """Both scanners, driven parametrically (0–60 V inside the tongue) from 20 mrad / 2 mrad:
    the FMU within the derived tolerance of solve_ivp, and the error falls about fourfold when
    the timestep halves (the drive's midpoint hold, second order, dominates RK4's fourth)."""
    print('\ncross-validation against solve_ivp of the README equations:')
    cases = [('scanner_ch4', 1290.0, 10e-3, 2e-6, 0.02),
             ('scanner_ch5', 31600.0, 0.4e-3, 1e-7, 2e-3)]
    for dev, fv, t_end, dt, th0 in cases:
        def V(t, fv=fv):
            return 30 + 30 * math.sin(TWO_PI * fv * t)
        e1 = _ode_check(dev, fmus[SCANNER], V, t_end, dt, th0, {}, 'ode', fv)
        e2 = _ode_check(dev, fmus[SCANNER], V, t_end, dt / 2, th0, {}, 'ode2', fv)
        print(f'  {dev}: dt = {dt:g} s: |dtheta| = {e1[0]:.3e} rad (tol {e1[2]:.3e}), |domega| = {e1[1]:.3e} rad/s '
              f'(tol {e1[3]:.3e}), amplitude {e1[4]:.3e} rad; dt/2: |dtheta| = {e2[0]:.3e} (ratio {e1[0] / e2[0]:.2f})')
        assert e1[0] <= e1[2] and e1[1] <= e1[3]
        assert e2[0] <= e2[2] and e2[1] <= e2[3]
        assert 3.0 < e1[0] / e2[0] < 5.0


def test_stage_against_scipy(fmus):
    """The main tilt mode driven at 1700 Hz from rest: θ̈ = −ω²θ − 2ζωθ̇ + b_c·u (README) vs the
    FMU at its default timestep (RK4), the drive held at each step's midpoint; tolerance derived
    as for the scanners (a directly forced mode: the hold's (ω_v dt)²/24 amplitude error of the
    drive, not integrated over time)."""
    from scipy.integrate import solve_ivp
    m, _ = P.load('piezo_stage')
    wn, z, dt = TWO_PI * 1714.5, 0.005, float(m.opt.timestep)
    f = 1700.0
    t_end = 5e-3
    n = int(round(t_end / dt))
    p = Plant(fmus[STAGE], 'ode', gyro_noise=0.0)
    out = p.run(n, dt, ['u_tilt_y'], ['theta_y', 'omega_y'], lambda i: (math.sin(TWO_PI * f * (i + 0.5) * dt),))
    p.free()
    sol = solve_ivp(lambda t, x: [x[1], -wn * wn * x[0] - 2 * z * wn * x[1] + B_C * math.sin(TWO_PI * f * t)],
                    (0, t_end + dt), [0.0, 0.0], method='DOP853', rtol=1e-12, atol=1e-16, dense_output=True)
    tn = (np.arange(n) + 1) * dt
    th, om = sol.sol(tn)
    A = np.abs(th).max()
    tol = 2 * A * (wn * t_end * (wn * dt) ** 4 / 120 + (TWO_PI * f * dt) ** 2 / 24)
    e_th, e_om = np.abs(out[:, 0] - th).max(), np.abs(out[:, 1] - om).max()
    print(f'\n  PiezoStagePlant theta_y: |dtheta| = {e_th:.3e} rad (tol {tol:.3e}), |domega| = {e_om:.3e} rad/s '
          f'(tol {wn * tol:.3e}), amplitude {A:.3e} rad')
    assert e_th <= tol and e_om <= wn * tol


# ---- parametric resonance (shortened; full sweeps: python -m memscosim.plant_sweeps) ------------
def test_parametric_resonance_ch4_shortened(tmp_path):
    """0–60 V, start angle 1 mrad near the tongue (the full run starts at 1600 Hz from thermal
    noise), swept 1330 → 1258 Hz in 0.5 s, held 0.1 s, cut (V_dr = 0, V_bias = 10 V kept), 80 ms of
    free oscillation: the motion locks at half the drive frequency and reaches about 0.15 rad; the
    free decay has ζ = 0.0066 within 2 %."""
    rows = P.run_sweep('scanner_ch4', tmp_path / 'ch4.csv', trace=tmp_path / 'ch4_trace.csv',
                       sched='0:1330,0.5:1258,0.6:1258', cut=0.6, t_end=0.68, h=2e-6, window=0.01,
                       theta_start=1e-3, trace_from=0.6, decimate=5)
    hold = rows[(rows['t_end_s'] > 0.52) & (rows['t_end_s'] <= 0.6)]
    amp = float(np.median(hold['theta_amp_rad']))
    ratio = hold['lock_ratio']
    fm = float(np.median(hold['f_motion_hz']))
    tr = np.genfromtxt(tmp_path / 'ch4_trace.csv', delimiter=',', names=True)
    fit = P.fit_ringdown(tr['t_s'], tr['theta_rad'])
    print(f'\nscanner_ch4 (shortened sweep): held at 1258 Hz: amplitude {amp:.4f} rad, motion {fm:.3f} Hz '
          f'(f_drive/2 = 629 Hz, lock ratio {ratio.min():.6f}..{ratio.max():.6f}); after the cut: '
          f'f = {fit["f_n"]:.3f} Hz, zeta = {fit["zeta"]:.5f} ({100 * (fit["zeta"] / 0.0066 - 1):+.2f} %)')
    assert 0.12 < amp < 0.20
    assert np.all(np.abs(ratio - 1) < 1e-3)
    assert abs(fit['zeta'] / 0.0066 - 1) < 0.02
    assert abs(fit['f_n'] / 624.6 - 1) < 5e-3


def test_parametric_resonance_ch5_shortened(ch5_climb):
    """0–60 V, swept down from 31.75 kHz (1 mrad start) through the dissertation's band
    31.15 → 31.10 kHz (then held at 31.10 kHz): the motion locks at half the drive frequency
    (|f_m/(f_d/2) − 1| ≤ 1e-3) on the way down and stays locked through the whole band and the hold,
    at 0.03–0.05 rad (the lock needs the mechanical k behind Table 5.2's bias-identified k:
    mjcf/scanner_ch5/README.md)."""
    rows, _ = ch5_climb
    lr = P.lock_range(rows, tol=1e-3, min_amp=0.01)
    assert lr is not None
    d = rows[rows['driven'] == 1]
    band = d[(d['f_drive_hz'] <= 31150) & (d['f_drive_hz'] >= 31100)]
    amp = float(d['theta_amp_rad'].max())
    print(f'\nscanner_ch5 (shortened sweep): locked at f_drive/2 from {lr[0]:.1f} down to {lr[1]:.1f} Hz, '
          f'max amplitude {amp:.4f} rad; in the band 31150 -> 31100 Hz ({len(band)} windows of 0.5 ms, incl. the hold): '
          f'lock ratio {band["lock_ratio"].min():.6f}..{band["lock_ratio"].max():.6f}, amplitude '
          f'{band["theta_amp_rad"].min():.4f}..{band["theta_amp_rad"].max():.4f} rad')
    assert lr[0] > 31500 and lr[1] <= 31100.5
    assert len(band) >= 40
    assert np.all(np.abs(band['lock_ratio'] - 1) <= 1e-3)
    assert np.all((band['theta_amp_rad'] > 0.03) & (band['theta_amp_rad'] < 0.05))


# ---- packaging ------------------------------------------------------------------------------------
def _venv_python():
    return str(Path(ROOT) / '.venv' / 'bin' / 'python')


FMPY_BOTH = r'''
import sys, math
order = sys.argv[1]
if order == 'mujoco-first':
    import mujoco
    m = mujoco.MjModel.from_xml_path(sys.argv[2] + '/mjcf/scanner_ch4/scene.xml')
    d = mujoco.MjData(m); mujoco.mj_step(m, d)
import fmpy
res = {}
for ident, start in (('PiezoStagePlant', {'u_tilt_y': 1.0}), ('MicroScannerPlant', {'theta_start': 0.01})):
    r = fmpy.simulate_fmu(sys.argv[3] + '/' + ident + '.fmu', stop_time=2e-3, step_size=2e-5, output_interval=2e-5,
                          start_values=start)
    res[ident] = r
if order == 'fmu-first':
    import mujoco
    m = mujoco.MjModel.from_xml_path(sys.argv[2] + '/mjcf/scanner_ch5/scene.xml')
    d = mujoco.MjData(m)
    for _ in range(10): mujoco.mj_step(m, d)
try:
    mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><joint/></body></worldbody></mujoco>')
except ValueError as e:
    print('python-mujoco-error-handled:', str(e).splitlines()[0])
th = res['MicroScannerPlant']['theta']; ty = res['PiezoStagePlant']['theta_y']
maps = open('/proc/self/maps').read()
libs = sorted({l.split(None, 5)[5].replace(' (deleted)', '') for l in maps.splitlines() if 'libmujoco' in l})
print('ok', len(th), float(abs(th).max()), float(abs(ty).max()), libs)
'''


@pytest.mark.parametrize('order', ['mujoco-first', 'fmu-first'])
def test_plant_fmus_run_from_fmpy_beside_python_mujoco(order, tmp_path):
    """fmpy runs both plant FMUs in a process that also uses Python's mujoco (imported before or
    after the FMU's libmujoco); one MuJoCo 3.17.0 serves both, the host survives an error raised in
    Python's mujoco, and the FMU results are sane."""
    script = tmp_path / 'both.py'
    script.write_text(FMPY_BOTH)
    r = subprocess.run([_venv_python(), str(script), order, ROOT, str(FMU_DIR)], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path)
    print(f'\n[{order}] ' + r.stdout.strip().replace('\n', '\n    '))
    assert r.returncode == 0, r.stderr
    last = r.stdout.strip().splitlines()[-1].split(' ', 4)
    assert last[0] == 'ok' and int(last[1]) >= 100
    assert 0.005 < float(last[2]) < 0.02 and 1e-5 < float(last[3]) < 1e-3
    assert 'python-mujoco-error-handled' in r.stdout
    assert not (tmp_path / 'MUJOCO_LOG.TXT').exists()


def test_missing_or_broken_mjcf_is_fmi2Error_with_mujocos_message(tmp_path):
    """MicroScannerPlant extracted, its MJCF broken three ways: fmi2ExitInitializationMode returns
    fmi2Error, the logged message carries MuJoCo's own text, and the host goes on (a good instance
    in the same process steps afterwards)."""
    src = fmu_file(SCANNER)
    fmu = F.FMU(src, tmp_path / 'x', load=True)
    res = fmu.unzip_dir / 'resources'
    p = res / 'scanner_ch4' / 'scanner_ch4.xml'
    p.write_text(p.read_text().replace('<joint name="tilt"', '<joint bogus="1" name="tilt"'))
    p = res / 'scanner_ch5' / 'scanner_ch5.xml'
    p.write_text(p.read_text().replace('</mujoco>', ''))
    cases = {'scanner_ch4': 'Schema violation: unrecognized attribute', 'scanner_ch5': 'XML_ERROR_PARSING',
             'scanner_ch9': 'Error opening file'}
    print()
    for model, needle in cases.items():
        inst = fmu.instantiate('broken')
        assert inst.setup(0.0) == OK and inst.enter() == OK
        assert inst.set('String', [fmu.by_name['model'].vr], [model]) == OK
        s = inst.exit()
        msgs = [r.message for r in inst.logger.records if r.status == ERROR]
        print(f'  model={model}: status {F.STATUS_NAMES[s]}: {msgs[-1].splitlines()[0] if msgs else None}')
        assert s == ERROR and any(needle in m and 'MuJoCo' in m for m in msgs), inst.logger.dump()
        inst.free()
    good = Plant(F.FMU(src, tmp_path / 'good'), 'good', theta_start=0.01)
    r = good.run(100, 1e-5, [], ['theta'])
    good.free()
    assert np.all(np.isfinite(r)) and np.abs(r).max() > 1e-3


CLEAN = r'''
import sys, fmpy, os
r = fmpy.simulate_fmu(sys.argv[1], stop_time=1e-3, step_size=1e-5, output_interval=1e-5, start_values={sys.argv[2]: float(sys.argv[3])})
# the mapped libmujoco (fmpy has removed its extraction folder by now: the path ends in ' (deleted)')
libs = sorted({l.split(None, 5)[5].replace(' (deleted)', '') for l in open('/proc/self/maps').read().splitlines() if 'libmujoco' in l})
print(repr(os.environ.get('LD_LIBRARY_PATH')), os.environ.get('PATH'), len(r), float(abs(r[sys.argv[4]]).max()), libs)
'''


@pytest.mark.parametrize('ident', [STAGE, SCANNER])
def test_fmu_copy_runs_in_a_clean_environment(ident, tmp_path):
    """A copy of the FMU in a temporary folder runs with an empty LD_LIBRARY_PATH, no project venv on
    PATH (the venv's python binary by absolute path, which never imports mujoco), from another
    working directory; the only libmujoco in the process is the one inside the FMU."""
    copy = tmp_path / 'elsewhere' / f'{ident}.fmu'
    copy.parent.mkdir()
    shutil.copy(fmu_file(ident), copy)
    script = tmp_path / 'clean.py'
    script.write_text(CLEAN)
    env = {'LD_LIBRARY_PATH': '', 'PATH': '/usr/bin:/bin', 'HOME': str(tmp_path), 'TMPDIR': str(tmp_path)}
    start = ('u_tilt_y', 1.0, 'theta_y') if ident == STAGE else ('theta_start', 0.01, 'theta')
    r = subprocess.run([_venv_python(), '-I', str(script), str(copy), start[0], str(start[1]), start[2]], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    print(f'\n  {ident}: {r.stdout.strip()}')
    assert r.returncode == 0, r.stderr
    libs = eval(r.stdout.strip().split(' ', 4)[4])
    assert libs and all(str(tmp_path) in lib and '/binaries/linux64/libmujoco.so.3.17.0' in lib for lib in libs), libs
    assert '.venv' not in r.stdout.split()[1]
    assert 1e-5 < float(r.stdout.split()[3]) < 0.05


ALLOWED = {'libc.so.6', 'libm.so.6', 'libpthread.so.0', 'libdl.so.2', 'libgcc_s.so.1', 'libstdc++.so.6',
           'ld-linux-x86-64.so.2'}


def _dynamic(path):
    out = subprocess.run(['readelf', '-d', str(path)], capture_output=True, text=True, check=True).stdout
    needed = [l.split('[')[1].rstrip(']') for l in out.splitlines() if '(NEEDED)' in l]
    runpath = [l.split('[')[1].rstrip(']') for l in out.splitlines() if '(RUNPATH)' in l or '(RPATH)' in l]
    kinds = [k for k in ('RUNPATH', 'RPATH') if f'({k})' in out]
    return needed, runpath, kinds


@pytest.mark.parametrize('ident', [STAGE, SCANNER])
def test_readelf_shows_only_system_libraries_and_the_bundled_libmujoco(ident, tmp_path):
    with zipfile.ZipFile(fmu_file(ident)) as z:
        names = z.namelist()
        z.extractall(tmp_path)
    so = tmp_path / 'binaries' / 'linux64' / f'{ident}.so'
    needed, runpath, kinds = _dynamic(so)
    mj_needed, mj_runpath, _ = _dynamic(tmp_path / 'binaries' / 'linux64' / 'libmujoco.so.3.17.0')
    print(f'\n  {ident}.so NEEDED {needed}, {kinds} {runpath}\n  bundled libmujoco.so.3.17.0 NEEDED {mj_needed}')
    assert set(needed) <= ALLOWED | {'libmujoco.so.3.17.0'} and 'libmujoco.so.3.17.0' in needed
    assert kinds == ['RUNPATH'] and runpath == ['$ORIGIN']
    assert 'binaries/linux64/libmujoco.so.3.17.0' in names
    # libmujoco itself needs glibc only (librt.so.1 is part of glibc)
    assert set(mj_needed) <= ALLOWED | {'librt.so.1'} and not mj_runpath

