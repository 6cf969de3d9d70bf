"""``helirobust criteria``: measure the flight criteria of an exported design on the nonlinear helicopter.

``criteria --design DIR --scenario NAME|FILE [--masses 1,0.8,1.2] [--sensor-delay S] [--no-multiloop] [--json]``
reads a design folder and measures (:mod:`helirobust.heli.flight.criteria`): the plant poles kept in the closed loop
(``design.json``), the attitude peak and recovery after a 0.01 rad step on each cyclic and the tracking of the
scenario's reference steps at each mass (re-trimmed), the loop-at-a-time gain and phase margins at the plant
input, the multiloop disk margins at input and output, and whether a 20 ms measurement delay is tolerated, on
the design model and on the design model re-linearized at each mass. The flights' sensor delay is
``--sensor-delay``, else the scenario's ``[sensor_delay]``, else the design file's ``[sensors] delay_s``, else none
(the delay criterion itself flies 20 ms, or the design's delay where longer).
``--json`` prints the report as one JSON object; otherwise one line per criterion and mass.
"""

from __future__ import annotations

from ._common import Range, add_design_folder, add_numeric, design_folder, emit_json, fmt

__all__ = ["register"]


def register(subparsers) -> None:
    p = subparsers.add_parser("criteria", help="measure a design's flight criteria on the nonlinear helicopter",
                              description=__doc__.splitlines()[0])
    add_design_folder(p)
    p.add_argument("--scenario", required=True, metavar="NAME|FILE", help="tracking scenario preset or file")
    add_numeric(p, "--masses", Range(0.1, 10.0, many=True, why="fractions of the airframe's mass"),
                default="1,0.8,1.2", metavar="F1,F2,...",
                help="mass fractions flown, re-trimmed (default 1,0.8,1.2: nominal, -20 %%, +20 %%)")
    from ..heli.scenarios import MAX_SENSOR_DELAY_S

    add_numeric(p, "--sensor-delay", Range(0.0, MAX_SENSOR_DELAY_S, unit="s", why="in seconds, e.g. 0.02"),
                default=None, metavar="S",
                help="transport delay (s) on every measurement of the flights (default: the scenario's "
                     "sensor_delay, else the design file's [sensors] delay_s, else none)")
    p.add_argument("--no-multiloop", action="store_true", help="skip the multiloop disk margins (mu sweeps)")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(func=_cmd_criteria)


def _cmd_criteria(args) -> int:
    from ..heli.design import load_design
    from ..heli.flight.criteria import flight_criteria
    from ..heli.scenarios import load_scenario

    masses = list(args.masses)
    report = flight_criteria(load_design(design_folder(args.design)), load_scenario(args.scenario),
                             mass_fractions=masses, multiloop=not args.no_multiloop,
                             sensor_delay_s=args.sensor_delay)
    s = report.summary()
    if args.json:
        emit_json(s)
        return 0
    sd = s["sensor_delay"]
    print(f"design {s['design']}, scenario {s['scenario']}; sensor delay of the flights: "
          + (f"{1000 * sd['seconds']:g} ms ({sd['source']})" if sd["seconds"] is not None
             else "the scenario's" if sd["source"] == "scenario" else "none"))
    for k, ok in s["passed"].items():
        print(f"  {k}: {'not measured' if ok is None else 'met' if ok else 'NOT met'}")
    for m in s["masses"]:
        d = ", ".join(f"{c} -> {a} peak {fmt(v['peak'], '.4f')} rad, back in {fmt(v['recovery_time_s'], '.2f')} s"
                      for c, per in m["disturbance"].items() for a, v in per.items())
        print(f"  mass x{m['mass_fraction']:g} ({m['mass_kg']:.3g} kg): {d}")
        print(f"    tracking {m['tracking_status']}, worst step error {fmt(100 * m['worst_step_error'], '.1f')} %; "
              f"with the {1000 * s['delay_s']:g} ms sensor delay {m['delayed_status']}, worst step error "
              f"{fmt(100 * m['delayed_worst_step_error'], '.1f')} %")
        for a, v in m["attitude_steps"].items():
            print(f"    {a} step (Table 1): rise {fmt(v['rise_time_s'], '.2f')} s, overshoot "
                  f"{fmt(v['overshoot_pct'], '.1f')} %")
        for a, v in m.get("drift", {}).items():
            print(f"    {a} held 3 s then centred (drift): speed peak {fmt(v['peak_speed_m_s'], '.2f')} m/s, after "
                  f"20 s {fmt(v['end_speed_m_s'], '.3f')} m/s ({fmt(100 * v['speed_ratio'], '.1f')} % of the peak), "
                  f"{fmt(v['drift_last_10s_m'], '.1f')} m drifted in the last 10 s")
    _print_loop("design model", s, s["delay_s"])
    for m in s["masses"]:
        if m["loop"] is not None:
            _print_loop(f"re-linearized at x{m['mass_fraction']:g}", m["loop"], s["delay_s"])
    return 0


def _print_loop(label: str, loop: dict, delay_s: float) -> None:
    lat = "; ".join(f"{c} {fmt(v['gain_margin_db'], '.1f')} dB / {fmt(v['phase_margin_deg'], '.1f')} deg"
                    for c, v in loop["loop_margins"].items())
    print(f"  {label}: gain / phase margins at the plant input {lat}")
    print(f"    multiloop disk margin alpha: input {fmt(loop['disk_alpha_input'], '.3f')}, output "
          f"{fmt(loop['disk_alpha_output'], '.3f')}; {1000 * delay_s:g} ms delay "
          f"{'tolerated' if loop['delay_stable'] else 'NOT tolerated'}; plant poles with zeta < 0.5 kept in the "
          f"closed loop: {len(loop['kept_lightly_damped'])}")
    held = loop.get("velocity_hold_engaged")
    if held is not None:
        _print_loop(f"{label}, velocity hold engaged", held, delay_s)
