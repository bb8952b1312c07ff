"""The main job: every case's identification and co-simulation, written as a report folder.

usage: python -m memscosim.report [--out DIR] [--quick] [--scheduler tcp://host:8786 | serial] [--workers N]
                                 [--population N]

Writes DIR/summary.md, DIR/index.html, DIR/run.json (versions, parameters and seeds of the run,
seconds per section) and the PNG plots and CSV tables of every section; the SSP packages of the
three coupled systems go to build/ssp/. The parameter sweeps (Fig. 3.16, the case B studies) run
as Dask task graphs: on a local cluster by default, on a running scheduler with --scheduler.
The report opens with the headline table (every reproduced figure: the dissertation's, the nominal
device's, the population's median and p90) and a contents list. The population section runs every
case's pipeline over N fabricated devices (`memscosim.population`; --population, default 20 in the
full run and 0 with --quick; always the quick variant's records).
Expected duration on 2 cores: full run about 25 minutes plus the population (about 65 minutes),
--quick about 10 minutes.
"""
import argparse
import datetime
import html
import importlib
import json
import os
import platform
import re
import subprocess
import sys
import time

from . import FMU_DIR, ROOT, case_a, case_b, case_c
from .case import Section
from .identification import MissingIdentification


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


IMG = re.compile(r'!\[([^\]]*)\]\(([^)\s]+)\)')


LINK = re.compile(r'\[([^\]]+)\]\((#[^)\s]+)\)')


def slug(heading):
    """GitHub's anchor of a Markdown heading (lower case, punctuation dropped, spaces to '-')."""
    return re.sub(r'[^\w\- ]', '', heading.strip().lower()).replace(' ', '-')


def _inline(text):
    """Escaped text with `code` spans and [links](#anchor)."""
    parts = text.split('`')
    return ''.join(f'<code>{html.escape(p)}</code>' if i % 2 else
                   LINK.sub(lambda m: f'<a href="{m.group(2)}">{m.group(1)}</a>', html.escape(p))
                   for i, p in enumerate(parts))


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
            text = line.lstrip('#').strip()
            out.append(f'<h{level} id="{html.escape(slug(text))}">{_inline(text)}</h{level}>')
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


def section_ssp(out_dir, quick=False, scheduler=None, workers=None):
    """The SSP packages of the coupled systems with this run's identified estimator parameters,
    each run once through the Rust runner (SPEC §2 ordering) for as long as its case asks: its
    throughput, and the estimate against the MuJoCo truth as the case reads it (`ssp_note`)."""
    from . import runner, ssp
    md = ['## SSP packages of the coupled systems, run by the Rust runner', '',
          'SSP 1.0 (`SystemStructure.ssd`, the FMUs under `resources/`, the parameter set `.ssv` with the identified '
          'estimator parameters) for other SSP tools, `fmpy.ssp` and the Rust runner '
          '(`target/release/cosim-runner run build/ssp/case_b.ssp`). Each package below was run once by the runner '
          'from t = 0 (its drive inside the system):', '',
          '| case | package | steps | simulated [s] | wall [s] | simulated s per wall s | estimate |', '|---|---|---|---|---|---|---|']
    written = {}
    for case in CASES:
        c = case.name
        try:
            system = ssp.SYSTEMS[c](**case.ssp_kwargs())
            path = ssp.write(system, os.path.join(ROOT, 'build', 'ssp'))
        except MissingIdentification as e:     # ssp.MissingParameters too
            md.append(f'| {c.upper()} | not written ({e}) | | | | | |')
            continue
        written[c] = path
        res, summ = runner.run(path, stop_time=case.ssp_stop(quick), decimate=10)
        has_estimator = any(name == 'estimator' for name, _, _ in system['components'])
        note = case.ssp_note(res) if has_estimator else 'no estimator in the package'
        md.append(f"| {c.upper()} | `{os.path.relpath(path, ROOT)}` | {summ['steps']} | {summ['simulated']:.4g} | "
                  f"{summ['wall']:.1f} | {summ['throughput']:.3g} | {note} |")
    return md, {'packages': written}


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


#: fabricated devices per case of the population section (set by main: --population)
POPULATION = {'devices': 0}


def section_population(out_dir, quick=False, scheduler=None, workers=None):
    """Every case's pipeline over `POPULATION['devices']` fabricated devices (`memscosim.population`,
    a Dask sweep), beside the nominal device of the case sections."""
    from . import population as P
    n = POPULATION['devices']
    if n <= 0:
        return (['## Population of fabricated devices', '',
                 'Not run in this variant (`--population N` runs every case over N fabricated devices; the full '
                 'report runs 20).'], {'devices': 0})
    t0 = time.perf_counter()
    # always the quick variant's records (the full variant's would take hours per case); in the
    # full report the nominal device is run the same way too, so that nominal and population
    # compare like with like (the headline's nominal column stays the full variant's)
    rows, nominal = P.split_nominal(P.sweep(P.CASES, n, True, scheduler, workers, nominal=not quick))
    summary = P.summarise(rows, NOMINAL if quick else nominal)
    P.write(out_dir, rows, summary)
    dt = time.perf_counter() - t0
    md = ['## Population of fabricated devices', ''] + P.markdown(rows, summary, n, True, dt)
    if not quick:
        md += ['', "Nominal column above: device 0 with the quick variant's records, like the population."]
    failed = [r for r in rows if r['error']]
    if failed:
        md += ['', 'Devices whose pipeline failed: ' + '; '.join(f"{r['case'].upper()} device {r['device_seed']}: "
                                                                   f"`{r['error'][:160]}`" for r in failed)]
    return md, {'devices': n, 'summary': summary, 'rows': rows, 'seconds': dt}


#: the nominal device's METRICS per case, as the case sections found them (filled by main)
NOMINAL = {}


def headline(run, quick):
    """The report's first table: every reproduced figure, the dissertation's, ours on the nominal
    device, the population's median and p90, and the variant and records it comes from."""
    pop = {(s['case'], s['metric']): s for s in run['sections'].get('population', {}).get('parameters', {}).get('summary', [])}
    L = ['## Headline: every reproduced figure', '',
         f'Variant: {"quick (CI size)" if quick else "full"}. Nominal: the design device (`device_seed` 0); median and p90 '
         '(of the magnitude): the population of fabricated devices (section below), each identified and tested by the same '
         "pipeline, always with the quick variant's records." + ('' if quick else " The records column is the nominal "
                                                                "device's (full variant)."), '',
         '| case | figure | dissertation | ours, nominal | population median | population p90 | records |',
         '|---|---|---|---|---|---|---|']
    for case in CASES:
        mod = importlib.import_module(f'memscosim.case_{case.name}.report')
        hl = next((sec['parameters']['headline'] for name, sec in run['sections'].items()
                   if name in {x.name for x in case.sections} and isinstance(sec.get('parameters'), dict)
                   and 'headline' in sec['parameters']), None)
        for key, what, diss in mod.METRICS:
            nom = hl['metrics'][key] if hl else float('nan')
            p = pop.get((case.name, key))
            med, p90 = (f"{p['median']:.4g}", f"{p['p90_abs']:.4g}") if p else ('not run', 'not run')
            L.append(f"| {case.name.upper()} | {what} | {diss:.4g} | {nom:.4g} | {med} | {p90} | "
                     f"{hl['records'] if hl else 'section not run'} |")
    return L


def contents(body):
    """A list linking every section heading of the body."""
    return ['## Contents', ''] + [f'- [{h[3:].strip()}](#{slug(h[3:])})' for h in body if h.startswith('## ')]


#: the cases, in report order: their sections come first, in this order (memscosim.case)
CASES = (case_a.CASE, case_b.CASE, case_c.CASE)
#: every section of the report: the cases', then the shared ones
SECTIONS = [s for case in CASES for s in case.sections] + [Section('population', section_population),
                                                            Section('ssp', section_ssp),
                                                            Section('plants', section_plants, quick=False)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default=os.path.join(ROOT, 'report'))
    ap.add_argument('--quick', action='store_true', help='CI-size variant (about 8 minutes on 2 cores; the full run about 25)')
    ap.add_argument('--scheduler', default=None, help="Dask scheduler address for the sweeps (tcp://host:8786), or 'serial'; "
                    'default: a local cluster started for each sweep')
    ap.add_argument('--workers', type=int, default=None, help='workers of the local cluster (default: the cores)')
    ap.add_argument('--only', nargs='*', default=None, help='run only these sections (names as in run.json)')
    ap.add_argument('--population', type=int, default=None,
                    help='fabricated devices per case in the population section (default: 20 in the full run, 0 with --quick)')
    args = ap.parse_args(argv)
    POPULATION['devices'] = args.population if args.population is not None else (0 if args.quick else 20)
    os.makedirs(args.out, exist_ok=True)
    started = datetime.datetime.now(datetime.timezone.utc)
    run = {'started': started.isoformat(), 'quick': args.quick, 'fmu_dir': FMU_DIR, 'versions': versions(),
           'sections': {}}
    title = ['# Reproduction report', '',
             f'Generated {started:%Y-%m-%d %H:%M UTC}; versions, parameters and seeds in `run.json`.', '']
    body = []
    failed = []
    for i, section in enumerate(SECTIONS):
        name = section.name
        if args.quick and not section.quick:
            print(f'[report] {name}: skipped in the --quick variant', flush=True)
            continue
        if args.only is not None and name not in args.only:
            continue
        t0 = time.perf_counter()
        print(f'[report] section {i + 1}/{len(SECTIONS)}: {name} ...', flush=True)
        try:
            md, params = section.run(args.out, quick=args.quick, scheduler=args.scheduler, workers=args.workers)
        except Exception as e:           # a failing section is reported, the others still run
            import traceback
            traceback.print_exc()
            md, params = [f'## {name}: FAILED', '', f'`{type(e).__name__}: {e}`'], {'error': repr(e)}
            failed.append(name)
        dt = time.perf_counter() - t0
        print(f'[report] {name} done in {dt:.1f} s', flush=True)
        body += md + ['']
        run['sections'][name] = {'parameters': params, 'seconds': round(dt, 2)}
        if isinstance(params, dict) and 'headline' in params:
            NOMINAL[next(c.name for c in CASES if name in {x.name for x in c.sections})] = params['headline']['metrics']
        write_all(args.out, title + headline(run, args.quick) + [''] + contents(body) + [''] + body, run)
        # (after every section: a late failure loses nothing)
    run['finished'] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    run['failed_sections'] = failed
    write_all(args.out, title + headline(run, args.quick) + [''] + contents(body) + [''] + body, run)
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
