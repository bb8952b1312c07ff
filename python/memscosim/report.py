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


def section_table_3_4(out_dir):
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


def section_amdm(out_dir):
    import numpy as np
    from . import amdm
    h = 1e-7
    ts, out = amdm.run(2.1e-3, h=h)
    keep = ts > 0.6e-3
    ts, out = ts[keep], out[keep]
    res = amdm.analyse_spectra(ts, out, 1 / h)
    amdm.plot_spectra(res, os.path.join(out_dir, 'amdm_spectra.png'))
    an = amdm.lumped()
    a, b, d, rms, resid = amdm.fit_lumped(ts, out[:, 0], an['delay'] + np.linspace(-2e-7, 2e-7, 41))
    md = ['## Case C — the AMDM sensing circuit', '',
          f'`AmdmCircuit` with C_s = a·θ² + b (Eq. 85; {amdm.c_s(amdm.THETA_AMP) * 1e12:.1f}–{amdm.B_S * 1e12:.1f} pF), '
          f'θ = {amdm.THETA_AMP} rad at half the {amdm.F_DR / 1e3:.1f} kHz drive (0–60 V), carrier 6 V at 500 kHz, '
          'internal rate 20 MHz, communication step 0.1 µs.', '',
          '| | a_cir [V/pF] | b_cir [V] | delay [µs] |', '|---|---|---|---|',
          '| dissertation | −0.3574 | 6.3945 | – |',
          f"| our components, analytic (Eq. 97–104) | {an['a_cir'] * 1e-12:.4f} | {an['b_cir']:.4f} | {an['delay'] * 1e6:.3f} |",
          f'| our components, fitted to the FMU output | {a * 1e-12:.4f} | {b:.4f} | {d * 1e6:.3f} |', '',
          f'Residual of the lumped model: rms {rms * 1e3:.2f} mV, max {np.max(np.abs(resid)) * 1e3:.2f} mV — the 2·f_dr '
          f"line Eq. 104 drops (predicted {an['ripple_2f'] * 1e3:.2f} mV).", '',
          '![AMDM spectra](amdm_spectra.png)', '',
          '| node | predicted band [kHz] | peak found [kHz] | amplitude [V] |', '|---|---|---|---|']
    for name, (_, _, _, _, matched) in res.items():
        for fp, found in matched:
            md.append(f'| {name} | {fp / 1e3:.1f} | ' + (f'{found[0] / 1e3:.1f} | {found[1]:.3g} |' if found else '– | – |'))
    params = {'f_dr_Hz': amdm.F_DR, 'theta_amp_rad': amdm.THETA_AMP, 'a_s': amdm.A_S, 'b_s': amdm.B_S,
              'h_s': h, 'duration_s': 2.1e-3, 'analysed_after_s': 0.6e-3, 'noise': 'none', 'lumped_analytic': an}
    return md, params


def to_html(md_text):
    """A small Markdown subset (headings, tables, images, paragraphs) as a standalone page."""
    out, table = [], []

    def flush():
        if table:
            rows = [r for r in table if not set(r.replace('|', '').strip()) <= set('-: ')]
            out.append('<table>')
            for i, r in enumerate(rows):
                cells = [html.escape(c.strip()) for c in r.strip().strip('|').split('|')]
                tag = 'th' if i == 0 else 'td'
                out.append('<tr>' + ''.join(f'<{tag}>{c}</{tag}>' for c in cells) + '</tr>')
            out.append('</table>')
            table.clear()

    for line in md_text.splitlines():
        if line.startswith('|'):
            table.append(line)
            continue
        flush()
        if line.startswith('#'):
            level = len(line) - len(line.lstrip('#'))
            out.append(f'<h{level}>{html.escape(line.lstrip("#").strip())}</h{level}>')
        elif line.startswith('!['):
            alt, src = line[2:].split('](')
            out.append(f'<p><img src="{html.escape(src.rstrip(")"))}" alt="{html.escape(alt)}" style="max-width:100%"></p>')
        elif line.strip():
            out.append(f'<p>{html.escape(line)}</p>')
    flush()
    style = ('body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}'
             'table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.2em .6em;text-align:right}')
    return (f'<!doctype html><html><head><meta charset="utf-8"><title>Reproduction report</title><style>{style}</style>'
            '</head><body>' + '\n'.join(out) + '</body></html>\n')


def section_plants(out_dir):
    """The plants' parametric resonance and ring-downs (`memscosim.plant_sweeps`, ~1.5 min)."""
    from . import plant_sweeps as S
    rows, traces, wall = S.run_all(out_dir)
    s = S.summarize(rows, traces)
    S.write_tables(out_dir, rows)
    png = S.plot(out_dir, rows, traces, s)
    md = S.report(s, wall).splitlines()
    md[0] = '## Plants — parametric resonance of the MuJoCo scanners'
    md += ['', f'![plant sweeps]({os.path.basename(png)})']
    return md, {'runs': {k: v[1] for k, v in S.RUNS.items()}, 'lock_tolerance': S.LOCK_TOL}


#: (name, function, part of the --quick variant)
SECTIONS = [('table_3_4', section_table_3_4, True), ('amdm', section_amdm, True), ('plants', section_plants, False)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default=os.path.join(ROOT, 'report'))
    ap.add_argument('--quick', action='store_true', help='CI variant (under a minute; the full run takes about 3 minutes on 2 cores)')
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    started = datetime.datetime.now(datetime.timezone.utc)
    run = {'started': started.isoformat(), 'quick': args.quick, 'fmu_dir': FMU_DIR, 'versions': versions(),
           'sections': {}}
    body = ['# Reproduction report', '',
            f'Generated {started:%Y-%m-%d %H:%M UTC}; versions, parameters and seeds in `run.json`.', '']
    for name, fn, quick in SECTIONS:
        if args.quick and not quick:
            print(f'[report] {name}: skipped in the --quick variant', flush=True)
            continue
        t0 = time.perf_counter()
        print(f'[report] {name} ...', flush=True)
        md, params = fn(args.out)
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
        fh.write(to_html(text))
    print(f'[report] wrote {args.out}/summary.md')
    return 0


if __name__ == '__main__':
    sys.exit(main())
