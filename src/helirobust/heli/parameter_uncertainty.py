"""Mass and airframe-parameter uncertainty of the helicopter as an upper LFT (paper Eqs 11-16, Figs 2-4).

The reference paper makes the mass uncertain, ``m = m0 (1 + r delta)`` with ``delta in [-1, 1]``, and writes
the linear model in the affine form of its Eq. 11::

    x' = (A + delta A_hat) x + (B + delta B_hat) u,    y = C x + D u

It gives neither ``r`` nor ``A_hat``, ``B_hat``. Here they come from the model itself:

1. **Re-trimmed linearizations.** The airframe is trimmed and linearized (:func:`helirobust.heli.trim.trim`,
   :func:`helirobust.heli.linearize.linearize`) at the nominal parameter value and at the perturbed values
   ``p0 + |p0| r delta`` on a grid of deltas (default 9 points in [-1, 1]). Each perturbed model is a new
   trim: a heavier helicopter needs more thrust, so more collective, a different tail-rotor pitch and roll
   attitude, and its derivatives change accordingly. Other airframe parameters (an inertia, the hub stiffness
   ``main_rotor.K_beta``, the stabilizer-bar Lock number ``flapping.gamma_fb`` that sets the flapping time
   constant ``tau_e = 16 / (gamma_fb Omega)`` [G15 Eq. 15.17]) follow the same route, each its own named real
   element.
2. **Affine fit.** ``[[A, B], [C, D]](delta) ~= S0 + delta dS`` with ``S0`` the nominal linearization (so that
   ``delta = 0`` is exactly the nominal model) and ``dS`` the least-squares slope over the fit deltas (default
   ``-1, +1``: the central difference ``(S(+1) - S(-1)) / 2``), :func:`helirobust.robust.uncertain.fit_affine`.
   With several parameters the model is first order in each, ``S0 + sum_i delta_i dS_i``; each ``dS_i`` comes
   from perturbing that parameter alone.
3. **Rank factorization.** Each ``dS_i`` is factored by the SVD to its numerical rank ``r_i``
   (:meth:`helirobust.robust.uncertain.UncertainSystem.from_affine`), so element i's real block is repeated
   ``r_i`` times, and the uncertain model is the upper LFT ``P1 = Fu(M, Delta)`` of the paper's Eq. 16 with
   ``Delta = diag(delta_1 I_r1, delta_2 I_r2, ...)`` (Zhou, Doyle & Glover, *Robust and Optimal Control*,
   1996, Sec. 10.2). The rank threshold defaults to the finite-difference error of the linearizations
   (:attr:`Linearization.step_check` times ``||S0||_2``): singular values below it cannot be told from
   differentiation error.
4. **Validation.** The affine model is compared with the re-trimmed linearizations on the whole grid
   (:func:`helirobust.robust.uncertain.model_mismatch`: relative 2-norm matrix error and the largest distance
   between optimally matched eigenvalues), and, with several parameters, at the corners where every delta is
   -1 or every delta is +1 (what the first-order model neglects: the cross terms).

The model is built for the full 10-state model (paper Eq. 10), the lateral-longitudinal subsystem (Eqs 12-13,
the plant of the paper's design) or the heading-heave subsystem (Eqs 14-15), at hover or in steady flight
(the translation design should use a forward-flight trim, see ``docs/uncertainty.md``).

Singular values (paper Figs 2-4) are computed here, as arrays, by :func:`sigma_family` and
:func:`sigma_figures`; the figures belong to :mod:`helirobust.plotting`.

Identified airframes (``r50``): the identified derivatives were measured at one mass and the model has no mass
parameter, so re-trimming at another mass is not possible (:class:`helirobust.errors.UnsupportedError`). The
identified parameters themselves (``identified.Lb``, ``identified.tau_f``, ...) can be made uncertain: the model
is rebuilt from the perturbed parameter, with no trim.

The parameters and the uncertainty file are :mod:`helirobust.heli.uncertain_parameters`; the re-trimmed
linearizations (step 1) are :mod:`helirobust.heli.parameter_sweep`; this module fits, factors and validates the
model (steps 2-4) and computes its singular values.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import control
import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import InputError
from ..robust.freqresp import sigma as _sigma
from ..robust.named_signals import readonly
from ..robust.structure import BlockStructure
from ..robust.affine import fit_affine, model_mismatch, system_matrix
from ..robust.uncertain import UncertainSystem
from . import subsystems
from .airframe import Airframe
from .model import Environment
from .parameter_sweep import DEFAULT_GRID, ParameterSweep, sweep_parameters
from .uncertain_parameters import _MASS, DEFAULT_MASS_RANGE, UncertainParameter, UncertaintySpec

__all__ = ["DEFAULT_FIT_DELTAS", "DEFAULT_OMEGA", "SUBSYSTEMS", "FitCheck", "ElementFit", "UncertainModel",
           "SingularValueFamily", "SigmaFigures", "fit_uncertain_model", "build_uncertain_model", "mass_uncertainty",
           "select_subsystem", "linearization_subsystem", "sigma_family", "sigma_figures"]

#: Default deltas of the affine fit: the central difference between delta = -1 and +1 (nominal fixed).
DEFAULT_FIT_DELTAS: tuple[float, ...] = (-1.0, 1.0)
#: Default frequency grid of the singular values: 10^-2 to 10^3 rad/s, 50 points per decade.
DEFAULT_OMEGA: np.ndarray = np.logspace(-2.0, 3.0, 251)
DEFAULT_OMEGA.flags.writeable = False
#: Subsystems an uncertain model can be built for (paper Eq. 10, Eqs 12-13, Eqs 14-15, and the flight designs'
#: 12-state model with heading and height, :func:`helirobust.heli.subsystems.navigation`).
SUBSYSTEMS: tuple[str, ...] = ("full", "lat-long", "yaw-heave", "full-nav")


def _sorted_eig(ev: np.ndarray) -> np.ndarray:
    ev = np.asarray(ev)
    return ev[np.lexsort((ev.imag, ev.real))]


def _match(reference: np.ndarray, ev: np.ndarray) -> np.ndarray:
    """``ev`` reordered to match ``reference`` one to one (least total distance, Hungarian algorithm)."""
    if not len(ev):
        return np.asarray(ev)
    cost = np.abs(np.asarray(reference)[:, None] - np.asarray(ev)[None, :])
    rows, cols = linear_sum_assignment(cost)
    return np.asarray(ev)[cols[np.argsort(rows)]]


# ---------------------------------------------------------------------------------------------------------
# Affine fit, rank factorization, validation
# ---------------------------------------------------------------------------------------------------------


def select_subsystem(sys: control.StateSpace, subsystem: str) -> control.StateSpace:
    """The named subsystem of a linear model: ``"full"`` (as is), ``"lat-long"`` (paper Eqs 12-13) or
    ``"yaw-heave"`` (Eqs 14-15), selected by signal name (:mod:`helirobust.heli.subsystems`)."""
    if subsystem == "full":
        return sys
    if subsystem == "lat-long":
        return subsystems.lat_long(sys)
    if subsystem == "yaw-heave":
        return subsystems.yaw_heave(sys)
    raise InputError("subsystem", f"must be one of {', '.join(s for s in SUBSYSTEMS if s != 'full-nav')}, got "
                                  f"{subsystem!r}")


def linearization_subsystem(lin, subsystem: str) -> control.StateSpace:
    """The named subsystem of a :class:`~helirobust.heli.linearize.Linearization`: :func:`select_subsystem` of its
    10-state model, or for ``"full-nav"`` the 12-state model with heading and height
    (:func:`helirobust.heli.subsystems.navigation` of its 14-state model)."""
    if subsystem == "full-nav":
        if lin.sys_full is None:
            raise InputError("subsystem", "'full-nav' needs the 14-state linearization of a nonlinear airframe")
        return subsystems.navigation(lin.sys_full)
    return select_subsystem(lin.sys, subsystem)


@dataclass(frozen=True)
class FitCheck:
    """The affine model against a re-trimmed linearization at one set of deltas.

    Attributes
    ----------
    deltas : dict
        Normalized value of every element.
    rel_matrix_error : float
        ``||[[A, B], [C, D]]_affine - [[A, B], [C, D]]_retrimmed||_2 / ||[[A, B], [C, D]]_retrimmed||_2``.
    eig_error : float
        Largest distance (1/s) between optimally matched eigenvalues of the two models.
    eig_rel_error : float
        ``eig_error`` over the spectral radius of the re-trimmed model.
    eig_model : numpy.ndarray
        Eigenvalues of the affine model, in the order of ``eig_reference`` (matched).
    eig_reference : numpy.ndarray
        Eigenvalues of the re-trimmed linearization, sorted by real then imaginary part.
    """

    deltas: dict
    rel_matrix_error: float
    eig_error: float
    eig_rel_error: float
    eig_model: np.ndarray
    eig_reference: np.ndarray

    def describe(self) -> dict:
        return {"deltas": dict(self.deltas), "rel_matrix_error": self.rel_matrix_error, "eig_error": self.eig_error,
                "eig_rel_error": self.eig_rel_error}


@dataclass(frozen=True)
class ElementFit:
    """The affine term of one element, its factorization and how well it matches the re-trimmed models.

    Attributes
    ----------
    name : str
        Element name.
    parameter : str
        Dotted airframe parameter.
    dA, dB, dC, dD : numpy.ndarray
        The affine term per unit delta (``dA`` is the paper's ``A_hat``, ``dB`` its ``B_hat``; ``dC = dD = 0``
        for the state-output models built here).
    rank : int
        Numerical rank of ``[[dA, dB], [dC, dD]]``: the repetition of the element's real block (0: the parameter
        does not change the model at this flight condition and the element has no block).
    singular_values : tuple of float
        All singular values of the term, largest first.
    discarded : tuple of float
        Those at or below ``tol``; the largest is the 2-norm of what the factorization drops.
    tol : float
        The rank threshold used.
    fit_deltas : tuple of float
        Deltas of the least-squares fit.
    fit_rel_errors : tuple of float
        Relative 2-norm error of the fit at each fit delta.
    checks : tuple of FitCheck
        The element along the sweep grid (the other elements at 0).
    """

    name: str
    parameter: str
    dA: np.ndarray
    dB: np.ndarray
    dC: np.ndarray
    dD: np.ndarray
    rank: int
    singular_values: tuple[float, ...]
    discarded: tuple[float, ...]
    tol: float
    fit_deltas: tuple[float, ...]
    fit_rel_errors: tuple[float, ...]
    checks: tuple[FitCheck, ...]

    @property
    def A_hat(self) -> np.ndarray:
        """Paper Eq. 11's ``A_hat`` (= ``dA``)."""
        return self.dA

    @property
    def B_hat(self) -> np.ndarray:
        """Paper Eq. 11's ``B_hat`` (= ``dB``)."""
        return self.dB

    @property
    def max_rel_matrix_error(self) -> float:
        return max(c.rel_matrix_error for c in self.checks)

    @property
    def max_eig_error(self) -> float:
        return max(c.eig_error for c in self.checks)

    def describe(self) -> dict:
        return {"name": self.name, "parameter": self.parameter, "rank": self.rank,
                "singular_values": list(self.singular_values), "discarded": list(self.discarded), "tol": self.tol,
                "fit_deltas": list(self.fit_deltas), "fit_rel_errors": list(self.fit_rel_errors),
                "max_rel_matrix_error": self.max_rel_matrix_error, "max_eig_error": self.max_eig_error,
                "grid": [c.describe() for c in self.checks]}


@dataclass(frozen=True)
class UncertainModel:
    """The helicopter's uncertain linear model ``P1 = Fu(M, Delta)`` (paper Eqs 11 and 16).

    Attributes
    ----------
    system : UncertainSystem
        The uncertain model: states, inputs and outputs named as the (sub)system's linearization; the Delta
        channels are ``<element>[i]``.
    structure : BlockStructure
        Delta's blocks: one real block per element with a nonzero rank, repeated ``rank`` times, in the
        order of the parameters.
    parameters : tuple of UncertainParameter
    subsystem : str
        ``"full"``, ``"lat-long"`` or ``"yaw-heave"``.
    nominal : control.StateSpace
        The nominal linearization of the subsystem (``system`` at every delta 0).
    fits : tuple of ElementFit
        Per element, in parameter order.
    corners : tuple of FitCheck
        The affine model against the linearization re-trimmed with every delta at -1 and at +1 (with one element,
        the grid's end points again); their ``eig_model`` / ``eig_reference`` are the eigenvalues at delta = -1
        and +1.
    sweep : ParameterSweep
        The re-trimmed linearizations (the trims used are ``sweep.trims()``).
    rank_rtol, rank_atol : float
        Thresholds of the numerical rank.
    """

    system: UncertainSystem
    structure: BlockStructure
    parameters: tuple[UncertainParameter, ...]
    subsystem: str
    nominal: control.StateSpace
    fits: tuple[ElementFit, ...]
    corners: tuple[FitCheck, FitCheck]
    sweep: ParameterSweep
    rank_rtol: float
    rank_atol: float

    @property
    def ranks(self) -> dict[str, int]:
        return {f.name: f.rank for f in self.fits}

    @property
    def discarded(self) -> dict[str, tuple[float, ...]]:
        return {f.name: f.discarded for f in self.fits}

    @property
    def element_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def fit(self, element: str) -> ElementFit:
        for f in self.fits:
            if f.name == element:
                return f
        raise InputError("element", f"no uncertain element named {element!r}; elements: "
                                    f"{', '.join(self.element_names)}")

    def deltas(self, value: float | Mapping[str, float]) -> dict[str, float]:
        """Normalized deltas of the elements that have a block: a number for all, or a mapping (missing: 0)."""
        present = self.structure.names
        if isinstance(value, Mapping):
            for k in value:
                if k not in self.element_names:
                    raise InputError(f"deltas.{k}", f"no uncertain element named {k!r}; elements: "
                                                    f"{', '.join(self.element_names)}")
            return {n: float(value.get(n, 0.0)) for n in present}
        v = float(value)
        return {n: v for n in present}

    def evaluate(self, value: float | Mapping[str, float]) -> control.StateSpace:
        """The affine model at normalized deltas (a number for every element, or a mapping)."""
        return self.system.evaluate(self.deltas(value))

    def eigenvalues(self) -> dict[str, np.ndarray]:
        """Eigenvalues (1/s): ``nominal`` (sorted by real then imaginary part), the affine model with every
        delta at -1 and +1 (``at_minus_1``, ``at_plus_1``) and the re-trimmed linearizations there
        (``retrimmed_at_minus_1``, ``retrimmed_at_plus_1``), each matched one to one to the nominal ones."""
        ev0 = _sorted_eig(np.linalg.eigvals(np.asarray(self.nominal.A)))
        lo, hi = self.corners
        return {"nominal": ev0, "at_minus_1": _match(ev0, lo.eig_model), "at_plus_1": _match(ev0, hi.eig_model),
                "retrimmed_at_minus_1": _match(ev0, lo.eig_reference),
                "retrimmed_at_plus_1": _match(ev0, hi.eig_reference)}

    def for_subsystem(self, subsystem: str, **kwargs) -> "UncertainModel":
        """The same uncertainty on another subsystem, fitted from the same re-trimmed linearizations."""
        opts = {"fit_deltas": self.fits[0].fit_deltas if self.fits else DEFAULT_FIT_DELTAS}
        opts.update(kwargs)
        return fit_uncertain_model(self.sweep, subsystem, **opts)

    def summary(self) -> dict:
        """JSON-ready description: block structure, parameters, fit errors, eigenvalues, trims."""
        sw = self.sweep
        by_name = {p.name: p for p in self.parameters}
        blocks = []
        for b in self.structure.describe():
            p = by_name[b["name"]]
            blocks.append({**b, "size": [b["rows"], b["cols"]], "parameter": p.parameter, "nominal": p.nominal,
                           "lower": p.lower, "upper": p.upper,
                           "percent": 100.0 * p.fraction, "unit": p.unit})
        ev = self.eigenvalues()
        return {
            "airframe": sw.airframe.name, "kind": sw.airframe.kind, "operating_point": sw.operating_point,
            "speed": sw.speed, "direction_deg": sw.direction_deg, "climb": sw.climb, "subsystem": self.subsystem,
            "states": list(self.system.state_labels), "inputs": list(self.system.input_labels),
            "outputs": list(self.system.output_labels),
            "parameters": [p.describe() for p in self.parameters],
            "structure": blocks, "ranks": self.ranks, "rank_rtol": self.rank_rtol, "rank_atol": self.rank_atol,
            "fits": [f.describe() for f in self.fits],
            "corners": [c.describe() for c in self.corners],
            "eigenvalues": {k: [[float(e.real), float(e.imag)] for e in v] for k, v in ev.items()},
            "grid": list(sw.grid), "trims": [pm.describe() for pm in sw.models()], "notes": list(sw.notes()),
        }


def _check(system: UncertainSystem, deltas: Mapping[str, float], reference: control.StateSpace) -> FitCheck:
    present = {k: float(v) for k, v in deltas.items() if k in system.structure.names}
    mm = model_mismatch(system, present, reference)
    order = np.lexsort((mm.eig_reference.imag, mm.eig_reference.real))
    ref = mm.eig_reference[order]
    rho = float(np.max(np.abs(ref))) if ref.size else 0.0
    return FitCheck(deltas={k: float(v) for k, v in deltas.items()}, rel_matrix_error=mm.rel_matrix_error,
                    eig_error=mm.eig_error, eig_rel_error=mm.eig_error / rho if rho > 0 else 0.0,
                    eig_model=readonly(mm.eig_model[order], copy=True), eig_reference=readonly(ref, copy=True))


def fit_uncertain_model(sweep: ParameterSweep, subsystem: str = "full", *,
                        fit_deltas: Sequence[float] = DEFAULT_FIT_DELTAS, rtol: float = 1e-10,
                        atol: float | None = None) -> UncertainModel:
    """Affine model, rank factorization and validation from a :class:`ParameterSweep`.

    Parameters
    ----------
    sweep : ParameterSweep
    subsystem : {"full", "lat-long", "yaw-heave", "full-nav"}
    fit_deltas : sequence of float
        Nonzero grid deltas of the least-squares fit of each element's slope, with the nominal fixed (default
        ``-1, +1``, the central difference).
    rtol : float
        Relative rank threshold (times the largest singular value of each term).
    atol : float, optional
        Absolute rank threshold. Default: the linearizations' finite-difference error,
        ``max(step_check, 64 eps) * ||[[A0, B0], [C0, D0]]||_2``.

    Returns
    -------
    UncertainModel
    """
    if subsystem not in SUBSYSTEMS:
        raise InputError("subsystem", f"must be one of {', '.join(SUBSYSTEMS)}, got {subsystem!r}")
    fd = tuple(float(d) for d in fit_deltas)
    if not fd or any(d == 0.0 for d in fd):
        raise InputError("fit_deltas", f"need nonzero deltas (the nominal is fixed), got {list(fit_deltas)}")
    for d in fd:
        if not any(abs(d - g) <= 1e-12 for g in sweep.grid):
            raise InputError("fit_deltas", f"{d:g} is not on the sweep grid {list(sweep.grid)}; add it to grid=")
    sel = lambda pm: linearization_subsystem(pm.linearization, subsystem)  # noqa: E731
    nominal = sel(sweep.nominal)
    S0 = system_matrix(nominal)
    if atol is None:
        atol = max(sweep.max_step_check(), 64.0 * np.finfo(float).eps) * float(np.linalg.norm(S0, 2))
    terms, afits = [], []
    for p in sweep.parameters:
        systems = [sel(sweep.at(p.name, d)) for d in fd]
        af = fit_affine(fd, systems, nominal=nominal)
        afits.append(af)
        terms.append((p.element, af.dA, af.dB, af.dC, af.dD))
    name = f"{sweep.airframe.name} uncertain, {sweep.operating_point}, {subsystem}"
    res = UncertainSystem.from_affine(nominal, terms, rtol=rtol, atol=atol, name=name)
    U = res.system
    fits = []
    for p, af, fac in zip(sweep.parameters, afits, res.factors):
        checks = tuple(_check(U, pm.deltas, sel(pm)) for pm in sweep.along(p.name))
        fits.append(ElementFit(
            name=p.name, parameter=p.parameter, dA=readonly(af.dA, copy=True), dB=readonly(af.dB, copy=True),
            dC=readonly(af.dC, copy=True), dD=readonly(af.dD, copy=True), rank=fac.rank,
            singular_values=fac.singular_values, discarded=fac.discarded, tol=fac.tol, fit_deltas=fd,
            fit_rel_errors=af.rel_errors, checks=checks))
    corners = tuple(_check(U, pm.deltas, sel(pm)) for pm in sweep.corners)
    return UncertainModel(system=U, structure=U.structure, parameters=sweep.parameters, subsystem=subsystem,
                          nominal=nominal, fits=tuple(fits), corners=corners, sweep=sweep, rank_rtol=float(rtol),
                          rank_atol=float(atol))


def build_uncertain_model(airframe: Airframe | str | Path,
                          params: Mapping[str, float] | UncertaintySpec | None = None, *, speed: float = 0.0,
                          direction: str | float = "forward", climb: float = 0.0, env: Environment | None = None,
                          subsystem: str = "full", grid: Sequence[float] = DEFAULT_GRID,
                          fit_deltas: Sequence[float] = DEFAULT_FIT_DELTAS, rtol: float = 1e-10,
                          atol: float | None = None) -> UncertainModel:
    """The helicopter's uncertain model ``P1 = Fu(M, Delta)`` from re-trimmed linearizations.

    ``build_uncertain_model("xcell60", {"mass.m": 0.2, "inertia.I_xx": 0.1}, speed=10, subsystem="lat-long")``
    is the lateral-longitudinal model at 10 m/s forward with mass +-20 % and roll inertia +-10 %, two named
    real elements. See :func:`sweep_parameters` (re-trims) and :func:`fit_uncertain_model` (fit, factorization,
    validation) for the parameters.
    """
    sw = sweep_parameters(airframe, params, speed=speed, direction=direction, climb=climb, env=env, grid=grid)
    return fit_uncertain_model(sw, subsystem, fit_deltas=fit_deltas, rtol=rtol, atol=atol)


def mass_uncertainty(airframe: Airframe | str | Path, r: float = DEFAULT_MASS_RANGE, **kwargs) -> UncertainModel:
    """The paper's mass uncertainty ``m = m0 (1 + r delta)`` alone (keywords as :func:`build_uncertain_model`)."""
    return build_uncertain_model(airframe, {_MASS: r}, **kwargs)


# ---------------------------------------------------------------------------------------------------------
# Singular values (paper Figs 2-4), compute only
# ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SingularValueFamily:
    """Singular values of a nominal model and of an uncertain family over a delta grid.

    Attributes
    ----------
    omega : numpy.ndarray (nf,)
        Frequencies (rad/s).
    nominal : numpy.ndarray (nf, k)
        Singular values of the nominal model, largest first (k = min(outputs, inputs)); absolute gains in the
        signals' units.
    deltas : tuple of dict
        The normalized deltas of each family member.
    sigma : numpy.ndarray (nd, nf, k)
        Singular values of each member (nd = 0 for a nominal-only family).
    subsystem : str
    inputs, outputs : tuple of str
    description : str
        What it shows (e.g. the paper figure it corresponds to).
    """

    omega: np.ndarray
    nominal: np.ndarray
    deltas: tuple[dict, ...]
    sigma: np.ndarray
    subsystem: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    description: str

    @property
    def delta_values(self) -> np.ndarray:
        """The common delta of each member (every element at the same value), e.g. for a legend."""
        out = []
        for d in self.deltas:
            vals = set(d.values())
            if len(vals) != 1:
                raise InputError("deltas", f"member {d} has different deltas per element; use .deltas")
            out.append(vals.pop())
        return np.asarray(out, dtype=float)

    def envelope(self) -> tuple[np.ndarray, np.ndarray]:
        """Over the family and the nominal: the largest ``sigma_max`` and the smallest ``sigma_min`` per
        frequency, each (nf,)."""
        top = self.nominal[:, 0]
        bottom = self.nominal[:, -1]
        if self.sigma.shape[0]:
            top = np.maximum(top, self.sigma[:, :, 0].max(axis=0))
            bottom = np.minimum(bottom, self.sigma[:, :, -1].min(axis=0))
        return top, bottom


@dataclass(frozen=True)
class SigmaFigures:
    """The singular values behind the paper's Figs 2-4.

    Attributes
    ----------
    nominal : SingularValueFamily
        Fig. 2: the nominal 10-state open-loop model (4 inputs, 10 outputs).
    family : SingularValueFamily
        Fig. 3: the uncertain full model over the delta grid.
    lat_long : SingularValueFamily
        Fig. 4: the uncertain lateral-longitudinal model ``P1`` over the delta grid.
    model : UncertainModel
        The full uncertain model they were computed from.
    """

    nominal: SingularValueFamily
    family: SingularValueFamily
    lat_long: SingularValueFamily
    model: UncertainModel


def _omega(omega) -> np.ndarray:
    w = DEFAULT_OMEGA if omega is None else np.atleast_1d(np.asarray(omega, dtype=float)).ravel()
    if not w.size or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError("omega", "must be a nonempty array of finite frequencies >= 0 (rad/s)")
    return readonly(w, copy=True)


def sigma_family(model: UncertainModel | control.StateSpace, omega=None,
                 deltas: Sequence[float | Mapping[str, float]] | None = None, *,
                 description: str | None = None, subsystem: str | None = None) -> SingularValueFamily:
    """Singular values of a nominal model, or of an uncertain model over a delta grid.

    Parameters
    ----------
    model : UncertainModel or control.StateSpace
        A plain model gives the nominal only (paper Fig. 2); an uncertain model gives its nominal and the
        affine model at each delta (Figs 3 and 4).
    omega : array_like, optional
        Frequencies (rad/s); default :data:`DEFAULT_OMEGA`.
    deltas : sequence, optional
        Each a number (every element at that value) or a mapping ``{element: delta}``; default the sweep grid.
    description : str, optional
    subsystem : str, optional
        Label of a plain model (default ``"full"``); an uncertain model carries its own.

    Returns
    -------
    SingularValueFamily
        Computed with :func:`helirobust.robust.freqresp.sigma`.
    """
    w = _omega(omega)
    if isinstance(model, UncertainModel):
        nom = model.nominal
        grid = model.sweep.grid if deltas is None else deltas
        members = tuple(model.deltas(d) for d in grid)
        sig = np.stack([_sigma(model.system.evaluate(d), w) for d in members]) if members else \
            np.zeros((0, w.size, min(nom.noutputs, nom.ninputs)))
        if subsystem is not None and subsystem != model.subsystem:
            raise InputError("subsystem", f"the model is the {model.subsystem!r} subsystem, got {subsystem!r}")
        sub = model.subsystem
        desc = description or (f"{model.sweep.airframe.name} {sub} model, {model.sweep.operating_point}, "
                               f"uncertain in {', '.join(model.element_names)} over delta in [-1, 1]")
    elif isinstance(model, control.StateSpace):
        if deltas:
            raise InputError("deltas", "a plain StateSpace has no uncertainty; pass an UncertainModel")
        nom, members, sub = model, (), subsystem or "full"
        sig = np.zeros((0, w.size, min(model.noutputs, model.ninputs)))
        desc = description or f"{model.name}: nominal open-loop singular values"
    else:
        raise InputError("model", f"expected an UncertainModel or a control.StateSpace, got {type(model).__name__}")
    return SingularValueFamily(omega=w, nominal=readonly(_sigma(nom, w), copy=True), deltas=members,
                               sigma=readonly(sig, copy=True),
                               subsystem=sub, inputs=tuple(nom.input_labels), outputs=tuple(nom.output_labels),
                               description=desc)


def sigma_figures(airframe: Airframe | str | Path, params: Mapping[str, float] | UncertaintySpec | None = None, *,
                  speed: float = 0.0, direction: str | float = "forward", climb: float = 0.0,
                  env: Environment | None = None, omega=None, deltas: Sequence[float] | None = None,
                  sweep: ParameterSweep | None = None) -> SigmaFigures:
    """The singular values of the paper's Figs 2-4 from one set of re-trimmed linearizations.

    Parameters as :func:`build_uncertain_model`; ``sweep`` reuses linearizations computed before (then
    ``airframe``, ``params`` and the flight condition are ignored). ``deltas`` defaults to the sweep grid.
    """
    if sweep is None:
        sweep = sweep_parameters(airframe, params, speed=speed, direction=direction, climb=climb, env=env)
    full = fit_uncertain_model(sweep, "full")
    ll = full.for_subsystem("lat-long")
    op = sweep.operating_point
    return SigmaFigures(
        nominal=sigma_family(full.nominal, omega, description=f"paper Fig. 2: nominal open-loop model of "
                                                              f"{sweep.airframe.name}, {op}"),
        family=sigma_family(full, omega, deltas, description=f"paper Fig. 3: uncertain full model of "
                                                             f"{sweep.airframe.name}, {op}"),
        lat_long=sigma_family(ll, omega, deltas, description=f"paper Fig. 4: uncertain lateral-longitudinal "
                                                             f"model P1 of {sweep.airframe.name}, {op}"),
        model=full)
