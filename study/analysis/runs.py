"""Every run of a lab study, read from a recordings root (docs/design.md §12.1).

:func:`read_study` finds every run of a recordings root (its files: docs/recording.md §2)
and makes one row per run of :data:`RUN_COLUMNS` from its sidecar and step log. It only
reads: a crashed run is read as it stands (``driverloop recover`` closes it), and a live
run (its recorder holds the run's lock, docs/recording.md §4) is listed and warned of.

Where a value comes from:

* the sidecar's field, when the sidecar has it (a ``null`` there is NaN: the value was
  undefined when the run was closed);
* else what the step log ``_beh.tsv`` honestly gives: ``steps`` its rows;
  ``rms_error_mps2`` and ``saturated_share`` from its ``error_mps2`` and ``saturated``;
  ``late_solves`` from ``late_solve``; and for a run closed without results (a recovered
  run, a run ended by a signal) ``distance_m`` from the first to the last step's start
  (``position_m``), ``fuel_ml`` the fuel of the steps in between (``fuel_ml`` is per step)
  and ``mpg`` from both with :func:`sim.fuel.miles_per_gallon`. ``results_source`` (after
  :data:`RUN_COLUMNS`) says which: ``sidecar``, ``beh.tsv`` or n/a;
* else NaN.

``position`` and ``practice`` are the sidecar's (recorded since issue 12). Older runs fall
back: a run is the practice block if its block has the name of its protocol's practice
block (``practice`` when the protocol does not load) or it is its session's first run;
``position`` is 0 for a practice run, else its rank by run number among the session's
experimental runs since the last practice run (1, 2, ...).

The protocol a run names is its sidecar's ``protocol_source``: ``default`` (the shipped
protocol) or the TOML file given to ``driverloop session --protocol``, as given there
(so a relative path is tried from where analyze runs, then from the recordings root).
Only its structure is read (the practice block's name, the counterbalancing groups), not
whether its scenarios still load. A protocol that is gone, does not read, or whose
``name`` is no longer the runs' ``protocol`` is warned of, never an error: old studies
are read as they stand.
"""

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from driverloop_data import resource
from drivermodel.fitting import MAX_BINS
from sim.fuel import miles_per_gallon
from sim.fuel_models import FUEL_MODELS, NOT_AVAILABLE
from study.analysis.run_values import Fields, check_step_log, is_number, read_steps, shown_value
from study.analysis.scales import read_scales
from study.configfile import build, read_toml
from study.errors import InputError
from study.recording.bids import RUN_FILE_FORM, SIDECAR, RunName, find_runs, run_of
from study.recording.dataset import NOT_APPLICABLE, PARTICIPANTS_FILE, missing_dataset_files, read_participants
from study.recording.files import MAX_SIDECAR_BYTES, MAX_TABLE_BYTES, probe_run, read_sidecar
from study.recording.protocol import Protocol
from study.recording.recover import ORPHAN_ADVICE

RUN_COLUMNS = (
    "participant", "session", "run", "block", "condition", "group", "position", "practice", "scenario", "seed",
    "status", "recovered", "duration_s", "steps", "distance_m", "mpg", "fuel_ml", "rms_error_mps2",
    "saturated_share", "red_violations", "collisions", "late_solves", "dropped_frames", "frame_ms_p99",
    "q_max_row_change", "advice", "input", "cap_bindings", "travel_time_s",
) + tuple(f"mpg_{model}" for model in FUEL_MODELS)
"""The columns of ``runs.tsv``, one row per run (docs/design.md §12.1):

* ``participant`` the BIDS label without ``sub-``; ``session``, ``run`` integers;
* ``block``, ``condition``, ``group`` (the counterbalancing group), ``position`` (0 for
  the practice block, then 1, 2, ... in the order the participant drove the experimental
  blocks), ``practice`` (bool);
* ``scenario`` and ``seed``: the lights; two runs are paired only if both are equal;
* ``status`` (complete, aborted or running) and ``recovered`` (bool: closed by
  ``driverloop recover``); ``duration_s`` the block's planned duration; ``steps`` the
  step rows recorded in ``_beh.tsv``;
* results: ``distance_m``, ``mpg``, ``fuel_ml``, ``rms_error_mps2``, ``saturated_share``,
  ``red_violations``, ``collisions``, ``late_solves``, ``dropped_frames``, ``frame_ms_p99``;
* ``q_max_row_change``: the estimator's largest change of a row of Q-hat over the block,
  max_i 1/2 sum_j |Q_after[i, j] - Q_before[i, j]| (total variation), NaN when the bins
  changed within the block (the practice block's refit) or either Q is absent;
* ``advice`` (followable or legacy) and ``input`` (the input source's description);
* ``cap_bindings``: the steps whose advice the safety cap on the car ahead lowered (NaN
  for runs recorded before it was counted);
* ``travel_time_s``: the time driven; ``mpg_eq2``, ``mpg_hbefa4``, ``mpg_phemlight5``:
  the run's mpg under each fuel model (docs/design.md §3.10; ``mpg_eq2`` is ``mpg``),
  NaN where the sidecar has none ("not available": SUMO was not installed).

Values that a run does not have are NaN (``n/a`` in the TSV).
"""
EXTRA_COLUMNS = ("results_source",)
"""After :data:`RUN_COLUMNS`: where ``distance_m``, ``fuel_ml`` and ``mpg`` come from
(``sidecar``, ``beh.tsv`` for a run closed without results, or NaN when neither has them)."""
STATUSES = ("complete", "aborted", "running")
DEFAULT_PROTOCOL = "default"
"""The ``protocol_source`` of a session run with the shipped protocol."""
SHIPPED_PROTOCOL = "protocols/default.toml"
"""The shipped protocol's resource (:func:`driverloop_data.resource`), as
:func:`study.lab.protocol.load_protocol` finds it."""
PRACTICE_BLOCK = "practice"
"""The practice block's name when a run's protocol does not load (the shipped protocol's)."""
_INTS = ("session", "run", "steps")
_NULLABLE_INTS = ("group", "position", "seed", "red_violations", "collisions", "late_solves", "dropped_frames",
                  "cap_bindings")


@dataclass(frozen=True)
class RunModels:
    """A run's Q-hat before and after its block, on the bins ``bins_mps2`` (None if absent)."""

    before: np.ndarray | None
    after: np.ndarray | None
    bins_before_mps2: tuple[float, ...]
    bins_after_mps2: tuple[float, ...]


@dataclass(frozen=True)
class StudyRuns:
    """Every run under a recordings root.

    Parameters
    ----------
    root : Path
        The recordings root (``sub-*/ses-*/`` below it).
    runs : pandas.DataFrame
        :data:`RUN_COLUMNS`, one row per run, sorted by participant, session and run.
    models : dict
        (participant, session, run) -> :class:`RunModels`.
    warnings : tuple of str
        One line each: what is missing or doubtful but does not stop the analysis
        (BIDS dataset files missing, as in older recordings; a live run skipped; a
        protocol that is gone ...).
    protocol_groups : int or None
        How many counterbalancing groups the protocol every run names has
        (:meth:`study.recording.protocol.Protocol.groups`: 1 for a fixed order); None when the
        runs name different protocols, or their protocol is gone or does not read (a
        warning says which).
    scales : dict
        Instrument id -> its phenotype table, the questionnaires answered after the runs
        (:func:`study.analysis.scales.read_scales`); empty when none were.
    """

    root: Path
    runs: pd.DataFrame
    models: dict
    warnings: tuple[str, ...]
    protocol_groups: int | None = None
    scales: dict = field(default_factory=dict)


def read_study(root: Path) -> StudyRuns:
    """Every run under ``root``; InputError (one line naming the file) for no runs, a run
    without its sidecar, a malformed sidecar or TSV.

    Parameters
    ----------
    root : Path
        The recordings root.

    Returns
    -------
    StudyRuns
        One row per run (see the module's docstring for where each value comes from),
        the runs' Q-hat, the number of counterbalancing groups of their protocol, and
        the warnings: BIDS dataset files missing, a ``participants.tsv`` that does not
        read or a group in it that disagrees with the runs', runs naming different
        protocols or a protocol that does not read, live or interrupted runs, a step
        count that disagrees with the sidecar's; and the questionnaires' phenotype tables.

    Raises
    ------
    InputError
        ``root`` is not a folder, holds no runs, or a run's sidecar or step log is missing,
        unreadable, too large or malformed (a field of the wrong type, a ragged row, a
        header without the columns read, a value that is not a number); or a phenotype
        table or a run's ``_answers.tsv`` does not read or disagrees with the runs
        (:func:`study.recording.phenotype.read_phenotype`).
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: {'is a file' if root.exists() else 'no such folder'}, expected a recordings "
                         "root (a folder with sub-*/ses-*/ below it)")
    sidecars = _find_runs(root)
    if not sidecars:
        raise InputError(f"{root}: no runs (expected sub-*/ses-*/..._beh.json)")
    rows, models, warnings, seen = [], {}, [], {}
    for path in sidecars:
        row, model, notes = _read_run(path)
        key = (row["participant"], row["session"], row["run"])
        if key in seen:
            raise InputError(f"{path}: a second recording of sub-{key[0]} ses-{key[1]} run {key[2]} "
                             f"(the first is {seen[key]})")
        seen[key] = path
        rows.append(row)
        models[key] = model
        warnings.extend(notes)
    protocols, protocol_notes = _protocols(root, rows)
    _place_in_sessions(rows, {source: p.practice.name for source, p in protocols.items() if p is not None})
    runs = _table(rows)
    groups = _protocol_groups(rows, protocols)
    warnings = _dataset_warnings(root, runs) + protocol_notes + warnings
    scales = read_scales(root, {(r["participant"], r["session"], r["run"]): (r["condition"], run_of(path))
                                for r, path in zip(rows, sidecars)})
    return StudyRuns(root, runs, models, tuple(warnings), groups, scales)


# -- finding the runs ------------------------------------------------------------------
def _find_runs(root: Path) -> list[Path]:
    """The sidecars of the runs below ``sub-*/ses-*/`` (:func:`study.recording.bids.find_runs`);
    InputError for a step log without its sidecar."""
    runs = [run for run in find_runs(root) if _in_a_session(root, run.prefix)]  # not a folder above roots
    for run in runs:
        if not run.has(SIDECAR):
            raise InputError(f"{run.step_log}: the run's sidecar is missing (expected {run.sidecar.name} beside it): "
                             f"{ORPHAN_ADVICE}")
    return [run.sidecar for run in runs]


def _in_a_session(root: Path, prefix: Path) -> bool:
    """Whether a run's files lie below ``root/sub-*/ses-*/``."""
    parts = prefix.relative_to(root).parts
    return len(parts) >= 3 and parts[0].startswith("sub-") and parts[1].startswith("ses-")


def _entities(path: Path) -> tuple[str, int, int]:
    """(participant, session, run) from a run's file name, which must agree with its folders."""
    parsed = RunName.parse(path.name)
    if parsed is None or parsed[1] != SIDECAR:
        raise InputError(f"{path}: not a run's file name (expected {RUN_FILE_FORM})")
    name = parsed[0]
    folders = [p.name for p in path.parents]
    if f"sub-{name.participant}" not in folders or not any(re.fullmatch(r"ses-0*" + str(name.session), f)
                                                            for f in folders):
        raise InputError(f"{path}: the file name's sub-{name.participant} ses-{name.session} is not its folders'")
    return name.participant, name.session, name.run


# -- one run ---------------------------------------------------------------------------
def _read_run(path: Path) -> tuple[dict, RunModels, list[str]]:
    participant, session, run = _entities(path)
    sidecar = _sidecar(path)
    table = run_of(path).step_log
    check_step_log(table)
    notes, state = [], "closed"
    if sidecar.get("status") == "running":
        state, sidecar, steps = _read_running(path, table)
    else:
        steps = read_steps(table, running=False)
    get = Fields(path, sidecar)
    for name, value, kind in (("participant", participant, "text"), ("session", session, "int"),
                              ("run", run, "int")):
        if get(name, kind) not in (None, value):
            raise InputError(f"{path}: field {name} is {shown_value(sidecar[name])}, but the file name says {value}")
    status = get("status", "text", required=True)
    if status not in STATUSES:
        raise InputError(f"{path}: field status is {shown_value(status)}, expected one of {', '.join(STATUSES)}")
    if state == "live":
        notes.append(f"{path}: a live run (still being recorded by pid {sidecar.get('recorder_pid', '?')}): "
                     "listed as running and left alone; analyze again when its session has ended")
    elif state == "interrupted":
        notes.append(f"{path}: an interrupted run (status running, its recorder is gone): listed as running; "
                     "driverloop recover closes it as aborted")
    recorded_rows = get("beh_rows", "count")
    if status != "running" and recorded_rows is not None and recorded_rows != len(steps):
        notes.append(f"{table}: {len(steps)} step rows, but its sidecar says beh_rows {recorded_rows}")
    before, bins_before = _profile(path, sidecar, "profile_before")
    after, bins_after = _profile(path, sidecar, "profile_after")
    row = {
        "participant": participant, "session": session, "run": run,
        "block": get("block", "text", required=True), "condition": get("condition", "text", required=True),
        "group": get("group", "int"), "position": get("position", "count"), "practice": get("practice", "flag"),
        "scenario": get("scenario", "text"), "seed": get("seed", "count"), "status": status,
        "recovered": sidecar.get("recovered") not in (None, False), "duration_s": get("duration_s", "number"),
        "steps": len(steps), **_results(get, steps),
        "rms_error_mps2": get.or_else("rms_error_mps2", "number", lambda: _rms(steps["error_mps2"])),
        "saturated_share": get.or_else("saturated_share", "number", lambda: _mean(steps.get("saturated"))),
        "red_violations": get("red_violations", "count"), "collisions": get("collisions", "count"),
        "late_solves": get.or_else("late_solves", "count", lambda: _total(steps.get("late_solve"))),
        "dropped_frames": get("dropped_frames", "count"), "frame_ms_p99": get("frame_ms_p99", "number"),
        "q_max_row_change": q_max_row_change(before, after, bins_before, bins_after),
        "advice": get("advice", "text"), "input": _input(path, sidecar.get("input")),
        "cap_bindings": get.or_else("cap_bindings", "count", lambda: _total(steps.get("cap_bound"))),
        "protocol": get("protocol", "text"), "protocol_source": get("protocol_source", "text"),
    }  # protocol and protocol_source are not RUN_COLUMNS: read_study uses them, the table leaves them out
    return row, RunModels(before, after, bins_before, bins_after), notes


def _sidecar(path: Path) -> dict:
    return read_sidecar(path, MAX_SIDECAR_BYTES)


def _read_running(path: Path, table: Path) -> tuple[str, dict, pd.DataFrame]:
    """A run whose sidecar said running: ``live`` while its recorder holds the lock, else
    ``interrupted`` (or ``closed`` if it closed meanwhile), read under a shared lock
    (:func:`study.recording.files.probe_run`)."""
    with probe_run(path, exclusive=False, max_bytes=MAX_SIDECAR_BYTES) as (state, sidecar):
        return state, sidecar, read_steps(table, running=state != "closed")


def _results(get: Fields, steps: pd.DataFrame) -> dict:
    """distance_m, fuel_ml, mpg and their source: the sidecar's, else the step log's; the
    time driven and the mpg under each fuel model, from the sidecar only."""
    models = {f"mpg_{m}": _model_mpg(get, m) for m in FUEL_MODELS}
    timed = get("travel_time_s", "number") if "travel_time_s" in get.sidecar else None
    extra = {"travel_time_s": math.nan if timed is None else timed, **models}
    if "distance_m" in get.sidecar and "fuel_ml" in get.sidecar:
        distance, fuel, mpg = get("distance_m", "number"), get("fuel_ml", "number"), get("mpg", "number")
        return {"distance_m": distance, "fuel_ml": fuel, "mpg": mpg, "results_source": "sidecar",
                **extra, "mpg_eq2": mpg}
    position, fuel = steps["position_m"].to_numpy(float), steps["fuel_ml"].to_numpy(float)
    if len(steps) < 2 or not (np.isfinite(position[[0, -1]]).all() and np.isfinite(fuel[:-1]).all()):
        return {"distance_m": math.nan, "fuel_ml": math.nan, "mpg": math.nan, "results_source": None, **extra}
    distance, used = float(position[-1] - position[0]), float(fuel[:-1].sum())
    mpg = miles_per_gallon(distance, used)
    return {"distance_m": distance, "fuel_ml": used, "mpg": mpg, "results_source": "beh.tsv", **extra, "mpg_eq2": mpg}


def _model_mpg(get: Fields, model: str) -> float:
    """A run's ``mpg_<model>``: a number, or NaN when absent, null or "not available"."""
    if get.sidecar.get(f"mpg_{model}") == NOT_AVAILABLE:
        return math.nan
    value = get(f"mpg_{model}", "number")
    return math.nan if value is None else value


def _rms(values: pd.Series) -> float:
    x = values.dropna().to_numpy(float)
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def _mean(values: pd.Series | None) -> float:
    x = np.array([]) if values is None else values.dropna().to_numpy(float)
    return float(np.mean(x)) if x.size else math.nan


def _total(values: pd.Series | None):
    return None if values is None else int(values.fillna(0).sum())


def _input(path: Path, value) -> str | None:
    """The input source's description in a few words (``synthetic keyboard (ramp)``)."""
    if value is None or isinstance(value, str):
        return value
    if not isinstance(value, dict):
        raise InputError(f"{path}: field input is {shown_value(value)}, expected an object or a string")
    words = [str(value[k]) for k in ("device", "driver", "name", "mode") if isinstance(value.get(k), str)]
    mode = value.get("keyboard_mode")
    return " ".join(words) + (f" ({mode})" if isinstance(mode, str) else "")


def _profile(path: Path, sidecar: dict, name: str) -> tuple[np.ndarray | None, tuple[float, ...]]:
    """A profile's Q (a square matrix of finite numbers) and its bins, or (None, ())."""
    profile = sidecar.get(name)
    if profile is None:
        return None, ()
    if not isinstance(profile, dict):
        raise InputError(f"{path}: field {name} is {shown_value(profile)}, expected an object with Q and bins_mps2")
    bins = profile.get("bins_mps2", [])
    if not (isinstance(bins, list) and len(bins) <= MAX_BINS and all(is_number(b) for b in bins)):
        raise InputError(f"{path}: field {name}.bins_mps2 is {shown_value(bins)}, expected a list of at most {MAX_BINS} finite numbers")
    q = profile.get("Q")
    if q is None:
        return None, tuple(float(b) for b in bins)
    n = len(q) if isinstance(q, list) else 0
    if n > MAX_BINS:
        raise InputError(f"{path}: field {name}.Q has {n} bins, more than the {MAX_BINS} a profile may have")
    if not (n and all(isinstance(r, list) and len(r) == n and all(is_number(x) for x in r) for r in q)):
        raise InputError(f"{path}: field {name}.Q is {shown_value(q)}, expected a square matrix of finite numbers")
    if bins and len(bins) != n:
        raise InputError(f"{path}: field {name}.Q is {n}x{n}, but its bins_mps2 has {len(bins)} values")
    return np.array(q, dtype=float), tuple(float(b) for b in bins)


def q_max_row_change(before: np.ndarray | None, after: np.ndarray | None, bins_before_mps2: tuple[float, ...],
                     bins_after_mps2: tuple[float, ...]) -> float:
    """max_i 1/2 sum_j |after[i, j] - before[i, j]|, the largest total-variation change of a
    row of Q-hat; NaN when either is absent or the bins changed (docs/design.md §12.1)."""
    if before is None or after is None or before.shape != after.shape:
        return math.nan
    if len(bins_before_mps2) != len(bins_after_mps2) or not np.allclose(bins_before_mps2, bins_after_mps2,
                                                                        rtol=0.0, atol=1e-12):
        return math.nan
    return float(0.5 * np.abs(after - before).sum(axis=1).max())


# -- the study -------------------------------------------------------------------------
def _place_in_sessions(rows: list[dict], practice_names: dict) -> None:
    """Fill ``practice`` and ``position`` where the sidecar lacks them (see the module's docstring);
    ``practice_names``: protocol_source -> its practice block's name, for the protocols that read."""
    sessions = {}
    for row in rows:
        sessions.setdefault((row["participant"], row["session"]), []).append(row)
    for session_rows in sessions.values():
        session_rows.sort(key=lambda r: r["run"])
        first, since_practice = session_rows[0]["run"], 0
        for row in session_rows:
            if row["practice"] is None:
                row["practice"] = (row["position"] == 0 if row["position"] is not None
                                   else row["block"] == practice_names.get(row["protocol_source"], PRACTICE_BLOCK)
                                   or row["run"] == first)
            since_practice = 0 if row["practice"] else since_practice + 1
            if row["position"] is None:
                row["position"] = since_practice


def _table(rows: list[dict]) -> pd.DataFrame:
    runs = pd.DataFrame(rows, columns=[*RUN_COLUMNS, *EXTRA_COLUMNS])
    runs = runs.sort_values(["participant", "session", "run"], kind="stable").reset_index(drop=True)
    for column in _INTS:
        runs[column] = runs[column].astype("int64")
    for column in _NULLABLE_INTS:
        runs[column] = runs[column].astype("Int64")
    for column in ("practice", "recovered"):
        runs[column] = runs[column].astype(bool)
    floats = [c for c in RUN_COLUMNS if c not in (*_INTS, *_NULLABLE_INTS, "practice", "recovered")
              and c not in ("participant", "block", "condition", "scenario", "status", "advice", "input")]
    runs[floats] = runs[floats].astype(float)
    return runs


def _dataset_warnings(root: Path, runs: pd.DataFrame) -> list[str]:
    """The BIDS dataset files missing at the root, and groups that disagree with participants.tsv."""
    notes = [f"{root / name} is missing: not a BIDS dataset (recordings made before driverloop wrote it); "
             "driverloop session writes it" for name in missing_dataset_files(root)]
    path = root / PARTICIPANTS_FILE
    try:
        table = read_participants(path, "its groups were not checked", MAX_TABLE_BYTES)
    except InputError as exc:
        return notes + [str(exc)]
    if table is None:
        return notes
    header, listed = table
    if "group" not in header:
        return notes
    column = header.index("group")
    groups = {row[0]: row[column] for row in listed}
    for participant, theirs in runs.groupby("participant", sort=True)["group"]:
        label = f"sub-{participant}"
        if label not in groups:
            notes.append(f"{path}: lacks {label}, whose runs are recorded")
            continue
        recorded = sorted({int(g) for g in theirs.dropna()})
        listed_group = groups[label]
        if recorded and listed_group != NOT_APPLICABLE and [listed_group] != [str(g) for g in recorded]:
            notes.append(f"{path}: {label}'s group is {listed_group}, but its runs' sidecars say "
                         f"{', '.join(map(str, recorded))}")
    return notes


# -- the protocol ----------------------------------------------------------------------
def _protocols(root: Path, rows: list[dict]) -> tuple[dict, list[str]]:
    """protocol_source -> the :class:`Protocol` it names (None if it does not read), for each
    source the runs name, and one warning per protocol that does not read."""
    names = {}
    for row in rows:
        if row["protocol_source"] is not None:
            names.setdefault(row["protocol_source"], set()).add(row["protocol"])
    protocols, notes = {}, []
    for source, recorded in names.items():
        protocol, note = _read_protocol(root, source)
        if protocol is not None and protocol.name not in recorded:
            shown = ", ".join(sorted(map(str, recorded)))
            protocol, note = None, (f"{source}: names protocol {protocol.name}, but the runs recorded with it say "
                                    f"{shown} (it changed since): its counterbalancing groups are not checked")
        protocols[source] = protocol
        if note:
            notes.append(note)
    named = Counter((row["protocol"], row["protocol_source"]) for row in rows)
    if len(named) > 1:
        shown = ", ".join(f"{name or 'an unnamed protocol'} (protocol_source {source or 'not recorded'}, "
                          f"{count} run{'s' * (count > 1)})" for (name, source), count in sorted(
                              named.items(), key=lambda item: (-item[1], str(item[0]))))
        notes.append(f"the runs name {len(named)} protocols: {shown}; their counterbalancing groups are not checked")
    elif None in {source for _, source in named}:
        notes.append("the runs do not record their protocol_source: their counterbalancing groups are not checked")
    return protocols, notes


def _read_protocol(root: Path, source: str) -> tuple[Protocol | None, str | None]:
    """The protocol ``source`` names (its structure: the fields of :class:`Protocol`) or None
    with a warning. A relative path is tried as given, then relative to ``root``."""
    unchecked = "its counterbalancing groups are not checked"
    given = Path(str(resource(SHIPPED_PROTOCOL))) if source == DEFAULT_PROTOCOL else Path(source)
    candidates = [given] if given.is_absolute() else [given, root / given]
    found = next((p for p in candidates if _exists(p)), None)
    if found is None:
        tried = ("" if given.is_absolute() else
                 f" (a path relative to where driverloop session ran: tried from where analyze runs, {_here()}, "
                 f"and from the recordings root, {root})")
        return None, f"{source}: the runs' protocol file is gone{tried}; {unchecked}"
    try:  # read_toml refuses a folder, a device or a pipe
        return build(Protocol, read_toml(found), str(found)), None
    except (InputError, OSError) as exc:
        return None, f"the runs' protocol does not read: {exc}; {unchecked}"


def _protocol_groups(rows: list[dict], protocols: dict) -> int | None:
    """The counterbalancing groups of the one protocol every run names, else None."""
    named = {(row["protocol"], row["protocol_source"]) for row in rows}
    if len(named) != 1:
        return None
    protocol = protocols.get(named.pop()[1])
    return None if protocol is None else protocol.groups()


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):  # a name too long, a NUL byte: no such file
        return False


def _here() -> str:
    try:
        return str(Path.cwd())
    except OSError:
        return "a folder that is gone"
