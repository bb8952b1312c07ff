"""Co-simulation helpers of the project: drive FMUs step by step through fmpy, the metrics of the
dissertation's tables, and the report (`python -m memscosim.report`)."""
import os

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
FMU_DIR = os.environ.get('FMU_DIR', os.path.join(ROOT, 'build', 'fmus'))
RESULTS = os.path.join(ROOT, 'build', 'results')


def fmu_path(ident: str) -> str:
    """Our FMU `ident`, or the plant a user brought in its place (`devices.bring`)."""
    from .devices import brought
    b = brought()
    if b is not None and b.stands_for == ident:
        return b.path
    p = os.path.join(FMU_DIR, ident + '.fmu')
    if not os.path.exists(p):
        raise FileNotFoundError(f'{p} missing: run ./run setup')
    return p
