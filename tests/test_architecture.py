"""The layering of driverloop, as tests (docs/design.md §2).

The packages depend one way only: sim <- drivermodel <- assist <- study. Inside study,
each role has its room: the recording format (study.recording) imports neither the
lab nor the planner, the analysis never imports the lab, and the command line
(study.cli) is imported by nothing but the entry point and tests. No module imports
itself back through others, and no module reaches 600 lines.
"""

import ast
import graphlib
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = ["sim", "drivermodel", "assist", "study"]
SCRIPTS = ("bench", "bad_inputs")
"""The folders of scripts, whose modules import each other by bare name: the benchmarks and the bad-input corpus."""
CHECKED = [*ORDER, *SCRIPTS, "tests"]
"""The folders whose modules are held to the size cap and the cycle check."""
MAX_LINES = 600
RECORDING_MAY_IMPORT = ("sim", "drivermodel", "driverloop_data", "study.recording")
RECORDING_MAY_IMPORT_CORE = {"study", "study.errors", "study.names", "study.configfile", "study.fingerprint",
                             "study.instruments"}
"""What the recording format may import (packages, and modules of the core): the world, the driver models below study (for the
bin limits), the data package and the light part of the study core (the questionnaires' instruments
among it); never assist (CasADi),
study.scenario (which builds controllers), the lab, the analysis or the command line."""
HEAVY = ("casadi", "pygame")


def module_name(path: Path) -> str:
    """``study/cli/__init__.py`` is ``study.cli``; the scripts' modules are imported by bare name."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[0] in SCRIPTS:
        parts = parts[1:]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


@cache
def modules() -> dict[str, Path]:
    return {module_name(p): p for folder in CHECKED for p in sorted((ROOT / folder).rglob("*.py"))}


def imports_of(path: Path, top_level_only: bool = False) -> set[str]:
    """The absolute module names ``path`` imports (``from a import b`` is ``a.b`` when that is a module)."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    names = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules() else node.module
                      for a in node.names}
    return names


def within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def imported_by(prefix: str) -> dict[str, set[str]]:
    """Module -> what it imports, for every module in ``prefix`` (a package)."""
    return {name: imports_of(path) for name, path in modules().items() if within(name, prefix)}


@pytest.mark.parametrize("package", ORDER)
def test_a_package_never_imports_one_to_its_right(package):
    allowed = set(ORDER[: ORDER.index(package) + 1])
    for name, imported in imported_by(package).items():
        upward = {i.split(".")[0] for i in imported} & set(ORDER) - allowed
        assert not upward, f"{name} imports {sorted(upward)}"


def test_the_recording_format_imports_only_the_world_the_driver_models_and_the_light_study_core():
    for name, imported in imported_by("study.recording").items():
        ours = {i for i in imported if i.split(".")[0] in ORDER}
        outside = {i for i in ours if i not in RECORDING_MAY_IMPORT_CORE
                   and not any(within(i, allowed) for allowed in RECORDING_MAY_IMPORT)}
        assert not outside, f"{name} imports {sorted(outside)}"


@pytest.mark.parametrize("room, never", [("study.analysis", ("study.lab", "study.headless", "study.cli")),
                                         ("study.lab", ("study.analysis", "study.headless", "study.cli")),
                                         ("study.headless", ("study.lab", "study.analysis", "study.recording",
                                                             "study.cli"))])
def test_a_room_of_study_never_imports_the_rooms_beside_it(room, never):
    for name, imported in imported_by(room).items():
        crossing = {i for i in imported if any(within(i, other) for other in never)}
        assert not crossing, f"{name} imports {sorted(crossing)}"


def test_the_benchmarks_and_the_bad_input_corpus_import_nothing_of_each_other():
    scripts = {folder: {module_name(p) for p in (ROOT / folder).glob("*.py")} for folder in SCRIPTS}
    for folder, others in (("bench", scripts["bad_inputs"]), ("bad_inputs", scripts["bench"])):
        for path in (ROOT / folder).glob("*.py"):
            assert not imports_of(path) & others, f"{folder}/{path.name} imports {sorted(imports_of(path) & others)}"


def test_the_command_line_is_imported_by_nothing_but_the_entry_point_and_tests():
    for name, path in modules().items():
        if within(name, "study.cli") or within(name, "tests"):
            continue
        imported = {i for i in imports_of(path) if within(i, "study.cli")}
        # bench scripts call the entry point, as a user would
        allowed = {"study.cli.main", "study.cli"} if "." not in name and name not in ORDER else set()
        assert imported <= allowed, f"{name} imports {sorted(imported)}"


@pytest.mark.parametrize("package", ["study.analysis", "study.recording"])
def test_importing_the_readers_loads_neither_casadi_nor_pygame(package):
    submodules = sorted(n for n in modules() if within(n, package))
    code = ("import sys\n" + "".join(f"import {m}\n" for m in submodules)
            + f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert loaded.stdout.strip() == "[]", f"importing {package} loads {loaded.stdout.strip()}"


def test_no_module_imports_itself_back_through_others():
    graph = {name: {i for i in imports_of(path) if i in modules() and i != name}
             for name, path in modules().items()}
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as exc:
        pytest.fail(f"an import cycle: {' -> '.join(exc.args[1])}")


def test_no_module_is_a_design_smell_of_six_hundred_lines():
    long = {name: n for name, path in modules().items() if (n := len(path.read_text().splitlines())) >= MAX_LINES}
    assert not long, f"modules of {MAX_LINES} lines or more: {long}"
