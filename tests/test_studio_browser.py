"""The studio in a real browser: headless Chromium (the system's, never a downloaded one) driven by Playwright.

One page session, in order: the page loads from the local server alone (every request goes to 127.0.0.1);
a weight typed into its control changes gamma and the sigma(S) plot in one patch message, and the link in the
address bar follows;
a value out of range is refused by the control; switching to the S/T scheme (no weight on the controls)
shows the CLI's message for the failed assumption while the last good design stays on screen; undo brings the
design back; the saved TOML, run through ``helirobust design``, gives the page's gamma to 1e-6, and so does
the saved folder; an on-demand job shows progress and is cancelled; the signal-based scheme, chosen in the
page, has a control for its disturbance weight, whose change moves gamma, and its saved TOML gives that gamma
in ``helirobust design``; the screenshot is not blank.

The time from a changed weight to the updated page is printed, split as :mod:`helirobust.studio.round_trip`
splits it (the edit reaching the server, reading the design, the recompute, serializing the update, the
patch reaching the page, the browser's redraw; ``pytest -s`` shows it); it is never asserted. Set
``HELIROBUST_ARTIFACTS=DIR`` to keep the screenshot.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path
from urllib.parse import parse_qs, urlparse

import numpy as np
import pytest

import helirobust
from helirobust.heli.design import load_design_config, run_design
from helirobust.studio.session import Session

from browser_helpers import CHROMIUM, requires_chromium

pytestmark = pytest.mark.browser
sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed (pip install "
                                                            "'helirobust[test]')")
pytest.importorskip("bokeh", reason="Bokeh is not installed (pip install 'helirobust[studio]')")

from helirobust.studio.app import Services  # noqa: E402
from helirobust.studio.round_trip import EDIT_HOOK, PARTS, ROUND_TRIP_HOOK, split  # noqa: E402
from helirobust.studio.server import StudioServer  # noqa: E402

TIMEOUT_MS = 60_000


def _model(page, name: str, attr: str):
    return page.evaluate(f"() => {{ const m = Bokeh.documents[0].get_model_by_name({json.dumps(name)}); "
                         f"const v = m.{attr}; return ArrayBuffer.isView(v) ? Array.from(v) : v; }}")


def _wait_model(page, name: str, attr: str, js_condition: str, timeout=TIMEOUT_MS):
    page.wait_for_function(
        f"() => {{ const d = Bokeh.documents[0]; if (!d) return false; "
        f"const m = d.get_model_by_name({json.dumps(name)}); if (!m) return false; const v = m.{attr}; "
        f"return {js_condition}; }}", timeout=timeout)


def _save_toml(page, stem) -> None:
    """Save the page's design as ``stem.toml`` with the save box and button, and wait until the page says so."""
    page.locator(".hr-save_path input").fill(str(stem))
    page.locator(".hr-save_path input").press("Enter")
    page.locator(".hr-save_toml button").click()
    page.wait_for_function("(name) => Bokeh.documents[0].get_model_by_name('saved').text.includes(name)",
                           arg=f"{stem.name}.toml", timeout=TIMEOUT_MS)


def _print_round_trip(page, services, what: str) -> None:
    """Print where one round trip's time went (never asserted: timings depend on the machine's load)."""
    parts = split(page.evaluate("() => window._hrRoundTrip"), services.trace[-1])
    print(f"studio: {what}: {parts['total']:.0f} ms from the edit to the redrawn page (load average "
          f"{os.getloadavg()[0]:.1f}): " + ", ".join(f"{name} {parts[name]:.0f} ms" for name, _, _ in PARTS
                                                     if name != "total"))


def _cli_design(toml: Path, out: Path) -> dict:
    """design.json of ``helirobust design --config TOML`` run as a separate process on this source tree."""
    env = dict(os.environ)
    src = str(Path(helirobust.__file__).resolve().parents[1])
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    res = subprocess.run([sys.executable, "-m", "helirobust.cli", "design", "--config", str(toml), "--out", str(out),
                          "--json"], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def _cli_gamma(toml: Path, out: Path) -> float:
    return float(_cli_design(toml, out)["gamma"])


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    out = tmp_path_factory.mktemp("studio")
    services = Services(start=lambda: Session.open("hover"), out_dir=out)
    server = StudioServer(services).start_in_thread()
    yield server, out
    server.stop()


def _held_at_first_step(build, cancel_clicked: threading.Event):
    """A job builder whose job stays at its first step until Cancel has been clicked (or 60 s pass).

    The mu job on a quiet machine can end within a second, before the test's Cancel click reaches the
    server; held like this, the click always finds it running, so the page's cancel path is what is tested.
    The held job reports once and then waits quietly (progress reports while it waits would re-render the
    page many times a second, and a loaded machine then keeps the Cancel button from becoming clickable).
    """
    def builder(ev, scenario):
        job = build(ev, scenario)

        def run(report):
            report(0.0, "waiting for the test's Cancel")
            cancel_clicked.wait(60.0)
            return job(report)  # its first report raises Cancelled once the click has arrived
        return run
    return builder


@requires_chromium
def test_studio_in_chromium(studio, tmp_path, monkeypatch):
    from helirobust.studio import jobs as studio_jobs

    cancel_clicked = threading.Event()
    label, build = studio_jobs.JOBS["mu"]
    monkeypatch.setitem(studio_jobs.JOBS, "mu", (label, _held_at_first_step(build, cancel_clicked)))
    job_cancel = studio_jobs.Job.cancel
    monkeypatch.setattr(studio_jobs.Job, "cancel", lambda self: (job_cancel(self), cancel_clicked.set())[0])
    server, out = studio
    port = urlparse(server.url).port
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page(viewport={"width": 1700, "height": 1250})
            requests, errors = [], []
            page.on("request", lambda r: requests.append(r.url))
            page.on("pageerror", lambda e: errors.append(str(e)))
            received = []  # the text frames the page receives over the websocket
            page.on("websocket", lambda ws: ws.on("framereceived",
                                                  lambda f: received.append(f) if isinstance(f, str) else None))
            t0 = time.perf_counter()
            page.goto(server.url)
            _wait_model(page, "numbers", "tags", "v.length > 0")
            print(f"\nstudio: first page with the hover design in {time.perf_counter() - t0:.1f} s")

            # 1. everything comes from the local server
            hosts = {urlparse(u).netloc for u in requests if not u.startswith(("data:", "blob:"))}
            assert hosts == {f"127.0.0.1:{port}"}, f"requests left the local server: {sorted(hosts)}"

            # 2. a weight change updates gamma, the sigma plot and the link
            g0 = _model(page, "numbers", "tags")[0]
            s0 = _model(page, "src_sigma_S", "data.y")
            box = page.locator(".hr-param-S-w0 input")
            box.fill("4")
            page.evaluate(ROUND_TRIP_HOOK)
            box.evaluate(EDIT_HOOK)
            n_shown = len(server.services.trace)
            received.clear()
            box.press("Enter")
            _wait_model(page, "numbers", "tags", f"v.length > 0 && v[0] !== {g0!r}")
            page.wait_for_function("() => window._hrRoundTrip.painted !== undefined", timeout=TIMEOUT_MS)
            for _ in range(100):  # the server records its marks just after the patch is sent
                if len(server.services.trace) > n_shown:
                    break
                page.wait_for_timeout(10)
            _print_round_trip(page, server.services, "W1 w0 3 -> 4")
            # the update is one patch message: the plots' data with the new gamma and the status line
            with_data = [f for f in received if "ColumnDataChanged" in f]
            assert len(with_data) == 1, f"the update came in {len(with_data)} messages"
            assert "hr-gamma-value" in with_data[0] and '"tags"' in with_data[0]
            g1 = _model(page, "numbers", "tags")[0]
            s1 = _model(page, "src_sigma_S", "data.y")
            assert g1 != g0
            assert len(s1) == len(s0) and not np.allclose(s1, s0), "sigma(S) did not change"
            page.wait_for_function("() => window.location.search.includes('w.S.w0=4.0')", timeout=TIMEOUT_MS)
            assert parse_qs(urlparse(page.url).query)["w.S.w0"] == ["4.0"]

            # 3. a value out of range is refused by the control itself (w0 at most 1e4 rad/s)
            box.fill("1e9")
            box.press("Enter")
            page.wait_for_timeout(300)
            assert _model(page, "param_S_w0", "value") <= 1e4

            box.fill("4")
            box.press("Enter")
            _wait_model(page, "numbers", "tags", f"v[0] === {g1!r}")

            # 4. an assumption failure: the CLI's words, and the last good design still on screen
            page.locator(".hr-scheme select").select_option("S/T")
            page.wait_for_selector(".hr-error", timeout=TIMEOUT_MS)
            warning = _model(page, "warning", "text")
            assert "assumption A2: D12 full column rank fails" in warning, warning
            assert "The control signal needs a weight with nonzero high-frequency gain" in warning
            assert "last good design" in _model(page, "status", "text")
            assert _model(page, "numbers", "tags")[0] == g1
            assert _model(page, "src_sigma_S", "data.y") == s1

            # 5. undo returns to the good design
            page.locator(".hr-undo button").click()
            page.wait_for_selector(".hr-ok", timeout=TIMEOUT_MS)
            assert _model(page, "numbers", "tags")[0] == g1

            # 6. save: helirobust design on the saved TOML (and the saved folder) gives the page's gamma
            _save_toml(page, out / "hover-w0-4")
            page.wait_for_selector(".hr-saved-toml", timeout=TIMEOUT_MS)
            toml = out / "hover-w0-4.toml"
            assert toml.is_file()
            gamma_cli = _cli_gamma(toml, tmp_path / "cli")
            assert gamma_cli == pytest.approx(g1, rel=1e-6, abs=0)
            page.locator(".hr-save_folder button").click()
            page.wait_for_selector(".hr-saved-folder", timeout=TIMEOUT_MS)
            summary = json.loads((out / "hover-w0-4" / "design.json").read_text())
            assert summary["gamma"] == pytest.approx(g1, rel=1e-6, abs=0)
            assert run_design(load_design_config(out / "hover-w0-4" / "design.toml")).gamma == pytest.approx(
                g1, rel=1e-6, abs=0)

            # 7. an on-demand job shows its progress and can be cancelled
            page.locator(".hr-job_mu button").click()
            page.wait_for_function("() => /mu: running/.test("
                                   "Bokeh.documents[0].get_model_by_name('progress').text)", timeout=TIMEOUT_MS)
            page.locator(".hr-cancel button").click()  # the job is held at its first step until this arrives
            try:
                page.wait_for_function(
                    "() => { const t = Bokeh.documents[0].get_model_by_name('progress').text; "
                    "return /mu: (cancelled|done|failed)/.test(t); }", timeout=TIMEOUT_MS)
            except sync_api.TimeoutError:
                pytest.fail(f"the mu job did not end: {_model(page, 'progress', 'text')}")
            assert "mu: cancelled" in _model(page, "progress", "text")
            page.locator(".hr-job_family button").click()
            page.wait_for_function(
                "() => /family: (cancelled|done|failed)/.test("
                "Bokeh.documents[0].get_model_by_name('progress').text)", timeout=TIMEOUT_MS)
            assert "family: done" in _model(page, "progress", "text")
            assert len(_model(page, "src_job", "data.xs")) > 0

            # 8. the signal-based scheme: its disturbance weight has controls of its own; a change moves gamma, and
            #    the saved TOML gives that gamma in helirobust design
            g_mixed = _model(page, "numbers", "tags")[0]
            page.locator(".hr-scheme select").select_option("signal-based")
            _wait_model(page, "numbers", "tags", f"v[0] !== {g_mixed!r}")
            page.wait_for_selector(".hr-ok", timeout=TIMEOUT_MS)
            assert "signal-based" in _model(page, "gamma", "text")
            g_sb = _model(page, "numbers", "tags")[0]
            wd = page.locator(".hr-param-disturbance-gain input")
            wd.fill("0.05")
            wd.press("Enter")
            _wait_model(page, "numbers", "tags", f"v[0] !== {g_sb!r}")
            g_wd = _model(page, "numbers", "tags")[0]
            page.wait_for_function("() => window.location.search.includes('w.disturbance.gain=0.05')",
                                   timeout=TIMEOUT_MS)
            _save_toml(page, out / "hover-signal")
            saved = load_design_config(out / "hover-signal.toml")
            assert saved.scheme == "signal-based" and saved.raw["weights"]["disturbance"]["gain"] == 0.05
            assert _cli_gamma(out / "hover-signal.toml", tmp_path / "cli-signal") == pytest.approx(g_wd, rel=1e-6,
                                                                                                  abs=0)

            # 9. a screenshot that is not blank
            shot = tmp_path / "studio.png"
            page.screenshot(path=str(shot), full_page=True)
            from matplotlib.image import imread
            pixels = imread(shot)
            assert float(pixels[..., :3].std()) > 0.05, "the screenshot is blank"
            keep = os.environ.get("HELIROBUST_ARTIFACTS")
            if keep:
                Path(keep).mkdir(parents=True, exist_ok=True)
                shutil.copy(shot, Path(keep) / "studio-screenshot.png")
            assert not errors, f"page errors: {errors}"
        finally:
            browser.close()


@requires_chromium
def test_loop_shaping_in_chromium(studio, tmp_path):
    """The loop-shaping scheme chosen in the page: its precompensator W1 has controls of its own; a change of its
    crossover moves gamma, the stability margin epsilon and the sigma plots; the saved TOML, run through
    ``helirobust design``, gives the page's gamma and gamma_opt to 1e-6 (so its epsilon_max = 1/gamma_opt and
    its epsilon, the verified 1/||Fl(P, K)||)."""
    server, out = studio
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page(viewport={"width": 1700, "height": 1250})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(server.url)
            _wait_model(page, "numbers", "tags", "v.length > 0")
            g_mixed = _model(page, "numbers", "tags")[0]
            page.locator(".hr-scheme select").select_option("loop-shaping")
            _wait_model(page, "numbers", "tags", f"v.length === 4 && v[0] !== {g_mixed!r}")
            page.wait_for_selector(".hr-ok", timeout=TIMEOUT_MS)
            assert "loop-shaping" in _model(page, "gamma", "text") and "epsilon_max" in _model(page, "gamma", "text")
            g0, gopt0, eps_max0, eps0 = _model(page, "numbers", "tags")
            # epsilon_max = 1/gamma_opt, and the controller at gamma_rel x gamma_opt keeps epsilon >= 1/gamma
            assert eps_max0 == pytest.approx(1 / gopt0, rel=1e-9) and eps0 >= (1 - 1e-6) / g0
            s0 = _model(page, "src_sigma_S", "data.y")
            assert _model(page, "src_bound_S", "data.y") == []  # the shaping weights bound no closed-loop map

            page.evaluate(ROUND_TRIP_HOOK)
            box = page.locator(".hr-param-pre-w0 input")
            box.evaluate(EDIT_HOOK)
            n_shown = len(server.services.trace)
            box.fill("3")
            box.press("Enter")
            _wait_model(page, "numbers", "tags", f"v[0] !== {g0!r}")
            page.wait_for_function("() => window._hrRoundTrip.painted !== undefined", timeout=TIMEOUT_MS)
            for _ in range(100):
                if len(server.services.trace) > n_shown:
                    break
                page.wait_for_timeout(10)
            _print_round_trip(page, server.services, "loop-shaping W1 w0 2 -> 3")
            g1, gopt1, eps_max1, eps1 = _model(page, "numbers", "tags")
            assert eps1 != eps0 and eps_max1 != eps_max0
            assert eps_max1 == pytest.approx(1 / gopt1, rel=1e-9) and eps1 >= (1 - 1e-6) / g1
            s1 = _model(page, "src_sigma_S", "data.y")
            assert len(s1) == len(s0) and not np.allclose(s1, s0), "sigma(S) did not change"
            page.wait_for_function("() => window.location.search.includes('w.pre.w0=3.0')", timeout=TIMEOUT_MS)

            _save_toml(page, out / "hover-loop-shaping")
            saved = load_design_config(out / "hover-loop-shaping.toml")
            assert saved.scheme == "loop-shaping" and saved.raw["weights"]["pre"]["w0"] == 3.0
            cli = _cli_design(out / "hover-loop-shaping.toml", tmp_path / "cli-loop-shaping")
            assert float(cli["gamma"]) == pytest.approx(g1, rel=1e-6, abs=0)
            assert float(cli["gamma_opt"]) == pytest.approx(gopt1, rel=1e-6, abs=0)
            assert not errors, f"page errors: {errors}"
        finally:
            browser.close()
