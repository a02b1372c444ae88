"""Issue 20's class of bad inputs, ``holds``: what the fixes of issue 20 must keep refusing.

A part of the corpus that ``corpus()`` of ``bad_inputs/run.py`` lists, built with
:mod:`kit` only. Every case is a reproduction of issue 20, turned into a bad
input that must exit 2 with one line and change nothing:

* ``analyze`` of a small valid study (:func:`study_files`) one of whose sidecars holds an
  integer beyond 64 bits, a name of 500 characters, a number of magnitude 1.7e308 or a
  block position beyond the protocol's, or whose run number in a file name has 22 digits;
* ``analyze --out`` a link into the recordings (the recordings are left as they were: no
  temporary folder is made beside where the link leads);
* ``session`` with a protocol seed beyond 2^32 - 1, with a file where a folder of the run
  should be, or refused by a malformed dataset file at the root (and so leaving no lock
  file, which the runner's comparison of the whole folder checks);
* ``recover`` of a crashed run (sidecar ``running``, its lock free) that it cannot finish
  (NaN in the sidecar, a table that is not UTF-8): refused before any run is changed, its
  step log's partial last line included; and ``recover`` of what is neither a run's file
  nor a folder.

Cases that exit 0 by design (a ``$$`` condition drawn as plain text, a session after an
orphan step log taking the next run) are not bad inputs: the tests cover them.
"""

import json
import os
from functools import lru_cache
from pathlib import Path

from kit import SESSION, Case, merged, protocol

KIND = "holds"
LAB = "holds-lab"
"""The recordings root of the ``analyze`` cases (a name no message has by chance)."""
RECORDINGS = "rec"
"""The recordings root of the ``session`` and ``recover`` cases."""
PARTICIPANTS = ("P01", "P02", "P03")
BLOCKS = (("practice", "passive"), ("passive", "passive"), ("personalised", "personalised"),
          ("paper", "paper-smpc"))
"""The study's blocks in the order every participant drives them: (block, condition)."""
BROKEN = ("P02", 3)
"""The run the ``analyze`` cases break: (participant, run number)."""
STEPS = 12
HUGE = 2 ** 64
"""An integer beyond 64 bits: 18446744073709551616."""
UNCHANGED = "nothing was changed"
"""What ``recover`` says when it refuses a run before changing any."""
STEP_HEADER = ("onset_s", "block", "condition", "step", "position_m", "fuel_ml", "error_mps2", "saturated",
               "late_solve")
"""The columns of the study's step logs: the ones ``analyze`` reads, and a few to place them."""


# --------------------------------------------------------------------------- a small valid study


def run_stem(participant: str, run: int) -> str:
    """The start of every file name of a run of session 1, as the recorder names it.

    Parameters
    ----------
    participant : str
        The BIDS label, without ``sub-``.
    run : int
        The run number.

    Returns
    -------
    str
        ``sub-<label>_ses-1_task-ecodrive_run-<run>``.
    """
    from study.recording.bids import RunName
    return RunName(participant, 1, run).stem


def run_path(root: str, participant: str, run: int, suffix: str) -> str:
    """A run's file of session 1 under ``root``, relative to the case's working folder.

    Parameters
    ----------
    root : str
        The recordings root.
    participant : str
        The BIDS label, without ``sub-``.
    run : int
        The run number.
    suffix : str
        ``beh.json``, ``beh.tsv``, ``frames.tsv`` or ``events.tsv``.

    Returns
    -------
    str
        ``<root>/sub-<label>/ses-1/beh/<stem>_<suffix>``.
    """
    return f"{root}/sub-{participant}/ses-1/beh/{run_stem(participant, run)}_{suffix}"


def steps_text(block: str, condition: str, fuel_ml: float) -> str:
    """A step log of :data:`STEPS` rows, 4 m and ``fuel_ml`` a step, errors of +-0.2 m/s^2.

    Parameters
    ----------
    block, condition : str
        The block's name and condition, on every row.
    fuel_ml : float
        The fuel of each step.

    Returns
    -------
    str
        The tab-separated table, its header :data:`STEP_HEADER`, each line ending in a newline.
    """
    lines = ["\t".join(STEP_HEADER)]
    for step in range(STEPS):
        error = 0.2 if step % 2 else -0.2
        cells = (0.5 * step, block, condition, step, 4.0 * step, fuel_ml, error, 0, 0)
        lines.append("\t".join(str(cell) for cell in cells))
    return "\n".join(lines) + "\n"


def sidecar_of(participant: str, number: int, run: int) -> dict:
    """The sidecar of a complete run of the study (its results differ by participant and condition).

    Parameters
    ----------
    participant : str
        The BIDS label, without ``sub-``.
    number : int
        The participant's number (1, 2, ...), which shifts the mpg.
    run : int
        The run number, from 1: the practice block, then the conditions in :data:`BLOCKS`' order.

    Returns
    -------
    dict
        The fields the recorder writes that ``analyze`` reads.
    """
    block, condition = BLOCKS[run - 1]
    mpg = 30.0 + 2.0 * run + 0.7 * number + 0.2 * ((number * run) % 3)
    return {"participant": participant, "session": 1, "run": run, "status": "complete", "block": block,
            "condition": condition, "position": run - 1, "practice": run == 1, "group": 1 + number % 3,
            "scenario": "paper-1", "seed": 100 if run == 1 else 7, "duration_s": 6.0, "beh_rows": STEPS,
            "distance_m": 44.0, "fuel_ml": 4.4, "mpg": round(mpg, 3), "rms_error_mps2": 0.2,
            "saturated_share": 0.0, "red_violations": 0, "collisions": 0, "late_solves": 0,
            "dropped_frames": 0, "frame_ms_p99": 5.0, "advice": "followable",
            "input": {"device": "synthetic", "driver": "pedal"}}


@lru_cache(maxsize=None)
def _study() -> tuple:
    """The files of :func:`study_files`, as a tuple of items (cached: built once per process)."""
    from study.recording.columns import EVENT_COLUMNS, FRAME_COLUMNS
    files = {f"{LAB}/dataset_description.json": json.dumps({"Name": "holds", "BIDSVersion": "1.9.0"}),
             f"{LAB}/participants.tsv": "participant_id\tgroup\n" + "".join(
                 f"sub-{p}\t{1 + n % 3}\n" for n, p in enumerate(PARTICIPANTS, start=1))}
    for number, participant in enumerate(PARTICIPANTS, start=1):
        for run, (block, condition) in enumerate(BLOCKS, start=1):
            files[run_path(LAB, participant, run, "beh.json")] = json.dumps(sidecar_of(participant, number, run))
            files[run_path(LAB, participant, run, "beh.tsv")] = steps_text(block, condition, 0.4)
            files[run_path(LAB, participant, run, "frames.tsv")] = (
                "\t".join(FRAME_COLUMNS) + "\n" + "\t".join(["0.0", "0"] + ["0"] * (len(FRAME_COLUMNS) - 2)) + "\n")
            files[run_path(LAB, participant, run, "events.tsv")] = (
                "\t".join(EVENT_COLUMNS) + "\n0\t0\tblock_start\t\n6\t0\tblock_end\tcomplete\n")
    return tuple(files.items())


def study_files() -> dict:
    """A small valid study under :data:`LAB`, which ``driverloop analyze`` analyzes with exit 0.

    Three participants, each a practice block then passive, personalised and paper-smpc
    blocks on the same lights, with the BIDS dataset files (built once).

    Returns
    -------
    dict
        Relative path -> content, as :class:`kit.Case` takes its files.
    """
    return dict(_study())


def study_with(changes: dict) -> dict:
    """:func:`study_files` with ``changes`` merged into the sidecar of the run :data:`BROKEN`.

    Parameters
    ----------
    changes : dict
        Fields of the sidecar, replaced (or added).

    Returns
    -------
    dict
        The study's files.
    """
    files = study_files()
    key = run_path(LAB, *BROKEN, "beh.json")
    files[key] = json.dumps(merged(json.loads(files[key]), changes))
    return files


def study_renumbered(run: int) -> dict:
    """:func:`study_files` with the sidecar and step log of :data:`BROKEN` named run ``run``.

    Parameters
    ----------
    run : int
        The run number in the two file names (the sidecar's field ``run`` is left as it was).

    Returns
    -------
    dict
        The study's files.
    """
    files = study_files()
    for suffix in ("beh.json", "beh.tsv"):
        old, new = run_path(LAB, *BROKEN, suffix), run_path(LAB, BROKEN[0], run, suffix)
        files[new] = files.pop(old)
    return files


def link(target: str):
    """File content: a symbolic link to ``target`` (relative to the link's folder).

    Parameters
    ----------
    target : str
        Where the link leads.

    Returns
    -------
    callable
        Called with the link's path.
    """
    def make(path: Path) -> None:
        path.symlink_to(target)
    return make


# --------------------------------------------------------------------------- crashed runs


def crashed_run(run: int, sidecar: str | None = None, **tables: bytes) -> dict:
    """A run under :data:`RECORDINGS` whose recorder died mid-line: its sidecar says
    ``running``, nobody holds its lock, and its step log ends in a partial line.

    Parameters
    ----------
    run : int
        The run number (participant P01, session 1).
    sidecar : str, optional
        The sidecar's text (default: a valid running sidecar).
    **tables : bytes
        ``beh``, ``frames`` or ``events``: that table's bytes instead of the recorder's.

    Returns
    -------
    dict
        Relative path -> content.
    """
    from study.recording.columns import BEH_COLUMNS, EVENT_COLUMNS, FRAME_COLUMNS
    if sidecar is None:
        sidecar = json.dumps({"participant": "P01", "session": 1, "run": run, "status": "running", "block": "drive",
                              "condition": "none"})
    rows = ["\t".join(["0.0", "drive", "none", "0"] + ["n/a"] * (len(BEH_COLUMNS) - 4)),
            "\t".join(["0.5", "drive", "none", "1"] + ["n/a"] * (len(BEH_COLUMNS) - 4))]
    beh = ("\t".join(BEH_COLUMNS) + "\n" + "\n".join(rows) + "\n1.0\tdrive\tpartial-li").encode()
    frames = ("\t".join(FRAME_COLUMNS) + "\n" + "\t".join(["0.0", "0"] + ["0"] * (len(FRAME_COLUMNS) - 2))
              + "\n0.01\t1\t0").encode()
    events = ("\t".join(EVENT_COLUMNS) + "\n0\t0\tblock_start\t\n").encode()
    contents = {"beh.json": sidecar, "beh.tsv": tables.get("beh", beh), "frames.tsv": tables.get("frames", frames),
                "events.tsv": tables.get("events", events)}
    return {run_path(RECORDINGS, "P01", run, suffix): content for suffix, content in contents.items()}


def nan_sidecar(run: int, constant: str = "NaN") -> str:
    """The text of a running sidecar holding ``constant`` (``NaN`` or ``Infinity``), which strict JSON lacks.

    Parameters
    ----------
    run : int
        The run number.
    constant : str
        The constant, written as Python's ``json`` writes it.

    Returns
    -------
    str
        The sidecar's text.
    """
    return (f'{{"participant": "P01", "session": 1, "run": {run}, "status": "running", "block": "drive", '
            f'"condition": "none", "x": {constant}}}')


# --------------------------------------------------------------------------- the cases


def analyze_cases() -> list[Case]:
    """``analyze`` of a study with one sidecar or file name beyond its bounds, and ``--out`` linked into it.

    Returns
    -------
    list of Case
        Each names the sidecar (or ``--out``) and what is wrong with it.
    """
    argv = ("analyze", LAB, "--out", "out")
    sidecar = f"{run_stem(*BROKEN)}_beh.json"

    def field(what: str, name: str, value) -> Case:
        return Case(KIND, f"analyze: a sidecar with {what}", argv, (sidecar, f"field {name}"),
                    study_with({name: value}))

    c = [field(f"{name} = 2**64", name, HUGE) for name in ("seed", "run", "group", "position", "red_violations")]
    c += [field("group = -10**20", "group", -10 ** 20),
          field("a condition of 500 characters", "condition", "x" * 500),
          field("a block name of 500 characters", "block", "b" * 500),
          field("mpg = 1.7e308", "mpg", 1.7e308),
          field("position = 1000000", "position", 10 ** 6),
          field("position = 1000000000000", "position", 10 ** 12)]
    huge_run = 2 ** 70
    c.append(Case(KIND, f"analyze: a run's files named _run-{huge_run}_", argv,
                  (f"{run_stem(BROKEN[0], huge_run)}_beh.json", "not a run's file name"),
                  study_renumbered(huge_run)))
    inside = ("--out", "inside the recordings")
    for what, target, out, extra in (
            ("a link to sub-P01", f"{LAB}/sub-P01", "link", ()),
            ("a link to sub-P01, with --overwrite", f"{LAB}/sub-P01", "link", ("--overwrite",)),
            ("a new folder in a link to sub-P01", f"{LAB}/sub-P01", "link/analysis", ()),
            ("a link to a session folder", f"{LAB}/sub-P01/ses-1", "link", ()),
            ("a link to LAB_DIR", LAB, "link", ()),
            ("a link to sub-P01 spelt with a trailing /", f"{LAB}/sub-P01", "link/", ())):
        c.append(Case(KIND, f"analyze --out {what}", (*argv[:3], out, *extra), inside,
                      {**study_files(), "link": link(target)}))
    return c


def session_cases() -> list[Case]:
    """``session`` refused before it records: a protocol seed beyond 2^32 - 1, a file in the
    way of the run's folder, a malformed dataset file at the root (no lock file left).

    Returns
    -------
    list of Case
        Each names the file or key at fault.
    """
    sess = (*SESSION, "--out", RECORDINGS)
    c = [Case(KIND, "session: a protocol block with seed = 2**64", (*sess[:-2], "--protocol", "p.toml", *sess[-2:]),
              ("p.toml", "seed"), {"p.toml": protocol(block=0, seed=HUGE)}),
         Case(KIND, "session: a protocol practice with seed = 2**64", (*sess[:-2], "--protocol", "p.toml",
                                                                       *sess[-2:]),
              ("p.toml", "seed"), {"p.toml": protocol(block=-1, seed=HUGE)})]
    for in_the_way in ("sub-P01", "sub-P01/ses-1", "sub-P01/ses-1/beh"):
        c.append(Case(KIND, f"session: a file where {in_the_way} should be a folder", sess,
                      (f"{RECORDINGS}/{in_the_way}", "a file is in the way"),
                      {f"{RECORDINGS}/{in_the_way}": "not a folder\n"}))
    participants = f"{RECORDINGS}/participants.tsv"
    for what, content in (("not a participants table", "not a participants table\n"),
                          ("a ragged row", "participant_id\tgroup\nsub-P01\n"),
                          ("a group that is not a number", "participant_id\tgroup\nsub-P01\tx\n"),
                          ("Latin-1 bytes", "participant_id\tgroup\nsub-Caf\xe9\t1\n".encode("latin-1"))):
        c.append(Case(KIND, f"session: a participants.tsv with {what}, and no lock file left", sess,
                      (participants,), {participants: content}))
    description = f"{RECORDINGS}/dataset_description.json"
    for what, content in (("a JSON list", "[]"), ("not JSON", '{"Name": ')):
        c.append(Case(KIND, f"session: a dataset_description.json that is {what}, and no lock file left", sess,
                      (description,), {description: content}))
    return c


def recover_cases() -> list[Case]:
    """``recover`` of crashed runs it cannot finish, and of what is neither a run's file nor a folder.

    Returns
    -------
    list of Case
        Each names the file at fault; none of the runs, the healthy crashed run beside
        the bad one included, may be changed.
    """
    argv = ("recover", RECORDINGS)
    sidecar1, sidecar2 = (f"{run_stem('P01', run)}_beh.json" for run in (1, 2))
    bad_utf8 = b"onset_s\tframe\n0.0\t0\n\xff\xfe\n"
    c = [Case(KIND, "recover: a crashed run whose sidecar holds NaN", argv, (sidecar1, "NaN", UNCHANGED),
              crashed_run(1, nan_sidecar(1))),
         Case(KIND, "recover: a crashed run whose sidecar holds Infinity", argv, (sidecar1, "Infinity", UNCHANGED),
              crashed_run(1, nan_sidecar(1, "Infinity"))),
         Case(KIND, "recover: a crashed run whose sidecar holds NaN, given its sidecar",
              ("recover", run_path(RECORDINGS, "P01", 1, "beh.json")), (sidecar1, "NaN", UNCHANGED),
              crashed_run(1, nan_sidecar(1))),
         Case(KIND, "recover: a crashed run that can be closed, then one whose sidecar holds NaN", argv,
              (sidecar2, "NaN", UNCHANGED), {**crashed_run(1), **crashed_run(2, nan_sidecar(2))})]
    for table in ("frames", "events", "beh"):
        c.append(Case(KIND, f"recover: a crashed run whose _{table}.tsv is not UTF-8", argv,
                      (f"{run_stem('P01', 1)}_{table}.tsv", "not UTF-8", UNCHANGED), crashed_run(1, **{table: bad_utf8})))
    c.append(Case(KIND, "recover: a crashed run that can be closed, then one whose _frames.tsv is not UTF-8", argv,
                  (f"{run_stem('P01', 2)}_frames.tsv", "not UTF-8", UNCHANGED),
                  {**crashed_run(1), **crashed_run(2, frames=bad_utf8)}))
    neither = "not a run's file nor a folder"
    c += [Case(KIND, "recover /dev/null", ("recover", "/dev/null"), ("/dev/null", neither)),
          Case(KIND, "recover a named pipe", ("recover", "pipe"), ("pipe", neither), {"pipe": os.mkfifo}),
          Case(KIND, "recover a broken link", ("recover", "gone"), ("gone", (neither, "no such file or folder")),
               {"gone": link("no-such-run")})]
    return c


def holds() -> list[Case]:
    """Class ``holds``: issue 20's reproductions, each a bad input refused in one line with nothing changed.

    Returns
    -------
    list of Case
        The ``analyze`` cases, then the ``session`` cases, then the ``recover`` cases.
    """
    return analyze_cases() + session_cases() + recover_cases()
