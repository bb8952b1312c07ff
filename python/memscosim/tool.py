"""Identification as a command, on a plant a user brings or on recorded experiments (issue 16):

    ./run identify {a,b,c} --plant FMU --out FILE.json [--set name=value ...] [--quick]
    ./run record {a,b,c} --plant FMU --out DIR [--set name=value ...] [--quick]
    ./run identify {a,b,c} --data DIR --out FILE.json
    python -m memscosim identify ... (record, estimate: memscosim.estimate)

runs the case's identification experiments (the ones the report runs: ring-down, stepped sine,
bias on/off, zero-input, training sweeps) on the given plant FMU through the case's circuit FMU
and its simulated reference instrument, and writes the estimator FMU's parameters:
FILE.json holds `parameters` (estimator variable name -> value), `sources` (where each came from:
identified by which step, a design value, or a setting of the procedure), the plant (path,
sha256, the `--set` values, the parameters of ours it does not declare) and the identification's
diagnostics; FILE.ssv beside it is the same parameter set for the case's SSP package (component
`estimator`). Nothing is written unless the identification succeeds.

The plant must have the interface of our plant FMU for the case (`PiezoStagePlant` for case A,
`MicroScannerPlant` for cases B and C: the inputs and outputs the masters use); it may be a copy
of ours with another MJCF, or an FMU from another tool. `--set name=value` sets its parameters
(a name it does not declare is an error). The experiment settings follow what the device shows:
case A centres its stepped sine on the ring-down's frequency and drives its bias on/off record
DETUNING below it; cases B and C scale their drive schedules by the measured free frequency over
our design's (`devices.frequency_scale`).

`record` writes the experiments `identify --plant` runs as a record folder (`memscosim.records`;
case A's files: `case_a.recorded`), and `identify --data` identifies from such a folder — ours or a
laboratory's export in that format — with the same steps: from `record`'s folder the parameters
equal those `identify --plant` finds on the same plant, bit for bit (each case's files:
`case_a.recorded`, `case_b.recorded`, `case_c.recorded`).
"""
import argparse
import json
import math
import os
import sys
import time

from . import devices, fmu_path
from .output import jsonable

#: per case: the plant interface it stands for and the variables the masters use, the estimator
INTERFACES = {
    'a': dict(plant='PiezoStagePlant', estimator='StageEstimator',
              inputs=['u_tilt_y', 'temperature'], outputs=['theta_x', 'theta_y', 'omega_x', 'omega_y', 'gyro_x', 'gyro_y', 'gyro_z']),
    'b': dict(plant='MicroScannerPlant', estimator='ThresholdEstimator', inputs=['v_drive', 'dv_drive'], outputs=['theta', 'omega']),
    'c': dict(plant='MicroScannerPlant', estimator='ScannerEstimator', inputs=['v_drive', 'dv_drive'], outputs=['theta', 'omega']),
}


class ToolError(Exception):
    """A bad argument or a failed step: the message says which and why."""


def check_plant(case, path):
    """The plant FMU's model description, or ToolError naming what it lacks."""
    from fmpy import read_model_description
    if not os.path.isfile(path):
        raise ToolError(f'--plant {path}: no such file')
    try:
        md = read_model_description(path)
    except Exception as e:  # fmpy raises several kinds for a broken archive or XML
        raise ToolError(f'--plant {path}: not a readable FMU ({type(e).__name__}: {e})') from None
    if md.coSimulation is None:
        raise ToolError(f'--plant {path}: not a co-simulation FMU')
    want = INTERFACES[case]
    by = {v.name: v for v in md.modelVariables}
    for kind in ('inputs', 'outputs'):
        caus = kind[:-1]
        for n in want[kind]:
            if n not in by:
                raise ToolError(f'--plant {path}: no {caus} {n!r} (case {case} needs the {want["plant"]} interface: '
                                f'inputs {want["inputs"]}, outputs {want["outputs"]})')
            if by[n].causality != caus or by[n].type != 'Real':
                raise ToolError(f'--plant {path}: {n!r} is a {by[n].type} {by[n].causality}, case {case} needs a Real {caus}')
    return md


def parse_sets(md, sets):
    """`--set name=value` pairs as {name: typed value}, checked against the plant's parameters."""
    by = {v.name: v for v in md.modelVariables}
    out = {}
    for s in sets or []:
        if '=' not in s:
            raise ToolError(f'--set {s!r}: expected name=value')
        name, text = (x.strip() for x in s.split('=', 1))
        v = by.get(name)
        if v is None:
            raise ToolError(f'--set {name}: the plant declares no variable {name!r}')
        if v.causality != 'parameter':
            raise ToolError(f'--set {name}: {name!r} is a {v.causality}, not a parameter')
        try:
            if v.type == 'Real':
                x = float(text)
                if not math.isfinite(x):
                    raise ValueError('not finite')
            elif v.type == 'Integer':
                x = int(text)
            elif v.type == 'Boolean':
                if text.lower() not in ('true', 'false', '1', '0'):
                    raise ValueError('not true/false')
                x = text.lower() in ('true', '1')
            else:
                x = text
        except ValueError as e:
            raise ToolError(f'--set {name}={text}: not a valid {v.type} ({e})') from None
        out[name] = x
    return out


def _identify_a(quick, ex=None):
    from .case_a import cosim as AC
    from .case_a import ident as AI
    if ex is None:
        ex = AI.experiments(22.9)
    params, rep = AI.identify_from(ex, write=False, verbose=False)
    p = AC.estimator_fmu_parameters(params, AC.TS, 'the case A identification')
    src = {k: 'design value (case_a.cosim.ELECTRODES_DESIGN: lithographic electrode dimensions no experiment here '
              'identifies)' for k in AC.ELECTRODES_DESIGN}
    src.update(omega_n='identified: stepped-sine mobility, circle fit refined by output error (centred on the ring-down)',
               zeta='identified: stepped-sine mobility (as omega_n)', b_c='identified: stepped-sine mobility (as omega_n)',
               R='identified: zero-input record, variance of the channels', Q='identified: Q search on the bias on/off record',
               Ts='setting: the sample period of the DAQ (case_a.cosim.TS)')
    for c in AC.CH:
        src[f'D_n_{c}'] = src[f'eta_{c}'] = 'identified: gap and gain from the bias on/off record (feedthrough cancelled)'
    return p, src, dict(f_ringdown_Hz=rep['f_ringdown'], f_drive_Hz=rep['f_drive'], sweep_Hz=rep['sweep_Hz'], ldv_delay_s=rep['ldv_delay'],
                        output_error_rms=rep['output_error_rms'])


def _experiments_b(quick):
    """Case B's identification experiments on the plant: the training power-cut trials (the drive
    found for this device: its schedule scale and hold trim) and the zero-input record."""
    from .case_b import cosim as BC
    from .case_b import ident as BI
    state = BC.hold_state(1)
    return dict(train=[BC.run_trial(t, state=state) for t in BI.TRAIN_TRIALS], y0=BI.zero_input_record(),
                schedule_scale=BC.frequency_scale(), hold_trim=BC.lock_trim())


def _identify_b(quick, ex=None):
    from .case_b import ident as BI
    if ex is None:
        ex = _experiments_b(quick)
    ident, _ = BI.identify(ex['train'], ex['y0'], log=lambda m: None)
    p = BI.estimator_params(ident)
    src = {k: f'design value (case_b.ident.DESIGN): {why}' for k, why in (
        ('R_s', "the circuit's known feedback resistor"), ('V_bias', "the circuit's known bias"),
        ('Cb', 'Eq. 73 gives C_s only up to a constant'), ('J', 'enters only the drive torque, zero after the cut'),
        ('Cdr0', 'as J'), ('theta0_dr', 'as J'))}
    src.update(omega_n='identified: free decay of the reference after the power cut', zeta='identified: free decay (Euler-matched)',
               C0='identified: Gaussian fit of C_s(theta_ref)', theta0='identified: Gaussian fit of C_s(theta_ref)',
               theta_th='identified: mean reference angle at the peaks of C_s', R_cap='identified: zero-input record',
               dog_min_response='identified: 5 sigma of the DOG response to the zero-input record',
               dog_sigma='identified: the training RMSE over the sigma_DOG grid',
               R_theta_th='identified: detections on the training records against the reference',
               Q_omega='identified: plain-EKF theta RMSE against the reference over a grid')
    for k in p:
        src.setdefault(k, 'setting of the procedure (case_b.ident.estimator_params)')
    return p, src, dict(f_n_Hz=ident['f_n'], psd_delay_s=ident['psd_delay'], schedule_scale=ex.get('schedule_scale'),
                        hold_trim=ex.get('hold_trim'))


def _experiments_c(quick):
    """Case C's identification experiments on the plant (the report's, seed 1): the ring-down, the
    zero-motion noise record and the training sweep, with the drive's schedule scale."""
    from .case_c import cosim as CC
    from .case_c import report as CR
    rd, ny, train = CR.experiments(1, quick)
    return dict(rd=rd, ny=ny, train=train, schedule_scale=CC.frequency_scale())


def _identify_c(quick, ex=None):
    from .case_c import ident as CI
    from .case_c import report as CR
    if ex is None:
        ex = _experiments_c(quick)
    ident = CI.identify(ex['train'], ex['rd'], ex['ny'], ringdown=CI.identify_ringdown(ex['rd']), settle=CR.SETTLE)
    p = CI.estimator_params(ident, 2)
    src = dict(J='design value (case_c.ident.J_DESIGN: no experiment of ours separates J from k and b)',
               k='identified: ring-down under the DC bias (with the design J)', b='identified: ring-down (with the design J)',
               C0='identified: capacitance profile from the ring-down', theta0='identified: capacitance profile from the ring-down',
               Cb='identified: capacitance profile from the ring-down', a_cir='identified: lumped circuit fit on the training sweep',
               b_cir='identified: lumped circuit fit on the training sweep', R='identified: the zero-motion noise record',
               delay='identified: reference delay calibration on the training sweep', Q_theta='identified: NIS rule on the training sweep',
               filter='setting: 2 = UKF', euler='setting: the Euler form the identification used')
    for k in p:
        src.setdefault(k, 'setting of the procedure (case_c.ident.estimator_params)')
    return p, src, dict(schedule_scale=ex.get('schedule_scale'), f_n_bias_Hz=ident['f_n_bias'], zeta_bias=ident['zeta_bias'],
                        k_eff=ident['k_eff'])


IDENTIFY = {'a': _identify_a, 'b': _identify_b, 'c': _identify_c}


def _recorders():
    """Per case: (run the experiments, write them to a folder, read a folder back), where a
    case has its experiments as a record folder (memscosim.records)."""
    from .case_a import ident as AI
    from .case_a import recorded as AR
    from .case_b import recorded as BR
    from .case_c import recorded as CR
    return {'a': (lambda quick: AI.experiments(22.9), AR.write, AR.from_records),
            'b': (_experiments_b, BR.write, BR.from_records),
            'c': (_experiments_c, CR.write, CR.from_records)}


def _bring(case, plant, sets):
    md = check_plant(case, plant)
    over = parse_sets(md, sets)
    return md, devices.BroughtPlant(INTERFACES[case]['plant'], os.path.abspath(plant), over)


def record(case, plant, out, sets=(), quick=False, log=print):
    """The `record` command: the case's identification experiments on the plant, written as a
    record folder `out` (all or nothing). Returns the experiments (what the folder holds)."""
    if case not in INTERFACES:
        raise ToolError(f'case {case!r}: one of a, b, c')
    rec = _recorders()
    if case not in rec:
        raise ToolError(f'record {case}: case {case} has no record format yet (only {sorted(rec)}); '
                        f'./run identify {case} --plant works on the plant directly')
    md, b = _bring(case, plant, sets)
    t0 = time.time()
    run_exp, write, _ = rec[case]
    with devices.bring(b):
        try:
            ex = run_exp(quick)
        except Exception as e:
            raise ToolError(f'case {case} experiments on {plant} failed: {type(e).__name__}: {e}') from e
    write(out, ex, meta=dict(plant=dict(path=os.path.abspath(plant), sha256=b.digest, model=md.modelName, set=b.params,
                                        not_declared=sorted(b.dropped)), seconds=time.time() - t0,
                             command=f'./run record {case}'))
    log(f'record {case}: the identification experiments of {plant} in {out} ({time.time() - t0:.0f} s)')
    return ex


def _folder_digest(folder):
    import hashlib
    h = hashlib.sha256()
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name), 'rb') as fh:
            h.update(name.encode() + b'\0' + hashlib.sha256(fh.read()).digest())
    return h.hexdigest()


def identify(case, plant=None, out=None, sets=(), quick=False, log=print, data=None):
    """The `identify` command, on a plant FMU (`plant`) or on a record folder (`data`); returns the
    written document."""
    if case not in INTERFACES:
        raise ToolError(f'case {case!r}: one of a, b, c')
    if (plant is None) == (data is None):
        raise ToolError('identify: give either --plant FMU or --data DIR')
    want = INTERFACES[case]
    t0 = time.time()
    if data is not None:
        from .records import RecordError
        rec = _recorders()
        if case not in rec:
            raise ToolError(f'identify {case} --data: case {case} has no record format yet (only {sorted(rec)})')
        if sets:
            raise ToolError('--set sets parameters of a plant FMU; with --data there is none')
        if not os.path.isdir(data):
            raise ToolError(f'--data {data}: no such folder')
        try:
            ex = rec[case][2](data)
        except RecordError as e:
            raise ToolError(str(e)) from None
        try:
            params, sources, diag = IDENTIFY[case](quick, ex)
        except Exception as e:
            raise ToolError(f'case {case} identification from {data} failed: {type(e).__name__}: {e}') from e
        origin = dict(data=dict(path=os.path.abspath(data), sha256=_folder_digest(data)))
        what = f'{os.path.basename(os.path.abspath(data))} (records, sha256 {origin["data"]["sha256"][:12]})'
    else:
        md, b = _bring(case, plant, sets)
        with devices.bring(b):
            try:
                params, sources, diag = IDENTIFY[case](quick)
            except Exception as e:
                raise ToolError(f'case {case} identification on {plant} failed: {type(e).__name__}: {e}') from e
        origin = dict(plant=dict(path=os.path.abspath(plant), sha256=b.digest, model=md.modelName, set=b.params,
                                 not_declared=sorted(b.dropped)))
        what = f'{os.path.basename(plant)} (sha256 {b.digest[:12]})'
    from fmpy import read_model_description
    est_md = read_model_description(fmu_path(want['estimator']))
    declared = {v.name for v in est_md.modelVariables}
    unknown = sorted(set(params) - declared)
    if unknown:
        raise ToolError(f'{want["estimator"]} declares no {unknown} (the identification and the FMU disagree)')
    doc = dict(case=case, estimator=want['estimator'],
               parameters=jsonable(params), sources={k: sources[k] for k in params}, **origin,
               identification=jsonable(diag),
               seconds=time.time() - t0, quick=quick)
    from .ssp import ssv_xml
    ssv = ssv_xml(dict(name=f'case_{case}_estimator', components=[('estimator', want['estimator'], params)],
                       sources={'estimator': f'identified on {what} by ./run identify {case}'}),
                  {want['estimator']: est_md})
    os.makedirs(os.path.dirname(os.path.abspath(out)) or '.', exist_ok=True)
    ssv_path = os.path.splitext(out)[0] + '.ssv'
    tmp_json, tmp_ssv = out + '.tmp', ssv_path + '.tmp'
    with open(tmp_json, 'w') as fh:
        json.dump(doc, fh, indent=1)
    with open(tmp_ssv, 'w') as fh:
        fh.write(ssv)
    os.replace(tmp_json, out)
    os.replace(tmp_ssv, ssv_path)
    log(f'identify {case}: {len(params)} {want["estimator"]} parameters in {out} and {ssv_path} ({doc["seconds"]:.0f} s)')
    return doc


def main(argv=None):
    ap = argparse.ArgumentParser(prog='python -m memscosim', description='identification and estimation as commands (issue 16)')
    sub = ap.add_subparsers(dest='cmd', required=True)
    i = sub.add_parser('identify', help="identify a case's estimator parameters on a plant FMU")
    i.add_argument('case', choices=sorted(INTERFACES))
    i.add_argument('--plant', help='the plant FMU (the interface of PiezoStagePlant / MicroScannerPlant)')
    i.add_argument('--data', help='a record folder (./run record, or a laboratory export in that format) instead of a plant')
    i.add_argument('--out', required=True, help='FILE.json (FILE.ssv is written beside it)')
    i.add_argument('--set', action='append', default=[], metavar='name=value', help='a parameter of the plant FMU')
    i.add_argument('--quick', action='store_true', help="the report's quick variant of the experiments (case C)")
    r = sub.add_parser('record', help="a case's identification experiments on a plant FMU, as a record folder")
    r.add_argument('case', choices=sorted(INTERFACES))
    r.add_argument('--plant', required=True, help='the plant FMU')
    r.add_argument('--out', required=True, help='the record folder to write (replaced whole)')
    r.add_argument('--set', action='append', default=[], metavar='name=value', help='a parameter of the plant FMU')
    r.add_argument('--quick', action='store_true', help="the report's quick variant of the experiments (case C)")
    e = sub.add_parser('estimate', help="a case's estimator FMU over a recorded input file")
    e.add_argument('case', choices=sorted(INTERFACES))
    e.add_argument('--params', required=True, help='FILE.json written by identify')
    e.add_argument('--data', required=True, help='the input CSV (t [s] and the estimator inputs by name)')
    e.add_argument('--out', required=True, help='OUT.csv (events beside it as OUT.<counter>.csv)')
    a = ap.parse_args(argv)
    from .estimate import EstimateError, estimate
    try:
        if a.cmd == 'identify':
            identify(a.case, a.plant, a.out, a.set, a.quick, data=a.data)
        elif a.cmd == 'record':
            record(a.case, a.plant, a.out, a.set, a.quick)
        elif a.cmd == 'estimate':
            estimate(a.case, a.params, a.data, a.out)
    except (ToolError, EstimateError) as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    return 0
