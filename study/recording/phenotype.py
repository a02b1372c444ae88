"""Questionnaire answers on disk: each run's ``_answers.tsv`` and the dataset's ``phenotype/`` tables.

A run after which questionnaires were asked has its answers in
``<run stem>_answers.tsv`` (:data:`ANSWER_COLUMNS`, one row per item), written whole in
one rename once the last item is confirmed, or not at all.

The dataset keeps one ``phenotype/<instrument>.tsv`` per instrument at its root, with its
JSON data dictionary (BIDS, "Phenotypic and assessment data"). BIDS 1.10 keys a phenotype
table by ``participant_id`` alone (the validator refuses a participant's second row), so
the table has one row per participant and a group of columns per answered block: the
block's name, then ``_run_id``, ``_condition``, each item's coded value and the
instrument's scores (``passive_run_id``, ``passive_useful``, ..., ``passive_usefulness``);
a session after the first prefixes them with ``ses-<n>_``. A session writes its block's
group under the dataset's lock (:func:`record_phenotype`), ``cohort`` and ``recover`` write
them from the runs' answers (:func:`restore_phenotype`), and :func:`read_phenotype` reads
the tables back, one row per answered run, and refuses a cell that is not what its run
recorded (docs/recording.md §8).
"""

import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from sim.files import write_json_atomically, write_text_atomically
from study.errors import InputError
from study.instruments import INSTRUMENTS, Instrument
from study.recording.bids import ANSWERS, RunName, find_runs
from study.recording.dataset import NOT_APPLICABLE, dataset_locked, natural_key
from study.recording.files import MAX_TABLE_BYTES, read_json_object, read_sidecar, read_text
from study.recording.recorder import cell

PHENOTYPE = "phenotype"
"""The folder of the phenotype tables, at the dataset's root."""
ANSWER_COLUMNS = ("instrument", "item", "column", "position", "value", "onset_s", "response_time_s", "moves",
                  "answered_at")
"""The columns of a run's ``_answers.tsv`` (:class:`study.lab.questionnaire.ItemAnswer`'s fields)."""
PARTICIPANT_ID = "participant_id"
RUN_FIELDS = ("run_id", "condition")
"""The columns of a block's group before its items: the run (``run-<r>``) and its condition."""
SCORE_TOLERANCE = 1e-5
"""How far a score in a phenotype table may be from its items' (written to 6 significant digits)."""
_PREFIX = re.compile(r"(?:ses-(?P<session>[0-9]{1,9})_)?(?P<block>[A-Za-z0-9][A-Za-z0-9._-]{0,63})_")
"""A block's group prefix (:func:`group_prefix`)."""


def phenotype_path(root: Path, instrument: str) -> Path:
    """``phenotype/<instrument>.tsv`` at ``root`` (its dictionary: the same name, ``.json``)."""
    return Path(root) / PHENOTYPE / f"{instrument}.tsv"


def fields_of(scale: Instrument) -> tuple[str, ...]:
    """The fields of a block's group of columns: the run and condition, the items, the scores."""
    return (*RUN_FIELDS, *(i.column for i in scale.items), *(s.column for s in scale.scores))


def group_prefix(session: int, block: str) -> str:
    """The prefix of a block's columns: ``<block>_``, or ``ses-<n>_<block>_`` after the first session."""
    return f"{block}_" if session == 1 else f"ses-{session}_{block}_"


def data_dictionary(scale: Instrument, prefixes) -> dict:
    """The JSON data dictionary of ``scale``'s phenotype table with the groups ``prefixes``
    (BIDS: ``Levels`` of the items, ``Derivative`` for the scores)."""
    levels = {str(v): str(v) for v in scale.levels()} if scale.positions <= 7 else None
    described = {PARTICIPANT_ID: {"Description": "the participant's label, as in participants.tsv"}}
    for prefix in prefixes:
        after = f"after block {prefix[:-1]}"
        described[f"{prefix}run_id"] = {"Description": f"the run the questionnaire was asked {after}, run-<r>"}
        described[f"{prefix}condition"] = {"Description": f"that run's advice condition ({after})"}
        for number, item in enumerate(scale.items, start=1):
            high, low = (item.right, item.left) if item.positive_right else (item.left, item.right)
            described[f"{prefix}{item.column}"] = {
                "LongName": f"item {number}: {item.left} - {item.right} ({after})",
                "Description": f"{item.prompt} Coded {scale.lowest} ({low}) to {scale.highest} ({high}) in steps "
                               f"of {scale.step}.", **({"Levels": levels} if levels else {"Units": "arbitrary"})}
        for score in scale.scores:
            described[f"{prefix}{score.column}"] = {"Description": f"{score.description}, {after}",
                                                    "Derivative": True}
    return {"MeasurementToolMetadata": {"Description": scale.source, "TermURL": scale.term_url}, **described}


def write_answers(folder: Path, name: RunName, answers) -> Path:
    """The run's ``_answers.tsv`` of ``answers`` (ItemAnswer), written in one rename; its path."""
    path = Path(folder) / name.file(ANSWERS)
    rows = ["\t".join(ANSWER_COLUMNS)] + ["\t".join(cell(getattr(a, c)) for c in ANSWER_COLUMNS) for a in answers]
    write_text_atomically(path, "\n".join(rows) + "\n")
    return path


def read_answers(path: Path) -> dict[str, tuple[int, ...]]:
    """Each instrument's coded values, in item order, from a run's ``_answers.tsv``.

    Raises
    ------
    InputError
        The file is unreadable, lacks a column, names an unknown instrument or item, has
        a value off its scale, or does not answer every item of an instrument once.
    """
    frame = _table(path, "run's questionnaire answers", ANSWER_COLUMNS)
    values: dict[str, dict[int, int]] = {}
    for line, row in enumerate(frame.itertuples(index=False), start=2):
        scale = INSTRUMENTS.get(row.instrument)
        if scale is None:
            raise InputError(f"{path}: line {line}: instrument: expected one of {', '.join(INSTRUMENTS)}, "
                             f"got {row.instrument[:40]!r}")
        item = _integer(path, line, "item", row.item, 1, len(scale.items))
        value = _integer(path, line, "value", row.value, scale.lowest, scale.highest)
        if (value - scale.lowest) % scale.step or item in values.setdefault(scale.id, {}):
            raise InputError(f"{path}: line {line}: expected each item once, on the scale's steps of {scale.step}")
        values[scale.id][item] = value
    for instrument, answered in values.items():
        if len(answered) != len(INSTRUMENTS[instrument].items):
            raise InputError(f"{path}: {instrument}: expected all {len(INSTRUMENTS[instrument].items)} items "
                             f"answered, found {len(answered)}")
    return {instrument: tuple(answered[k] for k in sorted(answered)) for instrument, answered in values.items()}


@dataclass(frozen=True)
class PhenotypeRow:
    """One answered run, as the phenotype tables hold it.

    Attributes
    ----------
    name : RunName
    block, condition : str
    values : dict
        Instrument id -> the coded values of its items, in order.
    """

    name: RunName
    block: str
    condition: str
    values: dict


def record_phenotype(root: Path, rows, participant: str | None = None) -> None:
    """Put ``rows`` (:class:`PhenotypeRow`) into the phenotype tables at ``root``, each
    replacing its block's group of the participant's row if there is one, and write each
    table's data dictionary.

    With ``participant``, every other group of that participant is emptied first: their
    recording was put in place whole (``driverloop cohort``). Done under the dataset's lock,
    each file in one rename, so that a session beside this one adds to the same tables. A
    researcher's added columns and dictionary entries are kept.
    """
    rows = list(rows)
    instruments = sorted({i for row in rows for i in row.values}
                         | ({i for i in INSTRUMENTS if phenotype_path(root, i).exists()} if participant else set()))
    if not instruments:
        return
    (Path(root) / PHENOTYPE).mkdir(exist_ok=True)
    with dataset_locked(root):
        for instrument in instruments:
            _update_table(root, INSTRUMENTS[instrument], [r for r in rows if instrument in r.values], participant)


def _update_table(root: Path, scale: Instrument, rows: list[PhenotypeRow], participant: str | None) -> None:
    path = phenotype_path(root, scale.id)
    table = _table(path, "phenotype table", (PARTICIPANT_ID,)) if path.exists() else pd.DataFrame(
        columns=[PARTICIPANT_ID], dtype=str)
    table = table.set_index(PARTICIPANT_ID, drop=False)
    if participant is not None and f"sub-{participant}" in table.index:
        table.loc[f"sub-{participant}", _group_columns(table.columns, scale)] = NOT_APPLICABLE
    for row in rows:
        label, prefix = f"sub-{row.name.participant}", group_prefix(row.name.session, row.block)
        values = row.values[scale.id]
        cells = (f"run-{row.name.run}", row.condition, *map(str, values),
                 *(cell(v) for v in scale.score(values).values()))
        for field, text in zip(fields_of(scale), cells):
            if f"{prefix}{field}" not in table.columns:
                table[f"{prefix}{field}"] = NOT_APPLICABLE
            table.loc[label, f"{prefix}{field}"] = text
        table.loc[label, PARTICIPANT_ID] = label
    table = table.fillna(NOT_APPLICABLE)
    empty = [c for c in _group_columns(table.columns, scale) if (table[c] == NOT_APPLICABLE).all()]
    table = table.drop(columns=empty)
    table = table.loc[sorted(table.index, key=natural_key)]
    write_text_atomically(path, table.to_csv(sep="\t", index=False, lineterminator="\n"))
    dictionary_path = path.with_suffix(".json")
    existing = read_json_object(dictionary_path, "phenotype data dictionary", "nothing was recorded") or {}
    prefixes = sorted({c[: -len("run_id")] for c in _group_columns(table.columns, scale) if c.endswith("_run_id")})
    ours = data_dictionary(scale, prefixes)
    dictionary = {**ours, **{k: v for k, v in existing.items() if k not in ours and not _is_group(k, scale)}}
    if dictionary != existing:
        write_json_atomically(dictionary_path, dictionary, indent=2, allow_nan=False)


def _group_columns(columns, scale: Instrument) -> list[str]:
    """The columns of ``columns`` that belong to a block's group of ``scale``'s table."""
    return [c for c in columns if _is_group(c, scale)]


def _is_group(column: str, scale: Instrument) -> bool:
    return _split(column, scale) is not None


def _split(column: str, scale: Instrument) -> tuple[str, str] | None:
    """A group's column as (prefix, field), None if it is no group's (the longest field that fits)."""
    for field in sorted(fields_of(scale), key=len, reverse=True):
        prefix = column[: -len(field)]
        if column.endswith("_" + field) and _PREFIX.fullmatch(prefix):
            return prefix, field
    return None


def restore_phenotype(root: Path, participant: str | None = None) -> int:
    """Write the phenotype groups of every answered run of ``participant`` (of everyone if None)
    at ``root`` from the runs' ``_answers.tsv`` and sidecars (``recover``, ``cohort``); the
    number of runs written. A group that differs from its run's answers is replaced."""
    rows = []
    for run in find_runs(Path(root) / f"sub-{participant}" if participant else Path(root)):
        if run.name is None or not run.has(ANSWERS) or not run.sidecar.is_file():
            continue
        sidecar = read_sidecar(run.sidecar)
        rows.append(PhenotypeRow(run.name, str(sidecar.get("block", "block")), str(sidecar.get("condition", "n/a")),
                                 read_answers(run.path(ANSWERS))))
    record_phenotype(root, rows, participant)
    return len(rows)


def read_phenotype(root: Path, recorded: dict) -> dict[str, pd.DataFrame]:
    """Every phenotype table at ``root``, checked against what the runs recorded.

    Parameters
    ----------
    root : Path
    recorded : dict
        (participant, session, run) -> (condition, path of the run's ``_answers.tsv`` or None),
        for every run of the study.

    Returns
    -------
    dict
        Instrument id -> one row per answered run: ``participant``, ``session``, ``run``,
        ``block``, ``condition``, then each item and score as numbers. Instruments without
        a table are left out.

    Raises
    ------
    InputError
        A table that does not read or lacks ``participant_id``, repeats a participant or a
        run, names a run that is not recorded or in another condition, holds a value off its
        scale or a score that is not its items', or differs from its run's
        ``_answers.tsv``; or a run whose answers are recorded but are not in the table
        (``driverloop recover`` writes them).
    """
    answered = {key: read_answers(path) for key, (_, path) in recorded.items() if path is not None}
    tables = {}
    for instrument, scale in INSTRUMENTS.items():
        path = phenotype_path(root, instrument)
        runs_with = {key for key, values in answered.items() if instrument in values}
        if not path.exists():
            if runs_with:
                raise InputError(f"{path}: missing, but the answers after {_run(min(runs_with))} are recorded; "
                                 f"run driverloop recover {root} to write it")
            continue
        tables[instrument] = _checked_table(path, scale, recorded, answered, runs_with, root)
    return tables


def _checked_table(path: Path, scale: Instrument, recorded: dict, answered: dict, runs_with: set,
                   root: Path) -> pd.DataFrame:
    frame = _table(path, "phenotype table", (PARTICIPANT_ID,))
    groups: dict[str, dict[str, str]] = {}
    for column in _group_columns(frame.columns, scale):
        prefix, field = _split(column, scale)
        groups.setdefault(prefix, {})[field] = column
    for prefix, columns in groups.items():
        missing = [f for f in fields_of(scale) if f not in columns]
        if missing:
            raise InputError(f"{path}: missing column {prefix}{missing[0]!r} (expected a block's columns "
                             f"{', '.join(prefix + f for f in fields_of(scale))})")
    rows, seen, participants = [], set(), set()
    for line, row in enumerate(frame.to_dict("records"), start=2):
        label = row[PARTICIPANT_ID]
        if not (label.startswith("sub-") and re.fullmatch(r"[A-Za-z0-9]{1,64}", label[4:])):
            raise InputError(f"{path}: line {line}: participant_id: expected sub-<label>, got {label[:40]!r}")
        if label in participants:
            raise InputError(f"{path}: line {line}: a second row for {label} (expected one row per participant)")
        participants.add(label)
        for prefix, columns in groups.items():
            if row[columns["run_id"]] == NOT_APPLICABLE:
                continue
            key = (label[4:], int(_PREFIX.fullmatch(prefix)["session"] or 1),
                   _run_number(path, line, columns["run_id"], row[columns["run_id"]]))
            rows.append(_checked_group(path, line, scale, row, prefix, columns, key, recorded, answered, seen))
    missing = sorted(runs_with - seen)
    if missing:
        raise InputError(f"{path}: no columns for {_run(missing[0])}, whose answers are recorded; "
                         f"run driverloop recover {root} to write them")
    return pd.DataFrame(rows, columns=["participant", "session", "run", "block", "condition",
                                       *(i.column for i in scale.items), *(s.column for s in scale.scores)])


def _checked_group(path: Path, line: int, scale: Instrument, row: dict, prefix: str, columns: dict, key, recorded,
                   answered, seen: set) -> dict:
    """One answered run of a participant's row, checked against what the run recorded."""
    if key in seen:
        raise InputError(f"{path}: line {line}: {columns['run_id']}: {_run(key)} a second time")
    seen.add(key)
    if key not in recorded:
        raise InputError(f"{path}: line {line}: {columns['run_id']}: {_run(key)} is not recorded in this dataset")
    condition = recorded[key][0]
    if row[columns["condition"]] != condition:
        raise InputError(f"{path}: line {line}: {columns['condition']}: expected {condition} (the run's), "
                         f"got {row[columns['condition']][:40]!r}")
    values = tuple(_integer(path, line, columns[item.column], row[columns[item.column]], scale.lowest, scale.highest)
                   for item in scale.items)
    if scale.id in answered.get(key, {}) and answered[key][scale.id] != values:
        raise InputError(f"{path}: line {line}: {prefix}*: differs from the answers {_run(key)} recorded "
                         f"({recorded[key][1].name}); the table was changed after the session")
    scores = scale.score(values)
    for score, computed in scores.items():
        written = _number(path, line, columns[score], row[columns[score]])
        if abs(written - computed) > SCORE_TOLERANCE * max(1.0, abs(computed)):
            raise InputError(f"{path}: line {line}: {columns[score]}: expected {computed:.6g}, the score of its "
                             f"items, got {row[columns[score]]}")
    return {"participant": key[0], "session": key[1], "run": key[2], "block": _PREFIX.fullmatch(prefix)["block"],
            "condition": condition,
            **dict(zip((i.column for i in scale.items), values)), **scores}


def _run(key) -> str:
    return f"sub-{key[0]} ses-{key[1]} run-{key[2]}"


def _run_number(path: Path, line: int, column: str, text: str) -> int:
    rest = text[4:] if text.startswith("run-") else ""
    if not (rest.isascii() and rest.isdigit() and len(rest) <= 9):
        raise InputError(f"{path}: line {line}: {column}: expected run-<number>, got {text[:40]!r}")
    return int(rest)


def _table(path: Path, what: str, columns) -> pd.DataFrame:
    text = read_text(path, what, "nothing was read", MAX_TABLE_BYTES)
    if text is None:
        raise InputError(f"{path}: missing, expected a {what}")
    try:
        frame = pd.read_csv(io.StringIO(text), sep="\t", dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: not a readable {what} ({str(exc).splitlines()[0][:80]})") from None
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise InputError(f"{path}: missing column {missing[0]!r} (expected the columns {', '.join(columns)})")
    return frame


def _integer(path: Path, line: int, column: str, text: str, low: int, high: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not low <= value <= high:
        raise InputError(f"{path}: line {line}: {column}: expected an integer from {low} to {high}, "
                         f"got {str(text)[:40]!r}")
    return value


def _number(path: Path, line: int, column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise InputError(f"{path}: line {line}: {column}: expected a number, got {str(text)[:40]!r}")
    return value
