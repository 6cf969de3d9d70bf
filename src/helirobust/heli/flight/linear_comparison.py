"""Nonlinear flight against a linear prediction of the same scenario: per-channel differences."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...errors import InputError
from ...robust.exit_status import ExitStatus
from ...robust.named_signals import NamedSignals, named, readonly
from .results import NonlinearResult

__all__ = ["ChannelDifference", "LinearComparison", "compare_with_linear"]


@dataclass(frozen=True)
class ChannelDifference:
    """Nonlinear minus linear on one channel (deviations from trim, the channel's unit).

    Attributes
    ----------
    channel : str
    max_abs : float
        max |nonlinear - linear| over the compared samples.
    rms : float
        RMS of nonlinear - linear.
    peak_linear, peak_nonlinear : float
        max |linear| and max |nonlinear|: the scale of the response.
    n_compared : int
        Samples compared: those where the linear prediction is finite (NaN marks samples a linear run that
        stopped early did not reach).
    """

    channel: str
    max_abs: float
    rms: float
    peak_linear: float
    peak_nonlinear: float
    n_compared: int

    @property
    def relative_max(self) -> float:
        """``max_abs / peak_linear`` (inf where the linear prediction is identically zero and they differ; NaN
        where nothing was compared)."""
        if self.n_compared == 0:
            return math.nan
        if self.peak_linear > 0:
            return self.max_abs / self.peak_linear
        return 0.0 if self.max_abs == 0 else math.inf


@dataclass(frozen=True)
class LinearComparison:
    """The nonlinear histories beside a linear prediction, channel by channel.

    Attributes
    ----------
    t : ndarray
        Compared times (s): the nonlinear run's grid, up to its exit.
    nonlinear, linear : NamedSignals
        Deviations from trim on the compared channels.
    differences : dict
        channel -> :class:`ChannelDifference`.
    status : ExitStatus
        The nonlinear run's exit status (a comparison of a run that stopped early covers its samples only).
    """

    t: np.ndarray
    nonlinear: NamedSignals
    linear: NamedSignals
    differences: dict
    status: ExitStatus

    def summary(self) -> list[dict]:
        """One row per channel: channel, max_abs, rms, relative_max, peak_linear, peak_nonlinear."""
        return [{"channel": d.channel, "max_abs": d.max_abs, "rms": d.rms, "relative_max": d.relative_max,
                 "peak_linear": d.peak_linear, "peak_nonlinear": d.peak_nonlinear} for d in self.differences.values()]


def compare_with_linear(result: NonlinearResult, linear, *, t=None,
                        channels: Sequence[str] | None = None) -> LinearComparison:
    """Compare a nonlinear flight with a linear prediction of the same scenario and controller.

    Parameters
    ----------
    result : NonlinearResult
    linear : mapping name -> array, or NamedSignals
        The linear prediction as deviations from the trim (what a linear model about ``result.trim``
        produces), one array per channel: states (``u``, ``theta``, ...) or inputs (``delta_a``, ... compared
        with the applied inputs). NaN entries (a linear run that stopped early) are left out of the
        comparison.
    t : array_like, optional
        The linear prediction's time grid (s). Omitted: it must be the nonlinear run's grid (same length as
        ``result.t`` or longer, e.g. when the nonlinear run stopped early). Given and different: the linear
        arrays are interpolated linearly onto ``result.t``.
    channels : sequence of str, optional
        Channels to compare (default: every name in ``linear``).

    Returns
    -------
    LinearComparison
        Per-channel max and RMS differences over the nonlinear run's samples.

    Raises
    ------
    InputError
        On unknown channels, length mismatch, or a linear grid that does not cover the nonlinear one.
    """
    if not isinstance(result, NonlinearResult):
        raise InputError("result", f"expected a NonlinearResult, got {type(result).__name__}")
    lin = linear.as_dict() if isinstance(linear, NamedSignals) else dict(linear)
    chans = list(lin) if channels is None else [str(c) for c in channels]
    n = result.n_samples
    tn = np.asarray(result.t)
    nl_cols, li_cols, diffs = [], [], {}
    for ch in chans:
        if ch not in lin:
            raise InputError("channels", f"{ch!r} is not in the linear prediction (it has {', '.join(lin)})")
        y = np.asarray(lin[ch], dtype=float).ravel()
        if t is None:
            if y.size < n:
                raise InputError(f"linear.{ch}", f"has {y.size} samples, fewer than the nonlinear run's {n}; pass t")
            y = y[:n]
        else:
            tl = np.asarray(t, dtype=float).ravel()
            if tl.size != y.size:
                raise InputError(f"linear.{ch}", f"has {y.size} samples but t has {tl.size}")
            if tl[0] > tn[0] + 1e-12 or tl[-1] < tn[-1] - 1e-12:
                raise InputError("t", f"the linear grid [{tl[0]:g}, {tl[-1]:g}] s does not cover the nonlinear run "
                                      f"[{tn[0]:g}, {tn[-1]:g}] s")
            y = np.interp(tn, tl, y)
        x = result.deviation(ch)
        d = x - y
        ok = np.isfinite(y)  # a linear run that stopped first is compared where it exists
        if np.any(ok):
            diffs[ch] = ChannelDifference(ch, float(np.max(np.abs(d[ok]))), float(np.sqrt(np.mean(d[ok] ** 2))),
                                          float(np.max(np.abs(y[ok]))), float(np.max(np.abs(x[ok]))),
                                          int(np.sum(ok)))
        else:
            diffs[ch] = ChannelDifference(ch, math.nan, math.nan, math.nan, float(np.max(np.abs(x))), 0)
        nl_cols.append(x)
        li_cols.append(y)
    return LinearComparison(t=readonly(tn.copy()), nonlinear=named(chans, np.column_stack(nl_cols) if chans
                                                               else np.zeros((n, 0))),
                            linear=named(chans, np.column_stack(li_cols) if chans else np.zeros((n, 0))),
                            differences=diffs, status=result.status)
