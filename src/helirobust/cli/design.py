"""``helirobust design``: synthesize a mixed-sensitivity H-infinity (or mu-synthesis) controller from a design file.

``design --config FILE|PRESET --out DIR [--json]`` reads a design preset (``hover``, ``translation``,
``translation-full``) or a design TOML file (:mod:`helirobust.heli.design` describes the schema), trims and
linearizes the plant (or reads the plant file), synthesizes, verifies the paper's conditions (Eqs 29 and 32),
repeats the design in discrete time when the file sets ``synthesis.sample_time_s``, and writes into DIR (each
file atomically, ``design.json`` last):

* ``controller.json`` / ``controller.mat``: the continuous controller (``A``, ``B``, ``C``, ``D``, ``inputs``,
  ``outputs``, ``states``, sample time ``dt`` = 0);
* ``plant.json`` / ``plant.mat``: the generalized plant (``A``, ``B``, ``C``, ``D``, ``w``, ``u``, ``z``, ``y``,
  ``nmeas``, ``ncon``, ``dt``);
* ``controller_discrete.*`` and ``plant_discrete.*`` for a discrete design;
* ``model.json`` (the plant ``G``), ``trim.json`` (the trim point), ``design.toml`` (the configuration used);
* ``design.json``: ``gamma_opt``, ``gamma``, ``conditions`` (``S``, ``KS``, ``T``: ``satisfied`` and
  ``margin_db``, as stated and scaled by gamma), ``controller`` (``order``, ``poles`` as ``[re, im]``,
  ``stable``), ``closed_loop_stable``, ``crossover``, ``bandwidth``, ``synthesis_time_s`` and, for a discrete
  design, the same under ``discrete``.

``design.json`` also holds ``closed_loop_poles``: every closed-loop pole with its natural frequency and damping,
the plant's poles, and ``open_loop_kept``, the plant poles found again in the closed loop within a relative
distance of 1e-6 (a cancelled mode, see :mod:`helirobust.robust.pole_table`).

``designs [--json]`` lists the design presets: name, description, role (``paper`` for the paper's
reproductions, ``flight`` for the flight designs), scheme, tracked outputs, measurements and controls.

With ``[synthesis] method = "musyn"`` (presets ``hover-musyn``, ``translation-musyn``) the H-infinity design is
followed by mu-synthesis by D-K iteration against the multi-parameter uncertainty of ``[synthesis.musyn]``:
``controller.*`` is then the mu controller, ``controller_hinf.*`` the H-infinity design, and ``design.json["musyn"]``
records every iteration (peak mu upper and lower bounds, controller order, D-scale orders and fit check, time),
the independent mixed-mu verification of both controllers and the order reduction.

``--json`` prints design.json on stdout; otherwise a short summary. Errors (a bad field of the design file, an
H-infinity assumption that fails, a trim that does not converge) exit with status 2 and one line naming the
cause.
"""

from __future__ import annotations

import json

import sys

from ._common import emit_json, fmt, output_folder

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the ``design`` sub-command."""
    p = subparsers.add_parser(
        "design", help="synthesize an H-infinity controller from a design file",
        description="Mixed-sensitivity H-infinity synthesis from a design file (plant, tracked outputs, weights, "
                    "synthesis options): writes the controller, the generalized plant and the verification "
                    "(paper Eqs 29 and 32) into a folder.")
    p.add_argument("--config", required=True, metavar="FILE|PRESET",
                   help="design preset name (see helirobust designs) or path of a design TOML file")
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write the design into (created)")
    p.add_argument("--json", action="store_true", help="print design.json as one JSON object")
    p.set_defaults(func=_cmd_design)
    q = subparsers.add_parser(
        "designs", help="list the design presets",
        description="The design presets: name, description, role (paper: the reference paper's designs, "
                    "flight: the flight designs), scheme, tracked outputs, measurements and controls.")
    q.add_argument("--json", action="store_true", help="print the list as one JSON array")
    q.set_defaults(func=_cmd_designs)


def _cmd_designs(args) -> int:
    from ..heli.design import list_designs

    presets = list_designs()
    if args.json:
        emit_json([p.summary() for p in presets])
        return 0
    for p in presets:
        print(f"{p.name} [{p.role}, {p.scheme}]: {p.description}")
        print(f"    tracked {', '.join(p.tracked)}; measured {', '.join(p.measurements) or 'nothing else'}; "
              f"controls {', '.join(p.controls)}")
    return 0




def _cmd_design(args) -> int:

    from ..heli.design import load_design_config, run_design, write_design

    out = output_folder(args.out)
    config = load_design_config(args.config)
    if config.raw.get("schedule") is not None:
        return _cmd_schedule(config, out, args.json)
    if config.synthesis.method == "musyn":
        from ..heli.mu_design import run_mu_design
        from ..heli.worst_case_flight import design_worst_case_flights

        result = design_worst_case_flights(run_mu_design(config))
    else:
        result = run_design(config)
    if result.trim is not None and result.trim.validity_note:
        print(f"helirobust: note: {result.trim.validity_note}", file=sys.stderr)
    write_design(result, out)
    summary = json.loads((out / "design.json").read_text())  # the summary with its file manifest, as written
    if args.json:
        emit_json(summary)
        return 0
    print(f"design {config.name} ({config.scheme}): tracked {', '.join(config.tracking.tracked)}; controller sees "
          f"{len(result.controller.input_labels)} signals, drives {', '.join(config.plant.controls)}")
    _print_design(summary, "continuous")
    if summary["discrete"] is not None:
        _print_design(summary["discrete"], f"discrete, {summary['discrete']['sample_time_s']:g} s")
    if summary.get("musyn") is not None:
        _print_musyn(summary["musyn"])
    print(f"written to {out}")
    return 0


def _print_musyn(m: dict) -> None:
    from ..heli.signals import UNITS

    dk = m["dk_iteration"]
    print(f"[musyn] D-K iteration at performance level {fmt(m['level'])} ({m['performance_level']}), "
          f"{len(dk['iterations'])} iterations ({dk['stop_reason']}), {dk['time_s']:.1f} s")
    for it in dk["iterations"]:
        print(f"  iteration {it['iteration']}: mu {fmt(it['peak_upper'])} (lower {fmt(it['peak_lower'])}) at "
              f"{fmt(it['peak_frequency_rad_s'], '.3g')} rad/s, controller order {it['controller_order']}, "
              f"D-scale fit ratio {fmt(it['fit_ratio'])}, {it['time_s']:.1f} s")
    v = m["verification"]
    loop = v.get("loop", "continuous")
    print(f"  verified (mixed mu, exact structure, {loop} loop): robust performance mu H-infinity "
          f"{fmt(v['hinf']['peak_upper'])}, mu design {fmt(v['mu']['peak_upper'])}; nominal performance "
          f"{fmt(v['hinf']['nominal_performance'])} and {fmt(v['mu']['nominal_performance'])}")
    if not v.get("improved", True):
        print(f"helirobust: warning: the mu design does not improve on the H-infinity design it started from "
              f"(verified robust performance mu {fmt(v['mu']['peak_upper'])} against {fmt(v['hinf']['peak_upper'])}): "
              "the D-K iteration lowered its own complex-mu bound, not the mixed-mu value of the real parameters; "
              "controller_hinf.* is the more robust controller", file=sys.stderr)
    if v.get("hinf_continuous") is not None:
        print(f"  H-infinity design on its continuous loop: robust performance mu "
              f"{fmt(v['hinf_continuous']['peak_upper'])}, nominal performance "
              f"{fmt(v['hinf_continuous']['nominal_performance'])}")
    r = m["reduction"]
    if r is not None:
        print(f"  controller order {r['full_order']} reduced to {r['order']} (verified on the full uncertainty)")
    sd = m.get("sampled_loop")
    if sd is not None:
        how = "discrete mu controller" if dk.get("sample_time_s") else "ZOH"
        print(f"  nominal loop sampled at {fmt(sd['rate_hz'])} Hz ({how}), spectral radius (< 1: stable): "
              f"H-infinity {fmt(sd['hinf'], '.4g')}, mu design {fmt(sd['mu'], '.4g')}")
    for f in m["worst_case_flights"]:
        rms = ", ".join(f"{ch} {fmt(v, '.3g')} {UNITS.get(ch, '')}".rstrip() for ch, v in f["tracking_rms"].items())
        print(f"  nonlinear flight, {f['label']}: {f['status']}, tracking RMS {rms}")


def _print_design(s: dict, label: str) -> None:
    c = s["controller"]
    print(f"[{label}] gamma_opt {fmt(s['gamma_opt'])}, gamma {fmt(s['gamma'])} (achieved "
          f"{fmt(s['achieved_norm'])}); synthesis {s['synthesis_time_s']:.2f} s")
    for chk in s["conditions"].values():
        name = f"{chk['equation']} " if chk["equation"] else ""
        print(f"  {name}{chk['bound']}: {'holds' if chk['satisfied'] else 'fails'} as stated "
              f"({fmt(chk['margin_db'], '+.2f')} dB), {'holds' if chk['satisfied_scaled'] else 'fails'} scaled "
              f"by gamma ({fmt(chk['margin_scaled_db'], '+.2f')} dB), tightest at "
              f"{fmt(chk['frequency_rad_s'], '.3g')} rad/s")
    print(f"  controller order {c['order']}, {'stable' if c['stable'] else 'unstable'}, largest pole "
          f"{fmt(c['max_pole_magnitude'], '.3g')} rad/s; closed loop "
          f"{'stable' if s['closed_loop_stable'] else 'UNSTABLE'}")
    for x in s["crossover"]["per_input"]:
        if x["crossover_rad_s"] is None or x["crossover_rad_s"] != x["crossover_rad_s"]:
            print(f"  loop {x['channel']}: no crossover (loop gain below 1 on the grid)")
            continue
        print(f"  loop {x['channel']}: crossover {fmt(x['crossover_rad_s'], '.3g')} rad/s, phase "
              f"{fmt(x['phase_deg'], '.1f')} deg, phase margin {fmt(x['phase_margin_deg'], '.1f')} deg")
    print(f"  bandwidth w_B {fmt(s['bandwidth']['S_rad_s'], '.3g')} rad/s, w_BT {fmt(s['bandwidth']['T_rad_s'], '.3g')}"
          " rad/s")
    pt = s["closed_loop_poles"]
    kept = pt["open_loop_kept"]
    print(f"  closed-loop poles: smallest damping {fmt(pt['min_damping'], '.3f')}; "
          + (f"{len(kept)} of the plant's {len(pt['open_loop_poles'])} poles kept (cancelled), smallest damping "
             f"{fmt(min(k['zeta'] for k in kept), '.3f')}" if kept else "no plant pole kept"))


def _cmd_schedule(config, out, as_json: bool) -> int:
    """A design file with a [schedule] table: every point designed, the overlap checked, the folder written."""
    from ..heli.schedule import build_schedule, write_schedule

    result = build_schedule(config)
    write_schedule(result, out)
    sch = result.schedule_summary()
    if as_json:
        emit_json({"name": config.name, "schedule": sch})
        return 0
    print(f"schedule {config.name}: {len(result.points)} points on {sch['variable']}, built in "
          f"{result.build_time_s:.2f} s ({result.build_cpu_s:.2f} s of CPU)")
    for p in sch["points"]:
        print(f"  {p['speed']:5.1f} m/s (mu {p['advance_ratio']:.3f}): gamma {fmt(p['gamma'])}, disk margin "
              f"{fmt(p['margins']['disk_gain_db'], '.2f')} dB / {fmt(p['margins']['disk_phase_deg'], '.1f')} deg")
    worst = min(result.overlap, key=lambda r: r.disk_margin_db)
    print(f"overlap: {'every point stable on its neighbours and midpoints' if result.overlap_ok else 'UNSTABLE'}"
          f"; smallest disk margin {worst.disk_margin_db:.2f} dB (point at {worst.point_speed:g} m/s on the "
          f"{worst.speed:g} m/s model)")
    print(f"written to {out}")
    return 0
