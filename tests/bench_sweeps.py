"""Scaling of the Dask sweep (issue 8): the same Fig. 3.16 sweep (quick noise levels, 3 mechanisms,
`--seeds` seeds) serially, on a LocalCluster of 1 worker and of 2 workers, in one run; prints the
wall times, the speed-up, and whether every result equals the serial one.

    source build/env.sh && PYTHONPATH=python python tests/bench_sweeps.py [--seeds 2]

`measure(seeds)` returns the figures as a dict (tests/bench_all.py --sweeps).
"""
import argparse
import time

from memscosim.case_a import sensitivity as S
from memscosim.sweeps import run_sweep


def measure(seeds=2, log=None):
    """Runs the sweep serially, on 1 and on 2 local workers; returns {'points', 'wall_s': {name: s},
    'identical': {name: bool}, 'speedup_2_vs_1'}."""
    S.records()
    pts = S.points(S.QUICK_SIGMAS, seeds)
    res, wall = {}, {}
    for name, kw in (('serial', dict(scheduler='serial')), ('1 worker', dict(workers=1)), ('2 workers', dict(workers=2))):
        t0 = time.perf_counter()
        res[name] = run_sweep(S.point, pts, progress=False, **kw)
        wall[name] = time.perf_counter() - t0
    return dict(points=len(pts), seeds=seeds, wall_s=wall, identical={k: res[k] == res['serial'] for k in res},
                speedup_2_vs_1=wall['1 worker'] / wall['2 workers'])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seeds', type=int, default=2)
    a = ap.parse_args()
    r = measure(a.seeds)
    print(f'Fig. 3.16 sweep, {r["points"]} points (cluster start-up included):')
    for name, w in r['wall_s'].items():
        print(f'  {name:10s} {w:7.1f} s   identical to serial: {r["identical"][name]}')
    print(f'  speed-up 2 workers vs 1: {r["speedup_2_vs_1"]:.2f}x')


if __name__ == '__main__':
    main()
