"""``helirobust simulate``: a design's closed loop on a scenario, linear (nominal and uncertainty family) and
nonlinear, with the step metrics of the paper's Table 1.

``simulate --design DIR --scenario hover|hover-small|translation|translation-small|FILE [--nonlinear]
[--deltas -1,0,1] [--samples N] [--mass-range R] [--seed N] [--rate HZ] [--sensor-delay S]
[--format csv|parquet] --out DIR [--json]``

* ``DIR`` is a design folder written by ``helirobust design --out DIR``.
* The linear closed loop of the design's plant and continuous controller runs on the scenario
  (:func:`helirobust.heli.closed_loop.simulate_linear`); ``--rate HZ`` runs the controller as its ZOH equivalent
  at that rate instead (sampled-data loop).
* ``--deltas`` and ``--samples`` add the uncertainty family (the paper's mass uncertainty, ``m0 (1 + r delta)``
  with ``r = --mass-range``, default 0.2): one run per normalized delta and ``N`` random deltas.
* ``--nonlinear`` flies the controller on the 6-DOF model at 100 Hz (``--rate`` if given): the design's
  discrete controller when it has one, otherwise the ZOH equivalent of the continuous one; saturation, servos,
  sensor noise, heading-heave stabilizer; and the linear sampled-data prediction with the same noise beside it.
  ``--sensor-delay S`` delays every measurement the controller sees by ``S`` seconds in the nonlinear flights
  (overriding the scenario's ``[sensor_delay]``; at most 0.5 s), in whole controller samples, the nearest to
  ``S``. Without the flag the delay is the scenario's, else the design file's ``[sensors] delay_s``, else none:
  ``metrics.json`` ``nonlinear.sensor_delay`` says what was asked, what was applied and its ``source``
  (``caller``, ``scenario``, ``design``, ``none``). The linear prediction beside it has no delay. A design with
  a ``[velocity_hold]`` flies it in the nonlinear flights (``nonlinear.velocity_hold``), not in the linear runs;
  a reference step back to the centre then hands the axis to the hold, which flies a braking attitude there,
  so that step is not measured: its metrics are ``null`` and it carries ``velocity_hold`` with the reason.
* Every part draws its noise (and the family its random deltas) from ``numpy.random.default_rng(--seed)``
  (default 0): the same seed gives the same files.

Files written into ``--out`` (each atomically):

* ``linear.csv`` (or ``.parquet``): the nominal linear run; with a family, ``family.parquet`` (every member's
  history, streamed a chunk at a time: :mod:`helirobust.cli.family_output`) and ``family_metrics.parquet`` (the
  step metrics of every member); ``nonlinear.csv`` and ``nonlinear_linear.csv`` (the linear prediction)
  with ``--nonlinear``. Columns: ``t``, ``ref.<channel>``, ``y.<output>``, ``u.<control>``,
  ``u_applied.<input>``, ``ym.<channel>``, ``e.<channel>``, ``d_out.<channel>``, ``n.<channel>``,
  ``d_in.<input>``, ``sat.<input>`` (deviations from trim, SI units).
* ``run.png`` and ``run.pdf`` (not with ``--no-figures``): the tracked outputs and the inputs of the run (linear
  and nonlinear with ``--nonlinear``) with the references, the actuator limits and the stretches outside the
  model's validity shaded.
* ``metrics.json``: ``channel -> step index -> {rise_time_s, overshoot_pct, peak_time_s, settling_time_s,
  steady_state_error, iae, peak_control, saturated_fraction, step_time_s, step_size}`` for each *reference*
  step of the nominal linear run, ``disturbances`` (each disturbance step: its time, size and every output's
  peak and recovery time; disturbance steps get no rise time or overshoot), with ``exit_status`` and
  ``exit_reason``; under ``family`` one such entry per ``--deltas`` member (keyed by its
  label, with its ``deltas``), under ``family_summary`` the counts and the spread of the metrics over all
  members; under ``nonlinear`` the nonlinear run's (with ``comparison``: per channel max and RMS of nonlinear
  minus linear); under ``run`` what was run.

``--json`` prints metrics.json; the text summary names each reference step by its time and size and each
disturbance by its recovery, with ``n/a`` (never ``nan``) for an undefined metric. A part that runs longer than
2 s prints a progress line on stderr (``--quiet``: none). A bad flag, design folder or scenario exits with status
2 and one line.
"""

from __future__ import annotations

import csv
import io
import re
import sys
from pathlib import Path

from ._common import (MASS_RANGE, CliUsageError, Range, add_design_folder, add_numeric, add_seed, design_folder,
                      emit_json, fmt, output_folder, stage_printer)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the ``simulate`` sub-command."""
    p = subparsers.add_parser(
        "simulate", help="closed-loop simulation of a design on a scenario (linear, family, nonlinear)",
        description="Simulate a design's closed loop on a scenario: the linear nominal loop, optionally the mass "
                    "uncertainty family and the nonlinear 6-DOF helicopter; write the histories and the step "
                    "metrics (paper Table 1).")
    add_design_folder(p)
    p.add_argument("--scenario", required=True, metavar="NAME|FILE",
                   help="scenario preset (hover, hover-small, translation, translation-small) or a scenario TOML file")
    p.add_argument("--nonlinear", action="store_true",
                   help="also fly the controller on the nonlinear 6-DOF model and compare with the linear loop")
    add_numeric(p, "--deltas", Range(-100.0, 100.0, many=True, why="within --delta-limit, and a positive mass"),
                default=None, metavar="D1,D2,...",
                help="normalized mass deltas of the uncertainty family, e.g. -1,-0.5,0,0.5,1")
    add_numeric(p, "--delta-limit", Range(0.0, 100.0, lo_open=True), default="1", metavar="L",
                help="widest |delta| accepted in --deltas (default 1, the modelled range; a wider one must keep "
                     "the mass positive)")
    add_numeric(p, "--samples", Range(0, MAX_FAMILY_MEMBERS, integer=True,
                                      why="a larger Monte Carlo is a 'helirobust campaign run'"),
                default="0", metavar="N", help="random members of the uncertainty family (default 0)")
    add_numeric(p, "--mass-range", MASS_RANGE, default="0.2", metavar="R",
                help="relative mass range r of m = m0 (1 + r delta) for the family (default 0.2)")
    add_seed(p, "the noise and of the random deltas")
    add_numeric(p, "--rate", Range(0.0, 1e6, lo_open=True, unit="Hz",
                                   why="and a grid over the scenario that fits memory"),
                default=None, metavar="HZ",
                help="controller rate (Hz): run the linear loop sampled-data at this rate, and the nonlinear "
                     "one (default: continuous linear loop, nonlinear at 100 Hz)")
    from ..heli.scenarios import MAX_SENSOR_DELAY_S

    add_numeric(p, "--sensor-delay", Range(0.0, MAX_SENSOR_DELAY_S, unit="s", why="in seconds, e.g. 0.02"),
                default=None, metavar="S",
                help="transport delay (s) on every measurement of the nonlinear flights, e.g. 0.02, rounded to "
                     "whole controller samples (default: the scenario's sensor_delay, else the design file's "
                     "[sensors] delay_s, else none)")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv", help="history file format (default csv)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write the histories and metrics.json into")
    p.add_argument("--json", action="store_true", help="print metrics.json as one JSON object")
    p.add_argument("--no-figures", action="store_true", help="no figure of the run (run.png, run.pdf)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_simulate)
    # argparse takes "-1,0,1" for an option because it is not a plain negative number; let comma-separated
    # lists of numbers pass as values (``--deltas -1,0,1`` as documented; ``--deltas=-1,0,1`` works anyway).
    p._negative_number_matcher = re.compile(r"^-\d+$|^-\d*\.\d+$|^-[0-9.eE+-]*(,[0-9.eE+-]*)+$")



def _file_label(label: str) -> str:
    """``delta=-0.5`` -> ``delta_-0.5``, ``sample 3`` -> ``sample_003``."""
    m = re.fullmatch(r"sample (\d+)", label)
    if m:
        return f"sample_{int(m.group(1)):03d}"
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", label.replace("=", "_"))


def _write_history(path: Path, columns: dict, fmt: str) -> Path:
    import numpy as np

    from ..fileio import atomic_write_text, atomic_write_with

    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({n: np.asarray(v, dtype=float) for n, v in columns.items()})
        return atomic_write_with(path.with_suffix(".parquet"), lambda p: pq.write_table(table, p))
    names = list(columns)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(names)  # quotes a name only if it needs it
    rows = np.column_stack([np.asarray(columns[n], dtype=float) for n in names]).tolist() if names else []
    # repr gives the shortest text that reads back to the same float
    buf.write("".join(",".join(map(repr, row)) + "\n" for row in rows))
    return atomic_write_text(path.with_suffix(".csv"), buf.getvalue())


# family/<label>.* are the per-member files of earlier versions (now family.parquet): removed on a rerun
_HISTORY_FILE = re.compile(r"^(linear|nonlinear|nonlinear_linear|nonlinear_delta=[^/]*|family/(delta_[^/]*|sample_\d+)"
                           r"|single/p\d+|family|family_metrics)"
                           r"\.(csv|parquet)$")


def _remove_stale(out: Path, written: list[str]) -> None:
    """Remove history files of an earlier run in ``out`` that this run did not write (so the folder never
    mixes two runs); other files are left alone."""
    keep = set(written)
    for p in list(out.glob("*.*")) + list(out.glob("family/*.*")) + list(out.glob("single/*.*")):
        rel = p.relative_to(out).as_posix()
        if p.is_file() and _HISTORY_FILE.match(rel) and rel not in keep:
            p.unlink()


def _cmd_simulate(args) -> int:
    from ..heli.scenarios import load_scenario

    deltas = list(args.deltas) if args.deltas is not None else None
    samples, seed, mass_range, rate = args.samples, args.seed, args.mass_range, args.rate  # ranges checked in parsing
    _check_deltas(deltas, args.delta_limit, mass_range)
    if args.sensor_delay is not None and not args.nonlinear:     # its range is checked in parsing
        raise CliUsageError("--sensor-delay: the delay is flown on the nonlinear helicopter; add --nonlinear")
    out = output_folder(args.out)
    design_dir = design_folder(args.design)
    scenario = load_scenario(args.scenario)
    _check_budget(scenario, rate, (len(deltas) if deltas else 0) + samples, out)
    from ..heli.schedule import is_schedule_folder
    if is_schedule_folder(design_dir):
        return _simulate_schedule(args, design_dir, scenario, out, deltas, seed, mass_range)
    say = stage_printer(enabled=not args.quiet)
    try:
        return _run(args, design_dir, scenario, out, deltas, samples, seed, mass_range, rate, say)
    finally:
        say.close()


def _run(args, design_dir, scenario, out, deltas, samples, seed, mass_range, rate, say) -> int:
    """The runs of one (not scheduled) design, their files, metrics and figure; ``say`` shows progress."""
    import numpy as np

    from ..errors import InputError
    from ..fileio import write_json
    from ..heli.design import load_design
    from ..heli.closed_loop_metrics import comparison_json, metrics_json
    from ..heli.closed_loop import family_chunks, simulate_linear
    from ..heli.loop_model import loop_from_design
    from .family_output import HISTORY_FILE, METRICS_FILE, stream_family
    from ..heli.closed_loop_results import history_columns
    from ..heli.flight.design_flight import compare_linear_nonlinear

    delay = args.sensor_delay            # None: the scenario's sensor delay, else the design's, else none
    design = load_design(design_dir)
    family_wanted = deltas is not None or samples > 0
    family_note = None
    try:
        loop = loop_from_design(design, controller="continuous", uncertainty="mass" if family_wanted else None,
                                mass_range=mass_range)
    except InputError as exc:
        # the linear mass family is fitted for the lat-long, yaw-heave and full models; a design on another
        # model (heading and height kept, servos) gets its mass members on the nonlinear helicopter only
        if not (family_wanted and args.nonlinear and exc.field == "subsystem" and samples == 0):
            raise
        family_note = (f"no linear mass family for this design's model ({exc.reason}); the deltas are flown on "
                       "the nonlinear helicopter only")
        print(f"helirobust: note: {family_note}", file=sys.stderr)
        family_wanted = False
        loop = loop_from_design(design, controller="continuous")

    files: list[str] = []

    def put(rel: str, result) -> None:
        p = _write_history(out / rel, history_columns(result), args.format)
        files.append(str(p.relative_to(out)))

    say(f"linear run on '{scenario.name}' ({scenario.duration_s:g} s)")
    linear = simulate_linear(loop, scenario, np.random.default_rng(seed), controller_rate_hz=rate)
    put("linear", linear)
    metrics = metrics_json(linear)
    metrics["run"] = {"design": loop.name, "design_dir": str(design_dir), "scenario": scenario.name,
                      "kind": "linear", "controller": "continuous", "controller_rate_hz": rate, "seed": seed,
                      "dt_s": linear.dt, "notes": list(linear.notes) + ([family_note] if family_note else [])}
    if family_wanted:
        say(f"uncertainty family ({(len(deltas) if deltas else 0) + samples} members)")
        summary = stream_family(
            out, family_chunks(loop, scenario, np.random.default_rng(seed), deltas=deltas if deltas is not None else (),
                               samples=samples, controller_rate_hz=rate,
                               chunk_size=_chunk_members(scenario, rate)),
            loop.elements, {f"delta={d:g}" for d in deltas or ()}, _grid_entry)
        files.extend([HISTORY_FILE, METRICS_FILE])
        metrics["family"] = summary.grid_entries
        metrics["family_summary"] = summary.json()
        metrics["run"]["mass_range"] = mass_range
    if args.nonlinear:
        nl_rate = rate if rate is not None else 100.0
        nloop = loop_from_design(design, controller="auto")
        say(f"nonlinear flight at {nl_rate:g} Hz and its linear prediction")
        cmp_ = compare_linear_nonlinear(nloop, scenario, np.random.default_rng(seed), controller_rate_hz=nl_rate,
                                        sensor_delay_s=delay)
        put("nonlinear", cmp_.nonlinear)
        put("nonlinear_linear", cmp_.linear)
        held = None if nloop.velocity_hold is None else nloop.velocity_hold.centred_thresholds()
        entry = metrics_json(cmp_.nonlinear, held=held)
        entry["controller"] = "discrete" if design.controller_discrete is not None else "continuous (ZOH)"
        entry["controller_rate_hz"] = nl_rate
        entry["saturated_fraction"] = dict(cmp_.nonlinear.saturated_fraction)
        entry["comparison"] = comparison_json(cmp_)
        entry["linear"] = metrics_json(cmp_.linear)
        entry["sensor_delay"] = cmp_.raw.settings["sensor_delay"]
        entry["velocity_hold"] = cmp_.raw.settings.get("velocity_hold")   # the design's, flown (None: none)
        metrics["nonlinear"] = entry
        if entry["sensor_delay"]["note"]:
            print(f"helirobust: note: sensor delay {entry['sensor_delay']['note']}: applied "
                  f"{entry['sensor_delay']['applied_s']}", file=sys.stderr)
        if deltas is not None:
            say(f"nonlinear flights at {len(deltas)} masses (re-trimmed)")
            metrics["nonlinear_family"] = _nonlinear_family(nloop, scenario, deltas, mass_range, seed, nl_rate, put,
                                                            delay)
    if not args.no_figures:
        say("figure of the run")
        from ..plotting import save_figure
        from ..study.figures import runs_figure

        runs = ((("linear", cmp_.linear), ("nonlinear", cmp_.nonlinear)) if args.nonlinear else
                (("linear", linear),))
        fig = runs_figure(runs, loop.tracked, scenario, inputs=True,
                          airframe=nloop.airframe if args.nonlinear else loop.airframe)
        for p in save_figure(fig, out / "run", formats=("png", "pdf")):
            files.append(str(p.relative_to(out)))
    metrics["files"] = files
    _remove_stale(out, files)
    write_json(out / "metrics.json", metrics)
    if args.json:
        emit_json(metrics)
    else:
        _print(metrics, out)
    return _divergence_exit(metrics)


def _grid_entry(result) -> dict:
    """The ``metrics.json`` entry of a grid member (``--deltas``): its metrics and deltas."""
    from ..heli.closed_loop_metrics import metrics_json

    entry = metrics_json(result)
    entry["deltas"] = result.deltas
    return entry


def _divergence_exit(metrics: dict) -> int:
    """Exit code 1 with a warning on stderr when the nominal run (linear, or nonlinear) did not complete; a
    family member that diverges only warns (the family explores the edge of the uncertainty on purpose)."""
    code = 0
    for tag, m in (("linear", metrics), ("nonlinear", metrics.get("nonlinear"))):
        if m is not None and m["exit_status"] != "completed":
            reason = m.get("exit_reason") or ""
            print(f"helirobust: warning: the {tag} run ended '{m['exit_status']}': {reason}".rstrip(), file=sys.stderr)
            code = 1
    fam = metrics.get("family_summary")
    bad = fam["members"] - fam["exit_status"].get("completed", 0) if fam else 0
    if bad:
        print(f"helirobust: warning: {bad} family member(s) did not complete: {', '.join(fam['not_completed'][:5])}"
              + (" ..." if bad > 5 else ""), file=sys.stderr)
    return code


def _check_deltas(deltas, limit: float, mass_range: float) -> None:
    """``--deltas`` inside [-limit, limit] (default 1) and never a mass m0 (1 + r delta) <= 0."""
    for d in deltas or ():
        if abs(d) > limit:
            raise CliUsageError(f"--deltas: {d:g} lies outside [-{limit:g}, {limit:g}] (the modelled mass range is "
                                f"|delta| <= 1); widen it with --delta-limit")
        if 1.0 + mass_range * d <= 0.0:
            raise CliUsageError(f"--deltas: {d:g} with --mass-range {mass_range:g} gives a mass factor "
                                f"{1.0 + mass_range * d:g} <= 0 (a nonphysical mass)")


#: Most history floats one ``simulate`` keeps in memory at once (about 1 GB): the bound on one run's grid.
_MAX_FLOATS = 125_000_000
#: Floats per grid point of one member (every named signal of the closed loop, with margin).
_FLOATS_PER_POINT = 100
#: History floats of one chunk of the streamed family (about 32 MB): the family's memory does not grow with
#: --samples.
_CHUNK_FLOATS = 4_000_000
#: Largest family ``simulate`` streams (--deltas and --samples together); a larger Monte Carlo belongs in a
#: campaign, which keeps metrics instead of histories.
MAX_FAMILY_MEMBERS = 100_000


def _points(scenario, rate) -> float:
    return float(scenario.duration_s) * (rate if rate is not None else 1.0 / float(scenario.dt_s)) + 1


def _chunk_members(scenario, rate) -> int:
    """Members simulated and written together: :data:`_CHUNK_FLOATS` worth of histories, at least one."""
    return max(1, int(_CHUNK_FLOATS // (_points(scenario, rate) * _FLOATS_PER_POINT)))


def _check_budget(scenario, rate, members: int, out: Path) -> None:
    """Refuse up front a ``--rate`` whose run does not fit memory, or a family too large to stream to ``out``'s
    disk, naming the flag."""
    import shutil

    from ..heli.closed_loop import MAX_GRID_POINTS, max_controller_rate_hz

    dur = float(scenario.duration_s)
    if rate is not None and rate * dur > MAX_GRID_POINTS:
        raise CliUsageError(f"--rate: {rate:g} Hz over the {dur:g} s scenario is {rate * dur:.3g} steps per run; "
                            f"at most {MAX_GRID_POINTS} fit memory, so at most {max_controller_rate_hz(dur):g} Hz")
    if members > MAX_FAMILY_MEMBERS:
        raise CliUsageError(f"--samples: {members} family members exceed the {MAX_FAMILY_MEMBERS} that simulate "
                            "writes histories for; run a larger Monte Carlo as 'helirobust campaign run' (it keeps "
                            "the metrics of each member, not its history)")
    # a generous upper bound of the family file: about 50 eight-byte columns per point before compression
    need = members * _points(scenario, rate) * 50 * 8
    probe = out if out.exists() else next((p for p in out.resolve().parents if p.exists()), Path("/"))
    free = shutil.disk_usage(probe).free
    if members and need > free:
        raise CliUsageError(f"--samples: the histories of {members} family members of {int(_points(scenario, rate))} "
                            f"steps take up to {need / 1e9:.1f} GB and {probe} has {free / 1e9:.1f} GB free; lower "
                            "--samples, or run the Monte Carlo as 'helirobust campaign run' (metrics, not histories)")


def _simulate_schedule(args, design_dir: Path, scenario, out: Path, deltas, seed: int, mass_range: float) -> int:
    """A scheduled design: nonlinear flights only (one per mass delta, re-trimmed), with the envelope numbers."""
    from ..fileio import write_json
    from ..heli.schedule import load_schedule
    from ..heli.schedule.flights import fly_schedule, frozen_by_mass, single_point

    if args.rate is not None and abs(float(args.rate) - 100.0) > 1e-9:
        raise CliUsageError("--rate: a scheduled design flies its 100 Hz discrete point controllers; omit --rate")
    if not args.nonlinear:
        raise CliUsageError("--nonlinear: a scheduled design has no single linear loop; pass --nonlinear to fly it")
    loaded = load_schedule(design_dir)
    sch = loaded.controller()
    mass_deltas = tuple(deltas) if deltas is not None else (0.0,)
    # the frozen-point models of every mass flown (the linear prediction beside each flight)
    frozen = frozen_by_mass(loaded.config(), loaded.airframe(), tuple(dict.fromkeys(mass_deltas + (0.0,))),
                            mass_range, nominal=loaded.frozen_points())
    flights = fly_schedule(sch, loaded.airframe(), scenario, seed=seed, mass_deltas=mass_deltas,
                           mass_range=mass_range, label=loaded.name, frozen=frozen)
    # the comparison: the first (hover) and the last (cruise) point flown alone, nominal mass
    singles = {i: fly_schedule(single_point(sch, i), loaded.airframe(), scenario, seed=seed, frozen=frozen,
                               label=f"point {i} ({loaded.speeds[i]:g} m/s) alone")[0]
               for i in sorted({0, len(sch.points) - 1})}
    files: list[str] = []
    entries = {}
    for f in flights:
        rel = "nonlinear" if f.mass_delta == 0 else f"family/{_file_label(f'delta={f.mass_delta:g}')}"
        files += _write_flight(out, rel, f, args.format)
        entries[f"delta={f.mass_delta:g}"] = f.summary()
    single_entries = {}
    for i, f in singles.items():
        files += _write_flight(out, f"single/p{i}", f, args.format)
        single_entries[f"p{i}"] = {"speed": loaded.speeds[i], **f.summary()}
    metrics = {"run": {"design": loaded.name, "design_dir": str(design_dir), "scenario": scenario.name,
                       "kind": "nonlinear scheduled", "controller_rate_hz": 100.0, "seed": seed,
                       "mass_range": mass_range},
               "scheduled": entries, "single_points": single_entries, "files": files}
    _remove_stale(out, files)
    write_json(out / "metrics.json", metrics)
    if args.json:
        emit_json(metrics)
        return 0
    print(f"scheduled design {loaded.name} on scenario {scenario.name} (nonlinear, 100 Hz)")
    rows = [(f"scheduled, mass {m['mass_kg']:.2f} kg ({label})", m) for label, m in entries.items()]
    rows += [(f"{m['label']}, mass {m['mass_kg']:.2f} kg", m) for m in single_entries.values()]
    for tag, m in rows:
        print(f"  {tag}: {m['exit_status']} ({m['duration_s']:.2f} s); RMS u error after "
              f"{m['metrics_from_s']:g} s {m['rms_u_error_m_s']:.3f} m/s, max |v| {m['max_abs_v_m_s']:.3f} m/s, "
              f"max |phi| {m['max_abs_phi_deg']:.1f} deg, max |theta| {m['max_abs_theta_deg']:.1f} deg, cyclic "
              f"saturated {100 * m['cyclic_saturated_fraction']:.2f} % of the time")
        lp = m.get("linear_prediction")
        if lp is not None:
            du = next(r for r in lp["nonlinear_minus_linear"] if r["channel"] == "u")
            print(f"    linear prediction: RMS u error {lp['rms_u_error_m_s']:.3f} m/s, max |v| "
                  f"{lp['max_abs_v_m_s']:.3f} m/s; nonlinear - linear on u: RMS {du['rms']:.3f}, max "
                  f"{du['max_abs']:.3f} m/s")
    print(f"written to {out}")
    return 0


def _write_flight(out: Path, rel: str, flight, fmt: str) -> list[str]:
    """A scheduled flight's history at ``out/rel``, and its linear prediction beside it (``rel`` + ``_linear``)."""
    from ..heli.schedule.flights import history_columns

    files = [str(_write_history(out / rel, history_columns(flight.result), fmt).relative_to(out))]
    if flight.prediction is not None:
        p = flight.prediction
        cols = {"t": p["t"], "ref.u": p["ref_u"], **{f"y.{c}": p[c] for c in ("u", "v", "phi", "theta")},
                **{f"u_applied.{c}": p[c] for c in ("delta_a", "delta_c")}}
        files.append(str(_write_history(out / f"{rel}_linear", cols, fmt).relative_to(out)))
    return files


def _nonlinear_family(nloop, scenario, deltas, mass_range: float, seed: int, rate: float, put,
                      delay: float | None = None) -> dict:
    """Fly the nonlinear helicopter at each delta's mass ``m0 (1 + r delta)``, re-trimmed: one history per member
    (``nonlinear_delta=<delta>``) and its metrics with the exit status."""
    import numpy as np

    from ..heli.flight import loop_at_mass, simulate_nonlinear_design
    from ..heli.closed_loop_metrics import metrics_json

    m0 = nloop.airframe.mass.m
    held = None if nloop.velocity_hold is None else nloop.velocity_hold.centred_thresholds()
    out = {}
    for d in deltas:
        mass = m0 * (1.0 + mass_range * d)
        if mass <= 0:
            raise CliUsageError(f"--deltas: delta {d:g} with --mass-range {mass_range:g} gives a nonpositive mass")
        label = f"delta={d:g}"
        run = simulate_nonlinear_design(loop_at_mass(nloop, mass), scenario, np.random.default_rng(seed),
                                        controller_rate_hz=rate, sensor_delay_s=delay)
        put(f"nonlinear_{label}", run.result)
        entry = metrics_json(run.result, held=held)
        entry.update({"delta": d, "mass_kg": mass, "saturated_fraction": dict(run.result.saturated_fraction)})
        out[label] = entry
    return out


def _print(metrics: dict, out: Path) -> None:
    def line(tag: str, m: dict) -> None:
        print(f"{tag}: {m['exit_status']}")
        for ch, steps in m.items():
            if not isinstance(steps, dict) or not steps or not all(k.isdigit() for k in steps):
                continue
            for s in steps.values():
                if s.get("velocity_hold"):
                    print(f"  {ch} step of {fmt(s['step_size'], '.3g')} at {fmt(s['step_time_s'], '.3g')} s back to "
                          f"the centre: not measured ({s['velocity_hold']})")
                    continue
                vals = ", ".join(f"{label} {fmt(s[n], '.3g')}{unit}" for n, label, unit in (
                    ("rise_time_s", "rise time", " s"), ("overshoot_pct", "overshoot", " %"),
                    ("settling_time_s", "settling time", " s"), ("steady_state_error", "steady-state error", "")))
                print(f"  {ch} reference step of {fmt(s['step_size'], '.3g')} at {fmt(s['step_time_s'], '.3g')} s: "
                      f"{vals}")
        tracked = [ch for ch, steps in m.items() if isinstance(steps, dict) and all(k.isdigit() for k in steps)]
        for d in m.get("disturbances", ()):
            parts = []
            for ch in (c for c in tracked if c in d["response"]):
                r = d["response"][ch]
                rec = r.get("recovery_time_s")
                back = (f"back within 10 % of it after {fmt(rec, '.3g')} s" if rec is not None and rec == rec
                        else "not back within 10 % of it before the next event")
                parts.append(f"{ch} peaks at {fmt(r.get('peak'), '.3g')}, {back}")
            print(f"  {d['entry']} disturbance of {fmt(d['size'], '.3g')} on {d['channel']} at "
                  f"{fmt(d['time_s'], '.3g')} s: " + ("; ".join(parts) or "no tracked output responds"))

    run = metrics["run"]
    print(f"design {run['design']} on scenario {run['scenario']}")
    line("linear", metrics)
    for label, m in metrics.get("family", {}).items():
        print(f"family {label}: {m['exit_status']}")
    fam = metrics.get("family_summary")
    if fam:
        counts = ", ".join(f"{n} {status}" for status, n in fam["exit_status"].items())
        print(f"family: {fam['members']} members ({counts}) in {fam['histories']}, metrics in {fam['metrics']}")
    if "nonlinear" in metrics:
        line("nonlinear", metrics["nonlinear"])
    for label, m in metrics.get("nonlinear_family", {}).items():
        print(f"nonlinear {label} ({m['mass_kg']:.3g} kg, re-trimmed): {m['exit_status']}")
    print(f"written to {out}", file=sys.stdout)
