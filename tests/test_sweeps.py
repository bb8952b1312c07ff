"""Parameter sweeps as Dask task graphs (issue 8; python/memscosim/sweeps.py): the same Fig. 3.16
sweep points (python/memscosim/case_a/sensitivity.py: one per mechanism, ~3 s each) evaluated
serially in this process, on a LocalCluster the sweep starts itself (2 worker processes), and on a
`dask-scheduler` + two `dask-worker` processes this test starts on loopback; the three results
must be identical value for value (each point carries its seed, results come back in point order).
The noise-free chain records the points share are simulated once (cached under build/results/cache).
Scaling (wall time on 1 and 2 workers) is measured by tests/bench_sweeps.py, not here.
"""
import os
import socket
import subprocess
import sys
import time

import pytest

from memscosim.case_a import sensitivity as S
from memscosim.sweeps import run_sweep

POINTS = [dict(mechanism='stochastic', sigma=1e-4, seed=0), dict(mechanism='D_n', sigma=3e-4, seed=1),
          dict(mechanism='eta', sigma=3e-4, seed=2), dict(mechanism='stochastic', sigma=1e-3, seed=3)]


@pytest.fixture(scope='module')
def serial():
    S.records()
    return run_sweep(S.point, POINTS, scheduler='serial', progress=False)


def test_serial_points_are_reproducible(serial):
    again = S.point(**POINTS[0])
    assert again == serial[0]
    assert all(r['mechanism'] == p['mechanism'] and r['seed'] == p['seed'] for r, p in zip(serial, POINTS))


def test_local_cluster_equals_serial(serial):
    assert run_sweep(S.point, POINTS, workers=2, progress=False) == serial


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_scheduler_and_two_workers_on_loopback(serial, tmp_path):
    bindir = os.path.dirname(sys.executable)
    port = _free_port()
    addr = f'tcp://127.0.0.1:{port}'
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [os.path.join(os.path.dirname(__file__), '..', 'python'),
                                                      env.get('PYTHONPATH')]))
    procs = [subprocess.Popen([os.path.join(bindir, 'dask-scheduler'), '--host', '127.0.0.1', '--port', str(port),
                               '--no-dashboard'], env=env, stdout=open(tmp_path / 'scheduler.log', 'w'),
                              stderr=subprocess.STDOUT)]
    try:
        for i in range(2):
            procs.append(subprocess.Popen([os.path.join(bindir, 'dask-worker'), addr, '--nworkers', '1',
                                           '--nthreads', '1', '--no-dashboard', '--local-directory', str(tmp_path)],
                                          env=env, stdout=open(tmp_path / f'worker{i}.log', 'w'),
                                          stderr=subprocess.STDOUT))
        from dask.distributed import Client
        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(addr, timeout=5) as c:
                    c.wait_for_workers(2, timeout=60)
                    workers = len(c.scheduler_info()['workers'])
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        assert workers == 2
        assert run_sweep(S.point, POINTS, scheduler=addr, progress=False) == serial
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
