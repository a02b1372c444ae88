"""Issue 12's class of bad inputs, ``analysis``: recordings that ``driverloop analyze``
refuses, its flags, and ``driverloop session --error-scale`` values (a part of the corpus
that ``corpus()`` of ``bad_inputs/run.py`` lists; built with :mod:`kit`).

A valid small recording (three participants, a practice block and the three conditions
each, with the real columns) is built once; each case breaks one run of it, or a flag.
"""

import json
import os
import re
import subprocess
import sys
from functools import lru_cache
from pathlib import Path
from typing import Callable

from kit import (FOLDER, ROOT, SESSION, TAKEN, Case, deep_list, deep_object, errors_tsv, merged, protocol_doc,
                           toml_document)


LAB = "lab-data"
"""The recordings root of the ``analysis`` cases (a name no message has by chance)."""
BAD = "sub-P02_ses-1_task-ecodrive_run-3"
"""The run the cases break: the second participant's second experimental block."""
LAB_PARTICIPANTS = ("P01", "P02", "P03")
LAB_STEPS = 20
LAB_BINS = [-0.3, 0.0, 0.3]
LAB_Q = [[0.6, 0.3, 0.1], [0.2, 0.6, 0.2], [0.1, 0.3, 0.6]]
LAB_MPG = {"passive": 40.0, "personalised": 43.0, "paper-smpc": 41.5}


def run_prefix(participant: str = "P02", run: int = 3, older_layout: bool = False) -> str:
    """A run's files without their ``_beh.json``/``_beh.tsv`` ending, relative to the working folder."""
    folder = f"{LAB}/sub-{participant}/ses-1" + ("" if older_layout else "/beh")
    from study.recording.bids import RunName
    return f"{folder}/{RunName(participant, 1, run).stem}"


def step_log(steps: int = LAB_STEPS, block: str = "b", condition: str = "passive") -> str:
    """A step log with the recorder's columns: 5 m and 0.4 ml a step, errors of +-0.3 m/s^2."""
    from study.recording.columns import BEH_COLUMNS
    rows = []
    for i in range(steps):
        error = 0.3 * (-1) ** i
        row = {"onset_s": 0.5 * i, "block": block, "condition": condition, "step": i, "position_m": 5.0 * i,
               "speed_mps": 10.0, "advised_control_mps2": 0.0, "applied_control_mps2": error, "error_mps2": error,
               "error_bin": 2 if error > 0 else 0, "target_speed_mps": 10.0, "fuel_ml": 0.4,
               "advised_speed_mps": 10.0, "next_light": 1, "light_phase": "green", "light_countdown_s": 20.0 - i,
               "solve_ms": 3.0, "late_solve": 0, "advised_band_low_mps": 9.0, "advised_band_high_mps": 11.0,
               "preview_s": 2.0, "cue": "hold", "residual_mps2": error, "saturated": int(i % 4 == 0),
               "driver_model": "population"}
        rows.append("\t".join(str(row.get(c, "n/a")) for c in BEH_COLUMNS))
    return "\n".join(["\t".join(BEH_COLUMNS), *rows]) + "\n"


@lru_cache(maxsize=None)
def _lab(older_layout: bool) -> tuple:
    from study.lab.protocol import load_protocol
    from study.recording.columns import EVENT_COLUMNS, FRAME_COLUMNS
    protocol = load_protocol(None)
    files = {f"{LAB}/dataset_description.json": json.dumps({"Name": "case", "BIDSVersion": "1.9.0"}),
             f"{LAB}/participants.tsv": "participant_id\tgroup\n", f"{LAB}/README.md": "# case\n"}
    for number, participant in enumerate(LAB_PARTICIPANTS, start=1):
        group, order = protocol.order_for(number)
        order = tuple(b for b in order if b.condition != "none")  # the three advised conditions: none is not in it
        files[f"{LAB}/participants.tsv"] += f"sub-{participant}\t{group}\n"
        for position, block in enumerate((protocol.practice, *order)):
            run = position + 1
            mpg = 30.0 if position == 0 else LAB_MPG[block.condition] + number + 0.3 * ((number + position) % 3)
            sidecar = {
                "participant": participant, "session": 1, "run": run, "status": "complete", "block": block.name,
                "condition": block.condition, "position": position, "practice": position == 0, "group": group,
                "participant_number": number, "protocol": protocol.name, "protocol_source": "default",
                "scenario": block.scenario, "seed": block.seed, "duration_s": 10.0, "software_version": "case",
                "input": {"device": "synthetic", "driver": "pedal"}, "advice": "followable",
                "beh_rows": LAB_STEPS, "distance_m": 95.0, "fuel_ml": 7.6, "mpg": mpg, "rms_error_mps2": 0.3,
                "late_solves": 0, "dropped_frames": 0, "frame_ms_p50": 1.0, "frame_ms_p99": 4.0,
                "red_violations": 0, "collisions": 0, "saturated_share": 0.25,
                "profile_before": {"Q": LAB_Q, "counts": [[0] * 3] * 3, "bins_mps2": LAB_BINS, "bins_source": "case"},
                "profile_after": {"Q": LAB_Q, "counts": [[1] * 3] * 3, "bins_mps2": LAB_BINS, "bins_source": "case"}}
            prefix = run_prefix(participant, run, older_layout)
            files[f"{prefix}_beh.json"] = json.dumps(sidecar)
            files[f"{prefix}_beh.tsv"] = step_log(block=block.name, condition=block.condition)
            files[f"{prefix}_frames.tsv"] = "\t".join(FRAME_COLUMNS) + "\n0.0\t0\t0\t0\t0\t10\t0\t16\t0\n"
            files[f"{prefix}_events.tsv"] = ("\t".join(EVENT_COLUMNS) + "\n0\t0\tblock_start\t\n"
                                             "10\t0\tblock_end\tcomplete\n")
    return tuple(files.items())


def lab(older_layout: bool = False) -> dict:
    """A valid small recordings root: three participants of the shipped protocol, a practice
    block and its three advised conditions each (its block without advice left out), with the recorder's columns (built once)."""
    return dict(_lab(older_layout))


def lab_with(changes: dict | None = None, drop: tuple = (), run: str | None = None, **files) -> dict:
    """:func:`lab` with the sidecar of ``run`` (default :data:`BAD`) changed: ``changes``
    merged in, ``drop`` fields removed; ``files``: ``beh_json``/``beh_tsv`` replaced (None: removed)."""
    out = lab()
    prefix = f"{LAB}/sub-P02/ses-1/beh/{run or BAD}"
    if changes or drop:
        sidecar = json.loads(out[f"{prefix}_beh.json"])
        sidecar = {k: v for k, v in merged(sidecar, changes or {}).items() if k not in drop}
        out[f"{prefix}_beh.json"] = json.dumps(sidecar)
    for name, content in files.items():
        key = f"{prefix}_{name.replace('_', '.')}"
        if content is None:
            out.pop(key)
        else:
            out[key] = content
    return out


def driverloop_argv() -> list[str]:
    binary = ROOT / ".venv" / "bin" / "driverloop"
    return [str(binary)] if binary.exists() else [sys.executable, "-m", "study.cli"]


def earlier_analysis(out: str = "out", then: Callable | None = None) -> Callable:
    """A mutation: a real analysis of :data:`LAB` into ``out`` (then ``then``), before the case runs."""
    def mutate(cwd: Path) -> None:
        env = {**os.environ, "MPLBACKEND": "Agg", "TMPDIR": str(cwd.parents[3] / "tmp")}
        subprocess.run([*driverloop_argv(), "analyze", LAB, "--out", out], cwd=cwd, env=env, check=True,
                       capture_output=True, timeout=300)
        if then is not None:
            then(cwd)
    return mutate


def sized(text: str, size: int, pad: str) -> Callable:
    """A file of ``text`` then ``pad`` up to ``size`` bytes (``pad`` ``"\0"``: a sparse file)."""
    def write(path: Path) -> None:
        path.write_text(text, encoding="utf-8")
        if pad == "\0":
            os.truncate(path, size)
        else:
            with open(path, "a", encoding="utf-8") as handle:
                handle.write(pad * (size - len(text.encode())))
    return write


def square(bins: int) -> dict:
    """Sidecar fields: a uniform Q-hat of ``bins`` bins before and after the block."""
    profile = {"Q": [[round(1 / bins, 6)] * bins] * bins, "counts": [[0] * bins] * bins,
               "bins_mps2": [round(-1 + 2 * i / (bins - 1), 6) for i in range(bins)], "bins_source": "case"}
    return {"profile_before": profile, "profile_after": profile}


def analysis() -> list[Case]:
    """``driverloop analyze`` over recordings that are not a study, and ``session --error-scale``."""
    from drivermodel.fitting import MAX_BINS
    from study.analysis.runs import MAX_SIDECAR_BYTES, MAX_TABLE_BYTES
    k = "analysis"
    A = ("analyze", LAB, "--out", "out")
    beh_json, beh_tsv = f"{BAD}_beh.json", f"{BAD}_beh.tsv"
    good_json = lab()[f"{run_prefix()}_beh.json"]
    good_tsv = lab()[f"{run_prefix()}_beh.tsv"]
    header, first, *rest = good_tsv.splitlines(keepends=True)

    def field_case(what, changes=None, name=None, drop=()):
        return Case(k, f"a sidecar with {what}", A, (beh_json, name or next(iter(changes))), lab_with(changes, drop))

    def table_case(what, content, *names):
        return Case(k, f"a step log with {what}", A, (beh_tsv, *names), lab_with(beh_tsv=content))

    def replaced(column: str, value: str, line: int = 3) -> str:
        lines = good_tsv.splitlines(keepends=True)
        cells = lines[line - 1].rstrip("\n").split("\t")
        cells[header.rstrip("\n").split("\t").index(column)] = value
        lines[line - 1] = "\t".join(cells) + "\n"
        return "".join(lines)

    moved = {key.replace(f"{LAB}/sub-P02/ses-1/beh/{BAD}", f"{LAB}/sub-P01/ses-1/beh/{BAD}"): value
             for key, value in lab().items()}
    twice = {**lab(), **{key.replace("/beh/", "/"): value for key, value in lab().items() if BAD in key}}
    q_not_square = {"profile_before": {"Q": [[0.5, 0.5], [0.2, 0.8], [0.1, 0.9]]}}
    c = [
        Case(k, "LAB_DIR that does not exist", ("analyze", "no-such-lab", "--out", "out"), ("no-such-lab",)),
        Case(k, "LAB_DIR a file", ("analyze", "lab-data.tsv", "--out", "out"), ("lab-data.tsv",),
             {"lab-data.tsv": errors_tsv()}),
        Case(k, "LAB_DIR an empty folder", ("analyze", "empty-lab", "--out", "out"), ("empty-lab",),
             {"empty-lab": FOLDER}),
        Case(k, "LAB_DIR with dataset files and an empty session, no runs", A, (LAB,),
             {**{key: v for key, v in lab().items() if "/sub-" not in key}, f"{LAB}/sub-P01/ses-1/beh": FOLDER}),
        Case(k, "LAB_DIR ''", ("analyze", "", "--out", "out"), ("LAB_DIR",)),
        Case(k, "a step log without its sidecar", A, (beh_tsv,), lab_with(beh_json=None)),
        Case(k, "a sidecar without its step log", A, (beh_tsv,), lab_with(beh_tsv=None)),
        Case(k, "a sidecar that is a folder", A, (beh_json,), lab_with(beh_json=FOLDER)),
        Case(k, "a sidecar that is a link to /dev/zero", A, (beh_json,),
             lab_with(beh_json=lambda path: path.symlink_to("/dev/zero"))),
        Case(k, "a step log that is a link to /dev/zero", A, (beh_tsv,),
             lab_with(beh_tsv=lambda path: path.symlink_to("/dev/zero"))),
        Case(k, "a sidecar that is a named pipe", A, (beh_json,), lab_with(beh_json=lambda path: os.mkfifo(path))),
        Case(k, "a session --protocol that is /dev/zero", (*SESSION, "--protocol", "/dev/zero", "--out", "out"),
             ("/dev/zero",)),
        Case(k, "a step log that is a folder", A, (beh_tsv,), lab_with(beh_tsv=FOLDER)),
        Case(k, "a sidecar that is not JSON", A, (beh_json,), lab_with(beh_json=good_json[:50])),
        Case(k, "a sidecar that is a JSON list", A, (beh_json,), lab_with(beh_json="[1, 2]")),
        Case(k, "a sidecar that is NaN", A, (beh_json,), lab_with(beh_json="NaN")),
        Case(k, "a sidecar nested 100000 deep", A, (beh_json,), lab_with(beh_json=deep_list(100000))),
        Case(k, "a sidecar whose input is nested 100000 deep", A, (beh_json,),
             lab_with(beh_json=good_json.replace('{"device": "synthetic", "driver": "pedal"}', deep_object(100000)))),
        Case(k, "a sidecar over the size limit", A, (beh_json,),
             lab_with(beh_json=sized(good_json, MAX_SIDECAR_BYTES + 1, " "))),
        Case(k, "a sidecar that is not UTF-8", A, (beh_json,),
             lab_with(beh_json=good_json.replace('"case"', '"caf\xe9"').encode("latin-1"))),
        Case(k, "a sidecar with a 5000-digit seed", A, (beh_json,),
             lab_with(beh_json=re.sub(r'"seed": \d+', '"seed": ' + "1" * 5000, good_json))),
        Case(k, "a sidecar with mpg NaN", A, (beh_json, "mpg"),
             lab_with(beh_json=re.sub(r'"mpg": [0-9.]+', '"mpg": NaN', good_json))),
        Case(k, "a sidecar with distance_m Infinity", A, (beh_json, "distance_m"),
             lab_with(beh_json=re.sub(r'"distance_m": [0-9.]+', '"distance_m": Infinity', good_json))),
        field_case("mpg a string", {"mpg": "41.5"}),
        field_case("seed a float", {"seed": 1.5}),
        field_case("condition null", {"condition": None}),
        field_case("status finished", {"status": "finished"}),
        field_case("practice 'yes'", {"practice": "yes"}),
        field_case("position -1", {"position": -1}),
        field_case("input a number", {"input": 3}),
        field_case("Q not square", q_not_square, name="profile_before"),
        field_case("Q 3x3 on 4 bins", {"profile_after": {"bins_mps2": [-0.3, -0.1, 0.1, 0.3]}}, name="profile_after"),
        field_case(f"a Q of {MAX_BINS + 1} bins (a profile has at most {MAX_BINS})", square(MAX_BINS + 1),
                   name="profile_before"),
        Case(k, "a participant's every sidecar with a Q of 400 bins", A, ("sub-P02", ("profile_before", "Q")),
             {**lab(), **{key: json.dumps(merged(json.loads(value), square(400))) for key, value in lab().items()
                          if "sub-P02_" in key and key.endswith("_beh.json")}}),
        field_case("a string among the bins", {"profile_after": {"bins_mps2": [-0.3, "a", 0.3]}}, name="bins_mps2"),
        field_case("profile_before a list", {"profile_before": [1, 2]}),
        field_case("a participant other than its file name's", {"participant": "P09"}),
        field_case("a run other than its file name's", {"run": 7}),
        Case(k, "a run's file name naming another participant than its folder", A, (beh_json,), moved),
        Case(k, "a run recorded twice (beh/ and the older layout)", A, (beh_json,), twice),
        Case(k, "a run's file name with run-x", A, ("run-x_beh.json",),
             {**lab(), LAB + "/sub-P02/ses-1/beh/sub-P02_ses-1_task-ecodrive_run-x_beh.json": good_json}),
        table_case("a ragged row", header + first + "1\t2\n" + "".join(rest)),
        table_case("no position_m column", good_tsv.replace("position_m", "pos_m", 1), "position_m"),
        table_case("a column named twice", good_tsv.replace("speed_mps", "fuel_ml", 1), "fuel_ml"),
        table_case("fuel_ml abc", replaced("fuel_ml", "abc"), "fuel_ml"),
        table_case("error_mps2 inf", replaced("error_mps2", "inf"), "error_mps2"),
        table_case("Latin-1 bytes", replaced("block", "caf\xe9").encode("latin-1")),
        table_case("over the size limit (sparse)", sized(good_tsv, MAX_TABLE_BYTES + 1, "\0")),
        Case(k, "the older layout (no beh/): a ragged row", A, (beh_tsv,),
             {**lab(older_layout=True), f"{run_prefix(older_layout=True)}_beh.tsv": header + "1\t2\n"}),
        Case(k, "an interrupted run (status running) with position_m abc", A, (beh_tsv, "position_m"),
             lab_with({"status": "running"}, beh_tsv=replaced("position_m", "abc"))),
        Case(k, "--out an existing file", (*A[:3], "taken.txt"), ("--out",), {**lab(), **TAKEN}),
        Case(k, "--out ''", (*A[:3], ""), ("--out",), lab()),
        Case(k, "--out inside sub-*", (*A[:3], f"{LAB}/sub-P01/analysis"), ("--out",), lab()),
        Case(k, "--out equal to LAB_DIR", (*A[:3], LAB), ("--out",), lab()),
        Case(k, "--out equal to LAB_DIR, spelt with a trailing ./", (*A[:3], f"./{LAB}/."), ("--out",), lab()),
        Case(k, "--out holding an earlier analysis, without --overwrite", A, (("--out", "--overwrite"),), lab(),
             mutate=earlier_analysis(), timeout_s=60),
        Case(k, "--out holding an earlier analysis, another --contrast, without --overwrite",
             (*A, "--contrast", "personalised-paper-smpc"), (("--out", "--overwrite"),), lab(),
             mutate=earlier_analysis(), timeout_s=60),
        Case(k, "--overwrite an earlier analysis after a sidecar turned malformed", (*A, "--overwrite"), (beh_json,),
             lab(), mutate=earlier_analysis(then=lambda cwd: (cwd / f"{run_prefix()}_beh.json").write_text("[]")),
             timeout_s=60),
        Case(k, "--overwrite an earlier analysis with --contrast bogus-passive", (*A, "--overwrite", "--contrast",
                                                                                 "bogus-passive"),
             ("--contrast",), lab(), mutate=earlier_analysis(), timeout_s=60),
    ]
    c += [Case(k, f"--contrast {what}", (*A, f"--contrast={text}"), ("--contrast",), lab())
          for what, text in (("of an unknown condition", "personalised-bogus"), ("passive-passive", "passive-passive"),
                             ("'-'", "-"), ("''", ""), ("of a condition not in the study", "none-passive"),
                             ("without '-'", "passive"))]
    s = ("session", "--participant", "P01", "--headless", "--synthetic", "pedal", "--duration", "1")
    c += [Case(k, f"session --error-scale {value}", (*s, "--error-scale", value, "--out", "out"), ("--error-scale",))
          for value in ("bogus=2", "passive=0", "passive=11", "passive=x", "passive", "passive=nan")]
    c += [Case(k, f"session --error-scale with --synthetic {who}", ("session", "--participant", "P01", "--headless",
                                                                     "--synthetic", who, "--duration", "1",
                                                                     "--error-scale", "passive=2", "--out", "out"),
               ("--error-scale",)) for who in ("perfect", "markov:paper-scenario-1", "human")]
    c += [Case(k, "session --error-scale of one condition twice", (*s, "--error-scale", "passive=2", "--error-scale",
                                                                   "passive=3", "--out", "out"), ("--error-scale",)),
          Case(k, "session --error-scale without --synthetic", ("session", "--participant", "P01", "--duration", "1",
                                                                "--error-scale", "passive=2", "--out", "out"),
               ("--error-scale",)),
          Case(k, "session --error-scale of a condition the --protocol lacks",
               (*s, "--protocol", "p.toml", "--error-scale", "paper-smpc=2", "--out", "out"), ("--error-scale",),
               {"p.toml": toml_document(merged(protocol_doc(), {"blocks": protocol_doc()["blocks"][:2]}))})]
    return c
