"""The packages depend one way only: sim <- drivermodel <- assist <- study."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = ["sim", "drivermodel", "assist", "study"]


def imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names & set(ORDER)


@pytest.mark.parametrize("package", ORDER)
def test_a_package_never_imports_one_to_its_right(package):
    allowed = set(ORDER[: ORDER.index(package) + 1])
    for path in (ROOT / package).rglob("*.py"):
        upward = imported_packages(path) - allowed
        assert not upward, f"{path.relative_to(ROOT)} imports {sorted(upward)}"


def test_no_module_is_a_design_smell_of_a_thousand_lines():
    for package in ORDER:
        for path in (ROOT / package).rglob("*.py"):
            assert len(path.read_text().splitlines()) < 1000, path
