"""AmdmCircuit experiments (SPEC §3.3, §6.2): steady-state runs with C_s = a·θ² + b (Eq. 85),
spectra of the chain's nodes against the bands of Eq. 97–103, the lumped model y = a_cir·C_s + b_cir
fitted after the chain's delay, the drive feedthrough with and without the high-pass."""
import json
import math
import os
import subprocess

import numpy as np

from .. import ROOT, claims, fmu_path
from ..output import pyplot, save_figure
from ..slave import Slave

F_DR = 31.1e3          # drive frequency [Hz] (Table 5.1 range 31.10-31.15 kHz)
F_C = 500e3            # carrier [Hz]
THETA_AMP = 0.06       # rad
A_S, B_S = -1.5e-9, 15.5e-12   # C_s = A_S*theta^2 + B_S: 15.5 pF at rest, 10.1 pF at 0.06 rad
PHI = 0.3              # motion phase [rad]


def drive(t):
    """V_dr = 30 + 30·sin(ω_dr t) (0-60 V unipolar) and its rate."""
    w = 2 * math.pi * F_DR
    return 30.0 + 30.0 * math.sin(w * t), 30.0 * w * math.cos(w * t)


def motion(t, amp=THETA_AMP):
    """θ at half the drive frequency, and ω."""
    w = math.pi * F_DR
    return amp * math.sin(w * t + PHI), amp * w * math.cos(w * t + PHI)


def c_s(theta):
    return A_S * theta ** 2 + B_S


def run(duration, h=1e-7, amp=THETA_AMP, outputs=('y_cap', 'v_o1', 'v_o2', 'v_o3'), v_bias=None, **params):
    """Steps the AmdmCircuit with the analytic θ(t), V_dr(t) set at the start of each step (V_dr
    held at v_bias instead when given: the ring-down's DC bias). Returns times t_k + h and the
    outputs there (N x len(outputs))."""
    p = dict(profile=2, a_s=A_S, b_s=B_S, noise_sigma=0.0, adc_bits=0)   # the analog chain, no converter
    p.update(params)
    n = int(round(duration / h))
    ts = np.empty(n)
    out = np.empty((n, len(outputs)))
    with Slave(fmu_path('AmdmCircuit'), 'amdm', **p) as s:
        vr_in = [s.vr[k] for k in ('theta', 'omega', 'v_drive', 'dv_drive')]
        vr_out = [s.vr[k] for k in outputs]
        for k in range(n):
            t = k * h
            th, om = motion(t, amp)
            v, dv = drive(t) if v_bias is None else (v_bias, 0.0)
            s.fmu.setReal(vr_in, [th, om, v, dv])
            s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            ts[k] = t + h
            out[k] = s.fmu.getReal(vr_out)
    return ts, out


def lumped(c_lo=None, c_hi=None, f_dr=F_DR, **overrides):
    """The chain's analytic lumped model from the Rust library (`fmu-tool amdm-lumped`)."""
    if c_lo is None:
        c_lo, c_hi = c_s(THETA_AMP), c_s(0.0)
    args = [os.path.join(ROOT, 'target', 'release', 'fmu-tool'), 'amdm-lumped', repr(c_lo), repr(c_hi), repr(f_dr)]
    args += [f'{k}={v}' for k, v in overrides.items()]
    return json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)


def fit_lumped(ts, y, delays):
    """Least squares y(t) ≈ a·C_s(θ(t − d)) + b over a grid of delays d; returns (a, b, d, resid)."""
    best = None
    for d in delays:
        th = np.array([motion(t - d)[0] for t in ts])
        A = np.column_stack([c_s(th) * 1e12, np.ones_like(th)])  # C_s in pF: a conditioned system
        coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        r = y - A @ coef
        rms = float(np.sqrt(np.mean(r ** 2)))
        if best is None or rms < best[3]:
            best = (float(coef[0]) * 1e12, float(coef[1]), float(d), rms, r)
    return best


def spectrum(x, fs):
    """One-sided amplitude spectrum with a Hann window (amplitude-corrected)."""
    w = np.hanning(len(x))
    X = np.fft.rfft((x - np.mean(x)) * w) / (np.sum(w) / 2)
    f = np.fft.rfftfreq(len(x), 1 / fs)
    return f, np.abs(X), float(np.mean(x))


PREDICTED = {
    # Eq. 97-98: V1, V3, V5 in the drive band, V2, V4, V6 around the carrier
    'v_o1': [F_DR, 2 * F_DR, F_C - F_DR, F_C, F_C + F_DR],
    # Eq. 99: the high-pass keeps the carrier band
    'v_o2': [F_C - F_DR, F_C, F_C + F_DR],
    # Eq. 100-102: square law of the carrier band, plus its linear part
    'v_o3': [F_DR, 2 * F_DR, F_C - F_DR, F_C, F_C + F_DR, 2 * F_C - 2 * F_DR, 2 * F_C - F_DR, 2 * F_C,
             2 * F_C + F_DR, 2 * F_C + 2 * F_DR],
    # Eq. 103: the low-pass keeps the f_dr line (and DC)
    'y_cap': [F_DR],
}


def find_peaks(f, a, floor_rel=1e-4):
    """Local maxima of the spectrum above floor_rel of its maximum."""
    thr = floor_rel * a.max()
    idx = [i for i in range(1, len(a) - 1) if a[i] > thr and a[i] >= a[i - 1] and a[i] >= a[i + 1]]
    return [(float(f[i]), float(a[i])) for i in idx]


def match(predicted, peaks, df):
    """For each predicted frequency the strongest found peak within 2 bins, or None."""
    rows = []
    for fp in predicted:
        near = [p for p in peaks if abs(p[0] - fp) <= 2 * df]
        rows.append((fp, max(near, key=lambda p: p[1]) if near else None))
    return rows


NODES = ('y_cap', 'v_o1', 'v_o2', 'v_o3')


def analyse_spectra(ts, out, fs):
    """Per node: (f, amplitude, dc, peaks, [(predicted, found peak or None)]) for the run's nodes."""
    res = {}
    for name in ('v_o1', 'v_o2', 'v_o3', 'y_cap'):
        x = out[:, NODES.index(name)]
        f, a, dc = spectrum(x, fs)
        peaks = find_peaks(f, a)
        res[name] = (f, a, dc, peaks, match(PREDICTED[name], peaks, f[1] - f[0]))
    return res


def plot_spectra(res, path):
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(9, 11))
    for ax, (name, (f, a, dc, _, _)) in zip(axes, res.items()):
        ax.semilogy(f / 1e3, a + 1e-12, lw=0.7)
        for fp in PREDICTED[name]:
            ax.axvline(fp / 1e3, color='r', ls=':', lw=0.8)
        ax.set_xlim(0, 1200)
        ax.set_ylim(a.max() * 1e-7, a.max() * 3)
        ax.set_title(f'{name} (DC {dc:.3g} V); dotted: bands of Eq. 97-103')
        ax.set_ylabel('amplitude [V]')
    axes[-1].set_xlabel('frequency [kHz]')
    save_figure(fig, path, dpi=110)


#: the lumped model's largest residual counts as the 2 f_dr line within this fraction of its
#: predicted amplitude (the residual also holds the carrier's far lines, at a few % of it)
RIPPLE_TOL = 0.1


def ripple_clause(max_resid, predicted, tol=RIPPLE_TOL):
    """What the lumped model's largest residual is: the 2 f_dr line Eq. 104 drops when it is
    within `tol` of that line's predicted amplitude, else more or less than that line."""
    d = claims.relative_difference(max_resid, predicted)
    o = claims.order(max_resid, predicted, tol)
    if o == claims.TIE:
        return (f"the 2·f_dr line Eq. 104 drops (predicted {predicted * 1e3:.2f} mV; within {100 * tol:.0f} %: "
                f"{100 * d:+.1f} %)")
    word = 'more' if o == claims.HIGHER else 'less'
    return (f"{word} than the 2·f_dr line Eq. 104 drops (predicted {predicted * 1e3:.2f} mV; {100 * d:+.1f} %, beyond "
            f"{100 * tol:.0f} %): the residual is not that line alone")


def section(out_dir, quick=False, scheduler=None, workers=None):
    """The report's AMDM section: the spectra plot into out_dir; (markdown lines, parameters)."""
    h = 1e-7
    ts, out = run(2.1e-3, h=h)
    keep = ts > 0.6e-3
    ts, out = ts[keep], out[keep]
    res = analyse_spectra(ts, out, 1 / h)
    plot_spectra(res, os.path.join(out_dir, 'amdm_spectra.png'))
    an = lumped()
    a, b, d, rms, resid = fit_lumped(ts, out[:, 0], an['delay'] + np.linspace(-2e-7, 2e-7, 41))
    md = ['## Case C — the AMDM sensing circuit', '',
          f'`AmdmCircuit` with C_s = a·θ² + b (Eq. 85; {c_s(THETA_AMP) * 1e12:.1f}–{B_S * 1e12:.1f} pF), '
          f'θ = {THETA_AMP} rad at half the {F_DR / 1e3:.1f} kHz drive (0–60 V), carrier 6 V at 500 kHz, '
          'internal rate 20 MHz, communication step 0.1 µs.', '',
          '| | a_cir [V/pF] | b_cir [V] | delay [µs] |', '|---|---|---|---|',
          '| dissertation | −0.3574 | 6.3945 | – |',
          f"| our components, analytic (Eq. 97–104) | {an['a_cir'] * 1e-12:.4f} | {an['b_cir']:.4f} | {an['delay'] * 1e6:.3f} |",
          f'| our components, fitted to the FMU output | {a * 1e-12:.4f} | {b:.4f} | {d * 1e6:.3f} |', '',
          f'Residual of the lumped model: rms {rms * 1e3:.2f} mV, max {np.max(np.abs(resid)) * 1e3:.2f} mV — '
          + ripple_clause(float(np.max(np.abs(resid))), an['ripple_2f']) + '.', '',
          '![AMDM spectra](amdm_spectra.png)', '',
          '| node | predicted band [kHz] | peak found [kHz] | amplitude [V] |', '|---|---|---|---|']
    for name, (_, _, _, _, matched) in res.items():
        for fp, found in matched:
            md.append(f'| {name} | {fp / 1e3:.1f} | ' + (f'{found[0] / 1e3:.1f} | {found[1]:.3g} |' if found else '– | – |'))
    params = {'f_dr_Hz': F_DR, 'theta_amp_rad': THETA_AMP, 'a_s': A_S, 'b_s': B_S,
              'h_s': h, 'duration_s': 2.1e-3, 'analysed_after_s': 0.6e-3, 'noise': 'none', 'lumped_analytic': an}
    return md, params
