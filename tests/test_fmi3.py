"""The FMI 3.0 co-simulation FMUs (issue 18): build/fmus/fmi3/<Id>.fmu, the same shared objects and
variable tables as the FMI 2.0 ones (fmu-export/src/fmi3/), driven by fmpy's FMI 3.0 importer.

- every FMU passes fmpy's validation and simulates its default experiment (500 steps) through
  fmpy.simulate_fmu with the same bits, output by output, as the FMI 2.0 FMU;
- the array outputs (an estimate's x and full covariance P, the sensor's channels y and C, the
  gyroscope) hold the bits of the 2.0 scalars they gather, and are read, and refused, as arrays;
- the 3.0 value references (one sequence over all types, 0 = time) reach the variables the names say;
  `time` is read by fmi3GetFloat64 (set by nothing but fmi3DoStep);
- bad input is refused with fmi3Error and a log message naming what was wrong, and loses nothing:
  a wrong instantiation token (NULL), a value reference of another type or of no variable, nValues that
  differ from the references, a non-finite input, a parameter out of its range, a call out of sequence,
  a communication point that does not match, the functions of features these FMUs lack;
- FMU states: get/set and serialize/deserialize round trips continue bit for bit; forged bytes are
  refused; reset gives a fresh instance.
"""
import ctypes
import glob
import os
import shutil
import tempfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from memscosim import FMU_DIR

FMI3 = os.path.join(FMU_DIR, 'fmi3')
IDS = sorted(os.path.basename(p)[:-4] for p in glob.glob(os.path.join(FMU_DIR, '*.fmu')))


def fmu3(ident):
    return os.path.join(FMI3, ident + '.fmu')


def test_every_fmu_is_packaged_in_both_versions():
    assert IDS and sorted(os.path.basename(p)[:-4] for p in glob.glob(os.path.join(FMI3, '*.fmu'))) == IDS


@pytest.mark.parametrize('ident', IDS)
def test_validates_and_simulates_as_the_fmi2_fmu(ident):
    assert validate_fmu(fmu3(ident)) == []
    md = read_model_description(fmu3(ident))
    assert md.fmiVersion == '3.0' and md.coSimulation is not None and md.modelExchange is None
    de = md.defaultExperiment
    h = float(de.stepSize)
    stop = min(float(de.stopTime), 500 * h)
    r3 = simulate_fmu(fmu3(ident), stop_time=stop, step_size=h, output_interval=h)
    r2 = simulate_fmu(os.path.join(FMU_DIR, ident + '.fmu'), stop_time=stop, step_size=h, output_interval=h)
    assert len(r3) == len(r2) == 501
    # the 2.0 outputs and the array outputs 3.0 adds (fmpy records by type: Float64 first)
    assert set(r2.dtype.names) <= set(r3.dtype.names)
    for n in r2.dtype.names:
        assert np.array_equal(r3[n], r2[n]), n
    arrays = [n for n in r3.dtype.names if n not in r2.dtype.names]
    assert sorted(arrays) == sorted(ARRAYS.get(ident, {}))
    for name, elements in ARRAYS.get(ident, {}).items():
        a = np.asarray(r3[name]).reshape(len(r3), -1)
        for j, e in enumerate(elements):
            if e is not None:  # an element that is a 2.0 scalar: the same bits
                assert np.array_equal(a[:, j], r2[e]), (name, j, e)
        if name == 'P':  # the full covariance: symmetric, its off-diagonal not all zero
            assert np.array_equal(a[:, 1], a[:, 2]) and np.any(a[:, 1] != 0)


# the array outputs of each FMU and the 2.0 scalar of each element (None: no 2.0 scalar)
_ESTIMATE = {'x': ['theta', 'omega'], 'P': ['P_theta', None, None, 'P_omega']}
ARRAYS = {'StageEstimator': _ESTIMATE, 'ScannerEstimator': _ESTIMATE, 'ThresholdEstimator': _ESTIMATE,
          'ParallelPlateSensor': {'y': ['y_1A', 'y_1B', 'y_2A', 'y_2B'], 'C': ['C_1A', 'C_1B', 'C_2A', 'C_2B']},
          'PiezoStagePlant': {'gyro': ['gyro_x', 'gyro_y', 'gyro_z']}}


def test_array_outputs_read_with_the_scalars_and_refused_where_they_are_not_theirs(scanner):
    """fmi3GetFloat64 reads arrays (their elements, nValues counting them), time and scalars in one
    call; an array is an output (not set) and Float64 (not got as another type)."""
    d, md, vr = scanner
    log = Log()
    s = slave(d, md, log)
    try:
        s.setFloat64([vr['P_theta_init'], vr['P_omega_init'], vr['theta_init'], vr['omega_init']], [1e-4, 4.0, 0.02, -3.0])
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        V = ctypes.c_uint32
        refs = [vr['P'], 0, vr['theta'], vr['x']]
        out = (ctypes.c_double * 8)()
        assert s.fmi3GetFloat64(s.component, (V * 4)(*refs), 4, out, 8) == 0
        assert list(out) == [1e-4, 0.0, 0.0, 4.0, 0.0, 0.02, 0.02, -3.0]
        for k in range(30):
            s.setFloat64([vr['v_drive'], vr['y_cap']], [30 + 30 * np.sin(2e5 * k * 1e-7), 6.39])
            s.doStep(k * 1e-7, 1e-7)
        assert s.fmi3GetFloat64(s.component, (V * 4)(*refs), 4, out, 8) == 0
        P, t, theta, x = list(out[:4]), out[4], out[5], list(out[6:])
        assert t == pytest.approx(30e-7, rel=1e-12) and x[0] == theta
        assert (P[0], P[3], x[1]) == tuple(s.getFloat64([vr['P_theta'], vr['P_omega'], vr['omega']]))
        assert P[1] == P[2] != 0.0
        bad_call(s, log, s.fmi3GetFloat64, s.component, (V * 2)(vr['P'], vr['theta']), 2, out, 2,
                 expect=['nValues 2', 'the 5 values'])
        bad_call(s, log, s.setFloat64, [vr['x']], [0.0, 0.0], expect=['nValues 2', 'nValueReferences 1'])
        bad_call(s, log, s.fmi3SetFloat64, s.component, (V * 1)(vr['x']), 1, (ctypes.c_double * 1)(0.0), 1,
                 expect=['x', 'output', 'cannot be set'])
        bad_call(s, log, s.getInt32, [vr['P']], expect=['P', 'array of 4 Float64 values', 'not Int32'])
        assert s.getFloat64([vr['theta']]) == [theta]  # nothing lost
    finally:
        s.freeInstance()


class Log:
    """An fmi3LogMessageCallback that keeps the messages."""

    def __init__(self):
        self.messages = []

        def cb(env, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))
        self.callback = cb

    def text(self):
        return '\n'.join(m for _, _, m in self.messages)


@pytest.fixture(scope='module')
def scanner():
    """The ScannerEstimator's FMI 3.0 FMU unpacked: (folder, model description, {name: vr})."""
    d = extract(fmu3('ScannerEstimator'), tempfile.mkdtemp())
    md = read_model_description(d)
    yield d, md, {v.name: v.valueReference for v in md.modelVariables}
    shutil.rmtree(d, ignore_errors=True)


def slave(d, md, log=None, name='s'):
    s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=d, modelIdentifier='ScannerEstimator', instanceName=name)
    s.instantiate(logMessage=log.callback if log else None)
    return s


def test_value_references_reach_the_named_variables(scanner):
    d, md, vr = scanner
    s = slave(d, md)
    try:
        s.setFloat64([vr['Ts'], vr['theta_init']], [2e-7, 0.04])
        s.setInt32([vr['filter']], [1])
        s.setBoolean([vr['score_reference']], [True])
        s.enterInitializationMode(startTime=0.0)
        assert s.getFloat64([vr['Ts'], vr['theta_init']]) == [2e-7, 0.04]
        assert s.getInt32([vr['filter']]) == [1]
        assert s.getBoolean([vr['score_reference']]) == [True]
        s.exitInitializationMode()
        assert s.getFloat64([vr['theta']])[0] == pytest.approx(0.04)
        _, _, _, last = s.doStep(0.0, 2e-7)
        assert last == 2e-7 and s.getFloat64([0]) == [2e-7]
        s.terminate()
    finally:
        s.freeInstance()


def test_a_wrong_token_gives_null_and_a_message(scanner):
    d, md, _ = scanner
    log = Log()
    s = FMU3Slave(guid='{00000000-0000-0000-0000-000000000000}', unzipDirectory=d, modelIdentifier='ScannerEstimator',
                  instanceName='x')
    with pytest.raises(Exception, match='Failed to instantiate'):
        s.instantiate(logMessage=log.callback)
    assert 'unknown instantiationToken' in log.text() and md.instantiationToken in log.text()
    s.freeLibrary()


def bad_call(s, log, f, *args, expect):
    """f(*args) raises fmi3Error and logs a message containing every string of `expect`."""
    n = len(log.messages)
    with pytest.raises(FMICallException) as e:
        f(*args)
    assert e.value.status == 3, e.value
    text = '\n'.join(m for _, _, m in log.messages[n:])
    for x in expect:
        assert x in text, (x, text)
    assert all(st == 3 and cat == 'logStatusError' for st, cat, _ in log.messages[n:])


def test_bad_input_is_refused_naming_it_and_loses_nothing(scanner):
    d, md, vr = scanner
    log = Log()
    s = slave(d, md, log)
    try:
        V = ctypes.c_uint32
        # a reference of another type, of no variable, time; nValues not the references' count
        bad_call(s, log, s.setFloat64, [vr['filter']], [1.0], expect=['value reference', 'filter', 'Int32', 'not Float64'])
        bad_call(s, log, s.setFloat64, [0], [1.0], expect=['independent variable time'])
        vals = (ctypes.c_double * 2)(1.0, 2.0)
        bad_call(s, log, s.fmi3SetFloat64, s.component, (V * 1)(vr['Ts']), 1, vals, 2, expect=['nValues 2', 'nValueReferences 1'])
        bad_call(s, log, s.setFloat32, [vr['Ts']], [1.0], expect=['Ts', 'Float64', 'no Float32 variables'])
        # out of range, non-finite: named with the value, nothing changed
        bad_call(s, log, s.setFloat64, [vr['Ts'], vr['R']], [2e-7, -1.0], expect=['R', '-1'])
        bad_call(s, log, s.setFloat64, [vr['theta_init']], [float('nan')], expect=['theta_init', 'NaN'])
        # out of sequence
        bad_call(s, log, s.doStep, 0.0, 1e-7, expect=['illegal call sequence', 'Instantiated'])
        bad_call(s, log, s.getFloat64, [vr['Ts']], expect=['illegal call sequence', 'Instantiated'])
        s.enterInitializationMode(startTime=0.0)
        assert s.getFloat64([vr['R'], vr['Ts']]) == [1.92e-4, 1e-7]
        bad_call(s, log, s.getInt32, [9999], expect=['value reference 9999', 'not a variable'])
        assert s.getFloat64([0, vr['Ts'], 0]) == [0.0, 1e-7, 0.0]  # time is read among the others
        bad_call(s, log, s.getInt32, [0], expect=['independent variable time', 'fmi3GetFloat64'])
        bad_call(s, log, s.getFloat32, [vr['Ts']], expect=['Ts', 'Float64', 'no Float32 variables'])
        s.exitInitializationMode()
        bad_call(s, log, s.doStep, 5e-7, 1e-7, expect=['currentCommunicationPoint', 'does not match'])
        bad_call(s, log, s.doStep, 0.0, 1.5e-7, expect=['integer multiple of the sample time'])
        bad_call(s, log, s.setFloat64, [vr['Ts']], [2e-7], expect=['Ts'])
        bad_call(s, log, s.setFloat64, [vr['y_cap']], [float('inf')], expect=['y_cap', 'inf'])
        # the functions of features these FMUs lack
        bad_call(s, log, s.enterEventMode, expect=['not supported', 'event mode'])
        bad_call(s, log, s.fmi3GetNumberOfContinuousStates, s.component, ctypes.byref(ctypes.c_size_t()),
                 expect=['not supported'])
        # the instance is still usable after all that
        s.setFloat64([vr['y_cap'], vr['v_drive']], [6.39, 30.0])
        s.doStep(0.0, 1e-7)
        assert np.isfinite(s.getFloat64([vr['theta']])[0])
    finally:
        s.freeInstance()


def run_steps(s, vr, t0, n, h=1e-7):
    out = []
    for k in range(n):
        t = t0 + k * h
        s.setFloat64([vr['v_drive'], vr['y_cap']], [30 + 30 * np.sin(2e5 * t), 6.39 - 0.3 * np.cos(3e5 * t)])
        s.doStep(t, h)
        out.append(s.getFloat64([vr['theta'], vr['omega'], vr['P_theta']]))
    return out


def test_fmu_states_round_trip_bit_for_bit_and_forged_bytes_are_refused(scanner):
    d, md, vr = scanner
    log = Log()
    s = slave(d, md, log)
    try:
        s.setFloat64([vr['delay']], [1.7e-6])
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        run_steps(s, vr, 0.0, 40)
        st = s.getFMUState()
        ref = run_steps(s, vr, 40e-7, 60)
        s.setFMUState(st)
        assert run_steps(s, vr, 40e-7, 60) == ref
        b = s.serializeFMUState(st)
        st2 = s.deserializeFMUState(b)
        s.setFMUState(st2)
        assert run_steps(s, vr, 40e-7, 60) == ref
        forged = bytearray(b)
        forged[-3] ^= 0xFF
        bad_call(s, log, s.deserializeFMUState, bytes(forged), expect=['checksum'])
        bad_call(s, log, s.deserializeFMUState, bytes(b[:20]), expect=['too few'])
        s.freeFMUState(st)
        s.freeFMUState(st2)
        # reset: a fresh instance (the defaults again, back in Instantiated)
        s.reset()
        s.enterInitializationMode(startTime=0.0)
        assert s.getFloat64([vr['delay']]) == [0.0]
        s.exitInitializationMode()
        s.doStep(0.0, 1e-7)
    finally:
        s.freeInstance()
