"""Scaling of the Dask sweep (issue 8): the same Fig. 3.16 sweep (quick noise levels, 3 mechanisms,
`--seeds` seeds) serially, on a LocalCluster of 1 worker and of 2 workers, in one run; prints the
wall times, the speed-up, and whether every result equals the serial one.

    source build/env.sh && PYTHONPATH=python python tests/bench_sweeps.py [--seeds 2]
"""
import argparse
import time

from memscosim.case_a import sensitivity as S
from memscosim.sweeps import run_sweep


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seeds', type=int, default=2)
    a = ap.parse_args()
    S.records()
    pts = S.points(S.QUICK_SIGMAS, a.seeds)
    res, wall = {}, {}
    for name, kw in (('serial', dict(scheduler='serial')), ('1 worker', dict(workers=1)), ('2 workers', dict(workers=2))):
        t0 = time.perf_counter()
        res[name] = run_sweep(S.point, pts, progress=False, **kw)
        wall[name] = time.perf_counter() - t0
    print(f'Fig. 3.16 sweep, {len(pts)} points (cluster start-up included):')
    for name in wall:
        print(f'  {name:10s} {wall[name]:7.1f} s   identical to serial: {res[name] == res["serial"]}')
    print(f'  speed-up 2 workers vs 1: {wall["1 worker"] / wall["2 workers"]:.2f}x')


if __name__ == '__main__':
    main()
