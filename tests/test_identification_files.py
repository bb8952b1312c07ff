"""Estimator parameters come from an identification and from nowhere else (issue 15, item 5): a
missing identification file, or a parameter missing from one, is an error whose message names
it - never a silent fill-in from the plant's truth or from an FMU's start values (which are the
dissertation's tables, i.e. our plants' truth). No simulation runs here."""
import json
import os
import xml.etree.ElementTree as ET

import pytest

from memscosim import ROOT
from memscosim.identification import MissingIdentification
from memscosim.case_a import cosim as CA
from memscosim.case_a import ident as IA


def test_case_a_missing_parameter_file_names_it(tmp_path):
    path = tmp_path / 'case_a_params_22.9.json'
    with pytest.raises(MissingIdentification, match=str(path)):
        IA.load_params(str(path))


def test_case_a_parameter_file_without_a_key_names_the_key_and_the_file(tmp_path):
    path = tmp_path / 'case_a_params_22.9.json'
    p = dict(CA.NOMINAL_ESTIMATOR, Q=1e-5, R=1e-8)
    del p['eta_2B']
    path.write_text(json.dumps(p))
    with pytest.raises(MissingIdentification, match=f'{path}.*eta_2B'):
        IA.load_params(str(path))


@pytest.mark.parametrize('drop', ['omega_n', 'D_n_1A', 'Q', 'R'])
def test_case_a_estimator_without_an_identified_key_is_refused(drop):
    """The StageEstimator's start values are Table 3.3 (this plant's truth): neither the chain nor
    the offline estimator may fill a missing identified value from them."""
    p = dict(CA.NOMINAL_ESTIMATOR, Q=1e-5, R=1e-8)
    del p[drop]
    with pytest.raises(MissingIdentification, match=drop):
        CA.run(2 * CA.TS, [0.0, 0.0], estimator=p)
    with pytest.raises(MissingIdentification, match=drop):
        IA.run_estimator_offline([0.0], [[0.0] * 4], p)
    with pytest.raises(MissingIdentification, match=drop):
        CA.run(2 * CA.TS, [0.0, 0.0], estimator=None if drop == 'omega_n' else p)


def test_case_a_design_values_are_explicit():
    """What no experiment identifies (the electrode geometry) is a named design value that the
    estimator is given explicitly; identified values are never overwritten by it."""
    p = CA.estimator_fmu_parameters(dict(CA.NOMINAL_ESTIMATOR, Q=1e-5, R=1e-8), CA.TS)
    assert {k: p[k] for k in CA.ELECTRODES_DESIGN} == CA.ELECTRODES_DESIGN
    assert p['omega_n'] == CA.NOMINAL_ESTIMATOR['omega_n'] and p['Ts'] == CA.TS
    # the design values are the FMU's start values: giving them explicitly changes no result
    assert {k: start_values('StageEstimator')[k] for k in CA.ELECTRODES_DESIGN} == CA.ELECTRODES_DESIGN


def start_values(fmu):
    """{name: float start value} of the Real parameters in modelDescription/<fmu>.xml."""
    root = ET.parse(os.path.join(ROOT, 'modelDescription', f'{fmu}.xml')).getroot()
    out = {}
    for v in root.iter('ScalarVariable'):
        t = list(v)[0]
        if v.get('causality') == 'parameter' and t.get('start') is not None:
            out[v.get('name')] = float(t.get('start')) if t.tag == 'Real' else int(t.get('start')) \
                if t.tag == 'Integer' else t.get('start')
    return out


# ---- case B ---------------------------------------------------------------------------------
def test_case_b_studies_and_package_without_the_identification_file_name_it(tmp_path, monkeypatch):
    """The parametric studies and the SSP package read this run's identification; before it has
    been written they fail naming the file (they used to describe the sensor's true values)."""
    from memscosim.case_b import CASE
    from memscosim.case_b import report as RB
    path = str(tmp_path / 'case_b_params_report.json')
    monkeypatch.setattr(RB, 'PARAMS_FILE', path)
    with pytest.raises(MissingIdentification, match=path):
        RB.study_point('fs_x1', 500e3, 0)
    with pytest.raises(MissingIdentification, match=path):
        CASE.ssp_kwargs()


def test_case_b_estimator_without_an_identified_key_is_refused():
    from memscosim.case_b import ident as IB
    ident = dict(omega_n=3927.0, zeta_model=0.0105, C0=1.7e-12, theta0=0.1, Cb=5e-12, theta_th=3.7e-3,
                 R_cap=1.9e-3, R_theta_th=1.5e-6, Q_omega=1e-2, dog_sigma=45.0, dog_min_response=2.8e-4)
    assert IB.estimator_params(ident)['theta_th'] == 3.7e-3
    for k in ident:
        with pytest.raises(MissingIdentification, match=k):
            IB.estimator_params({j: v for j, v in ident.items() if j != k})


def test_case_b_design_values_are_the_fmus_start_values():
    """R_s, V_bias, Cb, J, Cdr0, theta0_dr are named design values given explicitly (no
    experiment identifies them); they equal the FMU's start values, so giving them changes no result."""
    from memscosim.case_b import ident as IB
    sv = start_values('ThresholdEstimator')
    assert {k: sv[k] for k in IB.DESIGN} == IB.DESIGN


# ---- case C ---------------------------------------------------------------------------------
def test_case_c_package_without_the_estimator_file_names_it(tmp_path, monkeypatch):
    from memscosim.case_c import CASE
    from memscosim.case_c import report as RC
    path = str(tmp_path / 'case_c_estimator_params.json')
    monkeypatch.setattr(RC, 'ESTIMATOR_FILE', path)
    with pytest.raises(MissingIdentification, match=path):
        RC.estimator_file_params()
    with pytest.raises(MissingIdentification, match=path):
        CASE.ssp_kwargs()
    with open(path, 'w') as fh:
        json.dump(dict(J=1.15e-14, k=1.1e-4), fh)
    with pytest.raises(MissingIdentification, match=f'{path}.*C0'):
        RC.estimator_file_params()


def test_case_c_inertia_is_a_named_design_value():
    from memscosim.case_c import ident as IC
    assert IC.J_DESIGN == IC.TABLE_5_2['J'] == start_values('ScannerEstimator')['J']
