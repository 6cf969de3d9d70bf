"""Settings of a mu-synthesis design: the ``[synthesis.musyn]`` table of a design file.

A design file with ``[synthesis] method = "musyn"`` is first designed by H-infinity synthesis as usual (SLICOT
solver; the result is the starting point, iteration 1) and then redesigned by D-K iteration against the
multi-parameter uncertainty (:mod:`helirobust.heli.mu_design`, docs/robustness.md). The table::

    [synthesis.musyn]
    parameters = { "mass.m" = 0.2, "inertia.I_xx" = 0.2, "inertia.I_yy" = 0.2, "main_rotor.K_beta" = 0.2,
                   "flapping.gamma_fb" = 0.2 }   # airframe parameter -> relative half range
    rank_rtol = 1e-3         # relative rank tolerance of each parameter's affine term
    unmodelled = true        # input-multiplicative unmodelled dynamics (covers the servos)
    r0 = 0.05                # its low-frequency relative size
    servo_range = 0.3        # the servo natural frequency range its weight covers (+-30 %)
    r_inf = 2.0              # its high-frequency relative size
    delay_s = 0.0            # s, a transport delay it covers too (the flight computer's sample and hold)
    performance_level = "weights"   # "weights": ||z/w|| < 1, the weights' bounds; "gamma": < the H-inf gamma
    order = 2                # D-scale order, or "auto" (one order for all), or "per-block"
    max_order = 4            # highest order "auto" and "per-block" try
    max_iter = 5             # iterations, the H-infinity start included
    tol = 0.005              # stop when the peak mu improves by less than this fraction
    gamma_rel = 1.01         # back-off of each K-step
    omega_min = 1e-3         # rad/s, grid of the D-steps
    omega_max = 1e3
    n_frequencies = 40
    check_frequencies = 20   # grid of the independent mixed-mu verification (plus omega = 0)
    reduction_tol = 0.05     # allowed rise of the verified mu peak by order reduction
    time_limit_s = 300.0     # s, limit on the D-K iteration
    flight_scenario = ""     # scenario preset of the worst-case flights; "" chooses by the tracked outputs
    sample_time_s = 0.01     # optional: the D-K iteration on the plant sampled at this period (ZOH) for the
                             # flight computer; the mu controller is then discrete (omega_max below pi/sample_time_s)

Every key is optional; unknown keys and out-of-range values are errors naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ...config import check_keys, get_bool, get_int, get_number, get_str, get_table
from ...errors import ConfigError
from ..uncertain_plant import DEFAULT_PARAMETERS as DEFAULT_MUSYN_PARAMETERS

__all__ = ["MuSynthesisSettings", "parse_musyn_settings", "DEFAULT_MUSYN_PARAMETERS"]
_KEYS = ("parameters", "rank_rtol", "unmodelled", "r0", "servo_range", "r_inf", "delay_s", "performance_level",
         "order", "max_order", "max_iter", "tol", "gamma_rel", "omega_min", "omega_max", "n_frequencies",
         "check_frequencies", "reduction_tol", "time_limit_s", "flight_scenario", "sample_time_s")
_LEVELS = ("weights", "gamma")


@dataclass(frozen=True)
class MuSynthesisSettings:
    """Settings of the D-K iteration and of its checks (see the module docstring for each field)."""

    parameters: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_MUSYN_PARAMETERS))
    rank_rtol: float = 1e-3
    unmodelled: bool = True
    r0: float = 0.05
    servo_range: float = 0.3
    r_inf: float = 2.0
    delay_s: float = 0.0
    performance_level: str = "weights"
    order: int | str = 2
    max_order: int = 4
    max_iter: int = 5
    tol: float = 5e-3
    gamma_rel: float = 1.01
    omega_min: float = 1e-3
    omega_max: float = 1e3
    n_frequencies: int = 40
    check_frequencies: int = 20
    reduction_tol: float = 0.05
    time_limit_s: float = 300.0
    flight_scenario: str = ""
    sample_time_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The ``[synthesis.musyn]`` table (JSON- and TOML-ready)."""
        return {"parameters": dict(self.parameters), "rank_rtol": self.rank_rtol, "unmodelled": self.unmodelled,
                "r0": self.r0, "servo_range": self.servo_range, "r_inf": self.r_inf, "delay_s": self.delay_s,
                "performance_level": self.performance_level,
                "order": self.order, "max_order": self.max_order, "max_iter": self.max_iter, "tol": self.tol,
                "gamma_rel": self.gamma_rel, "omega_min": self.omega_min, "omega_max": self.omega_max,
                "n_frequencies": self.n_frequencies, "check_frequencies": self.check_frequencies,
                "reduction_tol": self.reduction_tol, "time_limit_s": self.time_limit_s,
                "flight_scenario": self.flight_scenario,
                **({} if self.sample_time_s is None else {"sample_time_s": self.sample_time_s})}

    @property
    def omega(self) -> np.ndarray:
        """Grid of the D-steps (rad/s)."""
        return np.logspace(math.log10(self.omega_min), math.log10(self.omega_max), int(self.n_frequencies))

    @property
    def check_omega(self) -> np.ndarray:
        """Grid of the independent verification (rad/s), ``omega = 0`` included; for a sampled design its
        points below 0.9 times the Nyquist frequency ``pi/sample_time_s`` and 0.9 and 0.99 times it."""
        w = np.logspace(math.log10(self.omega_min), math.log10(self.omega_max), int(self.check_frequencies))
        if self.sample_time_s is not None:
            nyq = math.pi / self.sample_time_s
            w = np.union1d(w[w < 0.9 * nyq], [0.9 * nyq, 0.99 * nyq])
        return np.union1d(w, [0.0])

    @property
    def continuous_check_omega(self) -> np.ndarray:
        """The verification grid of a continuous loop (the H-infinity start of a sampled design is checked on
        its continuous loop too): :attr:`check_omega` without the sampled design's cut."""
        w = np.logspace(math.log10(self.omega_min), math.log10(self.omega_max), int(self.check_frequencies))
        return np.union1d(w, [0.0])


def parse_musyn_settings(table: Mapping[str, Any], source: str | None = None) -> MuSynthesisSettings:
    """Validate a ``[synthesis.musyn]`` table."""
    f = "synthesis.musyn"
    check_keys(table, _KEYS, f, source)
    params = get_table(table, "parameters", f, source, dict(DEFAULT_MUSYN_PARAMETERS))
    if not params:
        raise ConfigError(f"{f}.parameters", "needs at least one uncertain parameter", source)
    clean = {}
    for k in params:
        clean[str(k)] = get_number(params, k, f"{f}.parameters", source, positive=True, hi=0.9)
    order = table.get("order", 2)
    if order not in ("auto", "per-block"):
        order = get_int(table, "order", f, source, 2, lo=0, hi=8)
    s = MuSynthesisSettings(
        parameters=clean,
        rank_rtol=get_number(table, "rank_rtol", f, source, 1e-3, positive=True, hi=0.5),
        unmodelled=get_bool(table, "unmodelled", f, source, True),
        r0=get_number(table, "r0", f, source, 0.05, positive=True, hi=0.99),
        servo_range=get_number(table, "servo_range", f, source, 0.3, nonnegative=True, hi=0.9),
        r_inf=get_number(table, "r_inf", f, source, 2.0, lo=1.01, hi=10.0),
        delay_s=get_number(table, "delay_s", f, source, 0.0, nonnegative=True, hi=0.1),
        performance_level=get_str(table, "performance_level", f, source, "weights", choices=_LEVELS),
        order=order,
        max_order=get_int(table, "max_order", f, source, 4, lo=0, hi=8),
        max_iter=get_int(table, "max_iter", f, source, 5, lo=1, hi=50),
        tol=get_number(table, "tol", f, source, 5e-3, positive=True, hi=0.5),
        gamma_rel=get_number(table, "gamma_rel", f, source, 1.01, lo=1.0, hi=2.0),
        omega_min=get_number(table, "omega_min", f, source, 1e-3, positive=True),
        omega_max=get_number(table, "omega_max", f, source, 1e3, positive=True),
        n_frequencies=get_int(table, "n_frequencies", f, source, 40, lo=4, hi=1000),
        check_frequencies=get_int(table, "check_frequencies", f, source, 20, lo=2, hi=1000),
        reduction_tol=get_number(table, "reduction_tol", f, source, 0.05, nonnegative=True, hi=1.0),
        time_limit_s=get_number(table, "time_limit_s", f, source, 300.0, positive=True),
        flight_scenario=get_str(table, "flight_scenario", f, source, ""),
        sample_time_s=(get_number(table, "sample_time_s", f, source, positive=True, hi=0.1)
                       if "sample_time_s" in table else None),
    )
    if s.omega_max <= s.omega_min:
        raise ConfigError(f"{f}.omega_max", f"must exceed omega_min ({s.omega_min:g}), got {s.omega_max:g}", source)
    if s.sample_time_s is not None and s.omega_max >= math.pi / s.sample_time_s:
        raise ConfigError(f"{f}.omega_max", f"must be below the Nyquist frequency pi/sample_time_s = "
                                            f"{math.pi / s.sample_time_s:.4g} rad/s of the sampled design, got "
                                            f"{s.omega_max:g}", source)
    return s
