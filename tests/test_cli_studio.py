"""``helirobust studio``: bad flags are one line and exit 2; the command serves the page and the API on
127.0.0.1 until it is stopped."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest

import helirobust
from helirobust.cli import main

from cli_helpers import assert_one_line_error, ctrl_c_reaches_the_child

pytest.importorskip("bokeh", reason="Bokeh is not installed (pip install 'helirobust[studio]')")


def _run(capsys, *args):
    code = main(["studio", "--no-browser", *args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("args, fragments", [
    (["--port", "70000"], ["--port", "[0, 65535]"]),
    (["--port", "x"], ["--port", "whole number"]),
    (["--design", "/nonexistent/folder"], ["--design", "not a design folder"]),
    (["--config", "no-such-design"], ["no-such-design"]),
    (["--config", "hover", "--design", "x"], ["not allowed with argument"]),
])
def test_bad_flags_are_one_line(capsys, args, fragments):
    assert_one_line_error(*_run(capsys, *args), *fragments)


def test_port_in_use_is_one_line(capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        code, out, err = _run(capsys, "--port", str(s.getsockname()[1]))
    assert_one_line_error(code, out, err, "--port", "in use")


def test_studio_serves_until_stopped(tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(helirobust.__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    # -X faulthandler: if the process hangs at shutdown, SIGABRT below prints every thread's stack to stderr
    command = [sys.executable, "-X", "faulthandler", "-m", "helirobust.cli", "studio", "--no-browser",
               "--config", "translation", "--out", str(tmp_path)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True, preexec_fn=ctrl_c_reaches_the_child)
    try:
        line = proc.stdout.readline()
        assert line.startswith("helirobust studio at http://127.0.0.1:"), line + proc.stderr.read()
        url = line.split()[3]
        with urllib.request.urlopen(url + "api/info", timeout=60) as r:
            assert "translation" in json.loads(r.read())["designs"]
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGABRT)  # dumps the stacks (faulthandler), then ends the process
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            pytest.fail("the studio did not stop within 30 s of Ctrl-C; its threads were at:\n" + proc.stderr.read())
    assert proc.returncode == 0, proc.stderr.read()
