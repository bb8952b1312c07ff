"""Parameter sweeps as Dask task graphs (issue 8).

A sweep is a pure, module-level point function and a list of points (keyword dicts, each with
its own seed): `run_sweep(fn, points, scheduler=...)` evaluates every point and returns the
results in the order of the points, whatever order the workers finish in — so a sweep on any
number of workers gives the same result as a serial run, value for value (tested).

Where the points run:
  scheduler=None (default)   a LocalCluster started for the sweep and closed after it
                             (`workers` processes, one thread each: the FMUs are single-threaded
                             and fmpy is not thread-safe per instance) — nothing to start by hand;
  scheduler='serial'         in this process, no Dask at all (the reference);
  scheduler='tcp://h:8786'   a running `dask-scheduler` with its workers (for users who outgrow
                             one machine; the workers need this package on their PYTHONPATH and
                             the FMUs at FMU_DIR).
Each point is one task (key = fn name + index); tasks are submitted at once and gathered as they
complete, with a progress bar (rate, ETA). A failing point re-raises its error with the point
that failed.

Results are written by the callers as CSV (`memscosim.output.write_csv`) next to their PNG plots.
"""
import os

from .progress import Progress


def _call(fn, kw):
    # one BLAS thread for every point wherever it runs: a multi-threaded BLAS sums in another
    # order (results differ at 1e-12), and a serial run must equal a distributed one bit for bit
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1):
        return fn(**kw)


def run_sweep(fn, points, scheduler=None, workers=None, label=None, progress=True):
    points = [dict(p) for p in points]
    label = label or getattr(fn, '__name__', 'sweep')
    bar = Progress(len(points), label, unit='point') if progress else None
    if scheduler == 'serial':
        out = []
        for p in points:
            out.append(_call(fn, p))
            if bar:
                bar.update()
        return out
    from dask.distributed import Client, LocalCluster, as_completed
    cluster = None
    if scheduler is None:
        n = workers or max(1, min(len(points), os.cpu_count() or 1))
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               env=_worker_env())
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futs = [client.submit(_call, fn, p, key=f'{label}-{i}', pure=False) for i, p in enumerate(points)]
        index = {f.key: i for i, f in enumerate(futs)}
        out = [None] * len(points)
        for f in as_completed(futs):
            i = index[f.key]
            try:
                out[i] = f.result()
            except Exception as e:
                raise RuntimeError(f'{label}: point {i} {points[i]} failed: {e}') from e
            if bar:
                bar.update()
        return out
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _worker_env():
    """What a worker process needs to find the package and the FMUs."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {'PYTHONPATH': os.pathsep.join(filter(None, [here, os.environ.get('PYTHONPATH')]))}
    if os.environ.get('FMU_DIR'):
        env['FMU_DIR'] = os.environ['FMU_DIR']
    return env

