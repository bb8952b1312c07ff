"""What the report's conclusion sentences rest on (issue 15, item 5): a comparison of two numbers
with a stated threshold for a tie, so that a sentence built on it says the opposite when the
numbers do. The sentences themselves are functions beside the sections that write them
(case_b.report, case_c.report, case_c.amdm); tests/test_report_claims.py feeds them both orders.

Rule: `a` against the reference `b` is 'lower' or 'higher' when they differ by more than `tol`
of |b|, else a 'tie'; `tol` is the standard error of the quantity where a run gives one
(`rmse_se`: an RMSE over n independent errors), else a tolerance stated in the sentence."""
import math

LOWER, HIGHER, TIE, UNKNOWN = 'lower', 'higher', 'tie', 'unknown'


def relative_difference(a, b):
    """(a - b) / |b| (NaN if either is not finite or b is 0)."""
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return math.nan
    return (a - b) / abs(b)


def order(a, b, tol):
    """'lower' | 'higher' | 'tie' of a against b: a tie when |a - b| <= tol |b|; 'unknown' when a
    number is missing (NaN)."""
    d = relative_difference(a, b)
    if not math.isfinite(d):
        return UNKNOWN
    if abs(d) <= tol:
        return TIE
    return LOWER if d < 0 else HIGHER


def rmse_se(n):
    """The relative standard error of an RMSE over n independent, normal errors, 1/sqrt(2n) (inf
    for n < 1): two RMSEs closer than this, relative to one of them, are not told apart."""
    return 1.0 / math.sqrt(2.0 * n) if n >= 1 else math.inf


def join(items, last='and'):
    """'a', 'a and b', 'a, b and c'."""
    items = list(items)
    if len(items) <= 1:
        return ''.join(items)
    return ', '.join(items[:-1]) + f' {last} ' + items[-1]
