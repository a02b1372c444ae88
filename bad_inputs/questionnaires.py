"""Issue 32's class of bad inputs, ``questionnaires``: protocols that ask what cannot be asked,
sessions nobody can answer for, answer scripts that cannot answer, and phenotype tables
changed after the session (a part of the corpus that ``corpus()`` of ``bad_inputs/run.py``
lists; built with :mod:`kit`)."""

from pathlib import Path

from kit import Case, protocol

SESSION = ("session", "--participant", "P01", "--headless", "--synthetic", "perfect", "--duration", "0.5")
COHORT = ("cohort", "--synthetic", "perfect", "--participants", "1", "--duration", "0.5", "--workers", "1")
ASKING = {"questionnaires": ["van-der-laan", "nasa-rtlx"]}
ANSWERS = """spread_steps = 0.5
[passive]
van-der-laan = [0, 0, 0, 0, 0, 0, 0, 0, 0]
nasa-rtlx = [40, 40, 40, 40, 40, 40]
[personalised]
van-der-laan = [1, 1, 1, 1, 1, 1, 1, 1, 1]
nasa-rtlx = [40, 40, 40, 40, 40, 40]
[paper-smpc]
van-der-laan = [0, 0, 0, 0, 0, 0, 0, 0, 0]
nasa-rtlx = [40, 40, 40, 40, 40, 40]
"""
"""Answers for every condition of :func:`kit.protocol`'s blocks."""
FIXTURES = {"answered": [("session", "--participant", "P01", "--headless", "--synthetic", "perfect", "--duration",
                          "0.5", "--answers", "{data}/answers/example.toml", "--out", "Q")]}
"""A recorded root with questionnaire answers, as ``bad_inputs/run.py`` builds its fixtures."""
TABLE = "Q/phenotype/van-der-laan.tsv"


def _asking(**changes) -> str:
    return protocol({**ASKING, **changes})


def _tamper(old: str, new: str):
    def mutate(cwd: Path) -> None:
        path = cwd / TABLE
        text = path.read_text()
        assert old in text, old
        path.write_text(text.replace(old, new, 1))
    return mutate


def questionnaires() -> list[Case]:
    """Class ``questionnaires``."""
    k = "questionnaires"
    sess = (*SESSION, "--protocol", "p.toml", "--out", "out")
    c = [Case(k, f"protocol {what}", sess, ("p.toml", named), {"p.toml": text}) for what, named, text in (
        ("questionnaires: an unknown instrument", "questionnaires[0]", protocol({"questionnaires": ["sus"]})),
        ("questionnaires: an instrument twice", "questionnaires",
         protocol({"questionnaires": ["nasa-rtlx", "nasa-rtlx"]})),
        ("questionnaires: a number", "questionnaires", protocol({"questionnaires": 3})),
        ("after: an unknown word", "after", _asking(after="each-run")),
        ("after: an unknown block", "after[0]", _asking(after=["drive-home"])),
        ("after: an empty list", "after", _asking(after=[])),
        ("after: a block twice", "after", _asking(after=["passive", "passive"])),
        ("after: a number", "after", _asking(after=2)),
        ("two blocks of one name, with questionnaires", "blocks",
         _asking(blocks=[{"name": "same", "condition": "passive", "scenario": "paper-1", "seed": 1,
                          "duration_s": 1.0}] * 2)))]
    with_answers = (*sess[:-2], "--answers", "a.toml", "--out", "out")
    c += [Case(k, f"--answers {what}", with_answers, ("a.toml", *named), {"p.toml": _asking(), "a.toml": text})
          for what, named, text in (
              ("missing a condition's instrument", ("missing key", "personalised.nasa-rtlx"),
               ANSWERS.replace("1, 1]\nnasa-rtlx = [40, 40, 40, 40, 40, 40]\n", "1, 1]\n")),
              ("with too few items", ("passive.van-der-laan",), ANSWERS.replace("0, 0, 0, 0, 0, 0, 0, 0, 0", "0", 1)),
              ("with a value off the scale", ("passive.nasa-rtlx",), ANSWERS.replace("[40, 40", "[140, 40", 1)),
              ("with a string for an answer", ("passive.nasa-rtlx",), ANSWERS.replace("[40, 40", '["x", 40', 1)),
              ("naming an unknown instrument", ("unknown instrument",), ANSWERS + "sus = [1, 2]\n"),
              ("with a negative spread", ("spread_steps",), ANSWERS.replace("spread_steps = 0.5", "spread_steps = -1")),
              ("with a spread of 1e300", ("spread_steps",), ANSWERS.replace("0.5", "1e300", 1)),
              ("reading an item for an hour", ("read_s",), "read_s = 3600\n" + ANSWERS),
              ("with a misspelt condition", ("pasive",), ANSWERS.replace("[passive]", "[pasive]")),
              ("that is not TOML", (), "[passive\n"),
              ("that is empty", ("missing key",), ""))]
    c += [Case(k, "--answers that is a folder", with_answers, ("a.toml",), {"p.toml": _asking(), "a.toml/x": ""}),
          Case(k, "--answers that is missing", with_answers, ("a.toml",), {"p.toml": _asking()}),
          Case(k, "--questionnaires ask in a headless session without --answers",
               (*sess[:-2], "--questionnaires", "ask", "--out", "out"), ("--questionnaires", "--answers"),
               {"p.toml": _asking()}),
          Case(k, "--answers with --questionnaires skip",
               (*with_answers[:-2], "--questionnaires", "skip", "--out", "out"), ("--answers", "skip"),
               {"p.toml": _asking(), "a.toml": ANSWERS}),
          Case(k, "--answers for a protocol that asks nothing", with_answers, ("--answers", "asks no questionnaires"),
               {"p.toml": protocol(), "a.toml": ANSWERS}),
          Case(k, "--answers for a person at the keys",
               ("session", "--participant", "P01", "--duration", "0.5", "--protocol", "p.toml", "--answers", "a.toml",
                "--out", "out"), ("--answers", "--synthetic"), {"p.toml": _asking(), "a.toml": ANSWERS}),
          Case(k, "cohort --answers missing a condition's instrument",
               (*COHORT, "--protocol", "p.toml", "--answers", "a.toml", "--out", "out"), ("a.toml", "missing key"),
               {"p.toml": _asking(), "a.toml": "[passive]\nvan-der-laan = [0, 0, 0, 0, 0, 0, 0, 0, 0]\n"})]
    analyze = ("analyze", "Q", "--out", "analysis")
    c += [Case(k, f"analyze: a phenotype table {what}", analyze, (TABLE, *named), fixture="answered",
               mutate=mutate, timeout_s=60) for what, named, mutate in (
        ("with an item changed", ("differs from the answers",), _changed_item()),
        ("with a score not its items'", ("usefulness",), _changed_score()),
        ("with a value off the scale", ("useful",), _changed_item(to="7")),
        ("with a condition changed", ("_condition",), _tamper("\tpassive\t", "\tnone\t")),
        ("naming a run not recorded", ("not recorded",), _tamper("\trun-", "\trun-9")),
        ("with the participant twice", ("a second row",), _duplicated_row()),
        ("without participant_id", ("participant_id",), _tamper("participant_id", "participant")),
        ("with a run's columns missing", ("missing column",), _dropped_column()),
        ("that is not a table", (), lambda cwd: (cwd / TABLE).write_bytes(b"\xff\xfe\x00")),
        ("that is missing", ("missing",), lambda cwd: (cwd / TABLE).unlink()))]
    return c


def _rows(cwd: Path) -> list[list[str]]:
    return [line.split("\t") for line in (cwd / TABLE).read_text().splitlines()]


def _write(cwd: Path, rows: list[list[str]]) -> None:
    (cwd / TABLE).write_text("".join("\t".join(r) + "\n" for r in rows))


def _changed_item(to: str | None = None):
    """The first item of the first answered block set to ``to`` (or moved by one box on the scale)."""
    def mutate(cwd: Path) -> None:
        rows = _rows(cwd)
        column = next(i for i, name in enumerate(rows[0]) if name.endswith("_useful"))
        was = int(rows[1][column])
        rows[1][column] = to if to is not None else str(was - 1 if was > -2 else was + 1)
        _write(cwd, rows)
    return mutate


def _changed_score():
    def mutate(cwd: Path) -> None:
        rows = _rows(cwd)
        column = next(i for i, name in enumerate(rows[0]) if name.endswith("_usefulness"))
        rows[1][column] = str(float(rows[1][column]) + 0.5)
        _write(cwd, rows)
    return mutate


def _duplicated_row():
    def mutate(cwd: Path) -> None:
        rows = _rows(cwd)
        _write(cwd, [*rows, rows[1]])
    return mutate


def _dropped_column():
    def mutate(cwd: Path) -> None:
        rows = _rows(cwd)
        column = next(i for i, name in enumerate(rows[0]) if name.endswith("_pleasant"))
        _write(cwd, [r[:column] + r[column + 1:] for r in rows])
    return mutate
