"""Shared checks for the CLI tests (imported as a plain module: tests/ is on sys.path under pytest)."""

from __future__ import annotations


def assert_one_line_error(code, out, err, *fragments):
    """A CLI failure: exit status 2, nothing on stdout, one ``helirobust: error:`` line, no traceback,
    and each fragment in that line."""
    assert code == 2, (code, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("helirobust: error: "), err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], lines[0]


def ctrl_c_reaches_the_child() -> None:
    """``preexec_fn`` of a child that a test stops with Ctrl-C (SIGINT): SIGINT back to its default action.

    A process started with SIGINT ignored (for example a test run started in the background by a shell without
    job control) passes the ignored SIGINT on to its children, and Python installs its KeyboardInterrupt
    handler only where SIGINT is not ignored: the child would then never see the test's Ctrl-C.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
