"""A case's estimator FMU over a recorded input file (issue 16 item 3):

    ./run estimate {a,b,c} --params FILE.json --data IN.csv --out OUT.csv
    python -m memscosim estimate ...

`--params` is what `./run identify` writes (its `parameters` are set on the estimator FMU; its
`estimator` must be the case's). `--data` is a CSV in the record format of `memscosim.records`:
a header of `name [unit]` cells, the first `t [s]`, then one row per sample; it holds each of the
estimator's inputs by name in the unit the FMU declares (case a: u_drive [V], y_1A..y_2B [V];
b: v_drive [V], y_cap [V]; c: v_drive [V], y_cap [V] and, optionally, theta_ref [rad]), sampled
at the estimator's sample period Ts (one FMU step per row, from the file's first time).

OUT.csv holds one row per input row: `t [s]` = t_k + Ts (the estimator's outputs after the step
from t_k describe t_{k+1}: the a-priori estimate, see each FMU's documentation), then every
output of the FMU (estimates, covariances, NIS, the latest crossing or period). The estimators'
events — a threshold crossing (case b), a finished period of the estimate or the reference
(case c) — are also written one row each to `OUT.<counter>.csv` (e.g. OUT.threshold_count.csv):
the time of the row that counted it and the event's outputs. A long file shows a progress bar on
stderr. Bad input (a missing, misnamed or wrongly-united column, time that does not increase or
is not at Ts, a NaN cell, a parameter the FMU does not declare or refuses) is a ToolError naming
the file and the column or parameter, and nothing is written.
"""
import json
import math
import os

import numpy as np

from . import fmu_path
from .progress import Progress
from .records import RecordError, check_samples, read_csv

#: per case: the estimator FMU, its inputs that a file may leave out (then held at 0), and its
#: event counters with the outputs that describe each event
CASES = {
    'a': dict(estimator='StageEstimator', optional=(), events={}),
    'b': dict(estimator='ThresholdEstimator', optional=(),
              events={'threshold_count': ('threshold_time', 'threshold_angle')}),
    'c': dict(estimator='ScannerEstimator', optional=('theta_ref',),
              events={'period_count': ('period_t_peak', 'amplitude_deg', 'phase_deg'),
                      'ref_period_count': ('ref_period_t_peak', 'ref_amplitude_deg', 'ref_phase_deg')}),
}
#: records of at least this many samples show a progress bar
PROGRESS_MIN = 100_000


class EstimateError(ValueError):
    """Bad parameters or data for `estimate`: the message names the file and what is wrong."""


def _unit(v):
    u = getattr(v, 'unit', None)
    if u is None and getattr(v, 'declaredType', None) is not None:
        u = getattr(v.declaredType, 'unit', None)
    return u or ''


def read_params(path, case):
    """The estimator parameters of an `identify` file, checked against the case's FMU."""
    from fmpy import read_model_description
    want = CASES[case]['estimator']
    try:
        with open(path) as fh:
            doc = json.load(fh)
    except FileNotFoundError:
        raise EstimateError(f'--params {path}: no such file (./run identify {case} writes one)') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise EstimateError(f'--params {path}: not JSON: {e}') from None
    if not isinstance(doc, dict) or not isinstance(doc.get('parameters'), dict):
        raise EstimateError(f'--params {path}: no "parameters" object (the file ./run identify writes)')
    if doc.get('estimator', want) != want:
        raise EstimateError(f'--params {path}: parameters of {doc["estimator"]}, case {case} runs {want}')
    md = read_model_description(fmu_path(want))
    by = {v.name: v for v in md.modelVariables}
    out = {}
    for name, value in doc['parameters'].items():
        v = by.get(name)
        if v is None or v.causality != 'parameter':
            raise EstimateError(f'--params {path}: {want} has no parameter {name!r}')
        ok = (isinstance(value, bool) if v.type == 'Boolean' else
              isinstance(value, int) and not isinstance(value, bool) if v.type == 'Integer' else
              isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) if v.type == 'Real' else
              isinstance(value, str))
        if not ok:
            raise EstimateError(f'--params {path}: {name} = {value!r} is not a valid {v.type}')
        out[name] = value
    return out, md


def read_data(path, md, case, ts):
    """The input columns of the data file as {name: samples} and the time column, checked."""
    fname = os.path.basename(path)
    if not os.path.isfile(path):
        raise EstimateError(f'--data {path}: no such file')
    try:
        cols, data = read_csv(path, fname)
        if not cols or cols[0] != ('t', 's'):
            first = f'{cols[0][0]} [{cols[0][1]}]' if cols else 'nothing'
            raise RecordError(f'{fname}: the first column is {first}; it must be t [s]')
        check_samples(fname, [c for c, _ in cols], data, 1.0 / ts, said='the estimator samples at 1/Ts =')
    except RecordError as e:
        raise EstimateError(str(e)) from None
    have = dict(cols[1:])
    idx = {c: i for i, (c, _) in enumerate(cols)}
    inputs = {}
    for v in md.modelVariables:
        if v.causality != 'input':
            continue
        if v.name not in have:
            if v.name in CASES[case]['optional']:
                continue
            raise EstimateError(f'{fname}: no column {v.name!r} [{_unit(v)}] ({md.modelName} input "{v.description}"; '
                                f'the file has {", ".join(f"{c} [{u}]" for c, u in have.items()) or "no columns"})')
        if have[v.name] != _unit(v):
            raise EstimateError(f'{fname}: column {v.name!r} is in [{have[v.name]}], {md.modelName} takes [{_unit(v)}]')
        inputs[v.name] = data[:, idx[v.name]]
    return data[:, 0], inputs


def run(md, params, t, inputs, label='estimate'):
    """The estimator FMU over the inputs; returns (output names, units, N x outputs array)."""
    from fmpy.fmi1 import FMICallException
    from .slave import Slave
    outs = [v for v in md.modelVariables if v.causality == 'output']
    by_type = {}
    for j, v in enumerate(outs):
        by_type.setdefault(v.type, []).append((j, v.valueReference))
    names = list(inputs)
    n, ts = len(t), float(params['Ts'])
    res = np.empty((n, len(outs)))
    try:
        s = Slave(fmu_path(md.modelName), 'estimate', start_time=float(t[0]), **params)
    except FMICallException as e:
        raise EstimateError(f'{md.modelName} refused the parameters ({e}; its log above names the variable)') from None
    bar = Progress(n, label, unit='sample') if n >= PROGRESS_MIN else None
    try:
        vr_in = [s.vr[k] for k in names]
        cols = np.column_stack([inputs[k] for k in names]) if names else np.zeros((n, 0))
        getters = [(s.fmu.getReal, 'Real'), (s.fmu.getInteger, 'Integer'), (s.fmu.getBoolean, 'Boolean')]
        for k in range(n):
            if bar is not None and k and k % 25000 == 0:
                bar.update(25000)
            s.fmu.setReal(vr_in, list(cols[k]))
            try:
                s.fmu.doStep(currentCommunicationPoint=float(t[0]) + k * ts, communicationStepSize=ts)
            except FMICallException:
                raise EstimateError(f'row {k + 1} (t = {t[k]!r} s): {md.modelName} refused the step '
                                    f'(its log above says why)') from None
            for get, typ in getters:
                if typ in by_type:
                    js = by_type[typ]
                    res[k, [j for j, _ in js]] = get([vr for _, vr in js])
        if bar is not None:
            bar.update(n - bar.done)
    finally:
        s.close()
    return [v.name for v in outs], [_unit(v) for v in outs], res


def _write_csv(path, names, units, t, data):
    tmp = path + '.tmp'
    with open(tmp, 'w') as fh:
        fh.write(','.join(['t [s]'] + [f'{n} [{u}]' for n, u in zip(names, units)]) + '\n')
        np.savetxt(fh, np.column_stack([t, data]), fmt='%.17g', delimiter=',')
    return tmp


def estimate(case, params_path, data_path, out, log=print):
    """The `estimate` command; returns {file: rows written}."""
    if case not in CASES:
        raise EstimateError(f'case {case!r}: one of a, b, c')
    params, md = read_params(params_path, case)
    ts = float(params.get('Ts', next((float(v.start) for v in md.modelVariables if v.name == 'Ts'), math.nan)))
    t, inputs = read_data(data_path, md, case, ts)
    names, units, res = run(md, params, t, inputs, label=f'estimate {case}')
    t_out = t + ts
    files = {out: (names, units, t_out, res)}
    stem = os.path.splitext(out)[0]
    for counter, what in CASES[case]['events'].items():
        if counter not in names or (case == 'c' and counter.startswith('ref_') and 'theta_ref' not in inputs):
            continue
        c = res[:, names.index(counter)]
        rows = np.nonzero(np.diff(np.concatenate([[0.0], c])) > 0)[0]
        cols = [counter] + list(what)
        files[f'{stem}.{counter}.csv'] = (cols, [units[names.index(x)] for x in cols], t_out[rows],
                                         res[np.ix_(rows, [names.index(x) for x in cols])])
    os.makedirs(os.path.dirname(os.path.abspath(out)) or '.', exist_ok=True)
    tmps = {}
    try:
        for path, (nm, un, tt, dd) in files.items():
            tmps[path] = _write_csv(path, nm, un, tt, dd)
        for path, tmp in tmps.items():
            os.replace(tmp, path)
    finally:
        for tmp in tmps.values():
            if os.path.exists(tmp):
                os.remove(tmp)
    written = {p: len(v[2]) for p, v in files.items()}
    log(f'estimate {case}: {len(t)} samples through {md.modelName}; ' +
        ', '.join(f'{p} ({n} rows)' for p, n in written.items()))
    return written
