"""Case A in the main report: identification at both temperatures, Table 3.5 (stage estimate on
the test set), Table 3.6 (gyro calibration), the estimator variants, the doubled-noise run
(full variant), the Fig. 3.16 sensitivity sweep on Dask, and the plots of Figs. 3.11, 3.13, 3.14,
3.15 and 3.16. `section(out_dir, quick)` -> (markdown lines, params dict)."""
import math
import os

import numpy as np

from . import sensitivity as SENS
from .calib import DISSERTATION, calibrate
from .compare import compare
from .cosim import CH, PLANT_DEFAULTS
from .ident import (ESTIMATOR_KEYS, ETA_NOM, LDV_BIAS, LDV_DELAY, LDV_NOISE, SENSOR_NOISE, K_FT, TRUE_FOR_REPORT, evaluate,
                    identify, load_params, sensor_model_cycle, true_dn)
from ..output import pyplot, save_figure, write_csv

TEMPS = (22.9, 35.7)


def _ident_rows(res):
    tr = TRUE_FOR_REPORT
    rows = []
    for T in TEMPS:
        p, rep = res[T]['p'], res[T]['rep']
        items = [('f_n [Hz]', p['omega_n'] / 2 / math.pi, tr['omega_n'] / 2 / math.pi),
                 ('ζ', p['zeta'], tr['zeta']), ('b_c [rad/s²/V]', p['b_c'], tr['b_c']),
                 ('LDV delay [µs]', rep['ldv_delay'] * 1e6, tr['ldv_delay'] * 1e6),
                 ('LDV bias [rad/s]', rep['ldv_bias'], tr['ldv_bias'])]
        items += [(f'D_n {c} [µm]', p[f'D_n_{c}'] * 1e6, true_dn(T) * 1e6) for c in CH]
        items += [(f'η {c} [1e7 V·s/F]', p[f'eta_{c}'] / 1e7, ETA_NOM / 1e7) for c in CH]
        items += [('R [V²]', p['R'], SENSOR_NOISE ** 2)]
        for name, a, b in items:
            rows.append(dict(temperature=T, parameter=name, identified=a, truth=b, error_pct=100 * (a - b) / b))
        rows.append(dict(temperature=T, parameter='Q [V²] (covariance matching)', identified=p['Q'], truth=float('nan'),
                         error_pct=float('nan')))
    return rows


def _annotate(ax, xlabel, ylabel, title, legend):
    """Axis labels, title, a light grid and the legend (font size `legend`) of one panel."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=legend)


def plot_nyquist(res, path):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 5))
    for T, mk in zip(TEMPS, 'os'):
        p, rep = res[T]['p'], res[T]['rep']
        m = rep['mobility']
        ax.plot(m['re'], m['im'], mk, label=f'{T} °C measured (LDV)')
    p = res[TEMPS[0]]['p']
    W = 2 * math.pi * np.linspace(1690, 1740, 400)
    Y = 1j * W * p['b_c'] / (p['omega_n'] ** 2 - W ** 2 + 2j * p['zeta'] * p['omega_n'] * W)
    ax.plot(Y.real, Y.imag, '-', label='identified model (22.9 °C)')
    ax.axis('equal')
    _annotate(ax, 'Re ω/u [rad/s/V]', 'Im ω/u [rad/s/V]', 'Fig. 3.11 — Nyquist fit of the tilt mode', 8)
    save_figure(fig, path, dpi=120)


def plot_profiles(res, path):
    """Fig. 3.13: the sensor's output cycle vs the tilt (one cycle at 1.2 V): model with the
    identified D_n, eta at both temperatures, and with the true ones."""
    plt = pyplot()
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    th = 2.2e-3 * np.sin(np.linspace(0, 2 * np.pi, 361))
    om = 2.2e-3 * 2 * np.pi * 1700 * np.cos(np.linspace(0, 2 * np.pi, 361))
    for ax, c in zip(axs, ('1A', '1B')):
        for T, ls in zip(TEMPS, ('-', '--')):
            p = res[T]['p']
            ax.plot(th * 1e3, 1e3 * sensor_model_cycle(th, om, p[f'D_n_{c}'], p[f'eta_{c}'], ch=c), ls,
                    label=f'identified, {T} °C')
            ax.plot(th * 1e3, 1e3 * sensor_model_cycle(th, om, true_dn(T), ETA_NOM, ch=c), ':', label=f'truth, {T} °C')
        _annotate(ax, 'θ [mrad]', f'y_{c} [mV]', f'Fig. 3.13 — channel {c}, one 1700 Hz cycle', 7)
    save_figure(fig, path, dpi=120)


def plot_omega(res, path):
    plt = pyplot()
    ev = res[TEMPS[0]]['ev']
    exp, out = ev['exp'], ev['out']
    n = 1250 + int(2.0 / 1700 / 1.6e-6)
    sl = slice(1250, n)
    t = exp['t_y'][sl] * 1e3
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    a.plot(t, exp['truth_omega'][sl], label='MuJoCo truth')
    a.plot(t, out[sl, 1], '--', label='stage estimate (EKF)')
    a.set_ylabel('ω [rad/s]')
    a.legend(fontsize=8)
    a.set_title('Fig. 3.14 — ω by stage vs reference (22.9 °C, 1.2 V)')
    b.plot(t, out[sl, 1] - exp['truth_omega'][sl], label='estimate − truth')
    b.plot(t, exp['ldv'][sl] - LDV_BIAS - exp['truth_omega'][sl], ',', alpha=0.4, label='raw LDV − truth')
    b.set_ylabel('error [rad/s]')
    b.set_xlabel('t [ms]')
    b.legend(fontsize=8)
    for x in (a, b):
        x.grid(alpha=0.3)
    save_figure(fig, path, dpi=120)


def plot_calibration(res, path):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for T, col in zip(TEMPS, ('C0', 'C3')):
        c = res[T]['cal']
        s = np.array([t['pp_stage'] for t in c['trials']])
        l = np.array([t['pp_ldv'] for t in c['trials']])
        g = np.array([t['pp_gyro'] for t in c['trials']])
        ax.plot(s, g, 'o', color=col, label=f'{T} °C by stage: SF {c["sf_stage"]:.5f}')
        ax.plot(l, g, 'x', color=col, ms=9, label=f'{T} °C by LDV: SF {c["sf_ldv"]:.5f}')
        x = np.linspace(s.min() * 0.97, s.max() * 1.03, 2)
        ax.plot(x, c['sf_stage'] * x + c['bias_stage'], '-', color=col, lw=0.8)
    _annotate(ax, 'reference ω peak-to-peak [rad/s]', 'gyro ω peak-to-peak [rad/s]', 'Fig. 3.15 — gyro calibration lines', 7)
    save_figure(fig, path, dpi=120)


# the identification's bias on/off pair is 400 ms in both variants: with 100 ms the gap and gain
# come out noisier, the covariance matching then raises Q to cover the mismatch, and the scale
# factor is off by ~1000 ppm instead of ~85 (measured; the Fig. 3.16 mechanism)
FT_RECORD = 0.4
AMPS = {True: (1.0, 1.15, 1.3), False: (1.0, 1.1, 1.2, 1.3)}
CAL_RECORD = {True: 0.16, False: 0.32}


def run_device(quick, write=True, log=lambda m: print(m, flush=True)):
    """The case's pipeline on the device the FMUs carry (`memscosim.devices`): at each temperature
    the identification on its training records, the test record (Table 3.5) and the gyro
    calibration (Table 3.6). `write`: the parameter files of build/results (the report's; a
    population sweep keeps them in memory). Returns {T: dict(p, rep, est, ev, cal)}."""
    res = {}
    for T in TEMPS:
        log(f'[case A] identification at {T} C')
        p, rep = identify(T, ft_record=FT_RECORD, verbose=False, write=write)
        est = load_params(rep['path']) if write else {k: p[k] for k in ESTIMATOR_KEYS}
        log(f'[case A] test record and calibration at {T} C')
        ev = evaluate(est, temperature=T, freq=rep['f_drive'])
        cal = calibrate(dict(estimator=est, ldv_delay=rep['ldv_delay'], ldv_bias=rep['ldv_bias'], f_drive=rep['f_drive']), T,
                        amps=AMPS[quick],
                        record=CAL_RECORD[quick])
        res[T] = dict(p=p, rep=rep, est=est, ev=ev, cal=cal)
    return res


#: the population's metrics (name, what, dissertation's value)
METRICS = [('omega_rmse', 'Table 3.5 ω RMSE at 22.9 °C [rad/s]', 0.1140),
           ('alpha', 'Table 3.5 α at 22.9 °C', 1.0008),
           ('ppm_22_9', 'Table 3.6 SF stage − LDV at 22.9 °C [ppm]', DISSERTATION['ppm_22_9']),
           ('ppm_35_7', 'Table 3.6 SF stage − LDV at 35.7 °C [ppm]', DISSERTATION['ppm_35_7']),
           ('ppm_rms', 'Table 3.6 RMS of the two [ppm]', DISSERTATION['ppm_rms'])]


def metrics(res):
    """METRICS of a `run_device` result (the report's headline and a population point alike)."""
    ev, ppm = res[TEMPS[0]]['ev'], [res[T]['cal']['ppm'] for T in TEMPS]
    return dict(omega_rmse=ev['rmse'], alpha=ev['alpha'], ppm_22_9=ppm[0], ppm_35_7=ppm[1],
                ppm_rms=math.sqrt(np.mean(np.square(ppm))))


def records(quick):
    """The variant's record lengths, for the headline table."""
    return (f'test 40 ms at 1.2 V; calibration {len(AMPS[quick])} × {1e3 * CAL_RECORD[quick]:.0f} ms; '
            f'identification bias on/off {1e3 * FT_RECORD:.0f} ms per temperature')


def pipeline(quick):
    """The population sweep's point: `run_device` without files, reduced to METRICS."""
    return metrics(run_device(quick, write=False, log=lambda m: None))


def section(out_dir, quick, scheduler=None, workers=None):
    os.makedirs(out_dir, exist_ok=True)
    ft_record, amps, cal_record = FT_RECORD, AMPS[quick], CAL_RECORD[quick]
    res = run_device(quick)
    print('[case A] estimator variants', flush=True)
    variants, _ = compare(res[TEMPS[0]]['est'])
    noise2 = None
    if not quick:
        print('[case A] doubled noise', flush=True)
        p2, rep2 = identify(22.9, ft_record=ft_record, noise=2.0, write=False, verbose=False)
        ev2 = evaluate(p2, noise=2.0)
        cal2 = calibrate(dict(estimator=p2, ldv_delay=rep2['ldv_delay'], ldv_bias=rep2['ldv_bias']), 22.9, amps=amps,
                         record=cal_record, noise=2.0)
        noise2 = dict(p=p2, ev=ev2, cal=cal2)
    sig, seeds = (SENS.QUICK_SIGMAS, 2) if quick else (SENS.FULL_SIGMAS, 8)
    print(f'[case A] Fig. 3.16 sweep: {len(SENS.points(sig, seeds))} points on Dask', flush=True)
    sens_rows, sens = SENS.sweep(sig, seeds, scheduler=scheduler, workers=workers)

    ident_rows = _ident_rows(res)
    write_csv(os.path.join(out_dir, 'case_a_identification.csv'), ident_rows)
    write_csv(os.path.join(out_dir, 'case_a_variants.csv'), variants)
    write_csv(os.path.join(out_dir, 'case_a_fig3_16_points.csv'), sens_rows)
    write_csv(os.path.join(out_dir, 'case_a_fig3_16.csv'), sens)
    cal_rows = [dict(temperature=T, amp=t['amp'], pp_gyro=t['pp_gyro'], pp_stage=t['pp_stage'], pp_ldv=t['pp_ldv'],
                     pp_truth=t['pp_truth']) for T in TEMPS for t in res[T]['cal']['trials']]
    write_csv(os.path.join(out_dir, 'case_a_calibration_trials.csv'), cal_rows)
    plot_nyquist(res, os.path.join(out_dir, 'case_a_fig3_11.png'))
    plot_profiles(res, os.path.join(out_dir, 'case_a_fig3_13.png'))
    plot_omega(res, os.path.join(out_dir, 'case_a_fig3_14.png'))
    plot_calibration(res, os.path.join(out_dir, 'case_a_fig3_15.png'))
    SENS.plot(sens, os.path.join(out_dir, 'case_a_fig3_16.png'))

    ppm = [res[T]['cal']['ppm'] for T in TEMPS]
    rms = math.sqrt(np.mean(np.square(ppm)))
    md = ['## Case A — in-situ gyroscope calibration on the piezo micro-stage (Tables 3.3, 3.5, 3.6, Figs. 3.11–3.16)', '',
          'Chain through fmpy: `PiezoStagePlant` (MuJoCo, on-stage gyro) → `ParallelPlateSensor` → `StageEstimator`. '
          'The estimator gets only identified parameters (ring-down, stepped sine with circle + output-error fit, '
          f'{1e3 * ft_record:.0f} ms bias on/off pair with waveform least squares for D_n and η, zero-input record for R, '
          'covariance matching for Q; the Fig. 3.16 study below alone gives it true parameters, by design). '
          'Instruments (our documented choices): sensor noise '
          f'{SENSOR_NOISE:g} V, feedthrough k_ft {K_FT:g} s, LDV {LDV_NOISE} rad/s noise + {LDV_BIAS} rad/s bias + '
          f'{LDV_DELAY * 1e6:.1f} µs delay; the stage behind a PZT drive amplifier of {PLANT_DEFAULTS["amp_bandwidth"] / 1e3:g} kHz '
          f'and {PLANT_DEFAULTS["amp_noise"] * 1e6:g} µV/√Hz, which the estimator does not model: it takes the amplified '
          'driving voltage the DAQ records (as the dissertation\'s scope did), whose zero-order hold trails the continuous '
          'voltage by half a sample. The records drive 14.5 Hz below the ring-down frequency of the device (1700 Hz on '
          'the design).', '',
          '### Identified parameters beside the truth', '',
          '| T [°C] | parameter | identified | truth | error |', '|---|---|---|---|---|']
    for r in ident_rows:
        err = '' if r['error_pct'] != r['error_pct'] else f"{r['error_pct']:+.3f} %"
        tru = '' if r['truth'] != r['truth'] else f"{r['truth']:.6g}"
        md.append(f"| {r['temperature']} | {r['parameter']} | {r['identified']:.6g} | {tru} | {err} |")
    md += ['', '### Table 3.5 — stage estimate on the test set (40 ms, 1.2 V, other seeds)', '',
           '| | ω RMSE [rad/s] | α | β [rad/s] |', '|---|---|---|---|',
           '| dissertation | 0.1140 | 1.0008 | −0.0207 |']
    for T in TEMPS:
        ev = res[T]['ev']
        md.append(f"| ours {T} °C | {ev['rmse']:.4f} (of {ev['amp']:.1f}) | {ev['alpha']:.5f} | {ev['beta']:+.4f} |")
    md += ['', f'### Table 3.6 — gyro scale factor by stage − by LDV ({len(amps)} amplitudes {amps[0]}–{amps[-1]} V, '
           f'{1e3 * cal_record:.0f} ms records, ±15-sample pp averaging)', '',
           '| T [°C] | SF by LDV | SF by stage | stage − LDV | dissertation | SF vs true-rate SF |', '|---|---|---|---|---|---|']
    for T, d in zip(TEMPS, (DISSERTATION['ppm_22_9'], DISSERTATION['ppm_35_7'])):
        c = res[T]['cal']
        md.append(f"| {T} | {c['sf_ldv']:.6f} | {c['sf_stage']:.6f} | {c['ppm']:+.0f} ppm | {d:+.0f} ppm | "
                  f"{1e6 * (c['sf_stage'] / c['sf_truth'] - 1):+.0f} ppm |")
    shift = 100 * (res[35.7]['cal']['sf_stage'] / res[22.9]['cal']['sf_stage'] - 1)
    md += ['', f'RMS {rms:.0f} ppm (dissertation {DISSERTATION["ppm_rms"]:.0f} ppm); the gyro\'s scale-factor shift '
           f'22.9 → 35.7 °C by stage {shift:+.3f} % (dissertation −5.43 %). The trials use the same noise seeds at both '
           'temperatures: the two figures are correlated, not two independent looks.', '',
           '### Estimator variants on one test record (22.9 °C)', '',
           '| variant | ω RMSE [rad/s] | α | β [rad/s] | pp error |', '|---|---|---|---|---|']
    for r in variants:
        md.append(f"| {r['label']} | {r['rmse']:.4f} | {r['alpha']:.5f} | {r['beta']:+.4f} | {r['pp_ppm']:+.0f} ppm |")
    if noise2:
        md += ['', '### Doubled instrument noise (22.9 °C)', '',
               f"R {noise2['p']['R']:.3e} V², Q {noise2['p']['Q']:.3e} V²; ω RMSE {noise2['ev']['rmse']:.4f} rad/s, "
               f"α {noise2['ev']['alpha']:.5f}; SF by stage − by LDV {noise2['cal']['ppm']:+.0f} ppm "
               f"(nominal noise: {ppm[0]:+.0f} ppm, ω RMSE {res[22.9]['ev']['rmse']:.4f} rad/s)."]
    md += ['', f'### Fig. 3.16 — scale-factor error vs sensor noise, estimator given the plant\'s true parameters by design '
           f'({len(sens_rows)} Monte-Carlo points on Dask)', '',
           SENS.HONESTY, '',
           '| mechanism | σ [V] | sd [ppm] | mean [ppm] | n |', '|---|---|---|---|---|']
    for r in sens:
        md.append(f"| {r['mechanism']} | {r['sigma']:.0e} | {r['sd_ppm']:.1f} | {r['mean_ppm']:+.1f} | {r['n']} |")
    md += ['', '![Fig. 3.11](case_a_fig3_11.png) ![Fig. 3.13](case_a_fig3_13.png)', '',
           '![Fig. 3.14](case_a_fig3_14.png) ![Fig. 3.15](case_a_fig3_15.png) ![Fig. 3.16](case_a_fig3_16.png)']
    params = dict(temperatures=list(TEMPS), ident_record_s=ft_record, calibration_amps_V=list(amps),
                  calibration_record_s=cal_record, sensor_noise_V=SENSOR_NOISE, k_ft_s=K_FT, ldv=dict(
                      noise=LDV_NOISE, bias=LDV_BIAS, delay=LDV_DELAY),
                  seeds=dict(identification='case_a.ident defaults (sensor 11/23, LDV 5/7/8/9)', test='101/102',
                             calibration='sensor 1000+i, LDV 2000+i', variants=301, fig3_16=f'0..{seeds - 1}'),
                  fig3_16=dict(sigmas=list(sig), seeds=seeds, settings=SENS.SETTINGS),
                  parameter_files=[res[T]['rep']['path'] for T in TEMPS],
                  headline=dict(metrics=metrics(res), records=records(quick)))
    return md, params
