"""The state of one studio page: the design being edited, its undo/redo history and its link.

The design is held as a dict in the design-file schema (:mod:`helirobust.heli.design`), so what the page shows
is always something ``helirobust design`` reads: every edit is a dotted design-file path and a value
(``"weights.S.w0": 2.5``, ``"weights.KS.channels.delta_c.M": 5.0``; ``None`` removes the entry), validated by
:func:`helirobust.heli.design.parse_design_config`. An edit that does not validate still enters the history
(undo takes it back) but :meth:`Session.config` raises its :class:`~helirobust.errors.ConfigError`.

**Schemes and weight forms** are read from the design layer, not listed here: :func:`schemes` gives the
weight roles a design can combine and :func:`weight_forms` the forms of one weight with their parameters.

**The link.** :func:`link_query` writes the weights (and the synthesis' ``gamma_rel``, the scheme and a
signal-based design's weighted outputs) as query parameters ``w.<role>.<param>=<value>``
(``w.S.channels.phi.w0=2.5`` for a channel's own value), next to the design it
started from (``config=hover`` or ``design=/path/to/folder``); :func:`apply_query` reads them back onto that
design. Numbers are written with ``repr``, so a link restores the weights exactly.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping
from urllib.parse import urlencode

from ..errors import ConfigError
from ..heli.design import WEIGHT_FORMS, DesignConfig, load_design_config, parse_design_config, read_plant_file

__all__ = [
    "ROLES",
    "SIGNAL_ROLES",
    "LOOP_SHAPING",
    "SHAPING_ROLES",
    "Scheme",
    "SIGNAL_BASED",
    "schemes",
    "weight_forms",
    "parameter_range",
    "default_weight",
    "starting_forms",
    "parameter_kind",
    "Session",
    "link_query",
    "apply_query",
    "plant_file_design",
]

#: The weight roles of a mixed-sensitivity design (design-file table -> what it weights, keyed by).
ROLES: dict[str, tuple[str, str]] = {"S": ("sensitivity S", "tracked"), "KS": ("control sensitivity KS", "controls"),
                                     "T": ("complementary sensitivity T", "tracked")}

#: The weights only the signal-based scheme has (design-file table -> what it weights, keyed by): W_d on the
#: input disturbances (one per control), W_p on the weighted outputs (``tracking.performance``) and W_t on the
#: output uncertainty (one per sensed signal: tracked outputs and measurements).
SIGNAL_ROLES: dict[str, tuple[str, str]] = {"disturbance": ("input disturbance", "controls"),
                                            "performance": ("weighted outputs", "performance"),
                                            "output": ("output uncertainty", "sensed")}

#: The loop-shaping scheme's shaping weights (design-file table -> what it shapes, keyed by): W1 before the
#: plant (one per control), W2 after it (one per sensed signal; identity when absent).
LOOP_SHAPING = "loop-shaping"
SHAPING_ROLES: dict[str, tuple[str, str]] = {"pre": ("plant inputs (W1, precompensator)", "controls"),
                                             "post": ("sensed signals (W2, postcompensator)", "sensed")}

#: Range the controls accept for each weight parameter (the weights' own checks refuse the rest with the
#: design's message). A parameter of a form added later gets ``_ANY_RANGE``.
_RANGES: dict[str, tuple[float, float]] = {
    "M": (1e-3, 1e3), "w0": (1e-4, 1e4), "A": (1e-7, 1e3), "dc": (1e-7, 1e7), "freq": (1e-4, 1e4),
    "mag": (1e-7, 1e7), "hf": (1e-7, 1e7), "gain": (1e-7, 1e7), "dc_bound": (1e-7, 1e7), "hf_bound": (1e-7, 1e7),
    "order": (1, 2),
}
_ANY_RANGE = (1e-9, 1e9)

#: A starting point for a weight in each form, per role (a scheme or a form switched on in the page): a
#: low-pass weight on S (large at low frequency: |S| small there), high-pass ones on KS and T. Paper forms:
#: Eq. 33 on S, Eq. 34 on KS and T (|T| < M = 2 at low frequency, < A = 0.1 above w0/A = 200 rad/s).
#: The ``tf`` and ``zpk`` entries are the paper forms' transfer functions (S: ``(0.5 s + 3)/(s + 0.003)``; KS:
#: ``(s + 1)/(0.1 s + 10)``; T: ``(s + 10)/(0.1 s + 20)``), used once the design files accept those forms.
_DEFAULT_WEIGHTS: dict[str, dict[str, dict[str, Any]]] = {
    "S": {"paper": {"M": 2.0, "w0": 3.0, "A": 1e-3}, "makeweight": {"dc": 1e3, "freq": 3.0, "mag": 1.0, "hf": 0.5},
          "constant": {"gain": 1.0}, "tf": {"num": [0.5, 3.0], "den": [1.0, 0.003]},
          "zpk": {"zeros": [-6.0], "poles": [-0.003], "gain": 0.5},
          "performance": {"dc_bound": 1e-3, "hf_bound": 2.0, "w0": 3.0}},
    "KS": {"paper": {"M": 10.0, "w0": 10.0, "A": 0.1},
           "makeweight": {"dc": 0.1, "freq": 10.0, "mag": 1.0, "hf": 10.0}, "constant": {"gain": 0.1},
           "tf": {"num": [1.0, 1.0], "den": [0.1, 10.0]}, "zpk": {"zeros": [-1.0], "poles": [-100.0], "gain": 10.0},
           "control": {"dc_bound": 10.0, "hf_bound": 0.1, "w0": 10.0}},
    "T": {"paper": {"M": 2.0, "w0": 20.0, "A": 0.1}, "makeweight": {"dc": 0.5, "freq": 20.0, "mag": 1.0, "hf": 10.0},
          "constant": {"gain": 0.5}, "tf": {"num": [1.0, 10.0], "den": [0.1, 20.0]},
          "zpk": {"zeros": [-10.0], "poles": [-200.0], "gain": 10.0},
          "control": {"dc_bound": 2.0, "hf_bound": 0.1, "w0": 20.0}},
    # signal-based: a 0.02 rad disturbance on every control, unit weight on each weighted output (the
    # forward-velocity preset's defaults)
    "disturbance": {"constant": {"gain": 0.02}},
    "performance": {"constant": {"gain": 1.0}},
    "output": {"constant": {"gain": 0.1}},
    # loop-shaping: near-integral action and a crossover near 2 rad/s before the plant ((2 s + 2)/(s + 0.002),
    # paper Eq. 33 form), unit gain after it
    "pre": {"paper": {"M": 0.5, "w0": 2.0, "A": 1e-3}, "constant": {"gain": 1.0}},
    "post": {"constant": {"gain": 1.0}},
}


#: The signal-based scheme (:mod:`helirobust.robust.signal_based`): S on the tracking errors and KS on the
#: controls are edited in the page; its disturbance and performance weights are kept as the design has them.
SIGNAL_BASED = "signal-based"
#: Design tables only the signal-based scheme has (dropped when the page switches to mixed sensitivity).
_SIGNAL_BASED_ONLY = ("weights.disturbance", "weights.performance", "weights.output", "tracking.performance")


@dataclass(frozen=True)
class Scheme:
    """A combination of weighted maps.

    Attributes
    ----------
    name : str
        As :attr:`helirobust.heli.design.DesignConfig.scheme` names it (``"S/KS"``).
    roles : tuple of str
        The weight tables it has.
    """

    name: str
    roles: tuple[str, ...]


def schemes() -> tuple[Scheme, ...]:
    """The schemes a design can have: S with any combination of the other roles (``S/KS``, ``S/KS/T``, ``S/T``)."""
    others = [r for r in ROLES if r != "S"]
    out = []
    for mask in range(1, 2 ** len(others)):
        roles = ("S",) + tuple(r for i, r in enumerate(others) if mask >> i & 1)
        out.append(Scheme("/".join(roles), roles))
    out = sorted(out, key=lambda s: (len(s.roles), "KS" not in s.roles))
    return tuple(out) + (Scheme(SIGNAL_BASED, ("S", "KS")), Scheme(LOOP_SHAPING, ("pre",)))


def weight_forms() -> dict[str, tuple[tuple[str, ...], dict[str, float]]]:
    """Weight form -> (required parameters, optional parameters with defaults), from the design layer."""
    return dict(WEIGHT_FORMS)


def parameter_range(name: str) -> tuple[float, float]:
    """(lowest, highest) value the page accepts for a weight parameter."""
    return _RANGES.get(name, _ANY_RANGE)


def default_weight(role: str, form: str | None = None) -> dict[str, Any]:
    """A weight table for ``role`` in ``form`` (default: the paper's form).

    Forms without a starting point here (added to the design layer later) get every parameter at its default,
    or 1 clipped to its range; the design's own checks then say what to change.
    """
    form = "paper" if form is None else form
    required, optional = weight_forms()[form]
    out: dict[str, Any] = {"form": form}
    for p in required:
        lo, hi = parameter_range(p)
        out[p] = min(max(1.0, lo), hi)
    out.update({k: copy.deepcopy(v) for k, v in optional.items()})
    out.update(copy.deepcopy(_DEFAULT_WEIGHTS[role].get(form, {})))
    return out


def parameter_kind(form: str, name: str, value: Any = None) -> str:
    """How the page edits a weight parameter: ``"list"`` (coefficients, roots: typed as a list), ``"int"``
    (an order) or ``"number"``; from the value, else the form's default or starting point."""
    if value is None:
        _, optional = weight_forms().get(form, ((), {}))
        value = optional.get(name)
        for role in _DEFAULT_WEIGHTS:
            value = _DEFAULT_WEIGHTS[role].get(form, {}).get(name, value) if value is None else value
    if isinstance(value, (list, tuple)):
        return "list"
    if isinstance(value, int) and not isinstance(value, bool):
        return "int"
    return "number"


def starting_forms(role: str) -> tuple[str, ...]:
    """The forms :func:`default_weight` has a checked starting point for."""
    return tuple(f for f in _DEFAULT_WEIGHTS[role] if f in weight_forms())


def _set(data: dict, dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        nxt = node.get(part)
        if not isinstance(nxt, dict):
            if value is None:
                return
            nxt = node[part] = {}
        node = nxt
    if value is None:
        node.pop(parts[-1], None)
    else:
        node[parts[-1]] = copy.deepcopy(value)


class Session:
    """The design of one page, with undo and redo.

    Parameters
    ----------
    design : dict
        A design in the file schema (e.g. ``DesignConfig.raw`` or ``DesignConfig.to_dict()``).
    base_dir : str or Path
        Folder that relative paths in the design are resolved against.
    source : str, optional
        Where it came from (a preset name, a file or a design folder), for the link.
    origin : dict, optional
        The link's reference design (default: ``{"config": source}``).
    """

    def __init__(self, design: Mapping[str, Any], *, base_dir: str | Path = ".", source: str | None = None,
                 origin: Mapping[str, str] | None = None):
        self.base_dir = str(base_dir)
        self.source = source
        self.origin = dict(origin) if origin is not None else ({"config": source} if source else {})
        self._history: list[dict] = [copy.deepcopy(dict(design))]
        self._index = 0
        self._last_keys: tuple[str, ...] | None = None

    @classmethod
    def from_config(cls, config: DesignConfig, origin: Mapping[str, str] | None = None) -> "Session":
        """A session on a loaded design (its file as written, so comments' values and defaults stay)."""
        data = copy.deepcopy(config.raw) if config.raw else config.to_dict()
        data.setdefault("name", config.name)
        return cls(data, base_dir=config.base_dir, source=config.source, origin=origin)

    @classmethod
    def open(cls, name_or_path: str | Path, origin: Mapping[str, str] | None = None) -> "Session":
        """A session on a design preset or file (:func:`helirobust.heli.design.load_design_config`)."""
        return cls.from_config(load_design_config(name_or_path), origin or {"config": str(name_or_path)})

    # -- the design ------------------------------------------------------------------------------------------
    @property
    def design(self) -> dict:
        """The current design (a copy)."""
        return copy.deepcopy(self._history[self._index])

    def config(self) -> DesignConfig:
        """The current design validated.

        Raises
        ------
        ConfigError
            The field that is wrong and why, in the words of ``helirobust design``.
        """
        d = self._history[self._index]
        return parse_design_config(copy.deepcopy(d), source=None, base_dir=self.base_dir,
                                   default_name=str(d.get("name", "design")))

    def get(self, dotted: str, default: Any = None) -> Any:
        node: Any = self._history[self._index]
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                return default
            node = node[part]
        return copy.deepcopy(node)

    def edit(self, values: Mapping[str, Any], *, merge: bool = False) -> dict:
        """Apply edits (dotted path -> value, ``None`` removes) as one step of the history; returns the design.

        An edit that changes nothing adds no step. With ``merge``, an edit of the same paths as the step before
        (a slider being dragged) replaces that step instead of adding one, so undo goes back to where the drag
        began.
        """
        new = self.design
        for dotted, value in values.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(str(dotted), f"must be finite, got {value}")
            _set(new, str(dotted), value)
        if new == self._history[self._index]:
            return self.design
        keys = tuple(sorted(map(str, values)))
        if merge and self._index > 0 and self._last_keys == keys and not self.can_redo:
            self._history[self._index] = new
        else:
            del self._history[self._index + 1:]
            self._history.append(new)
            self._index += 1
        self._last_keys = keys if merge else None
        return self.design

    def replace(self, design: Mapping[str, Any]) -> dict:
        """Replace the whole design as one step (e.g. a link opened, a scheme switched)."""
        new = copy.deepcopy(dict(design))
        self._last_keys = None
        if new != self._history[self._index]:
            del self._history[self._index + 1:]
            self._history.append(new)
            self._index += 1
        return self.design

    # -- scheme ----------------------------------------------------------------------------------------------
    @property
    def scheme(self) -> str:
        d = self._history[self._index]
        if d.get("synthesis", {}).get("scheme") in (SIGNAL_BASED, LOOP_SHAPING):
            return d["synthesis"]["scheme"]
        return "/".join(r for r in ROLES if r in d.get("weights", {}))

    def set_scheme(self, name: str) -> dict:
        """Switch to scheme ``name`` (:func:`schemes`): add default weights for new roles, drop the others.

        ``"signal-based"`` sets ``synthesis.scheme`` and keeps S and KS (adding a disturbance weight);
        ``"loop-shaping"`` sets it, replaces the mixed-sensitivity weights by a precompensator and drops the noise
        weights (loop-shaping has none) and the sample time (it is continuous). Leaving a scheme drops the tables
        only it has (signal-based: its disturbance, performance and output weights, ``tracking.performance``;
        loop-shaping: its shaping weights), and a measurement without a noise weight gets 1e-3 again.
        """
        known = {s.name: s for s in schemes()}
        if name not in known:
            raise ConfigError("scheme", f"unknown scheme {name!r} (choose from {', '.join(known)})")
        w = self._history[self._index].get("weights", {})
        cur = self.scheme
        edits: dict[str, Any] = {}
        if cur == SIGNAL_BASED and name != SIGNAL_BASED:
            edits.update({"synthesis.scheme": None, **{k: None for k in _SIGNAL_BASED_ONLY}})
        if cur == LOOP_SHAPING and name != LOOP_SHAPING:
            edits.update({"synthesis.scheme": None, "weights.pre": None, "weights.post": None})
            measured = self.get("tracking.measurements", [])
            if measured and self.get("tracking.noise") is None:
                edits["tracking.noise"] = {m: 1e-3 for m in measured}
        if name == SIGNAL_BASED:
            edits["synthesis.scheme"] = SIGNAL_BASED
            if "disturbance" not in w:  # the scheme is about input disturbances: start with one on each control
                edits["weights.disturbance"] = default_weight("disturbance", "constant")
        if name == LOOP_SHAPING:
            edits["synthesis.scheme"] = LOOP_SHAPING
            edits["tracking.noise"] = None
            edits["synthesis.sample_time_s"] = None  # the loop-shaping design is continuous (undo brings it back)
            if "pre" not in w:
                edits["weights.pre"] = default_weight("pre", "paper")
        for role in ROLES:
            if role in known[name].roles and role not in w:
                edits[f"weights.{role}"] = default_weight(role)
            elif role not in known[name].roles and role in w:
                edits[f"weights.{role}"] = None
        return self.edit(edits)

    def set_performance(self, outputs) -> dict:
        """Weight ``outputs`` as the signal-based scheme's performance outputs (``tracking.performance``).

        The first output adds a performance weight (unit gain), an empty list removes it; per-channel values of
        outputs no longer weighted are dropped.
        """
        outputs = [str(o) for o in outputs]
        if outputs and self.scheme != SIGNAL_BASED:
            raise ConfigError("tracking.performance", "weighted outputs belong to the signal-based scheme "
                                                      "(choose it first)")
        edits: dict[str, Any] = {"tracking.performance": outputs or None}
        table = self.get("weights.performance")
        if not outputs:
            edits["weights.performance"] = None
        elif table is None:
            edits["weights.performance"] = default_weight("performance", "constant")
        else:
            own = {ch: v for ch, v in table.get("channels", {}).items() if ch in outputs}
            table.pop("channels", None)
            edits["weights.performance"] = {**table, **({"channels": own} if own else {})}
        return self.edit(edits)

    # -- history ---------------------------------------------------------------------------------------------
    @property
    def can_undo(self) -> bool:
        return self._index > 0

    @property
    def can_redo(self) -> bool:
        return self._index < len(self._history) - 1

    def undo(self) -> dict:
        if self.can_undo:
            self._index -= 1
        self._last_keys = None
        return self.design

    def redo(self) -> dict:
        if self.can_redo:
            self._index += 1
        self._last_keys = None
        return self.design

    # -- link ------------------------------------------------------------------------------------------------
    def link_query(self) -> str:
        """The query string of a link that reopens this design (see :func:`link_query`)."""
        return link_query(self._history[self._index], self.origin)


def _flatten(table: Mapping[str, Any], prefix: str) -> list[tuple[str, str]]:
    out = []
    for k, v in table.items():
        key = f"{prefix}.{k}"
        if isinstance(v, Mapping):
            out += _flatten(v, key)
        elif isinstance(v, (list, tuple)):
            out.append((key, json.dumps(v)))
        elif isinstance(v, int) and not isinstance(v, bool):
            out.append((key, str(v)))
        else:
            out.append((key, repr(float(v)) if isinstance(v, float) else str(v)))
    return out


def link_query(design: Mapping[str, Any], origin: Mapping[str, str]) -> str:
    """``config=hover&gamma_rel=1.05&w.S.form=paper&w.S.M=2.0...``: the design's weights as a query string."""
    pairs = [(k, str(v)) for k, v in origin.items()]
    syn = design.get("synthesis", {})
    if "gamma_rel" in syn:
        pairs.append(("gamma_rel", repr(float(syn["gamma_rel"]))))
    # the scheme always (the design the link starts from may have another), its weighted outputs with it
    scheme = str(syn.get("scheme", "mixed-sensitivity"))
    pairs.append(("scheme", scheme))
    if scheme == SIGNAL_BASED:
        pairs.append(("performance", json.dumps(list(design.get("tracking", {}).get("performance", [])))))
    pairs += _flatten(design.get("weights", {}), "w")
    return urlencode(pairs)


def _number_or_text(text: str) -> Any:
    if text.startswith("["):
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            raise ConfigError("link", f"malformed list {text!r}") from None
    if text.lstrip("+-").isdigit():
        return int(text)
    try:
        v = float(text)
    except ValueError:
        return text
    if not math.isfinite(v):
        raise ConfigError("link", f"non-finite number {text!r}")
    return v


def apply_query(design: Mapping[str, Any], query: Mapping[str, Any]) -> dict:
    """The design with the weights (and ``gamma_rel``) of a link's query applied.

    ``query`` maps names to a string or a list of strings (as a web framework gives them; the last one wins).
    Weight tables named in the link replace the design's; a link without ``w.`` keys changes no weight.

    Raises
    ------
    ConfigError
        A malformed key or a non-finite number (the design's own checks judge the values).
    """
    out = copy.deepcopy(dict(design))
    weights: dict[str, Any] = {}
    items = sorted(query.items(), key=lambda kv: kv[0] != "scheme")  # the scheme first: it resets what it owns
    for key, raw in items:
        value = raw[-1] if isinstance(raw, (list, tuple)) else raw
        value = value.decode() if isinstance(value, bytes) else str(value)
        if key == "gamma_rel":
            out.setdefault("synthesis", {})["gamma_rel"] = _number_or_text(value)
        elif key == "scheme":
            # as the page switches schemes (the link's weights then replace the defaults it adds)
            out = Session(out).set_scheme("S/KS" if value == "mixed-sensitivity" else value)
        elif key == "performance":
            outputs = _number_or_text(value)
            if not isinstance(outputs, list):
                raise ConfigError("link", f"performance must be a list of outputs, got {value!r}")
            _set(out, "tracking.performance", outputs or None)
        elif key.startswith("w."):
            parts = key.split(".")[1:]
            if len(parts) < 2 or not all(parts):
                raise ConfigError("link", f"malformed weight key {key!r} (expected w.<role>.<parameter>)")
            _set(weights, ".".join(parts), value if parts[-1] == "form" else _number_or_text(value))
    if weights:
        out["weights"] = weights
    return out


def plant_file_design(design: Mapping[str, Any], path: str | Path) -> dict:
    """``design`` on the linear plant of a plant file (:func:`helirobust.heli.design.read_plant_file`).

    The plant table becomes ``{"file": <absolute path>}``. The tracked outputs and measurements stay when the
    file has all of them (a model of the same plant); otherwise the first ``min(inputs, outputs)`` outputs are
    tracked with no extra measurement. Per-channel weight tables stay where the file has those channels and go
    otherwise. The design is named after the file.

    Raises
    ------
    ConfigError
        The file is not a readable plant file (naming the field).
    """
    path = Path(path)
    G = read_plant_file(path)
    outs, ins = list(G.output_labels), list(G.input_labels)
    d = copy.deepcopy(dict(design))
    d["plant"] = {"file": str(path.resolve())}
    tr = d.get("tracking", {})
    kept = list(tr.get("tracked", [])) + list(tr.get("measurements", []))
    if not kept or not set(kept) <= set(outs):
        d["tracking"] = {"tracked": outs[:min(len(ins), len(outs))], "measurements": []}
    d["name"] = path.stem
    for role in list(d.get("weights", {})):
        channels = d["weights"][role].get("channels")
        if isinstance(channels, Mapping) and not set(channels) <= set(outs) | set(ins):
            d["weights"][role].pop("channels")
    return d
