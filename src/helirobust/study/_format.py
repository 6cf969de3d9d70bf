"""Numbers for the report's prose and summary.json: significant digits, decibels, JSON-safe floats, resonance
peaks, modes and units of signals."""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import find_peaks

from ..heli.signals import UNITS

__all__ = ["db", "disk_text", "finite", "fmt", "peaks", "modes", "unit"]


def db(x) -> np.ndarray:
    """20 log10 of an absolute gain (dB); zero gains give -inf."""
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.asarray(x, dtype=float))


def finite(x) -> float | None:
    """A float, or None for NaN/inf/None (JSON has no NaN)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def fmt(x, digits: int = 3, unit: str = "") -> str:
    """A number for prose: 3 significant digits (powers of ten as ×10⁻⁵), an em dash for a missing value,
    infinity as ∞, a true minus sign."""
    if x is None:
        return "—"
    x = float(x)
    if math.isnan(x):
        return "—"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    text = f"{x:.{digits}g}"
    if "e" in text:
        mant, exp = text.split("e")
        text = f"{mant}×10{str(int(exp)).translate(_SUPERSCRIPT)}"
    text = text.replace("-", "−")
    return f"{text} {unit}".rstrip() if unit else text


def disk_text(alpha, skew: float = 0.0) -> str:
    """A disk margin with the gain and phase margins it guarantees, as MATLAB's ``diskmargin`` states them:
    ``"1.09 (±10.6 dB, 57°)"``; both gain sides when they differ (``"−4 / +6 dB"``), an em dash when missing
    (:func:`helirobust.robust.margins.disk_margin_from_alpha`)."""
    from ..robust.margins import disk_margin_from_alpha

    if alpha is None or not math.isfinite(float(alpha)) or float(alpha) < 0:
        return fmt(alpha)
    d = disk_margin_from_alpha(float(alpha), float(skew))
    lo, hi = d.gain_margin_low_db, d.gain_margin_high_db
    gain = (f"±{fmt(hi)}" if math.isfinite(hi) and abs(hi + lo) <= 0.005 * max(abs(hi), 1.0)
            else f"{fmt(lo)} / +{fmt(hi)}")
    return f"{fmt(alpha)} ({gain} dB, {fmt(d.phase_margin_deg)}°)"


def peaks(omega: np.ndarray, gain_db: np.ndarray, prominence_db: float) -> list[tuple[float, float, float]]:
    """Resonance peaks of a curve in dB: (frequency rad/s, level dB, prominence dB), by prominence."""
    idx, props = find_peaks(np.asarray(gain_db, float), prominence=prominence_db)
    out = [(float(omega[i]), float(gain_db[i]), float(p)) for i, p in zip(idx, props["prominences"])]
    return sorted(out, key=lambda r: -r[2])


def modes(eigenvalues: np.ndarray) -> list[dict]:
    """Eigenvalues as modes: one row per real root or complex pair (upper half), with w_n and zeta."""
    rows = []
    for lam in eigenvalues:
        if lam.imag < -1e-12:
            continue
        wn = abs(lam)
        rows.append({"re": float(lam.real), "im": float(lam.imag), "wn_rad_s": float(wn),
                     "zeta": float(-lam.real / wn) if wn > 0 else None})
    return rows


def unit(name: str) -> str:
    """The SI unit of a signal (empty when unknown)."""
    return UNITS.get(name, "")
