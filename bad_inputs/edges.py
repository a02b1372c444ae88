"""Issue 31's classes of bad input: the edges that came with the cohort, the planned advice
and the protocol's newest keys.

A part of the corpus that ``corpus()`` of ``bad_inputs/run.py`` lists, built with
:mod:`kit` only. Its classes: ``short-block`` (blocks shorter than one control
step), ``scheduler`` (addresses Dask cannot use; a port that sends garbage is
``tests/test_scheduler_address.py``'s, as it needs a listener), ``cohort-record`` (a
tampered ``code/driverloop-cohort.json``), ``cohort-places`` (locks and staging folders
that are not what they should be, dataset files a participant cannot be listed in, roots
inside a dataset's participant folder), ``protocol-bounds`` (400-digit integers, numbers
that would reach a sidecar unbounded, text the HUD cannot draw, TOML bombs) and
``step-flags`` (a step log's 0/1 columns holding other numbers). Each must exit 2 with one
line naming the flag, key or file, and leave its folder as it was.
"""

import json
import os
import re

from kit import FOLDER, ROOT, Case, protocol, protocol_doc, toml_document

COHORT = ("cohort", "--synthetic", "perfect", "--participants", "1", "--duration", "0.5", "--workers", "1")
SESSION = ("session", "--participant", "P01", "--headless", "--synthetic", "perfect", "--duration", "0.5")
RECORD = "C/code/driverloop-cohort.json"
A_HASH = "0" * 64
HUGE = "1" + "0" * 399
DEFAULT = (ROOT / "data" / "protocols" / "default.toml").read_text()


def short_blocks() -> list[Case]:
    """Blocks shorter than one control step (0.5 s), through every path that runs one."""
    k = "short-block"
    return [
        Case(k, "session --duration 0.25", (*SESSION[:-1], "0.25", "--out", "out"), ("--duration", "0.5")),
        Case(k, "session --duration 1e-9, a literal reader", (
            "session", "--participant", "P01", "--headless", "--synthetic", "keyboard", "--keyboard-reading",
            "literal", "--duration", "1e-9", "--out", "out"), ("--duration",)),
        Case(k, "session --advice planned --duration 0.4", (*SESSION[:-1], "0.4", "--advice", "planned", "--out",
                                                           "out"), ("--duration",)),
        Case(k, "cohort --duration 0.25 --advice planned", (*COHORT[:-3], "0.25", "--advice", "planned", "--workers",
                                                            "1", "--out", "C"), ("--duration",)),
        Case(k, "a protocol whose practice is shorter than a step", ("session", "--participant", "P01", "--headless",
                                                                     "--synthetic", "perfect", "--protocol", "p.toml",
                                                                     "--out", "out"),
             ("p.toml", "practice.duration_s"), {"p.toml": protocol(block=-1, duration_s=0.1)}),
    ]


def scheduler() -> list[Case]:
    """``--scheduler`` addresses refused before Dask sees them."""
    k, run = "scheduler", ("cohort", "--synthetic", "perfect", "--participants", "1")
    return [Case(k, what, (*run, "--scheduler", address, "--out", "C"), ("--scheduler",)) for what, address in (
        ("tls:// without certificates", "tls://127.0.0.1:8786"),
        ("a host of 300 characters", "tcp://" + "a" * 300 + ":8786"),
        ("a label of 64 characters", "tcp://" + "b" * 64 + ".example:8786"),
        ("an empty label", "tcp://a..b:8786"),
        ("a websocket scheme", "ws://127.0.0.1:8786"),
        ("port 0", "tcp://127.0.0.1:0"))]


def record(text: str):
    """Files: a cohort root whose record holds ``text``."""
    return {RECORD: text}


def cohort_record() -> list[Case]:
    """A tampered cohort record: refused, saying how to start afresh."""
    k = "cohort-record"
    configured = lambda value: '{"participants": {"P01": "%s"}, "configurations": {"%s": %s}}' % (A_HASH, A_HASH, value)
    return [Case(k, what, (*COHORT, "--out", "C"), ("driverloop-cohort.json", "start afresh"), record(text))
            for what, text in (
                ("configurations as a list", '{"participants": {}, "configurations": []}'),
                ("configurations null", '{"participants": {}, "configurations": null}'),
                ("participants null", '{"participants": null}'),
                ("a NaN in a configuration", configured('{"duration_s": NaN}')),
                ("1e309 in a configuration", configured('{"duration_s": 1e309}')),
                ("a configuration under another's hash", configured('{"duration_s": 2.0}')),
                ("a configuration that is a list", configured("[1, 2]")),
                ("a participant label with a path", '{"participants": {"../P01": "%s"}}' % A_HASH))]


def dangling_lock(cwd) -> None:
    (cwd / "C").mkdir(exist_ok=True)
    os.symlink(cwd / "nowhere", cwd / "C" / ".driverloop-cohort.lock")


def fifo_dictionary(cwd) -> None:
    (cwd / "C").mkdir(exist_ok=True)
    os.mkfifo(cwd / "C" / "task-ecodrive_events.json")


def outer_dataset() -> dict:
    return {"D/dataset_description.json": json.dumps({"Name": "another", "BIDSVersion": "1.9.0"}),
            "D/sub-P01/ses-1": FOLDER}


def cohort_places() -> list[Case]:
    """Places a cohort or session must refuse before it creates anything."""
    k, run = "cohort-places", (*COHORT, "--out", "C")
    return [
        Case(k, "the cohort lock is a folder", run, (".driverloop-cohort.lock",), {"C/.driverloop-cohort.lock": FOLDER}),
        Case(k, "the cohort lock is a dangling link", run, (".driverloop-cohort.lock",), mutate=dangling_lock),
        Case(k, "the staging folder is a file", run, (".driverloop-cohort-staging",),
             {"C/.driverloop-cohort-staging": "a file\n"}),
        Case(k, "the dataset lock is a folder", run, (".driverloop.lock",), {"C/.driverloop.lock": FOLDER}),
        Case(k, "participants.tsv lists the participant in another group", run, ("participants.tsv",),
             {"C/participants.tsv": "participant_id\tgroup\nsub-P01\t3\n"}),
        Case(k, "dataset_description.json is not JSON", run, ("dataset_description.json",),
             {"C/dataset_description.json": "{not json"}),
        Case(k, "a data dictionary is a FIFO", run, ("task-ecodrive_events.json",), mutate=fifo_dictionary),
        Case(k, "a cohort root inside another dataset's participant", (*COHORT, "--out", "D/sub-P01"), ("sub-P01",),
             outer_dataset()),
        Case(k, "a cohort root inside a session of another dataset", (*COHORT, "--out", "D/sub-P01/ses-1"),
             ("sub-P01",), outer_dataset()),
        Case(k, "a session root inside another dataset's participant", (*SESSION, "--out", "D/sub-P02"), ("sub-P02",),
             outer_dataset()),
    ]


def with_key(key: str, value: str) -> str:
    """The default protocol with the top-level ``key`` set to the TOML ``value``."""
    return re.sub(rf"^{key} = [^\n#]*", f"{key} = {value}", DEFAULT, count=1, flags=re.M)


def protocol_bounds() -> list[Case]:
    """Protocol numbers and text, bounded where the TOML is read, and TOML bombs."""
    k, run = "protocol-bounds", (*SESSION, "--protocol", "p.toml", "--out", "out")
    cases = [Case(k, f"{key} of 400 digits", run, ("p.toml", key), {"p.toml": with_key(key, HUGE)})
             for key in ("marker_share", "fuel_count_s", "prior_strength", "look_past_s")]
    margin = DEFAULT.replace('"controller.target.opening_margin_s=3.0"', f'"controller.target.opening_margin_s={HUGE}"')
    bombs = {"a 150,000-part dotted key": "a" + ".a" * 150_000 + " = 1\n",
             "30,000 planner settings": re.sub(r"^planner_settings = \[.*?\]\n", "planner_settings = ["
                                               + ",".join(['"controller.mpc.tree.k=16"'] * 30_000) + "]\n",
                                               DEFAULT, count=1, flags=re.M | re.S),
             "60,000 keys": "".join(f"k{i} = 1\n" for i in range(60_000))}
    cases += [
        Case(k, "planner_settings.opening_margin_s of 400 digits", (*COHORT, "--protocol", "p.toml", "--out", "C"),
             ("p.toml", "opening_margin_s"), {"p.toml": margin}),
        Case(k, "prior_strength 1e20", run, ("p.toml", "prior_strength"), {"p.toml": with_key("prior_strength", "1e20")}),
        Case(k, "lead_vehicle_gap_m 1e300", run, ("p.toml", "lead_vehicle_gap_m"),
             {"p.toml": with_key("lead_vehicle_gap_m", "1e300")}),
        Case(k, "instructions with a NUL", run, ("p.toml", "instructions"),
             {"p.toml": toml_document(protocol_doc(practice={"instructions": "a\u0000b"}))}),
        Case(k, "instructions of 3 MB", run, ("p.toml", "instructions"),
             {"p.toml": toml_document(protocol_doc(practice={"instructions": "x" * 3_000_000}))}),
        *(Case(k, what, run, ("p.toml",), {"p.toml": text}, timeout_s=30) for what, text in bombs.items()),
    ]
    return cases


def step_flags() -> list[Case]:
    """A step log's 0/1 columns (``cap_bound``, ``late_solve``, ``saturated``) holding other numbers."""
    k = "step-flags"
    prefix = "lab/sub-P01/ses-1/beh/sub-P01_ses-1_task-ecodrive_run-1"
    header = "onset_s\tblock\tcondition\tstep\tposition_m\tfuel_ml\terror_mps2\tcap_bound\tlate_solve\n"
    sidecar = json.dumps({"participant": "P01", "session": 1, "run": 1, "block": "practice", "condition": "passive",
                          "status": "complete"})

    def run(rows: str) -> dict:
        return {f"{prefix}_beh.json": sidecar, f"{prefix}_beh.tsv": header + rows,
                f"{prefix}_events.tsv": "onset\tduration\ttrial_type\tdetail\n",
                f"{prefix}_frames.tsv": "onset_s\tframe\n0.0\t0\n"}

    return [Case(k, what, ("analyze", "lab", "--out", "results"), ("beh.tsv", column), run(rows))
            for what, column, rows in (
                ("a negative cap_bound", "cap_bound", "0\tb\tc\t0\t0\t0.4\t0.1\t0\t0\n0.5\tb\tc\t1\t5\t0.4\t0.1\t-1\t0\n"),
                ("a late_solve of 2", "late_solve", "0\tb\tc\t0\t0\t0.4\t0.1\t0\t2\n"))]


def edges() -> list[Case]:
    """Every case of issue 31's classes."""
    return short_blocks() + scheduler() + cohort_record() + cohort_places() + protocol_bounds() + step_flags()
