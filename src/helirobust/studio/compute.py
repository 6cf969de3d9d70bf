"""One evaluation of a design for the studio: synthesis, then everything the page shows, as arrays.

:func:`evaluate` takes a validated :class:`~helirobust.heli.design.DesignConfig` and returns an
:class:`Evaluation` (frozen): gamma_opt and gamma, sigma(S), sigma(KS) and sigma(T) against the inverse
weights with the tightest point of each bound, the closed-loop poles with the modes the controller cancels,
loop-at-a-time disk and classical margins at the plant input, unit steps on each tracked reference and unit
steps of each input disturbance, on the linear model.

**Same synthesis as ``helirobust design``.** The plant comes from :func:`helirobust.heli.design.build_model`
and the controller from :func:`helirobust.heli.design.synthesize`, the continuous synthesis step of
:func:`helirobust.heli.design.run_design`, so a design saved from the studio gives the same gamma under
``helirobust design``. Only the plant is cached (:class:`ModelCache`: trim and linearization take a second;
a weight change does not need them).

**The loop.** Everything after the synthesis is read off one closed loop,
:func:`helirobust.heli.loop_model.closed_loop` (inputs ``ref_<t>``, ``du_<c>``, ...; outputs the plant outputs,
``cmd_<c>``, ``e_<t>``; the controller placed in it by matrix products, see ``_Wiring``): ``S = ref -> e``,
``KS = ref -> cmd``, ``T = ref -> y_t`` (the maps the mixed-sensitivity plant weights;
:mod:`helirobust.robust.conditions`), and the time responses are simulated on it exactly
(:func:`helirobust.robust.lsim.simulate`, zero-order hold, exact for steps).

**Cancelled modes.** The S/KS design cancels the stable poles of the plant with zeros of the controller
(Skogestad & Postlethwaite, *Multivariable Feedback Control*, 2nd ed., Sec. 3.8, "pole-zero cancellations
in S/KS designs"): such a plant pole stays a pole of the closed loop, invisible in the tracking response but
present in the response to an input disturbance. The poles are the loop's pole table
(:func:`helirobust.robust.pole_table.pole_table`, as ``helirobust design`` writes it): a plant pole it finds
again in the closed loop within ``CANCEL_RTOL`` (relative) is flagged as cancelled.

**Margins** (:func:`helirobust.robust.margins.loop_at_a_time`): each plant input broken in turn with the
others closed, the controller as the output feedback ``u = +K_y y`` (:func:`helirobust.heli.baselines.feedback_form`):
disk margin (Seiler, Packard & Gahinet 2020) and classical gain and phase margins.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Mapping

import control
import numpy as np

from ..errors import NumericalError
from ..heli.baselines import feedback_form
from ..heli.design import DesignConfig, build_model, synthesize
from ..heli.loop_model import LoopModel, close_matrices, closed_loop_names
from ..heli.trim import TrimPoint
from ..robust.freqresp import freqresp, singular_values
from ..robust.hinf import HinfResult
from ..robust.loopshaping_plant import LoopShapingSpec
from ..robust.lsim import simulate
from ..robust.margins import loop_at_a_time
from ..robust.mixsyn import channel_weight
from ..robust.plant import GeneralizedPlant, named_ss, reorder
from ..robust.pole_table import PoleTable, pole_table

__all__ = [
    "CANCEL_RTOL",
    "SigmaPanel",
    "PoleMap",
    "InputMargin",
    "Responses",
    "Evaluation",
    "ModelCache",
    "evaluate",
]

#: Relative distance below which a closed-loop pole counts as a plant pole the controller cancels (the pole
#: table's ``rel_tol``).
CANCEL_RTOL = 1e-4
#: Frequency grid of the sigma plots (rad/s): 10^-3 to 10^3, 200 points (about 33 per decade, one every 3 or 4
#: pixels of a plot 430 pixels wide; more points would only cost transfer and drawing time on every change).
OMEGA = np.logspace(-3, 3, 200)
#: Search grid of the classical margins (rad/s).
MARGIN_OMEGA = np.logspace(-3, 3, 120)
#: Length (s) and step (s) of the unit-step and input-disturbance responses: 201 samples per line. The
#: zero-order-hold simulation is exact at the samples for a step input at any step, so a coarser step loses
#: nothing but resolution of the drawn line.
RESPONSE_DURATION_S = 5.0
RESPONSE_DT_S = 0.025


@dataclass(frozen=True)
class SigmaPanel:
    """sigma_max of one closed-loop map against its bound ``sigma_max(W^-1)``.

    Attributes
    ----------
    role : {"S", "KS", "T"}
    omega : numpy.ndarray
        Frequencies (rad/s).
    sigma : numpy.ndarray
        ``sigma_max`` of the map (S: ``ref -> e``, KS: ``ref -> cmd``, T: ``ref -> y_t``).
    bound : numpy.ndarray or None
        ``sigma_max(W^-1)``, None when the scheme has no weight on this map.
    gamma : float
        Design gamma; ``gamma * bound`` is what ``||W F||_inf <= gamma`` guarantees.
    tightest_index : int or None
        Grid index of the smallest margin ``20 log10(bound / sigma)``.
    tightest_margin_db : float
        That margin (dB; negative: the bound is violated as stated).
    """

    role: str
    omega: np.ndarray
    sigma: np.ndarray
    bound: np.ndarray | None
    gamma: float
    tightest_index: int | None
    tightest_margin_db: float

    @property
    def tightest_frequency_rad_s(self) -> float:
        return float("nan") if self.tightest_index is None else float(self.omega[self.tightest_index])

    @property
    def tightest_margin_scaled_db(self) -> float:
        """Margin to ``gamma * bound`` (dB): non-negative for a verified design."""
        return self.tightest_margin_db + 20.0 * float(np.log10(self.gamma))


@dataclass(frozen=True)
class PoleMap:
    """Closed-loop poles, the plant's and the controller's, with the cancelled plant modes.

    The closed-loop and plant poles are the loop's :func:`helirobust.robust.pole_table.pole_table` (the table
    ``helirobust design`` writes), with ``CANCEL_RTOL`` as its distance for a kept plant pole: a plant pole the
    controller cancels is one the table finds again in the closed loop.

    Attributes
    ----------
    table : PoleTable
        Closed-loop poles sorted by natural frequency, with damping; plant poles with ``open_loop_kept``.
    controller : numpy.ndarray
        Open-loop poles of ``K`` (1/s).
    """

    table: PoleTable
    controller: np.ndarray

    @property
    def closed_loop(self) -> np.ndarray:
        """Closed-loop poles (1/s), in the table's order."""
        return np.array([complex(p.real, p.imag) for p in self.table.poles], dtype=complex)

    @property
    def plant(self) -> np.ndarray:
        """Poles of ``G`` (1/s)."""
        return np.array([complex(p.real, p.imag) for p in self.table.open_loop], dtype=complex)

    @property
    def cancelled(self) -> np.ndarray:
        """``closed_loop[i]`` is the closed-loop pole nearest a kept plant pole: a mode the controller cancels."""
        cl = self.closed_loop
        out = np.zeros(cl.size, dtype=bool)
        for p in self.table.kept:
            out[int(np.argmin(np.abs(cl - complex(p.real, p.imag))))] = True
        return out

    @property
    def spectral_abscissa(self) -> float:
        return max((p.real for p in self.table.poles), default=float("-inf"))


@dataclass(frozen=True)
class InputMargin:
    """Margins of one plant input, the loop broken there and the other loops closed.

    Attributes
    ----------
    channel : str
    disk_alpha : float
        Disk size (balanced disk).
    disk_gain_margin_db, disk_phase_margin_deg : float
        Gain (dB, symmetric) and phase (deg) variations the disk covers.
    gain_margin_db, phase_margin_deg : float
        Classical margins (dB, deg); ``inf`` where the loop has no phase or gain crossover.
    crossover_rad_s : float
        Gain crossover of the broken loop (rad/s).
    """

    channel: str
    disk_alpha: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    gain_margin_db: float
    phase_margin_deg: float
    crossover_rad_s: float


@dataclass(frozen=True)
class Responses:
    """Linear time responses (deviations from trim).

    Attributes
    ----------
    t : numpy.ndarray
        Time (s).
    steps : dict
        Stepped reference -> {tracked output -> history}: unit step on that reference at t = 0.
    disturbances : dict
        Disturbed control -> {tracked output -> history}: unit step of an input disturbance on that control.
    """

    t: np.ndarray
    steps: Mapping[str, Mapping[str, np.ndarray]]
    disturbances: Mapping[str, Mapping[str, np.ndarray]]


@dataclass(frozen=True)
class Evaluation:
    """Everything the studio shows for one design.

    Attributes
    ----------
    config : DesignConfig
    model : control.StateSpace
        The plant ``G``.
    trim : TrimPoint or None
    synthesis : HinfResult
        The continuous synthesis (controller, gamma_opt, gamma, checks).
    sigma : tuple of SigmaPanel
        S, KS and T, in that order (KS and T without a bound when the scheme has no such weight).
    poles : PoleMap
    margins : tuple of InputMargin
        One per control.
    responses : Responses
    timing : dict
        Seconds per stage: ``model`` (0 when cached), ``synthesis``, ``loop``, ``sigma``, ``margins``,
        ``responses``, ``total``.
    """

    config: DesignConfig
    model: control.StateSpace
    trim: TrimPoint | None
    synthesis: HinfResult
    sigma: tuple[SigmaPanel, ...]
    poles: PoleMap
    margins: tuple[InputMargin, ...]
    responses: Responses
    timing: Mapping[str, float] = field(default_factory=dict)

    @property
    def gamma_opt(self) -> float:
        return self.synthesis.gamma_opt

    @property
    def gamma(self) -> float:
        return self.synthesis.gamma

    @property
    def controller(self) -> control.StateSpace:
        return self.synthesis.controller

    @property
    def generalized_plant(self) -> GeneralizedPlant:
        return self.synthesis.plant

    @property
    def epsilon(self) -> tuple[float, float] | None:
        """Loop-shaping designs: ``(epsilon_max, epsilon)``, the best normalized coprime factor stability margin
        of the shaped plant and the controller's (``1/gamma_opt``, ``1/||Fl(P, K)||_inf``); else None."""
        spec = self.synthesis.plant.spec
        if not isinstance(spec, LoopShapingSpec) or spec.shaping is None:
            return None
        return spec.shaping.epsilon_max, spec.shaping.epsilon

    def panel(self, role: str) -> SigmaPanel:
        """The sigma panel of ``role`` (``"S"``, ``"KS"`` or ``"T"``)."""
        return {p.role: p for p in self.sigma}[role]

    def summary(self) -> dict:
        """JSON-ready numbers (no arrays): gammas, tightest margins, poles, margins, timing."""
        return {
            "name": self.config.name, "scheme": self.config.scheme,
            "gamma_opt": self.gamma_opt, "gamma": self.gamma,
            "epsilon": None if self.epsilon is None else {"epsilon_max": self.epsilon[0], "epsilon": self.epsilon[1]},
            "sigma": {p.role: {"weighted": p.bound is not None, "peak": float(np.max(p.sigma)),
                               "tightest_frequency_rad_s": p.tightest_frequency_rad_s,
                               "tightest_margin_db": p.tightest_margin_db,
                               "tightest_margin_scaled_db": p.tightest_margin_scaled_db} for p in self.sigma},
            "closed_loop_poles": [[float(z.real), float(z.imag)] for z in self.poles.closed_loop],
            "cancelled_poles": [[float(z.real), float(z.imag)]
                                for z in self.poles.closed_loop[self.poles.cancelled]],
            "spectral_abscissa": self.poles.spectral_abscissa, "min_damping": self.poles.table.min_damping,
            "controller_order": int(self.controller.nstates),
            "margins": [{"channel": m.channel, "disk_alpha": m.disk_alpha,
                         "disk_gain_margin_db": m.disk_gain_margin_db,
                         "disk_phase_margin_deg": m.disk_phase_margin_deg, "gain_margin_db": m.gain_margin_db,
                         "phase_margin_deg": m.phase_margin_deg, "crossover_rad_s": m.crossover_rad_s}
                        for m in self.margins],
            "timing": dict(self.timing),
        }


class ModelCache:
    """The plant models built so far, keyed by the design's ``[plant]`` table (trim and linearization are the
    slow part of a design; weight changes reuse the model).

    Not thread-safe by itself: the studio evaluates one design at a time per session.
    """

    def __init__(self, size: int = 8):
        self._size = int(size)
        self._models: dict[str, tuple[control.StateSpace, TrimPoint | None]] = {}

    @staticmethod
    def key(config: DesignConfig) -> str:
        import json

        return json.dumps(config.to_dict()["plant"], sort_keys=True, default=str)

    def __contains__(self, config: DesignConfig) -> bool:
        return self.key(config) in self._models

    def get(self, config: DesignConfig) -> tuple[control.StateSpace, TrimPoint | None]:
        """``(G, trim)`` of the design's plant, built on first use (:func:`helirobust.heli.design.build_model`)."""
        k = self.key(config)
        if k not in self._models:
            G, tp, _ = build_model(config)
            if len(self._models) >= self._size:
                self._models.pop(next(iter(self._models)))
            self._models[k] = (G, tp)
        return self._models[k]


@dataclass(frozen=True)
class _Wiring:
    """Where a controller sits in the loop's interconnection ``H`` (:meth:`LoopModel.interconnection`).

    ``H`` joins the controller to static junctions (errors, sensors, actuators) without feedback through the
    controller, so it is affine in the controller: ``H = (A_K, B_K L_in, L_out C_K, D_0 + L_out D_K L_in)``. Two
    probe controllers with the controller's signal names give ``L_in`` (``B`` of a probe with ``B = I``),
    ``L_out`` (``C`` of a probe with ``C = I``) and ``D_0``; every later controller with those names is placed by
    four matrix products instead of python-control's interconnection by signal names (about 9 ms a change).
    """

    L_in: np.ndarray
    L_out: np.ndarray
    D0: np.ndarray
    inputs: tuple
    outputs: tuple

    @classmethod
    def probe(cls, G: control.StateSpace, K: control.StateSpace) -> "_Wiring":
        ni, no = K.ninputs, K.noutputs
        names = dict(inputs=list(K.input_labels), outputs=list(K.output_labels), name="K")
        h_in = LoopModel(plant=G, controller=named_ss(np.zeros((ni, ni)), np.eye(ni), np.zeros((no, ni)),
                                                      np.zeros((no, ni)), 0, states=[f"p{i}" for i in range(ni)],
                                                      **names)).interconnection()
        h_out = LoopModel(plant=G, controller=named_ss(np.zeros((no, no)), np.zeros((no, ni)), np.eye(no),
                                                       np.zeros((no, ni)), 0, states=[f"p{i}" for i in range(no)],
                                                       **names)).interconnection()
        return cls(np.asarray(h_in.B), np.asarray(h_out.C), np.asarray(h_in.D), tuple(h_in.input_labels),
                   tuple(h_in.output_labels))

    def interconnection(self, K: control.StateSpace) -> control.StateSpace:
        A, B, C, D = (np.asarray(M, dtype=float) for M in (K.A, K.B, K.C, K.D))
        return named_ss(A, B @ self.L_in, self.L_out @ C, self.D0 + self.L_out @ D @ self.L_in, 0,
                        inputs=self.inputs, outputs=self.outputs,
                        states=[f"K_{x}" for x in K.state_labels] if K.nstates else None, name="H")


#: Wirings found so far, by the plant's and the controller's signal names.
_WIRINGS: dict[tuple, _Wiring] = {}


def _closed_loop(G: control.StateSpace, K: control.StateSpace, tp: TrimPoint | None, name: str) -> control.StateSpace:
    """:func:`helirobust.heli.loop_model.closed_loop` of ``(G, K)``, the nominal continuous loop, with the
    controller placed in the interconnection by its cached :class:`_Wiring`."""
    loop = LoopModel(plant=G, controller=K, trim_point=tp, name=name)
    key = tuple(tuple(x) for x in (G.input_labels, G.output_labels, G.state_labels, K.input_labels,
                                   K.output_labels))
    if key not in _WIRINGS:
        if len(_WIRINGS) >= 16:
            _WIRINGS.pop(next(iter(_WIRINGS)))
        _WIRINGS[key] = _Wiring.probe(G, K)
    H = _WIRINGS[key].interconnection(K)
    A, B, C, D = close_matrices(loop, H, loop.plant_matrices(None))
    ins, outs, states = closed_loop_names(loop, H)
    return named_ss(A, B, C, D, 0, inputs=ins, outputs=outs, states=states or None, name="closed_loop")


def _sigma_max(H: np.ndarray) -> np.ndarray:
    return singular_values(H)[:, 0]


def _inverse_bound(W, channels, label: str, omega: np.ndarray) -> np.ndarray | None:
    """``sigma_max(W^-1)`` on ``omega`` of a diagonal weight (``1 / sigma_min(W)``).

    The generalized plant's spec holds each weight already assembled on its channels; only another form (a
    number, a SISO weight repeated) is assembled here.
    """
    if isinstance(W, control.StateSpace) and W.ninputs == W.noutputs == len(channels):
        Ws = W
    else:
        Ws = channel_weight(W, channels, label)
    if Ws is None:
        return None
    sv = np.linalg.svd(freqresp(Ws, omega), compute_uv=False)
    with np.errstate(divide="ignore"):
        return 1.0 / sv[:, -1]


def _role_weights(spec) -> tuple:
    """The weights on S, KS and T of a generalized plant's spec.

    Mixed sensitivity: ``W1``, ``W2``, ``W3``. Signal-based (:class:`helirobust.robust.signal_based.SignalBasedSpec`):
    ``We`` on the tracking errors ``e = r - y`` and ``Wu`` on the controls, drawn against S (``ref -> e``) and KS
    (``ref -> cmd``); T has no weight of its own there.
    """
    if isinstance(spec, LoopShapingSpec):  # the shaping weights bound no closed-loop map
        return None, None, None
    if hasattr(spec, "W1"):
        return spec.W1, spec.W2, spec.W3
    return spec.We, spec.Wu, None


def _panel(role: str, omega, s, bound, gamma) -> SigmaPanel:
    if bound is None:
        return SigmaPanel(role, omega, s, None, gamma, None, float("inf"))
    with np.errstate(divide="ignore", invalid="ignore"):
        margin = np.nan_to_num(20.0 * np.log10(bound / s), nan=np.inf)
    k = int(np.argmin(margin))
    return SigmaPanel(role, omega, s, bound, gamma, k, float(margin[k]))


def _eig(sys: control.StateSpace) -> np.ndarray:
    return np.linalg.eigvals(np.asarray(sys.A, dtype=float)) if sys.nstates else np.zeros(0, complex)


def _poles(CL: control.StateSpace, G: control.StateSpace, K: control.StateSpace) -> PoleMap:
    return PoleMap(pole_table(_eig(CL), _eig(G), rel_tol=CANCEL_RTOL), _eig(K))


def _margins(G: control.StateSpace, K: control.StateSpace) -> tuple[InputMargin, ...]:
    Ky = feedback_form(K)
    Gs = reorder(G, list(K.output_labels), list(Ky.input_labels), field_name="plant")
    loops = loop_at_a_time(Gs, Ky, location="input", sign=+1, omega=MARGIN_OMEGA)
    return tuple(InputMargin(lm.channel, float(lm.disk.alpha), float(lm.disk.gain_margin_high_db),
                             float(lm.disk.phase_margin_deg), float(lm.classical.gain_margin_db),
                             float(lm.classical.phase_margin_deg), float(lm.classical.phase_margin_frequency_rad_s))
                 for lm in loops)


def _responses(CL: control.StateSpace, tracked, controls) -> Responses:
    t = np.arange(int(round(RESPONSE_DURATION_S / RESPONSE_DT_S)) + 1) * RESPONSE_DT_S
    ins = [f"ref_{c}" for c in tracked] + [f"du_{c}" for c in controls]
    sub = reorder(CL, ins, list(tracked), field_name="closed_loop")
    steps, dist = {}, {}
    for j, name in enumerate(ins):
        U = np.zeros((t.size, len(ins)))
        U[:, j] = 1.0
        res = simulate(sub, t, U)
        ys = {c: np.asarray(res.output(c)) for c in tracked}
        (steps if name.startswith("ref_") else dist)[name.split("_", 1)[1]] = ys
    return Responses(t, steps, dist)


def evaluate(config: DesignConfig, models: ModelCache | None = None, *, time_limit_s: float | None = None
             ) -> Evaluation:
    """Synthesize ``config`` (continuous) and compute what the studio shows.

    Parameters
    ----------
    config : DesignConfig
    models : ModelCache, optional
        Plant models already built (the plant is built and added when missing).
    time_limit_s : float, optional
        Limit on the synthesis (default: the design's ``synthesis.time_limit_s``).

    Raises
    ------
    ConfigError, TrimError, LinearizationError
        The plant cannot be built.
    AssumptionError, WeightError, SynthesisError, TimeLimitError
        As :func:`helirobust.heli.design.run_design` (the messages the CLI prints).
    NumericalError
        The closed loop is unstable (the synthesis' own check should have refused it first).
    """
    models = ModelCache() if models is None else models
    t0 = time.perf_counter()
    timing: dict[str, float] = {}
    cached = config in models
    G, tp = models.get(config)
    t1 = time.perf_counter()
    timing["model"] = 0.0 if cached else t1 - t0
    limit = config.synthesis.time_limit_s if time_limit_s is None else float(time_limit_s)
    res = synthesize(config, G, time_limit_s=limit)
    t2 = time.perf_counter()
    timing["synthesis"] = t2 - t1
    K = res.controller
    tracked, controls = config.tracking.tracked, config.plant.controls
    CL = _closed_loop(G, K, tp, config.name)
    poles = _poles(CL, G, K)
    if poles.spectral_abscissa >= 0:
        raise NumericalError(f"the closed loop is unstable (pole at {poles.spectral_abscissa:.3g} 1/s)")
    t3 = time.perf_counter()
    timing["loop"] = t3 - t2
    refs = [f"ref_{c}" for c in tracked]
    outs = [f"e_{c}" for c in tracked] + [f"cmd_{c}" for c in controls] + list(tracked)
    H = freqresp(reorder(CL, refs, outs, field_name="closed_loop"), OMEGA)
    nt, nu = len(tracked), len(controls)
    W1, W2, W3 = _role_weights(res.plant.spec)
    maps = (("S", slice(0, nt), W1, tracked, "W1"), ("KS", slice(nt, nt + nu), W2, controls, "W2"),
            ("T", slice(nt + nu, 2 * nt + nu), W3, tracked, "W3"))
    panels = tuple(_panel(role, OMEGA, _sigma_max(H[:, rows, :]), _inverse_bound(W, ch, label, OMEGA), res.gamma)
                   for role, rows, W, ch, label in maps)
    t4 = time.perf_counter()
    timing["sigma"] = t4 - t3
    margins = _margins(G, K)
    t5 = time.perf_counter()
    timing["margins"] = t5 - t4
    responses = _responses(CL, tracked, controls)
    t6 = time.perf_counter()
    timing["responses"] = t6 - t5
    timing["total"] = t6 - t0
    return Evaluation(config=config, model=G, trim=tp, synthesis=res, sigma=panels, poles=poles, margins=margins,
                      responses=responses, timing=timing)
