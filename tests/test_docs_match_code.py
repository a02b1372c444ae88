"""The documents say what the code does: design citations resolve, shipped data globs match files."""

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CITING = [*(p for folder in ("sim", "drivermodel", "assist", "study", "tests", "bench")
            for p in (ROOT / folder).rglob("*.py")), *(ROOT / "data").rglob("*.toml"), ROOT / "README.md"]
CITATION = re.compile(r"docs/design\.md §(\d+(?:\.\d+)?)")
HEADING = re.compile(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", re.M)


def test_every_design_section_cited_exists_in_docs_design_md():
    sections = set(HEADING.findall((ROOT / "docs" / "design.md").read_text()))
    missing = [f"{path.relative_to(ROOT)}: §{number}" for path in CITING
               for number in CITATION.findall(path.read_text()) if number not in sections]
    assert not missing, missing


def test_nothing_cites_the_starting_design_that_is_not_in_the_project():
    stale = [str(path.relative_to(ROOT)) for path in CITING if re.search(r"\bDESIGN \d", path.read_text())]
    assert not stale, stale


def test_every_package_data_glob_matches_a_shipped_file():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    for package, patterns in setuptools["package-data"].items():
        folder = ROOT / setuptools.get("package-dir", {}).get(package, package.replace(".", "/"))
        for pattern in patterns:
            assert list(folder.glob(pattern)), f"{package}: {pattern!r} matches nothing in {folder.name}/"
