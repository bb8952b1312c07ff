"""SSP 1.0 packages of the three coupled systems (SPEC §2), for other SSP tools, fmpy.ssp and the
Rust runner (`cosim-runner`).

    python -m memscosim.ssp [a b c] [--out build/ssp]            ->  build/ssp/case_<x>.ssp
    python -m memscosim.ssp [a b c] --fmi 3 [--out build/ssp/fmi3] ->  build/ssp/fmi3/case_<x>.ssp

Each package holds `SystemStructure.ssd` (SSP 1.0: the components, their connectors and the
connections), `resources/<Id>.fmu` (the FMUs of build/fmus, the drive `DriveSource` included, so the
package is self-contained; with `fmi=3` / `--fmi 3` the FMI 3.0 FMUs of build/fmus/fmi3 under the same
names: the same system, parameters and connectors, and the Rust runner gives the same bits; fmpy.ssp
0.3.32 runs FMI 2.0 components only) and `resources/case_<x>.ssv` (the parameter set, bound at system level;
names are `<component>.<variable>`). The master's settings are the system annotation
`org.memscosim.master`: the algorithm (`spec`, the ordering of SPEC §2 / case_a/cosim.py), the
communication step and the components with direct feedthrough (algebraic sensing circuits).

A system is one entry of SYSTEMS: its components (document order = signal flow), connections,
extra recorded outputs, the parameter set and where it came from. The estimator parameters come
from the identification's files (build/results/case_a_params_<T>.json for case A); without a
file the package is not written (the estimator never gets the plant's true values). The plant,
circuit and drive values are the experiment's documented settings (the same as the fmpy masters
use). Cases B and C: drive, plant and circuit; `SYSTEMS['b'](estimator=params)` (and 'c') add
the estimator component with its FMU parameters from the case's identification (the estimator
FMUs come with the case issues).
"""
import argparse
import json
import os
import sys
import zipfile
from xml.sax.saxutils import quoteattr

from fmpy import read_model_description
from fmpy.ssp import simulation as _fmpy_ssp_simulation

from . import FMU_DIR, RESULTS, ROOT
from .identification import MissingIdentification

_FMPY_SET_VALUE = _fmpy_ssp_simulation.set_value


def fmpy_set_value(component, name, value):
    """A replacement for fmpy 0.3.32's fmpy.ssp.simulation.set_value when fmpy simulates our
    packages: fmpy's cannot set Strings (the scanner's `model`; it raises) and reads every Boolean
    literal as true ('false' != 0.0); everything else is passed to fmpy's own."""
    v = component.variables[name]
    if v.type == 'String':
        component.fmu.setString([v.valueReference], [str(value)])
    elif v.type == 'Boolean' and isinstance(value, str):
        component.fmu.setBoolean([v.valueReference], [value.strip() in ('true', '1')])
    else:
        _FMPY_SET_VALUE(component, name, value)


SSD_NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
          'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
          'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')
SSV_NS = 'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
MASTER_ANNOTATION = 'org.memscosim.master'
FIXED = (2026, 1, 1, 0, 0, 0)
OUT = os.path.join(ROOT, 'build', 'ssp')

class MissingParameters(MissingIdentification, RuntimeError):
    """A system's estimator parameters are missing (an identification file, or a key of it)."""


def _case_a(temperature=22.9, amp=1.2, freq=1700.0, sensor_noise=1e-4, sensor_seed=11, k_ft=2e-8,
            params_file=None):
    """Case A (SPEC §2): drive -> PiezoStagePlant -> ParallelPlateSensor -> StageEstimator, the
    calibration drive of case_a.calib (1700 Hz), the sensor's documented noise and feedthrough
    (case_a.ident: 1e-4 V, k_ft 2e-8 s), the estimator's parameters from the identification at
    `temperature`."""
    from .case_a.cosim import ESTIMATOR_KEYS, estimator_fmu_parameters
    ts = 1.6e-6
    path = params_file or os.path.join(RESULTS, f'case_a_params_{temperature:g}.json')
    if not os.path.exists(path):
        raise MissingParameters(f'{path} missing: run the case A identification first '
                                f'(python -m memscosim.report or case_a.ident.identify)')
    with open(path) as fh:
        ident = json.load(fh)
    missing = [k for k in ESTIMATOR_KEYS if k not in ident]
    if missing:
        raise MissingParameters(f'{path}: no {", ".join(missing)}')
    # the identified values and the electrode geometry's design values (case_a.cosim)
    est = estimator_fmu_parameters({k: ident[k] for k in ESTIMATOR_KEYS}, ts, path)
    ch = ['1A', '1B', '2A', '2B']
    return dict(
        name='case_a', step=ts, stop=0.02, feedthrough=['sensor'],
        description='Case A: piezo micro-stage, parallel-plate sensing, stage EKF (SPEC 2, 4)',
        components=[
            ('drive', 'DriveSource', dict(waveform=1, amplitude=amp, frequency=freq)),
            ('plant', 'PiezoStagePlant', dict(temperature=temperature)),
            ('sensor', 'ParallelPlateSensor', dict(temperature=temperature, noise_sigma=sensor_noise,
                                                   seed=sensor_seed, k_ft=k_ft)),
            ('estimator', 'StageEstimator', est),
        ],
        connections=[('drive.u', 'plant.u_tilt_y')]
        + [(f'plant.{v}', f'sensor.{v}') for v in ('theta_x', 'theta_y', 'omega_x', 'omega_y')]
        + [('drive.u', 'sensor.u_drive'), ('drive.du', 'sensor.du_drive'), ('drive.u', 'estimator.u_drive')]
        + [(f'sensor.y_{c}', f'estimator.y_{c}') for c in ch],
        record=dict(plant=['gyro_x', 'gyro_y', 'gyro_z'],
                    estimator=['theta', 'omega', 'P_theta', 'P_omega', 'nis']),
        sources={'estimator': os.path.relpath(path, ROOT),
                 'drive, plant, sensor': 'case_a.ident / case_a.calib documented experiment settings'},
    )


def _with_estimator(system, params, ident, circuit, outputs, extra=()):
    """Adds an estimator component `ident` to a system unless `params` (its FMU parameters, from
    the case's identification) is None: v_drive <- drive.u, y_cap <- <circuit>.y_cap (and `extra`
    connections), its Real `outputs` recorded."""
    if params is None:
        return system
    case = system['name'][len('case_'):].upper()
    system['sources']['estimator'] = f'the case {case} identification (estimator parameters passed in)'
    system['components'].append(('estimator', ident, dict(params)))
    system['connections'] += [('drive.u', 'estimator.v_drive'), (f'{circuit}.y_cap', 'estimator.y_cap'), *extra]
    system['record']['estimator'] = list(outputs)
    return system


def _case_b(seed=1, sensor_seed=11, estimator=None):
    """Case B (SPEC §5.1, the case B master's power-cut-off experiment): 0-60 V,
    V = 30 + 30 sin φ, f swept 1600 -> 1258 Hz at 95 Hz/s, held 0.2 s, then cut (V_dr = 0, the
    sensing bias kept) and 80 ms of free oscillation; CombSensor at 500 kHz with Table 4.2's noise
    and the device's C0 = 1.7 pF, θ0 = 0.1 rad (SNR about 85 in the first segment after the cut).
    `estimator`: ThresholdEstimator parameters (from the case B identification,
    case_b.ident.estimator_params) add the estimator (v_drive <- drive.u, y_cap <- sensor.y_cap)."""
    f0, f1, rate, hold, record = 1600.0, 1258.0, 95.0, 0.2, 0.08
    t1 = (f0 - f1) / rate
    t_cut = t1 + hold
    sensor = dict(profile=1, C0=1.7e-12, theta0=0.1, Cb=5e-12, theta_th=0.0037, R_s=10e6, V_bias=10.0,
                  k_ft=0.0, noise_sigma=0.0435, seed=sensor_seed)
    system = dict(
        name='case_b', step=2e-6, stop=t_cut + record, feedthrough=['sensor'],
        description='Case B: electrostatic micro-scanner (scanner_ch4), comb threshold sensing (SPEC 2, 5)',
        components=[
            ('drive', 'DriveSource', dict(waveform=2, offset=30.0, amplitude=30.0, schedule=f'0:{f0!r},{t1!r}:{f1!r}',
                                          t_cut=t_cut, v_after=0.0)),
            ('plant', 'MicroScannerPlant', dict(model='scanner_ch4', V_bias=10.0, T_noise=300.0, seed=seed)),
            ('sensor', 'CombSensor', sensor),
        ],
        connections=[('drive.u', 'plant.v_drive'), ('drive.du', 'plant.dv_drive'),
                     ('plant.theta', 'sensor.theta'), ('plant.omega', 'sensor.omega'),
                     ('drive.u', 'sensor.v_drive'), ('drive.du', 'sensor.dv_drive')],
        record=dict(drive=['f'], plant=['torque', 'C_drive'], sensor=['y_cap', 'C_s']),
        sources={'drive': 'the case B master\'s schedule (1600 -> 1258 Hz at 95 Hz/s, 0.2 s hold, cut, 80 ms)',
                 'plant, sensor': 'the Gaussian comb of case_b.cosim.SENSOR_GAUSSIAN (C0 1.7 pF, theta0 0.1 rad; Table 4.2) '
                                  'and an ideal drive amplifier; the report\'s Table 4.3 truth (logistic comb, feedthrough, '
                                  'the amplifier of instruments.DRIVE_AMPLIFIER) is case_b.cosim.SENSOR / PLANT',
                 'estimator': 'not on this branch (ThresholdEstimator)'},
    )
    return _with_estimator(system, estimator, 'ThresholdEstimator', 'sensor',
                           ['theta', 'omega', 'P_theta', 'P_omega', 'threshold_time', 'threshold_angle', 'dog_response'])


def _circuit_truth_profile():
    """AmdmCircuit parameters that give the circuit the electrodes' truth profile of the
    scanner_ch5 MJCF (the circuit is part of the simulated hardware; the estimator never sees
    them): the broad Gaussian term as C0/theta0, the narrow one as C1/theta1, and Cb."""
    from .plants import Profile, load
    m, _ = load('scanner_ch5')
    p = Profile(m, 'drive')
    (c0, _, w0), (c1, _, w1) = sorted(p.terms, key=lambda c: -c[2])
    return dict(profile=1, C0=float(c0), theta0=float(w0), C1=float(c1), theta1=float(w1), Cb=float(p.cb))


def _case_c(seed=1, circuit_seed=7, v_carrier=6.0, estimator=None):
    """Case C (SPEC §6.1, the case C master's climb): from θ = 1 mrad, 0-60 V (30 + 30 sin φ)
    swept 31.75 -> 31.15 kHz in 45 ms, -> 31.10 kHz in 20 ms, then held (the locked band of
    Table 5.1); the 6 V, 500 kHz carrier on the electrodes (plant and circuit); AmdmCircuit at
    10 MHz with the electrodes' truth profile. `estimator`: ScannerEstimator parameters (from the
    case C identification) add the estimator (v_drive <- drive.u, y_cap <- circuit.y_cap,
    theta_ref <- plant.theta: the truth is scored per period by the estimator's own code, it is
    never used to estimate)."""
    from .case_c.cosim import CIRCUIT_INPUT_ORDER  # the extrapolation the case C identification ran with
    circuit = dict(_circuit_truth_profile(), V_c0=v_carrier, f_c=500e3, seed=circuit_seed, input_order=CIRCUIT_INPUT_ORDER)
    system = dict(
        name='case_c', step=1e-7, stop=0.1, feedthrough=[],
        description='Case C: endomicroscope scanner (scanner_ch5), shared drive/sense electrodes, AMDM (SPEC 2, 6)',
        components=[
            ('drive', 'DriveSource', dict(waveform=2, offset=30.0, amplitude=30.0,
                                          schedule='0:31750.0,0.045:31150.0,0.065:31100.0')),
            ('plant', 'MicroScannerPlant', dict(model='scanner_ch5', theta_start=1e-3, V_carrier=v_carrier, seed=seed)),
            ('circuit', 'AmdmCircuit', circuit),
        ],
        connections=[('drive.u', 'plant.v_drive'), ('drive.du', 'plant.dv_drive'),
                     ('plant.theta', 'circuit.theta'), ('plant.omega', 'circuit.omega'),
                     ('drive.u', 'circuit.v_drive'), ('drive.du', 'circuit.dv_drive')],
        record=dict(drive=['f'], plant=['torque'], circuit=['y_cap', 'v_o1', 'v_o2', 'v_o3']),
        sources={'drive, plant': 'the case C master\'s climb (31.75 -> 31.15 -> 31.10 kHz, 1 mrad start, 6 V carrier), '
                                 'with an ideal drive amplifier (the case C master\'s has instruments.DRIVE_AMPLIFIER)',
                 'circuit': 'AmdmCircuit defaults with the scanner_ch5 MJCF truth profile (hardware)',
                 'estimator': 'not on this branch (ScannerEstimator)'},
    )
    return _with_estimator(system, estimator, 'ScannerEstimator', 'circuit',
                           ['theta', 'omega', 'P_theta', 'P_omega', 'amplitude_deg', 'phase_deg'],
                           extra=[('plant.theta', 'estimator.theta_ref')])


SYSTEMS = {'a': _case_a, 'b': _case_b, 'c': _case_c}


def _fmt(v):
    """An xs value that round-trips: repr of floats, true/false of Booleans."""
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    return str(v)


# SSP 1.0 connector / parameter types of the FMI 3.0 types our FMUs use (2.0's are SSP's own)
_SSP_TYPE = {'Float64': 'Real', 'Int32': 'Integer', 'Boolean': 'Boolean', 'String': 'String'}


def _ssp_type(v):
    """The SSP 1.0 type of a variable of fmpy's model description (FMI 2.0 or 3.0)."""
    return _SSP_TYPE.get(v.type, v.type)


def _connectors(system, models):
    """Per component: (name, kind) in model-description order - every connected input and
    output, and the recorded outputs."""
    used = {}
    for a, b in system['connections']:
        for end in (a, b):
            comp, var = end.split('.', 1)
            used.setdefault(comp, set()).add(var)
    for comp, vs in system['record'].items():
        used.setdefault(comp, set()).update(vs)
    out = {}
    for comp, ident, _ in system['components']:
        md = models[ident]
        cons = []
        for v in md.modelVariables:
            if v.name in used.get(comp, ()):
                if v.causality not in ('input', 'output'):
                    raise ValueError(f'{comp}.{v.name} is a {v.causality}: only inputs and outputs are connectors')
                cons.append((v.name, v.causality, _ssp_type(v)))
        missing = used.get(comp, set()) - {c[0] for c in cons}
        if missing:
            raise ValueError(f'{comp} ({ident}) has no variables {sorted(missing)}')
        out[comp] = cons
    return out


def _check_parameters(system, models):
    for comp, ident, params in system['components']:
        names = {v.name: v for v in models[ident].modelVariables}
        for k in params:
            if k not in names:
                raise ValueError(f'{comp}.{k}: {ident} has no such variable')
            if names[k].causality not in ('parameter', 'input'):
                raise ValueError(f'{comp}.{k} is a {names[k].causality}: it cannot be set')


def ssd_xml(system, models):
    cons = _connectors(system, models)
    e = []
    e.append('<?xml version="1.0" encoding="UTF-8"?>')
    e.append(f'<ssd:SystemStructureDescription {SSD_NS} version="1.0" name={quoteattr(system["name"])} '
             f'generationTool="memscosim.ssp">')
    e.append(f'  <ssd:System name={quoteattr(system["name"])} description={quoteattr(system["description"])}>')
    e.append('    <ssd:ParameterBindings>')
    e.append(f'      <ssd:ParameterBinding source="resources/{system["name"]}.ssv"/>')
    e.append('    </ssd:ParameterBindings>')
    e.append('    <ssd:Elements>')
    for comp, ident, _ in system['components']:
        e.append(f'      <ssd:Component name="{comp}" type="application/x-fmu-sharedlibrary" '
                 f'source="resources/{ident}.fmu">')
        e.append('        <ssd:Connectors>')
        for name, kind, ty in cons[comp]:
            e.append(f'          <ssd:Connector name="{name}" kind="{kind}"><ssc:{ty}/></ssd:Connector>')
        e.append('        </ssd:Connectors>')
        e.append('      </ssd:Component>')
    e.append('    </ssd:Elements>')
    e.append('    <ssd:Connections>')
    for a, b in system['connections']:
        (sa, ca), (sb, cb) = a.split('.', 1), b.split('.', 1)
        e.append(f'      <ssd:Connection startElement="{sa}" startConnector="{ca}" endElement="{sb}" endConnector="{cb}"/>')
    e.append('    </ssd:Connections>')
    e.append('    <ssd:Annotations>')
    e.append(f'      <ssc:Annotation type="{MASTER_ANNOTATION}">')
    e.append(f'        <mc:Master xmlns:mc="urn:memscosim:master" algorithm="spec" stepSize={quoteattr(repr(system["step"]))}>')
    for f in system['feedthrough']:
        e.append(f'          <mc:Feedthrough component="{f}"/>')
    e.append('        </mc:Master>')
    e.append('      </ssc:Annotation>')
    e.append('    </ssd:Annotations>')
    e.append('  </ssd:System>')
    e.append(f'  <ssd:DefaultExperiment startTime="0.0" stopTime={quoteattr(repr(system["stop"]))}/>')
    e.append('</ssd:SystemStructureDescription>')
    return '\n'.join(e) + '\n'


def ssv_xml(system, models):
    e = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<ssv:ParameterSet {SSV_NS} version="1.0" name={quoteattr(system["name"])}>', '  <ssv:Parameters>']
    for comp, ident, params in system['components']:
        types = {v.name: _ssp_type(v) for v in models[ident].modelVariables}
        for k, v in params.items():
            ty = types[k]
            if ty == 'Real':
                v = float(v)
            e.append(f'    <ssv:Parameter name="{comp}.{k}"><ssv:{ty} value={quoteattr(_fmt(v))}/></ssv:Parameter>')
    e.append('  </ssv:Parameters>')
    src = '; '.join(f'{k}: {v}' for k, v in system['sources'].items())
    e.append(f'  <ssv:Annotations><ssc:Annotation xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
             f'type="org.memscosim.sources"><mc:Sources xmlns:mc="urn:memscosim:master" text={quoteattr(src)}/>'
             f'</ssc:Annotation></ssv:Annotations>')
    e.append('</ssv:ParameterSet>')
    return '\n'.join(e) + '\n'


def fmu_dir_of(fmi):
    """The folder of the packaged FMUs of FMI version `fmi` (2: build/fmus, 3: build/fmus/fmi3)."""
    if fmi not in (2, 3):
        raise ValueError(f'fmi={fmi!r}: the FMUs are packaged as FMI 2.0 and FMI 3.0 (2 or 3)')
    return FMU_DIR if fmi == 2 else os.path.join(FMU_DIR, 'fmi3')


def write(system, out_dir=OUT, fmu_dir=None, fmi=2):
    """Writes <out_dir>/<name>.ssp; returns its path. Byte-identical for identical inputs.
    `fmi`: 2 (default) packages the FMI 2.0 FMUs, 3 the FMI 3.0 ones (of `fmu_dir`, default
    fmu_dir_of(fmi)); every FMU's fmiVersion is checked against it."""
    fmu_dir = fmu_dir_of(fmi) if fmu_dir is None else fmu_dir
    fmus = {ident: os.path.join(fmu_dir, ident + '.fmu') for _, ident, _ in system['components']}
    for ident, p in fmus.items():
        if not os.path.exists(p):
            raise FileNotFoundError(f'{p} missing: run ./run setup')
    models = {ident: read_model_description(p) for ident, p in fmus.items()}
    for ident, md in models.items():
        if not md.fmiVersion.startswith(f'{fmi}.'):
            raise ValueError(f'{fmus[ident]} is an FMI {md.fmiVersion} FMU, not FMI {fmi}.0 (fmi={fmi})')
    _check_parameters(system, models)
    os.makedirs(out_dir, exist_ok=True)
    dst = os.path.join(out_dir, system['name'] + '.ssp')
    tmp = dst + '.tmp'
    with zipfile.ZipFile(tmp, 'w', zipfile.ZIP_DEFLATED) as z:
        def put(name, data):
            info = zipfile.ZipInfo(name, FIXED)
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, data)
        put('SystemStructure.ssd', ssd_xml(system, models))
        put(f'resources/{system["name"]}.ssv', ssv_xml(system, models))
        for ident in sorted(fmus):
            with open(fmus[ident], 'rb') as fh:
                info = zipfile.ZipInfo(f'resources/{ident}.fmu', FIXED)
                info.compress_type = zipfile.ZIP_STORED  # already compressed
                z.writestr(info, fh.read())
    os.replace(tmp, dst)
    return dst


def parameters(ssp_path):
    """The package's parameter set as {'component.variable': value} (typed)."""
    from fmpy.ssp.ssd import read_ssv
    name = os.path.splitext(os.path.basename(ssp_path))[0]
    out = {}
    for p in read_ssv(ssp_path, resource=f'resources/{name}.ssv').parameters:
        v = p.value
        out[p.name] = (float(v) if p.type == 'Real' else int(v) if p.type == 'Integer'
                       else v in ('true', '1') if p.type == 'Boolean' else v)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('cases', nargs='*', default=['a', 'b', 'c'])
    ap.add_argument('--fmi', type=int, choices=(2, 3), default=2,
                    help='FMI version of the packaged FMUs: 2 (build/fmus) or 3 (build/fmus/fmi3)')
    ap.add_argument('--out', default=None, help='default build/ssp (--fmi 2), build/ssp/fmi3 (--fmi 3)')
    a = ap.parse_args(argv)
    out = a.out or (OUT if a.fmi == 2 else os.path.join(OUT, 'fmi3'))
    rc = 0
    for c in a.cases:
        try:
            print('wrote', write(SYSTEMS[c](), out, fmi=a.fmi))
        except MissingParameters as e:
            print(f'case {c}: not written: {e}', file=sys.stderr)
            rc = 1
    return rc


if __name__ == '__main__':
    sys.exit(main())
