"""Signal-based H-infinity generalized plants: named references, input disturbances and sensor noise.

The loop (Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed., 2005, Sec. 9.3.6 "signal-based
H-infinity control"; Zhou, Doyle & Glover, Robust and Optimal Control, 1996, Sec. 16.1)::

    d_u = Wd d            input disturbance on each control (what the plant sees is u + d_u)
    y   = G (u + d_u)     plant outputs
    e   = Wr r - (y_t + Wn n_t)        tracking error of each tracked output, as measured
    m   = y_m + Wn n_m                  each further measurement, with its sensor noise
    u   = K [e; m]

    z = [We (Wr r - y_t);  Wu u;  Wp y_p;  y_s]

so ``w = [r; d; n; o]``, ``z = [We_<t>...; Wu_<c>...; Wp_<p>...; t_<s>...]``, ``y = [e_<t>...; <m>...]``.
The performance error ``We (Wr r - y_t)`` is the true error (without the noise): the controller is not asked
to follow the noise. Every exogenous input is named: ``r_<tracked>``, ``d_<control>``, ``n_<measured>``, ``o_<sensed>``.

**Output uncertainty** (optional ``Wt``). An input ``o_s``, weighted by ``Wt``, enters each sensed signal ``s``
(tracked or measured) where its noise does, and the true plant output ``y_s`` is an error output ``t_<s>``:
the channel ``o -> t`` is ``-T_o Wt``, the complementary sensitivity at the plant output, so
``||T_o Wt|| < gamma`` is the small-gain condition of an output-multiplicative uncertainty ``(I + Wt Delta) G``
(S&P Sec. 8.5.3). ``T_o`` is what an error at the measurements meets; with ``S_o`` it sets the multiloop disk
margin at the plant output, ``alpha = 1/sup mu(S_o - I/2)``, ``S_o - I/2 = (S_o - T_o)/2`` (Seiler, Packard &
Gahinet 2020), so ``Wt`` is a direct handle on it, at the price of the other weighted channels (one gamma
bounds them all). ``Wt`` must be far below ``1/We`` at low frequency on a tracked output (``o`` there is a
sensor error, which no controller tells from a real one: the channel ``o -> We e`` is ``We T_o Wt``); the
reference reaches ``t`` too (``r -> t`` is the reference response, about 1 at low frequency).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import control
import numpy as np

from helirobust.errors import InputError, WeightError
from helirobust.robust import uncertain as unc
from helirobust.robust.freqresp import ss_data
from helirobust.robust.mixsyn import channel_weight
from helirobust.robust.plant import GeneralizedPlant, named_ss, reorder
from helirobust.robust.uncertain import UncertainSystem

__all__ = ["SignalBasedSpec", "signal_based_plant", "four_block_plant", "uncertain_signal_based_plant"]


@dataclass(frozen=True)
class SignalBasedSpec:
    """How a signal-based plant was built (stored as :attr:`GeneralizedPlant.spec`).

    Attributes
    ----------
    scheme : str
        ``"signal-based"`` or ``"four-block"``.
    G : control.StateSpace
        The plant with inputs ``controls`` and outputs ``tracked + measurements``.
    tracked, measurements, controls, performance : tuple of str
        Signal names in ``G`` (``performance``: further outputs weighted by ``Wp``).
    references, disturbances, noises, errors, measured : tuple of str
        Names in the generalized plant: ``r_<t>``, ``d_<c>``, ``n_<m>``, ``e_<t>``, and the controller's inputs
        ``errors + measurements``.
    We, Wu, Wr, Wd, Wn, Wp : control.StateSpace or None
        The weights as used (diagonal, on the named channels).
    """

    scheme: str
    G: control.StateSpace
    tracked: tuple[str, ...]
    measurements: tuple[str, ...]
    controls: tuple[str, ...]
    performance: tuple[str, ...]
    references: tuple[str, ...]
    disturbances: tuple[str, ...]
    noises: tuple[str, ...]
    errors: tuple[str, ...]
    measured: tuple[str, ...]
    We: control.StateSpace
    Wu: control.StateSpace
    Wr: control.StateSpace | None
    Wd: control.StateSpace | None
    Wn: control.StateSpace | None
    Wp: control.StateSpace | None
    Wt: control.StateSpace | None = None
    outputs: tuple[str, ...] = ()


def _names(field: str, names) -> tuple[str, ...]:
    out = tuple(str(s) for s in ([names] if isinstance(names, str) else names))
    if len(set(out)) != len(out):
        raise InputError(field, f"names repeated: {list(out)}")
    return out


def _keyed(field: str, W, allowed: Sequence[str]) -> tuple[tuple[str, ...], object]:
    """The channels a weight given as a mapping covers (a subset of ``allowed``), or all of them."""
    if W is None:
        return (), None
    if isinstance(W, Mapping):
        keys = tuple(str(k) for k in W)
        unknown = [k for k in keys if k not in allowed]
        if unknown:
            raise WeightError(field, f"channels {unknown} are not among {list(allowed)}")
        chans = tuple(c for c in allowed if c in keys)
        return chans, {c: W[c] for c in chans}
    return tuple(allowed), W


def _identity(names: Sequence[str], dt: float, prefix: str) -> control.StateSpace:
    k = len(names)
    return named_ss(np.zeros((0, 0)), np.zeros((0, k)), np.zeros((k, 0)), np.eye(k), dt, inputs=list(names),
                    outputs=[f"{prefix}_{c}" for c in names], name=prefix)


def signal_based_plant(G, *, tracked: Sequence[str], measurements: Sequence[str] = (), We, Wu,
                       Wr=None, Wd=None, Wn=None, Wp=None, performance: Sequence[str] = (), Wt=None,
                       name: str = "P", scheme: str = "signal-based") -> GeneralizedPlant:
    """Signal-based generalized plant (see the module docstring) with every signal chosen by name.

    Parameters
    ----------
    G : control.StateSpace
        Named plant; all its inputs are controls. Its outputs include ``tracked``, ``measurements`` and
        ``performance``.
    tracked : sequence of str
        Outputs that follow references ``r_<t>``; the controller measures each as the error ``e_<t>``.
    measurements : sequence of str
        Further outputs the controller sees (not tracked).
    We : weight
        Performance weight on the tracking errors (required; a number, a SISO weight, a sequence or a mapping by
        tracked name, or a square MIMO weight, as :func:`helirobust.robust.mixsyn.channel_weight`).
    Wu : weight
        Weight on the controls (required: it keeps ``D12`` full column rank); a mapping is keyed by control.
    Wr : weight, optional
        Reference model/size: ``r = Wr r_hat`` (default identity).
    Wd : weight, optional
        Input-disturbance weight; a mapping covers the controls named (the others get no disturbance).
    Wn : weight, optional
        Sensor-noise weight on the measured signals (tracked and measurements); a mapping covers the
        signals named.
    Wp : weight, optional
        Weight on further outputs ``performance`` (for example a body rate or a velocity to keep small).
    performance : sequence of str
        Outputs of ``G`` weighted by ``Wp``.
    Wt : weight, optional
        Output-uncertainty weight on the sensed signals (tracked and measurements; a mapping covers the signals
        named): the channel ``o_<s> -> t_<s>`` is ``T_o Wt`` (module docstring).
    name : str
    scheme : str
        Label stored in the spec.

    Returns
    -------
    GeneralizedPlant
        ``w = [r_<t>..., d_<c>..., n_<m>..., o_<s>...]``, ``u`` = the controls,
        ``z = [We_<t>..., Wu_<c>..., Wp_<p>..., t_<s>...]``,
        ``y = [e_<t>..., <m>...]``; ``spec`` is a :class:`SignalBasedSpec`.

    Raises
    ------
    InputError
        Unknown or repeated names, a signal both tracked and measured, no tracked output.
    WeightError
        An invalid weight, or a weight keyed by a channel it cannot have.
    """
    if not isinstance(G, control.StateSpace):
        raise InputError("G", f"must be a control.StateSpace, got {type(G).__name__}")
    tracked = _names("tracked", tracked)
    meas = _names("measurements", measurements)
    perf = _names("performance", performance)
    if not tracked:
        raise InputError("tracked", "name at least one output of G to track")
    outs = list(G.output_labels)
    for label, names in (("tracked", tracked), ("measurements", meas), ("performance", perf)):
        unknown = [s for s in names if s not in outs]
        if unknown:
            raise InputError(label, f"{unknown} are not outputs of G (outputs: {outs})")
    both = sorted(set(tracked) & set(meas))
    if both:
        raise InputError("measurements", f"{both} are tracked already: the controller measures them through "
                         "their tracking errors e = r - y")
    if Wp is not None and not perf:
        raise InputError("performance", "Wp is given but no performance outputs are named")
    controls = tuple(G.input_labels)
    dt = ss_data(G)[4]
    sensed = tracked + meas
    We_s = channel_weight(We, tracked, "We", dt)
    Wu_s = channel_weight(Wu, controls, "Wu", dt)
    if We_s is None or Wu_s is None:
        raise WeightError("We" if We_s is None else "Wu", "is required")
    Wr_s = channel_weight(Wr, tracked, "Wr", dt) if Wr is not None else _identity(tracked, dt, "Wr")
    d_ch, Wd_k = _keyed("Wd", Wd, controls)
    n_ch, Wn_k = _keyed("Wn", Wn, sensed)
    o_ch, Wt_k = _keyed("Wt", Wt, sensed)
    Wd_s = channel_weight(Wd_k, d_ch, "Wd", dt) if d_ch else None
    Wn_s = channel_weight(Wn_k, n_ch, "Wn", dt) if n_ch else None
    Wp_s = channel_weight(Wp, perf, "Wp", dt) if perf else None
    Wt_s = channel_weight(Wt_k, o_ch, "Wt", dt) if o_ch else None

    g_outs = list(dict.fromkeys(sensed + perf))
    Gs = reorder(G, list(controls), g_outs, field_name="G")
    A, B, C, D, _ = ss_data(Gs)
    plant = named_ss(A, B, C, D, dt, inputs=[f"ug_{c}" for c in controls], outputs=[f"g_{y}" for y in g_outs],
                     states=[f"G_{x}" for x in Gs.state_labels] if Gs.nstates else None, name="G")
    spec = SignalBasedSpec(
        scheme=scheme, G=reorder(G, list(controls), list(sensed), field_name="G"), tracked=tracked,
        measurements=meas, controls=controls, performance=perf, references=tuple(f"r_{t}" for t in tracked),
        disturbances=tuple(f"d_{c}" for c in d_ch), noises=tuple(f"n_{m}" for m in n_ch),
        errors=tuple(f"e_{t}" for t in tracked), measured=tuple([f"e_{t}" for t in tracked] + list(meas)),
        We=We_s, Wu=Wu_s, Wr=None if Wr is None else Wr_s, Wd=Wd_s, Wn=Wn_s, Wp=Wp_s, Wt=Wt_s,
        outputs=tuple(f"o_{s}" for s in o_ch))
    blocks, w, z, y = _interconnection(plant, spec, dt)
    return GeneralizedPlant.interconnect(blocks, w=w, u=list(controls), z=z, y=y, name=name, spec=spec)


def _relabel(W: control.StateSpace, inputs: Sequence[str], outputs: Sequence[str], nm: str, dt: float
             ) -> control.StateSpace:
    a, b, c, d, _ = ss_data(W)
    return named_ss(a, b, c, d, dt, inputs=list(inputs), outputs=list(outputs),
                    states=[f"{nm}_{x}" for x in W.state_labels] if W.nstates else None, name=nm)


def _interconnection(plant, spec: SignalBasedSpec, dt: float) -> tuple[list, list[str], list[str], list[str]]:
    """The blocks of the signal-based loop around ``plant`` and the names ``w``, ``z``, ``y``.

    ``plant`` (a StateSpace or an uncertain system) has inputs ``ug_<c>`` for every control and outputs ``g_<s>``
    for every sensed and performance signal; the weights and channels are those of ``spec``.
    """
    tracked, meas, perf, controls = spec.tracked, spec.measurements, spec.performance, spec.controls
    d_ch = tuple(d[2:] for d in spec.disturbances)
    n_ch = tuple(n[2:] for n in spec.noises)
    o_ch = tuple(o[2:] for o in spec.outputs)
    Wr_s = spec.Wr if spec.Wr is not None else _identity(tracked, dt, "Wr")
    r_in = [f"r_{t}" for t in tracked]
    d_in = [f"d_{c}" for c in d_ch]
    n_in = [f"n_{m}" for m in n_ch]
    o_in = [f"o_{s}" for s in o_ch]
    blocks = [plant, _relabel(Wr_s, r_in, [f"rw_{t}" for t in tracked], "Wr", dt)]
    if spec.Wd is not None:
        blocks.append(_relabel(spec.Wd, d_in, [f"dw_{c}" for c in d_ch], "Wd", dt))
    if spec.Wn is not None:
        blocks.append(_relabel(spec.Wn, n_in, [f"nw_{m}" for m in n_ch], "Wn", dt))
    # plant input = u + Wd d
    for c in controls:
        terms = [c] + ([f"dw_{c}"] if c in d_ch else [])
        blocks.append(control.summing_junction(inputs=terms, output=f"ug_{c}", name=f"sum_u_{c}"))
    # true error and measured error
    for t in tracked:
        blocks.append(control.summing_junction(inputs=[f"rw_{t}", f"-g_{t}"], output=f"et_{t}", name=f"sum_et_{t}"))
        terms = [f"et_{t}"] + ([f"-nw_{t}"] if t in n_ch else []) + ([f"-ow_{t}"] if t in o_ch else [])
        blocks.append(control.summing_junction(inputs=terms, output=f"e_{t}", name=f"sum_e_{t}"))
    for m in meas:
        terms = [f"g_{m}"] + ([f"nw_{m}"] if m in n_ch else []) + ([f"ow_{m}"] if m in o_ch else [])
        blocks.append(control.summing_junction(inputs=terms, output=m, name=f"sum_m_{m}"))
    blocks.append(_relabel(spec.We, [f"et_{t}" for t in tracked], [f"We_{t}" for t in tracked], "We", dt))
    blocks.append(_relabel(spec.Wu, list(controls), [f"Wu_{c}" for c in controls], "Wu", dt))
    z = [f"We_{t}" for t in tracked] + [f"Wu_{c}" for c in controls]
    if spec.Wp is not None:
        blocks.append(_relabel(spec.Wp, [f"g_{p}" for p in perf], [f"Wp_{p}" for p in perf], "Wp", dt))
        z += [f"Wp_{p}" for p in perf]
    if spec.Wt is not None:
        blocks.append(_relabel(spec.Wt, o_in, [f"ow_{s}" for s in o_ch], "Wt", dt))
        blocks.append(_relabel(_identity(o_ch, dt, "t"), [f"g_{s}" for s in o_ch], [f"t_{s}" for s in o_ch], "T",
                               dt))
        z += [f"t_{s}" for s in o_ch]
    return blocks, r_in + d_in + n_in + o_in, z, list(spec.measured)


def uncertain_signal_based_plant(U: UncertainSystem, spec: SignalBasedSpec, *, name: str = "P_unc"
                                 ) -> UncertainSystem:
    """The signal-based interconnection of ``spec`` around an uncertain plant, the Delta channels kept.

    The same loop as :func:`signal_based_plant` (module docstring) with ``G`` replaced by ``U = Fu(M, Delta)``:
    the weights, references, disturbances, noises and sensed signals of ``spec`` (the ``spec`` of a signal-based
    generalized plant, built on ``U``'s nominal model). With its Delta channels closed by ``Delta = 0`` the result
    is that plant; with them open it is the uncertain generalized plant of a robust-performance problem (main loop
    theorem; Skogestad & Postlethwaite 2005, Sec. 8.10; Zhou, Doyle & Glover 1996, Sec. 11.3).

    Parameters
    ----------
    U : UncertainSystem
        Inputs include ``spec.controls``; outputs include the tracked, measured and performance signals.
    spec : SignalBasedSpec
    name : str

    Returns
    -------
    UncertainSystem
        Inputs ``[w..., u...]``, outputs ``[z..., y...]`` named as in the generalized plant of ``spec``
        (``w = [r_<t>..., d_<c>..., n_<m>..., o_<s>...]``, ``z = [We_..., Wu_..., Wp_..., t_...]``,
        ``y = [e_<t>..., <m>...]``); Delta channels as in ``U``.

    Raises
    ------
    InputError
        ``spec`` is not a :class:`SignalBasedSpec`, ``U`` is not continuous or lacks one of its signals.
    """
    if not isinstance(U, UncertainSystem):
        raise InputError("U", f"expected an UncertainSystem, got {type(U).__name__}")
    if not isinstance(spec, SignalBasedSpec):
        raise InputError("spec", f"expected a SignalBasedSpec (GeneralizedPlant.spec of signal_based_plant), got "
                                 f"{type(spec).__name__}")
    if not U.isctime(strict=True):
        raise InputError("U", "must be a continuous-time uncertain system")
    g_outs = list(dict.fromkeys(spec.tracked + spec.measurements + spec.performance))
    missing = ([s for s in g_outs if s not in U.output_labels]
               + [c for c in spec.controls if c not in U.input_labels])
    if missing:
        raise InputError("U", f"the uncertain plant lacks the design's signals {missing}")
    Gu = U.select(outputs=g_outs, inputs=list(spec.controls)).rename(
        inputs=[f"ug_{c}" for c in spec.controls], outputs=[f"g_{y}" for y in g_outs], name="G")
    blocks, w, z, y = _interconnection(Gu, spec, 0.0)
    ins, outs = w + list(spec.controls), z + y
    return unc.interconnect(blocks, inplist=ins, outlist=outs, inputs=ins, outputs=outs, name=name)


def four_block_plant(G, tracked: Sequence[str], *, W1, W2, Wd, measurements: Sequence[str] = (), Wn=None,
                     name: str = "P") -> GeneralizedPlant:
    """The S/KS/SG/KSG ("four-block") plant: references and a weighted disturbance at the plant input.

    ``z = [W1 e; W2 u]`` for ``w = [r; d]`` (and the noise of further measurements, if any): the S/KS problem of
    :func:`helirobust.robust.mixsyn.sks_plant` plus ``Wd`` at the plant input, which makes the synthesis damp
    the plant's own poles instead of cancelling them (module docstring). Parameters as
    :func:`signal_based_plant` with ``We = W1``, ``Wu = W2``; ``Wn`` is on the further measurements only.
    """
    if isinstance(Wn, Mapping):
        bad = [k for k in Wn if k in tuple(tracked)]
        if bad:
            raise WeightError("Wn", f"the four-block problem has no noise on the tracked outputs {bad}")
    elif Wn is not None:
        Wn = {m: Wn for m in measurements}
    if measurements and Wn is None:
        raise InputError("Wn", f"the measurements {list(measurements)} need a noise weight (assumption A2)")
    return signal_based_plant(G, tracked=tracked, measurements=measurements, We=W1, Wu=W2, Wd=Wd, Wn=Wn,
                              name=name, scheme="four-block")
