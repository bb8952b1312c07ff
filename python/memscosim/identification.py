"""Where an estimator's parameters come from: an identification (the file it wrote, or its result
in this process) and, for a quantity no experiment of ours can identify, a named design value
written beside the code that uses it. Never the plant's truth, and never an FMU's start values
(those are the dissertation's tables, i.e. our plants' truth): a missing file or key is an error
that names it (`MissingIdentification`)."""
import json
import os


class MissingIdentification(LookupError):
    """An identification file, or a parameter it should hold, is missing."""


def read(path, how):
    """The JSON identification file `path` (`how`: what writes it, for the error message)."""
    if not os.path.exists(path):
        raise MissingIdentification(f'{path} missing: {how}')
    with open(path) as fh:
        return json.load(fh)


def require(params, keys, source):
    """`params` if it holds every key of `keys`, else MissingIdentification naming the missing
    keys and `source` (the file or the function they should have come from)."""
    missing = [k for k in keys if k not in params]
    if missing:
        raise MissingIdentification(f'{source}: no {", ".join(missing)} (estimator parameters come from an '
                                    'identification only, never from the plant or the FMU\'s start values)')
    return params
