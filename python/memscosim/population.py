"""Results over a population of fabricated devices (issue 15 item 3).

Each point of the sweep is one case's whole pipeline on one device: the identification on that
device's training experiments, then its test (`case_x.report.pipeline(quick)`), with every plant
and circuit FMU carrying the device (`memscosim.devices.fabricated(seed)`; the tolerances are
mjcf/<device>/README.md's). Nothing is tuned per device: the pipeline is the report's, with the
same settings and noise seeds, and only `device_seed` differs. Device 0 is the nominal design.

The points run as a Dask sweep (`memscosim.sweeps.run_sweep`: a LocalCluster by default, a
serial run or a running scheduler on request). `summarise` gives, per metric, the nominal value,
the population's median and 90th percentile (of the metric's magnitude: an error's p90 is the
device that is worse than 90 % of the population) and the dissertation's figure; `plot` draws the
distributions.

    python -m memscosim.population --devices 20 --cases abc [--quick] --out DIR
"""
import argparse
import importlib
import json
import math
import os
import time

import numpy as np

from . import devices
from .output import pyplot, save_figure, write_csv
from .sweeps import run_sweep

CASES = ('a', 'b', 'c')


def case_report(case):
    return importlib.import_module(f'memscosim.case_{case}.report')


def device_point(case, device_seed, quick):
    """One sweep point (module level, so Dask can ship it): the case's pipeline on one device."""
    t0 = time.time()
    try:
        with devices.fabricated(device_seed):
            m = case_report(case).pipeline(quick)
        m, error = {k: float(v) for k, v in m.items()}, ''
    except Exception as e:  # a device the pipeline cannot handle is a result (counted as failed), not a crash
        m, error = {k: math.nan for k, _, _ in case_report(case).METRICS}, f'{type(e).__name__}: {e}'
    return dict(case=case, device_seed=device_seed, seconds=time.time() - t0, error=error, **m)


def points(cases, n_devices, nominal=False):
    """Devices 1..n of every case, and the nominal device 0 first if `nominal` (when the caller
    has no run of it with the same records)."""
    first = 0 if nominal else 1
    return [dict(case=c, device_seed=s) for c in cases for s in range(first, n_devices + 1)]


def sweep(cases=CASES, n_devices=20, quick=True, scheduler=None, workers=None, nominal=False):
    pts = [dict(p, quick=quick) for p in points(cases, n_devices, nominal)]
    return run_sweep(device_point, pts, scheduler=scheduler, workers=workers, label='population')


def split_nominal(rows):
    """(rows of devices 1..n, {case: metrics of device 0}) of a sweep run with `nominal`."""
    nominal = {r['case']: r for r in rows if r['device_seed'] == 0}
    return [r for r in rows if r['device_seed'] != 0], nominal


def quantiles(values):
    """(median, p90 of |value|) of a list: the p90 is of the magnitude, so that a signed error
    (ppm, a reduction) reads as 'nine devices in ten are within'."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if not len(v):
        return math.nan, math.nan
    return float(np.median(v)), float(np.percentile(np.abs(v), 90))


def summarise(rows, nominal=None):
    """Per case and metric: nominal (device 0, if given: {case: metrics}), median, p90, the
    dissertation's value, the number of devices and of failed points."""
    out = []
    for case in sorted({r['case'] for r in rows}):
        mine = [r for r in rows if r['case'] == case]
        for key, what, diss in case_report(case).METRICS:
            vals = [r.get(key, math.nan) for r in mine]
            med, p90 = quantiles(vals)
            out.append(dict(case=case, metric=key, what=what, dissertation=diss,
                            nominal=(nominal or {}).get(case, {}).get(key, math.nan), median=med, p90_abs=p90,
                            devices=len(mine), failed=sum(1 for x in vals if not np.isfinite(x))))
    return out


def plot(rows, summary, path):
    """One panel per metric: the population's values (a strip over a box), the nominal device and
    the dissertation's figure."""
    plt = pyplot()
    n = len(summary)
    cols = min(n, 4)
    fig, axs = plt.subplots((n + cols - 1) // cols, cols, figsize=(3.2 * cols, 3.0 * ((n + cols - 1) // cols)),
                            squeeze=False)
    for ax, s in zip(axs.flat, summary):
        v = np.array([r.get(s['metric'], math.nan) for r in rows if r['case'] == s['case']], float)
        v = v[np.isfinite(v)]
        if len(v):
            ax.boxplot(v, widths=0.5, showfliers=False)
            ax.plot(1 + 0.08 * np.random.default_rng(0).standard_normal(len(v)), v, '.', alpha=0.6, label='devices')
        if np.isfinite(s['nominal']):
            ax.axhline(s['nominal'], color='C2', lw=1.2, label='nominal')
        ax.axhline(s['dissertation'], color='C3', ls='--', lw=1.0, label='dissertation')
        ax.set_title(s['what'], fontsize=7)
        ax.set_xticks([])
        ax.grid(alpha=0.3)
    for ax in list(axs.flat)[n:]:
        ax.axis('off')
    axs.flat[0].legend(fontsize=6)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def write(out_dir, rows, summary):
    os.makedirs(out_dir, exist_ok=True)
    write_csv(os.path.join(out_dir, 'population_devices.csv'), rows)
    write_csv(os.path.join(out_dir, 'population_summary.csv'), summary)
    plot(rows, summary, os.path.join(out_dir, 'population.png'))


def markdown(rows, summary, n_devices, quick, seconds):
    wall = f'{seconds / 60:.1f} min' if seconds is not None else 'n/a'
    L = [f'### Over {n_devices} fabricated devices per case ({"quick" if quick else "full"} variant; '
         f'{len(rows)} pipelines, {wall} on this machine)', '',
         'Each device: identification on its own training experiments, then the test, exactly as for the nominal '
         'device (same settings and noise seeds; only `device_seed` differs; tolerances in mjcf/<device>/README.md). '
         'p90 is of the magnitude: nine devices in ten are within it.', '',
         '| case | metric | dissertation | nominal | median | p90 | failed |', '|---|---|---|---|---|---|---|']
    for s in summary:
        L.append(f"| {s['case'].upper()} | {s['what']} | {s['dissertation']:.4g} | {s['nominal']:.4g} | {s['median']:.4g} | "
                 f"{s['p90_abs']:.4g} | {s['failed']} of {s['devices']} |")
    L += ['', '![population](population.png)']
    return L


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--devices', type=int, default=20, help='fabricated devices per case (device 1..N)')
    ap.add_argument('--cases', default='abc', help='cases to run, e.g. "ac"')
    ap.add_argument('--quick', action='store_true', help="the report's quick variant of each pipeline")
    ap.add_argument('--scheduler', default=None, help="'serial', a Dask scheduler address, or none (a LocalCluster)")
    ap.add_argument('--workers', type=int, default=None)
    ap.add_argument('--nominal', action='store_true', help='also run the nominal device 0 (the "nominal" column)')
    ap.add_argument('--out', required=True)
    a = ap.parse_args(argv)
    t0 = time.time()
    rows, nominal = split_nominal(sweep(tuple(a.cases), a.devices, a.quick, a.scheduler, a.workers, nominal=a.nominal))
    summary = summarise(rows, nominal)
    write(a.out, rows, summary)
    with open(os.path.join(a.out, 'population.json'), 'w') as fh:
        json.dump(dict(rows=rows, nominal=nominal, summary=summary, seconds=time.time() - t0), fh, indent=1)
    print('\n'.join(markdown(rows, summary, a.devices, a.quick, time.time() - t0)))


if __name__ == '__main__':
    main()
