"""Uncertain elements and uncertain state-space systems kept as upper LFTs ``Fu(M, Delta)``.

An :class:`UncertainSystem` is a named ``control.StateSpace`` M plus the :class:`BlockStructure` of
``Delta = diag(blocks)``. Following the Mu-tools / MATLAB convention (docs/architecture.md), the first
``structure.rows`` inputs of M are driven by Delta's outputs and the first ``structure.cols`` outputs of M
feed Delta's inputs; the remaining channels are the system's own inputs and outputs. The Delta channels of a
block named ``mass`` repeated three times are called ``mass[0]``, ``mass[1]``, ``mass[2]`` (as M's inputs and
as M's outputs).

Elements (all normalized so that the uncertainty set is ``||delta|| <= 1``):

* :class:`UReal` -- an uncertain real parameter with a range; ``delta in [-1, 1]``;
* :class:`UComplex` -- an uncertain complex scalar ``nominal + radius * delta``, ``|delta| <= 1``;
* :class:`UDynamic` -- full unmodelled dynamics ``W(s) Delta(s)`` with ``||Delta||_inf <= 1``.

Every interconnection (series, parallel, feedback, named ``interconnect``, closing a lower LFT with a
controller, stacking, inversion) is applied to the augmented system that carries the Delta channels as extra
inputs and outputs, so the result is again ``Fu(M', Delta')`` -- closing a loop around an uncertain plant gives
an uncertain closed loop (Zhou, Doyle & Glover, *Robust and Optimal Control*, 1996, Sec. 10.2 and Ch. 11).
Elements that occur in several operands are merged into one block repeated as often as needed
(:func:`helirobust.robust.structure.merge_structures`).

Substitution takes **normalized** values ``delta`` (:meth:`UncertainSystem.substitute`,
:meth:`UncertainSystem.evaluate`); physical values are converted with :meth:`UncertainSystem.normalize`.

One idea, the uncertain system and its interconnection algebra, which is why the module is longer than the
others. Fitting an affine dependence to models lives in :mod:`helirobust.robust.affine`.
"""

from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping, Sequence, Union

import control
import numpy as np

from helirobust.errors import InputError, UnsupportedError, WeightError, WellPosednessError
from helirobust.robust._raw import Raw, from_raw, norm2, to_raw, unique_labels
from helirobust.robust.lft import DEFAULT_COND_LIMIT, check_invertible, lft_upper
from helirobust.robust.structure import Block, BlockStructure, MergedStructure, merge_structures

__all__ = [
    "UReal",
    "UComplex",
    "UDynamic",
    "Element",
    "UncertainSystem",
    "AffineFactor",
    "AffineUncertainty",
    "as_uncertain",
    "series",
    "parallel",
    "feedback",
    "append",
    "hstack",
    "vstack",
    "interconnect",
]

_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

#: Default range (rad/s) of the pole of the first-order all-pass used to sample complex and dynamic blocks.
DEFAULT_POLE_RANGE = (0.1, 100.0)


def _check_name(name: Any, cls: str) -> str:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise InputError(f"{cls}.name", f"must be an identifier (letters, digits, '_'), got {name!r}")
    return name


def _finite_real(x: Any, field_name: str) -> float:
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (numbers.Real, np.floating, np.integer)):
        raise InputError(field_name, f"must be a real number, got {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise InputError(field_name, f"must be finite, got {x!r}")
    return v


def _pair(x: Any, field_name: str) -> tuple[float, float] | None:
    if isinstance(x, (tuple, list, np.ndarray)):
        if len(x) != 2:
            raise InputError(field_name, f"must be a number or a (minus, plus) pair, got {x!r}")
        return _finite_real(x[0], field_name), _finite_real(x[1], field_name)
    return None


# ----------------------------------------------------------------------------------------------------------
# elements
# ----------------------------------------------------------------------------------------------------------


class _Arithmetic:
    """Operators shared by elements and uncertain systems (an element acts as its uncertain gain)."""

    __array_ufunc__ = None  # make numpy defer ``array * element`` to our __rmul__

    def _us(self) -> "UncertainSystem":
        raise NotImplementedError

    def __mul__(self, other):
        if isinstance(self, (UReal, UComplex)) and not _is_scalar(other):
            o = as_uncertain(other)  # scalar element * system: p I on the system's outputs, names kept
            return _series([o, self._scaled_identity(o.output_labels)], order=[1, 0])
        return _mul(self._us(), other)

    def __rmul__(self, other):
        if isinstance(self, (UReal, UComplex)) and not _is_scalar(other):
            o = as_uncertain(other)  # system * scalar element: p I on the system's inputs, names kept
            return _series([self._scaled_identity(o.input_labels), o], order=[1, 0])
        return _rmul(self._us(), other)

    def __add__(self, other):
        return _add(self._us(), other)

    def __radd__(self, other):
        return _add(self._us(), other)

    def __sub__(self, other):
        return _add(self._us(), -_real_scalar(other, "-") if _is_scalar(other) else -as_uncertain(other))

    def __rsub__(self, other):
        return _add(-self._us(), other)

    def __neg__(self):
        return _mul(self._us(), -1.0)

    def __pos__(self):
        return self._us()

    def __truediv__(self, other):
        if _is_scalar(other):
            v = _real_scalar(other, "/")
            if v == 0:
                raise ZeroDivisionError("division of an uncertain system by zero")
            return _mul(self._us(), 1.0 / v)
        return _mul(self._us(), as_uncertain(other).inv())

    def __rtruediv__(self, other):
        return _rmul(self._us().inv(), other)

    def inv(self, **kwargs) -> "UncertainSystem":
        """The inverse (``1 / p`` for a scalar element); see :meth:`UncertainSystem.inv`."""
        return self._us().inv(**kwargs)


class _ScalarElement(_Arithmetic):
    """Shared by the scalar elements: the gain ``p I_n`` as an uncertain system."""

    def _scaled_identity(self, inputs: Sequence[str], outputs: Sequence[str] | None = None) -> "UncertainSystem":
        """``p I_n`` (n = len(inputs)): the element repeated n times, with the given channel names."""
        n = len(inputs)
        (m11, m12), (m21, m22) = self.lft_matrix
        I = np.eye(n)
        D = np.block([[m11 * I, m12 * I], [m21 * I, m22 * I]])
        blk = Block(self.name, self.kind, n, n, n)
        outs = list(inputs if outputs is None else outputs)
        M = control.ss(np.zeros((0, 0)), np.zeros((0, 2 * n)), np.zeros((2 * n, 0)), D,
                       inputs=list(blk.row_names()) + list(inputs), outputs=list(blk.col_names()) + outs,
                       name=self.name)
        return UncertainSystem(M, BlockStructure((blk,)), (self,))


@dataclass(frozen=True, init=False)
class UReal(_ScalarElement):
    """An uncertain real parameter, normalized so that ``delta in [-1, 1]``.

    Exactly one of ``range``, ``percent`` or ``plusminus`` gives the interval ``[lower, upper]``, which must
    contain ``nominal`` strictly inside.

    The parameter is the scalar LFT ``p(delta) = nominal + k delta / (1 - a delta)`` with
    ``a = (upper + lower - 2 nominal) / (upper - lower)`` and ``k = (upper - nominal)(1 - a)``, so that
    ``p(0) = nominal``, ``p(-1) = lower``, ``p(1) = upper`` and p is monotonic on ``[-1, 1]``. For a range
    symmetric about the nominal (``a = 0``) it is the affine ``p = nominal + plusminus * delta``; the LFT
    matrix is ``[[a, 1], [k, nominal]]`` (``p = 2.4 + 0.4 delta`` gives ``[[0, 1], [0.4, 2.4]]``, the Mu-tools
    example). Closed form derived from ``Fu([[a, 1], [k, nominal]], delta)``.

    Parameters
    ----------
    name : str
        Identifier of the element (names the Delta channels ``name[i]``).
    nominal : float
        Nominal value (in the parameter's own unit).
    range : (float, float), keyword-only
        ``(lower, upper)``.
    percent : float or (float, float), keyword-only
        ``p`` gives ``nominal +- |nominal| p / 100``; ``(minus, plus)`` (``minus < 0 < plus``) gives
        ``[nominal + |nominal| minus/100, nominal + |nominal| plus/100]``.
    plusminus : float or (float, float), keyword-only
        ``d`` gives ``nominal +- d``; ``(minus, plus)`` gives ``[nominal + minus, nominal + plus]``.
    """

    name: str
    nominal: float
    lower: float
    upper: float
    kind: ClassVar[str] = "real"

    def __init__(self, name: str, nominal: float, *, range: tuple[float, float] | None = None,
                 percent: float | tuple[float, float] | None = None,
                 plusminus: float | tuple[float, float] | None = None):
        cls = f"UReal({name!r})"
        _check_name(name, "UReal")
        nom = _finite_real(nominal, f"{cls}.nominal")
        given = [k for k, v in (("range", range), ("percent", percent), ("plusminus", plusminus)) if v is not None]
        if len(given) != 1:
            raise InputError(cls, f"give exactly one of range=, percent=, plusminus= (got {given or 'none'})")
        if range is not None:
            pr = _pair(range, f"{cls}.range")
            if pr is None:
                raise InputError(f"{cls}.range", f"must be a (lower, upper) pair, got {range!r}")
            lo, hi = pr
        elif percent is not None:
            if nom == 0.0:
                raise InputError(f"{cls}.percent", "a percentage of a zero nominal is empty; use plusminus=")
            pr = _pair(percent, f"{cls}.percent")
            if pr is None:
                pc = _finite_real(percent, f"{cls}.percent")
                if pc <= 0:
                    raise InputError(f"{cls}.percent", f"must be positive, got {percent!r}")
                pr = (-pc, pc)
            lo, hi = nom + abs(nom) * pr[0] / 100.0, nom + abs(nom) * pr[1] / 100.0
        else:
            pr = _pair(plusminus, f"{cls}.plusminus")
            if pr is None:
                d = _finite_real(plusminus, f"{cls}.plusminus")
                if d <= 0:
                    raise InputError(f"{cls}.plusminus", f"must be positive, got {plusminus!r}")
                pr = (-d, d)
            lo, hi = nom + pr[0], nom + pr[1]
        if not lo < nom < hi:
            raise InputError(cls, f"the range [{lo:g}, {hi:g}] must contain the nominal {nom:g} strictly inside")
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "nominal", nom)
        object.__setattr__(self, "lower", float(lo))
        object.__setattr__(self, "upper", float(hi))

    @property
    def block(self) -> Block:
        return Block.real(self.name)

    @property
    def _ak(self) -> tuple[float, float]:
        a = (self.upper + self.lower - 2.0 * self.nominal) / (self.upper - self.lower)
        return a, (self.upper - self.nominal) * (1.0 - a)

    @property
    def lft_matrix(self) -> np.ndarray:
        """``M`` with ``p(delta) = Fu(M, delta) = M22 + M21 delta (1 - M11 delta)^-1 M12``."""
        a, k = self._ak
        return np.array([[a, 1.0], [k, self.nominal]])

    def physical(self, delta: float) -> float:
        """The parameter value at normalized ``delta``."""
        a, k = self._ak
        d = float(delta)
        return self.nominal + k * d / (1.0 - a * d)

    def normalize(self, value: float) -> float:
        """The normalized ``delta`` at which the parameter equals ``value`` (inverse of :meth:`physical`)."""
        a, k = self._ak
        e = _finite_real(value, f"UReal({self.name!r}) value") - self.nominal
        den = k + a * e
        if den == 0.0:
            raise InputError(f"UReal({self.name!r}) value", f"{value!r} is not reached by any finite delta")
        return e / den

    def _us(self) -> "UncertainSystem":
        return self._scaled_identity(["u[0]"], ["y[0]"])

    def as_uncertain(self) -> "UncertainSystem":
        """The element as a 1x1 static uncertain gain (input ``u[0]``, output ``y[0]``)."""
        return self._us()


@dataclass(frozen=True, init=False)
class UComplex(_ScalarElement):
    """An uncertain complex scalar ``p = nominal + radius * delta`` with ``|delta| <= 1``.

    The nominal is real: python-control's ``StateSpace`` holds real matrices only, so a complex nominal could
    not be part of an uncertain state-space model. LFT matrix ``[[0, 1], [radius, nominal]]``.

    Parameters
    ----------
    name : str
    nominal : float
    radius : float
        Positive radius of the disc.
    """

    name: str
    nominal: float
    radius: float
    kind: ClassVar[str] = "complex"

    def __init__(self, name: str, nominal: float, radius: float):
        cls = f"UComplex({name!r})"
        _check_name(name, "UComplex")
        if isinstance(nominal, complex) and nominal.imag != 0:
            raise UnsupportedError(f"{cls}.nominal", "must be real (StateSpace matrices are real)")
        nom = _finite_real(np.real(nominal) if isinstance(nominal, complex) else nominal, f"{cls}.nominal")
        r = _finite_real(radius, f"{cls}.radius")
        if r <= 0:
            raise InputError(f"{cls}.radius", f"must be positive, got {radius!r}")
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "nominal", nom)
        object.__setattr__(self, "radius", r)

    @property
    def block(self) -> Block:
        return Block.complex(self.name)

    @property
    def lft_matrix(self) -> np.ndarray:
        return np.array([[0.0, 1.0], [self.radius, self.nominal]])

    def physical(self, delta: complex) -> complex:
        return self.nominal + self.radius * delta

    def normalize(self, value: complex) -> complex:
        return (value - self.nominal) / self.radius

    def _us(self) -> "UncertainSystem":
        return self._scaled_identity(["u[0]"], ["y[0]"])

    def as_uncertain(self) -> "UncertainSystem":
        return self._us()


@dataclass(frozen=True, init=False, eq=False)
class UDynamic(_Arithmetic):
    """Full complex unmodelled dynamics ``W(s) Delta(s)``: ``Delta`` is ``rows x cols``, stable, with
    ``||Delta||_inf <= 1`` (MATLAB's ``ultidyn`` times an optional weight).

    Parameters
    ----------
    name : str
    rows, cols : int
        Number of outputs and inputs of Delta.
    weight : control.StateSpace or control.TransferFunction, optional
        Stable weight applied at Delta's output: SISO (applied to every channel) or ``rows x rows``.
        ``None`` means the identity.
    """

    name: str
    rows: int
    cols: int
    weight: control.StateSpace | None
    kind: ClassVar[str] = "full"

    def __init__(self, name: str, rows: int, cols: int, weight: Any = None):
        cls = f"UDynamic({name!r})"
        _check_name(name, "UDynamic")
        for fld, v in (("rows", rows), ("cols", cols)):
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise InputError(f"{cls}.{fld}", f"must be a positive integer, got {v!r}")
        w = None
        if weight is not None:
            if isinstance(weight, control.TransferFunction):
                weight = control.ss(weight)
            if not isinstance(weight, control.StateSpace):
                raise WeightError(f"{cls}.weight", f"must be a StateSpace or TransferFunction, got "
                                                   f"{type(weight).__name__}")
            if (weight.ninputs, weight.noutputs) not in ((1, 1), (rows, rows)):
                raise WeightError(f"{cls}.weight", f"must be SISO or {rows}x{rows}, got "
                                                   f"{weight.noutputs}x{weight.ninputs}")
            if weight.nstates:
                poles = np.linalg.eigvals(weight.A)
                bad = poles[np.abs(poles) >= 1.0] if weight.isdtime(strict=True) else poles[poles.real >= 0.0]
                if bad.size:
                    raise WeightError(f"{cls}.weight", f"must be stable; it has the pole {bad[0]:.4g}")
            w = weight
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "rows", int(rows))
        object.__setattr__(self, "cols", int(cols))
        object.__setattr__(self, "weight", w)

    def __repr__(self) -> str:
        return f"UDynamic(name={self.name!r}, rows={self.rows}, cols={self.cols}, weighted={self.weight is not None})"

    @property
    def block(self) -> Block:
        return Block.full(self.name, self.rows, self.cols)

    def _weight_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Any]:
        r = self.rows
        if self.weight is None:
            return np.zeros((0, 0)), np.zeros((0, r)), np.zeros((r, 0)), np.eye(r), None
        W = self.weight
        if W.ninputs == 1 and r > 1:
            I = np.eye(r)
            return np.kron(I, W.A), np.kron(I, W.B), np.kron(I, W.C), np.kron(I, W.D), W.dt
        return np.asarray(W.A), np.asarray(W.B), np.asarray(W.C), np.asarray(W.D), W.dt

    def _us(self) -> "UncertainSystem":
        r, c = self.rows, self.cols
        Aw, Bw, Cw, Dw, dt = self._weight_matrices()
        n = Aw.shape[0]
        A = Aw
        B = np.hstack([Bw, np.zeros((n, c))])
        C = np.vstack([np.zeros((c, n)), Cw])
        D = np.block([[np.zeros((c, r)), np.eye(c)], [Dw, np.zeros((r, c))]])
        blk = self.block
        M = control.ss(A, B, C, D, dt=dt, inputs=list(blk.row_names()) + [f"u[{j}]" for j in range(c)],
                       outputs=list(blk.col_names()) + [f"y[{i}]" for i in range(r)],
                       states=[f"{self.name}_W_x[{i}]" for i in range(n)], name=self.name)
        return UncertainSystem(M, BlockStructure((blk,)), (self,))

    def as_uncertain(self) -> "UncertainSystem":
        """The element as an uncertain ``rows x cols`` system ``y = W Delta u``."""
        return self._us()


Element = Union[UReal, UComplex, UDynamic]


# ----------------------------------------------------------------------------------------------------------
# the uncertain system
# ----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class UncertainSystem(_Arithmetic):
    """An uncertain linear system ``Fu(M, Delta)`` with ``Delta = diag(structure.blocks)``.

    Parameters
    ----------
    M : control.StateSpace
        Inputs ``[Delta outputs (structure.rows), system inputs]``, outputs ``[Delta inputs (structure.cols),
        system outputs]``. The Delta channels are renamed ``block[i]`` on construction.
    structure : BlockStructure
    elements : tuple of UReal, UComplex, UDynamic
        One per block, in the same order and with the same names.

    Notes
    -----
    Build one from elements and systems by arithmetic (``UReal("k", 2, percent=10) * G``), from an affine
    parameter dependence (:meth:`from_affine`) or from an explicit M.
    """

    M: control.StateSpace
    structure: BlockStructure
    elements: tuple = field(default=())

    def __post_init__(self):
        M = self.M
        if isinstance(M, control.TransferFunction):
            M = control.ss(M)
        if not isinstance(M, control.StateSpace):
            raise InputError("UncertainSystem.M", f"must be a control.StateSpace, got {type(M).__name__}")
        S = self.structure
        if not isinstance(S, BlockStructure):
            raise InputError("UncertainSystem.structure", f"must be a BlockStructure, got {type(S).__name__}")
        els = tuple(self.elements)
        if len(set(S.names)) != len(S.names):
            raise InputError("UncertainSystem.structure", f"block names must be unique, got {list(S.names)}")
        if tuple(e.name for e in els) != S.names:
            raise InputError("UncertainSystem.elements",
                             f"element names {[e.name for e in els]} must match the blocks {list(S.names)}")
        for e, b in zip(els, S.blocks):
            if e.kind != b.kind or (b.kind == "full" and (e.rows, e.cols) != (b.rows, b.cols)):
                raise InputError(f"UncertainSystem.elements.{e.name}",
                                 f"a {type(e).__name__} does not fit the {b.kind} {b.rows}x{b.cols} block")
        if M.ninputs < S.rows or M.noutputs < S.cols:
            raise InputError("UncertainSystem.M", f"M has {M.ninputs} inputs and {M.noutputs} outputs; Delta "
                                                  f"needs {S.rows} inputs and {S.cols} outputs of M")
        rn, cn = S.row_names(), S.col_names()
        ext_in, ext_out = list(M.input_labels[S.rows:]), list(M.output_labels[S.cols:])
        for lab in ext_in:
            if lab in rn:
                raise InputError("UncertainSystem.M", f"input name {lab!r} is reserved for a Delta channel")
        for lab in ext_out:
            if lab in cn:
                raise InputError("UncertainSystem.M", f"output name {lab!r} is reserved for a Delta channel")
        if list(M.input_labels[:S.rows]) != list(rn) or list(M.output_labels[:S.cols]) != list(cn):
            M = control.ss(M.A, M.B, M.C, M.D, dt=M.dt, inputs=list(rn) + ext_in, outputs=list(cn) + ext_out,
                           states=list(M.state_labels), name=M.name)
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "elements", els)

    # -- construction -------------------------------------------------------------------------------------

    @classmethod
    def certain(cls, sys: Any) -> "UncertainSystem":
        """Wrap a plain StateSpace / TransferFunction / matrix as an uncertain system with no blocks."""
        return as_uncertain(sys)

    @classmethod
    def from_affine(cls, sys0: control.StateSpace, terms: Sequence[tuple], *, rtol: float = 1e-10,
                    atol: float = 0.0, name: str | None = None) -> "AffineUncertainty":
        """Uncertain model of an affine parameter dependence, factored to its numerical rank.

        ``A(delta) = A0 + sum_i delta_i dA_i``, likewise B, C, D, with each ``delta_i`` the normalized value of
        a :class:`UReal` (``A + delta A_hat``, ``B + delta B_hat``). For each element the
        matrix ``Phi = [[dA, dB], [dC, dD]]`` is factored by the SVD, ``Phi ~= L R`` with ``L = U_r S_r^1/2``
        and ``R = S_r^1/2 V_r^T``, keeping the singular values above ``max(atol, rtol * sigma_max)``; the
        element's real block is then repeated only ``r = rank`` times. Source: Zhou, Doyle & Glover (1996),
        Sec. 10.2 (LFT of an affine parameter dependence; the rank-r factorization gives the smallest
        repetition for that element).

        The resulting LFT is exactly affine (``M11 = 0``): ``M = [[0, R_x, R_u], [L_x, A0, B0], [L_y, C0, D0]]``
        in the usual ``[delta channels, states, inputs]`` layout.

        Parameters
        ----------
        sys0 : control.StateSpace
            The nominal model (``delta = 0``); its names are kept.
        terms : sequence of (UReal, dA, dB, dC, dD)
            Each term's matrices (``None`` for a zero matrix). Terms with the same element are added.
        rtol, atol : float
            Relative and absolute thresholds of the numerical rank.
        name : str, optional

        Returns
        -------
        AffineUncertainty
            The uncertain system and, per element, its rank and the discarded singular values.
        """
        if not isinstance(sys0, control.StateSpace):
            raise InputError("sys0", f"must be a control.StateSpace, got {type(sys0).__name__}")
        n, m, p = sys0.nstates, sys0.ninputs, sys0.noutputs
        grouped: dict[str, list] = {}
        order: list[str] = []
        for k, term in enumerate(terms):
            if len(term) != 5:
                raise InputError(f"terms[{k}]", "must be (element, dA, dB, dC, dD)")
            el = term[0]
            if not isinstance(el, UReal):
                raise InputError(f"terms[{k}]", f"the element must be a UReal, got {type(el).__name__}")
            mats = []
            for mname, mat, shape in zip(("dA", "dB", "dC", "dD"), term[1:], ((n, n), (n, m), (p, n), (p, m))):
                arr = np.zeros(shape) if mat is None else np.asarray(mat, dtype=float)
                if arr.size == 0 and 0 in shape:
                    arr = arr.reshape(shape)
                if arr.shape != shape:
                    raise InputError(f"terms[{k}].{mname}", f"must have shape {shape}, got {arr.shape}")
                if not np.all(np.isfinite(arr)):
                    raise InputError(f"terms[{k}].{mname}", "has non-finite entries")
                mats.append(arr)
            phi = np.block([[mats[0], mats[1]], [mats[2], mats[3]]])
            if el.name in grouped:
                if grouped[el.name][0] != el:
                    raise InputError(f"terms[{k}]", f"two different elements are named {el.name!r}")
                grouped[el.name][1] = grouped[el.name][1] + phi
            else:
                grouped[el.name] = [el, phi]
                order.append(el.name)
        Ls, Rs, blocks, elements, factors = [], [], [], [], []
        for nm in order:
            el, phi = grouped[nm]
            if phi.size:
                U, s, Vt = np.linalg.svd(phi, full_matrices=False)
            else:
                U, s, Vt = np.zeros((n + p, 0)), np.zeros(0), np.zeros((0, n + m))
            smax = float(s[0]) if s.size else 0.0
            tol = max(float(atol), float(rtol) * smax)
            r = int(np.sum(s > tol)) if smax > 0 else 0
            factors.append(AffineFactor(nm, r, tuple(float(v) for v in s), tuple(float(v) for v in s[r:]), tol))
            if r == 0:
                continue
            sq = np.sqrt(s[:r])
            Ls.append(U[:, :r] * sq)
            Rs.append(sq[:, None] * Vt[:r, :])
            blocks.append(Block.real(nm, r))
            elements.append(el)
        L = np.hstack(Ls) if Ls else np.zeros((n + p, 0))
        R = np.vstack(Rs) if Rs else np.zeros((0, n + m))
        nd = L.shape[1]
        A0, B0, C0, D0 = (np.asarray(x, dtype=float) for x in (sys0.A, sys0.B, sys0.C, sys0.D))
        A = A0
        B = np.hstack([L[:n, :], B0])
        C = np.vstack([R[:, :n], C0])
        D = np.block([[np.zeros((nd, nd)), R[:, n:]], [L[n:, :], D0]])
        S = BlockStructure(tuple(blocks))
        kwargs = {"name": name} if name is not None else {"name": sys0.name}
        M = control.ss(A, B, C, D, dt=sys0.dt, inputs=list(S.row_names()) + list(sys0.input_labels),
                       outputs=list(S.col_names()) + list(sys0.output_labels), states=list(sys0.state_labels),
                       **kwargs)
        return AffineUncertainty(UncertainSystem(M, S, tuple(elements)), tuple(factors))

    # -- description --------------------------------------------------------------------------------------

    def _us(self) -> "UncertainSystem":
        return self

    @property
    def name(self) -> str:
        return self.M.name

    @property
    def dt(self) -> Any:
        return self.M.dt

    def isctime(self, strict: bool = False) -> bool:
        return self.M.isctime(strict=strict)

    def isdtime(self, strict: bool = False) -> bool:
        return self.M.isdtime(strict=strict)

    @property
    def nstates(self) -> int:
        return self.M.nstates

    @property
    def ninputs(self) -> int:
        return self.M.ninputs - self.structure.rows

    @property
    def noutputs(self) -> int:
        return self.M.noutputs - self.structure.cols

    @property
    def input_labels(self) -> list[str]:
        return list(self.M.input_labels[self.structure.rows:])

    @property
    def output_labels(self) -> list[str]:
        return list(self.M.output_labels[self.structure.cols:])

    @property
    def state_labels(self) -> list[str]:
        return list(self.M.state_labels)

    @property
    def element_names(self) -> tuple[str, ...]:
        return self.structure.names

    def element(self, name: str) -> Element:
        for e in self.elements:
            if e.name == name:
                return e
        raise InputError("element", f"no uncertain element named {name!r}; elements: "
                                    f"{', '.join(self.structure.names) or '(none)'}")

    def __repr__(self) -> str:
        blocks = ", ".join(f"{b.name}:{b.kind}{'x' + str(b.repeat) if b.is_scalar else f'{b.rows}x{b.cols}'}"
                           for b in self.structure)
        return (f"UncertainSystem({self.name!r}: {self.noutputs} outputs, {self.ninputs} inputs, "
                f"{self.nstates} states, dt={self.dt!r}, Delta=[{blocks}])")

    # -- evaluation ---------------------------------------------------------------------------------------

    def nominal(self) -> control.StateSpace:
        """The nominal model (every ``delta = 0``): M's external channels with the Delta channels open."""
        S = self.structure
        M = self.M
        return control.ss(M.A, M.B[:, S.rows:], M.C[S.cols:, :], M.D[S.cols:, S.rows:], dt=M.dt,
                          inputs=self.input_labels, outputs=self.output_labels, states=self.state_labels,
                          name=M.name)

    def normalize(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Convert physical values ``{name: value}`` of real or complex elements to normalized deltas."""
        out = {}
        for nm, v in values.items():
            el = self.element(nm)
            if isinstance(el, UDynamic):
                raise UnsupportedError(f"values.{nm}", "unmodelled dynamics have no physical value; pass the "
                                                       "normalized Delta to substitute()")
            out[nm] = el.normalize(v)
        return out

    def delta_matrix(self, deltas: Mapping[str, Any]) -> np.ndarray:
        """The constant Delta (``structure.rows x structure.cols``) for normalized values of every block.

        Real blocks take a real number, complex blocks a complex number, full blocks a ``rows x cols``
        matrix. Use it with :func:`helirobust.robust.lft.lft_upper` on a frequency-response sample of M.
        """
        S = self.structure
        self._check_keys(deltas, require_all=True)
        Dl = np.zeros((S.rows, S.cols), dtype=complex)
        offs = S.offsets()
        for b in S.blocks:
            rs, cs = offs[b.name]
            v = deltas[b.name]
            if b.kind == "full":
                arr = np.asarray(v, dtype=complex)
                if arr.ndim == 0 and arr == 0:
                    arr = np.zeros((b.rows, b.cols), dtype=complex)
                if arr.shape != (b.rows, b.cols):
                    raise InputError(f"deltas.{b.name}", f"must be {b.rows}x{b.cols}, got shape {arr.shape}")
                Dl[rs, cs] = arr
            else:
                val = complex(v)
                if b.kind == "real" and val.imag != 0:
                    raise InputError(f"deltas.{b.name}", f"a real parameter takes a real delta, got {v!r}")
                Dl[rs, cs] = val * np.eye(b.repeat)
        return Dl if np.any(Dl.imag) else Dl.real

    def _check_keys(self, deltas: Mapping[str, Any], require_all: bool) -> None:
        names = set(self.structure.names)
        for nm in deltas:
            if nm not in names:
                raise InputError(f"deltas.{nm}", f"no uncertain element named {nm!r}; elements: "
                                                 f"{', '.join(self.structure.names) or '(none)'}")
        if require_all:
            missing = [nm for nm in self.structure.names if nm not in deltas]
            if missing:
                raise InputError("deltas", f"no value for {', '.join(missing)}; give every element (0 is "
                                           "its nominal) or use substitute() for a partial substitution")

    def _block_system(self, b: Block, v: Any) -> Raw:
        """The Delta block of ``b`` at the normalized value ``v`` as matrices (static or dynamic)."""
        what = f"deltas.{b.name}"
        if isinstance(v, control.TransferFunction):
            v = control.ss(v)
        if isinstance(v, control.StateSpace):
            if b.kind == "real":
                raise InputError(what, "a real parameter takes a real number, not a system")
            raw = to_raw(v, what)
            if b.kind == "complex":
                if (raw.p, raw.m) != (1, 1):
                    raise InputError(what, f"a complex scalar block takes a SISO system, got {raw.p}x{raw.m}")
                I = np.eye(b.repeat)
                raw = Raw(np.kron(I, raw.A), np.kron(I, raw.B), np.kron(I, raw.C), np.kron(I, raw.D), raw.dt,
                           (None,) * b.repeat, (None,) * b.repeat,
                           tuple(f"{b.name}_x[{i}]" for i in range(b.repeat * raw.n)), b.name, True)
            else:
                if (raw.p, raw.m) != (b.rows, b.cols):
                    raise InputError(what, f"must be a {b.rows}x{b.cols} system, got {raw.p}x{raw.m}")
                raw = Raw(raw.A, raw.B, raw.C, raw.D, raw.dt, raw.inputs, raw.outputs,
                           tuple(f"{b.name}_x[{i}]" for i in range(raw.n)), b.name, True)
            return raw
        if b.kind == "full":
            arr = np.asarray(v)
            if arr.ndim == 0 and arr == 0:
                arr = np.zeros((b.rows, b.cols))
            if arr.shape != (b.rows, b.cols):
                raise InputError(what, f"must be a {b.rows}x{b.cols} matrix or system, got shape {arr.shape}")
        else:
            if isinstance(v, (complex, np.complexfloating)) and np.imag(v) != 0:
                raise UnsupportedError(what, "a complex value cannot be substituted into a (real) StateSpace; "
                                             "use delta_matrix() with lft_upper on a frequency response, or "
                                             "a real-rational SISO system for the block")
            arr = _finite_real(np.real(v) if isinstance(v, (complex, np.complexfloating)) else v, what) \
                * np.eye(b.repeat)
        arr = np.asarray(arr)
        if np.iscomplexobj(arr):
            if np.any(arr.imag):
                raise UnsupportedError(what, "a complex matrix cannot be substituted into a (real) StateSpace")
            arr = arr.real
        if not np.all(np.isfinite(arr)):
            raise InputError(what, "has non-finite entries")
        return to_raw(arr.astype(float), what)

    def substitute(self, deltas: Mapping[str, Any], *, cond_limit: float = DEFAULT_COND_LIMIT,
                   name: str | None = None) -> "UncertainSystem":
        """Fix some elements at **normalized** values; the others stay uncertain.

        Parameters
        ----------
        deltas : mapping of element name to value
            Real block: a real ``delta`` (``[-1, 1]`` is the uncertainty set; other values extrapolate).
            Complex block: a real ``delta`` or a real-rational SISO system ``delta(s)`` (python-control's
            StateSpace is real, so a complex number is refused). Full block: a real ``rows x cols`` matrix or
            a ``rows x cols`` system. Convert physical values with :meth:`normalize`.
        cond_limit : float
            Condition number above which ``I - D11 Delta`` counts as singular.

        Returns
        -------
        UncertainSystem
            ``Fu`` over the substituted blocks; the remaining blocks keep their order.

        Raises
        ------
        WellPosednessError
            ``I - D11 Delta`` is singular at these values.
        """
        self._check_keys(deltas, require_all=False)
        S = self.structure
        offs = S.offsets()
        sub = [b for b in S.blocks if b.name in deltas]
        keep = [b for b in S.blocks if b.name not in deltas]
        if not sub:
            return self
        rows = [i for b in sub for i in range(offs[b.name][0].start, offs[b.name][0].stop)]
        rows += [i for b in keep for i in range(offs[b.name][0].start, offs[b.name][0].stop)]
        cols = [j for b in sub for j in range(offs[b.name][1].start, offs[b.name][1].stop)]
        cols += [j for b in keep for j in range(offs[b.name][1].start, offs[b.name][1].stop)]
        Mr = to_raw(self.M, "M").permute(rows + list(range(S.rows, self.M.ninputs)),
                                          cols + list(range(S.cols, self.M.noutputs)))
        parts = [self._block_system(b, deltas[b.name]) for b in sub]
        Dl = _blkdiag_raw(parts)
        Mss = from_raw(Mr, self.M.name, "M")
        Dsys = from_raw(Dl, "Delta", "Delta")
        res = lft_upper(Mss, Dsys, cond_limit=cond_limit, name=name or self.M.name)  # M is a StateSpace
        kept = BlockStructure(tuple(keep))
        els = tuple(e for e in self.elements if e.name not in deltas)
        return UncertainSystem(res, kept, els)

    def evaluate(self, deltas: Mapping[str, Any], *, cond_limit: float = DEFAULT_COND_LIMIT,
                 name: str | None = None) -> control.StateSpace:
        """The certain model at **normalized** values of every element (see :meth:`substitute`).

        Raises
        ------
        InputError
            An element has no value (give 0 for its nominal).
        WellPosednessError
            ``I - D11 Delta`` is singular at these values.
        """
        self._check_keys(deltas, require_all=True)
        return self.substitute(deltas, cond_limit=cond_limit, name=name).nominal()

    def evaluate_batch(self, deltas, *, cond_limit: float = DEFAULT_COND_LIMIT) -> tuple[np.ndarray, ...]:
        """Stacked ``(A, B, C, D)`` of the certain model at many normalized values of real scalar elements.

        The batched form of :meth:`evaluate`, vectorized over the samples (a Monte Carlo of ten thousand
        models in tens of milliseconds). With ``M = [[A, B1, B2], [C1, D11, D12], [C2, D21, D22]]`` (Delta
        channels first) and ``Q_i = Delta_i (I - D11 Delta_i)^-1``: ``A_i = A + B1 Q_i C1``,
        ``B_i = B2 + B1 Q_i D12``, ``C_i = C2 + D21 Q_i C1``, ``D_i = D22 + D21 Q_i D12`` (the upper LFT, Zhou,
        Doyle & Glover, *Robust and Optimal Control*, 1996, Sec. 10.1; docs/architecture.md).

        Parameters
        ----------
        deltas : array_like, shape (N, n_blocks)
            Normalized value of each block (in the order of :attr:`structure`) per sample; a 1-D array for a
            single block.
        cond_limit : float
            Largest condition number of ``I - D11 Delta_i`` accepted (as in :meth:`evaluate`).

        Returns
        -------
        A, B, C, D : numpy.ndarray
            Shapes ``(N, n, n)``, ``(N, n, m)``, ``(N, p, n)``, ``(N, p, m)``.

        Raises
        ------
        UnsupportedError
            A block that is not a real scalar.
        InputError
            Deltas of the wrong shape or not finite.
        WellPosednessError
            ``I - D11 Delta_i`` is singular (to ``cond_limit``) for some sample (the first is named).
        """
        S = self.structure
        for b in S.blocks:
            if b.kind != "real":
                raise UnsupportedError("deltas", f"block {b.name!r} is {b.kind}; the batched evaluation takes real "
                                                 "scalars only (use evaluate for the others)")
        d = np.asarray(deltas, dtype=float)
        if d.ndim == 1:
            d = d[:, None]
        if d.ndim != 2 or d.shape[1] != len(S.blocks):
            raise InputError("deltas", f"must have shape (N, {len(S.blocks)}), got {np.shape(deltas)}")
        if not np.all(np.isfinite(d)):
            raise InputError("deltas", "must be finite")
        r = S.rows
        A, B, C, D = (np.asarray(getattr(self.M, k), dtype=float) for k in "ABCD")
        B1, B2, C1, C2 = B[:, :r], B[:, r:], C[:r], C[r:]
        D11, D12, D21, D22 = D[:r, :r], D[:r, r:], D[r:, :r], D[r:, r:]
        diag = np.repeat(d, [b.repeat for b in S.blocks], axis=1)  # (N, r): delta of each Delta channel
        if np.any(D11):
            Dl = diag[:, :, None] * np.eye(r)[None]
            W = np.eye(r)[None] - D11[None] @ Dl
            # as check_invertible: max(sigma_max, 1 + ||D11|| ||Delta_i||) / sigma_min (a loop gain that cancels
            # to round-off is singular relative to its terms)
            with np.errstate(all="ignore"):
                sv = np.linalg.svd(W, compute_uv=False)
                smin = sv[:, -1]
                top = np.maximum(sv[:, 0], 1.0 + np.linalg.norm(D11, 2) * np.max(np.abs(diag), axis=1))
                cond = np.where(smin > 0, top / np.where(smin > 0, smin, 1.0), np.inf)
            bad = np.flatnonzero(~(cond <= cond_limit))
            if bad.size:
                i = int(bad[0])
                raise WellPosednessError(f"I - D11 Delta is singular at sample {i} (deltas {d[i].tolist()}, "
                                         f"condition number {cond[i]:.3g} > {cond_limit:g}): the interconnection "
                                         "is not well posed there; shrink the uncertainty range")
            Q = np.swapaxes(np.linalg.solve(np.swapaxes(W, 1, 2), np.swapaxes(Dl, 1, 2)), 1, 2)  # Dl W^-1
            QC1, QD12 = Q @ C1, Q @ D12
        else:
            QC1, QD12 = diag[:, :, None] * C1[None], diag[:, :, None] * D12[None]
        return A[None] + B1 @ QC1, B2[None] + B1 @ QD12, C2[None] + D21 @ QC1, D22[None] + D21 @ QD12

    def sample_deltas(self, n: int, rng: np.random.Generator, *,
                      pole_range: tuple[float, float] = DEFAULT_POLE_RANGE) -> list[dict[str, Any]]:
        """Draw ``n`` normalized values of every element.

        * real block: ``delta ~ U[-1, 1]``;
        * complex block: a real-rational SISO ``delta(s) = rho * sign * (a - s) / (a + s)`` with
          ``rho = sqrt(U[0, 1])`` (uniform on the disc in area), a random sign and the all-pass pole ``a``
          log-uniform in ``pole_range`` (rad/s): as s runs over the imaginary axis ``delta(j w)`` sweeps a
          half circle of radius rho, so the sample is a stable system with ``||delta||_inf = rho <= 1``;
        * full block: ``Delta(s) = N (a - s) / (a + s)`` with ``N`` a Gaussian matrix scaled to
          ``sigma_max(N) ~ U[0, 1]``, so ``||Delta||_inf = sigma_max(N) <= 1``.

        In discrete time the all-pass is ``(1 - q z) / (z - q)`` with ``q = exp(-a dt)`` (``dt = 1`` when the
        sampling time is unspecified). A static M (``dt = None``) gets continuous-time samples.

        Parameters
        ----------
        n : int
        rng : numpy.random.Generator
        pole_range : (float, float)
            Range (rad/s) of the all-pass pole for complex and full blocks.

        Returns
        -------
        list of dict
            ``n`` mappings ``{element name: delta}`` ready for :meth:`evaluate`.
        """
        if not isinstance(rng, np.random.Generator):
            raise InputError("rng", f"must be a numpy.random.Generator, got {type(rng).__name__}")
        if not isinstance(n, (int, np.integer)) or n < 0:
            raise InputError("n", f"must be a non-negative integer, got {n!r}")
        lo, hi = (float(pole_range[0]), float(pole_range[1]))
        if not 0 < lo <= hi:
            raise InputError("pole_range", f"must be 0 < low <= high, got {pole_range!r}")
        dt = self.M.dt
        out = []
        for _ in range(int(n)):
            d: dict[str, Any] = {}
            for b in self.structure.blocks:
                if b.kind == "real":
                    d[b.name] = float(rng.uniform(-1.0, 1.0))
                    continue
                a = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
                if b.kind == "complex":
                    gain = float(np.sqrt(rng.uniform(0.0, 1.0))) * (1.0 if rng.uniform() < 0.5 else -1.0)
                    d[b.name] = _allpass(a, dt, np.array([[gain]]))
                else:
                    N = rng.standard_normal((b.rows, b.cols))
                    smax = np.linalg.norm(N, 2)
                    N = N * (rng.uniform(0.0, 1.0) / smax) if smax > 0 else N
                    d[b.name] = _allpass(a, dt, N)
            out.append(d)
        return out

    def sample(self, n: int, rng: np.random.Generator, *,
               pole_range: tuple[float, float] = DEFAULT_POLE_RANGE) -> list[control.StateSpace]:
        """``n`` certain models at random values drawn by :meth:`sample_deltas` (same ``rng`` use)."""
        return [self.evaluate(d) for d in self.sample_deltas(n, rng, pole_range=pole_range)]

    # -- interconnection ----------------------------------------------------------------------------------

    def series(self, other: Any) -> "UncertainSystem":
        """``other`` after ``self`` (``other * self``)."""
        return series(self, other)

    def parallel(self, other: Any) -> "UncertainSystem":
        return parallel(self, other)

    def feedback(self, other: Any = 1, sign: int = -1) -> "UncertainSystem":
        return feedback(self, other, sign=sign)

    def append(self, *others: Any) -> "UncertainSystem":
        return append(self, *others)

    def lft_lower(self, K: Any, *, ny: int | None = None, nu: int | None = None,
                  measurements: Sequence[str] | None = None, controls: Sequence[str] | None = None,
                  cond_limit: float = DEFAULT_COND_LIMIT, name: str | None = None) -> "UncertainSystem":
        """Close the lower loop with an (uncertain or certain) controller ``K``, keeping Delta.

        ``Fl(P, K) = P11 + P12 K (I - P22 K)^-1 P21`` on the external channels: the closed loop of an uncertain
        plant is uncertain. By default the last ``ny = K.ninputs`` outputs feed K and K drives the last
        ``nu = K.noutputs`` inputs; ``measurements`` / ``controls`` name them instead (in K's input / output
        order). A certain plant closed with an uncertain controller is ``as_uncertain(P).lft_lower(K)``; the
        lower LFT of certain systems is :func:`helirobust.robust.lft.lft_lower`. Source: Zhou, Doyle & Glover
        (1996), Sec. 10.1.

        Raises
        ------
        WellPosednessError
            ``I - D22 K`` is singular.
        """
        return _lft_lower(self, K, ny=ny, nu=nu, measurements=measurements, controls=controls,
                          cond_limit=cond_limit, name=name)

    def select(self, outputs: Sequence[str | int] | None = None,
               inputs: Sequence[str | int] | None = None) -> "UncertainSystem":
        """The subsystem with the given outputs and inputs (names or indices), in the order given."""
        S = self.structure
        oi = list(range(self.noutputs)) if outputs is None else _idx(self.output_labels, outputs, "outputs")
        ii = list(range(self.ninputs)) if inputs is None else _idx(self.input_labels, inputs, "inputs")
        M = self.M
        ip = list(range(S.rows)) + [S.rows + i for i in ii]
        op = list(range(S.cols)) + [S.cols + i for i in oi]
        sub = control.ss(M.A, M.B[:, ip], M.C[op, :], M.D[np.ix_(op, ip)], dt=M.dt,
                         inputs=[M.input_labels[i] for i in ip], outputs=[M.output_labels[i] for i in op],
                         states=list(M.state_labels), name=M.name)
        return UncertainSystem(sub, S, self.elements)

    def with_state_order(self, states: Sequence[str]) -> "UncertainSystem":
        """The same system with its states permuted into the order of ``states`` (each state named once): a
        similarity transform by a permutation, so every member of the family is the same system."""
        have = list(self.state_labels)
        want = [str(x) for x in states]
        if sorted(want) != sorted(have) or len(set(want)) != len(want):
            raise InputError("states", f"must name each of the {len(have)} states {have} once, got {want}")
        p = [have.index(x) for x in want]
        M = self.M
        A, B, C = (np.asarray(X, dtype=float) for X in (M.A, M.B, M.C))
        M2 = control.ss(A[np.ix_(p, p)], B[p, :], C[:, p], M.D, dt=M.dt, inputs=list(M.input_labels),
                        outputs=list(M.output_labels), states=want, name=M.name)
        return UncertainSystem(M2, self.structure, self.elements)

    def rename(self, *, inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None,
               states: Sequence[str] | None = None, name: str | None = None) -> "UncertainSystem":
        """A copy with new names for the system's own inputs, outputs, states or for the system."""
        M, S = self.M, self.structure
        ins = self.input_labels if inputs is None else list(inputs)
        outs = self.output_labels if outputs is None else list(outputs)
        sts = self.state_labels if states is None else list(states)
        for what, got, want in (("inputs", ins, self.ninputs), ("outputs", outs, self.noutputs),
                                ("states", sts, self.nstates)):
            if len(got) != want or len(set(got)) != len(got):
                raise InputError(f"rename.{what}", f"needs {want} distinct names, got {list(got)}")
        M2 = control.ss(M.A, M.B, M.C, M.D, dt=M.dt, inputs=list(S.row_names()) + ins,
                        outputs=list(S.col_names()) + outs, states=sts, name=name or M.name)
        return UncertainSystem(M2, S, self.elements)

    def inv(self, *, cond_limit: float = DEFAULT_COND_LIMIT, name: str | None = None) -> "UncertainSystem":
        """The inverse system (inputs and outputs swapped), for a square system with invertible feedthrough.

        Partial inversion of M on its external channels, which commutes with closing Delta
        (Zhou, Doyle & Glover 1996, Sec. 10.3): ``Fu(M, Delta)^-1 = Fu(M_inv, Delta)``.

        Raises
        ------
        WellPosednessError
            The feedthrough ``D`` of the external channels is singular.
        """
        S = self.structure
        if self.ninputs != self.noutputs:
            raise InputError("inv", f"only a square system can be inverted, got {self.noutputs}x{self.ninputs}")
        M = self.M
        A, B, C, D = (np.asarray(x, dtype=float) for x in (M.A, M.B, M.C, M.D))
        r, c = S.rows, S.cols
        Bw, Bu, Cz, Cy = B[:, :r], B[:, r:], C[:c, :], C[c:, :]
        Dzw, Dzu, Dyw, Dyu = D[:c, :r], D[:c, r:], D[c:, :r], D[c:, r:]
        check_invertible(Dyu, "D (the feedthrough of the system to invert)", cond_limit)
        Di = np.linalg.inv(Dyu)
        A2 = A - Bu @ Di @ Cy
        B2 = np.hstack([Bw - Bu @ Di @ Dyw, Bu @ Di])
        C2 = np.vstack([Cz - Dzu @ Di @ Cy, -Di @ Cy])
        D2 = np.block([[Dzw - Dzu @ Di @ Dyw, Dzu @ Di], [-Di @ Dyw, Di]])
        Mi = control.ss(A2, B2, C2, D2, dt=M.dt, inputs=list(S.row_names()) + self.output_labels,
                        outputs=list(S.col_names()) + self.input_labels, states=self.state_labels,
                        **({"name": name} if name else {}))
        return UncertainSystem(Mi, S, self.elements)


@dataclass(frozen=True)
class AffineFactor:
    """How one element's affine term was factored (:meth:`UncertainSystem.from_affine`).

    Attributes
    ----------
    name : str
        Element name.
    rank : int
        Numerical rank kept: the element's real block is repeated ``rank`` times (0: the element dropped out).
    singular_values : tuple of float
        All singular values of ``[[dA, dB], [dC, dD]]``, largest first.
    discarded : tuple of float
        The singular values at or below ``tol`` (dropped); the largest is the 2-norm of the error in
        ``[[dA, dB], [dC, dD]]``.
    tol : float
        The threshold used, ``max(atol, rtol * sigma_max)``.
    """

    name: str
    rank: int
    singular_values: tuple[float, ...]
    discarded: tuple[float, ...]
    tol: float


@dataclass(frozen=True)
class AffineUncertainty:
    """Result of :meth:`UncertainSystem.from_affine`.

    Attributes
    ----------
    system : UncertainSystem
    factors : tuple of AffineFactor
        One per distinct element, in the order of first appearance in ``terms``.
    """

    system: UncertainSystem
    factors: tuple[AffineFactor, ...]

    @property
    def ranks(self) -> dict[str, int]:
        return {f.name: f.rank for f in self.factors}

    @property
    def discarded(self) -> dict[str, tuple[float, ...]]:
        return {f.name: f.discarded for f in self.factors}



# ----------------------------------------------------------------------------------------------------------
# internals
# ----------------------------------------------------------------------------------------------------------


def _is_scalar(x: Any) -> bool:
    return isinstance(x, (numbers.Number, np.number)) and not isinstance(x, bool)


def _real_scalar(x: Any, what: str) -> float:
    if isinstance(x, (complex, np.complexfloating)):
        if np.imag(x) != 0:
            raise UnsupportedError(what, f"a complex gain {x!r} cannot be part of a (real) StateSpace")
        x = np.real(x)
    return _finite_real(x, what)


def _idx(labels: Sequence[str], chosen: Sequence[str | int], what: str) -> list[int]:
    if isinstance(chosen, (str, int)):
        chosen = [chosen]
    out = []
    for c in chosen:
        if isinstance(c, (int, np.integer)):
            if not 0 <= c < len(labels):
                raise InputError(what, f"index {c} out of range for {len(labels)} channels")
            out.append(int(c))
        elif c in labels:
            out.append(list(labels).index(c))
        else:
            raise InputError(what, f"no channel named {c!r}; channels: {', '.join(labels)}")
    return out


def _allpass(a: float, dt: Any, N: np.ndarray) -> control.StateSpace:
    """``N * f`` with the first-order all-pass ``f(s) = (a - s)/(a + s)`` (or its discrete counterpart),
    realized on the smaller side of N. ``||N f||_inf = sigma_max(N)``."""
    r, c = N.shape
    k = min(r, c)
    if dt is None or dt == 0:
        pole, b, dterm, dt_out = -a, 2.0 * a, -1.0, 0
    else:
        h = 1.0 if dt is True else float(dt)
        q = float(np.exp(-a * h))
        pole, b, dterm, dt_out = q, 1.0 - q * q, -q, dt
    I = np.eye(k)
    if c <= r:  # N (f I_c)
        return control.ss(pole * I, b * I, N, dterm * N, dt=dt_out)
    return control.ss(pole * I, b * N, I, dterm * N, dt=dt_out)  # (f I_r) N


def _blkdiag_raw(parts: Sequence[Raw]) -> Raw:
    """Block diagonal of the substituted Delta blocks (all real matrices)."""

    def bd(mats, shape_r, shape_c):
        out = np.zeros((sum(shape_r), sum(shape_c)))
        r = c = 0
        for m, dr, dc in zip(mats, shape_r, shape_c):
            out[r:r + dr, c:c + dc] = m
            r += dr
            c += dc
        return out

    ns = [p.n for p in parts]
    ms = [p.m for p in parts]
    ps = [p.p for p in parts]
    dt = None
    for p in parts:
        try:
            dt = control.common_timebase(dt, p.dt)
        except ValueError as exc:
            raise InputError("deltas", f"the substituted systems have incompatible timebases "
                                       f"{[q.dt for q in parts]}") from exc
    return Raw(bd([p.A for p in parts], ns, ns), bd([p.B for p in parts], ns, ms),
                bd([p.C for p in parts], ps, ns), bd([p.D for p in parts], ps, ms), dt,
                sum((p.inputs for p in parts), ()), sum((p.outputs for p in parts), ()),
                sum((p.states for p in parts), ()), "Delta", any(p.is_ss for p in parts))


def as_uncertain(sys: Any) -> UncertainSystem:
    """Coerce an element, a StateSpace, a TransferFunction or a real matrix to an :class:`UncertainSystem`.

    A plain system becomes an uncertain system with no blocks; a scalar becomes a 1x1 static gain; an
    element becomes its uncertain gain (:meth:`UReal.as_uncertain`).
    """
    if isinstance(sys, UncertainSystem):
        return sys
    if isinstance(sys, (UReal, UComplex, UDynamic)):
        return sys.as_uncertain()
    if isinstance(sys, control.TransferFunction):
        sys = control.ss(sys)
    if isinstance(sys, control.StateSpace):
        return UncertainSystem(sys, BlockStructure(()), ())
    raw = to_raw(sys, "system")
    if np.iscomplexobj(raw.D) and np.any(raw.D.imag):
        raise UnsupportedError("system", "a complex matrix cannot be part of a (real) StateSpace")
    D = np.real(raw.D)
    return UncertainSystem(control.ss(np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)),
                                      D), BlockStructure(()), ())


@dataclass(frozen=True)
class _Aug:
    """Block diagonal of several uncertain systems with the merged Delta channels first."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: Any
    structure: BlockStructure
    elements: tuple
    in_off: tuple[int, ...]  # offset of each part's external inputs among all external inputs
    out_off: tuple[int, ...]
    parts: tuple[UncertainSystem, ...]
    states: tuple[str, ...]

    @property
    def nr(self) -> int:
        return self.structure.rows

    @property
    def nc(self) -> int:
        return self.structure.cols


def _merge_elements(parts: Sequence[UncertainSystem], order: Sequence[int] | None = None):
    """Merged structure (row/col sources indexing ``parts``) and elements; blocks are ordered by first
    appearance in ``parts`` taken in ``order`` (default: as given)."""
    order = list(range(len(parts))) if order is None else list(order)
    m = merge_structures([parts[i].structure for i in order])
    merged = MergedStructure(m.structure, tuple((order[i], j) for i, j in m.row_source),
                             tuple((order[i], j) for i, j in m.col_source))
    seen: dict[str, Element] = {}
    for p in (parts[i] for i in order):
        for e in p.elements:
            if e.name in seen:
                if seen[e.name] is not e and seen[e.name] != e:
                    raise InputError(f"Delta.{e.name}", f"two different elements share the name {e.name!r}: "
                                                        f"{seen[e.name]!r} and {e!r}")
            else:
                seen[e.name] = e
    return merged, tuple(seen[nm] for nm in merged.structure.names)


def _augment(parts: Sequence[UncertainSystem], what: str, order: Sequence[int] | None = None) -> _Aug:
    merged, elements = _merge_elements(parts, order)
    dt = None
    for p in parts:
        try:
            dt = control.common_timebase(dt, p.dt)
        except ValueError as exc:
            raise InputError(what, f"systems with incompatible timebases: {[q.dt for q in parts]}") from exc
    ns = [p.nstates for p in parts]
    mi = [p.M.ninputs for p in parts]
    mo = [p.M.noutputs for p in parts]
    n = sum(ns)
    A = np.zeros((n, n))
    Bf = np.zeros((n, sum(mi)))
    Cf = np.zeros((sum(mo), n))
    Df = np.zeros((sum(mo), sum(mi)))
    xo = io = oo = 0
    gin, gout = [], []
    for p, nx, m_, p_ in zip(parts, ns, mi, mo):
        M = p.M
        A[xo:xo + nx, xo:xo + nx] = M.A
        Bf[xo:xo + nx, io:io + m_] = M.B
        Cf[oo:oo + p_, xo:xo + nx] = M.C
        Df[oo:oo + p_, io:io + m_] = M.D
        gin.append(io)
        gout.append(oo)
        xo, io, oo = xo + nx, io + m_, oo + p_
    in_perm = [gin[i] + j for i, j in merged.row_source]
    out_perm = [gout[i] + j for i, j in merged.col_source]
    in_off, out_off = [], []
    for k, p in enumerate(parts):
        in_off.append(len(in_perm) - merged.structure.rows)
        out_off.append(len(out_perm) - merged.structure.cols)
        in_perm += [gin[k] + p.structure.rows + j for j in range(p.ninputs)]
        out_perm += [gout[k] + p.structure.cols + j for j in range(p.noutputs)]
    states = tuple(unique_labels([(p.name, p.state_labels) for p in parts], "x[{}]"))
    return _Aug(A, Bf[:, in_perm], Cf[out_perm, :], Df[np.ix_(out_perm, in_perm)], dt, merged.structure,
                elements, tuple(in_off), tuple(out_off), tuple(parts), states)


def _close(aug: _Aug, Q: np.ndarray, E: np.ndarray, H: np.ndarray, G: np.ndarray, inputs: Sequence[str | None],
           outputs: Sequence[str | None], name: str | None, label: str,
           cond_limit: float = DEFAULT_COND_LIMIT, Hu: np.ndarray | None = None) -> UncertainSystem:
    """Static interconnection of the parts' external channels.

    With ``u`` all parts' inputs and ``y`` all parts' outputs: ``u = Q y + E r`` and the result's outputs are
    ``H y + Hu u + G r`` (r: the result's inputs). The Delta channels pass through unchanged, so the result is
    ``Fu(M', Delta)`` with the merged Delta (Zhou, Doyle & Glover 1996, Sec. 10.2).
    """
    r, c = aug.nr, aug.nc
    A, B, C, D = aug.A, aug.B, aug.C, aug.D
    Bd, Bu, Cz, Cy = B[:, :r], B[:, r:], C[:c, :], C[c:, :]
    Dzd, Dzu, Dyd, Dyu = D[:c, :r], D[:c, r:], D[c:, :r], D[c:, r:]
    X = np.eye(Q.shape[0]) - Q @ Dyu
    check_invertible(X, label, cond_limit, 1.0 + norm2(Q) * norm2(Dyu))
    Kx = np.linalg.solve(X, Q @ Cy) if X.size else np.zeros((0, A.shape[0]))
    Kd = np.linalg.solve(X, Q @ Dyd) if X.size else np.zeros((0, r))
    Kr = np.linalg.solve(X, E) if X.size else np.zeros((0, E.shape[1]))
    yx, yd, yr = Cy + Dyu @ Kx, Dyd + Dyu @ Kd, Dyu @ Kr
    if Hu is None:
        Hu = np.zeros((H.shape[0], Q.shape[0]))
    A2 = A + Bu @ Kx
    B2 = np.hstack([Bd + Bu @ Kd, Bu @ Kr])
    C2 = np.vstack([Cz + Dzu @ Kx, H @ yx + Hu @ Kx])
    D2 = np.block([[Dzd + Dzu @ Kd, Dzu @ Kr], [H @ yd + Hu @ Kd, H @ yr + Hu @ Kr + G]])
    S = aug.structure
    rn, cn = S.row_names(), S.col_names()
    ins = unique_labels([(None, inputs)], "u[{}]", reserved=rn)
    outs = unique_labels([(None, outputs)], "y[{}]", reserved=cn)
    kwargs = {"name": name} if name else {}
    M = control.ss(A2, B2, C2, D2, dt=aug.dt, inputs=list(rn) + ins, outputs=list(cn) + outs,
                   states=list(aug.states), **kwargs)
    return UncertainSystem(M, S, aug.elements)


def _labels(parts: Sequence[UncertainSystem], kind: str) -> list[str]:
    groups = [(p.name, p.input_labels if kind == "in" else p.output_labels) for p in parts]
    return unique_labels(groups, "u[{}]" if kind == "in" else "y[{}]")


def _gain(k: float, labels: Sequence[str]) -> UncertainSystem:
    """Static gain ``k I`` whose inputs and outputs carry ``labels`` (scaling keeps a system's names)."""
    n = len(labels)
    return as_uncertain(control.ss(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((n, 0)), k * np.eye(n),
                                   inputs=list(labels), outputs=list(labels)))


def _mul(left: UncertainSystem, right: Any) -> UncertainSystem:
    """``left * right``: right first, then left (python-control's convention for ``*``)."""
    if _is_scalar(right):
        return series(left, _gain(_real_scalar(right, "*"), left.output_labels))
    return _series([as_uncertain(right), left], order=[1, 0])  # blocks ordered as written: left first


def _rmul(right: UncertainSystem, left: Any) -> UncertainSystem:
    """``left * right`` with ``left`` not an uncertain system."""
    if _is_scalar(left):
        return series(right, _gain(_real_scalar(left, "*"), right.output_labels))
    return _series([right, as_uncertain(left)], order=[1, 0])


def _add(a: UncertainSystem, b: Any) -> UncertainSystem:
    if _is_scalar(b):
        if (a.noutputs, a.ninputs) != (1, 1):
            raise InputError("+", f"adding a scalar to a {a.noutputs}x{a.ninputs} system is ambiguous; "
                                  "add a matrix of the same shape")
        b = np.array([[_real_scalar(b, "+")]])
    return parallel(a, as_uncertain(b))


# ----------------------------------------------------------------------------------------------------------
# interconnection functions
# ----------------------------------------------------------------------------------------------------------


def series(*systems: Any, name: str | None = None) -> UncertainSystem:
    """Cascade: the output of each system drives the next (``series(G1, G2) = G2 * G1``).

    The result has the inputs of the first system and the outputs of the last; states in order.
    """
    if not systems:
        raise InputError("series", "needs at least one system")
    return _series([as_uncertain(s) for s in systems], name=name)


def _series(parts: list[UncertainSystem], name: str | None = None,
            order: Sequence[int] | None = None) -> UncertainSystem:
    for k in range(len(parts) - 1):
        if parts[k].noutputs != parts[k + 1].ninputs:
            raise InputError("series", f"system {k} has {parts[k].noutputs} outputs but system {k + 1} has "
                                       f"{parts[k + 1].ninputs} inputs")
    aug = _augment(parts, "series", order)
    nu, ny = sum(p.ninputs for p in parts), sum(p.noutputs for p in parts)
    Q = np.zeros((nu, ny))
    for k in range(1, len(parts)):
        for j in range(parts[k].ninputs):
            Q[aug.in_off[k] + j, aug.out_off[k - 1] + j] = 1.0
    E = np.zeros((nu, parts[0].ninputs))
    E[:parts[0].ninputs, :] = np.eye(parts[0].ninputs)
    H = np.zeros((parts[-1].noutputs, ny))
    H[:, aug.out_off[-1]:] = np.eye(parts[-1].noutputs)
    G = np.zeros((parts[-1].noutputs, parts[0].ninputs))
    return _close(aug, Q, E, H, G, parts[0].input_labels, parts[-1].output_labels, name,
                  "I - Q D (series connection)")


def parallel(a: Any, b: Any, *, name: str | None = None) -> UncertainSystem:
    """Sum ``a + b`` of two systems with the same shape (names of ``a``)."""
    pa, pb = as_uncertain(a), as_uncertain(b)
    if (pa.noutputs, pa.ninputs) != (pb.noutputs, pb.ninputs):
        raise InputError("parallel", f"shapes differ: {pa.noutputs}x{pa.ninputs} and {pb.noutputs}x{pb.ninputs}")
    aug = _augment([pa, pb], "parallel")
    m, p = pa.ninputs, pa.noutputs
    Q = np.zeros((2 * m, 2 * p))
    E = np.vstack([np.eye(m), np.eye(m)])
    H = np.hstack([np.eye(p), np.eye(p)])
    return _close(aug, Q, E, H, np.zeros((p, m)), pa.input_labels, pa.output_labels, name,
                  "I (parallel connection)")


def feedback(sys: Any, other: Any = 1, sign: int = -1, *, name: str | None = None,
             cond_limit: float = DEFAULT_COND_LIMIT) -> UncertainSystem:
    """Feedback loop ``u1 = r + sign * other(y1)``; the output is ``y1`` (python-control's ``feedback``).

    ``feedback(G, K)`` with the default negative sign is ``G (I + K G)^-1``. Either operand may be uncertain;
    the result keeps ``sys``'s names.

    Raises
    ------
    WellPosednessError
        ``I - sign * D_other D_sys`` is singular.
    """
    ps = as_uncertain(sys)
    if _is_scalar(other):
        if ps.ninputs != ps.noutputs:
            raise InputError("feedback", "a scalar feedback gain needs a square system")
        other = _real_scalar(other, "feedback") * np.eye(ps.noutputs)
    po = as_uncertain(other)
    if (po.ninputs, po.noutputs) != (ps.noutputs, ps.ninputs):
        raise InputError("feedback", f"the feedback system must be {ps.ninputs}x{ps.noutputs}, got "
                                     f"{po.noutputs}x{po.ninputs}")
    if sign not in (1, -1):
        raise InputError("feedback.sign", f"must be +1 or -1, got {sign!r}")
    Ds = ps.nominal().D
    Do = po.nominal().D
    label = f"I {'+' if sign < 0 else '-'} D_K D_G (feedback algebraic loop)"
    check_invertible(np.eye(ps.ninputs) - sign * Do @ Ds, label, cond_limit, 1.0 + norm2(Do) * norm2(Ds))
    aug = _augment([ps, po], "feedback")
    m, p = ps.ninputs, ps.noutputs
    Q = np.zeros((m + p, p + m))
    Q[:m, p:] = sign * np.eye(m)
    Q[m:, :p] = np.eye(p)
    E = np.vstack([np.eye(m), np.zeros((p, m))])
    H = np.hstack([np.eye(p), np.zeros((p, m))])
    return _close(aug, Q, E, H, np.zeros((p, m)), ps.input_labels, ps.output_labels, name, label, cond_limit)


def append(*systems: Any, name: str | None = None) -> UncertainSystem:
    """Block-diagonal combination: inputs and outputs concatenated (clashing names get the system name)."""
    if not systems:
        raise InputError("append", "needs at least one system")
    parts = [as_uncertain(s) for s in systems]
    aug = _augment(parts, "append")
    nu, ny = sum(p.ninputs for p in parts), sum(p.noutputs for p in parts)
    return _close(aug, np.zeros((nu, ny)), np.eye(nu), np.eye(ny), np.zeros((ny, nu)), _labels(parts, "in"),
                  _labels(parts, "out"), name, "I (append)")


def hstack(*systems: Any, name: str | None = None) -> UncertainSystem:
    """``[G1 G2 ...]``: inputs concatenated, outputs added (all systems have the same outputs count)."""
    if not systems:
        raise InputError("hstack", "needs at least one system")
    parts = [as_uncertain(s) for s in systems]
    p = parts[0].noutputs
    if any(q.noutputs != p for q in parts):
        raise InputError("hstack", f"all systems need {p} outputs, got {[q.noutputs for q in parts]}")
    aug = _augment(parts, "hstack")
    nu = sum(q.ninputs for q in parts)
    H = np.hstack([np.eye(p)] * len(parts))
    return _close(aug, np.zeros((nu, p * len(parts))), np.eye(nu), H, np.zeros((p, nu)), _labels(parts, "in"),
                  parts[0].output_labels, name, "I (hstack)")


def vstack(*systems: Any, name: str | None = None) -> UncertainSystem:
    """``[G1; G2; ...]``: one shared input vector, outputs concatenated."""
    if not systems:
        raise InputError("vstack", "needs at least one system")
    parts = [as_uncertain(s) for s in systems]
    m = parts[0].ninputs
    if any(q.ninputs != m for q in parts):
        raise InputError("vstack", f"all systems need {m} inputs, got {[q.ninputs for q in parts]}")
    aug = _augment(parts, "vstack")
    ny = sum(q.noutputs for q in parts)
    E = np.vstack([np.eye(m)] * len(parts))
    return _close(aug, np.zeros((m * len(parts), ny)), E, np.eye(ny), np.zeros((ny, m)), parts[0].input_labels,
                  _labels(parts, "out"), name, "I (vstack)")


def _lft_lower(P: Any, K: Any, *, ny: int | None, nu: int | None, measurements: Sequence[str] | None,
               controls: Sequence[str] | None, cond_limit: float, name: str | None) -> UncertainSystem:
    """:meth:`UncertainSystem.lft_lower` of ``as_uncertain(P)``."""
    pp, pk = as_uncertain(P), as_uncertain(K)
    if ny is not None and ny != pk.ninputs:
        raise InputError("ny", f"K has {pk.ninputs} inputs, not ny={ny}")
    if nu is not None and nu != pk.noutputs:
        raise InputError("nu", f"K has {pk.noutputs} outputs, not nu={nu}")
    ny, nu = pk.ninputs, pk.noutputs
    meas = (_idx(pp.output_labels, measurements, "measurements") if measurements is not None
            else list(range(pp.noutputs - ny, pp.noutputs)))
    ctrl = (_idx(pp.input_labels, controls, "controls") if controls is not None
            else list(range(pp.ninputs - nu, pp.ninputs)))
    if len(meas) != ny or len(ctrl) != nu or min(meas + ctrl, default=0) < 0:
        raise InputError("K", f"K is {nu}x{ny} but {len(meas)} measurements and {len(ctrl)} controls were chosen "
                              f"from a plant with {pp.noutputs} outputs and {pp.ninputs} inputs")
    if len(set(meas)) != ny or len(set(ctrl)) != nu:
        raise InputError("measurements/controls", "a channel is listed twice")
    w = [i for i in range(pp.ninputs) if i not in set(ctrl)]
    zz = [i for i in range(pp.noutputs) if i not in set(meas)]
    D22 = pp.nominal().D[np.ix_(meas, ctrl)]
    DK = pk.nominal().D
    check_invertible(np.eye(ny) - D22 @ DK, "I - D22 K", cond_limit, 1.0 + norm2(D22) * norm2(DK))
    aug = _augment([pp, pk], "lft_lower")
    mP, pP = pp.ninputs, pp.noutputs
    Q = np.zeros((mP + ny, pP + nu))
    for k, ci in enumerate(ctrl):
        Q[ci, pP + k] = 1.0
    for j, mi in enumerate(meas):
        Q[mP + j, mi] = 1.0
    E = np.zeros((mP + ny, len(w)))
    for k, wi in enumerate(w):
        E[wi, k] = 1.0
    H = np.zeros((len(zz), pP + nu))
    for k, zi in enumerate(zz):
        H[k, zi] = 1.0
    return _close(aug, Q, E, H, np.zeros((len(zz), len(w))), [pp.input_labels[i] for i in w],
                  [pp.output_labels[i] for i in zz], name, "I - D22 K", cond_limit)


def interconnect(syslist: Sequence[Any], connections: Any = None, inplist: Any = None, outlist: Any = None, *,
                 inputs: Any = None, outputs: Any = None, name: str | None = None,
                 cond_limit: float = DEFAULT_COND_LIMIT, **kwargs) -> UncertainSystem:
    """Named interconnection of certain and uncertain systems, with python-control's ``interconnect`` syntax.

    Takes the arguments of ``control.interconnect`` (connections by ``"sys.signal"`` names, ``inplist``,
    ``outlist``, ``inputs``, ``outputs``, ``check_unused``, ...). Systems are referred to by their names
    (``UncertainSystem.name`` is M's name); only their own inputs and outputs can be named, the Delta channels
    are carried through and merged by element name (order of first appearance in ``syslist``).

    python-control is used only to parse the specification into its connection, input and output maps; the
    closed interconnection is then solved exactly by linear algebra (python-control 0.10 builds a linear
    interconnection by finite differences and resolves algebraic loops by fixed-point iteration, which
    fails with "algebraic loop detected" whenever both sides of a loop have feedthrough, even with a loop
    gain of 0.01).

    Returns
    -------
    UncertainSystem

    Raises
    ------
    InputError
        python-control rejects the specification (its message is kept).
    WellPosednessError
        The algebraic loop ``I - C_map D`` of the interconnection is singular.
    """
    parts = [as_uncertain(s) for s in syslist]

    def shell_fn(t, x, u, params):  # pragma: no cover - shells are never simulated
        raise RuntimeError("interface shell: not a simulation model")

    shells = []
    for p in parts:
        kw = {"inputs": p.input_labels, "outputs": p.output_labels, "name": p.name, "dt": p.dt}
        if p.nstates:
            shells.append(control.nlsys(shell_fn, shell_fn, states=p.state_labels, **kw))
        else:
            shells.append(control.nlsys(None, shell_fn, **kw))
    kw = dict(kwargs)
    if name is not None:
        kw["name"] = name
    try:
        spec = control.interconnect(shells, connections=connections, inplist=inplist, outlist=outlist,
                                    inputs=inputs, outputs=outputs, **kw)
    except (ValueError, TypeError) as exc:
        raise InputError("interconnect", str(exc)) from exc
    aug = _augment(parts, "interconnect")
    nsub_out = sum(p.noutputs for p in parts)
    Om = np.asarray(spec.output_map, dtype=float)
    aug = _Aug(aug.A, aug.B, aug.C, aug.D, aug.dt, aug.structure, aug.elements, aug.in_off, aug.out_off,
               aug.parts, tuple(spec.state_labels))
    return _close(aug, np.asarray(spec.connect_map, dtype=float), np.asarray(spec.input_map, dtype=float),
                  Om[:, :nsub_out], np.zeros((spec.noutputs, spec.ninputs)), list(spec.input_labels),
                  list(spec.output_labels), name or spec.name, "I - C_map D (interconnection algebraic loop)",
                  cond_limit, Hu=Om[:, nsub_out:])
