"""The command line's documents match the parser: docs/cli.md has a section per command, every
``--help`` ends with examples, what docs/cli.md quotes from ``--help`` is still there, and the
README stays short with a table naming every command."""

import argparse
import re
from pathlib import Path

import pytest

from study.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CLI_DOC = ROOT / "docs" / "cli.md"
README_MAX_LINES = 300
HELP_WIDTH = "80"  # argparse wraps to the terminal; quotes are compared with whitespace squeezed anyway


def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The parser's commands, name -> subparser, in the order ``--help`` lists them."""
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert len(actions) == 1, "the driverloop parser has one set of commands"
    return dict(actions[0].choices)


def command_help_lines(parser: argparse.ArgumentParser) -> dict[str, str]:
    """Each command's one-line help, as ``driverloop --help`` shows it."""
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {choice.dest: choice.help for choice in action._choices_actions}


def full_help(parser: argparse.ArgumentParser) -> str:
    """A parser's help with the help of its own subcommands (``profile show``, ``profile compare``)."""
    texts = [parser.format_help()]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            texts += [full_help(sub) for sub in action.choices.values()]
    return "\n".join(texts)


def squeezed(text: str) -> str:
    return " ".join(text.split())


@pytest.fixture(scope="module")
def parser():
    return build_parser()


@pytest.fixture(scope="module")
def commands(parser):
    return subcommands(parser)


@pytest.fixture
def helps(commands, monkeypatch):
    monkeypatch.setenv("COLUMNS", HELP_WIDTH)
    return {name: full_help(sub) for name, sub in commands.items()}


def cli_doc_sections() -> dict[str, str]:
    """docs/cli.md's ``## `` sections (``## driverloop <command>`` among them), heading -> body, in order."""
    parts = re.split(r"^## (.+)$", CLI_DOC.read_text(), flags=re.M)
    return {heading.strip(): body for heading, body in zip(parts[1::2], parts[2::2])}


def help_quotes(text: str) -> list[str]:
    """The lines of the fenced ``help`` blocks in a piece of docs/cli.md."""
    return [line for block in re.findall(r"^```help\n(.*?)^```", text, flags=re.M | re.S)
            for line in block.splitlines() if line.strip()]


def readme_command_table() -> dict[str, str]:
    """The README's command table: command name -> its description."""
    rows = re.findall(r"^\| \[?`([a-z]+)`\]?(?:\([^)]*\))? \| (.+?) \|$", README.read_text(), flags=re.M)
    return dict(rows)


def test_the_parser_has_commands(commands):
    assert len(commands) >= 11, sorted(commands)


def test_every_command_has_a_heading_in_docs_cli(commands):
    headings = [h for h in cli_doc_sections() if h.startswith("driverloop ")]
    missing = [name for name in commands if f"driverloop {name}" not in headings]
    assert not missing, f"docs/cli.md lacks a '## driverloop <command>' heading for {missing}"


def test_docs_cli_documents_no_command_the_parser_lacks(commands):
    extra = [h for h in cli_doc_sections() if h.startswith("driverloop ") and h.split()[1] not in commands]
    assert not extra, f"docs/cli.md documents commands driverloop does not have: {extra}"


def test_docs_cli_headings_follow_the_order_of_driverloop_help(commands):
    documented = [h.split()[1] for h in cli_doc_sections() if h.startswith("driverloop ")]
    expected = [name for name in commands if name in documented]
    assert documented == expected, f"docs/cli.md's order {documented}, driverloop --help's {expected}"


def test_every_command_help_has_examples_of_that_command(helps):
    for name, text in helps.items():
        assert "\nexamples:\n" in text, f"driverloop {name} --help has no 'examples:' section"
        examples = text[text.index("\nexamples:\n"):].splitlines()[2:]
        assert any(line.strip().startswith(f"driverloop {name}") for line in examples), \
            f"driverloop {name} --help: no example line starting 'driverloop {name}'"


def test_every_help_quote_in_docs_cli_is_in_that_commands_help(commands, helps, parser, monkeypatch):
    monkeypatch.setenv("COLUMNS", HELP_WIDTH)
    sections = cli_doc_sections()
    intro = CLI_DOC.read_text().split("\n## ", 1)[0]
    sources = {"intro": (intro, parser.format_help())}
    sources |= {name: (sections[f"driverloop {name}"], helps[name])
                for name in commands if f"driverloop {name}" in sections}
    stale = [f"{where}: {line.strip()!r}" for where, (text, help_text) in sources.items()
             for line in help_quotes(text) if squeezed(line) not in squeezed(help_text)]
    assert not stale, "docs/cli.md quotes --help lines that --help no longer prints:\n" + "\n".join(stale)


def test_every_command_section_quotes_its_help(commands):
    sections = cli_doc_sections()
    unquoted = [name for name in commands if not help_quotes(sections.get(f"driverloop {name}", ""))]
    assert not unquoted, f"docs/cli.md sections without a ```help quote: {unquoted}"


def test_docs_cli_simulate_usage_names_every_controller_and_driver(commands):
    usage = " ".join(help_quotes(cli_doc_sections()["driverloop simulate"]))
    choices = [choice for action in commands["simulate"]._actions if action.dest in ("controller", "driver")
               for choice in action.choices]
    missing = [choice for choice in choices if not re.search(rf"[{{,]{choice}[,}}]", usage)]
    assert choices and not missing, f"docs/cli.md's simulate usage lacks {missing}"


def test_every_design_section_cited_in_docs_cli_exists():
    sections = set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", (ROOT / "docs" / "design.md").read_text(), re.M))
    cited = re.findall(r"docs/design\.md §(\d+(?:\.\d+)?)", CLI_DOC.read_text())
    assert cited and not [n for n in cited if n not in sections], cited


def test_the_readme_is_at_most_300_lines():
    lines = len(README.read_text().splitlines())
    assert lines <= README_MAX_LINES, f"README.md has {lines} lines; the per-command detail belongs in docs/cli.md"


def test_every_command_appears_in_the_readme_command_table(commands):
    table = readme_command_table()
    missing = [name for name in commands if name not in table]
    assert not missing, f"README.md's command table lacks {missing}"


def test_the_readme_command_table_gives_each_commands_help_line(parser):
    table = readme_command_table()
    differ = {name: (table.get(name), line) for name, line in command_help_lines(parser).items()
              if squeezed(table.get(name) or "") != squeezed(line)}
    assert not differ, f"README.md's command table differs from driverloop --help: {differ}"


def test_the_readme_keeps_the_ci_test_command_right_after_its_marker():
    text = README.read_text()
    after = text.split("<!-- ci:test-command -->\n", 1)[1]
    assert re.match(r"```\n[^\n`]+\n```\n", after), "a fenced block must follow the ci:test-command marker"
