"""Architecture checks: data flows one way (docs/architecture.md).

Parses every module's imports and fails on an import of a later layer, on the generic robust layer
importing the helicopter layer, on matplotlib imported anywhere but the plotting module, and on any import
cycle among the modules (inside a package too, where the ranks cannot see one).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "helirobust"

# Rank of each module (longest matching dotted prefix wins). A module may import modules of equal or
# lower rank only. Keep in step with docs/architecture.md.
RANKS = {
    "helirobust": 0,
    "helirobust.errors": 0,
    "helirobust.fileio": 0,
    "helirobust._lazy": 0,
    "helirobust.config": 0,
    "helirobust.robust.structure": 0,
    "helirobust.robust._ss": 0,
    "helirobust.robust.exit_status": 0,
    "helirobust.robust.named_signals": 0,
    "helirobust.robust.discretize": 1,
    "helirobust.robust.realization": 1,
    "helirobust.robust.parameter_interval": 0,
    "helirobust.heli.signals": 0,
    "helirobust.robust.freqresp": 1,
    "helirobust.robust.norms": 1,
    "helirobust.robust.w_plane": 2,
    "helirobust.heli.airframe": 1,
    "helirobust.heli.model": 2,
    "helirobust.heli.trim": 3,
    "helirobust.heli.linearize": 4,
    "helirobust.heli.subsystems": 4,
    "helirobust.robust.lft": 5,
    "helirobust.robust.uncertain": 5,
    "helirobust.robust.affine": 5,
    "helirobust.robust._raw": 5,
    "helirobust.heli.uncertain_parameters": 5,
    "helirobust.heli.parameter_sweep": 5,
    "helirobust.heli.parameter_uncertainty": 5,
    "helirobust.heli.uncertain_plant": 5,
    "helirobust.robust.weights": 6,
    "helirobust.robust.weight_forms": 6,
    "helirobust.robust.plant": 7,
    "helirobust.robust.mixsyn": 7,
    "helirobust.robust.signal_based": 7,
    "helirobust.robust.hinf": 8,
    "helirobust.robust.loopshaping": 8,
    "helirobust.robust.loopshaping_plant": 8,
    "helirobust.robust.conditions": 9,
    "helirobust.robust.problems": 9,
    # mu in its import order: the block layout; the bounds' pieces and the crossing; their assembly; the sweep;
    # the package. What is built on mu comes after it.
    "helirobust.robust.mu._layout": 9,
    "helirobust.robust.mu._lower": 9.1,
    "helirobust.robust.mu._upper": 9.1,
    "helirobust.robust.mu.crossing": 9.1,
    "helirobust.robust.mu.bounds": 9.2,
    "helirobust.robust.mu.sweep": 9.3,
    "helirobust.robust.mu": 9.4,
    "helirobust.robust.mu_margins": 9.5,
    "helirobust.robust.margins": 9.5,
    "helirobust.robust.pole_table": 9.5,
    "helirobust.robust.reduction": 9,
    "helirobust.robust.lqr": 9,
    "helirobust.robust.dscale": 9,
    "helirobust.robust.musyn": 9.5,
    "helirobust.robust.lsim": 10,
    "helirobust.heli.scenarios": 10,
    "helirobust.heli.design": 10.4,
    "helirobust.heli.flight": 10.7,
    "helirobust.heli.baselines": 10.5,
    "helirobust.heli.loop_model": 10.5,   # the linear loop of a design (closed_loop runs it)
    "helirobust.heli.closed_loop": 10.5,
    # Inside the layer-10 packages, ranks rise in import order: plant files before the design config, the
    # config before running a design, a run before the design folder; the flight kernel, results and controller
    # wiring before the baselines (which use the wiring and the design), the baselines before the flight's loop
    # set-up (which adds their heading-heave LQI), the set-up before the flight API.
    "helirobust.heli.design.plant_file": 10,
    "helirobust.heli.design.musyn_settings": 10,
    "helirobust.heli.design.config": 10.1,
    "helirobust.heli.design.run": 10.2,
    "helirobust.heli.design.exchange": 10.2,  # the self-describing export (export.json, export.mat) and its reader
    "helirobust.heli.design.controller_code": 10.2,  # what the C99 and Python code of a controller hold
    "helirobust.heli.design.code_render": 10.25,  # the C99 and Python text of it
    "helirobust.heli.design.folder": 10.3,
    "helirobust.heli.flight._kernel": 10,
    "helirobust.heli.flight.results": 10,
    "helirobust.heli.flight.controllers": 10,
    "helirobust.heli.flight.velocity_hold": 10,  # the attitude command, velocity hold law (the design file's too)
    "helirobust.heli.flight.scheduled": 10.1,  # the scheduled controller (its own wiring)
    "helirobust.heli.flight.loop_setup": 10.6,  # it wires in the baselines' heading-heave LQI
    "helirobust.heli.flight.linear_comparison": 10.1,
    "helirobust.heli.flight.api": 10.7,
    "helirobust.heli.flight.external": 10.8,  # an exported controller (compiled C through ctypes) flown
    "helirobust.heli.closed_loop_results": 10,
    "helirobust.robust.step_metrics": 11,
    "helirobust.robust.recovery": 11,
    "helirobust.heli.closed_loop_metrics": 11,
    "helirobust.heli.physical_intervals": 10.9,
    "helirobust.heli.robustness": 11,
    "helirobust.heli.mu_design": 11.2,
    "helirobust.heli.worst_case_flight": 11.5,
    "helirobust.heli.multi_parameter_robustness": 11.55,
    "helirobust.heli.flight.design_flight": 11,
    "helirobust.heli.schedule": 11,
    "helirobust.heli.folder_code": 11.7,  # the code of a design folder (with its stabilizer) or a schedule folder
    "helirobust.campaign": 11.6,  # the package: a lazy index of the names below
    # The campaign package, in import order: the shared words; the campaign's data model; the evaluator
    # interface (which checks a campaign against its evaluator) and the helicopter evaluator's options, checks
    # and flight metrics; reading a campaign file, the evaluators and the worker; the Parquet store; the engine
    # and the results.
    "helirobust.campaign.vocabulary": 11,
    "helirobust.campaign.flight_metrics": 11,
    "helirobust.campaign.helicopter_options": 11,
    "helirobust.campaign.spec": 11.1,
    "helirobust.campaign.helicopter_check": 11.1,
    "helirobust.campaign.evaluators": 11.2,
    "helirobust.campaign.parsing": 11.3,
    "helirobust.campaign.second_order_evaluator": 11.3,
    "helirobust.campaign.helicopter_evaluator": 11.3,
    "helirobust.campaign.worker": 11.3,
    "helirobust.campaign.store": 11.4,
    "helirobust.campaign.engine": 11.5,
    "helirobust.campaign.results": 11.5,
    "helirobust.heli.flight.criteria": 11,
    "helirobust.compat": 12,
    "helirobust.plotting": 12,
    "helirobust.report": 13,
    "helirobust.studio": 13,         # the design studio (evaluation, session, jobs, page, server)
    "helirobust.pipeline": 13.7,      # the study's former import path, a re-export of helirobust.study
    # The study package: ranks rise in import order inside it, so that, e.g., the generic runner (13.1) may
    # not import the stages (13.3), and the claims (13.4) need no report section (13.5).
    "helirobust.study": 13.7,
    "helirobust.study.paper": 13,
    "helirobust.study._format": 13,
    "helirobust.study.runner": 13.1,
    "helirobust.study.figures": 13.1,
    "helirobust.study.background": 13.2,
    "helirobust.study.context": 13.2,
    "helirobust.study.flight_designs": 13.5,
    "helirobust.study.mu_synthesis": 13.5,
    "helirobust.study.stages": 13.3,
    "helirobust.study.claims": 13.4,
    "helirobust.study.sections": 13.5,
    "helirobust.study.summary": 13.5,
    "helirobust.study.design_report": 13.6,
    "helirobust.study.run": 13.6,
    "helirobust.bench": 14,
    "helirobust.cli": 15,
    "helirobust.__main__": 15,
}


def _module_name(path: Path, src: Path = SRC) -> str:
    rel = path.relative_to(src.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _rank(mod: str) -> int | None:
    best, best_len = None, -1
    for prefix, rank in RANKS.items():
        if (mod == prefix or mod.startswith(prefix + ".")) and len(prefix) > best_len:
            best, best_len = rank, len(prefix)
    return best


def _imports(path: Path, modname: str) -> list[tuple[str, int]]:
    """``(target, line)`` of every import in the file -- at module level, in functions and under
    ``TYPE_CHECKING`` alike -- with relative imports resolved. ``from a.b import c`` gives ``a.b.c``, which is
    a module or a name defined in ``a.b``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = modname.split(".")
                base = base if is_pkg else base[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out += [(f"{target}.{a.name}", node.lineno) for a in node.names]
    return out


MODULES = sorted(SRC.rglob("*.py"))


def test_every_module_has_a_rank():
    missing = [_module_name(p) for p in MODULES if _rank(_module_name(p)) is None]
    assert not missing, f"modules without a layer rank in tests/test_layering.py: {missing}"


def _violations(path: Path, mod: str) -> list[str]:
    rank = _rank(mod)
    bad = []
    for target, line in _imports(path, mod):
        if target == "matplotlib" or target.startswith("matplotlib."):
            if not mod.startswith("helirobust.plotting"):
                bad.append(f"line {line}: only helirobust.plotting may import matplotlib ({target})")
            continue
        if not target.startswith("helirobust"):
            continue
        if mod.startswith("helirobust.robust") and not (
            target.startswith("helirobust.robust") or _rank(target) == 0 and not target.startswith("helirobust.heli")
        ):
            bad.append(f"line {line}: the generic layer imports {target}")
            continue
        trank = _rank(target)
        if trank is not None and rank is not None and trank > rank:
            bad.append(f"line {line}: {mod} (layer {rank}) imports later layer {target} ({trank})")
    return bad


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _module_name(p))
def test_imports_flow_one_way(path):
    bad = _violations(path, _module_name(path))
    assert not bad, "\n".join(bad)


def test_checker_catches_backward_imports(tmp_path):
    """The checker itself can fail: a model importing plotting, the generic layer importing the helicopter
    layer, and matplotlib outside plotting are each flagged; an import of an earlier layer is not."""
    fake = tmp_path / "m.py"
    fake.write_text("from helirobust.plotting import save_figure\nfrom .airframe import Airframe\n")
    bad = _violations(fake, "helirobust.heli.model")
    assert len(bad) == 1 and "helirobust.plotting" in bad[0]
    fake.write_text("from helirobust.heli.signals import INPUTS\nimport matplotlib.pyplot\n")
    bad = _violations(fake, "helirobust.robust.hinf")
    assert len(bad) == 2 and "generic layer" in bad[0] and "matplotlib" in bad[1]


def _import_graph(paths: list[Path], src: Path = SRC) -> dict[str, set[str]]:
    """Module -> the helirobust modules it imports. A name imported from a module counts as that module; a
    package's ``__init__`` is the package itself."""
    names = {_module_name(p, src) for p in paths}
    graph: dict[str, set[str]] = {}
    for p in paths:
        mod = _module_name(p, src)
        edges = set()
        for target, _ in _imports(p, mod):
            while target and target not in names:
                target = target.rpartition(".")[0]
            if target and target != mod:
                edges.add(target)
        graph[mod] = edges
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, 1972), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    """No set of modules imports each other round in a circle, counting imports inside functions and under
    TYPE_CHECKING too: a cycle means two modules are one idea, or a shared piece wants its own module."""
    cycles = _cycles(_import_graph(MODULES))
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_cycle_checker_finds_a_cycle_inside_a_package(tmp_path):
    """The cycle check can fail: a package whose submodule reads a name back from the package ``__init__``
    (which imports that submodule) is a cycle; two modules importing a third are not."""
    pkg = tmp_path / "helirobust" / "pkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .a import A\n")
    (pkg / "a.py").write_text("def A():\n    from . import B\n")
    (pkg / "b.py").write_text("from .a import A\n")
    (pkg / "c.py").write_text("from .a import A\nfrom helirobust.pkg import b\n")
    graph = _import_graph(sorted(pkg.rglob("*.py")), src=tmp_path / "helirobust")
    assert graph["helirobust.pkg.c"] == {"helirobust.pkg.a", "helirobust.pkg.b"}
    assert _cycles(graph) == [["helirobust.pkg", "helirobust.pkg.a"]]


# Words that tie text to the helicopter or to the reproduced paper; the generic layer's code, docstrings and
# messages use none of them (its sources are textbooks and papers named by author).
_APPLICATION_WORDS = re.compile(r"helicop|rotorcraft|x-?cell|gavrilets|airframe|\brotor|\bpaper\b|paper_|"
                                r"\bEq\. ?(29|3[0-9])\b(?! of)", re.IGNORECASE)


def _application_words(paths: list[Path], root: Path = SRC.parent) -> list[str]:
    return [f"{p.relative_to(root)}:{i}: {m.group(0)!r}" for p in paths
            for i, line in enumerate(p.read_text().splitlines(), 1) for m in _APPLICATION_WORDS.finditer(line)]


def test_generic_layer_text_names_no_application():
    """robust/ speaks generically: no helicopter, airframe or rotor, no 'the paper', no paper equation keys."""
    hits = _application_words(sorted((SRC / "robust").rglob("*.py")))
    assert not hits, "the generic layer names the application: " + "; ".join(hits)


def test_application_word_check_can_fail(tmp_path):
    """A docstring citing the paper's equation, a message naming the helicopter are found; a textbook equation
    (S&P Eq. 2.73) is not."""
    f = tmp_path / "x.py"
    f.write_text('"""Weights of the paper (Eq. 29)."""\nraise ValueError("the helicopter\'s mass")\n# S&P Eq. 2.73\n')
    found = [h.split(": ", 1)[1] for h in _application_words([f], tmp_path)]
    assert found == ["'paper'", "'Eq. 29'", "'helicop'"]


ARCHITECTURE = SRC.parents[1] / "docs" / "architecture.md"


def _undocumented(doc: str, src: Path = SRC) -> tuple[list[str], list[str]]:
    """Folders under ``src`` not in the module map as ``folder/``, and modules named there by no dotted suffix of
    their name (``closed_loop``, ``heli.signals``, ``plotting.py``, ``mu/`` ...)."""
    folders = [f"{d.relative_to(src)}/" for d in sorted(src.rglob("*"))
               if d.is_dir() and d.name != "__pycache__" and any(f.is_file() for f in d.iterdir())]
    missing_folders = [f for f in folders if f"`{f}`" not in doc]
    missing_modules = []
    for p in sorted(src.rglob("*.py")):
        parts = _module_name(p, src).split(".")[1:]
        if not parts:
            continue
        names = [".".join(parts[k:]) for k in range(len(parts))]
        if not any(f"`{n}`" in doc or f"`{n}.py`" in doc or f"`{n}/`" in doc for n in names):
            missing_modules.append(".".join(parts))
    return missing_folders, missing_modules


def test_architecture_doc_names_every_folder_and_module():
    """docs/architecture.md's module map says, for every folder that exists, what lives there, and names every
    module (the ranks above are the same table, enforced)."""
    folders, modules = _undocumented(ARCHITECTURE.read_text())
    assert not folders, f"folders missing from docs/architecture.md's module map: {folders}"
    assert not modules, f"modules docs/architecture.md does not name: {modules}"


def test_undocumented_check_can_fail(tmp_path):
    pkg = tmp_path / "helirobust" / "heli"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "trim.py").write_text("")
    (pkg / "new_idea.py").write_text("")
    doc = "| `heli/` | the helicopter: `trim` |"
    assert _undocumented(doc, tmp_path / "helirobust") == ([], ["heli.new_idea"])
    assert _undocumented("`trim` `new_idea`", tmp_path / "helirobust") == (["heli/"], ["heli"])


# Modules that stay whole over the size limit by design (docs/architecture.md; the architecture review): the
# figures and the HTML report.
_LONG_BY_DESIGN = {"helirobust.plotting", "helirobust.report"}
_LINE_LIMIT = 900


def _long_modules_without_one_idea(paths: list[Path], src: Path = SRC) -> list[str]:
    out = []
    for p in paths:
        text = p.read_text()
        mod = _module_name(p, src)
        if text.count("\n") <= _LINE_LIMIT or mod in _LONG_BY_DESIGN:
            continue
        doc = ast.get_docstring(ast.parse(text)) or ""
        if "one idea" not in " ".join(doc.split()).lower():
            out.append(f"{mod} ({text.count(chr(10))} lines)")
    return out


def test_long_modules_say_they_hold_one_idea():
    """A module over about 900 lines holds one idea and says so in its docstring (or is split by idea)."""
    bad = _long_modules_without_one_idea(MODULES)
    assert not bad, f"modules over {_LINE_LIMIT} lines whose docstring does not say they hold one idea: {bad}"


def test_long_module_check_can_fail(tmp_path):
    pkg = tmp_path / "helirobust"
    pkg.mkdir()
    (pkg / "big.py").write_text('"""Two things."""\n' + "x = 1\n" * 950)
    (pkg / "whole.py").write_text('"""A thing.\n\nOne idea, the thing, in sections."""\n' + "x = 1\n" * 950)
    (pkg / "small.py").write_text('"""Two things."""\n')
    assert _long_modules_without_one_idea(sorted(pkg.glob("*.py")), pkg) == ["helirobust.big (951 lines)"]
