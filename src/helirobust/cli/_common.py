"""What the CLI command modules share: the usage error, JSON on stdout, flag parsers, the design and output
folder arguments, numbers for a terminal."""

from __future__ import annotations

import errno
import math
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..errors import HelirobustError, InputError
from ..fileio import dumps_json

__all__ = ["CliUsageError", "Range", "SPEED", "CLIMB", "DIRECTION", "MASS", "SEED", "MASS_RANGE", "DIRECTION_NAMES",
           "add_numeric", "emit_json", "fmt", "parse_float", "parse_float_list",
           "parse_seed", "numeric_flags", "parse_figure_width", "add_figure_width",
           "FIGURE_WIDTH", "stage_printer", "add_design_folder", "design_folder", "output_folder", "add_seed"]


class CliUsageError(HelirobustError):
    """A flag or argument given on the command line is invalid."""


def emit_json(obj: Any) -> None:
    """Print ``obj`` as exactly one JSON object on stdout."""
    sys.stdout.write(dumps_json(obj) + "\n")


def fmt(x: float | None, spec: str = ".4g") -> str:
    """``x`` formatted with ``spec`` for a summary line, ``"n/a"`` where it is missing (None or NaN)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return format(x, spec)


def parse_float(flag: str, text: str) -> float:
    """Parse a finite float given for ``flag``; raise :class:`CliUsageError` naming the flag otherwise."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise CliUsageError(f"{flag}: expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise CliUsageError(f"{flag}: must be finite, got {text!r}")
    return value


def parse_float_list(flag: str, text: str) -> list[float]:
    """Parse a comma-separated list of finite floats (e.g. ``-1,0,1``)."""
    parts = [p for p in text.split(",") if p.strip()]
    if not parts:
        raise CliUsageError(f"{flag}: expected a comma-separated list of numbers, got {text!r}")
    return [parse_float(flag, p.strip()) for p in parts]


def parse_seed(text: str, flag: str = "--seed") -> int:
    """Parse a non-negative integer seed; raise :class:`CliUsageError` naming the flag otherwise."""
    try:
        seed = int(text)
    except (TypeError, ValueError):
        raise CliUsageError(f"{flag}: expected a non-negative integer, got {text!r}") from None
    if seed < 0:
        raise CliUsageError(f"{flag}: expected a non-negative integer, got {text!r}")
    return seed


@dataclass(frozen=True)
class Range:
    """The values a numeric flag accepts: an interval (either end open, closed or absent), whole numbers only
    when ``integer``, one value or a comma-separated list of them when ``many``.

    ``check`` parses a flag's text and raises :class:`CliUsageError` naming the flag and the range; the command
    line parser calls it before the command starts, so a refused flag does no work and writes nothing.
    """

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    many: bool = False
    unit: str = ""
    why: str = ""

    def text(self) -> str:
        """The interval as written in messages and ``--help``: ``[0, 150] m/s``, ``(0, 1)``, ``>= 0``."""
        if self.lo is not None and self.hi is not None:
            iv = f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"
        elif self.lo is not None:
            iv = f"{'>' if self.lo_open else '>='} {self.lo:g}"
        elif self.hi is not None:
            iv = f"{'<' if self.hi_open else '<='} {self.hi:g}"
        else:
            iv = "any finite value"
        return f"{iv} {self.unit}".rstrip()

    def _one(self, flag: str, text: str):
        what = "a whole number" if self.integer else "a number"
        try:
            value = int(text) if self.integer else float(text)
        except (TypeError, ValueError):
            raise CliUsageError(f"{flag}: expected {what} in {self.text()}, got {text!r}") from None
        if not math.isfinite(value):
            raise CliUsageError(f"{flag}: must be finite, in {self.text()}, got {text!r}")
        below = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        above = self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi)
        if below or above:
            why = f" ({self.why})" if self.why else ""
            raise CliUsageError(f"{flag}: must lie in {self.text()}{why}, got {text.strip()}")
        return value

    def check(self, flag: str, text: str):
        """``text`` parsed (a list when ``many``), or :class:`CliUsageError` naming ``flag``."""
        if not self.many:
            return self._one(flag, text)
        parts = [p.strip() for p in str(text).split(",") if p.strip()]
        if not parts:
            raise CliUsageError(f"{flag}: expected a comma-separated list of numbers in {self.text()}, got {text!r}")
        return [self._one(flag, p) for p in parts]


#: Ranges of the flags several commands share. Flight condition: a hard ceiling for any small helicopter (the
#: airframe's own envelope, from its rotor tip speed, is checked before a trim is tried).
SPEED = Range(0.0, 150.0, unit="m/s", why="horizontal ground speed; the airframe's envelope is checked next")
CLIMB = Range(-30.0, 30.0, unit="m/s", why="climb rate, positive up")
DIRECTION = Range(-360.0, 360.0, unit="deg", why="degrees from the nose, 90 = right")
#: The direction names ``helirobust.heli.trim.parse_direction`` knows (kept here so parsing imports no model).
DIRECTION_NAMES = ("forward", "lateral", "right", "backward", "left")
MASS = Range(0.0, 1000.0, lo_open=True, unit="kg")
SEED = Range(0, None, integer=True)
#: The relative mass range r of m0 (1 + r delta): the mass stays positive for every |delta| <= 1.
MASS_RANGE = Range(0.0, 1.0, lo_open=True, hi_open=True, why="0.2 is +-20 percent")


def add_numeric(parser, flag: str, rng: Range, *, help: str, names: tuple[str, ...] = (), **kwargs):
    """``parser.add_argument(flag, ...)`` for a numeric flag checked against ``rng`` while the command line is
    parsed; the range is appended to the help and kept on the action (``action.numeric_range``), which is how
    :func:`numeric_flags` and the tests find every numeric flag. ``names`` are words accepted as they are
    (``--direction forward``)."""
    action = parser.add_argument(flag, type=_checker(flag, rng, names), help=f"{help}; {rng.text()}", **kwargs)
    action.numeric_range = rng
    return action


def _checker(flag: str, rng: Range, names: tuple[str, ...] = ()) -> Callable[[str], Any]:
    def convert(text):
        word = str(text).strip().lower()
        if word in names:
            return word
        if names and not re.fullmatch(r"[-+0-9.eE]+|[-+]?(nan|inf|infinity)", word):
            raise CliUsageError(f"{flag}: expected {', '.join(names)} or a number in {rng.text()}, got {text!r}")
        return rng.check(flag, text)

    convert.__name__ = flag.lstrip("-").replace("-", "_")
    return convert


def numeric_flags(parser) -> dict[str, dict[str, Range]]:
    """``command -> flag -> Range`` of every flag added with :func:`add_numeric` (``campaign run`` is one
    command), walking the sub-parsers of the ``helirobust`` parser."""
    out: dict[str, dict[str, Range]] = {}

    def walk(p, name):
        for action in p._actions:
            rng = getattr(action, "numeric_range", None)
            if rng is not None:
                out.setdefault(name, {})[action.option_strings[0]] = rng
            choices = getattr(action, "choices", None)
            for sub_name, sub in (choices.items() if isinstance(choices, dict) else ()):
                if hasattr(sub, "_actions"):
                    walk(sub, f"{name} {sub_name}".strip())

    walk(parser, "")
    return out

#: Figure widths (inches): 1 to 20, or a name of :data:`helirobust.plotting.FIGURE_WIDTHS`.
FIGURE_WIDTH = Range(1.0, 20.0, unit="in", why="3.5 is a journal column, 7.16 a full page")
FIGURE_WIDTH_NAMES = ("single", "double")


def add_figure_width(parser) -> None:
    """The ``--figure-width`` option, checked while parsing (:func:`add_numeric`); see :func:`parse_figure_width`."""
    add_numeric(parser, "--figure-width", FIGURE_WIDTH, names=FIGURE_WIDTH_NAMES, default=None, metavar="W",
                help="figure width in inches, or 'single' (3.5, a journal column) or 'double' (7.16, a full page); "
                     "fonts are sized for it (default 7)")


def parse_figure_width(value) -> float:
    """The ``--figure-width`` value (a checked number, a name, or None for the default) in inches."""
    from ..plotting import FIG_WIDTH_IN, FIGURE_WIDTHS

    if value is None:
        return FIG_WIDTH_IN
    return FIGURE_WIDTHS[value] if isinstance(value, str) else float(value)


class stage_printer:
    """Progress of a long command on stderr: ``say(what)`` starts a part; its line ``[elapsed s] what`` is
    printed once the part has run for ``delay_s`` (2 s), so that quick parts, and a part that fails at once with
    a one-line error, print nothing. ``say(None)`` or :meth:`close` ends the last part; with ``enabled=False``
    (``--quiet``) nothing is printed."""

    def __init__(self, file=None, delay_s: float = 2.0, enabled: bool = True):
        import time

        self._enabled = bool(enabled)
        self._clock = time.perf_counter
        self._t0 = self._clock()
        self._file = file
        self._delay = float(delay_s)
        self._timer = None

    def _print(self, what: str, started: float) -> None:
        print(f"  [{started - self._t0:6.1f} s] {what}", file=self._file or sys.stderr, flush=True)

    def __call__(self, what: str | None) -> None:
        import threading

        self.close()
        if what is None or not self._enabled:
            return
        self._timer = threading.Timer(self._delay, self._print, args=(what, self._clock()))
        self._timer.daemon = True
        self._timer.start()

    def close(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None


def add_design_folder(parser, *, required: bool = True) -> None:
    """The ``--design DIR`` argument of the commands that read a design folder (:func:`design_folder` checks it)."""
    parser.add_argument("--design", required=required, metavar="DIR",
                        help="design folder (written by 'helirobust design')")


def design_folder(text: str, flag: str = "--design") -> Path:
    """The design folder ``text`` as a path; :class:`InputError` naming ``flag`` when there is no such folder."""
    path = Path(text)
    if not path.is_dir():
        what = "is not a folder" if path.exists() else "no such design folder"
        raise InputError(flag, f"{what}: {text} (write one with 'helirobust design --config FILE --out DIR')")
    return path


def output_folder(text: str, flag: str = "--out") -> Path:
    """The output folder ``text`` as a path, checked before any work: it is a folder or can be made one.

    The nearest existing folder on the path must take a new entry: a probe folder is made there and removed
    at once, so a path on a read-only or virtual file system (``/proc``, ``/sys``), in a folder without write
    permission, or below a file is refused with what is wrong with it, not with the error of the first write
    after minutes of computation.

    Raises
    ------
    InputError
        Naming ``flag`` and the cause.
    """
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise InputError(flag, f"{path} exists and is not a folder")
    base = path.absolute()
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise InputError(flag, f"{path} cannot be made: {base} is a file, not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".helirobust-probe-", dir=base))
    except OSError as exc:
        raise InputError(flag, f"{path} cannot be written: {_write_refusal(base, exc)}") from None
    return path


def _write_refusal(folder: Path, exc: OSError) -> str:
    """Why ``folder`` takes no new entry, from the error of an attempt to make one."""
    if exc.errno == errno.EROFS:
        return f"{folder} is on a read-only file system"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return f"no permission to write in {folder}"
    if exc.errno == errno.ENOENT:   # the folder exists, yet refuses an entry: procfs, sysfs and the like
        return f"{folder} takes no new files or folders (a virtual file system, as /proc and /sys are)"
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"no space left in {folder}"
    return f"{folder} refuses a new entry ({exc.strerror or exc})"


def add_seed(parser, what: str, *, default: str = "0", note: str = "") -> None:
    """The ``--seed N`` argument (a non-negative integer, :data:`SEED`) of the commands with random draws: the
    seed of ``what``."""
    add_numeric(parser, "--seed", SEED, default=default, metavar="N",
                help=f"seed of {what} (default {default}){note}")
