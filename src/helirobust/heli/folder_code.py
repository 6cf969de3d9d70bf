"""The controller code of a design folder or a schedule folder: what ``helirobust export --format c|python``
generates, with everything the nonlinear flight of that folder flies.

* A design folder: the design's discrete controller (:func:`~helirobust.heli.design.controller_code.controller_code`)
  and, where the design drives neither collective nor tail rotor (the paper's lateral-longitudinal hover
  design), the heading-heave LQI stabilizer that :func:`helirobust.heli.flight.simulate_nonlinear` adds
  (:func:`~helirobust.heli.baselines.heading_heave_stabilizer` on the linearization at the design's trim), as a
  second block of the same step function: the code flies the helicopter alone; and the design's velocity
  hold (``[velocity_hold]``), run by the step function before the controller.
* A schedule folder: the scheduled controller of :meth:`~helirobust.heli.schedule.LoadedSchedule.controller`
  (every point's controllers, each point's trim, the blending;
  :func:`~helirobust.heli.design.controller_code.scheduled_code`).
"""

from __future__ import annotations

from pathlib import Path

from .. import __version__
from ..errors import InputError
from .baselines import heading_heave_stabilizer
from .design import load_design
from .design.controller_code import ControllerCode, controller_code, scheduled_code
from .design.exchange import build_schedule_export
from .flight.velocity_hold import VelocityHold
from .schedule.folder import LoadedSchedule, is_schedule_folder, load_schedule

__all__ = ["folder_code", "schedule_export_data", "STABILIZED_INPUTS"]

#: The inputs the heading-heave stabilizer drives: a design driving neither gets it in its code.
STABILIZED_INPUTS = ("delta_e", "delta_p")


def schedule_export_data(sched: LoadedSchedule) -> dict:
    """The export of a schedule folder (:func:`~helirobust.heli.design.exchange.build_schedule_export`): its
    scheduling and every point design's export."""
    s = sched.summary
    return build_schedule_export(name=sched.name, description=str(s.get("description", "")),
                                 source=s.get("source"), schedule=s["schedule"],
                                 points=[p.export_data() for p in sched.points], version=__version__)


def folder_code(folder: str | Path, *, rate_hz: float | None = None, stabilizer: bool = True) -> ControllerCode:
    """The :class:`ControllerCode` of a design folder (with its heading-heave stabilizer where the design
    leaves delta_e and delta_p free, unless ``stabilizer`` is False) or of a schedule folder.

    Raises
    ------
    InputError
        (``--rate``) a schedule of continuous point controllers without a rate, or a rate unlike theirs; any
        refusal of :func:`controller_code` / :func:`scheduled_code`.
    ConfigError
        A folder that is not a design or schedule folder.
    """
    if is_schedule_folder(folder):
        sched = load_schedule(folder)
        ctl = sched.controller()
        dt = sched.points[0].sample_time_s
        if dt is None and rate_hz is None:
            raise InputError("--rate", f"the point designs of {sched.name!r} have only continuous controllers: give "
                                       "--rate HZ to discretize them with a zero-order hold, as the nonlinear "
                                       "flight does at its controller rate (100 Hz by default)")
        if dt is not None and rate_hz is not None and abs(1.0 / float(rate_hz) - dt) > 1e-9 * dt:
            raise InputError("--rate", f"the point designs' discrete controllers run at {1 / dt:g} Hz; drop --rate "
                                       f"or give --rate {1 / dt:g}")
        dt = float(dt) if dt is not None else 1.0 / float(rate_hz)
        p0 = sched.points[0]
        af = sched.airframe()
        body = schedule_export_data(sched)
        return scheduled_code(ctl, dt=dt, input_limits=af.input_limits(), design=sched.name,
                              content_sha256=body["content_sha256"], version=__version__,
                              references=tuple(p0.tracked))
    d = load_design(folder)
    e = d.export
    stab = None
    af = d.airframe()
    if stabilizer and af is not None and af.kind != "linear" and \
            not set(STABILIZED_INPUTS) & set(e.controller.output_labels):
        stab = heading_heave_stabilizer(d.linearization())
    return controller_code(e, rate_hz=rate_hz, stabilizer=stab,
                           input_limits=None if af is None else af.input_limits(),
                           velocity_hold=VelocityHold.from_summary(d.summary.get("velocity_hold")))
