"""The studio's round trip measured in a real browser: from a weight's changed control to the redrawn page.

``python -m helirobust.studio.round_trip [--changes N] [--control slider|box] [--trace FILE]`` starts the
studio on the hover preset (on a thread of this process), opens it in headless Chromium (the system's, as the
browser test uses it; driven by Playwright, the ``test`` extra) and changes W1's crossover ``w0`` N times,
waiting after each change until the page is redrawn. It prints each change's time split into its parts and
the median and 90th percentile of each part, with the load average before and after.

Clock marks (epoch ms; browser and server are on the same machine, so one clock):

* ``edit``: the control changed in the page (the slider's value set, as a drag step sets it; or Enter pressed
  in the number box);
* ``request``: the server's callback for the edit ran (the edit reached the server and was applied to the
  session);
* ``submitted``: the design read and validated, handed to the worker thread;
* ``started``, ``ended``: the recompute on the worker thread (:func:`helirobust.studio.compute.evaluate`);
* ``finished``: the result back on the server's event loop;
* ``pushed``: the page's models updated and their changes serialized into the patch message;
* ``applied``: the update's last change in the page's document (the tags of the model ``numbers``, gamma
  and gamma_opt: the page has every plot's new data);
* ``painted``: two animation frames later, when every plot changed by the patch has been drawn again.

The parts printed are edit -> request ("edit in"), request -> submitted ("read"), submitted -> started
("queue"), started -> ended ("recompute"), ended -> finished ("hand-off"), finished -> pushed
("serialize"), pushed -> applied ("patch"), applied -> painted ("redraw"), and edit -> painted ("total").
The browser test (tests/test_studio_browser.py) uses the same hooks once per run; this module is for timing
over many changes. Timings depend on the machine's load: report them with it; never assert them.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from ..fileio import write_json

__all__ = ["ROUND_TRIP_HOOK", "EDIT_HOOK", "PARTS", "find_chromium", "split", "summarize", "measure", "main"]

#: Browser-side marks: ``applied`` when the tags of ``numbers`` change (the last change of an update, so the page
#: has all of it), ``painted`` two animation frames later. ``window._hrMark()`` sets ``edit``.
ROUND_TRIP_HOOK = """() => { window._hrRoundTrip = {}; const s = Bokeh.documents[0].get_model_by_name('numbers');
  const now = () => performance.timeOrigin + performance.now();
  window._hrMark = () => { window._hrRoundTrip = {edit: now()}; };
  s.connect(s.properties.tags.change, () => { const r = window._hrRoundTrip; r.applied = now();
    requestAnimationFrame(() => requestAnimationFrame(() => { r.painted = now(); })); }); }"""
#: Sets ``edit`` when Enter is pressed in a number box (installed on the box's input element).
EDIT_HOOK = ("el => el.addEventListener('keydown', (e) => { if (e.key === 'Enter') { window._hrMark(); } }, "
             "{capture: true})")
#: A slider change as a drag step makes it: the slider model's value set in the page (synced to the server).
_SLIDE = """([name, v]) => { const s = Bokeh.documents[0].get_model_by_name(name); window._hrMark(); s.value = v; }"""

#: (name, from mark, to mark) of each printed part.
PARTS = (("edit in", "edit", "request"), ("read", "request", "submitted"), ("queue", "submitted", "started"),
         ("recompute", "started", "ended"), ("hand-off", "ended", "finished"), ("serialize", "finished", "pushed"),
         ("patch", "pushed", "applied"), ("redraw", "applied", "painted"), ("total", "edit", "painted"))


def find_chromium() -> str | None:
    """The system's Chromium (``$CHROMIUM``, else ``chromium`` or ``chromium-browser`` on the path)."""
    found = os.environ.get("CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    return found if found and os.access(found, os.X_OK) else None


def split(browser_marks: dict, server_marks: dict) -> dict:
    """The parts (ms) of one round trip from the browser's marks (epoch ms) and the server's (epoch s)."""
    marks = {k: 1000.0 * v for k, v in server_marks.items()} | dict(browser_marks)
    return {name: marks[b] - marks[a] for name, a, b in PARTS}


def summarize(rows: Sequence[dict]) -> dict:
    """Median and 90th percentile (linear interpolation between samples) of each part, in ms."""
    return {name: {"median": float(np.median([r[name] for r in rows])),
                   "p90": float(np.percentile([r[name] for r in rows], 90))} for name, _, _ in PARTS}


def _values(n: int) -> list[float]:
    """``n`` crossovers (rad/s) around the hover preset's 3, each different from the one before."""
    return [round(3.0 * 10.0 ** (0.1 * math.sin(1.7 * k + 0.5)), 3) for k in range(1, n + 1)]


def measure(changes: int = 12, control: str = "slider", trace: Path | None = None, wait_s: float = 0.3,
            config: str = "hover") -> dict:
    """Open the studio in headless Chromium and time ``changes`` weight changes (see the module docstring).

    Parameters
    ----------
    changes : int
        Number of changes of W1's ``w0`` (each waited for before the next).
    control : {"slider", "box"}
        The slider's value set (a drag step) or a number typed into the box and Enter.
    trace : Path, optional
        Write a Chrome performance trace (open it in chrome://tracing or Perfetto) of the changes there.
    wait_s : float
        Pause between changes (s), so one change's leftovers (garbage collection, the link update) do not
        fall into the next.
    config : str
        The design preset the page opens on.

    Returns
    -------
    dict
        ``rows`` (one split per change, ms), ``summary`` (median and p90 per part), ``load`` (the 1-minute
        load average before and after), ``control``, ``changes``.
    """
    from playwright.sync_api import sync_playwright

    from .app import Services
    from .server import StudioServer
    from .session import Session

    chromium = find_chromium()
    if chromium is None:
        raise RuntimeError("no Chromium found: install the system's (scripts/ensure-browser) or set CHROMIUM")
    services = Services(start=lambda: Session.open(config), out_dir=Path.cwd() / "studio-designs")
    server = StudioServer(services).start_in_thread()
    rows = []
    load_before = os.getloadavg()[0]
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
            try:
                page = browser.new_page(viewport={"width": 1700, "height": 1250})
                page.goto(server.url)
                page.wait_for_function("() => { const d = Bokeh.documents[0]; const m = d && "
                                       "d.get_model_by_name('numbers'); return m && m.tags.length > 0; }",
                                       timeout=120_000)
                page.wait_for_timeout(1000)
                page.evaluate(ROUND_TRIP_HOOK)
                box = page.locator(".hr-param-S-w0 input")
                box.evaluate(EDIT_HOOK)
                if trace is not None:
                    browser.start_tracing(page=page, path=str(trace), screenshots=False)
                for value in _values(changes):
                    n_before = len(services.trace)
                    g0 = page.evaluate("() => Bokeh.documents[0].get_model_by_name('numbers').tags[0]")
                    if control == "slider":
                        page.evaluate(_SLIDE, ["slider_S_w0", math.log10(value)])
                    else:
                        box.fill(repr(value))
                        box.press("Enter")
                    page.wait_for_function(
                        f"() => window._hrRoundTrip.painted !== undefined && Bokeh.documents[0]"
                        f".get_model_by_name('numbers').tags[0] !== {g0!r}", timeout=60_000, polling=50)
                    browser_marks = page.evaluate("() => window._hrRoundTrip")
                    for _ in range(100):  # the server records its marks just after the patch is sent
                        if len(services.trace) > n_before:
                            break
                        page.wait_for_timeout(10)
                    rows.append(split(browser_marks, services.trace[-1]))
                    page.wait_for_timeout(int(1000 * wait_s))
                if trace is not None:
                    browser.stop_tracing()
            finally:
                browser.close()
    finally:
        server.stop()
    return {"control": control, "changes": changes, "rows": rows, "summary": summarize(rows),
            "load": [load_before, os.getloadavg()[0]]}


def _print(result: dict) -> None:
    names = [name for name, _, _ in PARTS]
    print(f"studio round trip, {result['changes']} changes of W1's w0 by the {result['control']} "
          f"(ms; load average {result['load'][0]:.2f} before, {result['load'][1]:.2f} after)")
    print(" ".join(f"{n:>10}" for n in names))
    for r in result["rows"]:
        print(" ".join(f"{r[n]:10.0f}" for n in names))
    for stat in ("median", "p90"):
        print(" ".join(f"{result['summary'][n][stat]:10.0f}" for n in names) + f"   {stat}")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m helirobust.studio.round_trip", description=__doc__.split("\n\n")[0])
    p.add_argument("--changes", type=int, default=12, help="number of weight changes (default 12)")
    p.add_argument("--control", choices=("slider", "box"), default="slider",
                   help="change the slider (default) or type into the number box")
    p.add_argument("--trace", type=Path, help="write a Chrome performance trace of the changes to this file")
    p.add_argument("--json", type=Path, help="also write the rows and the summary to this JSON file")
    args = p.parse_args(argv)
    if args.changes < 1:
        print("--changes: must be at least 1", file=sys.stderr)
        return 2
    try:
        result = measure(args.changes, args.control, args.trace)
    except (ImportError, RuntimeError) as exc:
        print(f"round trip not measured: {exc}", file=sys.stderr)
        return 2
    _print(result)
    if args.json is not None:
        write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
