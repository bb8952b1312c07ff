"""AmdmCircuit through fmpy (SPEC §3.3, §6.2; issue: circuits of cases B and C).

With C_s = a·θ² + b (Eq. 85) and a steady sinusoidal θ at half the 31.1 kHz drive:
- the spectra of v_o1, v_o2, v_o3 show the bands Eq. 97-103 predict (plot: build/results/amdm_spectra.png,
  peak table: build/results/amdm_peaks.csv);
- y_cap = a_cir·C_s(θ(t − delay)) + b_cir with the a_cir, b_cir, delay of the analytic lumped model;
- the drive feedthrough at y_cap is measured with and without the high-pass;
- the result does not depend on the communication step."""
import csv
import math
import os

import numpy as np
import pytest

from memscosim import RESULTS
from memscosim.case_c import amdm

H = 1e-7
FS = 1 / H


@pytest.fixture(scope='module')
def steady():
    # 0.6 ms of transient (filters settle in ~0.2 ms), then 1.5 ms analysed
    ts, out = amdm.run(2.1e-3, h=H)
    keep = ts > 0.6e-3
    return ts[keep], out[keep]


def test_spectra_show_the_predicted_bands(steady):
    ts, out = steady
    res = amdm.analyse_spectra(ts, out, FS)
    rows = []
    for name, (f, a, dc, peaks, matched) in res.items():
        df = f[1] - f[0]
        for fp, found in matched:
            rows.append([name, fp, found[0] if found else '', found[1] if found else ''])
            assert found is not None, f'{name}: no peak near the predicted {fp:.0f} Hz'
        # every strong peak is one of the predicted bands (no unexplained line above 1 % of the max)
        strong = [p for p in peaks if p[1] > 0.01 * a.max()]
        for fpk, amp in strong:
            assert any(abs(fpk - fp) <= 2 * df for fp in amdm.PREDICTED[name]), (name, fpk, amp)
    os.makedirs(RESULTS, exist_ok=True)
    amdm.plot_spectra(res, os.path.join(RESULTS, 'amdm_spectra.png'))
    with open(os.path.join(RESULTS, 'amdm_peaks.csv'), 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['node', 'predicted_Hz', 'found_Hz', 'found_amplitude_V'])
        w.writerows(rows)
    print('\nAMDM spectra: predicted band -> peak found (Hz, V)')
    for r in rows:
        print(f'  {r[0]:6s} {r[1]:10.0f} -> {r[2]:10.0f} {r[3]:.3e}')


def test_output_is_the_lumped_model_after_the_delay(steady):
    ts, out = steady
    y = out[:, 0]
    an = amdm.lumped()
    delays = an['delay'] + np.linspace(-2e-7, 2e-7, 41)
    a, b, d, rms, resid = amdm.fit_lumped(ts, y, delays)
    print(f"\nlumped model: analytic a_cir {an['a_cir'] * 1e-12:.5f} V/pF, b_cir {an['b_cir']:.5f} V, "
          f"delay {an['delay'] * 1e6:.4f} us (group delay {an['group_delay'] * 1e6:.3f} us); fitted "
          f"{a * 1e-12:.5f} V/pF, {b:.5f} V, {d * 1e6:.4f} us; residual rms {rms * 1e3:.2f} mV, max "
          f"{np.max(np.abs(resid)) * 1e3:.2f} mV; dissertation -0.3574 V/pF, 6.3945 V")
    assert a == pytest.approx(an['a_cir'], rel=1e-3)
    assert b == pytest.approx(an['b_cir'], abs=2e-3)
    assert d == pytest.approx(an['delay'], abs=2e-8)
    # tolerance: the 2·f_dr line Eq. 104 drops (predicted amplitude ripple_2f) plus 1 mV
    assert np.max(np.abs(resid)) <= an['ripple_2f'] + 1e-3
    assert np.max(np.abs(resid)) > 0.5 * an['ripple_2f'], 'the dropped 2 f_dr term should be visible'


def feedthrough_amplitude(**params):
    ts, out = amdm.run(1.4e-3, h=H, amp=0.0, outputs=('y_cap',), **params)
    keep = ts > 0.4e-3
    f, a, _ = amdm.spectrum(out[keep, 0], FS)
    df = f[1] - f[0]
    return {name: float(a[np.abs(f - fq) <= 2 * df].max()) for name, fq in (('f_dr', amdm.F_DR), ('2f_dr', 2 * amdm.F_DR))}


def test_drive_feedthrough_with_and_without_high_pass():
    with_hp = feedthrough_amplitude()
    without = feedthrough_amplitude(hp_bypass=True)
    print(f"\ndrive feedthrough at y_cap (theta = 0, C_s = 15.5 pF): with high-pass {with_hp['f_dr']:.2e} V at f_dr, "
          f"{with_hp['2f_dr']:.2e} V at 2 f_dr; bypassed {without['f_dr']:.2e} V, {without['2f_dr']:.2e} V")
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, 'amdm_feedthrough.csv'), 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['high_pass', 'amplitude_f_dr_V', 'amplitude_2f_dr_V'])
        w.writerow(['on', with_hp['f_dr'], with_hp['2f_dr']])
        w.writerow(['bypassed', without['f_dr'], without['2f_dr']])
    assert without['f_dr'] > 0.5            # the drive swamps the output without the high-pass
    assert with_hp['f_dr'] < 1e-3           # and is removed (> 60 dB) with it
    assert without['f_dr'] / with_hp['f_dr'] > 1e3


def piecewise_linear_inputs(t, h_in=1e-6):
    """Inputs that are exactly linear within each 1 µs: the extrapolation of every step size that
    divides 1 µs is then exact, so the chain itself is what is compared."""
    k = math.floor(t / h_in + 1e-9)
    t0 = k * h_in
    th0, _ = amdm.motion(t0)
    th1, _ = amdm.motion(t0 + h_in)
    v0, _ = amdm.drive(t0)
    v1, _ = amdm.drive(t0 + h_in)
    om, dv = (th1 - th0) / h_in, (v1 - v0) / h_in
    return th0 + om * (t - t0), om, v0 + dv * (t - t0), dv


def run_pwl(h, duration=0.5e-3):
    from memscosim import fmu_path
    from memscosim.slave import Slave
    n = int(round(duration / h))
    out = {}
    with Slave(fmu_path('AmdmCircuit'), 'pwl', profile=2, a_s=amdm.A_S, b_s=amdm.B_S, noise_sigma=0.0) as s:
        vr_in = [s.vr[k] for k in ('theta', 'omega', 'v_drive', 'dv_drive')]
        vr_y = [s.vr['y_cap']]
        for k in range(n):
            t = k * h
            s.fmu.setReal(vr_in, list(piecewise_linear_inputs(t)))
            s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            tk = round((t + h) * 1e7)  # instant in units of 0.1 µs
            out[tk] = s.fmu.getReal(vr_y)[0]
    return out


def test_result_does_not_depend_on_the_communication_step():
    # (a) piecewise-linear inputs: the chain is exactly step-independent (rounding only)
    runs = {h: run_pwl(h) for h in (1e-7, 5e-7, 1e-6)}
    common = sorted(set(runs[1e-6]) & set(runs[5e-7]) & set(runs[1e-7]))
    assert len(common) >= 499
    worst = max(abs(runs[a][k] - runs[b][k]) for k in common for a, b in ((1e-7, 5e-7), (1e-7, 1e-6), (5e-7, 1e-6)))
    print(f'\npiecewise-linear inputs: max |dy| at common instants over h = 0.1/0.5/1 us: {worst:.2e} V')
    assert worst < 1e-9
    # (b) the analytic sinusoid: differences come only from the linear extrapolation, O(h^2)
    ys = {}
    for h in (1e-7, 5e-7, 1e-6):
        ts, out = amdm.run(1.0e-3, h=h, outputs=('y_cap',))
        ys[h] = {int(round(t * 1e7)): y for t, y in zip(ts, out[:, 0]) if t > 0.3e-3}
    keys = sorted(set(ys[1e-6]) & set(ys[1e-7]) & set(ys[5e-7]))
    d_01_1 = max(abs(ys[1e-7][k] - ys[1e-6][k]) for k in keys)
    d_01_05 = max(abs(ys[1e-7][k] - ys[5e-7][k]) for k in keys)
    # bound: y's sensitivity |a_cir·dC_s/dθ| times the extrapolation error θ_max·(ω_m·h)²/2,
    # ω_m = π·f_dr, θ_max = 0.06, max|dC_s/dθ| = 2|a_s|·0.06 (plus the drive's, through the filters' ~1e-4
    # residual); tolerance 2x that bound
    an = amdm.lumped()
    sens = abs(an['a_cir']) * 2 * abs(amdm.A_S) * amdm.THETA_AMP
    bound = lambda h: 2 * sens * amdm.THETA_AMP * (math.pi * amdm.F_DR * h) ** 2 / 2
    print(f'sinusoidal inputs: max |dy| 0.1 vs 1 us {d_01_1 * 1e3:.3f} mV (bound {bound(1e-6) * 1e3:.3f} mV), '
          f'0.1 vs 0.5 us {d_01_05 * 1e3:.3f} mV (bound {bound(5e-7) * 1e3:.3f} mV)')
    assert d_01_1 <= bound(1e-6)
    assert d_01_05 <= bound(5e-7)


def test_ringdown_readout_does_not_drift_with_second_order_inputs():
    """Eq. 108's readout through the FMU: DC bias 23.76 V, carrier off, the analytic sinusoid at
    15.55 kHz for 10 periods, h = 0.1 us; the capacitance integrated from the sampled v_o1 against
    C_s(theta(t)). input_order 1 (SPEC 3.3) drifts at (h/2) a_s Omega^2 theta_a^2 (the end-of-step
    sample carries the rate of the step's start; amdm.rs, 'Second-order extrapolation'); input_order
    2 removes it to O(h^2)."""
    h, v_bias, r_f = 1e-7, 23.76, 17.86e3
    w = math.pi * amdm.F_DR
    n_per = 10
    duration = n_per * 2 * math.pi / w
    predicted = 0.5 * h * amdm.A_S * w * w * amdm.THETA_AMP ** 2 * duration
    drift = {}
    for order in (1, 2):
        ts, out = amdm.run(duration, h=h, outputs=('v_o1',), v_bias=v_bias, V_c0=0.0, input_order=order)
        v = out[:, 0]
        c_int = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * h)]) / (r_f * v_bias)
        c_true = np.array([amdm.c_s(amdm.motion(t)[0]) for t in ts])
        dev = c_int - (c_true - c_true[0])
        drift[order] = dev[-1]
        print(f'\ninput_order {order}: drift over {n_per} periods {dev[-1] * 1e12:+.4f} pF '
              f'(first-order prediction {predicted * 1e12:+.4f} pF), max |dev| {np.abs(dev).max() * 1e12:.4f} pF')
    assert drift[1] == pytest.approx(predicted, rel=0.03)
    assert abs(drift[2]) < 2e-3 * abs(predicted)
