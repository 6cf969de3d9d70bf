"""Airframe parameter files: loading, validation and generic parameter access.

An airframe is one TOML file. Its top-level keys are ``name``, ``kind`` (``"nonlinear"`` for a
first-principles model that :mod:`helirobust.heli.model` can fly, ``"linear"`` for an identified linear
model), ``description`` and ``source``; every other top-level entry is a block (a TOML table) of numbers
with an optional ``source`` string. The blocks, their fields, units and constraints are declared once,
in the block dataclasses below (field metadata); the loader, the validator, :meth:`Airframe.parameter`,
:meth:`Airframe.with_parameter`, :meth:`Airframe.parameter_names` and the flat parameter vector of the
compiled model (:meth:`Airframe.to_vector`) are all driven by those declarations.

Presets shipped with the package (``helirobust/heli/airframes/*.toml``):

* ``xcell60`` -- MIT X-Cell 60 SE, V. Gavrilets, "Dynamic Model for a Miniature Aerobatic Helicopter",
  Handbook of Unmanned Aerial Vehicles, Springer 2015, ch. 15, Table 15.1 ([G15]); full nonlinear model.
* ``r50`` -- Yamaha R-50 identified hover model, B. Mettler, M. B. Tischler, T. Kanade, CMU-RI-TR-00-03
  (2000) ([MTK]); linear only, published in ft, s, rad and normalized servo units.

Validation is strict: an unknown key, a missing field, a value of the wrong type, a non-finite number
or a value outside its physical range (nonpositive mass or inertia, an inertia matrix that is not
positive definite, a lower actuator limit above the upper one, ...) each raise
:class:`helirobust.errors.AirframeError` naming the dotted field and the reason.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar, Iterable, Mapping

import numpy as np

from ..errors import AirframeError, UnsupportedError
from .signals import INPUTS

__all__ = [
    "Airframe",
    "PresetInfo",
    "MassBlock",
    "InertiaBlock",
    "MainRotorBlock",
    "FlappingBlock",
    "TailRotorBlock",
    "VerticalFinBlock",
    "HorizontalStabilizerBlock",
    "FuselageBlock",
    "ActuatorsBlock",
    "IdentifiedHoverBlock",
    "KINDS",
    "NONLINEAR_BLOCKS",
    "LINEAR_BLOCKS",
    "VECTOR_BLOCKS",
    "VECTOR_FIELDS",
    "VECTOR_INDEX",
    "LAYOUT_VERSION",
    "PRESET_DIR",
    "load_airframe",
    "list_presets",
    "parse_airframe",
]

#: Folder of the preset files shipped with the package.
PRESET_DIR: Path = Path(__file__).resolve().parent / "airframes"

#: Airframe kinds.
KINDS: tuple[str, ...] = ("nonlinear", "linear")

_TOP_LEVEL_STRINGS = ("name", "kind", "description", "source")


def _spec(unit: str, description: str, constraint: str = "finite") -> dict[str, str]:
    """Field metadata: unit, description and constraint.

    Constraints: ``"finite"`` (any finite number), ``"positive"`` (> 0), ``"nonnegative"`` (>= 0),
    ``"fraction"`` (0 <= value <= 1).
    """
    return {"unit": unit, "description": description, "constraint": constraint}


def _f(unit: str, description: str, constraint: str = "finite") -> Any:
    return field(metadata=_spec(unit, description, constraint))


# ---------------------------------------------------------------------------------------------------------
# Blocks of a nonlinear (first-principles) airframe. Field order is the order of the parameter vector.
# ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MassBlock:
    """Mass [G15 Table 15.1]."""

    m: float = _f("kg", "total mass", "positive")


@dataclass(frozen=True)
class InertiaBlock:
    """Moments and product of inertia about the c.g., body axes (x forward, y right, z down).

    ``I_xz`` is the product of inertia in the sign convention of the standard rigid-body moment equations
    ``L = I_xx p' - I_xz (r' + p q) + (I_zz - I_yy) q r`` (B. L. Stevens, F. L. Lewis, Aircraft Control and
    Simulation, 2nd ed., ch. 1). [G15] neglects it (0); it is kept as a parameter.
    """

    I_xx: float = _f("kg m^2", "roll moment of inertia", "positive")
    I_yy: float = _f("kg m^2", "pitch moment of inertia", "positive")
    I_zz: float = _f("kg m^2", "yaw moment of inertia", "positive")
    I_xz: float = _f("kg m^2", "product of inertia (x-z)")


@dataclass(frozen=True)
class MainRotorBlock:
    """Main rotor: geometry, blade aerodynamics, speed, hub [G15 Table 15.1; momentum inflow as in the text of G15]."""

    R: float = _f("m", "radius", "positive")
    c: float = _f("m", "blade chord", "positive")
    n_blades: float = _f("-", "number of blades (solidity sigma = n_blades c / (pi R))", "positive")
    a: float = _f("1/rad", "blade lift-curve slope", "positive")
    C_D0: float = _f("-", "blade profile drag coefficient", "nonnegative")
    C_T_max: float = _f("-", "maximum thrust coefficient (C_T is clipped to +-C_T_max)", "positive")
    Omega: float = _f("rad/s", "rotor speed (constant: no engine or governor dynamics)", "positive")
    h: float = _f("m", "hub height above the c.g.")
    K_beta: float = _f("N m/rad", "hub torsional stiffness", "nonnegative")
    eta_w: float = _f("-", "wake-contraction / non-ideal-wake coefficient of the momentum inflow", "positive")


@dataclass(frozen=True)
class FlappingBlock:
    """Lumped tip-path-plane flapping with the stabilizer bar [G15 Eqs 15.17-15.18]."""

    gamma_fb: float = _f("-", "stabilizer-bar Lock number (tau_e = 16 / (gamma_fb Omega))", "positive")
    A_lon: float = _f("rad/rad", "longitudinal cyclic to flap gain at nominal rotor speed")
    B_lat: float = _f("rad/rad", "lateral cyclic to flap gain at nominal rotor speed")
    K_mu: float = _f("-", "scaling of the flap response to speed", "nonnegative")
    Omega_nom: float = _f("rad/s", "nominal rotor speed of the flap gains (gains scale with (Omega/Omega_nom)^2)",
                          "positive")


@dataclass(frozen=True)
class TailRotorBlock:
    """Tail rotor: geometry, aerodynamics, gearing, position [G15 Table 15.1; tail-rotor model in Eqs 15.35-15.51]."""

    R: float = _f("m", "radius", "positive")
    c: float = _f("m", "blade chord", "positive")
    n_blades: float = _f("-", "number of blades", "positive")
    a: float = _f("1/rad", "blade lift-curve slope", "positive")
    C_T_max: float = _f("-", "maximum thrust coefficient", "positive")
    gear_ratio: float = _f("-", "tail-rotor to main-rotor speed ratio", "positive")
    pitch_trim: float = _f("rad", "blade-pitch offset: blade pitch = delta_p + pitch_trim")
    l: float = _f("m", "hub distance behind the c.g.")  # noqa: E741 - the symbol of [G15]
    h: float = _f("m", "hub height above the c.g. (positive: used by the wake-skew model)", "positive")
    eta_w: float = _f("-", "wake-contraction coefficient of the momentum inflow", "positive")


@dataclass(frozen=True)
class VerticalFinBlock:
    """Vertical fin [G15 Table 15.1; fin model in Eqs 15.35-15.51]."""

    S: float = _f("m^2", "effective area", "nonnegative")
    C_La: float = _f("1/rad", "lift-curve slope", "nonnegative")
    eps_tr: float = _f("-", "fraction of the fin in the tail-rotor wake", "fraction")
    l: float = _f("m", "distance behind the c.g.")  # noqa: E741
    h: float = _f("m", "height above the c.g.")


@dataclass(frozen=True)
class HorizontalStabilizerBlock:
    """Horizontal stabilizer [G15 Table 15.1; stabilizer model in Eqs 15.35-15.51]."""

    S: float = _f("m^2", "effective area", "nonnegative")
    C_La: float = _f("1/rad", "lift-curve slope", "nonnegative")
    l: float = _f("m", "distance behind the c.g.")  # noqa: E741


@dataclass(frozen=True)
class FuselageBlock:
    """Fuselage drag, effective flat-plate areas that already include the drag coefficient [G15 Table 15.1]."""

    S_x: float = _f("m^2", "frontal drag area", "nonnegative")
    S_y: float = _f("m^2", "side drag area", "nonnegative")
    S_z: float = _f("m^2", "vertical drag area", "nonnegative")


@dataclass(frozen=True)
class ActuatorsBlock:
    """Control limits and servo dynamics [G15, 'Actuators'].

    Limits are on the inputs of the model (blade pitch, rad): main-rotor collective ``delta_e``,
    longitudinal cyclic ``delta_c``, lateral cyclic ``delta_a``, and tail-rotor pitch ``delta_p`` about its
    trim offset. The swashplate servos are second order with a lag (pole ``servo_pole``, zero
    ``servo_zero``); the tail servo is second order. The model's ``rhs`` does not use this block; the
    simulation layer does.
    """

    delta_e_min: float = _f("rad", "collective lower limit")
    delta_e_max: float = _f("rad", "collective upper limit")
    delta_c_min: float = _f("rad", "longitudinal cyclic lower limit")
    delta_c_max: float = _f("rad", "longitudinal cyclic upper limit")
    delta_a_min: float = _f("rad", "lateral cyclic lower limit")
    delta_a_max: float = _f("rad", "lateral cyclic upper limit")
    delta_p_min: float = _f("rad", "tail-rotor pitch lower limit (about pitch_trim)")
    delta_p_max: float = _f("rad", "tail-rotor pitch upper limit (about pitch_trim)")
    servo_wn: float = _f("rad/s", "swashplate servo natural frequency", "positive")
    servo_zeta: float = _f("-", "swashplate servo damping ratio", "positive")
    servo_pole: float = _f("rad/s", "swashplate servo lag pole (corner frequency)", "positive")
    servo_zero: float = _f("rad/s", "swashplate servo lag zero (corner frequency)", "positive")
    tail_servo_wn: float = _f("rad/s", "tail servo natural frequency", "positive")
    tail_servo_zeta: float = _f("-", "tail servo damping ratio", "positive")


# ---------------------------------------------------------------------------------------------------------
# Block of a linear (identified) airframe: Mettler's R-50 hover model, in its published units.
# ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class IdentifiedHoverBlock:
    """Yamaha R-50 identified hover model [MTK], in the published units: ft, s, rad, normalized servo units.

    Equations (Mettler's form; ``tau_f`` and ``tau_s`` multiply the flapping derivatives)::

        u'  = Xu u - g theta + Xa a              v'  = Yv v + g phi + Yb b + Yped d_ped
        p'  = Lu u + Lv v + Lb b + Lw w          q'  = Mu u + Mv v + Ma a + Mw w + Mcol d_col
        phi' = p                                  theta' = q
        tau_f a' = -tau_f q - a + Ab b + Ac c + Alat d_lat + Alon d_lon
        tau_f b' = -tau_f p + Ba a - b + Bd d + Blat d_lat + Blon d_lon
        w'  = Za a + Zb b + Zw w + Zr r + Zcol d_col
        r'  = Nv v + Np p + Nw w + Nr r + Nrfb r_fb + Nped d_ped + Ncol d_col
        r_fb' = Kr r + Krfb r_fb
        tau_s c' = -tau_s q - c + Clon d_lon      tau_s d' = -tau_s p - d + Dlat d_lat
    """

    g: float = _f("ft/s^2", "gravity as used by the identified model", "positive")
    Xu: float = _f("1/s", "X_u")
    Xa: float = _f("ft/s^2/rad", "X_a")
    Yv: float = _f("1/s", "Y_v")
    Yb: float = _f("ft/s^2/rad", "Y_b")
    Lu: float = _f("rad/s^2/(ft/s)", "L_u")
    Lv: float = _f("rad/s^2/(ft/s)", "L_v")
    Lb: float = _f("1/s^2", "L_b")
    Lw: float = _f("rad/s^2/(ft/s)", "L_w")
    Mu: float = _f("rad/s^2/(ft/s)", "M_u")
    Mv: float = _f("rad/s^2/(ft/s)", "M_v")
    Ma: float = _f("1/s^2", "M_a")
    Mw: float = _f("rad/s^2/(ft/s)", "M_w")
    tau_f: float = _f("s", "main-rotor flapping time constant", "positive")
    Ab: float = _f("-", "A_b")
    Ac: float = _f("-", "A_c")
    Ba: float = _f("-", "B_a")
    Bd: float = _f("-", "B_d")
    Za: float = _f("ft/s^2/rad", "Z_a")
    Zb: float = _f("ft/s^2/rad", "Z_b")
    Zw: float = _f("1/s", "Z_w")
    Zr: float = _f("ft/s^2/(rad/s)", "Z_r")
    Nv: float = _f("rad/s^2/(ft/s)", "N_v")
    Np: float = _f("1/s", "N_p")
    Nw: float = _f("rad/s^2/(ft/s)", "N_w")
    Nr: float = _f("1/s", "N_r")
    Nrfb: float = _f("1/s", "N_rfb")
    Kr: float = _f("-", "K_r")
    Krfb: float = _f("1/s", "K_rfb")
    tau_s: float = _f("s", "stabilizer-bar flapping time constant", "positive")
    Yped: float = _f("ft/s^2/unit", "Y_ped")
    Mcol: float = _f("rad/s^2/unit", "M_col")
    Alat: float = _f("rad/unit", "A_lat")
    Alon: float = _f("rad/unit", "A_lon")
    Blat: float = _f("rad/unit", "B_lat")
    Blon: float = _f("rad/unit", "B_lon")
    Zcol: float = _f("ft/s^2/unit", "Z_col")
    Nped: float = _f("rad/s^2/unit", "N_ped")
    Ncol: float = _f("rad/s^2/unit", "N_col")
    Clon: float = _f("rad/unit", "C_lon")
    Dlat: float = _f("rad/unit", "D_lat")


_BLOCK_TYPES: dict[str, type] = {
    "mass": MassBlock,
    "inertia": InertiaBlock,
    "main_rotor": MainRotorBlock,
    "flapping": FlappingBlock,
    "tail_rotor": TailRotorBlock,
    "vertical_fin": VerticalFinBlock,
    "horizontal_stabilizer": HorizontalStabilizerBlock,
    "fuselage": FuselageBlock,
    "actuators": ActuatorsBlock,
    "identified": IdentifiedHoverBlock,
}

#: Blocks of a nonlinear airframe, all required, in file order.
NONLINEAR_BLOCKS: tuple[str, ...] = (
    "mass", "inertia", "main_rotor", "flapping", "tail_rotor", "vertical_fin", "horizontal_stabilizer",
    "fuselage", "actuators",
)
#: Blocks of a linear (identified) airframe, all required.
LINEAR_BLOCKS: tuple[str, ...] = ("identified",)
_KIND_BLOCKS = {"nonlinear": NONLINEAR_BLOCKS, "linear": LINEAR_BLOCKS}

#: Blocks that make up the flat parameter vector of the compiled model (:meth:`Airframe.to_vector`).
VECTOR_BLOCKS: tuple[str, ...] = (
    "mass", "inertia", "main_rotor", "flapping", "tail_rotor", "vertical_fin", "horizontal_stabilizer", "fuselage",
)


def _dotted_names(blocks: tuple[str, ...]) -> tuple[str, ...]:
    """``"block.field"`` of every field of ``blocks``, in block and then field order."""
    return tuple(f"{b}.{f.name}" for b in blocks for f in dataclasses.fields(_BLOCK_TYPES[b]))


#: Dotted names of the entries of the parameter vector, in order.
VECTOR_FIELDS: tuple[str, ...] = _dotted_names(VECTOR_BLOCKS)
#: Position of each dotted name in the parameter vector.
VECTOR_INDEX: dict[str, int] = {n: i for i, n in enumerate(VECTOR_FIELDS)}
#: Version of the vector layout. The compiled model checks it at import (its on-disk numba cache cannot see
#: a change of layout made in this file); bump it here and in ``model.py`` when VECTOR_FIELDS changes.
LAYOUT_VERSION: int = 1


@dataclass(frozen=True)
class PresetInfo:
    """A preset airframe shipped with the package.

    Attributes
    ----------
    name : str
        Preset name, accepted by :func:`load_airframe`.
    description : str
        One line.
    kind : str
        ``"nonlinear"`` or ``"linear"``.
    source : str
        Bibliographic source of the data.
    path : str
        The preset file.
    """

    name: str
    description: str
    kind: str
    source: str
    path: str


@dataclass(frozen=True)
class Airframe:
    """A validated airframe: metadata and frozen parameter blocks.

    Blocks not used by the airframe's kind are ``None`` (a nonlinear airframe has no ``identified`` block;
    a linear one has only ``identified``). Build one with :func:`load_airframe`; derive variants with
    :meth:`with_parameter` / :meth:`with_mass`, which validate the new value.

    Parameters are addressed by dotted names ``"block.field"``, e.g. ``"mass.m"``, ``"inertia.I_xz"``,
    ``"main_rotor.K_beta"``, ``"flapping.gamma_fb"``, ``"identified.Lb"``.
    """

    name: str
    kind: str
    description: str = ""
    source: str = ""
    path: str | None = None
    mass: MassBlock | None = None
    inertia: InertiaBlock | None = None
    main_rotor: MainRotorBlock | None = None
    flapping: FlappingBlock | None = None
    tail_rotor: TailRotorBlock | None = None
    vertical_fin: VerticalFinBlock | None = None
    horizontal_stabilizer: HorizontalStabilizerBlock | None = None
    fuselage: FuselageBlock | None = None
    actuators: ActuatorsBlock | None = None
    identified: IdentifiedHoverBlock | None = None
    #: ``(block, source)`` pairs: the source string given in each block of the file.
    block_sources: tuple[tuple[str, str], ...] = ()

    BLOCKS: ClassVar[tuple[str, ...]] = tuple(_BLOCK_TYPES)

    # -- structure --------------------------------------------------------------------------------------

    def blocks(self) -> tuple[str, ...]:
        """Names of the blocks this airframe has, in file order."""
        return _KIND_BLOCKS[self.kind]

    def parameter_names(self) -> tuple[str, ...]:
        """Dotted names of every numeric parameter of this airframe, in file order."""
        return _dotted_names(self.blocks())

    def parameter_info(self, name: str) -> dict[str, str]:
        """Unit, description and constraint of a parameter."""
        block, fname = self._split(name)
        for f in dataclasses.fields(_BLOCK_TYPES[block]):
            if f.name == fname:
                return dict(f.metadata)
        raise AssertionError("unreachable")  # _split checked the name

    def _split(self, name: str) -> tuple[str, str]:
        if not isinstance(name, str) or name.count(".") != 1:
            raise AirframeError(str(name), "parameter names are 'block.field', e.g. 'mass.m'", self.name)
        block, fname = name.split(".")
        if block not in self.blocks():
            raise AirframeError(name, f"unknown parameter: this {self.kind} airframe has blocks "
                                      f"{', '.join(self.blocks())}", self.name)
        names = [f.name for f in dataclasses.fields(_BLOCK_TYPES[block])]
        if fname not in names:
            raise AirframeError(name, f"unknown parameter; block '{block}' has {', '.join(names)}", self.name)
        return block, fname

    # -- generic access ---------------------------------------------------------------------------------

    def parameter(self, name: str) -> float:
        """Value of the parameter ``"block.field"`` (SI unless the block says otherwise)."""
        block, fname = self._split(name)
        return float(getattr(getattr(self, block), fname))

    def with_parameter(self, name: str, value: float) -> "Airframe":
        """A copy with one parameter changed; the new value is validated like a file entry.

        Raises
        ------
        AirframeError
            Unknown name, non-numeric or non-finite value, a value outside the field's range, or a
            cross-field constraint broken (e.g. ``I_xz^2 >= I_xx I_zz``).
        """
        return self._with_values([(name, value)])

    def with_parameters(self, values: Mapping[str, float]) -> "Airframe":
        """A copy with several parameters changed (each validated, then cross-checked per block)."""
        return self._with_values(values.items())

    def _with_values(self, items: Iterable[tuple[str, float]]) -> "Airframe":
        """A copy with the ``(name, value)`` pairs ``items`` set: each value checked, then each changed block."""
        out = self
        changed: dict[str, dict[str, float]] = {}
        for name, value in items:
            block, fname = out._split(name)
            changed.setdefault(block, {})[fname] = _check_number(name, value, out.parameter_info(name)["constraint"],
                                                                 self.name)
        for block, fields_ in changed.items():
            new_block = dataclasses.replace(getattr(out, block), **fields_)
            _check_block(block, new_block, self.name)
            out = dataclasses.replace(out, **{block: new_block})
        return out

    def with_mass(self, m: float) -> "Airframe":
        """A copy with mass ``m`` (kg). Inertias are kept (the paper's uncertainty is on mass only).

        Raises
        ------
        UnsupportedError
            For a linear airframe (an identified model has no mass parameter).
        """
        if self.kind != "nonlinear":
            raise UnsupportedError("mass.m", f"airframe '{self.name}' is an identified linear model with no mass "
                                             "parameter; a mass override needs a nonlinear airframe such as xcell60")
        return self.with_parameter("mass.m", m)

    def require_nonlinear(self, what: str) -> None:
        """Raise :class:`UnsupportedError` unless this airframe has a nonlinear model."""
        if self.kind != "nonlinear":
            raise UnsupportedError(
                "airframe", f"'{self.name}' is a hover-only identified linear model (kind = '{self.kind}'); "
                            f"{what} needs a nonlinear airframe such as xcell60")

    # -- vectors for the compiled model -----------------------------------------------------------------

    @cached_property
    def _vector(self) -> np.ndarray:
        self.require_nonlinear("the nonlinear model")
        # Kept writable so the compiled kernels see one array type; never mutated (to_vector hands out copies).
        return np.array([self.parameter(n) for n in VECTOR_FIELDS], dtype=np.float64)

    def to_vector(self) -> np.ndarray:
        """The physics parameters as a flat float64 vector, ordered as :data:`VECTOR_FIELDS`.

        Raises
        ------
        UnsupportedError
            For a linear airframe.
        """
        return np.array(self._vector)

    def input_limits(self) -> dict[str, tuple[float, float]]:
        """``{input: (lo, hi)}`` in rad, for the inputs of :data:`helirobust.heli.signals.INPUTS`.

        A linear airframe has no published limits: its bounds are ``(-inf, inf)``.
        """
        if self.actuators is None:
            return {n: (-math.inf, math.inf) for n in INPUTS}
        a = self.actuators
        return {n: (float(getattr(a, f"{n}_min")), float(getattr(a, f"{n}_max"))) for n in INPUTS}

    # -- serialisation ----------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The airframe as a plain dict shaped like its TOML file."""
        out: dict[str, Any] = {"name": self.name, "kind": self.kind, "description": self.description,
                               "source": self.source}
        sources = dict(self.block_sources)
        for b in self.blocks():
            d = dataclasses.asdict(getattr(self, b))
            if b in sources:
                d["source"] = sources[b]
            out[b] = d
        return out


# ---------------------------------------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------------------------------------


def _check_number(fieldname: str, value: Any, constraint: str, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise AirframeError(fieldname, f"expected a number, got {type(value).__name__} {value!r}", source)
    v = float(value)
    if not math.isfinite(v):
        raise AirframeError(fieldname, f"must be a finite number, got {v}", source)
    if constraint == "positive" and not v > 0.0:
        raise AirframeError(fieldname, f"must be positive, got {v:g}", source)
    if constraint == "nonnegative" and not v >= 0.0:
        raise AirframeError(fieldname, f"must be nonnegative, got {v:g}", source)
    if constraint == "fraction" and not 0.0 <= v <= 1.0:
        raise AirframeError(fieldname, f"must lie in [0, 1], got {v:g}", source)
    return v


def _check_block(name: str, block: Any, source: str | None) -> None:
    """Cross-field constraints of one block."""
    if name == "inertia":
        if not block.I_xz ** 2 < block.I_xx * block.I_zz:
            raise AirframeError("inertia.I_xz", f"the inertia matrix must be positive definite: I_xz^2 = "
                                                f"{block.I_xz ** 2:g} must be below I_xx I_zz = "
                                                f"{block.I_xx * block.I_zz:g}", source)
    elif name == "actuators":
        for n in INPUTS:
            lo, hi = getattr(block, f"{n}_min"), getattr(block, f"{n}_max")
            if not lo < hi:
                raise AirframeError(f"actuators.{n}_min", f"lower limit {lo:g} must be below the upper limit "
                                                          f"actuators.{n}_max = {hi:g}", source)


def parse_airframe(data: Mapping[str, Any], source: str | None = None, default_name: str = "airframe") -> Airframe:
    """Validate a parsed TOML document and build an :class:`Airframe`.

    Parameters
    ----------
    data : mapping
        The document (top-level strings and one table per block).
    source : str, optional
        File name used in error messages.
    default_name : str
        Name when the document has no ``name``.

    Raises
    ------
    AirframeError
        Naming the field: unknown key, missing field, wrong type, non-finite or out-of-range value.
    """
    if not isinstance(data, Mapping):
        raise AirframeError("<document>", "an airframe file is a TOML document of tables", source)
    strings: dict[str, str] = {}
    for key in _TOP_LEVEL_STRINGS:
        if key in data:
            if not isinstance(data[key], str):
                raise AirframeError(key, f"expected a string, got {type(data[key]).__name__} {data[key]!r}", source)
            strings[key] = data[key]
    if "kind" not in strings:
        raise AirframeError("kind", f"missing required field; one of {', '.join(repr(k) for k in KINDS)}", source)
    kind = strings["kind"]
    if kind not in KINDS:
        raise AirframeError("kind", f"must be one of {', '.join(repr(k) for k in KINDS)}, got {kind!r}", source)
    wanted = _KIND_BLOCKS[kind]
    for key in data:
        if key in _TOP_LEVEL_STRINGS:
            continue
        if key not in wanted:
            raise AirframeError(str(key), f"unknown key for a {kind} airframe; allowed blocks: {', '.join(wanted)} "
                                          f"and the strings {', '.join(_TOP_LEVEL_STRINGS)}", source)
    blocks: dict[str, Any] = {}
    sources: list[tuple[str, str]] = []
    for bname in wanted:
        if bname not in data:
            raise AirframeError(bname, f"missing required block [{bname}]", source)
        table = data[bname]
        if not isinstance(table, Mapping):
            raise AirframeError(bname, f"expected a table [{bname}], got {type(table).__name__} {table!r}", source)
        cls = _BLOCK_TYPES[bname]
        fspecs = {f.name: f for f in dataclasses.fields(cls)}
        for key in table:
            if key == "source":
                if not isinstance(table[key], str):
                    raise AirframeError(f"{bname}.source", f"expected a string, got {type(table[key]).__name__}",
                                        source)
                sources.append((bname, table[key]))
                continue
            if key not in fspecs:
                raise AirframeError(f"{bname}.{key}", f"unknown key; block [{bname}] has "
                                                      f"{', '.join(fspecs)} and an optional source", source)
        values: dict[str, float] = {}
        for fname, f in fspecs.items():
            dotted = f"{bname}.{fname}"
            if fname not in table:
                raise AirframeError(dotted, f"missing required field ({f.metadata['unit']}, "
                                            f"{f.metadata['description']})", source)
            values[fname] = _check_number(dotted, table[fname], f.metadata["constraint"], source)
        block = cls(**values)
        _check_block(bname, block, source)
        blocks[bname] = block
    return Airframe(
        name=strings.get("name", default_name), kind=kind, description=strings.get("description", ""),
        source=strings.get("source", ""), path=source, block_sources=tuple(sources), **blocks,
    )


def _preset_paths() -> dict[str, Path]:
    return {p.stem: p for p in sorted(PRESET_DIR.glob("*.toml"))}


#: Airframes read so far, keyed by the file and its text: every parse of a design file reads its airframe, and
#: the studio parses the design on each change (parsing and validating the TOML took about 6 ms; reading the
#: text again is cheap, and tells a rewritten file). An Airframe is frozen, so the same one is handed out again.
_READ: dict[tuple[str, str], Airframe] = {}
_READ_SIZE = 32


def _read(path: Path) -> Airframe:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise AirframeError("<file>", f"not UTF-8 text ({exc.reason})", str(path)) from None
    key = (str(path), text)
    if key in _READ:
        return _READ[key]
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise AirframeError("<file>", f"not valid TOML: {exc}", str(path)) from None
    airframe = parse_airframe(data, source=str(path), default_name=path.stem)
    if len(_READ) >= _READ_SIZE:
        _READ.pop(next(iter(_READ)))
    _READ[key] = airframe
    return airframe


def load_airframe(name_or_path: str | Path) -> Airframe:
    """Load a preset by name (``"xcell60"``, ``"r50"``) or an airframe file by path.

    A string without a path separator and without the ``.toml`` suffix is looked up among the presets
    first; anything else is read as a file.

    Raises
    ------
    AirframeError
        No such preset or file, a file that is not TOML, or any validation failure (naming the field).
    """
    if isinstance(name_or_path, Airframe):
        return name_or_path
    presets = _preset_paths()
    text = str(name_or_path)
    if isinstance(name_or_path, str) and text in presets:
        return _read(presets[text])
    path = Path(name_or_path)
    if path.is_file():
        return _read(path)
    if path.exists():
        raise AirframeError("airframe", f"'{text}' is not a file", None)
    raise AirframeError("airframe", f"no preset named '{text}' and no such file; presets: {', '.join(presets)}",
                        None)


def list_presets() -> list[PresetInfo]:
    """The presets shipped with the package, sorted by name."""
    out = []
    for name, path in _preset_paths().items():
        a = _read(path)
        out.append(PresetInfo(name=name, description=a.description, kind=a.kind, source=a.source, path=str(path)))
    return out
