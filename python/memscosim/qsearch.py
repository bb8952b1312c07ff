"""The search for an estimator's process noise Q shared by the identifications (case A:
covariance matching against the LDV; case C: mean NIS = 1, or covariance matching against the
PSD): a bisection in log10 Q, each step one run of the estimator over a training record."""


def log_bisect(evaluate, bounds, iters, root_above):
    """Bisection of the bracket `bounds` = (lo, hi) in log10 Q, `iters` halvings: at each midpoint
    m, `evaluate(m)` (a tuple: what the criterion measured there) and the bracket's lower end moves
    up to m if `root_above(value)` (the Q sought is larger), else its upper end down to m.
    Returns (log10 Q at the centre of the last bracket, [(m, *value) for each step])."""
    lo, hi = bounds
    trace = []
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        value = evaluate(mid)
        trace.append((mid, *value))
        if root_above(value):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi), trace
