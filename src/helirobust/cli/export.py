"""``helirobust export``: take a design out of the tool (docs/exports.md).

``export --design DIR --format json|mat|octave|c|python --out OUT [--precision double|float] [--rate HZ]
[--no-stabilizer]``: ``json``/``mat`` write the self-describing export (``export.json``/``export.mat``; for a
scheduled design the scheduling and every point's export), ``octave`` writes
``export.mat`` with ``load_helirobust_design.m``, ``c`` writes ``helirobust_controller.h`` and ``.c`` (C99), and
``python`` writes ``helirobust_controller.py`` (standard library only). The code of a design that drives only
the cyclics holds the heading-heave stabilizer too (``--no-stabilizer`` leaves it out); the code of a schedule
folder is the scheduled controller (every point, the blending; :mod:`helirobust.heli.folder_code`). The files
are written into a new folder swapped in at once (nothing half-written on any failure); an existing ``OUT``
must be a folder.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from ._common import (CliUsageError, Range, add_design_folder, add_numeric, design_folder, output_folder,
                      parse_float)

__all__ = ["register", "FORMATS"]

FORMATS = ("json", "mat", "octave", "c", "python")


def register(subparsers) -> None:
    p = subparsers.add_parser("export", help="export a design: JSON, MAT, Octave loader, C99 or Python code",
                              description=__doc__.splitlines()[0])
    add_design_folder(p)
    p.add_argument("--format", required=True, metavar="FORMAT", help=f"one of {', '.join(FORMATS)}")
    p.add_argument("--out", required=True, metavar="OUT", help="output folder (created; its files are replaced)")
    p.add_argument("--precision", default="double", metavar="double|float",
                   help="C code: the type hr_real (default double)")
    add_numeric(p, "--rate", Range(0.0, 1e6, lo_open=True, unit="Hz"), default=None, metavar="HZ",
                help="C/Python code of a continuous-only design: discretize at this rate (zero-order hold)")
    p.add_argument("--no-stabilizer", action="store_true",
                   help="C/Python code of a design that drives only the cyclics: leave out the heading-heave "
                        "stabilizer (collective and tail rotor then belong to another loop)")
    p.set_defaults(func=_cmd_export)


def _files(args) -> dict[str, str | bytes]:
    """The exported files by name (text or bytes)."""
    import tempfile

    from ..heli.design import load_design
    from ..heli.design.code_render import render_c, render_python
    from ..heli.design.exchange import write_export
    from ..heli.design.folder import OCTAVE_LOADER
    from ..heli.folder_code import folder_code, schedule_export_data
    from ..heli.schedule.folder import is_schedule_folder, load_schedule

    if args.format not in FORMATS:
        raise CliUsageError(f"--format: unknown format {args.format!r}; formats are {', '.join(FORMATS)}")
    if args.precision not in ("double", "float"):
        raise CliUsageError(f"--precision: must be 'double' or 'float', got {args.precision!r}")
    rate = None if args.rate is None else parse_float("--rate", args.rate)
    if rate is not None and rate <= 0:
        raise CliUsageError(f"--rate: must be a positive rate in Hz, got {args.rate!r}")
    design_folder(args.design)
    schedule = is_schedule_folder(args.design)
    if args.format in ("json", "mat", "octave"):
        body = schedule_export_data(load_schedule(args.design)) if schedule else load_design(args.design).export_data()
        with tempfile.TemporaryDirectory() as tmp:
            write_export(body, tmp)
            names = {"json": ["export.json"], "mat": ["export.mat"], "octave": ["export.mat"]}[args.format]
            out: dict[str, str | bytes] = {n: (Path(tmp) / n).read_bytes() for n in names}
        if args.format == "octave":
            out["load_helirobust_design.m"] = OCTAVE_LOADER.read_text(encoding="utf-8")
        return out
    code = folder_code(args.design, rate_hz=rate, stabilizer=not args.no_stabilizer)
    what = f"{code.schedule.npts}-point scheduled controller" if code.schedule is not None else "controller"
    print(f"{what} of {code.design!r}: {code.nx} states at {1 / code.dt:g} Hz, {code.realization.form} "
          f"realization, cond(T) = {code.realization.condition:.3g}")
    for b in code.blocks:
        print(f"  {b.name}: {b.states[1] - b.states[0]} states, {b.form}, cond(T) = {b.condition:.3g}")
    if args.format == "c":
        return dict(render_c(code, precision=args.precision))
    return {"helirobust_controller.py": render_python(code)}


def _cmd_export(args) -> int:
    from ..errors import InputError
    from ..fileio import atomic_write_bytes, new_sibling_folder, swap_in_folder

    files = _files(args)
    out = output_folder(args.out)
    try:
        tmp = new_sibling_folder(out)
    except OSError as exc:
        raise InputError("--out", f"cannot write next to {out}: {exc.strerror or exc}") from None
    try:
        if out.is_dir():  # keep what else is there; the exported names are replaced
            for entry in out.iterdir():
                if entry.name not in files:
                    (shutil.copytree if entry.is_dir() else shutil.copy2)(entry, tmp / entry.name)
        for name, data in files.items():
            atomic_write_bytes(tmp / name, data.encode("utf-8") if isinstance(data, str) else data)
        swap_in_folder(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    for name in files:
        print(f"wrote {out / name}")
    return 0
