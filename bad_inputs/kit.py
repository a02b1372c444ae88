"""The kit the bad-input classes are built with: :class:`Case`, and the documents they break.

Holds :class:`Case` (one bad input: a class name, a description, the argv, the files the case
needs in its working folder, and what its one-line message must name), :data:`FOLDER` and
:data:`ROOT`, the TOML and JSON document builders (a small valid scenario, protocol, sweep grid
and driver profile, each with changes merged in; JSON nested deep; error tables; a recorded
run's files), and the argv pieces the classes share. It imports no other bench module: the
modules of the classes (``values``, ``places``, ``files``,
``flags``, ``reruns``, ``analysis``, ``holds``) and the runner
``bad_inputs/run.py``, which lists them in ``corpus()``, import it.
"""

import json
import math
import random
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
PROFILES = ROOT / "data" / "profiles"
BINS = "-0.3,-0.15,0,0.15,0.3"
FOLDER = object()
"""File content meaning "an empty folder"."""


@dataclass
class Case:
    """One bad input.

    Attributes
    ----------
    kind : str
        Its class.
    what : str
        A short description.
    argv : tuple of str
        Arguments after ``driverloop``; ``{cwd}`` is replaced by the case's working folder.
    names : tuple
        What the message must name: each item a string, or a tuple of alternatives.
    files : dict
        Relative path -> content (str, bytes, :data:`FOLDER`, or a callable of the path).
    fixture : str or None
        A recorded result copied into the working folder first.
    mutate : callable or None
        Called with the working folder after the fixture and files are in place.
    timeout_s : float or None
    """

    kind: str
    what: str
    argv: tuple
    names: tuple = ()
    files: dict = field(default_factory=dict)
    fixture: str | None = None
    mutate: Callable | None = None
    timeout_s: float | None = None


# --------------------------------------------------------------------------- documents


class Raw(str):
    """A TOML value written as given."""


def toml_key(key: str) -> str:
    """A TOML key: bare if it can be, else quoted."""
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def toml_value(value) -> str:
    """A TOML value (inline tables for dicts; NaN and infinities as TOML spells them)."""
    if isinstance(value, Raw):
        return str(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def toml_document(doc: dict, prefix: tuple = ()) -> str:
    """A TOML document from nested dicts; lists of dicts become arrays of tables."""
    lines, tables, arrays = [], [], []
    for key, value in doc.items():
        if isinstance(value, dict) and not isinstance(value, Raw):
            tables.append((key, value))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            arrays.append((key, value))
        else:
            lines.append(f"{toml_key(key)} = {toml_value(value)}")
    text = "\n".join(lines) + ("\n" if lines else "")
    for key, value in tables:
        path = ".".join(toml_key(k) for k in (*prefix, key))
        text += f"\n[{path}]\n" + toml_document(value, (*prefix, key))
    for key, items in arrays:
        path = ".".join(toml_key(k) for k in (*prefix, key))
        for item in items:
            text += f"\n[[{path}]]\n" + toml_document(item, (*prefix, key))
    return text


def merged(base: dict, override: dict) -> dict:
    """``base`` with ``override`` merged in, table by table (neither is changed)."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


SCENARIO = {"name": "case", "world": {"duration_s": 5.0}, "controller": {"name": "glosa"}}


def scenario(**tables) -> str:
    """A small valid scenario (5 s, GLOSA) with ``tables`` merged in."""
    return toml_document(merged(SCENARIO, tables))


def protocol_doc(**changes) -> dict:
    block = {"condition": "passive", "scenario": "paper-1", "seed": 1, "duration_s": 1.0}
    doc = {"name": "case", "practice": {"name": "practice", **block, "seed": 100},
           "blocks": [{"name": "passive", **block}, {"name": "personalised", **block, "condition": "personalised"},
                      {"name": "paper", **block, "condition": "paper-smpc"}]}
    return merged(doc, changes)


def protocol(changes: dict | None = None, block: int | None = None, **block_changes) -> str:
    """A small valid protocol (1 s blocks); ``block`` picks a block to change (-1: practice)."""
    doc = protocol_doc(**(changes or {}))
    if block is not None:
        if block < 0:
            doc["practice"] = {**doc["practice"], **block_changes}
        else:
            doc["blocks"] = [dict(b, **block_changes) if i == block else b for i, b in enumerate(doc["blocks"])]
    return toml_document(doc)


GRID = {"scenarios": ["paper-1"], "controllers": ["glosa"], "drivers": [""], "seeds": {"start": 0, "count": 1},
        "duration_s": 5.0}


def grid(**changes) -> str:
    """A small valid sweep grid (one 5 s GLOSA episode of ``paper-1``) with ``changes`` merged in."""
    return toml_document(merged(GRID, changes))


def profile_doc() -> dict:
    """The shipped driver profile ``paper-scenario-1``, as a dict."""
    return json.loads((PROFILES / "paper-scenario-1.json").read_text())


def profile_with(**changes) -> str:
    """The shipped profile ``paper-scenario-1`` as JSON, with ``changes`` merged in."""
    return json.dumps(merged(profile_doc(), changes))


def deep_list(depth: int) -> str:
    """A JSON (and TOML) list nested ``depth`` deep."""
    return "[" * depth + "]" * depth


def deep_object(depth: int) -> str:
    """A JSON object nested ``depth`` deep."""
    return '{"a":' * depth + "1" + "}" * depth


def deep_in_field(depth: int) -> str:
    """A valid-looking profile whose ``prior`` is nested ``depth`` deep."""
    text = json.dumps(merged(profile_doc(), {"prior": "@@"}))
    return text.replace('"@@"', deep_object(depth))


def long_integer_profile(digits: int = 5000) -> str:
    """A valid-looking profile whose ``n_samples`` has ``digits`` digits."""
    text = json.dumps(merged(profile_doc(), {"n_samples": "@@"}))
    return text.replace('"@@"', "1" * digits)


def errors_tsv(n: int = 200, seed: int = 1) -> str:
    """A table for ``driverloop fit``: ``n`` errors in m/s^2, uniform in +-0.35."""
    rng = random.Random(seed)
    return "error_mps2\n" + "".join(f"{rng.uniform(-0.35, 0.35):.4f}\n" for _ in range(n))


def parquet(columns: dict) -> Callable:
    """File content: a callable writing ``columns`` as a parquet file."""
    def write(path: Path) -> None:
        import pandas as pd
        pd.DataFrame(columns).to_parquet(path)
    return write


def run_folder(sidecar: str | bytes, beh: str | None = None) -> dict:
    """A recorded run, as the lab recorder leaves it, with the sidecar given."""
    prefix = "out/sub-P01/ses-1/beh/sub-P01_ses-1_task-ecodrive_run-1"
    files = {f"{prefix}_beh.json": sidecar,
             f"{prefix}_frames.tsv": "onset_s\tframe\n0.0\t0\n",
             f"{prefix}_events.tsv": "onset\tduration\ttrial_type\tdetail\n"}
    files[f"{prefix}_beh.tsv"] = beh if beh is not None else "onset_s\tblock\terror_mps2\n0.0\tb\t0.1\n0.5\tb\t0.0"
    return files


# --------------------------------------------------------------------------- argv pieces


SIM = ("simulate", "--controller", "glosa", "--duration", "5")
REPRO = ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "glosa", "--duration", "5",
         "--workers", "1")
SWEEP = ("sweep", "grid.toml", "--workers", "1", "--out", "out")
SESSION = ("session", "--participant", "P01", "--headless", "--synthetic", "markov:paper-scenario-1",
           "--duration", "1")
FIT = ("fit", "data.tsv", f"--bins={BINS}", "-o", "p.json")
TAKEN = {"taken.txt": "a file in the way\n"}


def sim_file(what, kind, names, **tables):
    """A case of class ``kind``: ``driverloop simulate`` of a scenario with ``tables`` merged in;
    the message must name ``s.toml`` and ``names``."""
    return Case(kind, what, ("simulate", "--scenario", "s.toml", "--out", "out"), ("s.toml", names),
                {"s.toml": scenario(**tables)})
