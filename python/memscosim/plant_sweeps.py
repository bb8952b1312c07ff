"""Parametric-resonance sweeps of the two scanners (full length), their tables and figure.

usage: python -m memscosim.plant_sweeps [--out DIR]

Runs `plant-tool sweep` (the MicroScannerPlant FMU's own model code on mjcf/<device>/) for
- scanner_ch4: 0–60 V swept 1600 → 1220 Hz in 4 s, from rest with thermal torque noise (300 K);
  and the cut-off run: the same rate down to 1258 Hz, held 0.2 s, drive cut (V_dr = 0, the 10 V
  sensing bias kept), 80 ms of free oscillation fitted for ζ;
- scanner_ch5 (the shipped MJCF: mechanical k behind Table 5.2's bias-identified k): 0–60 V swept
  31.8 → 31.05 kHz in 80 ms (SPEC §6.1's check); the climb from 31.8 kHz followed by the
  dissertation's band 31.15 → 31.10 kHz in 20 ms, without and with case C's 6 V carrier; a slow
  sweep (31.2 → 30.7 kHz in 333 ms, 1.5 Hz/ms) that shows where the steady lock ends; and the dissertation's
  identification experiment (section 5.4.2): the climb to 31.10 kHz, held 5 ms, the drive switched
  from AC to the 23.76 V DC bias, the ring-down fitted with a linear spring and damper (→ k, ζ);
- the counter-example `ch5_band_k52`: the same climb and band on a generated copy of the MJCF whose
  joint stiffness is Table 5.2's k taken as mechanical (1.10e-4 N·m): the lock ends above the band.
Writes into DIR (default build/results): plant_<run>.csv (one row per window), plant_amplitude_table.csv
(amplitude vs drive frequency, binned), plant_sweeps.png and plant_summary.md.
"""
import argparse
import csv
import math
import os
import re
import time

import numpy as np

from . import plants as P
from .output import pyplot, save_figure

RUNS = {
    'ch4_sweep': ('scanner_ch4', dict(sched='0:1600,4:1220', h=2e-6, window=0.01)),
    'ch4_cutoff': ('scanner_ch4', dict(sched='0:1600,3.663158:1258,3.863158:1258', cut=3.863158, t_end=3.943158,
                                       h=2e-6, window=0.01, trace_from=3.863158, decimate=5)),
    'ch5_sweep': ('scanner_ch5', dict(sched='0:31800,0.08:31050', h=1e-7, window=5e-4)),
    'ch5_band': ('scanner_ch5', dict(sched='0:31800,0.06:31150,0.08:31100', h=1e-7, window=5e-4)),
    'ch5_band_carrier': ('scanner_ch5', dict(sched='0:31800,0.06:31150,0.08:31100', h=1e-7, window=5e-4, V_carrier=6.0)),
    'ch5_slow': ('scanner_ch5', dict(sched='0:31800,0.03:31200,0.363:30700', h=1e-7, window=5e-4)),
    # section 5.4.2: swept down to 31.10 kHz, motion stabilised, drive switched from AC to the DC bias
    'ch5_ringdown': ('scanner_ch5', dict(sched='0:31800,0.06:31150,0.08:31100,0.085:31100', cut=0.085, t_end=0.1,
                                         v_after=23.76, h=1e-7, window=5e-4, trace_from=0.085, decimate=10)),
}
CH5_RUNS = ('ch5_sweep', 'ch5_band', 'ch5_band_carrier', 'ch5_slow', 'ch5_ringdown')
LOCK_TOL = 1e-3
#: length of the ring-down fitted for the identified k (1 MHz samples, as the dissertation's DAQ)
RINGDOWN_FIT = 10e-3
#: the counter-example: Table 5.2's k read as the mechanical stiffness (what the plant shipped before)
COUNTER = ('ch5_band_k52', dict(sched='0:31800,0.06:31150,0.08:31100', h=1e-7, window=5e-4))


def k52_variant(out):
    """A copy of mjcf/scanner_ch5 whose joint stiffness is Table 5.2's identified k itself (its
    `identified_k`), i.e. the bias stiffening not taken out; returns (folder holding it, that k)."""
    k = P.identified_stiffness('scanner_ch5')['k_identified']
    root = os.path.join(out, 'plant_counter_mjcf')
    dst = os.path.join(root, 'scanner_ch5')
    os.makedirs(dst, exist_ok=True)
    src = os.path.join(P.MJCF, 'scanner_ch5')
    for f in ('scene.xml', 'scanner_ch5.xml'):
        text = open(os.path.join(src, f)).read()
        if f == 'scanner_ch5.xml':
            text, n = re.subn(r'(<joint name="tilt"[^>]*stiffness=")[^"]*(")', rf'\g<1>{k!r}\g<2>', text)
            assert n == 1, 'the tilt joint of scanner_ch5.xml has no stiffness attribute'
        open(os.path.join(dst, f), 'w').write(text)
    return root, k


def run_all(out):
    rows, traces, wall = {}, {}, {}
    for name, (dev, kv) in RUNS.items():
        t0 = time.time()
        trace = os.path.join(out, f'plant_{name}_trace.csv') if 'trace_from' in kv else None
        rows[name] = P.run_sweep(dev, os.path.join(out, f'plant_{name}.csv'), trace=trace, **kv)
        if trace:
            traces[name] = np.genfromtxt(trace, delimiter=',', names=True)
        wall[name] = time.time() - t0
        print(f'{name}: {wall[name]:.1f} s')
    root, k = k52_variant(out)
    name, kv = COUNTER
    t0 = time.time()
    rows[name] = P.run_sweep('scanner_ch5', os.path.join(out, f'plant_{name}.csv'), mjcf=root, **kv)
    rows[name + '_k'] = k
    wall[name] = time.time() - t0
    print(f'{name}: {wall[name]:.1f} s')
    return rows, traces, wall


def binned(r, width):
    """Mean amplitude, motion frequency and lock ratio of the driven windows per drive-frequency bin."""
    d = r[r['driven'] == 1]
    b = np.floor(d['f_drive_hz'] / width) * width
    out = []
    for f in sorted(set(b), reverse=True):
        s = d[b == f]
        fm, lr = s['f_motion_hz'], s['lock_ratio']
        ok = np.isfinite(fm)
        out.append((f + width / 2, float(np.max(s['theta_amp_rad'])), float(np.mean(fm[ok])) if ok.any() else math.nan,
                    float(np.mean(lr[ok])) if ok.any() else math.nan))
    return out


def summarize(rows, traces):
    s = {}
    r = rows['ch4_sweep']
    d = r[r['driven'] == 1]
    i = int(np.argmax(d['theta_amp_rad']))
    s['ch4_max'] = (float(d['theta_amp_rad'][i]), float(d['f_drive_hz'][i]), float(d['f_motion_hz'][i]))
    lr = P.lock_range(r, LOCK_TOL, 1e-2)
    s['ch4_lock'] = lr
    big = d[d['theta_amp_rad'] > 1e-2]
    s['ch4_onset'] = float(big['f_drive_hz'].max()) if len(big) else math.nan
    after = d[d['f_drive_hz'] < s['ch4_max'][1]]
    fall = after[after['theta_amp_rad'] < 0.1 * s['ch4_max'][0]]
    s['ch4_falloff'] = float(fall['f_drive_hz'].max()) if len(fall) else math.nan
    c = rows['ch4_cutoff']
    hold = c[(c['driven'] == 1) & (c['f_drive_hz'] == 1258.0)]
    hold = hold[-10:]
    s['ch4_hold'] = (float(np.median(hold['theta_amp_rad'])), float(np.median(hold['f_motion_hz'])),
                     float(hold['lock_ratio'].min()), float(hold['lock_ratio'].max()))
    tr = traces['ch4_cutoff']
    s['ch4_decay'] = P.fit_ringdown(tr['t_s'], tr['theta_rad'])
    s['ch4_cut_amp'] = float(np.abs(tr['theta_rad'][:200]).max())
    for name in CH5_RUNS + (COUNTER[0],):
        r = rows[name]
        d = r[r['driven'] == 1]
        i = int(np.argmax(d['theta_amp_rad']))
        band = d[(d['f_drive_hz'] <= 31150) & (d['f_drive_hz'] >= 31100)]
        after = d[d['f_drive_hz'] < d['f_drive_hz'][i]]
        fall = after[after['theta_amp_rad'] < 0.1 * d['theta_amp_rad'][i]]
        s[name] = dict(max=(float(d['theta_amp_rad'][i]), float(d['f_drive_hz'][i])), lock=P.lock_range(r, LOCK_TOL, 1e-2),
                       falloff=float(fall['f_drive_hz'].max()) if len(fall) else math.nan,
                       band_ratio=(float(band['lock_ratio'].min()), float(band['lock_ratio'].max())),
                       # first and last window of the band, in sweep order (31150 → 31100 Hz)
                       band_amp=(float(band['theta_amp_rad'][0]), float(band['theta_amp_rad'][-1])))
    ks = P.identified_stiffness('scanner_ch5')
    s['k'] = ks
    s['k52'] = rows[COUNTER[0] + '_k']
    c = P.scanner_constants('scanner_ch5')
    s['J'] = c['J']
    tr = traces['ch5_ringdown']
    sel = tr['t_s'] <= tr['t_s'][0] + RINGDOWN_FIT
    fit = P.fit_ringdown(tr['t_s'][sel], tr['theta_rad'][sel])
    w = 2 * math.pi * fit['f_n']
    s['ch5_rd'] = dict(fit, k=c['J'] * w * w, b=2 * fit['zeta'] * w * c['J'],
                       a0=float(np.abs(tr['theta_rad'][sel][:100]).max()), a1=float(np.abs(tr['theta_rad'][sel][-100:]).max()))
    return s


def write_tables(out, rows):
    with open(os.path.join(out, 'plant_amplitude_table.csv'), 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['run', 'device', 'f_drive_hz', 'theta_amp_rad', 'f_motion_hz', 'lock_ratio'])
        for name, width in (('ch4_sweep', 10.0), ('ch5_sweep', 25.0), ('ch5_band', 5.0), ('ch5_band_carrier', 5.0),
                            ('ch5_slow', 10.0), (COUNTER[0], 5.0)):
            dev = RUNS[name][0] if name in RUNS else 'scanner_ch5 (counter-example: k = 1.10e-4 as mechanical)'
            for f, a, fm, lr in binned(rows[name], width):
                w.writerow([name, dev, f'{f:.1f}', f'{a:.6f}', f'{fm:.3f}', f'{lr:.6f}'])


def plot(out, rows, traces, s):
    plt = pyplot()
    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5))
    r = rows['ch4_sweep']
    d = r[r['driven'] == 1]
    a = ax[0, 0]
    a.plot(d['f_drive_hz'], d['theta_amp_rad'], '.-', ms=3, label='1600 → 1220 Hz in 4 s, from thermal noise')
    c = rows['ch4_cutoff']
    cd = c[c['driven'] == 1]
    a.plot(cd['f_drive_hz'], cd['theta_amp_rad'], 'x', ms=4, label='cut-off run (hold at 1258 Hz)')
    a.set_xlim(1600, 1220)
    a.set_xlabel('drive frequency [Hz] (sweep direction →)')
    a.set_ylabel('tilt amplitude [rad]')
    a.set_title('scanner_ch4: 0–60 V parametric resonance')
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    a = ax[0, 1]
    lock = d[(np.abs(d['lock_ratio'] - 1) <= LOCK_TOL) & (d['theta_amp_rad'] > 1e-2)]
    a.plot(lock['theta_amp_rad'], lock['f_motion_hz'], '.', label='ch4 locked branch: motion frequency')
    a.axhline(624.6, color='k', lw=0.8, ls='--', label='f_n = 624.6 Hz')
    tr = traces['ch4_cutoff']
    a.set_xlabel('tilt amplitude [rad]')
    a.set_ylabel('motion frequency [Hz]')
    a.set_title('ch4 softening: frequency falls as amplitude grows')
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    ins = a.inset_axes([0.1, 0.1, 0.42, 0.36])
    ins.plot((tr['t_s'] - tr['t_s'][0]) * 1e3, tr['theta_rad'], lw=0.3)
    fit = s['ch4_decay']
    tt = tr['t_s'] - tr['t_s'][0]
    env = fit['A'] * np.exp(-fit['zeta'] * 2 * math.pi * fit['f_n'] * tt)
    ins.plot(tt * 1e3, env, 'r', lw=0.8)
    ins.plot(tt * 1e3, -env, 'r', lw=0.8)
    ins.set_title(f'after the cut: ζ = {fit["zeta"]:.5f}', fontsize=7)
    ins.tick_params(labelsize=6)
    a = ax[1, 0]
    for name, lab in (('ch5_sweep', '31.8 → 31.05 kHz in 80 ms (SPEC check)'), ('ch5_band', 'climb, then 31.15 → 31.10 kHz in 20 ms'),
                      ('ch5_band_carrier', 'the same with the 6 V carrier'), ('ch5_slow', '31.2 → 30.7 kHz in 333 ms (near steady)')):
        r = rows[name]
        d = r[r['driven'] == 1]
        a.plot(d['f_drive_hz'], d['theta_amp_rad'], '.-', ms=2, lw=0.7, label=lab)
    r = rows[COUNTER[0]]
    d = r[r['driven'] == 1]
    a.plot(d['f_drive_hz'], d['theta_amp_rad'], 'k:', lw=1.0, label='counter-ex.: Table 5.2 k as mechanical')
    a.axvspan(31100, 31150, color='orange', alpha=0.2, label='dissertation band')
    for kk, ls, lab in ((s['k']['k_identified'], '--', '2·f_n under the 23.76 V bias (Table 5.2 k)'),
                        (s['k']['k_mech'], '-.', '2·f_n of the mechanics (k_mech)')):
        a.axvline(2 * math.sqrt(kk / s['J']) / (2 * math.pi), color='k', lw=0.8, ls=ls, label=lab)
    a.set_xlim(31800, 30700)
    a.set_xlabel('drive frequency [Hz] (sweep direction →)')
    a.set_ylabel('tilt amplitude [rad]')
    a.set_title('scanner_ch5: 0–60 V parametric resonance')
    a.set_ylim(0, 0.1)
    a.legend(fontsize=6.5, loc='upper center', ncol=2)
    a.grid(alpha=0.3)
    a = ax[1, 1]
    for name in CH5_RUNS[:-1] + (COUNTER[0],):
        r = rows[name]
        d = r[(r['driven'] == 1) & (r['theta_amp_rad'] > 1e-3)]
        a.plot(d['f_drive_hz'], d['lock_ratio'], 'k:' if name == COUNTER[0] else '.-', ms=2, lw=0.7,
               label=name + (' (counter-example)' if name == COUNTER[0] else ''))
    a.axhspan(1 - LOCK_TOL, 1 + LOCK_TOL, color='green', alpha=0.15, label=f'locked (±{LOCK_TOL:g})')
    a.axvspan(31100, 31150, color='orange', alpha=0.2)
    a.set_xlim(31800, 30700)
    a.set_ylim(0.995, 1.02)
    a.set_xlabel('drive frequency [Hz]')
    a.set_ylabel('f_motion / (f_drive / 2)')
    a.set_title('ch5: locking at half the drive frequency')
    a.legend(fontsize=7, loc='lower left')
    a.grid(alpha=0.3)
    tr = traces['ch5_ringdown']
    fit = s['ch5_rd']
    tt = tr['t_s'] - tr['t_s'][0]
    ins = a.inset_axes([0.06, 0.55, 0.42, 0.38])
    ins.plot(tt * 1e3, tr['theta_rad'], lw=0.2)
    sel = tt <= RINGDOWN_FIT
    env = fit['A'] * np.exp(-fit['zeta'] * 2 * math.pi * fit['f_n'] * tt[sel])
    ins.plot(tt[sel] * 1e3, env, 'r', lw=0.8)
    ins.plot(tt[sel] * 1e3, -env, 'r', lw=0.8)
    ins.set_title(f'ring-down under 23.76 V DC: k = {fit["k"]:.4e} N·m', fontsize=7)
    ins.tick_params(labelsize=6)
    path = os.path.join(out, 'plant_sweeps.png')
    save_figure(fig, path, dpi=130)
    return path


def report(s, wall):
    m = s['ch4_max']
    lines = ['# Plant parametric-resonance sweeps (`python -m memscosim.plant_sweeps`)', '',
             '| run | result |', '|---|---|',
             f'| ch4 1600→1220 Hz, 4 s, thermal start | onset (amplitude > 10 mrad) at {s["ch4_onset"]:.0f} Hz; maximum {m[0]:.4f} rad '
             f'at {m[1]:.1f} Hz drive (motion {m[2]:.2f} Hz); falls below 10 % of it at {s["ch4_falloff"]:.0f} Hz |',
             f'| ch4 locked range (\\|f_m/(f_d/2) − 1\\| ≤ {LOCK_TOL:g}) | {s["ch4_lock"][0]:.0f} → {s["ch4_lock"][1]:.0f} Hz |',
             f'| ch4 hold at 1258 Hz | {s["ch4_hold"][0]:.4f} rad, motion {s["ch4_hold"][1]:.3f} Hz, lock ratio '
             f'{s["ch4_hold"][2]:.6f}..{s["ch4_hold"][3]:.6f} |',
             f'| ch4 after the cut (V_dr = 0, V_bias = 10 V) | from {s["ch4_cut_amp"]:.4f} rad: f = {s["ch4_decay"]["f_n"]:.3f} Hz, '
             f'ζ = {s["ch4_decay"]["zeta"]:.5f} ({100 * (s["ch4_decay"]["zeta"] / 0.0066 - 1):+.2f} % vs 0.0066) |']
    for name, lab in (('ch5_sweep', 'ch5 31.8→31.05 kHz, 80 ms'), ('ch5_band', 'ch5 climb + 31.15→31.10 kHz'),
                      ('ch5_band_carrier', 'ch5 climb + 31.15→31.10 kHz, 6 V carrier'), ('ch5_slow', 'ch5 slow 31.2→30.7 kHz'),
                      (COUNTER[0], 'counter-example: k = 1.10e-4 as mechanical, climb + 31.15→31.10 kHz')):
        x = s[name]
        lock = f'{x["lock"][0]:.0f} → {x["lock"][1]:.0f} Hz' if x['lock'] else 'none'
        fall = f'; below 10 % of the maximum from {x["falloff"]:.0f} Hz' if math.isfinite(x['falloff']) else ''
        lines.append(f'| {lab} | max {x["max"][0]:.4f} rad at {x["max"][1]:.0f} Hz; locked {lock}{fall}; in 31150→31100 Hz: '
                     f'lock ratio {x["band_ratio"][0]:.5f}..{x["band_ratio"][1]:.5f}, amplitude at 31150 Hz {x["band_amp"][0]:.4f} → at 31100 Hz '
                     f'{x["band_amp"][1]:.4f} rad |')
    rd, k = s['ch5_rd'], s['k']
    lines.append(f'| ch5 identification (section 5.4.2): climb to 31.10 kHz, drive switched to 23.76 V DC, {RINGDOWN_FIT * 1e3:.0f} ms '
                 f'fitted | {rd["a0"]:.4f} → {rd["a1"]:.4f} rad: f = {rd["f_n"]:.2f} Hz, k = J·ω² = {rd["k"]:.5e} N·m '
                 f'({100 * (rd["k"] / k["k_identified"] - 1):+.2f} % vs Table 5.2\'s {k["k_identified"]:.2e}), ζ = {rd["zeta"]:.5f}, '
                 f'b = {rd["b"]:.4e} N·m·s |')
    lines += ['', f'scanner_ch5 joint stiffness (mechanical): k_mech = k(Table 5.2) − V_bias²·Σ Cᵢ/wᵢ² = {k["k_identified"]:.2e} − '
              f'{k["V_bias"]}² · {k["kappa"]:.6e} = {k["k_mech"]:.10e} N·m (MJCF: {k["k_joint"]:.10e}); '
              f'counter-example joint stiffness {s["k52"]:.2e} N·m']
    lines += ['', 'wall time per run [s]: ' + ', '.join(f'{k} {v:.1f}' for k, v in wall.items())]
    return '\n'.join(lines) + '\n'


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', default=P.results_dir())
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    rows, traces, wall = run_all(a.out)
    s = summarize(rows, traces)
    write_tables(a.out, rows)
    png = plot(a.out, rows, traces, s)
    md = report(s, wall)
    with open(os.path.join(a.out, 'plant_summary.md'), 'w') as fh:
        fh.write(md)
    print(md)
    print(f'wrote {png}, {os.path.join(a.out, "plant_amplitude_table.csv")}, {os.path.join(a.out, "plant_summary.md")}')


if __name__ == '__main__':
    main()
