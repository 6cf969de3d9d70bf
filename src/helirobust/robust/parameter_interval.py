"""The interval of a scalar parameter over which a check holds, found by a scan outward from the nominal value
and a bisection at each edge.

A robustness margin of an affine uncertain model (mu, the exact real-parameter scan) says how far the *model*
may move; the question a user asks is how far the *parameter* may move with the system still acceptable, judged
each time on the system rebuilt at that value (for a nonlinear plant, re-trimmed and re-linearized). The check is a
function ``check(value) -> (failure, detail)``: ``failure`` is ``None`` where the check holds, otherwise a short
word saying why not (``"instability"``, ``"trim"``, ``"physical"``, ...), ``detail`` a sentence.

:func:`parameter_interval` evaluates ``check`` at ``nominal + s f |nominal|`` for the scan fractions ``f`` of
each side ``s = -1, +1`` in increasing order, up to the physical limit of that side. At the first failure it
bisects between the last value that held and the one that failed until they are ``rtol |nominal|`` apart;
the edge is the last value that held, bounded by the failure found just beyond it. A side that holds at every
scanned value up to its limit is bounded by the limit: ``"physical"`` where the side has a physical limit (the
scan ends on it when the limit is itself a physical value, within ``rtol |nominal|`` of it when it is not, as a
mass of 0), ``"scan"`` where it has none and the check holds up to the scan's largest value. The check is
assumed to fail at most once between two scanned values (a gap narrower than the scan spacing can be missed;
the fractions are the resolution).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

from ..errors import InputError

__all__ = ["IntervalEdge", "ParameterInterval", "parameter_interval", "DEFAULT_DOWN_FRACTIONS",
           "DEFAULT_UP_FRACTIONS"]

#: Default scan fractions below the nominal (of |nominal|; 0.99 is 1 % of a positive nominal).
DEFAULT_DOWN_FRACTIONS: tuple[float, ...] = (0.25, 0.5, 0.75, 0.9, 0.99)
#: Default scan fractions above the nominal (9 is ten times a positive nominal).
DEFAULT_UP_FRACTIONS: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 9.0)

Check = Callable[[float], "tuple[str | None, str]"]


@dataclass(frozen=True)
class IntervalEdge:
    """One end of the interval.

    Attributes
    ----------
    value : float
        The outermost value at which the check held (the interval's end on this side).
    bounded_by : str
        The failure just beyond ``value`` (``"instability"``, ``"trim"``, ...), ``"physical"`` (the side's
        physical limit reached, the check holding up to it) or ``"scan"`` (no failure up to the scan's largest
        value).
    outside : float or None
        The nearest value found where the check failed (None for a ``"physical"`` or ``"scan"`` end).
    limit : float
        The side's physical limit (``-inf`` or ``inf`` for none).
    detail : str
        The check's sentence at ``outside`` (or what bounds the side).
    """

    value: float
    bounded_by: str
    outside: float | None
    limit: float
    detail: str

    def summary(self) -> dict:
        return {"value": self.value, "bounded_by": self.bounded_by, "outside": self.outside,
                "limit": None if math.isinf(self.limit) else self.limit, "detail": self.detail}


@dataclass(frozen=True)
class ParameterInterval:
    """The interval ``[low.value, high.value]`` around ``nominal`` where the check holds.

    ``nominal_failure`` is the check's failure at the nominal value itself (then both edges are the nominal,
    bounded by it, and the interval is empty).
    """

    nominal: float
    low: IntervalEdge
    high: IntervalEdge
    evaluations: int
    nominal_failure: str | None = None

    @property
    def empty(self) -> bool:
        return self.nominal_failure is not None


def _check_fractions(name: str, fractions: Sequence[float]) -> tuple[float, ...]:
    try:
        out = tuple(sorted(float(f) for f in fractions))
    except (TypeError, ValueError):
        raise InputError(name, f"expected a sequence of positive numbers, got {fractions!r}") from None
    if not out or any(not (math.isfinite(f) and f > 0) for f in out):
        raise InputError(name, f"expected positive finite fractions, got {list(fractions)}")
    return out


def parameter_interval(check: Check, nominal: float, *, low_limit: float = -math.inf, high_limit: float = math.inf,
                       low_inclusive: bool = False, high_inclusive: bool = False,
                       down: Sequence[float] = DEFAULT_DOWN_FRACTIONS, up: Sequence[float] = DEFAULT_UP_FRACTIONS,
                       rtol: float = 1e-2) -> ParameterInterval:
    """Scan outward from ``nominal`` and bisect each edge (see the module docstring).

    Parameters
    ----------
    check : callable
        ``check(value) -> (failure or None, detail)``.
    nominal : float
        Nonzero nominal value (the scan steps are fractions of ``|nominal|``).
    low_limit, high_limit : float
        Physical limits of the parameter (``-inf``/``inf``: none).
    low_inclusive, high_inclusive : bool
        The limit itself is a physical value (checked; e.g. a stiffness of 0) or not (e.g. a mass of 0).
    down, up : sequence of float
        Scan fractions of ``|nominal|`` below and above the nominal.
    rtol : float
        The bisection stops when the bracket is narrower than ``rtol |nominal|``.

    Returns
    -------
    ParameterInterval
    """
    nominal = float(nominal)
    if not (math.isfinite(nominal) and nominal != 0.0):
        raise InputError("nominal", f"must be a finite nonzero number, got {nominal!r}")
    if not (low_limit < nominal < high_limit):
        raise InputError("nominal", f"{nominal:g} must lie inside the limits ({low_limit:g}, {high_limit:g})")
    if not (0 < float(rtol) < 1):
        raise InputError("rtol", f"must be in (0, 1), got {rtol!r}")
    scale = abs(nominal)
    count = [0]

    def run(v: float) -> tuple[str | None, str]:
        count[0] += 1
        return check(v)

    fail0, detail0 = run(nominal)
    if fail0 is not None:
        edge = IntervalEdge(nominal, fail0, nominal, math.nan, detail0)
        return ParameterInterval(nominal, edge, edge, count[0], nominal_failure=fail0)

    def side(sign: int, fractions: tuple[float, ...], limit: float, inclusive: bool) -> IntervalEdge:
        values = [v for v in (nominal + sign * f * scale for f in fractions) if (v - limit) * sign < 0]
        if math.isfinite(limit):   # scan up to the limit: on it, or within rtol |nominal| of an exclusive one
            last = limit if inclusive else limit - sign * rtol * scale
            values = [v for v in values if (v - last) * sign < 0] + ([last] if (last - nominal) * sign > 0 else [])
        inside = nominal
        for v in values:
            fail, detail = run(v)
            if fail is None:
                inside = v
                continue
            outside = v
            while abs(outside - inside) > rtol * scale:
                mid = 0.5 * (inside + outside)
                f_mid, d_mid = run(mid)
                if f_mid is None:
                    inside = mid
                else:
                    outside, fail, detail = mid, f_mid, d_mid
            return IntervalEdge(inside, fail, outside, limit, detail)
        if math.isfinite(limit):
            how = "reached" if inclusive else f"approached to {inside:g}"
            return IntervalEdge(inside, "physical", None, limit, f"the physical limit {limit:g} {how}; the check "
                                                                   "holds up to it")
        return IntervalEdge(inside, "scan", None, limit, f"the check holds up to {inside:g}, the scan's last value")

    low = side(-1, _check_fractions("down", down), float(low_limit), bool(low_inclusive))
    high = side(+1, _check_fractions("up", up), float(high_limit), bool(high_inclusive))
    return ParameterInterval(nominal, low, high, count[0])
