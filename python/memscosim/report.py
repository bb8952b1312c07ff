"""The main job: every case's identification and co-simulation, written as a report folder.

usage: python -m memscosim.report [--out DIR] [--quick] [--scheduler tcp://host:8786 | serial] [--workers N]

Writes DIR/summary.md, DIR/index.html, DIR/run.json (versions, parameters and seeds of the run,
seconds per section) and the PNG plots and CSV tables of every section; the SSP packages of the
three coupled systems go to build/ssp/. The parameter sweeps (Fig. 3.16, the case B studies) run
as Dask task graphs: on a local cluster by default, on a running scheduler with --scheduler.
Expected duration on 2 cores: full run about 25 minutes, --quick about 8 minutes.
"""
import argparse
import datetime
import html
import json
import math
import os
import platform
import re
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


IMG = re.compile(r'!\[([^\]]*)\]\(([^)\s]+)\)')


def _inline(text):
    """Escaped text with `code` spans."""
    parts = text.split('`')
    return ''.join(f'<code>{html.escape(p)}</code>' if i % 2 else html.escape(p) for i, p in enumerate(parts))


def to_html(md_text):
    """A small Markdown subset (headings, tables, images — several per line —, list items,
    paragraphs, `code`) as a standalone page."""
    out, table, items = [], [], []

    def flush():
        if table:
            rows = [r for r in table if not set(r.replace('|', '').strip()) <= set('-: ')]
            out.append('<table>')
            for i, r in enumerate(rows):
                cells = [_inline(c.strip()) for c in r.strip().strip('|').split('|')]
                tag = 'th' if i == 0 else 'td'
                out.append('<tr>' + ''.join(f'<{tag}>{c}</{tag}>' for c in cells) + '</tr>')
            out.append('</table>')
            table.clear()
        if items:
            out.append('<ul>' + ''.join(f'<li>{_inline(x)}</li>' for x in items) + '</ul>')
            items.clear()

    for line in md_text.splitlines():
        if line.startswith('|'):
            if items:
                flush()
            table.append(line)
            continue
        if line.startswith('- '):
            if table:
                flush()
            items.append(line[2:])
            continue
        flush()
        if line.startswith('#'):
            level = len(line) - len(line.lstrip('#'))
            out.append(f'<h{level}>{_inline(line.lstrip("#").strip())}</h{level}>')
        elif IMG.search(line) and not IMG.sub('', line).strip():
            out.append('<p>' + ''.join(f'<img src="{html.escape(src)}" alt="{html.escape(alt)}" '
                                       f'style="max-width:48%;margin:.3em">' for alt, src in IMG.findall(line)) + '</p>')
        elif line.strip():
            out.append(f'<p>{_inline(line)}</p>')
    flush()
    style = ('body{font-family:sans-serif;max-width:72em;margin:2em auto;line-height:1.4}'
             'table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.2em .6em;text-align:right}'
             'code{background:#f3f3f3;padding:0 .2em}')
    return (f'<!doctype html><html><head><meta charset="utf-8"><title>Reproduction report</title><style>{style}</style>'
            '</head><body>' + '\n'.join(out) + '</body></html>\n')


def section_case_a(out_dir, quick=False, scheduler=None, workers=None):
    from .case_a_report import section
    return section(out_dir, quick, scheduler=scheduler, workers=workers)


def section_case_b(out_dir, quick=False, scheduler=None, workers=None):
    from .case_b_report import section
    return section(out_dir, quick, scheduler=scheduler, workers=workers)


def section_case_c(out_dir, quick=False, scheduler=None, workers=None):
    """Case C (its studies run in this process: each point reuses the section's identification and
    plant runs, which a per-process cache holds). Also writes the identified UKF parameters for the
    case C SSP package."""
    from . import case_c_ident, case_c_report
    md, params = case_c_report.section(out_dir, quick)
    ident = case_c_report.identification(1, quick)
    est = case_c_ident.estimator_params(ident, 2)
    with open(CASE_C_ESTIMATOR, 'w') as fh:
        json.dump({k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v) for k, v in est.items()},
                  fh, indent=1)
    return md, params


CASE_C_ESTIMATOR = os.path.join(ROOT, 'build', 'results', 'case_c_estimator_params.json')


def section_ssp(out_dir, quick=False, scheduler=None, workers=None):
    """The SSP packages of the coupled systems with this run's identified estimator parameters,
    each run once through the Rust runner (SPEC §2 ordering): throughput, and for case B the
    estimate against the MuJoCo truth over the whole experiment (sweep, hold, cut-off)."""
    import numpy as np
    from . import case_b_report, case_b_ident, runner, ssp
    md = ['## SSP packages of the coupled systems, run by the Rust runner', '',
          'SSP 1.0 (`SystemStructure.ssd`, the FMUs under `resources/`, the parameter set `.ssv` with the identified '
          'estimator parameters) for other SSP tools, `fmpy.ssp` and the Rust runner '
          '(`target/release/cosim-runner run build/ssp/case_b.ssp`). Each package below was run once by the runner '
          'from t = 0 (its drive inside the system):', '',
          '| case | package | steps | simulated [s] | wall [s] | simulated s per wall s | estimate |', '|---|---|---|---|---|---|---|']
    written = {}
    for c, make in ssp.SYSTEMS.items():
        kw = {}
        if c == 'b' and os.path.exists(case_b_report.PARAMS_FILE):
            with open(case_b_report.PARAMS_FILE) as fh:
                kw['estimator'] = case_b_ident.estimator_params(json.load(fh))
        if c == 'c':
            est = _case_c_estimator_params()
            if est is not None:
                kw['estimator'] = est
        try:
            path = ssp.write(make(**kw), os.path.join(ROOT, 'build', 'ssp'))
        except ssp.MissingParameters as e:
            md.append(f'| {c.upper()} | not written ({e}) | | | | | |')
            continue
        written[c] = path
        stop = None if c != 'c' else (0.02 if quick else 0.1)
        res, summ = runner.run(path, stop_time=stop, decimate=10)
        note = 'no estimator in the package' if 'estimator' not in kw else ''
        if c == 'a':
            e, tr = res['estimator.omega'][1:], res['plant.omega_y'][1:]
            note = f'ω RMSE {np.sqrt(np.mean((e[len(e) // 10:] - tr[len(tr) // 10:]) ** 2)):.4f} rad/s after 2 ms'
        if 'estimator' in kw and c in ('b', 'c'):
            t, e, tr = res['time'], res['estimator.theta'], res['plant.theta']
            m = t > t[-1] - (0.08 if c == 'b' else 0.005)
            r = np.sqrt(np.mean((e[m] - tr[m]) ** 2))
            note = f'θ RMSE {r:.2e} rad over the last {"80 ms (after the cut)" if c == "b" else "5 ms"}'
            if c == 'c':       # SPEC 6.6: the sign is not observable; the estimate starts at 0
                rm = np.sqrt(np.mean((e[m] + tr[m]) ** 2))
                note = (f'θ RMSE {min(r, rm):.2e} rad over the last 5 ms, aligned by sign ({"same" if r <= rm else "opposite"} '
                        f'sign: the estimator starts at 0, SPEC 6.6), amplitude {np.max(np.abs(tr[m])):.3f} rad')
        md.append(f"| {c.upper()} | `{os.path.relpath(path, ROOT)}` | {summ['steps']} | {summ['simulated']:.4g} | "
                  f"{summ['wall']:.1f} | {summ['throughput']:.3g} | {note} |")
    return md, {'packages': written}


def _case_c_estimator_params():
    """The case C identification's ScannerEstimator (UKF) parameters of this run, if it wrote them."""
    if not os.path.exists(CASE_C_ESTIMATOR):
        return None
    with open(CASE_C_ESTIMATOR) as fh:
        p = json.load(fh)
    for k in ('filter', 'euler'):
        if k in p:
            p[k] = int(p[k])
    return p


def section_plants(out_dir, quick=False, scheduler=None, workers=None):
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
SECTIONS = [('table_3_4', section_table_3_4, True), ('case_a', section_case_a, True), ('case_b', section_case_b, True),
            ('case_c', section_case_c, True), ('amdm', section_amdm, True), ('ssp', section_ssp, True), ('plants', section_plants, False)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default=os.path.join(ROOT, 'report'))
    ap.add_argument('--quick', action='store_true', help='CI-size variant (about 8 minutes on 2 cores; the full run about 25)')
    ap.add_argument('--scheduler', default=None, help="Dask scheduler address for the sweeps (tcp://host:8786), or 'serial'; "
                    'default: a local cluster started for each sweep')
    ap.add_argument('--workers', type=int, default=None, help='workers of the local cluster (default: the cores)')
    ap.add_argument('--only', nargs='*', default=None, help='run only these sections (names as in run.json)')
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    started = datetime.datetime.now(datetime.timezone.utc)
    run = {'started': started.isoformat(), 'quick': args.quick, 'fmu_dir': FMU_DIR, 'versions': versions(),
           'sections': {}}
    body = ['# Reproduction report', '',
            f'Generated {started:%Y-%m-%d %H:%M UTC}; versions, parameters and seeds in `run.json`.', '']
    failed = []
    for i, (name, fn, quick) in enumerate(SECTIONS):
        if args.quick and not quick:
            print(f'[report] {name}: skipped in the --quick variant', flush=True)
            continue
        if args.only is not None and name not in args.only:
            continue
        t0 = time.perf_counter()
        print(f'[report] section {i + 1}/{len(SECTIONS)}: {name} ...', flush=True)
        try:
            if fn in (section_table_3_4, section_amdm):
                md, params = fn(args.out)
            else:
                md, params = fn(args.out, quick=args.quick, scheduler=args.scheduler, workers=args.workers)
        except Exception as e:           # a failing section is reported, the others still run
            import traceback
            traceback.print_exc()
            md, params = [f'## {name}: FAILED', '', f'`{type(e).__name__}: {e}`'], {'error': repr(e)}
            failed.append(name)
        dt = time.perf_counter() - t0
        print(f'[report] {name} done in {dt:.1f} s', flush=True)
        body += md + ['']
        run['sections'][name] = {'parameters': params, 'seconds': round(dt, 2)}
        write_all(args.out, body, run)       # after every section: a late failure loses nothing
    run['finished'] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    run['failed_sections'] = failed
    write_all(args.out, body, run)
    print(f'[report] wrote {args.out}/summary.md, index.html, run.json' + (f'; FAILED: {failed}' if failed else ''))
    return 1 if failed else 0


def write_all(out, body, run):
    text = '\n'.join(body) + '\n'
    with open(os.path.join(out, 'summary.md'), 'w') as fh:
        fh.write(text)
    with open(os.path.join(out, 'run.json'), 'w') as fh:
        json.dump(run, fh, indent=2, default=str)
    with open(os.path.join(out, 'index.html'), 'w') as fh:
        fh.write(to_html(text))


if __name__ == '__main__':
    sys.exit(main())
