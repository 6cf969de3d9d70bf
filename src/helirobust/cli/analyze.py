"""``helirobust analyze``: robustness analysis of a design folder.

``analyze --design DIR --out DIR [--json] [--quick] [--seed N] [--scenario NAME|FILE] [--mass-range R]
[--no-nonlinear] [--no-figures]`` reads a folder written by ``helirobust design`` and runs
:func:`helirobust.heli.robustness.analyze_design`: mu of the closed loop with the mass uncertainty (the robust
stability margin in percent of mass, against the exact scan and sampling), robust performance, disk and
classical margins, controller order reduction, and the LQI and cascade-PID baselines. It writes, each file
atomically:

* ``DIR/analysis.json``: ``mu`` (``peak_upper``, ``peak_lower``, ``peak_frequency_rad_s``, ``worst_delta``, ...),
  ``robust_stability_margin_pct``, ``exact_scan_margin_pct`` (and the full-rank model's), ``margins``,
  ``reduction`` (one row per order), ``baselines`` and ``figures`` (the data of the figures); the schema is in
  docs/robustness.md;
* ``DIR/figures/``: ``mu`` (robust stability), ``mu_rp`` (robust performance), ``reduction`` and
  ``comparison_*`` as PNG and SVG (not with ``--no-figures``).

Each controller of the reduction table and each baseline is also flown for a short while on the nonlinear
X-Cell (:func:`helirobust.heli.flight.design_flight.simulate_nonlinear_design`, the realistic scenario of the design's
flight: ``hover-small`` for attitude designs, ``translation-small`` for velocity designs, or ``--scenario``);
``--no-nonlinear`` skips the flights. ``--json`` prints ``analysis.json`` on stdout. Errors (a folder that is
not a design, a bad flag) exit with status 2 and one line naming the cause.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ._common import (MASS_RANGE, add_design_folder, add_numeric, add_seed, design_folder, emit_json, fmt,
                      output_folder, parse_float, parse_seed, stage_printer)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the ``analyze`` sub-command."""
    p = subparsers.add_parser(
        "analyze", help="mu, margins, order reduction and LQI/PID baselines of a design folder",
        description="Robustness analysis of a design folder: mu with the mass uncertainty (margin in percent of "
                    "mass, checked by an exact scan and by sampling), robust performance, disk and classical "
                    "margins, controller order reduction, and LQI and cascade-PID baselines. Writes "
                    "DIR/analysis.json and DIR/figures/.")
    add_design_folder(p)
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write analysis.json and figures/ into")
    p.add_argument("--json", action="store_true", help="print analysis.json as one JSON object")
    p.add_argument("--quick", action="store_true", help="coarser grids and three reduction orders (seconds)")
    add_seed(p, "the mu sampling and the sensor noise of the nonlinear flights")
    p.add_argument("--scenario", default=None, metavar="NAME|FILE",
                   help="scenario of the nonlinear check flights (default: hover-small for attitude designs, "
                        "translation-small for velocity designs)")
    add_numeric(p, "--mass-range", MASS_RANGE, default=None, metavar="R",
                help="relative mass range r of m0 (1 + r delta) (default 0.2)")
    p.add_argument("--no-nonlinear", action="store_true", help="no nonlinear check flights")
    p.add_argument("--no-figures", action="store_true", help="write analysis.json only")
    p.add_argument("--multi-parameter", action="store_true",
                   help="add mu over mass, inertias, hub stiffness, stabilizer bar and unmodelled servo dynamics for "
                        "the design and its baselines, with the worst cases flown (minutes)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_analyze)


def _cmd_analyze(args) -> int:
    import numpy as np

    from ..errors import InputError
    from ..fileio import write_json
    from ..heli.robustness import AnalysisOptions, analyze_design
    from ..heli.design import load_design

    out = output_folder(args.out)
    design_folder(args.design)
    seed = parse_seed(args.seed)
    overrides = {}
    if args.mass_range is not None:
        overrides["mass_range"] = parse_float("--mass-range", args.mass_range)
        if not 0.0 < overrides["mass_range"] < 1.0:
            raise InputError("--mass-range", f"must be in (0, 1) (a fraction of the mass), got {args.mass_range}")
    options = AnalysisOptions.for_mode(args.quick, **overrides)
    loaded = load_design(args.design)
    hook = None
    if not args.no_nonlinear:
        from ..heli.scenarios import load_scenario
        from ..heli.flight.design_flight import check_flight_hook, default_check_scenario

        scenario = load_scenario(args.scenario or default_check_scenario(loaded.tracked))
        if loaded.airframe() is None or loaded.trim is None:
            print(f"helirobust: note: design {loaded.config.name!r} has no airframe and trim: no nonlinear flights",
                  file=sys.stderr)
        else:
            hook = check_flight_hook(loaded, scenario, quick=args.quick, seed=seed)
    progress = stage_printer(enabled=not args.quiet)
    try:
        result = analyze_design(loaded, rng=np.random.default_rng(seed), options=options, time_domain=hook,
                                progress=progress)
    finally:
        progress.close()
    summary = result.summary()
    summary["multi_parameter"] = None
    if args.multi_parameter:
        from ..heli.multi_parameter_robustness import multi_parameter_analysis

        progress("several parameters at once: mu of the design and its baselines, worst cases flown")
        try:
            summary["multi_parameter"] = multi_parameter_analysis(
                loaded, rng=np.random.default_rng(seed), quick=args.quick, baselines=result.baselines, seed=seed,
                fly=not args.no_nonlinear).summary()
        finally:
            progress.close()
    out.mkdir(parents=True, exist_ok=True)
    figures: list[Path] = []
    if not args.no_figures:
        figures = _draw_figures(summary, out / "figures")
    summary["figure_files"] = [str(f.relative_to(out)) for f in figures]
    write_json(out / "analysis.json", summary)
    if args.json:
        emit_json(summary)
        return 0
    _print_summary(summary)
    print(f"written to {out / 'analysis.json'}" + (f" and {len(figures)} figure files" if figures else ""))
    return 0




def _print_summary(s: dict) -> None:
    mu = s["mu"]
    g = s["mu_guarantee"]
    print(f"design {s['design']}: mu peak {fmt(mu['peak_upper'], '.4g')} (lower bound {fmt(mu['peak_lower'], '.4g')})"
          f" at {fmt(mu['peak_frequency_rad_s'], '.3g')} rad/s: on the affine model fitted over "
          f"{fmt(g['fitted_low'], '.4g')} to {fmt(g['fitted_high'], '.4g')} kg, "
          + ("stable over that whole range" if g["holds_over_fitted_range"] else
             f"stable from {fmt(g['guaranteed_low'], '.4g')} to {fmt(g['guaranteed_high'], '.4g')} kg only"))
    print(f"  affine model's margin (extrapolated beyond the fit): {fmt(s['robust_stability_margin_pct'], '.1f')} % "
          f"of mass (exact scan {fmt(s['exact_scan_margin_pct'], '.1f')} %, full-rank model "
          f"{fmt(s['exact_scan_margin_full_rank_pct'], '.1f')} %)")
    mp = s.get("multi_parameter")
    for c in (mp or {}).get("controllers", ()):
        rs = c["robust_stability"]
        print(f"  {c['name']:5s} on several parameters at once: robust stability mu {fmt(rs['peak_upper'], '.4g')} "
              f"(stable fraction of the set {fmt(rs['margin'], '.3g')}), robust performance mu "
              f"{fmt(c['robust_performance']['peak_upper'], '.4g')}, delay margin "
              f"{fmt(1000 * c['delay_margin_s'], '.3g')} ms"
              + "".join(f"; {f['label']}: {f['status']}" for f in c["flights"]))
    for p, v in s["physical_intervals"].items():
        print(f"  stable {p} on the re-trimmed helicopter: {fmt(v['low'], '.4g')} to {fmt(v['high'], '.4g')} "
              f"{v['unit']} ({v['low_pct']:+.0f} % to {v['high_pct']:+.0f} %), bounded by "
              f"{v['bounded_by']['low']} / {v['bounded_by']['high']}")
    smp = s["sampling"]
    print(f"  sampling: {smp['n_unstable']} of {smp['n_samples']} perturbations inside the margin destabilize")
    rp = s["robust_performance"]
    if rp is not None:
        print(f"  robust performance at gamma {fmt(rp['performance_level'], '.4g')}: mu peak "
              f"{fmt(rp['peak_upper'], '.4g')} ({'holds' if rp['holds'] else 'fails'})")
    w = s["margins"]["worst"]
    print(f"  disk margins: input {fmt(w['input']['disk_alpha_min'], '.3g')} loop at a time, "
          f"{fmt(w['input']['multiloop_alpha'], '.3g')} multiloop; "
          f"output {fmt(w['output']['disk_alpha_min'], '.3g')}, {fmt(w['output']['multiloop_alpha'], '.3g')}; "
          f"classical GM {fmt(w['input']['gain_margin_db_min'], '.1f')} dB, "
          f"PM {fmt(w['input']['phase_margin_deg_min'], '.1f')} deg")
    red = s["reduction_summary"]
    print(f"  reduction: lowest order meeting every spec {red['lowest_order'].get('any')} of {red['full_order']} "
          f"({', '.join(f'{k} {v}' for k, v in red['lowest_order'].items() if k != 'any')})")
    for c in s["baselines"]["comparison"]:
        m = c["margins"]
        rise = ", ".join(f"{ch} {fmt(v['rise_time_s'], '.3g')} s/{fmt(v['overshoot_pct'], '.1f')} %"
                         for ch, v in c["nominal"]["channels"].items())
        nl = c["nonlinear"]
        print(f"  {c['name']:5s} order {c['order']:2d}: {rise}; "
              f"disk in {fmt(m['input']['multiloop_alpha'], '.3g')}, out "
              f"{fmt(m['output']['multiloop_alpha'], '.3g')}; mass margin {fmt(c['mass_margin']['exact_pct'], '.1f')} %"
              + ("" if nl is None else f"; nonlinear {nl['exit_status']}"))


def _draw_figures(s: dict, folder: Path) -> list[Path]:
    """Mu (robust stability and performance), the reduction table and the controller comparison."""
    try:
        from .. import plotting
    except ImportError as exc:  # pragma: no cover - plotting ships with helirobust
        print(f"helirobust: note: figures not drawn ({exc})", file=sys.stderr)
        return []
    import numpy as np

    fd = s["figures"]
    written: list[Path] = []

    mu = fd["mu"]
    if mu["frequency_rad_s"]:
        note = (f"affine model's margin {s['robust_stability_margin_pct']:.1f} % of mass (exact scan "
                f"{s['exact_scan_margin_pct']:.1f} %)")
        fig = plotting.plot_mu(np.array(mu["frequency_rad_s"]), np.array(mu["upper"]), np.array(mu["lower"]),
                               title=f"{s['design']}: robust stability, mass uncertainty", note=note,
                               dc_upper=mu.get("dc_upper"), dc_lower=mu.get("dc_lower"))
        written += plotting.save_figure(fig, folder / "mu")
    rp = fd.get("rp")
    if rp and rp["frequency_rad_s"]:
        fig = plotting.plot_mu(np.array(rp["frequency_rad_s"]), np.array(rp["upper"]), np.array(rp["lower"]),
                               title=f"{s['design']}: robust performance at gamma = {rp['performance_level']:.3g}",
                               label=r"$\mu_{RP}$", threshold_label="robust performance limit",
                               dc_upper=rp.get("dc_upper"), dc_lower=rp.get("dc_lower"))
        written += plotting.save_figure(fig, folder / "mu_rp")
    red = fd["reduction"]
    methods = [m for m in ("balanced", "coprime") if m in red]
    if methods and len(red[methods[0]]["orders"]) > 1:
        orders = np.array(red[methods[0]]["orders"])
        series = {f"H-inf norm ({m})": np.array([np.inf if v is None else v for v in red[m]["hinf_norm"]], dtype=float)
                  for m in methods if red[m]["orders"] == red[methods[0]]["orders"]}
        secondary = {f"mu peak ({m})": np.array([np.inf if v is None else v for v in red[m]["mu_peak"]], dtype=float)
                     for m in methods if red[m]["orders"] == red[methods[0]]["orders"]}
        fin = np.concatenate([v[np.isfinite(v)] for v in secondary.values()]) if secondary else np.zeros(0)
        title = f"{s['design']}: controller order"
        if fin.size and float(fin.max() - fin.min()) <= 0.01 * float(fin.max()):
            # a flat mu curve on its own axis would magnify rounding into a trend: state its value instead
            title += f" (mu peak {float(fin.max()):.4g} at every stable order)"
            secondary = {}
        fig = plotting.plot_reduction(orders, series, ylabel="closed-loop H-inf norm", full_order=red["full_order"],
                                      limit=red["norm_limit"], limit_label="norm spec (full order + 5 %)",
                                      chosen_order=red["lowest_order"], secondary=secondary or None,
                                      secondary_label="mu peak (mass)", title=title)
        written += plotting.save_figure(fig, folder / "reduction")
    cmp_ = fd["comparison"]
    names = cmp_["controllers"]

    def arr(values):
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    fig = plotting.plot_disk_margins(["input", "output"],
                                     {n: arr([cmp_["disk_margin_input"][i], cmp_["disk_margin_output"][i]])
                                      for i, n in enumerate(names)}, skew=float(s["margins"].get("skew", 0.0)),
                                     title=f"{s['design']}: multiloop disk margins and the gain and phase margins "
                                           "they guarantee")
    written += plotting.save_figure(fig, folder / "comparison_disk_margins")
    fig = plotting.plot_bars(cmp_["channels"], {n: arr(cmp_["rise_time_s"][n]) for n in names}, ylabel="rise time",
                             unit="s", title=f"{s['design']}: unit-step rise time (10-90 %)")
    written += plotting.save_figure(fig, folder / "comparison_rise_time")
    fig = plotting.plot_bars(cmp_["channels"], {f"{n} (worst over mass)": arr(cmp_["worst_overshoot_pct"][n])
                                                for n in names}, ylabel="overshoot", unit="%",
                             title=f"{s['design']}: worst unit-step overshoot over the mass range")
    written += plotting.save_figure(fig, folder / "comparison_overshoot")
    return written
