"""Stability margins of a feedback loop: disk margins (loop at a time and multiloop) and classical gain and
phase margins per loop.

Loop convention
---------------
The plant ``G`` (``p`` outputs, ``m`` inputs) and the controller ``K`` (``p`` inputs, ``m`` outputs) are
connected as ``y = G u`` and ``u = sign * K y``. The default ``sign=-1`` is the usual negative feedback
``u = -K y``; pass ``sign=+1`` for a controller that already contains the minus sign (``u = K y``, e.g. a
controller returned by an H-infinity synthesis written for positive feedback). The loop transfer broken at the
plant input is ``L_i = -sign K G`` and at the plant output ``L_o = -sign G K``, so that the return difference is
``I + L`` and the sensitivity ``S = (I + L)^-1`` in both conventions.

Disk margins (Seiler, Packard & Gahinet, "An introduction to disk margins", IEEE Control Systems Magazine
40(5), 2020)
-------------------------------------------------------------------------------------------------------------
A multiplicative perturbation ``f`` of the loop (``L -> f L`` at one channel, or ``f_k`` on every channel) is
drawn from the disk ``D(alpha, sigma) = {(1 + (1 - sigma)/2 delta) / (1 - (1 + sigma)/2 delta) : |delta| <=
alpha}``; ``sigma`` is the skew (0, the default, gives the balanced disk whose gain range is symmetric in dB).
The disk margin is the largest ``alpha`` for which the loop stays stable for every ``f`` in the disk:

* one loop (SISO, or one channel with the others closed): ``alpha = 1 / ||S + (sigma - 1)/2||_inf`` (their
  Eq. 7), with ``S`` the sensitivity (the channel's diagonal entry ``S_kk``);
* all channels at once, each with its own ``f_k``: ``alpha = 1 / sup_omega mu(S + (sigma - 1)/2 I)`` for a
  diagonal complex-scalar structure (their Eq. 24), computed with :mod:`helirobust.robust.mu` (the upper bound
  of mu gives a guaranteed ``alpha``; its lower bound an ``alpha`` beyond which a destabilizing simultaneous
  perturbation exists).

From ``alpha`` follow a gain margin interval ``[gamma_min, gamma_max]`` (the real points of the disk) and a
phase margin (the largest phase of a unit-modulus point of the disk); each holds for variations of gain alone or
phase alone, and the disk holds for both together.

Classical margins
-----------------
Each loop is broken at one channel with the others closed; the SISO loop transfer is evaluated on a dense grid
and its crossings (``|L| = 1`` and ``L`` real negative) are refined by Brent's method: gain margins (upper and
lower factors ``1/|L|`` at the phase crossovers) and the phase margin at the gain crossovers
(Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed., Sec. 2.4.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np
import scipy.optimize
import slycot

from helirobust.errors import InputError, NumericalError
from helirobust.robust._ss import abcd, spectral_abscissa
from helirobust.robust.freqresp import default_grid
from helirobust.robust.mu import MuResult, UpperMethod, mu_analysis
from helirobust.robust.structure import Block, BlockStructure

__all__ = [
    "DiskMargin",
    "ClassicalMargins",
    "LoopMargins",
    "MultiloopDiskMargin",
    "MarginsReport",
    "disk_margin_from_alpha",
    "loop_disk_margins",
    "disk_margin_siso",
    "classical_margins",
    "loop_transfer",
    "sensitivity",
    "loop_at_a_time",
    "multiloop_disk_margin",
    "margins",
]

Location = Literal["input", "output"]


# --------------------------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DiskMargin:
    """A disk margin and the gain and phase margins it guarantees.

    Attributes
    ----------
    alpha : float
        Disk size (dimensionless); 0 when the nominal closed loop is unstable.
    skew : float
        Skew ``sigma`` of the disk (0: balanced).
    gain_margin_low, gain_margin_high : float
        Gain variation interval ``[gamma_min, gamma_max]`` (factors; ``gamma_min >= 0``, ``gamma_max`` may be inf).
    phase_margin_deg : float
        Phase variation tolerated, in degrees (in [0, 180]).
    frequency_rad_s : float
        Frequency (rad/s) where the disk margin is attained (``inf`` for a peak at infinite frequency, ``nan``
        for a margin computed from ``alpha`` alone or an unstable loop).
    """

    alpha: float
    skew: float
    gain_margin_low: float
    gain_margin_high: float
    phase_margin_deg: float
    frequency_rad_s: float

    @property
    def gain_margin_low_db(self) -> float:
        """``20 log10(gamma_min)`` (dB; -inf for 0)."""
        return float(20 * np.log10(self.gain_margin_low)) if self.gain_margin_low > 0 else -np.inf

    @property
    def gain_margin_high_db(self) -> float:
        """``20 log10(gamma_max)`` (dB)."""
        return float(20 * np.log10(self.gain_margin_high)) if np.isfinite(self.gain_margin_high) else np.inf


@dataclass(frozen=True)
class ClassicalMargins:
    """Classical margins of a SISO loop transfer ``L`` (negative feedback ``1 + L``).

    Attributes
    ----------
    gain_margin : float
        Smallest factor ``k > 1`` with ``1 + k L(j w) = 0`` at a phase crossover (inf if none).
    gain_margin_frequency_rad_s : float
        Its phase-crossover frequency (nan if none).
    lower_gain_margin : float
        Largest factor ``k < 1`` with ``1 + k L(j w) = 0`` (0 if none): the gain reduction that destabilizes a
        conditionally stable loop.
    lower_gain_margin_frequency_rad_s : float
    phase_margin_deg : float
        Smallest ``|180 + angle L(j w_c)|`` over the gain crossovers ``|L(j w_c)| = 1``, signed as
        ``angle(-L(j w_c))`` in degrees (inf if ``|L|`` never crosses 1).
    phase_margin_frequency_rad_s : float
        The gain-crossover frequency of the phase margin (nan if none).
    """

    gain_margin: float
    gain_margin_frequency_rad_s: float
    lower_gain_margin: float
    lower_gain_margin_frequency_rad_s: float
    phase_margin_deg: float
    phase_margin_frequency_rad_s: float

    @property
    def gain_margin_db(self) -> float:
        return float(20 * np.log10(self.gain_margin)) if np.isfinite(self.gain_margin) else np.inf


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one channel, the loop broken there and the other channels closed.

    Attributes
    ----------
    channel : str
        Signal name of the channel (a plant input for ``location="input"``, a plant output for "output").
    location : {"input", "output"}
    disk : DiskMargin
    classical : ClassicalMargins
    """

    channel: str
    location: str
    disk: DiskMargin
    classical: ClassicalMargins


@dataclass(frozen=True)
class MultiloopDiskMargin:
    """Disk margin for independent simultaneous perturbations of every channel at one location.

    Attributes
    ----------
    location : {"input", "output"}
    channels : tuple of str
    disk : DiskMargin
        From the guaranteed ``alpha = 1 / peak mu_upper``.
    alpha_destabilizing : float
        ``1 / peak mu_lower``: simultaneous perturbations of this size that destabilize were found.
    mu : MuResult
        The mu sweep of ``S + (sigma - 1)/2 I`` (structure: one complex scalar per channel).
    """

    location: str
    channels: tuple[str, ...]
    disk: DiskMargin
    alpha_destabilizing: float
    mu: MuResult


@dataclass(frozen=True)
class MarginsReport:
    """Every margin of a loop: loop at a time and multiloop, at the plant input and output.

    Attributes
    ----------
    sign : int
        Feedback sign convention used (``u = sign * K y``).
    skew : float
    closed_loop_stable : bool
    input_loops, output_loops : tuple of LoopMargins
        One per plant input (output) channel.
    input_multiloop, output_multiloop : MultiloopDiskMargin
    """

    sign: int
    skew: float
    closed_loop_stable: bool
    input_loops: tuple[LoopMargins, ...]
    output_loops: tuple[LoopMargins, ...]
    input_multiloop: MultiloopDiskMargin
    output_multiloop: MultiloopDiskMargin

    def summary(self) -> dict:
        """JSON-friendly dict (no mu arrays): per-loop disk and classical margins, multiloop disk margins."""

        def disk(d: DiskMargin) -> dict:
            return {"alpha": d.alpha, "gain_margin": [d.gain_margin_low, d.gain_margin_high],
                    "gain_margin_db": [d.gain_margin_low_db, d.gain_margin_high_db],
                    "phase_margin_deg": d.phase_margin_deg, "frequency_rad_s": d.frequency_rad_s}

        def loop(lm: LoopMargins) -> dict:
            c = lm.classical
            return {"channel": lm.channel, "disk": disk(lm.disk),
                    "classical": {"gain_margin": c.gain_margin, "gain_margin_db": c.gain_margin_db,
                                  "gain_margin_frequency_rad_s": c.gain_margin_frequency_rad_s,
                                  "lower_gain_margin": c.lower_gain_margin,
                                  "phase_margin_deg": c.phase_margin_deg,
                                  "phase_margin_frequency_rad_s": c.phase_margin_frequency_rad_s}}

        def multi(m: MultiloopDiskMargin) -> dict:
            return {"channels": list(m.channels), "disk": disk(m.disk), "alpha_destabilizing": m.alpha_destabilizing}

        return {"sign": self.sign, "skew": self.skew, "closed_loop_stable": self.closed_loop_stable,
                "input": {"loop_at_a_time": [loop(x) for x in self.input_loops],
                          "multiloop": multi(self.input_multiloop)},
                "output": {"loop_at_a_time": [loop(x) for x in self.output_loops],
                           "multiloop": multi(self.output_multiloop)}}


# --------------------------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------------------------


def _abcd(sys):
    return abcd(sys, field="system", continuous=True)[:4]


def _check_skew(skew: float) -> float:
    skew = float(skew)
    if not (-1.0 <= skew <= 1.0):
        raise InputError("skew", f"must be in [-1, 1] (0 is the balanced disk), got {skew}")
    return skew


def _check_sign(sign: int) -> int:
    if sign not in (-1, 1):
        raise InputError("sign", f"must be -1 (u = -K y) or +1 (u = K y), got {sign!r}")
    return int(sign)


def _check_pair(G, K):
    for name, s in (("G", G), ("K", K)):
        if not isinstance(s, control.StateSpace):
            raise InputError(name, f"must be a control.StateSpace, got {type(s).__name__}")
        if not s.isctime():
            raise InputError(name, "must be continuous-time")
    if K.ninputs != G.noutputs or K.noutputs != G.ninputs:
        raise InputError("K", f"must map the plant's {G.noutputs} outputs to its {G.ninputs} inputs; has "
                         f"{K.ninputs} inputs and {K.noutputs} outputs")


def _open_loop(G, K, location: Location, sign: int) -> control.StateSpace:
    """``L = -sign K G`` (input) or ``-sign G K`` (output) as a state space with the channel names kept."""
    if location == "input":
        L = control.series(G, K)  # K G
        names = list(G.input_labels)
    elif location == "output":
        L = control.series(K, G)  # G K
        names = list(G.output_labels)
    else:
        raise InputError("location", f"must be 'input' or 'output', got {location!r}")
    A, B, C, D = _abcd(L)
    return control.ss(A, B, -sign * C, -sign * D, inputs=names, outputs=names)


def _feedback_identity(L_abcd):
    """State-space data of ``S = (I + L)^-1``."""
    A, B, C, D = L_abcd
    p = D.shape[0]
    X = np.eye(p) + D
    try:
        Xi = np.linalg.inv(X)
    except np.linalg.LinAlgError as exc:
        from helirobust.errors import WellPosednessError

        raise WellPosednessError("I + L(inf) is singular: the feedback loop is ill-posed") from exc
    return A - B @ Xi @ C, B @ Xi, -Xi @ C, Xi


def _is_stable(A: np.ndarray) -> bool:
    return spectral_abscissa(A) < 0


def _hinf_peak(A, B, C, D) -> tuple[float, float]:
    """(peak gain, peak frequency rad/s) of a stable system, SLICOT AB13DD."""
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if n == 0:
        return float(np.linalg.norm(D, 2)), 0.0
    try:
        g, f = slycot.ab13dd("C", "I", "N", "D", n, m, p, A, np.eye(n), B, C, D)
    except Exception as exc:
        raise NumericalError(f"SLICOT AB13DD (H-infinity norm) failed: {exc}") from exc
    return float(g), float(f)


def _channel_names(G, location: Location) -> list[str]:
    return list(G.input_labels) if location == "input" else list(G.output_labels)


def _channel_index(G, channel, location: Location) -> int:
    names = _channel_names(G, location)
    if isinstance(channel, (int, np.integer)):
        if not 0 <= int(channel) < len(names):
            raise InputError("channel", f"index {channel} out of range for {len(names)} {location} channels")
        return int(channel)
    if channel not in names:
        raise InputError("channel", f"no plant {location} named {channel!r}; {location}s: {', '.join(names)}")
    return names.index(channel)


# --------------------------------------------------------------------------------------------------------------
# Disk margins
# --------------------------------------------------------------------------------------------------------------


def disk_margin_from_alpha(alpha: float, skew: float = 0.0, frequency_rad_s: float = np.nan) -> DiskMargin:
    """Gain and phase margins guaranteed by a disk margin ``alpha`` of skew ``sigma``.

    ``gamma_max = (1 + alpha (1 - sigma)/2) / (1 - alpha (1 + sigma)/2)`` (inf once the denominator is <= 0),
    ``gamma_min = max(0, (1 - alpha (1 - sigma)/2) / (1 + alpha (1 + sigma)/2))`` and
    ``cos(PM) = (2 - alpha^2 (a^2 + b^2)) / (2 + 2 alpha^2 a b)`` with ``a = (1 - sigma)/2``, ``b = (1 + sigma)/2``
    (the unit-modulus points ``f = exp(j phi)`` of the disk satisfy ``|f - 1| <= alpha |a + b f|``). For
    ``sigma = 0``: ``[(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)]`` and ``PM = 2 atan(alpha/2)``
    (Seiler, Packard & Gahinet 2020, Eqs. 3-5).
    """
    skew = _check_skew(skew)
    alpha = float(alpha)
    if not alpha >= 0:
        raise InputError("alpha", f"must be >= 0, got {alpha}")
    a, b = (1 - skew) / 2, (1 + skew) / 2
    den_hi = 1 - alpha * b
    g_hi = (1 + alpha * a) / den_hi if den_hi > 0 else np.inf
    g_lo = max(0.0, (1 - alpha * a) / (1 + alpha * b))
    c = (2 - alpha**2 * (a * a + b * b)) / (2 + 2 * alpha**2 * a * b)
    pm = float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    return DiskMargin(alpha, skew, float(g_lo), float(g_hi), pm, float(frequency_rad_s))


def disk_margin_siso(L, *, skew: float = 0.0) -> DiskMargin:
    """Disk margin of a SISO loop ``L`` in negative feedback (``1 + L``).

    ``alpha = 1 / ||S + (sigma - 1)/2||_inf`` with ``S = 1/(1 + L)``, the norm and its peak frequency from SLICOT
    AB13DD. An unstable closed loop has ``alpha = 0`` (and gains ``[1, 1]``, phase 0, frequency nan).

    Parameters
    ----------
    L : control.StateSpace or control.TransferFunction
        SISO continuous-time loop transfer.
    skew : float
        Disk skew ``sigma`` in [-1, 1]; 0 is the balanced disk.
    """
    skew = _check_skew(skew)
    A, B, C, D = _abcd(L)
    if B.shape[1] != 1 or C.shape[0] != 1:
        raise InputError("L", f"must be SISO, got {C.shape[0]} outputs and {B.shape[1]} inputs")
    As, Bs, Cs, Ds = _feedback_identity((A, B, C, D))
    if not _is_stable(As):
        return disk_margin_from_alpha(0.0, skew)
    g, f = _hinf_peak(As, Bs, Cs, Ds + (skew - 1) / 2)
    alpha = np.inf if g == 0 else 1.0 / g
    return disk_margin_from_alpha(alpha, skew, f)


# --------------------------------------------------------------------------------------------------------------
# Classical margins
# --------------------------------------------------------------------------------------------------------------


def _siso_response(A, B, C, D):
    n = A.shape[0]
    eye, Bc, d = np.eye(n), B.astype(complex), D[0, 0]

    def L(w):
        w = np.atleast_1d(np.asarray(w, dtype=float))
        if n == 0:
            return np.full(w.shape, d, dtype=complex)
        if w.size == 1:  # Brent's single points: the same solve without the batch's set-up
            return np.array([(C @ np.linalg.solve(1j * w[0] * eye - A, Bc))[0, 0] + d])
        # one batched solve for the whole grid
        M = 1j * w[:, None, None] * eye - A
        X = np.linalg.solve(M, np.broadcast_to(Bc, (w.size,) + B.shape))
        return (C @ X)[:, 0, 0] + d

    return L


def classical_margins(L, omega=None, *, n_grid: int = 2000) -> ClassicalMargins:
    """Gain and phase margins of a SISO loop transfer ``L`` (negative feedback ``1 + L``).

    Parameters
    ----------
    L : control.StateSpace or control.TransferFunction
        SISO continuous-time loop transfer.
    omega : array_like, optional
        Search grid (rad/s); default ``n_grid`` log-spaced points covering the poles and zeros of ``L``
        (:func:`~helirobust.robust.freqresp.default_grid`, widened by one decade each way).
    n_grid : int
        Grid size of the default grid.

    Notes
    -----
    A crossing between two grid points is bracketed by a sign change of ``Im L`` (phase crossover, with
    ``Re L < 0``) or of ``|L| - 1`` (gain crossover) and refined with Brent's method; crossings closer together
    than the grid spacing can be missed. ``omega = 0`` is checked when ``L(0)`` is finite.
    """
    A, B, C, D = _abcd(L)
    if B.shape[1] != 1 or C.shape[0] != 1:
        raise InputError("L", f"must be SISO, got {C.shape[0]} outputs and {B.shape[1]} inputs")
    if omega is None:
        sys = control.ss(A, B, C, D)
        g = default_grid(sys, n=n_grid, decades_margin=3.0)
        omega = g
    omega = np.unique(np.asarray(omega, dtype=float))
    omega = omega[omega > 0]
    if omega.size < 2:
        raise InputError("omega", "needs at least two positive frequencies")
    f = _siso_response(A, B, C, D)
    Lw = f(omega)
    gm_hi, w_hi, gm_lo, w_lo = np.inf, np.nan, 0.0, np.nan

    def phase_cross(w, val):
        nonlocal gm_hi, w_hi, gm_lo, w_lo
        if not (np.isfinite(val.real) and val.real < 0):
            return
        k = 1.0 / abs(val)
        if k > 1 and k < gm_hi:
            gm_hi, w_hi = k, w
        elif k < 1 and k > gm_lo:
            gm_lo, w_lo = k, w

    # omega = 0 (L(0) real for a real system)
    if A.shape[0] == 0 or np.linalg.cond(A) < 1e12:
        L0 = f(0.0)[0]
        if np.isfinite(L0) and L0.real < 0:
            phase_cross(0.0, L0)
    im = Lw.imag
    for k in range(len(omega) - 1):
        if im[k] == 0.0:
            phase_cross(omega[k], Lw[k])
        elif im[k] * im[k + 1] < 0:
            wc = scipy.optimize.brentq(lambda w: f(w)[0].imag, omega[k], omega[k + 1], xtol=1e-14, rtol=1e-13)
            phase_cross(wc, f(wc)[0])
    mag = np.abs(Lw) - 1.0
    pm, w_pm = np.inf, np.nan
    for k in range(len(omega) - 1):
        if mag[k] == 0.0 or mag[k] * mag[k + 1] < 0:
            wc = omega[k] if mag[k] == 0.0 else scipy.optimize.brentq(
                lambda w: abs(f(w)[0]) - 1.0, omega[k], omega[k + 1], xtol=1e-14, rtol=1e-13)
            p = float(np.degrees(np.angle(-f(wc)[0])))
            if abs(p) < abs(pm):
                pm, w_pm = p, wc
    return ClassicalMargins(float(gm_hi), float(w_hi), float(gm_lo), float(w_lo), float(pm), float(w_pm))


# --------------------------------------------------------------------------------------------------------------
# MIMO loops
# --------------------------------------------------------------------------------------------------------------


def sensitivity(G, K, *, location: Location = "input", sign: int = -1) -> control.StateSpace:
    """Sensitivity ``S = (I + L)^-1`` at the plant input (``L = -sign K G``) or output (``L = -sign G K``).

    Its state matrix is the closed-loop state matrix; the channels keep the plant's input (output) names.
    """
    _check_pair(G, K)
    sign = _check_sign(sign)
    L = _open_loop(G, K, location, sign)
    As, Bs, Cs, Ds = _feedback_identity(_abcd(L))
    names = list(L.input_labels)
    return control.ss(As, Bs, Cs, Ds, inputs=names, outputs=names)


def loop_transfer(G, K, channel, *, location: Location = "input", sign: int = -1) -> control.StateSpace:
    """SISO loop transfer of one channel, the loop broken there and every other channel closed.

    With ``P = sign K G`` (input) or ``sign G K`` (output) and ``E = I - e_k e_k^T``, the signal returning to the
    broken channel is ``c = P (E c + e_k v)``, so the loop transfer (negative-feedback convention, closing
    ``v = c`` means ``1 + L_k = 0``) is ``L_k = -e_k^T (I - P E)^-1 P e_k``. It satisfies
    ``S_kk = 1 / (1 + L_k)``.

    Parameters
    ----------
    G, K : control.StateSpace
        Plant and controller (see the module docstring for the sign convention).
    channel : str or int
        Plant input name (``location="input"``) or plant output name (``"output"``), or its index.
    """
    _check_pair(G, K)
    sign = _check_sign(sign)
    L = _open_loop(G, K, location, sign)
    k = _channel_index(G, channel, location)
    A, B, C, D = _abcd(L)
    P = (A, B, -C, -D)  # P = -L = sign K G (or sign G K)
    A, B, C, D = P
    n = D.shape[0]
    E = np.eye(n)
    E[k, k] = 0.0
    try:
        F = np.linalg.inv(np.eye(n) - D @ E)
    except np.linalg.LinAlgError as exc:
        from helirobust.errors import WellPosednessError

        raise WellPosednessError(f"the loop with channel {k} open is ill-posed (I - D E singular)") from exc
    ek = np.zeros((n, 1))
    ek[k, 0] = 1.0
    At = A + B @ E @ F @ C
    Bt = B @ (E @ F @ D + np.eye(n)) @ ek
    Ct = (F @ C)[k:k + 1, :]
    Dt = (F @ D @ ek)[k:k + 1, :]
    name = _channel_names(G, location)[k]
    return control.ss(At, Bt, -Ct, -Dt, inputs=[name], outputs=[name])


def loop_at_a_time(G, K, *, location: Location = "input", sign: int = -1, skew: float = 0.0,
                   omega=None) -> tuple[LoopMargins, ...]:
    """Disk and classical margins of each channel in turn, the others closed.

    The disk margin uses ``S_kk`` (the diagonal entry of the sensitivity at ``location``); the classical margins
    the broken-loop transfer of :func:`loop_transfer`.

    Parameters
    ----------
    G, K : control.StateSpace
    location : {"input", "output"}
    sign : {-1, +1}
        Feedback convention ``u = sign * K y``.
    skew : float
        Disk skew in [-1, 1].
    omega : array_like, optional
        Search grid of the classical margins (rad/s).
    """
    disks = loop_disk_margins(G, K, location=location, sign=sign, skew=skew)
    return tuple(LoopMargins(name, location, disk,
                             classical_margins(loop_transfer(G, K, k, location=location, sign=sign), omega))
                 for k, (name, disk) in enumerate(zip(_channel_names(G, location), disks)))


def loop_disk_margins(G, K, *, location: Location = "input", sign: int = -1, skew: float = 0.0
                      ) -> tuple[DiskMargin, ...]:
    """The loop-at-a-time disk margins alone (the disk part of :func:`loop_at_a_time`, without the classical
    margins' frequency search): per channel ``alpha = 1 / ||S_kk + (skew - 1)/2||_inf`` (Seiler, Packard &
    Gahinet 2020, Eq. 7), zero when the closed loop is unstable."""
    skew = _check_skew(skew)
    S = sensitivity(G, K, location=location, sign=sign)
    As, Bs, Cs, Ds = _abcd(S)
    stable = _is_stable(As)
    out = []
    for k in range(len(_channel_names(G, location))):
        if stable:
            g, f = _hinf_peak(As, Bs[:, k:k + 1], Cs[k:k + 1, :], Ds[k:k + 1, k:k + 1] + (skew - 1) / 2)
            out.append(disk_margin_from_alpha(np.inf if g == 0 else 1.0 / g, skew, f))
        else:
            out.append(disk_margin_from_alpha(0.0, skew))
    return tuple(out)


def multiloop_disk_margin(G, K, *, location: Location = "input", sign: int = -1, skew: float = 0.0,
                          omega=None, extra_frequencies=(), method: UpperMethod = "dg", refine: bool = True,
                          rng: np.random.Generator | None = None, n_random_starts: int = 2) -> MultiloopDiskMargin:
    """Disk margin for simultaneous independent perturbations ``f_k`` of every channel at ``location``.

    ``alpha = 1 / sup_omega mu_Delta(S + (sigma - 1)/2 I)`` with ``Delta`` diagonal complex (one scalar per
    channel), Seiler, Packard & Gahinet (2020), Sec. "Multiloop disk margins". The mu sweep
    (:func:`~helirobust.robust.mu.mu_analysis`) refines its peak in frequency.

    Parameters
    ----------
    G, K, location, sign, skew
        As in :func:`margins`.
    omega : array_like, optional
        Grid of the mu sweep (rad/s); ``inf`` is always added (the peak of ``S - I/2`` is often there).
    extra_frequencies : sequence of float
        Frequencies added to the grid, e.g. the peaks of the loop-at-a-time margins: ``mu(S - I/2) >=
        |S_kk - 1/2|`` (a perturbation of one channel is in the structure), so with them on the grid the
        multiloop margin never exceeds the loop-at-a-time one, however coarse the grid.
    method : {"dg", "auto", "ab13md"}
        Mu upper bound (:func:`~helirobust.robust.mu.mu_bounds`). The default is our D-G iteration: SLICOT
        AB13MD (which "auto" tries first for complex scalars) was seen not to return on an 8-channel loop.
    refine : bool
        Refine the peak in frequency.
    rng, n_random_starts
        Extra random starts of the mu lower bound.
    """
    skew = _check_skew(skew)
    S = sensitivity(G, K, location=location, sign=sign)
    As, Bs, Cs, Ds = _abcd(S)
    names = tuple(_channel_names(G, location))
    if not _is_stable(As):
        raise NumericalError("the nominal closed loop is unstable: its disk margins are zero (stabilize it first)")
    E = control.ss(As, Bs, Cs, Ds + (skew - 1) / 2 * np.eye(len(names)))
    st = BlockStructure(tuple(Block.complex(f"f_{n}") for n in names))
    if omega is None:
        omega = default_grid(G, K, n=200)
    extra = [abs(float(f)) for f in extra_frequencies if f is not None and not math.isnan(float(f))]
    omega = np.union1d(np.asarray(omega, dtype=float), [np.inf] + extra)
    res = mu_analysis(E, st, omega, method=method, refine=refine, rng=rng, n_random_starts=n_random_starts)
    alpha = np.inf if res.peak_upper == 0 else 1.0 / res.peak_upper
    alpha_d = np.inf if res.peak_lower == 0 else 1.0 / res.peak_lower
    return MultiloopDiskMargin(location, names, disk_margin_from_alpha(alpha, skew, res.peak_frequency_rad_s),
                               float(alpha_d), res)


def margins(G, K, *, sign: int = -1, skew: float = 0.0, omega=None, method: UpperMethod = "dg",
            rng: np.random.Generator | None = None) -> MarginsReport:
    """All margins of the loop ``y = G u``, ``u = sign * K y``: loop at a time and multiloop, input and output.

    Parameters
    ----------
    G : control.StateSpace
        Plant, ``p`` outputs by ``m`` inputs, with named signals (the channel names of the report).
    K : control.StateSpace
        Controller from the ``p`` plant outputs to the ``m`` plant inputs.
    sign : {-1, +1}
        ``-1``: ``u = -K y`` (negative feedback, the default); ``+1``: ``u = K y``.
    skew : float
        Disk skew in [-1, 1] (0: balanced, Seiler et al. 2020).
    omega : array_like, optional
        Frequency grid (rad/s) for the multiloop mu sweeps and the classical-margin search.
    method : {"dg", "auto", "ab13md"}
        Mu upper bound of the multiloop margins (see :func:`multiloop_disk_margin`).
    rng : numpy.random.Generator, optional
        Extra random starts for the mu lower bound.

    Raises
    ------
    NumericalError
        If the nominal closed loop is unstable.
    """
    _check_pair(G, K)
    sign = _check_sign(sign)
    skew = _check_skew(skew)
    S = sensitivity(G, K, location="input", sign=sign)
    stable = _is_stable(_abcd(S)[0])
    if not stable:
        raise NumericalError("the nominal closed loop is unstable: its margins are zero; check the feedback sign "
                             f"(sign={sign} means u = {'-' if sign < 0 else '+'}K y)")
    grid = default_grid(G, K, n=200) if omega is None else omega
    li = loop_at_a_time(G, K, location="input", sign=sign, skew=skew, omega=omega)
    lo = loop_at_a_time(G, K, location="output", sign=sign, skew=skew, omega=omega)

    def multi(location: Location, loops: tuple[LoopMargins, ...]) -> MultiloopDiskMargin:
        return multiloop_disk_margin(G, K, location=location, sign=sign, skew=skew, omega=grid, method=method,
                                     extra_frequencies=[lm.disk.frequency_rad_s for lm in loops], rng=rng)

    return MarginsReport(sign=sign, skew=skew, closed_loop_stable=stable, input_loops=li, output_loops=lo,
                         input_multiloop=multi("input", li), output_multiloop=multi("output", lo))
