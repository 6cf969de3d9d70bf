"""The test suite's own layout: every fixture name means one thing, no test module imports another, and no test
of the default suite asserts on elapsed time.

Shared fixtures live in ``conftest.py`` and shared helpers in the ``*_helpers`` modules; a test module that
needs what another one builds takes the fixture or the helper, never the other test module.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def _fixtures(paths: list[Path]) -> dict[str, list[str]]:
    """Fixture name -> the files that define one of that name."""
    out: dict[str, list[str]] = defaultdict(list)
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.FunctionDef) and any("fixture" in ast.unparse(d) for d in node.decorator_list):
                out[node.name].append(path.name)
    return out


def _test_module_imports(paths: list[Path]) -> list[str]:
    """``"file: module"`` for each import of a ``test_*`` module."""
    bad = []
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            bad += [f"{path.name}: {n}" for n in names if n.split(".")[0].startswith("test_")]
    return bad


def test_each_fixture_name_is_defined_once():
    twice = {name: files for name, files in _fixtures(sorted(TESTS.glob("*.py"))).items() if len(files) > 1}
    assert not twice, f"fixture names defined more than once (one name, several meanings): {twice}"


def test_no_test_module_imports_another():
    bad = _test_module_imports(sorted(TESTS.glob("*.py")))
    assert not bad, f"test modules importing test modules (use conftest.py or a *_helpers module): {bad}"


def test_layout_checks_can_fail(tmp_path):
    """A fixture defined in two files and an import of a test module are both found."""
    (tmp_path / "test_a.py").write_text("import pytest\n@pytest.fixture\ndef hover():\n    return 1\n")
    (tmp_path / "test_b.py").write_text("import pytest\nfrom test_a import x\n@pytest.fixture(scope='module')\n"
                                        "def hover():\n    return 2\n")
    paths = sorted(tmp_path.glob("*.py"))
    assert _fixtures(paths)["hover"] == ["test_a.py", "test_b.py"]
    assert _test_module_imports(paths) == ["test_b.py: test_a"]


_CLOCKS = {"perf_counter", "monotonic", "time", "process_time", "perf_counter_ns", "monotonic_ns", "time_ns"}


def _is_clock(node: ast.AST) -> bool:
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in _CLOCKS
            and isinstance(node.func.value, ast.Name) and node.func.value.id == "time")


def _is_slow(decorators: list[ast.expr]) -> bool:
    return any("mark.slow" in ast.unparse(d) for d in decorators)


def _timing_assertions(paths: list[Path]) -> list[str]:
    """``"file:line test"`` for each assert on an elapsed time (a clock reading minus another, directly or through
    a name) in a test of the default suite (neither the test nor its module marked slow). A deadline that only
    stops a wait (``time.monotonic() < deadline``) is not one."""
    bad = []
    for path in paths:
        tree = ast.parse(path.read_text(), filename=str(path))
        if any(isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "pytestmark" for t in n.targets)
               and "slow" in ast.unparse(n.value) for n in tree.body):
            continue
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef) or not fn.name.startswith("test") or _is_slow(fn.decorator_list):
                continue

            def elapsed(node: ast.AST, names: set[str]) -> bool:
                return any(isinstance(b, ast.BinOp) and isinstance(b.op, ast.Sub)
                           and any(_is_clock(x) or isinstance(x, ast.Name) and x.id in names
                                   for x in (b.left, b.right))
                           for b in ast.walk(node))

            spans = {t.id for n in ast.walk(fn) if isinstance(n, ast.Assign) and elapsed(n.value, set())
                     for t in n.targets if isinstance(t, ast.Name)}
            for n in ast.walk(fn):
                if isinstance(n, ast.Assert) and (elapsed(n.test, set()) or any(
                        isinstance(x, ast.Name) and x.id in spans for x in ast.walk(n.test))):
                    bad.append(f"{path.name}:{n.lineno} {fn.name}")
    return bad


def test_no_timing_assertion_in_the_default_suite():
    bad = _timing_assertions(sorted(TESTS.glob("test_*.py")))
    assert not bad, f"timing assertions outside @pytest.mark.slow (machine-dependent): {bad}"


def test_timing_check_can_fail(tmp_path):
    """An elapsed-time assert is found directly and through a name; marked slow, or a deadline, it is not."""
    (tmp_path / "test_t.py").write_text(
        "import time\nimport pytest\n"
        "def test_a():\n    t0 = time.perf_counter()\n    assert time.perf_counter() - t0 < 1\n"
        "def test_b():\n    t0 = time.monotonic()\n    dt = time.monotonic() - t0\n    assert dt < 2\n"
        "@pytest.mark.slow\ndef test_c():\n    t0 = time.time()\n    assert time.time() - t0 < 1\n"
        "def test_d():\n    deadline = time.monotonic() + 60\n    assert time.monotonic() < deadline\n")
    assert _timing_assertions([tmp_path / "test_t.py"]) == ["test_t.py:5 test_a", "test_t.py:9 test_b"]
