"""The FMI 3.0 model descriptions (issue 18), generated from the same variable tables as the 2.0 ones
and committed under modelDescription/fmi3/ (their drift from the tables: fmu-tool/tests/model_description.rs):
each is valid against fmpy's FMI 3.0 schema and passes fmpy's model checks (variable names, model
structure), and lists the 2.0 description's variables with the same causality, variability, type,
start, unit, min and max, plus the independent variable `time` that 3.0 requires."""
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_model_description

ROOT = Path(__file__).resolve().parents[1]
MD = ROOT / 'modelDescription'
IDS = sorted(p.stem for p in MD.glob('*.xml'))
TYPES = {'Real': 'Float64', 'Integer': 'Int32', 'Boolean': 'Boolean', 'String': 'String'}


def test_every_fmu_has_both_versions():
    assert IDS and sorted(p.stem for p in (MD / 'fmi3').glob('*.xml')) == IDS


@pytest.mark.parametrize('ident', IDS)
def test_fmi3_description_is_valid_and_matches_the_fmi2_one(ident):
    md3 = read_model_description(str(MD / 'fmi3' / f'{ident}.xml'), validate=True, validate_variable_names=True,
                                 validate_model_structure=True)
    assert validate_model_description(md3, validate_variable_names=True, validate_model_structure=True) == []
    md2 = read_model_description(str(MD / f'{ident}.xml'))
    assert md3.fmiVersion == '3.0' and md3.coSimulation.modelIdentifier == ident
    assert md3.instantiationToken != md2.guid
    time, *rest = md3.modelVariables
    assert (time.name, time.causality, time.valueReference, time.type) == ('time', 'independent', 0, 'Float64')
    # the 2.0 scalars, then the array outputs 3.0 adds (Float64 outputs with dimensions)
    arrays = rest[len(md2.modelVariables):]
    rest = rest[:len(md2.modelVariables)]
    assert all(not v.dimensions for v in rest)
    assert all(v.type == 'Float64' and v.causality == 'output' and v.dimensions and v.start is None for v in arrays)
    assert [v.name for v in rest] == [v.name for v in md2.modelVariables]
    assert len({v.valueReference for v in md3.modelVariables}) == len(md3.modelVariables)
    for v3, v2 in zip(rest, md2.modelVariables):
        assert v3.type == TYPES[v2.type], v2.name
        for a in ('causality', 'variability', 'initial', 'start', 'unit', 'min', 'max', 'description'):
            assert getattr(v3, a) == getattr(v2, a), (v2.name, a)
    outs3 = [u.variable.name for u in md3.outputs]
    assert outs3 == [u.variable.name for u in md2.outputs] + [v.name for v in arrays]
    assert [u.variable.name for u in md2.outputs] == [v.name for v in rest if v.causality == 'output']
