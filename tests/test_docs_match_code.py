"""The documents say what the code does: section citations resolve, shipped data globs match files.

Code and documents cite ``docs/design.md §N`` (the design as built) and
``docs/recording.md §N`` (the lab recording format's specification); each cited
section must be a numbered heading of its document.
"""

import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CITING = [*(p for folder in ("sim", "drivermodel", "assist", "study", "tests", "bench")
            for p in (ROOT / folder).rglob("*.py")), *(ROOT / "data").rglob("*.toml"), ROOT / "README.md",
          *DOCS.glob("*.md")]
DOCUMENTS = ("design", "recording")
"""The documents whose sections are cited: ``docs/<name>.md``."""
CITATION = re.compile(rf"docs/({'|'.join(DOCUMENTS)})\.md`? §(\d+(?:\.\d+)?)")
"""``docs/<name>.md §<number>``, or in Markdown ```docs/<name>.md` §<number>``; a number may have a
subsection (``§12.4``)."""
HEADING = re.compile(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", re.M)


def sections(document: str) -> set[str]:
    """The numbers of ``docs/<document>.md``'s numbered headings (``## 4. Files``, ``### 12.4 BIDS ...``)."""
    return set(HEADING.findall((DOCS / f"{document}.md").read_text()))


def citations(document: str) -> list[tuple[Path, str]]:
    """Every (file, section number) that cites ``docs/<document>.md``."""
    return [(path, number) for path in CITING for cited, number in CITATION.findall(path.read_text())
            if cited == document]


@pytest.mark.parametrize("document", DOCUMENTS)
def test_every_section_cited_exists_in_its_document(document):
    found = sections(document)
    cited = citations(document)
    assert cited, f"nothing cites docs/{document}.md by section: is CITATION still right?"
    missing = [f"{path.relative_to(ROOT)}: docs/{document}.md §{number}" for path, number in cited
               if number not in found]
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
