"""Design files: the schema's dataclasses and the parser that validates a design TOML into a :class:`DesignConfig`.

The schema is described in :mod:`helirobust.heli.design`. Every key is checked; unknown keys and nonphysical
values are :class:`~helirobust.errors.ConfigError` naming the field. A plant is an airframe at a flight condition
(:class:`AirframePlant`) or a plant file (:class:`FilePlant`, :mod:`helirobust.heli.design.plant_file`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import control

from ...config import check_keys, get_bool, get_number, get_str, read_toml, resolve_preset
from ...errors import ConfigError, InputError, WeightError
from ...robust.plant import reorder
from ...robust.weight_forms import FORMS, weight_from_spec
from ...robust.weights import control_weight, makeweight, performance_weight
from .. import subsystems
from ..airframe import PRESET_DIR, Airframe, load_airframe
from ..scenarios import check_sensor_delay
from ..signals import (INPUTS, LATLONG_INPUTS, LATLONG_STATES, LINEAR_STATES, NAV_STATES, R50_STATES,
                       YAWHEAVE_INPUTS, YAWHEAVE_STATES)
from ..trim import parse_direction
from ..flight.velocity_hold import VelocityHoldSettings, parse_velocity_hold
from .musyn_settings import MuSynthesisSettings, parse_musyn_settings
from .plant_file import read_plant_file

__all__ = ["DESIGN_DIR", "ROLES", "SCHEMES", "SUBSYSTEMS", "WEIGHT_FORMS", "AirframePlant", "FilePlant", "WeightSpec",
           "WeightSet", "TrackingSpec", "SynthesisSpec", "DesignConfig", "DesignPreset", "list_designs",
           "load_design_config", "parse_design_config"]

#: Folder of the shipped design presets.
DESIGN_DIR = Path(__file__).parent.parent / "designs"

#: Subsystems a design can use (paper Eqs 12-15, the whole linear model, or it with heading and height).
SUBSYSTEMS = ("lat-long", "yaw-heave", "full", "full-nav")

#: Synthesis schemes: the paper's mixed sensitivity (S/KS, S/T, S/KS/T by the weights given), signal-based
#: H-infinity with input disturbances, noise on every sensor and weighted outputs
#: (:mod:`helirobust.robust.signal_based`), or Glover-McFarlane loop-shaping with a pre- and a postcompensator
#: (:mod:`helirobust.robust.loopshaping_plant`).
SCHEMES = ("mixed-sensitivity", "signal-based", "loop-shaping")

#: What a design is for: ``paper`` reproduces the reference paper, ``flight`` is meant to fly.
ROLES = ("paper", "flight")

#: Weight forms and their parameters (required, optional with default): the paper's two first-order forms under
#: one role-dependent name (``paper``), and the generic forms of :mod:`helirobust.robust.weight_forms`
#: (``makeweight`` of order 1 or 2, ``tf``, ``zpk``, and the named bound forms ``performance`` and ``control``,
#: whose ``dc_bound`` and ``hf_bound`` mean the same thing in both).
WEIGHT_FORMS: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "paper": (("M", "w0", "A"), {}),
    **FORMS,
}

#: Fields given as lists of numbers (the others are numbers).
_LIST_FIELDS = ("num", "den", "zeros", "poles")

#: The weight roles: design-file table -> (engine weight name, what it weights, channels it is keyed by).
_ROLES = {"S": ("W1", "sensitivity S", "tracked"), "KS": ("W2", "control sensitivity KS", "controls"),
          "T": ("W3", "complementary sensitivity T", "tracked"),
          "disturbance": ("Wd", "input disturbance", "controls"),
          "performance": ("Wp", "weighted outputs", "performance"),
          "output": ("Wt", "complementary sensitivity at the plant output (output uncertainty)", "sensed"),
          "pre": ("Wpre", "plant inputs (loop-shaping precompensator W1)", "controls"),
          "post": ("Wpost", "sensed signals (loop-shaping postcompensator W2)", "sensed")}
#: Weight roles of each scheme (the others are refused).
_SCHEME_ROLES = {"mixed-sensitivity": ("S", "KS", "T"), "signal-based": ("S", "KS", "disturbance", "performance",
                                                                       "output"),
                 "loop-shaping": ("pre", "post")}
#: Weight tables each scheme needs.
_SCHEME_REQUIRED = {"mixed-sensitivity": ("S",), "signal-based": ("S", "KS"), "loop-shaping": ("pre",)}

_TOP_KEYS = ("name", "description", "role", "plant", "tracking", "weights", "synthesis", "schedule", "sensors",
             "velocity_hold")
_SENSORS_KEYS = ("delay_s",)
_AIRFRAME_KEYS = ("airframe", "speed", "direction", "climb", "mass", "subsystem", "controls", "servos")
_FILE_KEYS = ("file", "controls")
_TRACKING_KEYS = ("tracked", "measurements", "noise", "performance")
_SYNTHESIS_KEYS = ("scheme", "gamma_rel", "rtol", "method", "time_limit_s", "sample_time_s", "musyn")
_METHODS = ("slycot", "dgkf", "musyn")


# ---------------------------------------------------------------------------------------------------------
# Configuration dataclasses
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AirframePlant:
    """An airframe linearized at a trimmed flight condition, reduced to a subsystem.

    Attributes
    ----------
    airframe : str
        Preset name, or the absolute path of an airframe TOML file.
    speed : float
        Horizontal ground speed (m/s).
    direction : str or float
        As written in the file (``"forward"``, ``"lateral"``, ... or degrees).
    direction_deg : float
        Direction of travel relative to the nose (deg, 0 forward, 90 right).
    climb : float
        Climb rate (m/s, positive up).
    mass : float or None
        Mass override (kg); ``None`` keeps the airframe's.
    subsystem : {"lat-long", "yaw-heave", "full", "full-nav"}
        Paper Eqs 12-13, Eqs 14-15, the whole 10-state model, or the 12-state model with heading psi and
        height z (:func:`helirobust.heli.subsystems.navigation`).
    controls : tuple of str
        Plant inputs the controller drives, in order.
    outputs : tuple of str
        Outputs of the plant model (its states).
    identified : bool
        The airframe is an identified linear hover model (no trim).
    controls_given : bool
        The file named the controls (they are then written back with the configuration).
    servos : bool
        Design on the model with the airframe's servo dynamics in series with each control.
    """

    airframe: str
    speed: float
    direction: str | float
    direction_deg: float
    climb: float
    mass: float | None
    subsystem: str
    controls: tuple[str, ...]
    outputs: tuple[str, ...]
    identified: bool
    controls_given: bool = False
    servos: bool = False

    kind = "airframe"


@dataclass(frozen=True)
class FilePlant:
    """A plant read from a JSON file (see :func:`read_plant_file`).

    Attributes
    ----------
    path : str
        Absolute path of the file.
    model : control.StateSpace
        The named continuous model, restricted to ``controls``.
    controls, outputs : tuple of str
        Its inputs (the controls) and outputs.
    controls_given : bool
        The file named the controls.
    """

    path: str
    model: control.StateSpace = field(compare=False, repr=False)
    controls: tuple[str, ...]
    outputs: tuple[str, ...]
    controls_given: bool = False

    kind = "file"


@dataclass(frozen=True)
class WeightSpec:
    """One SISO weight: a form and its parameters.

    Attributes
    ----------
    form : str
        One of :data:`WEIGHT_FORMS`. ``paper``: Eq. 33 ``(s/M + w0)/(s + w0 A)`` on S, Eq. 34
        ``(s + w0/M)/(A s + w0)`` on KS and T (so ``M`` and ``A`` bound opposite ends on S and on KS: the
        ``performance`` and ``control`` forms say the same with ``dc_bound`` and ``hf_bound``); ``makeweight``:
        gains ``dc`` at 0, ``mag`` at ``freq`` (rad/s), ``hf`` at infinity, of ``order`` 1 or 2; ``tf``:
        ``num``/``den`` coefficients; ``zpk``: ``zeros``, ``poles`` (``[re, im]`` for a conjugate pair) and
        ``gain``; ``constant``: a static ``gain``. The generic forms are built by
        :func:`helirobust.robust.weight_forms.weight_from_spec`.
    params : tuple of (str, value)
        Parameter values in the form's order (a list field as a tuple).
    """

    form: str
    params: tuple[tuple[str, Any], ...]

    def param(self, name: str) -> float:
        """The value of one parameter."""
        return dict(self.params)[name]

    def to_dict(self) -> dict[str, Any]:
        return {"form": self.form, **{k: _plain(v) for k, v in self.params}}

    def build(self, role: str, *, dt: float | None = None, name: str = "W") -> control.StateSpace | float:
        """The weight as a SISO ``StateSpace`` (a float for ``constant``).

        Parameters
        ----------
        role : {"S", "KS", "T"}
            Chooses Eq. 33 (S) or Eq. 34 (KS, T) for the paper form.
        dt : float, optional
            Sample time (s): Tustin discretization prewarped at the weight's corner (``w0`` or ``freq``).
        name : str
            Name used in error messages (:class:`~helirobust.errors.WeightError` fields start with it).
        """
        p = dict(self.params)
        if self.form == "constant":
            return float(p["gain"])
        if self.form == "makeweight" and p.get("order", 1) == 1:
            return makeweight(p["dc"], (p["freq"], p["mag"]), p["hf"], dt=dt, name=name)
        if self.form == "paper":  # Eq. 33 (low-pass, near-integral) on S and on a loop-shaping precompensator
            fn = performance_weight if role in ("S", "pre") else control_weight
            return fn(p["M"], p["w0"], p["A"], dt=dt, name=name)
        return weight_from_spec(self.to_dict(), field=name, dt=dt, name=name)


@dataclass(frozen=True)
class WeightSet:
    """A weight for every channel of one role: a default and per-channel overrides.

    Attributes
    ----------
    role : {"S", "KS", "T"}
    default : WeightSpec
    overrides : tuple of (str, WeightSpec)
        Channel name -> complete spec (overrides already merged onto the default).
    """

    role: str
    default: WeightSpec
    overrides: tuple[tuple[str, WeightSpec], ...] = ()

    def for_channel(self, channel: str) -> WeightSpec:
        """The spec of ``channel`` (its override, or the default)."""
        return dict(self.overrides).get(channel, self.default)

    def build(self, channels, *, dt: float | None = None) -> dict[str, control.StateSpace | float]:
        """Channel name -> SISO weight, for :func:`helirobust.robust.mixsyn.mixsyn_plant`."""
        name = _ROLES[self.role][0]
        return {c: self.for_channel(c).build(self.role, dt=dt, name=name) for c in channels}


@dataclass(frozen=True)
class TrackingSpec:
    """What the loop tracks and measures.

    Attributes
    ----------
    tracked : tuple of str
        Outputs that follow references ``e = r - y``.
    measurements : tuple of str
        Further outputs the controller sees.
    noise : float or tuple of (str, float)
        Noise weight on each measurement (units of the measurement per unit of the normalized noise input):
        one value for all, or one per measurement (signal-based designs: also per tracked output).
    performance : tuple of str
        Outputs weighted by ``weights.performance`` (signal-based designs).
    """

    tracked: tuple[str, ...]
    measurements: tuple[str, ...]
    noise: float | tuple[tuple[str, float], ...] | None
    performance: tuple[str, ...] = ()

    def noise_weight(self):
        """The noise weight in the form :func:`helirobust.robust.mixsyn.mixsyn_plant` takes."""
        if self.noise is None or isinstance(self.noise, float):
            return self.noise
        return dict(self.noise)


@dataclass(frozen=True)
class SynthesisSpec:
    """How to synthesize (see :func:`helirobust.robust.hinf.hinfsyn`).

    Attributes
    ----------
    gamma_rel : float
        Design at ``gamma_rel * gamma_opt`` (>= 1).
    rtol : float
        Relative tolerance of the gamma bisection.
    method : {"slycot", "dgkf", "musyn"}
        The H-infinity solver, or ``"musyn"``: an H-infinity design (SLICOT) followed by mu-synthesis by D-K
        iteration (:func:`helirobust.heli.mu_design.run_mu_design`).
    scheme : {"mixed-sensitivity", "signal-based"}
    time_limit_s : float
        Hard limit on all synthesis of the design (continuous and discrete together), s.
    sample_time_s : float or None
        Sample time of the discrete controller (s), or ``None`` for a continuous design only.
    musyn : MuSynthesisSettings or None
        The ``[synthesis.musyn]`` table (method "musyn" only; defaults when the table is absent).
    """

    scheme: str = "mixed-sensitivity"
    gamma_rel: float = 1.05
    rtol: float = 1e-4
    method: str = "slycot"
    time_limit_s: float = 60.0
    sample_time_s: float | None = None
    musyn: MuSynthesisSettings | None = None


@dataclass(frozen=True)
class DesignConfig:
    """A validated design file.

    Attributes
    ----------
    name, description : str
    plant : AirframePlant or FilePlant
    tracking : TrackingSpec
    S, KS, T : WeightSet or None
        Weights on S (required, but for loop-shaping), KS and T. In a signal-based design S weights the tracking
        errors and KS the controls.
    disturbance, performance : WeightSet or None
        Signal-based designs: the input-disturbance weight (by control) and the weight on further outputs.
    output : WeightSet or None
        Signal-based designs: the output-uncertainty weight ``Wt`` (by sensed signal, tracked or measured), which
        bounds the complementary sensitivity at the plant output (:mod:`helirobust.robust.signal_based`).
    pre, post : WeightSet or None
        Loop-shaping designs: the precompensator ``W1`` (by control, required) and the postcompensator ``W2``
        (by sensed signal; identity when absent) of the shaped plant ``W2 G W1``.
    sensor_delay_s : float or None
        ``[sensors] delay_s``: the transport delay (s) of the sensors the design is meant to fly with, on every
        measurement. Nonlinear flights of the design use it where neither the caller nor the scenario names a
        delay (docs/designs.md, "Sensor delay"); ``None``: the file names none.
    velocity_hold : VelocityHoldSettings or None
        ``[velocity_hold]``: attitude command, velocity hold (:mod:`helirobust.heli.flight.velocity_hold`) of an
        attitude design: the outer velocity loop switched in while the stick is centred.
    role : {"paper", "flight"}
    synthesis : SynthesisSpec
    source : str or None
        The file it was read from.
    base_dir : str
        Folder that relative paths in the file are resolved against.
    raw : dict
        The parsed file as given (used by :meth:`with_values`; not part of equality).
    """

    name: str
    description: str
    plant: AirframePlant | FilePlant
    tracking: TrackingSpec
    S: WeightSet | None
    KS: WeightSet | None
    T: WeightSet | None
    synthesis: SynthesisSpec
    source: str | None = None
    disturbance: WeightSet | None = None
    performance: WeightSet | None = None
    output: WeightSet | None = None
    pre: WeightSet | None = None
    post: WeightSet | None = None
    sensor_delay_s: float | None = None
    velocity_hold: VelocityHoldSettings | None = None
    role: str = "flight"
    base_dir: str = "."
    raw: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def scheme(self) -> str:
        """``"S/KS"``, ``"S/T"``, ``"S/KS/T"`` or ``"S"`` (mixed sensitivity), ``"signal-based"`` or
        ``"loop-shaping"``."""
        if self.synthesis.scheme in ("signal-based", "loop-shaping"):
            return self.synthesis.scheme
        return "S" + ("/KS" if self.KS is not None else "") + ("/T" if self.T is not None else "")

    @property
    def controls(self) -> tuple[str, ...]:
        return self.plant.controls

    def to_dict(self) -> dict[str, Any]:
        """The configuration in the design-file schema (absolute paths; defaults filled in)."""
        p = self.plant
        if isinstance(p, AirframePlant):
            plant: dict[str, Any] = {"airframe": p.airframe, "speed": p.speed, "direction": p.direction,
                                     "climb": p.climb}
            if p.mass is not None:
                plant["mass"] = p.mass
            plant["subsystem"] = p.subsystem
            if p.servos:
                plant["servos"] = True
        else:
            plant = {"file": p.path}
        if p.controls_given:
            plant["controls"] = list(p.controls)
        tracking: dict[str, Any] = {"tracked": list(self.tracking.tracked),
                                    "measurements": list(self.tracking.measurements)}
        if self.tracking.noise is not None:
            tracking["noise"] = (self.tracking.noise if isinstance(self.tracking.noise, float)
                                 else dict(self.tracking.noise))
        if self.tracking.performance:
            tracking["performance"] = list(self.tracking.performance)
        weights: dict[str, Any] = {}
        for role in _ROLES:
            ws = getattr(self, role)
            if ws is None:
                continue
            d = ws.default.to_dict()
            if ws.overrides:
                d["channels"] = {c: s.to_dict() for c, s in ws.overrides}
            weights[role] = d
        s = self.synthesis
        synthesis: dict[str, Any] = {"scheme": s.scheme, "gamma_rel": s.gamma_rel, "rtol": s.rtol,
                                     "method": s.method, "time_limit_s": s.time_limit_s}
        if s.sample_time_s is not None:
            synthesis["sample_time_s"] = s.sample_time_s
        if s.musyn is not None:
            synthesis["musyn"] = s.musyn.to_dict()
        out = {"name": self.name, "description": self.description, "role": self.role, "plant": plant,
               "tracking": tracking, "weights": weights, "synthesis": synthesis}
        if self.sensor_delay_s is not None:
            out["sensors"] = {"delay_s": self.sensor_delay_s}
        if self.velocity_hold is not None:
            out["velocity_hold"] = self.velocity_hold.to_dict()
        return out

    def with_values(self, values: Mapping[str, Any]) -> "DesignConfig":
        """A copy with some fields replaced, by dotted design-file path, validated again.

        Example: ``config.with_values({"weights.S.w0": 2.5, "plant.mass": 5.5})`` (design sweeps).

        Raises
        ------
        ConfigError
            A path through a missing table, or an invalid new value (naming the field).
        """
        data = copy.deepcopy(self.raw) if self.raw else self.to_dict()
        for dotted, value in values.items():
            parts = str(dotted).split(".")
            node = data
            for i, part in enumerate(parts[:-1]):
                nxt = node.get(part)
                if nxt is None:
                    # per-channel weight overrides may be created: weights.<role>.channels.<channel>.<param>
                    if part == "channels" or (i > 0 and parts[i - 1] == "channels"):
                        nxt = node.setdefault(part, {})
                    else:
                        raise ConfigError(".".join(parts[:i + 1]), f"no such table in design {self.name!r}",
                                          self.source)
                if not isinstance(nxt, dict):
                    raise ConfigError(".".join(parts[:i + 1]), "is not a table", self.source)
                node = nxt
            node[parts[-1]] = value
        return parse_design_config(data, source=self.source, base_dir=self.base_dir, default_name=self.name)


@dataclass(frozen=True)
class DesignPreset:
    """A design preset shipped with the package: what ``helirobust designs`` lists."""

    name: str
    description: str
    path: str
    role: str = "flight"
    scheme: str = ""
    tracked: tuple[str, ...] = ()
    measurements: tuple[str, ...] = ()
    controls: tuple[str, ...] = ()

    def summary(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "role": self.role, "scheme": self.scheme,
                "tracked": list(self.tracked), "measurements": list(self.measurements),
                "controls": list(self.controls), "path": self.path}


# ---------------------------------------------------------------------------------------------------------
# Parsing
# ---------------------------------------------------------------------------------------------------------
def _table(data: Mapping[str, Any], key: str, field_name: str, source: str | None, required: bool = True):
    if key not in data:
        if required:
            raise ConfigError(field_name, "missing required table", source)
        return None
    value = data[key]
    if not isinstance(value, dict):
        raise ConfigError(field_name, f"must be a table, got {type(value).__name__} {value!r}", source)
    return value


def _str_list(table, key, field_name, source, default=None) -> tuple[str, ...]:
    if key not in table:
        if default is None:
            raise ConfigError(field_name, "missing required field (a list of signal names)", source)
        return tuple(default)
    value = table[key]
    if isinstance(value, str):
        raise ConfigError(field_name, f"must be a list of signal names, got the string {value!r} (write "
                                      f"[{value!r}])", source)
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(field_name, f"must be a list of signal names, got {value!r}", source)
    if len(set(value)) != len(value):
        dup = sorted({v for v in value if value.count(v) > 1})
        raise ConfigError(field_name, f"names must be unique, repeated: {dup}", source)
    return tuple(value)


def _resolve_airframe(text: str, base_dir: Path, source: str | None) -> tuple[str, Airframe]:
    presets = {p.stem for p in PRESET_DIR.glob("*.toml")}
    if text in presets:
        ref = text
    else:
        path = Path(text).expanduser()
        if not path.is_absolute():
            path = base_dir / path
        ref = str(path.resolve())
    try:
        return ref, load_airframe(ref)
    except InputError as exc:
        raise ConfigError("plant.airframe", exc.reason if exc.field in ("airframe", "<file>") else str(exc),
                          source) from None


def _model_signals(af: Airframe, subsystem: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(inputs, outputs) of the linear model of ``af`` reduced to ``subsystem``."""
    if af.kind == "linear":
        full_states = R50_STATES
        ll, yh = subsystems.R50_LATLONG_STATES, subsystems.R50_YAWHEAVE_STATES
    else:
        full_states, ll, yh = LINEAR_STATES, LATLONG_STATES, YAWHEAVE_STATES
    return {"lat-long": (LATLONG_INPUTS, ll), "yaw-heave": (YAWHEAVE_INPUTS, yh),
            "full": (INPUTS, full_states), "full-nav": (INPUTS, NAV_STATES)}[subsystem]


def _controls(table, available: tuple[str, ...], source) -> tuple[tuple[str, ...], bool]:
    if "controls" not in table:
        return available, False
    controls = _str_list(table, "controls", "plant.controls", source)
    if not controls:
        raise ConfigError("plant.controls", "needs at least one control", source)
    unknown = [c for c in controls if c not in available]
    if unknown:
        raise ConfigError("plant.controls", f"{unknown} are not inputs of the plant (inputs: {list(available)})",
                          source)
    return controls, True


def _parse_plant(table, base_dir: Path, source) -> AirframePlant | FilePlant:
    if "file" in table and "airframe" in table:
        raise ConfigError("plant", "give either airframe (with a flight condition) or file, not both", source)
    if "file" in table:
        bad = [k for k in table if k not in _FILE_KEYS]
        if bad:
            raise ConfigError(f"plant.{bad[0]}", "does not apply to a plant file (allowed with file: "
                                                 f"{', '.join(_FILE_KEYS)}); the flight condition belongs to "
                                                 "an airframe plant", source)
        text = get_str(table, "file", "plant", source)
        path = Path(text).expanduser()
        if not path.is_absolute():
            path = base_dir / path
        model = read_plant_file(path)
        controls, given = _controls(table, tuple(model.input_labels), source)
        if given:
            model = reorder(model, list(controls), list(model.output_labels), field_name="plant.controls")
        return FilePlant(path=str(path.resolve()), model=model, controls=controls,
                         outputs=tuple(model.output_labels), controls_given=given)
    if "airframe" not in table:
        raise ConfigError("plant", "needs either airframe (a preset name or airframe file, with a flight "
                                   "condition) or file (a plant JSON file)", source)
    check_keys(table, _AIRFRAME_KEYS, "plant", source)
    ref, af = _resolve_airframe(get_str(table, "airframe", "plant", source), base_dir, source)
    speed = get_number(table, "speed", "plant", source, 0.0, nonnegative=True)
    climb = get_number(table, "climb", "plant", source, 0.0)
    direction = table.get("direction", "forward")
    if isinstance(direction, bool) or not isinstance(direction, (str, int, float)):
        raise ConfigError("plant.direction", f"must be forward, lateral, backward, left or degrees, got "
                                             f"{direction!r}", source)
    try:
        direction_deg = parse_direction(direction)
    except InputError as exc:
        raise ConfigError("plant.direction", exc.reason, source) from None
    if isinstance(direction, int):
        direction = float(direction)
    mass = get_number(table, "mass", "plant", source, None, positive=True) if "mass" in table else None
    subsystem = get_str(table, "subsystem", "plant", source, "lat-long", choices=SUBSYSTEMS)
    if af.kind == "linear":
        for key, bad in (("speed", speed != 0.0), ("climb", climb != 0.0), ("mass", mass is not None)):
            if bad:
                raise ConfigError(f"plant.{key}", f"'{af.name}' is a hover-only identified linear model: it has "
                                                  "no trim at speed or in climb and no mass parameter; remove "
                                                  f"{key} or use a nonlinear airframe such as xcell60", source)
    servos = get_bool(table, "servos", "plant", source, False)
    if af.kind == "linear" and (servos or subsystem == "full-nav"):
        key = "servos" if servos else "subsystem"
        raise ConfigError(f"plant.{key}", f"'{af.name}' is an identified linear model: it has no servo block and "
                                          "no heading or height states", source)
    inputs, outputs = _model_signals(af, subsystem)
    controls, given = _controls(table, inputs, source)
    return AirframePlant(airframe=ref, speed=speed, direction=direction, direction_deg=direction_deg, climb=climb,
                         mass=mass, subsystem=subsystem, controls=controls, outputs=outputs,
                         identified=af.kind == "linear", controls_given=given, servos=servos)


def _parse_tracking(table, plant, source, scheme: str = "mixed-sensitivity") -> TrackingSpec:
    check_keys(table, _TRACKING_KEYS, "tracking", source, required=("tracked",))
    tracked = _str_list(table, "tracked", "tracking.tracked", source)
    measurements = _str_list(table, "measurements", "tracking.measurements", source, default=())
    performance = _str_list(table, "performance", "tracking.performance", source, default=())
    if performance and scheme != "signal-based":
        raise ConfigError("tracking.performance", "weighted outputs belong to the signal-based scheme (set "
                                                  "synthesis.scheme = \"signal-based\")", source)
    unknown = [s for s in performance if s not in plant.outputs]
    if unknown:
        raise ConfigError("tracking.performance", f"{unknown} are not outputs of the plant (outputs: "
                                                  f"{', '.join(plant.outputs)})", source)
    # signal-based designs may put noise on the tracked outputs too (the sensors that measure them)
    noisy = measurements + (tracked if scheme == "signal-based" else ())
    outputs = plant.outputs
    if not tracked:
        raise ConfigError("tracking.tracked", "name at least one output to track", source)
    for key, names in (("tracked", tracked), ("measurements", measurements)):
        unknown = [s for s in names if s not in outputs]
        if unknown:
            raise ConfigError(f"tracking.{key}", f"{unknown} are not outputs of the plant (outputs: "
                                                 f"{', '.join(outputs)})", source)
    both = [s for s in tracked if s in measurements]
    if both:
        raise ConfigError("tracking.measurements", f"{both} are tracked already: the controller sees them through "
                                                   "their tracking errors e = r - y; remove them here", source)
    nu = len(plant.controls)
    if len(tracked) > nu:
        raise ConfigError("tracking.tracked", f"{len(tracked)} outputs {list(tracked)} are tracked but the plant "
                                              f"has only {nu} controls {list(plant.controls)}: with {nu} inputs at "
                                              f"most {nu} independent outputs can follow arbitrary references; track "
                                              f"at most {nu} and list the others under measurements", source)
    noise: float | tuple[tuple[str, float], ...] | None = None
    if scheme == "loop-shaping" and "noise" in table:
        raise ConfigError("tracking.noise", "is not used by loop-shaping (the shaped plant's output disturbance "
                                            "already enters every sensed signal): remove it", source)
    if "noise" in table:
        value = table["noise"]
        if isinstance(value, dict):
            keys = list(value)
            missing = [m for m in measurements if m not in value]
            extra = [k for k in keys if k not in noisy]
            if extra:
                raise ConfigError(f"tracking.noise.{extra[0]}", f"is not a measurement (measurements: "
                                                                f"{', '.join(noisy) or 'none'})", source)
            if missing:
                raise ConfigError("tracking.noise", f"no noise weight for the measurements {missing}", source)
            noise = tuple((m, get_number(value, m, "tracking.noise", source, positive=True)) for m in noisy
                          if m in value)
        else:
            noise = get_number(table, "noise", "tracking", source, positive=True)
    elif measurements and scheme != "loop-shaping":
        raise ConfigError("tracking.noise", f"the measurements {list(measurements)} need a noise weight: without "
                                            "noise on them the controller could use unbounded gain on noise-free "
                                            "signals (H-infinity assumption A2, D21 full row rank); give e.g. "
                                            "noise = 1e-3 or one value per measurement, in its unit", source)
    return TrackingSpec(tracked=tracked, measurements=measurements, noise=noise, performance=performance)


def _weight_error_field(exc: WeightError, engine_name: str, where: str) -> str:
    """Map a WeightError field (``W1.M``, ``W2.crossover.freq``) to the design-file field (``weights.S.M``)."""
    fieldname = exc.field
    if not fieldname.startswith(engine_name):
        return where
    rest = fieldname[len(engine_name):].lstrip(".")
    if rest == "dt":
        return "synthesis.sample_time_s"
    rest = {"crossover.freq": "freq", "crossover.mag": "mag", "crossover": "mag"}.get(rest, rest)
    return f"{where}.{rest}" if rest else where


def _as_tuple(v):
    """A TOML list (of numbers or [re, im] pairs) as nested tuples, so the spec stays hashable."""
    return tuple(_as_tuple(x) for x in v) if isinstance(v, list) else v


def _plain(v):
    """Nested tuples back to lists (TOML and JSON)."""
    return [_plain(x) for x in v] if isinstance(v, tuple) else v


def _weight_spec(table, where: str, source, base: WeightSpec | None) -> WeightSpec:
    if base is not None and ("form" not in table or table["form"] == base.form):
        merged = dict(base.params)
        form = base.form
    else:
        merged = {}
        form = get_str(table, "form", where, source, choices=tuple(WEIGHT_FORMS))
    required, optional = WEIGHT_FORMS[form]
    allowed = ("form", *required, *optional) + (("channels",) if base is None else ())
    check_keys(table, allowed, where, source)
    for key in (*required, *optional):
        if key in table and key in _LIST_FIELDS:
            merged[key] = _as_tuple(table[key])  # checked by weight_from_spec, which names the field
        elif key in table:
            merged[key] = get_number(table, key, where, source)
        elif key in optional and key not in merged:
            merged[key] = optional[key]
        elif key not in merged:
            raise ConfigError(f"{where}.{key}", f"missing required field (form {form!r} needs "
                                                f"{', '.join(required)})", source)
    return WeightSpec(form=form, params=tuple((k, merged[k]) for k in (*required, *optional)))


def _check_weight(spec: WeightSpec, role: str, where: str, source, dt: float | None) -> None:
    """Build the weight once (continuous, and discrete when a sample time is set) to validate it."""
    engine = _ROLES[role][0]
    if spec.form == "constant" and not spec.param("gain") > 0:
        raise ConfigError(f"{where}.gain", f"must be positive (a zero weight removes the {role} term), got "
                                           f"{spec.param('gain')}", source)
    for d in (None, dt) if dt else (None,):
        try:
            spec.build(role, dt=d, name=engine)
        except WeightError as exc:
            raise ConfigError(_weight_error_field(exc, engine, where), exc.reason, source) from None


def _parse_weights(table, plant, tracking: TrackingSpec, dt: float | None, source,
                   scheme: str = "mixed-sensitivity") -> dict[str, WeightSet | None]:
    allowed = _SCHEME_ROLES[scheme]
    bad = [k for k in table if k in _ROLES and k not in allowed]
    if bad:
        raise ConfigError(f"weights.{bad[0]}", f"does not belong to the {scheme} scheme (its weights: "
                                               f"{', '.join(allowed)})", source)
    check_keys(table, allowed, "weights", source, required=_SCHEME_REQUIRED[scheme])
    if scheme == "signal-based" and bool(tracking.performance) != ("performance" in table):
        raise ConfigError("weights.performance", "weights.performance and tracking.performance go together: "
                                                 "name the weighted outputs and give their weight", source)
    out: dict[str, WeightSet | None] = {role: None for role in _ROLES}
    for role in allowed:
        _, what, keyed = _ROLES[role]
        t = _table(table, role, f"weights.{role}", source, required=False)
        if t is None:
            out[role] = None
            continue
        where = f"weights.{role}"
        default = _weight_spec(t, where, source, None)
        _check_weight(default, role, where, source, dt)
        channels = {"tracked": tracking.tracked, "controls": plant.controls,
                    "performance": tracking.performance,
                    "sensed": tracking.tracked + tracking.measurements}[keyed]
        overrides = []
        ch_table = _table(t, "channels", f"{where}.channels", source, required=False) or {}
        for ch, sub in ch_table.items():
            cw = f"{where}.channels.{ch}"
            if ch not in channels:
                kind = {"tracked": "tracked outputs", "controls": "controls",
                        "performance": "performance outputs",
                        "sensed": "sensed signals (tracked outputs and measurements)"}[keyed]
                raise ConfigError(cw, f"{ch!r} is not one of the {kind} ({', '.join(channels)}); the {role} weight "
                                      f"({what}) is keyed by {kind}", source)
            if not isinstance(sub, dict):
                raise ConfigError(cw, f"must be a table of parameters, got {sub!r}", source)
            spec = _weight_spec(sub, cw, source, default)
            _check_weight(spec, role, cw, source, dt)
            overrides.append((ch, spec))
        out[role] = WeightSet(role=role, default=default, overrides=tuple(overrides))
    return out


def _parse_sensors(table, source) -> float | None:
    """``[sensors] delay_s``: the sensors' transport delay (s), at most 0.5 s; None without the table."""
    if table is None:
        return None
    check_keys(table, _SENSORS_KEYS, "sensors", source, required=("delay_s",))
    try:
        return check_sensor_delay(table["delay_s"], "sensors.delay_s")
    except InputError as exc:
        raise ConfigError(exc.field, exc.reason, source) from None


def _parse_synthesis(table, source) -> SynthesisSpec:
    check_keys(table, _SYNTHESIS_KEYS, "synthesis", source)
    scheme = get_str(table, "scheme", "synthesis", source, "mixed-sensitivity", choices=SCHEMES)
    gamma_rel = get_number(table, "gamma_rel", "synthesis", source, 1.05, lo=1.0, hi=10.0)
    rtol = get_number(table, "rtol", "synthesis", source, 1e-4, positive=True, hi=0.1)
    method = get_str(table, "method", "synthesis", source, "slycot", choices=_METHODS)
    time_limit = get_number(table, "time_limit_s", "synthesis", source, 60.0, positive=True)
    dt = get_number(table, "sample_time_s", "synthesis", source, positive=True) if "sample_time_s" in table else None
    if dt is not None and dt > 1.0:
        raise ConfigError("synthesis.sample_time_s", f"must be at most 1 s (a flight computer period, e.g. 0.01 "
                                                     f"for 100 Hz), got {dt}", source)
    if scheme == "loop-shaping" and dt is not None:
        raise ConfigError("synthesis.sample_time_s", "is not used with scheme = 'loop-shaping' (the Glover-McFarlane "
                                                     "controller is continuous here): remove it", source)
    if scheme == "loop-shaping" and method == "musyn":
        raise ConfigError("synthesis.method", "'musyn' starts from an H-infinity mixed-sensitivity or signal-based "
                                              "design, not from loop-shaping", source)
    if scheme == "loop-shaping" and gamma_rel <= 1.0:
        raise ConfigError("synthesis.gamma_rel", "must be above 1 for loop-shaping (the central controller is "
                                                 "singular at gamma_min; 1.1 is customary)", source)
    musyn = None
    if method == "musyn":
        if dt is not None:
            raise ConfigError("synthesis.sample_time_s", "is not used with method = 'musyn' (the mu controller is "
                                                         "continuous; the flights run it at 100 Hz): remove it", source)
        mt = table.get("musyn", {})
        if not isinstance(mt, Mapping):
            raise ConfigError("synthesis.musyn", f"must be a table, got {type(mt).__name__}", source)
        musyn = parse_musyn_settings(mt, source)
    elif "musyn" in table:
        raise ConfigError("synthesis.musyn", f"applies to method = 'musyn' only (method is {method!r})", source)
    return SynthesisSpec(scheme=scheme, gamma_rel=gamma_rel, rtol=rtol, method=method, time_limit_s=time_limit,
                         sample_time_s=dt, musyn=musyn)


def parse_design_config(data: Mapping[str, Any], *, source: str | None = None, base_dir: str | Path | None = None,
                        default_name: str = "design") -> DesignConfig:
    """Validate a design-file dict (as read from TOML) into a :class:`DesignConfig`.

    Parameters
    ----------
    data : mapping
        The parsed file.
    source : str, optional
        File name for messages.
    base_dir : str or Path, optional
        Folder for relative paths (default: the source's folder, else the working directory).
    default_name : str
        Name when the file has none.

    Raises
    ------
    ConfigError
        Naming the dotted field and the reason.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("design", f"must be a table, got {type(data).__name__}", source)
    base = Path(base_dir) if base_dir is not None else (Path(source).parent if source else Path.cwd())
    check_keys(data, _TOP_KEYS, "", source, required=("plant", "tracking", "weights"))
    name = get_str(data, "name", "", source, default_name)
    if not name.strip():
        raise ConfigError("name", "must not be empty", source)
    description = get_str(data, "description", "", source, "")
    role = get_str(data, "role", "", source, "flight", choices=ROLES)
    plant = _parse_plant(_table(data, "plant", "plant", source), base, source)
    synthesis = _parse_synthesis(_table(data, "synthesis", "synthesis", source, required=False) or {}, source)
    tracking = _parse_tracking(_table(data, "tracking", "tracking", source), plant, source, synthesis.scheme)
    weights = _parse_weights(_table(data, "weights", "weights", source), plant, tracking, synthesis.sample_time_s,
                             source, synthesis.scheme)
    sensor_delay = _parse_sensors(_table(data, "sensors", "sensors", source, required=False), source)
    hold = parse_velocity_hold(data.get("velocity_hold"), source)
    if hold is not None and not {"phi", "theta"} & set(tracking.tracked):
        raise ConfigError("velocity_hold", f"applies to a design that tracks phi or theta (this one tracks "
                                           f"{', '.join(tracking.tracked)})", source)
    return DesignConfig(name=name, description=description, plant=plant, tracking=tracking, S=weights["S"],
                        KS=weights["KS"], T=weights["T"], synthesis=synthesis, source=source,
                        base_dir=str(base.resolve()), raw=copy.deepcopy(dict(data)),
                        disturbance=weights["disturbance"], performance=weights["performance"],
                        output=weights["output"], pre=weights["pre"], post=weights["post"],
                        sensor_delay_s=sensor_delay, velocity_hold=hold, role=role)


def load_design_config(name_or_path: str | Path) -> DesignConfig:
    """Read and validate a design preset (by name, see :func:`list_designs`) or a design file (by path).

    Raises
    ------
    ConfigError
        No such preset or file, invalid TOML, or an invalid field (naming it).
    """
    path = resolve_preset(name_or_path, DESIGN_DIR, "design")
    data = read_toml(path, "design")
    return parse_design_config(data, source=str(path), base_dir=path.parent, default_name=path.stem)


def list_designs() -> list[DesignPreset]:
    """The design presets shipped with the package, sorted by name."""
    out = []
    for path in sorted(DESIGN_DIR.glob("*.toml")):
        c = load_design_config(path)
        scheme = f"scheduled {c.scheme}" if "schedule" in (c.raw or {}) else c.scheme  # docs/scheduling.md
        out.append(DesignPreset(name=path.stem, description=c.description, path=str(path), role=c.role,
                                scheme=scheme, tracked=c.tracking.tracked, measurements=c.tracking.measurements,
                                controls=c.plant.controls))
    return out
