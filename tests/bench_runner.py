"""Benchmark: co-simulation throughput (simulated seconds per wall second) of the Rust runner
beside the fmpy-driven masters, for each case's SSP package, in one run. Not a test (pytest does
not collect this file).

    source build/env.sh && python tests/bench_runner.py [--a 0.02] [--b 0.02] [--c 0.001] [--quick]

(--quick: a tenth of the default lengths; `measure()` returns the figures as a dict, for
tests/bench_all.py.)

Per case (the packages of python/memscosim/ssp.py, written to a temporary folder; case A with
the identified estimator of build/results/case_a_params_22.9.json when it exists, else the
dissertation's Table 3.3 values, as the note says):
  runner spec      cosim-runner, SPEC §2 ordering, nothing recorded (the loop's own timing, and
                   the process's wall time including unpacking and instantiation)
  runner jacobi    cosim-runner --master jacobi (fmpy.ssp's algorithm)
  runner plant     the same package reduced to drive + plant: what the plant alone costs, so
                   the rest (circuit, estimator, the master) is the difference
  fmpy master      case A: memscosim.case_a.cosim.run, the project's fmpy master; cases B and C:
                   memscosim.fmpy_master.run, the same SPEC ordering on the package (their
                   project masters run trial-specific experiments with no package of their own)
  profile          the package cut after each component in document order (drive; + plant;
                   + circuit; + estimator), run by the runner: microseconds per step that each
                   component adds (what remains of the first is the drive and the master loop)
  fmpy.ssp         fmpy.ssp.simulate_ssp on the package (wall time of the call)
Checks, at the benchmark's length, that runner spec == fmpy master (every case) and runner jacobi ==
fmpy.ssp, bit for bit, on every recorded column; exit status 1 otherwise. The ratios are printed,
not enforced.
"""
import argparse
import copy
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'python'))

from fmpy.ssp import simulation as fmpy_ssp  # noqa: E402
from fmpy.ssp.ssd import read_ssv  # noqa: E402

from memscosim import RESULTS, fmpy_master, runner, ssp  # noqa: E402
from memscosim.case_a import cosim as cc  # noqa: E402

fmpy_ssp.set_value = ssp.fmpy_set_value  # Strings and Boolean literals (memscosim.ssp)


def plant_only(system):
    """The system reduced to drive and plant."""
    return subsystem(system, {'drive', 'plant'}, 'plant')


def subsystem(system, keep, tag):
    """The system reduced to the components `keep` (and the connections between them)."""
    s = copy.deepcopy(system)
    s['name'] = system['name'] + '_' + tag
    s['components'] = [c for c in s['components'] if c[0] in keep]
    s['connections'] = [(a, b) for a, b in s['connections'] if a.split('.')[0] in keep and b.split('.')[0] in keep]
    s['record'] = {k: v for k, v in s['record'].items() if k in keep}
    s['feedthrough'] = [f for f in s['feedthrough'] if f in keep]
    return s


def timed_process(cmd):
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode:
        raise RuntimeError(p.stderr)
    return wall, p.stdout


def same(a, b):
    return np.ascontiguousarray(a, dtype=np.float64).tobytes() == np.ascontiguousarray(b, dtype=np.float64).tobytes()


def bench_case(case, system, tmp, stop):
    path = ssp.write(system, out_dir=tmp)
    h = system['step']
    out = dict(case=case, stop=stop, steps=int(round(stop / h)))
    # runner, nothing recorded: loop timing from the runner, process timing here
    _, s = runner.run(path, stop_time=stop, record=False)
    wall, _ = timed_process([runner.binary(), 'run', path, '--stop-time', repr(stop)])
    out['runner_spec'] = s['throughput']
    out['runner_spec_process'] = stop / wall
    _, s = runner.run(path, stop_time=stop, master='jacobi', record=False)
    out['runner_jacobi'] = s['throughput']
    pl = ssp.write(plant_only(system), out_dir=tmp)
    _, s = runner.run(pl, stop_time=stop, record=False)
    out['runner_plant'] = s['throughput']
    # fmpy.ssp on the package, and the runner's jacobi records to compare with
    ps = read_ssv(path, resource=f'resources/{system["name"]}.ssv')
    t = time.perf_counter()
    ref = fmpy_ssp.simulate_ssp(path, stop_time=stop, step_size=h, parameter_set=ps)
    out['fmpy_ssp'] = stop / (time.perf_counter() - t)
    res, _ = runner.run(path, stop_time=stop, master='jacobi')
    out['ssp_identical'] = len(ref) == len(res['time']) and all(same(res[n], ref[n]) for n in ref.dtype.names)
    # where the time goes: the package cut after each component, microseconds per step added
    names = [c[0] for c in system['components']]
    prof, before = {}, 0.0
    for i, name in enumerate(names):
        cut = ssp.write(subsystem(system, set(names[:i + 1]), f'cut{i + 1}'), out_dir=tmp)
        _, s = runner.run(cut, stop_time=stop, record=False)
        us = h / s['throughput'] * 1e6
        prof[name] = us - before
        before = us
    out['profile_us_per_step'] = prof
    if case != 'a':
        cols, rows, wall = fmpy_master.run(system, path, stop)
        out['fmpy_master'] = stop / wall
        res, _ = runner.run(path, stop_time=stop)
        out['master_identical'] = len(res['time']) == len(rows) and all(
            same(res[c], rows[:, i]) for i, c in enumerate(cols))
    if case == 'a':
        p = ssp.parameters(path)
        sub = {c: {k.split('.', 1)[1]: v for k, v in p.items() if k.startswith(c + '.')}
               for c in ('drive', 'plant', 'sensor', 'estimator')}
        T = sub['plant'].pop('temperature')
        sub['sensor'].pop('temperature')
        # the package's plant has the FMU's default drive (ideal, amp_bandwidth 0); the master's default
        # is the PZT amplifier (case_a.cosim.PLANT_DEFAULTS), so it is given the package's drive
        t = time.perf_counter()
        py = cc.run(stop, cc.sine_drive(sub['drive']['amplitude'], sub['drive']['frequency']), temperature=T,
                    estimator=sub['estimator'], sensor=sub['sensor'], plant=dict(cc.IDEAL_DRIVE, **sub['plant']))
        out['fmpy_master'] = stop / (time.perf_counter() - t)
        res, _ = runner.run(path, stop_time=stop)
        out['master_identical'] = all(same(res[a], py[b]) for a, b in [
            ('plant.theta_y', 'truth_theta'), ('plant.omega_y', 'truth_omega'), ('estimator.theta', 'theta'),
            ('estimator.omega', 'omega'), ('estimator.nis', 'nis'), ('sensor.u_drive', 'u')]) and all(
            same(res[f'sensor.y_{c}'], py['y'][:, i]) for i, c in enumerate(cc.CH))
    return out


#: --quick: simulated seconds per case (a tenth of the defaults)
QUICK = dict(a=0.002, b=0.002, c=0.0001)


def measure(quick=False, a=0.02, b=0.02, c=0.001):
    """Runs every case and returns {'note': which case A estimator, 'cases': {case: its figures}}
    (bench_case's: simulated s per wall s of each master, and whether the records are identical).
    quick: QUICK's lengths instead of a, b, c."""
    stops = dict(QUICK) if quick else dict(a=a, b=b, c=c)
    ident = os.path.join(RESULTS, 'case_a_params_22.9.json')
    with tempfile.TemporaryDirectory() as tmp:
        if os.path.exists(ident):
            sa = ssp.SYSTEMS['a'](params_file=ident)
            note = f'case A estimator: identified ({os.path.relpath(ident, ROOT)})'
        else:
            pf = os.path.join(tmp, 'nominal.json')
            with open(pf, 'w') as fh:
                json.dump(dict(cc.NOMINAL_ESTIMATOR, Q=0.5, R=1e-8), fh)
            sa = ssp.SYSTEMS['a'](params_file=pf)
            note = 'case A estimator: Table 3.3 values (no identification file; run the report first)'
        systems = {'a': sa, 'b': ssp.SYSTEMS['b'](), 'c': ssp.SYSTEMS['c']()}
        cases = {k: bench_case(k, systems[k], tmp, stops[k]) for k in 'abc'}
    return dict(note=note, cases=cases)


def main():
    ap = argparse.ArgumentParser(description='runner vs fmpy throughput')
    ap.add_argument('--a', type=float, default=0.02, help='case A simulated seconds (Ts 1.6 us)')
    ap.add_argument('--b', type=float, default=0.02, help='case B simulated seconds (2 us)')
    ap.add_argument('--c', type=float, default=0.001, help='case C simulated seconds (0.1 us)')
    ap.add_argument('--quick', action='store_true', help=f'short runs: {QUICK} simulated seconds')
    a = ap.parse_args()
    res = measure(a.quick, a.a, a.b, a.c)
    note, rows = res['note'], list(res['cases'].values())
    print(note)
    print('simulated seconds per wall second (higher is faster); ratios against fmpy in the same run')
    hdr = f'{"case":<5}{"steps":>7}{"runner":>11}{"(process)":>11}{"jacobi":>11}{"plant only":>11}' \
          f'{"fmpy master":>12}{"fmpy.ssp":>11}{"vs master":>10}{"vs ssp":>9}  identical'
    print(hdr)
    ok = True
    for r in rows:
        fm = r.get('fmpy_master')
        vs_master = f'{r["runner_spec"] / fm:>9.1f}x' if fm else f'{"-":>10}'
        ident_s = ('spec==master ' + ('yes' if r['master_identical'] else 'NO') + ', ' if 'master_identical' in r else '') \
            + 'jacobi==fmpy.ssp ' + ('yes' if r['ssp_identical'] else 'NO')
        ok &= r['ssp_identical'] and r.get('master_identical', True)
        print(f'{r["case"]:<5}{r["steps"]:>7}{r["runner_spec"]:>11.4f}{r["runner_spec_process"]:>11.4f}'
              f'{r["runner_jacobi"]:>11.4f}{r["runner_plant"]:>11.4f}'
              f'{(f"{fm:.4f}" if fm else "-"):>12}{r["fmpy_ssp"]:>11.4f}{vs_master}'
              f'{r["runner_jacobi"] / r["fmpy_ssp"]:>8.1f}x  {ident_s}')
    print('runner = the stepping loop only; (process) = the whole cosim-runner process incl. unpacking and '
          'instantiation; plant only = drive + plant through the runner; vs ssp = runner jacobi / fmpy.ssp')
    print('where the runner\'s time goes (microseconds per communication step each component adds; the first '
          'holds the master loop):')
    for r in rows:
        print(f'  case {r["case"]}: ' + ', '.join(f'{k} {v:.3f}' for k, v in r['profile_us_per_step'].items()))
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
