"""Every numeric flag of every command has a range, checked while the command line is parsed (issue 18).

The test walks the parser (``helirobust.cli._common.numeric_flags``) and gives each numeric flag values below
and above its range, NaN, +-inf and, for whole-number flags, a fraction: each must exit with status 2 and one
line naming the flag, with no traceback and no file written.
"""

from __future__ import annotations

import math

import pytest

from helirobust.cli import build_parser, main
from helirobust.cli._common import DIRECTION_NAMES, Range, numeric_flags

from cli_helpers import assert_one_line_error

FLAGS = numeric_flags(build_parser())

# The numeric flags the commands have (a new numeric flag added without a range would be missing here).
EXPECTED = {
    "trim": {"--speed", "--direction", "--climb", "--mass"},
    "linearize": {"--speed", "--direction", "--climb", "--mass"},
    "uncertainty": {"--speed", "--direction", "--climb", "--mass-range", "--grid"},
    "simulate": {"--deltas", "--delta-limit", "--samples", "--mass-range", "--seed", "--rate", "--sensor-delay"},
    "analyze": {"--seed", "--mass-range"},
    "criteria": {"--masses", "--sensor-delay"},
    "report": {"--seed", "--figure-width"},
    "reproduce": {"--seed", "--figure-width"},
    "campaign run": {"--workers"},
    "studio": {"--port"},
    "export": {"--rate"},
}


def test_every_numeric_flag_has_a_range():
    assert {cmd: set(flags) for cmd, flags in FLAGS.items()} == EXPECTED


def _bad_values(rng: Range) -> list[str]:
    vals = ["nan", "inf", "-inf"]
    if rng.lo is not None:
        vals.append(f"{rng.lo:g}" if rng.lo_open else f"{rng.lo - 1:g}")
    if rng.hi is not None:
        vals.append(f"{rng.hi:g}" if rng.hi_open else f"{rng.hi * 2 + 1:g}")
    if rng.integer:
        vals.append("1.5")
    if rng.many:
        ok = f"{rng.lo if rng.lo is not None else 0:g}" if not rng.lo_open else f"{(rng.lo + rng.hi) / 2:g}"
        vals += [f"{ok},nan", f"{ok},"[:-1] + ",abc"]
    return vals


CASES = [(cmd, flag, value) for cmd, flags in sorted(FLAGS.items()) for flag, rng in sorted(flags.items())
         for value in _bad_values(rng)]


@pytest.mark.parametrize("command,flag,value", CASES, ids=[f"{c}{f}={v}" for c, f, v in CASES])
def test_out_of_range_nan_and_inf_are_refused_before_any_work(capsys, tmp_path, monkeypatch, command, flag, value):
    monkeypatch.chdir(tmp_path)
    code = main([*command.split(), f"{flag}={value}"])
    out = capsys.readouterr()
    assert_one_line_error(code, out.out, out.err, flag)
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("rng,inside", [
    (Range(0.0, 150.0), ["0", "150", "75.5"]),
    (Range(0.0, 1.0, lo_open=True, hi_open=True), ["1e-9", "0.999"]),
    (Range(3, 101, integer=True), ["3", "101"]),
    (Range(0, None, integer=True), ["0", "1180591620717411303424"]),
    (Range(0.1, 10.0, many=True), ["1,0.8,1.2", "0.1"]),
])
def test_values_inside_the_range_pass(rng, inside):
    for text in inside:
        value = rng.check("--x", text)
        parts = value if rng.many else [value]
        assert all(math.isfinite(v) for v in parts)


def test_direction_names_are_those_of_the_trim():
    from helirobust.heli.trim import _DIRECTIONS

    assert set(DIRECTION_NAMES) == set(_DIRECTIONS)


def test_range_message_names_flag_range_and_reason():
    with pytest.raises(Exception) as exc:
        Range(0.0, 150.0, unit="m/s", why="ground speed").check("--speed", "500")
    assert str(exc.value) == "--speed: must lie in [0, 150] m/s (ground speed), got 500"
