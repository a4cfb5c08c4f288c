"""A bracketed 1-D root finder that evaluates several trial points per round, for expensive and
slightly noisy functions (one DEM simulation per point).

``find_root(batch, u0, h0, lo, hi, ...)`` drives ``h(u)`` into ``[-aim_lo, aim_hi]`` (``h`` is
``log(value / target)`` and ``u`` the parameter or its logarithm). Each round evaluates ``probes``
points at once through ``batch(list_of_u) -> list_of_h`` (``None`` for a failed point):

1. bracketing: from the start point, a secant / prior-slope step towards the root, fanned out
   over ``probes`` step lengths (or both directions when the slope is unknown), expanding x2
   per round, clipped to the bounds, until ``h`` changes sign;
2. refinement: Illinois-modified regula falsi (the safeguarded secant of Dowell & Jarratt;
   superlinear, never leaves the bracket) plus ``probes - 1`` equispaced interior points (a
   parallel k-section), keeping the tightest sign-changing pair.

It stops when a point lies in the aimed band (the goal: each point costs a simulation), when the
bracket is narrower than ``xtol``, when ``max_evals`` points are spent, or when both bounds are
evaluated without a sign change (the target cannot be reached within the bounds).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["RootResult", "find_root"]


@dataclass
class RootResult:
    u: float
    h: float
    reason: str                      # "in_band", "xtol", "max_evals", "unreachable", "budget"
    points: list = field(default_factory=list)  # (u, h) in evaluation order
    slope: float | None = None


def find_root(batch, u0: float, h0: float, lo: float, hi: float, *, band=(0.05, 0.05),
              probes: int = 1, slope: float | None = None, xtol: float = 1e-3,
              max_evals: int = 30) -> RootResult:
    """Drive ``h`` into ``[-band[0], band[1]]`` over ``u`` in ``[lo, hi]``; see the module doc.

    ``slope`` is a prior estimate of dh/du (e.g. 1 for a strength on a log scale: the peak load
    is roughly proportional to the strength); ``None`` probes both directions."""
    pts: dict[float, float] = {u0: h0}
    order = [(u0, h0)]
    probes = max(1, int(probes))
    evals = 0

    def inband(h):
        return h is not None and -band[0] <= h <= band[1]

    def best():
        good = [(abs(h), u) for u, h in pts.items() if h is not None]
        _, u = min(good)
        return u, pts[u]

    def result(reason):
        u, h = best()
        return RootResult(u, h, reason, order, est_slope())

    def est_slope():
        """dh/du by least squares over every point (robust to noise, unlike the secant of the
        two closest points); the prior while fewer than two points are known."""
        good = [(u, h) for u, h in pts.items() if h is not None]
        if len(good) < 2:
            return slope
        mu = sum(u for u, _ in good) / len(good)
        mh = sum(h for _, h in good) / len(good)
        suu = sum((u - mu) ** 2 for u, _ in good)
        if suu <= 0:
            return slope
        return sum((u - mu) * (h - mh) for u, h in good) / suu

    def run(us):
        nonlocal evals
        us = [min(max(u, lo), hi) for u in us]
        fresh = []
        for u in us:
            if all(abs(u - v) > 1e-12 * max(1.0, abs(v)) for v in list(pts) + fresh):
                fresh.append(u)
        fresh = fresh[:max(0, max_evals - evals)]
        if not fresh:
            return []
        hs = batch(fresh)
        evals += len(fresh)
        for u, h in zip(fresh, hs):
            if h is not None and not math.isfinite(h):
                h = None
            pts[u] = h
            order.append((u, h))
        return fresh

    if inband(h0):
        return result("in_band")
    # ---- bracketing
    step_mult = 1.0
    while True:
        good = sorted((u, h) for u, h in pts.items() if h is not None)
        if any(inband(h) for _, h in good):
            return result("in_band")
        bracket = _bracket(good)
        if bracket is not None:
            break
        if evals >= max_evals:
            return result("max_evals")
        ub, hb = best()
        s = est_slope()
        if s is not None and s != 0 and math.isfinite(s):
            d = -hb / s
            if (d > 0 and ub >= hi) or (d < 0 and ub <= lo):
                return result("unreachable")
            factors = _fan(probes, step_mult)
            cand = [ub + f * d for f in factors]
        else:
            width = 0.1 * (hi - lo) * step_mult
            cand = []
            for j in range(1, probes + 1):
                k = (j + 1) // 2
                cand.append(ub + (k if j % 2 else -k) * width)
            if probes == 1:
                cand = [ub + width if ub + width <= hi else ub - width]
        before = abs(hb)
        if not run(cand):
            return result("unreachable")
        # keep secant-length steps while they make progress; expand when they do not
        step_mult = 1.0 if abs(best()[1]) < 0.7 * before else 2.0 * step_mult
    # ---- refinement
    (a, fa), (b, fb) = bracket
    side = 0
    while True:
        if b - a < xtol:
            return result("xtol")
        if evals >= max_evals:
            return result("max_evals")
        x = b - fb * (b - a) / (fb - fa)
        x = min(max(x, a + 0.01 * (b - a)), b - 0.01 * (b - a))
        cand = [x] + [a + (b - a) * i / probes for i in range(1, probes)]
        if not run(cand):
            return result("xtol")
        good = sorted((u, h) for u, h in pts.items() if h is not None and a <= u <= b)
        if any(inband(h) for _, h in good):
            return result("in_band")
        nb = _bracket(good)
        if nb is None:  # only failed points inside: give up here
            return result("max_evals")
        (na, nfa), (nbb, nfb) = nb
        # Illinois: if the same end survives twice, halve its function value
        if nbb == b and na != a:
            side_now = 1
        elif na == a and nbb != b:
            side_now = -1
        else:
            side_now = 0
        if side_now != 0 and side_now == side:
            if side_now == 1:
                nfb = fb / 2 if nbb == b else nfb
            else:
                nfa = fa / 2 if na == a else nfa
        side = side_now
        (a, fa), (b, fb) = (na, nfa), (nbb, nfb)


def _fan(probes: int, mult: float) -> list[float]:
    """Step-length factors of one bracketing round: 1 (the secant step), then longer and shorter."""
    base = [1.0, 1.5, 0.7, 2.0, 0.5, 3.0, 0.35, 4.0]
    out = base[:probes] if probes <= len(base) else base + [4.0 * 1.5 ** k for k in range(1, probes - 7)]
    return [f * mult for f in out]


def _bracket(good):
    """The adjacent sign-changing pair with the smallest interval, or None (``good`` sorted by u)."""
    best = None
    for (ua, ha), (ub, hb) in zip(good, good[1:]):
        if (ha < 0) != (hb < 0):
            if best is None or ub - ua < best[1][0] - best[0][0]:
                best = ((ua, ha), (ub, hb))
    return best
