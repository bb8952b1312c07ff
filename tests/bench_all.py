"""One benchmark entry point (issue 17): runs every benchmark in one process and writes one JSON
object; writes README.md's performance table from such a file. Not a test (pytest does not
collect this file; tests/test_bench_all.py runs it with --quick).

    source build/env.sh
    python tests/bench_all.py --json build/bench.json              # every benchmark, about 1 min
    python tests/bench_all.py --quick --json /tmp/bench_quick.json  # short durations, about 20 s
    python tests/bench_all.py --markdown build/bench.json          # README.md's table from the file
    python tests/bench_all.py --json build/bench.json --markdown   # run, then the table
    python tests/bench_all.py --json F --sweeps                    # also the Dask sweep (minutes)

In one run, each ratio's two sides measured side by side:
  tests/bench_stage_ekf.py   StageEkf::step (Rust bench binary) vs filterpy, 1 and 4 channels,
                             pseudo-linear and full Jacobian, Joseph and information form
  tests/bench_scanner.py     the case C EKF and UKF (bare step and ScannerFilter::step) vs filterpy
  tests/bench_threshold.py   the case B streaming DOG detector, EKF step and HybridEkf::step vs filterpy
  plant-tool bench --at      each plant FMU's simulated s per wall s at its case's communication
                             step (piezo_stage: case A's, scanner_ch4: case B's, scanner_ch5:
                             1e-7 s), on the plant's own MJCF timestep (none is forced)
  cargo bench ... fmi_overhead   the FMI layer beside the bare library calls
  tests/bench_runner.py      the Rust co-simulation runner vs fmpy.ssp and the fmpy master per case
  tests/bench_sweeps.py      (with --sweeps only) the Dask sweep serially, on 1 and 2 workers

The JSON: the keys of REQUIRED (plant_rtf, runner_vs_fmpy_ssp and runner_vs_fmpy_master are
objects by plant / case), more figures of each benchmark, `ratios` (every ratio with both
sides' raw figures), `checks` (each benchmark's same-result checks), `goals` (timing goals a
benchmark reports, never failing the run), `details` (each benchmark's
full figures), `errors`, `date`, `git_commit`, `machine` (cores, CPU, load average before and
after), `wall_s` per benchmark. Exit status 2 if a benchmark failed to run, 1 if a check failed.
The speed goals are reported, never asserted.
"""
import argparse
import datetime
import json
import math
import os
import platform
import re
import shlex
import subprocess
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))
sys.path.insert(0, str(ROOT / 'python'))

README = ROOT / 'README.md'
BEGIN = '<!-- bench_all table begin (python tests/bench_all.py --markdown FILE writes it) -->'
END = '<!-- bench_all table end -->'

#: the keys every run writes (dotted: an entry of an object)
REQUIRED = ['stage_ekf_default_ratio_4ch', 'stage_ekf_default_ns_4ch', 'scanner_ekf_step_ns', 'scanner_ukf_step_ns',
            'threshold_hybrid_step_ns', 'dog_ns_per_sample', 'plant_rtf.piezo_stage', 'plant_rtf.scanner_ch4',
            'plant_rtf.scanner_ch5', 'runner_vs_fmpy_ssp.a', 'runner_vs_fmpy_ssp.b', 'runner_vs_fmpy_ssp.c',
            'runner_vs_fmpy_master.a', 'runner_vs_fmpy_master.b', 'runner_vs_fmpy_master.c',
            'plant_speedup_vs_euler.piezo_stage', 'plant_speedup_vs_euler.scanner_ch4',
            'plant_speedup_vs_euler.scanner_ch5']

#: the keys only a run with --sweeps writes (README's table may name them, a quick run lacks them)
OPTIONAL = {'sweep_speedup_2_vs_1'}

#: keys whose values are differences of two timings, which noise can make zero or negative
SIGNED_PREFIXES = ('runner_profile_us.',)

#: plant-tool bench --at: communication steps per plant run, and rounds (best is reported)
PLANT_STEPS = dict(full=(20000, 5), quick=(1000, 3))


def lookup(j, key):
    """j['a']['b'] for key 'a.b'; KeyError if absent."""
    for part in key.split('.'):
        j = j[part]
    return j


def good(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def ratio(out, key, value, num, num_value, den, den_value):
    """Records a ratio num/den with both sides' raw figures."""
    out['ratios'][key] = dict(value=value, numerator=dict(what=num, value=num_value),
                              denominator=dict(what=den, value=den_value))


def put_ratio(out, key, num, num_value, den, den_value):
    """Writes out[key] = num_value / den_value and records it as a ratio with both sides."""
    out[key] = num_value / den_value
    ratio(out, key, out[key], num, num_value, den, den_value)


# ---- the benchmarks ------------------------------------------------------------------------

def stage_ekf(out, quick):
    import bench_stage_ekf
    r = bench_stage_ekf.measure(quick)
    rows = {(x['channels'], x['jacobian'], x['form']): x for x in r['rows']}
    # the StageEstimator FMU's default: pseudo-linear, information form, the fitted table
    # (`default=yes` in the bench's RESULT line); 'joseph' the update it replaced as the default
    default = next((k[1], k[2]) for k, x in rows.items() if x['default'])
    assert default == ('pseudo', 'info'), f'the bench marks {default} as the default; bench_all names it'
    names = {'default': ('pseudo', 'info'), 'joseph': ('pseudo', 'joseph'), 'full': ('full', 'joseph'),
             'full_info': ('full', 'info')}
    for name, (jac, form) in names.items():
        for m in (1, 4):
            x = rows[(m, jac, form)]
            out[f'stage_ekf_{name}_ns_{m}ch'] = x['rust_ns']
            out[f'stage_ekf_{name}_ratio_{m}ch'] = x['ratio']
            ratio(out, f'stage_ekf_{name}_ratio_{m}ch', x['ratio'],
                  f'filterpy ExtendedKalmanFilter update+predict, ns per step ({jac}, {m} ch)', x['filterpy_ns'],
                  f'Rust StageEkf::step, ns per step ({jac} Jacobian, {form} update, {m} ch)', x['rust_ns'])
    out['stage_ekf_linearisation_ns_4ch'] = rows[(4, 'pseudo', 'info')]['rust_linearisation_ns']
    # the path the default replaced (Joseph form, the series bank), timed in the same run
    old = rows[(4, 'pseudo', 'joseph')]
    out['stage_ekf_replaced_ns_4ch'] = old['series_ns']
    put_ratio(out, 'stage_ekf_default_speedup_4ch',
              'Rust StageEkf::step, the replaced default (Joseph form, series bank), ns per step (4 ch)',
              old['series_ns'], 'Rust StageEkf::step, the default (information form, fitted table), ns per step (4 ch)',
              out['stage_ekf_default_ns_4ch'])
    out['checks']['stage_ekf_same_estimates'] = r['same_estimates']
    out['details']['stage_ekf'] = {k: v for k, v in r.items() if k != 'rust_out'}


def scanner(out, quick):
    import bench_scanner
    r = bench_scanner.measure(quick, log=lambda *a: None)
    for f in ('EKF', 'UKF'):
        x, low = r[f], f.lower()
        out[f'scanner_{low}_step_ns'] = x['step_ns']
        out[f'scanner_{low}_core_ns'] = x['core_ns']
        # the general step the fast path stands in for, and the SSE2 build (same run)
        out[f'scanner_{low}_general_step_ns'] = x['general_step_ns']
        out[f'scanner_{low}_sse2_step_ns'] = x['sse2_step_ns']
        put_ratio(out, f'scanner_{low}_fast_path_speedup',
                  'ScannerFilter::step by the general step (the reference paths), ns per sample', x['general_step_ns'],
                  'ScannerFilter::step (fast path, the build for this processor), ns per sample', x['step_ns'])
        out[f'scanner_{low}_ratio'] = x['ratio_core']
        out[f'scanner_{low}_step_ratio'] = x['ratio_step']
        ratio(out, f'scanner_{low}_ratio', x['ratio_core'], f'filterpy {f} predict+update, ns per step', x['filterpy_ns'],
              f'Rust ScannerModel::{low}_step (the same work), ns per step', x['core_ns'])
        ratio(out, f'scanner_{low}_step_ratio', x['ratio_step'], f'filterpy {f} predict+update, ns per step',
              x['filterpy_ns'], 'Rust ScannerFilter::step (all the FMU does per sample), ns per sample', x['step_ns'])
        out['checks'][f'scanner_{low}_same_estimates'] = x['agree']
    out['scanner_predict_ahead_us'] = r['EKF']['ahead_us']
    out['details']['scanner'] = {k: v for k, v in r.items() if k != 'rust_out'}


def threshold(out, quick):
    import bench_threshold
    r = bench_threshold.measure(quick)
    hyb = {(h['w'], h['hybrid']): h for h in r['hybrid']}
    dog = {(g['sigma'], g['w']): g for g in r['dog']}
    # the ThresholdEstimator FMU's defaults: dog_width 400, dog_sigma 15, hybrid true
    h = hyb[(400, True)]
    out['threshold_hybrid_step_ns'] = h['ns_per_step']
    out['threshold_hybrid_ratio'] = h['ratio']
    ratio(out, 'threshold_hybrid_ratio', h['ratio'], 'filterpy ExtendedKalmanFilter update+predict, ns per step',
          r['filterpy_ns'], 'Rust HybridEkf::step (w 400, late fusion), ns per step', h['ns_per_step'])
    # the general step the fast path stands in for, and the baseline build (same run)
    out['threshold_hybrid_general_step_ns'] = r['hybrid_general_ns']
    out['threshold_hybrid_baseline_step_ns'] = r['hybrid_baseline_ns']
    put_ratio(out, 'threshold_hybrid_fast_path_speedup',
              'HybridEkf::step by the general step (w 400, late fusion), ns per step', r['hybrid_general_ns'],
              'HybridEkf::step (fast path, the build for this processor), ns per step', h['ns_per_step'])
    out['threshold_ekf_general_step_ns'] = r['ekf_general_ns']
    out['threshold_plain_step_ns'] = hyb[(400, False)]['ns_per_step']
    out['threshold_ekf_step_ns'] = r['ekf_step_ns']
    out['threshold_ekf_ratio'] = r['ratio']
    ratio(out, 'threshold_ekf_ratio', r['ratio'], 'filterpy ExtendedKalmanFilter update+predict, ns per step',
          r['filterpy_ns'], 'Rust ThresholdModel::step (update + predict), ns per step', r['ekf_step_ns'])
    g = dog[(15.0, 400)]
    out['dog_ns_per_sample'] = g['ns_per_sample']
    out['dog_direct_ns_per_sample'] = g['direct_ns_per_sample']
    put_ratio(out, 'dog_direct_over_streaming',
              'direct convolution of the offline DOG (w 400, sigma 15), ns per sample', g['direct_ns_per_sample'],
              'streaming DOG detector (w 400, sigma 15), ns per sample', g['ns_per_sample'])
    out['dog_ns_per_sample_w4000'] = dog[(15.0, 4000)]['ns_per_sample']
    out['dog_flatness_max_over_min'] = max(f['max_over_min'] for f in r['flatness'])
    out['checks']['threshold_same_estimates'] = r['same_estimates']
    # a timing (max/min <= 1.5 between widths of the same boxes): a goal, reported, not a check
    out['goals']['threshold_dog_flat_in_w'] = not any('grows with w' in p for p in r['problems'])
    out['details']['threshold'] = {k: v for k, v in r.items() if k != 'rust_out'}


def mjcf_timestep(device):
    """The <option timestep> of mjcf/<device>/<device>.xml (for the record; the plant reads it)."""
    m = re.search(r'<option[^>]*\btimestep="([^"]+)"', (ROOT / 'mjcf' / device / f'{device}.xml').read_text())
    return float(m.group(1)) if m else None


def plants(out, quick):
    from memscosim import ssp
    from memscosim.case_a import cosim as ca
    from memscosim.case_b import cosim as cb
    steps = {'piezo_stage': ca.TS, 'scanner_ch4': cb.TS, 'scanner_ch5': ssp.SYSTEMS['c']()['step']}
    b = subprocess.run(['cargo', 'build', '--release', '-q', '-p', 'plant-models', '--bin', 'plant-tool'], cwd=ROOT,
                       capture_output=True, text=True)
    if b.returncode:
        raise RuntimeError(f'cargo build plant-tool failed:\n{b.stderr[-3000:]}')
    n, rounds = PLANT_STEPS['quick' if quick else 'full']
    out['plant_rtf'], out['plant_speedup_vs_euler'], detail = {}, {}, {}
    for plant, h in steps.items():
        cmd = [str(ROOT / 'target' / 'release' / 'plant-tool'), 'bench', '--at', f'{plant}={h!r}', repr(n * h), str(rounds)]
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if p.returncode:
            raise RuntimeError(f'{" ".join(cmd)} failed:\n{p.stdout}{p.stderr}')
        kv = next(dict(re.findall(r'(\w+)=(\S+)', line)) for line in p.stdout.splitlines() if line.startswith('RESULT '))
        out['plant_rtf'][plant] = float(kv['sim_per_wall'])
        # the path the RK4 MJCFs replaced, timed in alternate rounds of the same command
        out['plant_speedup_vs_euler'][plant] = float(kv['speedup'])
        ratio(out, f'plant_speedup_vs_euler.{plant}', float(kv['speedup']),
              f'{plant} at its MJCF timestep (RK4), simulated s per wall s', float(kv['sim_per_wall']),
              f'{plant} on semi-implicit Euler at {kv["euler_timestep"]} s (the replaced MJCF), simulated s per wall s',
              float(kv['euler_sim_per_wall']))
        detail[plant] = dict(h=float(kv['h']), mjcf_timestep=mjcf_timestep(plant), timestep_param=float(kv['timestep_param']),
                             simulated_s=float(kv['simulated_s']), rounds=int(kv['rounds']),
                             best_wall_s=float(kv['best_wall_s']), sim_per_wall=float(kv['sim_per_wall']),
                             sim_per_wall_median=float(kv['sim_per_wall_median']))
    out['details']['plant_rtf'] = detail


def fmi_overhead(out, quick):
    cmd = ['cargo', 'bench', '-q', '-p', 'fmu-estimator', '--bench', 'fmi_overhead']
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(f'{" ".join(cmd)} failed:\n{p.stdout}{p.stderr}')
    rows, section = [], None
    for line in p.stdout.splitlines():
        if not line.startswith(' '):
            section = line.split(',')[0].split(' chain')[0].strip()
            continue
        m = re.match(r'\s+(.*?):\s+([\d.]+) (ns/sample|simulated s per wall s)', line)
        if m:
            rows.append(dict(section=section, what=m.group(1).strip(), value=float(m.group(2)), unit=m.group(3)))
    out['details']['fmi_overhead'] = rows

    def find(section, start):
        return next(r['value'] for r in rows if r['section'] == section and r['what'].startswith(start))

    for name, section in (('comb_sensor', 'CombSensor (Gaussian)'), ('parallel_plate', 'ParallelPlateSensor')):
        fmi, bare = find(section, 'through the FMI layer'), find(section, 'bare library call')
        out[f'fmi_{name}_ns'] = fmi
        put_ratio(out, f'fmi_{name}_over_bare', f'{section} through the FMI layer, ns per sample', fmi,
                  f'{section}, the bare library call, ns per sample', bare)


def runner(out, quick):
    import bench_runner
    r = bench_runner.measure(quick)
    out['runner_vs_fmpy_ssp'], out['runner_vs_fmpy_master'], out['runner_rtf'] = {}, {}, {}
    out['runner_profile_us'] = {}
    for case, x in r['cases'].items():
        out['runner_rtf'][case] = x['runner_spec']
        for comp, us in x['profile_us_per_step'].items():
            out['runner_profile_us'][f'{case}_{comp}'] = us
        v = x['runner_jacobi'] / x['fmpy_ssp']
        out['runner_vs_fmpy_ssp'][case] = v
        ratio(out, f'runner_vs_fmpy_ssp.{case}', v, f'cosim-runner --master jacobi, simulated s per wall s (case {case})',
              x['runner_jacobi'], f'fmpy.ssp.simulate_ssp, simulated s per wall s (case {case})', x['fmpy_ssp'])
        out['checks'][f'runner_jacobi_equals_fmpy_ssp_{case}'] = x['ssp_identical']
        if 'fmpy_master' in x:
            v = x['runner_spec'] / x['fmpy_master']
            out['runner_vs_fmpy_master'][case] = v
            ratio(out, f'runner_vs_fmpy_master.{case}', v, f'cosim-runner (SPEC order), simulated s per wall s (case {case})',
                  x['runner_spec'], f'the project\'s fmpy master, simulated s per wall s (case {case})', x['fmpy_master'])
            out['checks'][f'runner_equals_fmpy_master_{case}'] = x['master_identical']
    out['details']['runner'] = r


def sweeps(out, quick):
    import bench_sweeps
    r = bench_sweeps.measure(1 if quick else 2)
    out['sweep_speedup_2_vs_1'] = r['speedup_2_vs_1']
    ratio(out, 'sweep_speedup_2_vs_1', r['speedup_2_vs_1'], 'wall s of the sweep on 1 local Dask worker',
          r['wall_s']['1 worker'], 'wall s on 2 local Dask workers', r['wall_s']['2 workers'])
    out['checks'].update({f'sweep_{k.replace(" ", "_")}_equals_serial': v for k, v in r['identical'].items()
                          if k != 'serial'})
    out['details']['sweeps'] = r


BENCHES = [('stage_ekf', stage_ekf), ('scanner', scanner), ('threshold', threshold), ('plant_rtf', plants),
           ('fmi_overhead', fmi_overhead), ('runner', runner), ('sweeps', sweeps)]


def machine():
    cpu = platform.processor()
    try:
        cpu = next(line.split(':', 1)[1].strip() for line in open('/proc/cpuinfo') if line.startswith('model name'))
    except (OSError, StopIteration):
        pass
    return dict(cores=os.cpu_count(), cpu=cpu, platform=platform.platform(), python=platform.python_version(),
                loadavg_start=list(os.getloadavg()))


def git_commit():
    def git(*a):
        return subprocess.run(['git', *a], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    return dict(commit=git('rev-parse', 'HEAD'), branch=git('rev-parse', '--abbrev-ref', 'HEAD'),
                dirty=bool(git('status', '--porcelain', '--untracked-files=no')))


def run_all(quick=False, with_sweeps=False, note=None, log=print):
    out = dict(date=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'), git=git_commit(),
               machine=machine(), quick=quick, note=note, command=shlex.join(['python', 'tests/bench_all.py'] + sys.argv[1:]),
               ratios={}, checks={}, goals={}, details={}, errors={}, wall_s={})
    out['git_commit'] = out['git']['commit']
    for name, fn in BENCHES:
        if name == 'sweeps' and not with_sweeps:
            continue
        log(f'bench_all: {name} ...', flush=True)
        t0 = time.perf_counter()
        try:
            fn(out, quick)
        except (Exception, SystemExit) as e:  # the others still run; the run exits with status 2
            out['errors'][name] = f'{type(e).__name__}: {e}\n{traceback.format_exc()[-2000:]}'
            log(f'bench_all: {name} failed: {e}', flush=True)
        out['wall_s'][name] = time.perf_counter() - t0
        log(f'bench_all: {name} done in {out["wall_s"][name]:.1f} s', flush=True)
    out['machine']['loadavg_end'] = list(os.getloadavg())
    out['goals'].update(goals(out))
    return out


def goals(j):
    """{'key >= x' or 'key < x': met} of GOALS for the keys the run j has."""
    out = {}
    for key, (op, x) in GOALS:
        v = _get(j, key)
        if v is not None:
            out[f'{key} {op} {x:g}'] = bool(v >= x if op == '>=' else v < x)
    return out


#: issue 17's speed goals (reported in `goals`, never enforced): the stage filter >= 1000x
#: filterpy, the scanner filters' full step < 60 ns and the hybrid step < 80 ns (real time at
#: 10 MHz with margin), every plant >= 10x the path it replaced and scanner_ch5 >= 0.2 simulated s
#: per wall s, the runner >= 30x fmpy.ssp and >= 10x the fmpy master on every case
GOALS = [('stage_ekf_default_ratio_4ch', ('>=', 1000)), ('scanner_ekf_step_ns', ('<', 60)),
         ('scanner_ukf_step_ns', ('<', 60)), ('threshold_hybrid_step_ns', ('<', 80)),
         ('plant_speedup_vs_euler.piezo_stage', ('>=', 10)), ('plant_speedup_vs_euler.scanner_ch4', ('>=', 10)),
         ('plant_speedup_vs_euler.scanner_ch5', ('>=', 10)), ('plant_rtf.scanner_ch5', ('>=', 0.2)),
         ('runner_vs_fmpy_ssp.a', ('>=', 30)), ('runner_vs_fmpy_ssp.b', ('>=', 30)), ('runner_vs_fmpy_ssp.c', ('>=', 30)),
         ('runner_vs_fmpy_master.a', ('>=', 10)), ('runner_vs_fmpy_master.b', ('>=', 10)),
         ('runner_vs_fmpy_master.c', ('>=', 10))]


# ---- README table --------------------------------------------------------------------------

def _n(x):
    return f'{x:.3g}' if x < 1000 else f'{x:.0f}'


#: (key, unit, what); the rows of README.md's table, in order (by-case keys: those of the run)
ROWS = [
    ('stage_ekf_default_ns_4ch', 'ns', 'case A StageEkf::step, 4 channels, the FMU\'s default (pseudo-linear, '
     'information form, fitted C\' table)'),
    ('stage_ekf_replaced_ns_4ch', 'ns', 'the default it replaced (pseudo-linear, Joseph form, series bank), same run'),
    ('stage_ekf_default_speedup_4ch', 'x', 'the replaced default / the default, 4 channels'),
    ('stage_ekf_default_ratio_4ch', 'x', 'filterpy EKF / StageEkf::step, 4 channels, default'),
    ('stage_ekf_default_ns_1ch', 'ns', 'StageEkf::step, 1 channel, default'),
    ('stage_ekf_default_ratio_1ch', 'x', 'filterpy / StageEkf::step, 1 channel, default'),
    ('stage_ekf_joseph_ns_4ch', 'ns', 'StageEkf::step, 4 channels, Joseph-form update (fitted table)'),
    ('stage_ekf_joseph_ratio_4ch', 'x', 'filterpy / StageEkf::step, 4 channels, Joseph form'),
    ('stage_ekf_full_ns_4ch', 'ns', 'StageEkf::step, 4 channels, full Jacobian (Joseph)'),
    ('stage_ekf_linearisation_ns_4ch', 'ns', 'of which the sensor linearisation (C\' of 4 channels from the fitted table)'),
    ('scanner_ekf_step_ns', 'ns', 'case C ScannerFilter::step, EKF (all the FMU does per sample)'),
    ('scanner_ukf_step_ns', 'ns', 'case C ScannerFilter::step, UKF'),
    ('scanner_ekf_general_step_ns', 'ns', 'EKF: the general step the fast path stands in for (reference paths), same run'),
    ('scanner_ukf_general_step_ns', 'ns', 'UKF: the general step, same run'),
    ('scanner_ekf_sse2_step_ns', 'ns', 'EKF: ScannerFilter::step in the SSE2 build (no AVX2/FMA), same run'),
    ('scanner_ukf_sse2_step_ns', 'ns', 'UKF: the SSE2 build, same run'),
    ('scanner_ekf_ratio', 'x', 'filterpy EKF / ScannerModel::ekf_step (the same work)'),
    ('scanner_ukf_ratio', 'x', 'filterpy UKF / ScannerModel::ukf_step'),
    ('threshold_hybrid_step_ns', 'ns', 'case B HybridEkf::step, the FMU\'s default (w 400, sigma 15, late fusion)'),
    ('threshold_hybrid_general_step_ns', 'ns', 'the same by the general step the fast path stands in for, same run'),
    ('threshold_hybrid_baseline_step_ns', 'ns', 'the same in the baseline build (no AVX2/FMA), same run'),
    ('threshold_hybrid_ratio', 'x', 'filterpy EKF / HybridEkf::step (default)'),
    ('threshold_ekf_step_ns', 'ns', 'case B bare EKF step (update + predict)'),
    ('threshold_ekf_general_step_ns', 'ns', 'the bare step by the general step (Table 4.1 as written), same run'),
    ('threshold_ekf_ratio', 'x', 'filterpy EKF / the bare EKF step'),
    ('dog_ns_per_sample', 'ns', 'streaming DOG detector, w 400, sigma 15, per sample'),
    ('dog_direct_over_streaming', 'x', 'direct convolution of the offline DOG / streaming, w 400'),
    ('fmi_parallel_plate_over_bare', 'x', 'ParallelPlateSensor through the FMI layer / the bare library call'),
    ('plant_rtf.piezo_stage', 'sim s/s', 'PiezoStagePlant at case A\'s communication step'),
    ('plant_rtf.scanner_ch4', 'sim s/s', 'MicroScannerPlant scanner_ch4 at case B\'s communication step'),
    ('plant_rtf.scanner_ch5', 'sim s/s', 'MicroScannerPlant scanner_ch5 at 1e-7 s (case C)'),
    ('runner_vs_fmpy_ssp.*', 'x', 'cosim-runner --master jacobi / fmpy.ssp on the same SSP package'),
    ('runner_vs_fmpy_master.*', 'x', 'cosim-runner (SPEC order) / the fmpy master (case A: case_a.cosim.run; B, C: '
     'memscosim.fmpy_master, the same ordering on the package), bit-identical records'),
    ('plant_speedup_vs_euler.*', 'x', 'the plant at its MJCF timestep (RK4) / on the replaced MJCF (semi-implicit '
     'Euler at 1/10 of the estimator\'s step), same communication step'),
    ('runner_profile_us.*', 'us', 'microseconds per communication step this component adds in the runner (the '
     'package cut after it; the drive row holds the master loop)'),
    ('sweep_speedup_2_vs_1', 'x', 'the Dask sweep on 2 local workers / on 1 (only with --sweeps)'),
]


def table_rows(j):
    """[(key, value, what, both sides)] of the run j: ROWS with the by-case keys expanded; rows
    whose key the run lacks are left out (sweep_speedup_2_vs_1 without --sweeps)."""
    rows = []
    for key, unit, what in ROWS:
        if key.endswith('.*'):
            obj = key[:-2]
            keys = [f'{obj}.{c}' for c in j.get(obj, {})]
        else:
            keys = [key]
        for k in keys:
            try:
                v = lookup(j, k)
            except KeyError:
                continue
            label = what
            if k.startswith('plant_rtf.'):
                d = j['details']['plant_rtf'][k.split('.')[1]]
                label = f'{what}, h = {d["h"]:g} s, MJCF timestep {d["mjcf_timestep"]:g} s'
            elif k.startswith('runner_profile_us.'):
                case, comp = k.split('.')[1].split('_', 1)
                label = f'case {case.upper()}, {comp}: {what}'
            elif k.startswith('plant_speedup_vs_euler.'):
                label = f'{k.split(".")[1]}: {what}'
            elif key.endswith('.*'):
                label = f'{what}, case {k.split(".")[1].upper()}'
            r = j['ratios'].get(k)
            sides = (f'{_n(r["numerator"]["value"])} / {_n(r["denominator"]["value"])}' if r else '')
            value = f'{_n(v)}x' if unit == 'x' else f'{_n(v)} {unit}'
            rows.append((k, value, label, sides))
    return rows


def markdown(j):
    m = j['machine']
    lines = [
        f'Written by `python tests/bench_all.py --markdown FILE` from the run `{j["command"]}` of {j["date"]} '
        f'(commit `{j["git_commit"][:10]}`{", uncommitted changes" if j["git"]["dirty"] else ""}'
        f'{", --quick: short durations" if j["quick"] else ""}) on {m["cores"]} cores ({m["cpu"]}), load average '
        f'{m["loadavg_start"][0]:.2f} at the start, {m["loadavg_end"][0]:.2f} at the end'
        f'{"; " + j["note"] if j.get("note") else ""}. Every ratio\'s two sides were measured in that run (the last column: ns, or simulated s per '
        'wall s); the speed goals are reported, '
        'not asserted.',
        '',
        '| key | value | what | ratio: numerator / denominator |',
        '|---|---|---|---|',
    ]
    lines += [f'| `{k}` | {v} | {w} | {s} |' for k, v, w, s in table_rows(j)]
    met = dict(goals(j), **j.get('goals', {}))
    if met:
        lines += ['', 'Goals (reported, not enforced): ' + '; '.join(
            f'`{k}` {"met" if ok else "not met"}' for k, ok in met.items()) + '.']
    failed = [k for k, ok in j['checks'].items() if not ok]
    if failed or j['errors']:
        lines += ['', 'In that run ' + '; '.join(
            ([f'these checks failed: {", ".join(failed)}'] if failed else [])
            + ([f'these benchmarks did not run: {", ".join(j["errors"])}'] if j['errors'] else [])) + '.']
    return '\n'.join(lines)


def readme_keys(text):
    """The keys named by the rows of the table between the markers of README.md's text."""
    body = text.split(BEGIN, 1)[1].split(END, 1)[0]
    return [m.group(1) for m in re.finditer(r'^\| `([^`]+)` \|', body, re.M)]


def write_readme(j, path=README):
    text = Path(path).read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f'{path} has no table markers ({BEGIN} ... {END})')
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    Path(path).write_text(f'{head}{BEGIN}\n{markdown(j)}\n{END}{tail}')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--json', metavar='FILE', help='run every benchmark and write the JSON object to FILE')
    ap.add_argument('--quick', action='store_true', help='short durations (seconds per benchmark)')
    ap.add_argument('--sweeps', action='store_true', help='also the Dask sweep (tests/bench_sweeps.py, minutes)')
    ap.add_argument('--note', help='a remark stored in the JSON and shown under the table (e.g. a shared machine)')
    ap.add_argument('--markdown', nargs='?', const='', metavar='FILE',
                    help='write README.md\'s performance table from FILE (default: the --json file of this run)')
    ap.add_argument('--readme', default=str(README), help='the README to write the table into (default README.md)')
    a = ap.parse_args()
    if not a.json and not a.markdown:
        ap.error('give --json FILE (run) and/or --markdown [FILE] (table)')
    status = 0
    if a.json:
        j = run_all(a.quick, a.sweeps, a.note, log=lambda *x, **k: print(*x, file=sys.stderr, **k))
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(j, indent=1, default=float) + '\n')
        missing = [k for k in REQUIRED if not good(_get(j, k))]
        failed = [k for k, ok in j['checks'].items() if not ok]
        print(json.dumps({k: v for k, v in j.items() if k not in ('details', 'ratios')}, indent=1, default=float))
        print(f'wrote {a.json}', file=sys.stderr)
        if failed:
            print(f'bench_all: checks failed: {", ".join(failed)}', file=sys.stderr)
            status = 1
        if j['errors'] or missing:
            print(f'bench_all: did not run: {", ".join(j["errors"])}; missing or not positive: {", ".join(missing)}',
                  file=sys.stderr)
            status = 2
    if a.markdown is not None:
        src = a.markdown or a.json
        if not src:
            ap.error('--markdown needs a FILE without --json')
        write_readme(json.loads(Path(src).read_text()), a.readme)
        print(f'wrote the table of {src} into {a.readme}', file=sys.stderr)
    return status


def _get(j, key):
    try:
        return lookup(j, key)
    except KeyError:
        return None


if __name__ == '__main__':
    sys.exit(main())
