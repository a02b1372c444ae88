"""The corpus of bad inputs that ``bench/bad_inputs.py`` runs: one builder per class.

Each builder returns :class:`Case` objects: a class name, a description, the argv, the
files the case needs in its working folder, and what its one-line message must name.
The classes follow issue 11's list (sizes, nonsense values, output places, nested JSON,
protocols, participant ids, names, TOML, tables, flags, reruns, flag syntax), and issue
12's ``analysis`` (recordings that ``driverloop analyze`` refuses, and ``driverloop
session --error-scale`` values).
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
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def toml_value(value) -> str:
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
    return toml_document(merged(GRID, changes))


def profile_doc() -> dict:
    return json.loads((PROFILES / "paper-scenario-1.json").read_text())


def profile_with(**changes) -> str:
    return json.dumps(merged(profile_doc(), changes))


def deep_list(depth: int) -> str:
    return "[" * depth + "]" * depth


def deep_object(depth: int) -> str:
    return '{"a":' * depth + "1" + "}" * depth


def deep_in_field(depth: int) -> str:
    """A valid-looking profile whose ``prior`` is nested ``depth`` deep."""
    text = json.dumps(merged(profile_doc(), {"prior": "@@"}))
    return text.replace('"@@"', deep_object(depth))


def long_integer_profile(digits: int = 5000) -> str:
    text = json.dumps(merged(profile_doc(), {"n_samples": "@@"}))
    return text.replace('"@@"', "1" * digits)


def errors_tsv(n: int = 200, seed: int = 1) -> str:
    rng = random.Random(seed)
    return "error_mps2\n" + "".join(f"{rng.uniform(-0.35, 0.35):.4f}\n" for _ in range(n))


def parquet(columns: dict) -> Callable:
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


# --------------------------------------------------------------------------- the corpus


SIM = ("simulate", "--controller", "glosa", "--duration", "5")
REPRO = ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "glosa", "--duration", "5",
         "--workers", "1")
SWEEP = ("sweep", "grid.toml", "--workers", "1", "--out", "out")
SESSION = ("session", "--participant", "P01", "--headless", "--synthetic", "markov:paper-scenario-1",
           "--duration", "1")
FIT = ("fit", "data.tsv", f"--bins={BINS}", "-o", "p.json")
TAKEN = {"taken.txt": "a file in the way\n"}


def sim_file(what, kind, names, **tables):
    return Case(kind, what, ("simulate", "--scenario", "s.toml", "--out", "out"), ("s.toml", names),
                {"s.toml": scenario(**tables)})


def sizes() -> list[Case]:
    k = "sizes"
    c = [Case(k, f"simulate --duration {d}", ("simulate", "--controller", "glosa", "--duration", d, "--out", "out"),
              ("--duration",)) for d in ("1e12", "inf", "1e308", "1e7", "86400000")]
    c += [Case(k, f"simulate --vehicles {n}", (*SIM, "--vehicles", n, "--out", "out"), ("--vehicles",))
          for n in ("10000", "100000", "1000000000", str(2 ** 62))]
    c += [
        sim_file("a 1e-9 s step", k, "step_s", world={"step_s": 1e-9}),
        sim_file("a 1e-6 s step over 400 s", k, "step_s", world={"step_s": 1e-6, "duration_s": 400.0}),
        sim_file("duration_s = 1e12 in the file", k, "duration_s", world={"duration_s": 1e12}),
        sim_file("5000 vehicles in initial_positions_m", k, "initial_positions_m",
                 world={"fleet": {"initial_positions_m": [-10.0 * i for i in range(5000)]}}),
        sim_file("a light every micrometre", k, "light_spacing_m", world={"road": {"light_spacing_m": 1e-6}}),
        sim_file("light_count = 1e9", k, "light_count", world={"road": {"light_count": 10 ** 9}}),
        sim_file("red and green phases of a microsecond", k, ("red_s", "green_s"),
                 world={"road": {"timing": {"red_s": [1e-6, 1e-6], "green_s": [1e-6, 1e-6]}}}),
        sim_file("horizon_steps = 100000", k, "horizon_steps",
                 controller={"name": "passive", "mpc": {"horizon_steps": 100000}}),
        sim_file("tree n_max = 1e9", k, "n_max", controller={"name": "smpc", "mpc": {"tree": {"n_max": 10 ** 9}}}),
        sim_file("most_probable tree k = 1e7", k, "k",
                 controller={"name": "smpc", "mpc": {"tree": {"method": "most_probable", "k": 10 ** 7}}}),
        sim_file("a capacity of a million scenarios", k, "capacities",
                 controller={"name": "smpc", "mpc": {"capacities": [1, 1000000]}}),
        Case(k, "reproduce --set world.step_s=1e-9", (*REPRO, "--set", "world.step_s=1e-9", "--out", "out"),
             ("step_s",)),
        Case(k, "reproduce --set horizon_steps=100000",
             ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "passive", "--duration", "5",
              "--workers", "1", "--set", "controller.mpc.horizon_steps=100000", "--out", "out"), ("horizon_steps",)),
    ]
    c += [Case(k, f"reproduce --runs {n}", ("reproduce", "--runs", n, "--scenarios", "1", "--controllers", "glosa",
                                            "--duration", "5", "--workers", "1", "--out", "out"), ("--runs",))
          for n in ("1000000000", "10000000")]
    c += [Case(k, f"reproduce --duration {d}", ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers",
                                                "glosa", "--duration", d, "--workers", "1", "--out", "out"),
               ("--duration",)) for d in ("1e12", "inf")]
    c += [Case(k, "reproduce --workers 100000", ("reproduce", "--runs", "2", "--scenarios", "1", "--controllers",
                                                 "glosa", "--duration", "5", "--workers", "100000", "--out", "out"),
               ("--workers",)),
          Case(k, "sweep --workers 100000", ("sweep", "grid.toml", "--workers", "100000", "--out", "out"),
               ("--workers",), {"grid.toml": grid(seeds={"start": 0, "count": 2})})]
    c += [Case(k, f"sweep seeds count = {n}", SWEEP, ("grid.toml", "count"),
               {"grid.toml": grid(seeds={"start": 0, "count": n})}) for n in (10 ** 12, 10 ** 9)]
    c += [Case(k, "sweep duration_s = 1e12", SWEEP, ("grid.toml", "duration_s"), {"grid.toml": grid(duration_s=1e12)}),
          Case(k, "sweep settings with a 1e-9 s step", SWEEP, ("step_s",),
               {"grid.toml": grid(settings=["world.step_s=1e-9"])})]
    tree = ("tree", "--profile", "paper-scenario-1", "--root", "2")
    c += [Case(k, "tree --horizon 100000 --method most_probable",
               (*tree, "--horizon", "100000", "--method", "most_probable"), ("--horizon",)),
          Case(k, "tree --k 10000000", (*tree, "--method", "most_probable", "--k", "10000000"), ("--k",)),
          Case(k, "tree --k 1e18", (*tree, "--method", "most_probable", "--k", str(10 ** 18)), ("--k",)),
          Case(k, "tree --horizon 100000 --method sampled", (*tree, "--horizon", "100000", "--method", "sampled"),
               ("--horizon",)),
          Case(k, "tree --horizon 1000000 --method monte_carlo",
               (*tree, "--horizon", "1000000", "--method", "monte_carlo"), ("--horizon",)),
          Case(k, "tree --horizon 2^31 --method most_probable",
               (*tree, "--horizon", str(2 ** 31), "--method", "most_probable"), ("--horizon",)),
          Case(k, "tree --horizon 1e9 --method full (5^1e9 paths)", (*tree, "--horizon", "1000000000", "--method",
                                                                     "full"), ("--horizon",)),
          Case(k, "tree --n-max 1e9 --method sampled", (*tree, "--n-max", "1000000000", "--method", "sampled"),
               ("--n-max",)),
          Case(k, "tree --n-max 1e9 --method monte_carlo", (*tree, "--n-max", "1000000000", "--method",
                                                            "monte_carlo"), ("--n-max",))]
    c += [Case(k, f"session --screenshot-every {e}", (*SESSION, "--screenshot", "shots", "--screenshot-every", e,
                                                      "--out", "out"), ("--screenshot-every",))
          for e in ("0", "1e-9", "-1")]
    c += [Case(k, f"session --duration {d}", ("session", "--participant", "P01", "--headless", "--synthetic",
                                              "markov:paper-scenario-1", "--duration", d, "--out", "out"),
               ("--duration",)) for d in ("1e12", "inf")]
    c += [Case(k, f"session --window {w}", (*SESSION, "--window", w, "--out", "out"), ("--window",))
          for w in ("100000x100000", "1000000x1")]
    c += [Case(k, "protocol block duration_s = 1e12", ("session", "--participant", "P01", "--headless", "--synthetic",
                                                       "markov:paper-scenario-1", "--protocol", "p.toml", "--out",
                                                       "out"), ("p.toml", "duration_s"),
               {"p.toml": protocol(block=1, duration_s=1e12)}),
          Case(k, "protocol practice duration_s = 1e300", ("session", "--participant", "P01", "--headless",
                                                           "--synthetic", "markov:paper-scenario-1", "--protocol",
                                                           "p.toml", "--out", "out"), ("p.toml", "duration_s"),
               {"p.toml": protocol(block=-1, duration_s=1e300)})]
    c += [Case(k, f"bench --problems {n}", ("bench", "--problems", n), ("--problems",)) for n in ("1000000000",
                                                                                                "10000000")]
    c += [Case(k, "fit --bins with 10000 values", ("fit", "data.tsv", "--bins",
                                                   ",".join(f"{-1 + 2 * i / 9999:.5f}" for i in range(10000)),
                                                   "--prior", "uniform", "-o", "p.json"), ("--bins",),
               {"data.tsv": errors_tsv()}),
          Case(k, "fit --bins auto:100000 on 200000 errors", ("fit", "data.tsv", "--bins", "auto:100000", "--prior",
                                                              "uniform", "-o", "p.json"), ("--bins",),
               {"data.tsv": lambda p: p.write_text(errors_tsv(200000))})]
    return c


def nonsense() -> list[Case]:
    k = "nonsense"
    c = [Case(k, f"simulate --seed {s}", (*SIM, "--seed", s, "--out", "out"), ("--seed",))
         for s in ("-1", "-2147483648", "-99999999999999999999")]
    c += [Case(k, f"reproduce --seed {s}", (*REPRO, "--seed", s, "--out", "out"), ("--seed",)) for s in ("-1", "-3")]
    c += [Case(k, f"tree --seed -1 --method {m}", ("tree", "--profile", "paper-scenario-1", "--root", "2", "--method",
                                                   m, "--seed", "-1"), ("--seed",)) for m in ("sampled", "monte_carlo")]
    c += [Case(k, "bench --seed -1", ("bench", "--problems", "10", "--seed", "-1"), ("--seed",), timeout_s=60),
          Case(k, "sweep seeds start = -1", SWEEP, ("grid.toml", "start"),
               {"grid.toml": grid(seeds={"start": -1, "count": 1})}),
          Case(k, "sweep seeds = [-3]", SWEEP, ("grid.toml", "seeds"), {"grid.toml": grid(seeds=[-3])})]
    sess = ("session", "--participant", "P01", "--headless", "--synthetic", "markov:paper-scenario-1", "--duration",
            "1", "--protocol", "p.toml", "--out", "out")
    c += [Case(k, "protocol block seed = -1", sess, ("p.toml", "seed"), {"p.toml": protocol(block=1, seed=-1)}),
          Case(k, "protocol practice seed = -1", sess, ("p.toml", "seed"), {"p.toml": protocol(block=-1, seed=-1)})]
    speed = ("initial_speed_mps", "v_max_mps")
    c += [
        sim_file("initial speed 25 m/s above v_max 20", k, speed, world={"fleet": {"initial_speed_mps": 25.0}}),
        sim_file("initial speed 1e6 m/s", k, speed, world={"fleet": {"initial_speed_mps": 1e6}}),
        sim_file("v_max 5 m/s below the initial 10", k, speed, world={"vehicle": {"v_max_mps": 5.0}}),
        Case(k, "reproduce --set initial_speed_mps=30", (*REPRO, "--set", "world.fleet.initial_speed_mps=30.0",
                                                         "--out", "out"), (speed,)),
        sim_file("zeta_width_mps2 = 0", k, "zeta_width_mps2",
                 controller={"name": "passive", "mpc": {"smoothing": {"zeta_width_mps2": 0.0}}}),
        sim_file("zeta_width_mps2 = -0.01", k, "zeta_width_mps2",
                 controller={"name": "passive", "mpc": {"smoothing": {"zeta_width_mps2": -0.01}}}),
        sim_file("standing_width_mps = 0", k, "standing_width_mps",
                 controller={"name": "passive", "mpc": {"smoothing": {"standing_width_mps": 0.0}}}),
        sim_file("floor_width = 0", k, "floor_width",
                 controller={"name": "passive", "mpc": {"smoothing": {"floor_width": 0.0}}}),
        Case(k, "reproduce --set zeta_width_mps2=0", ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers",
                                                      "passive", "--duration", "5", "--workers", "1", "--set",
                                                      "controller.mpc.smoothing.zeta_width_mps2=0", "--out", "out"),
             ("zeta_width_mps2",)),
        sim_file("a 0.3 s step that does not divide 5 s", k, ("step_s", "duration_s"), world={"step_s": 0.3}),
    ]
    c += [Case(k, f"simulate --duration {d} (not a multiple of the 0.5 s step)",
               ("simulate", "--controller", "glosa", "--duration", d, "--out", "out"), ("--duration",))
          for d in ("5.2", "0.7")]
    c += [Case(k, "reproduce --duration 5.3", ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers",
                                               "glosa", "--duration", "5.3", "--workers", "1", "--out", "out"),
               ("--duration",)),
          Case(k, "sweep duration_s = 5.3", SWEEP, ("grid.toml", "duration_s"), {"grid.toml": grid(duration_s=5.3)})]
    c += [Case(k, f"simulate --duration {d}", ("simulate", "--controller", "glosa", f"--duration={d}", "--out", "out"),
               ("--duration",)) for d in ("-5", "0", "nan", "-inf")]
    c += [Case(k, f"simulate --vehicles {n}", (*SIM, f"--vehicles={n}", "--out", "out"), ("--vehicles",))
          for n in ("0", "-3")]
    road = "road"
    c += [
        sim_file("red_s = [43, 37] (min above max)", k, "red_s", world={road: {"timing": {"red_s": [43.0, 37.0]}}}),
        sim_file("red_s = [-5, 10]", k, "red_s", world={road: {"timing": {"red_s": [-5.0, 10.0]}}}),
        sim_file("green_s = [0, 0]", k, "green_s", world={road: {"timing": {"green_s": [0.0, 0.0]}}}),
        sim_file("light_spacing_m = 0", k, "light_spacing_m", world={road: {"light_spacing_m": 0.0}}),
        sim_file("light_spacing_m = -500", k, "light_spacing_m", world={road: {"light_spacing_m": -500.0}}),
        sim_file("cars 1 m apart (4.5 m long)", k, "initial_positions_m",
                 world={"fleet": {"initial_positions_m": [0.0, -1.0, -2.0]}}),
        sim_file("two cars at the same place", k, "initial_positions_m",
                 world={"fleet": {"initial_positions_m": [0.0, 0.0]}}),
        sim_file("a transition row summing to 0.9", k, "transition",
                 driver={"transition": [[0.1, 0.3, 0.45, 0.1, 0.05], [0.05, 0.25, 0.45, 0.2, 0.05],
                                        [0.01, 0.1, 0.68, 0.1, 0.01], [0.05, 0.15, 0.45, 0.25, 0.1],
                                        [0.05, 0.15, 0.45, 0.3, 0.05]]}),
        sim_file("a negative transition entry", k, "transition",
                 driver={"transition": [[1.1, -0.1, 0.0, 0.0, 0.0], [0.05, 0.25, 0.45, 0.2, 0.05],
                                        [0.01, 0.1, 0.78, 0.1, 0.01], [0.05, 0.15, 0.45, 0.25, 0.1],
                                        [0.05, 0.15, 0.45, 0.3, 0.05]]}),
        sim_file("decreasing bins", k, "bins_mps2", driver={"bins_mps2": [0.3, 0.15, 0.0, -0.15, -0.3]}),
        sim_file("initial_bin = 7 of 5", k, "initial_bin", driver={"initial_bin": 7}),
        sim_file("human delay_s = -1", k, "delay_s", driver={"kind": "human", "human": {"delay_s": -1.0}}),
        sim_file("human lag_s = -0.5", k, "lag_s", driver={"kind": "human", "human": {"lag_s": -0.5}}),
        sim_file("human noise_mps2 = -0.1", k, "noise_mps2", driver={"kind": "human", "human": {"noise_mps2": -0.1}}),
        sim_file("human correlation_s = 0", k, "correlation_s",
                 driver={"kind": "human", "human": {"correlation_s": 0.0}}),
        sim_file("horizon_steps = 0", k, "horizon_steps", controller={"name": "passive", "mpc": {"horizon_steps": 0}}),
        sim_file("horizon_steps = -5", k, "horizon_steps",
                 controller={"name": "passive", "mpc": {"horizon_steps": -5}}),
        sim_file("discount_per_step = -1", k, "discount_per_step",
                 controller={"name": "passive", "mpc": {"discount_per_step": -1.0}}),
        sim_file("capacities = []", k, "capacities", controller={"name": "smpc", "mpc": {"capacities": []}}),
        sim_file("capacities = [0]", k, "capacities", controller={"name": "smpc", "mpc": {"capacities": [0]}}),
        sim_file("tree p_th = 1.5", k, "p_th", controller={"name": "smpc", "mpc": {"tree": {"p_th": 1.5}}}),
        sim_file("tree n_max = 0", k, "n_max", controller={"name": "smpc", "mpc": {"tree": {"n_max": 0}}}),
        sim_file("tree k = 0", k, "k",
                 controller={"name": "smpc", "mpc": {"tree": {"method": "most_probable", "k": 0}}}),
        sim_file("tree method bogus", k, "method", controller={"name": "smpc", "mpc": {"tree": {"method": "bogus"}}}),
        sim_file("forgetting = 0", k, "forgetting", controller={"learning": {"enabled": True, "forgetting": 0.0}}),
        sim_file("forgetting = 1.5", k, "forgetting", controller={"learning": {"enabled": True, "forgetting": 1.5}}),
        sim_file("learning prior_strength = -1", k, "prior_strength",
                 controller={"learning": {"prior_strength": -1.0}}),
        sim_file("target margin_s = -1", k, "margin_s", controller={"target": {"margin_s": -1.0}}),
        sim_file("target accel_mps2 = 0", k, "accel_mps2", controller={"target": {"accel_mps2": 0.0}}),
        sim_file("glosa time_headway_s = -1", k, "time_headway_s", controller={"glosa": {"time_headway_s": -1.0}}),
        sim_file("glosa reaction_s = -1", k, "reaction_s", controller={"glosa": {"reaction_s": -1.0}}),
        sim_file("reaction_steps = -1", k, "reaction_steps",
                 controller={"name": "passive", "mpc": {"reaction_steps": -1}}),
        sim_file("reaction_steps = 50 beyond the 10-step horizon", k, ("reaction_steps", "horizon_steps"),
                 controller={"name": "passive", "mpc": {"reaction_steps": 50}}),
        sim_file("fuel_per_m = -10", k, "fuel_per_m",
                 controller={"name": "passive", "mpc": {"weights": {"fuel_per_m": -10.0}}}),
        sim_file("gap_scale_m = 0", k, "gap_scale_m",
                 controller={"name": "passive", "mpc": {"weights": {"gap_scale_m": 0.0}}}),
        sim_file("mass_kg = 0", k, "mass_kg", world={"vehicle": {"mass_kg": 0.0}}),
        sim_file("v_min above v_max", k, ("v_min_mps", "v_max_mps"), world={"vehicle": {"v_min_mps": 25.0}}),
        sim_file("idle_rate_mlps = -1", k, "idle_rate_mlps", world={"fuel": {"idle_rate_mlps": -1.0}}),
        sim_file("restart_below_mps = -1", k, "restart_below_mps",
                 controller={"name": "passive", "mpc": {"restart_below_mps": -1.0}}),
        sim_file("route_light = 0", k, "route_light", world={"route_light": 0}),
        sim_file("solver bogus", k, "solver", controller={"name": "passive", "mpc": {"solver": "bogus"}}),
        sim_file("discounted names a bogus controller", k, "discounted",
                 controller={"name": "passive", "mpc": {"discounted": ["bogus"]}}),
        Case(k, "controller.profile names no profile", ("simulate", "--scenario", "s.toml", "--out", "out"),
             ("nope-profile",), {"s.toml": scenario(controller={"name": "passive", "profile": "nope-profile"})}),
        sim_file("driver kind robot", k, ("kind", "robot"), driver={"kind": "robot"}),
    ]
    tree = ("tree", "--profile", "paper-scenario-1", "--root", "2")
    c += [Case(k, f"tree --p-th {p}", (*tree, f"--p-th={p}"), ("--p-th",)) for p in ("nan", "inf", "-0.5", "1")]
    c += [Case(k, f"fit --prior-strength {a}", (*FIT[:3], f"--prior-strength={a}", "-o", "p.json"),
               ("--prior-strength",), {"data.tsv": errors_tsv()}) for a in ("nan", "inf", "-1")]
    c += [Case(k, f"session --speed-noise {s}", (*SESSION, f"--speed-noise={s}", "--out", "out"), ("--speed-noise",))
          for s in ("nan", "inf", "-1")]
    return c


def output() -> list[Case]:
    k = "output"
    places = [("an existing file", "taken.txt"), ("a file in the way", "taken.txt/sub"),
              ("a folder under /proc", "/proc/driverloop-bad-input/out"), ("the read-only /proc/self", "/proc/self"),
              ("an empty path", ""), ("a blank path", " "), ("/dev/null", "/dev/null"),
              ("a 300-character name", "a" * 300), ("a 4200-character path", "x/" * 2100)]
    commands = {"simulate": (*SIM,), "reproduce": REPRO, "session": SESSION}
    c = []
    for command, base in commands.items():
        for what, place in places:
            if command != "simulate" and what in ("a blank path", "a 4200-character path", "the read-only /proc/self"):
                continue
            c.append(Case(k, f"{command} --out {what}", (*base, "--out", place), ("--out",), dict(TAKEN)))
    for what, place in places[:5]:
        c.append(Case(k, f"sweep --out {what}", ("sweep", "grid.toml", "--workers", "1", "--out", place), ("--out",),
                      {**TAKEN, "grid.toml": grid()}))
    for what, place in (("an existing file", "taken.txt"), ("a file in the way", "taken.txt/sub"),
                        ("a folder under /proc", "/proc/driverloop-bad-input/shots"), ("an empty path", "")):
        c.append(Case(k, f"session --screenshot {what}", (*SESSION, "--screenshot", place, "--out", "out"),
                      ("--screenshot",), dict(TAKEN)))
    fit_o = ("-o", "--output")
    for what, place in (("a folder", "folder"), ("a .txt name", "profile.txt"), ("an empty path", ""),
                        ("a name without a suffix", "profile"), ("a folder under /proc", "/proc/driverloop/p.json"),
                        ("a file in the way", "taken.txt/p.json"), ("a 300-character name", "a" * 300 + ".json"),
                        ("the read-only /proc/self", "/proc/self/p.json")):
        c.append(Case(k, f"fit -o {what}", (*FIT[:3], "-o", place), (fit_o,),
                      {**TAKEN, "data.tsv": errors_tsv(), "folder": FOLDER}))
    for what, place in (("an unknown extension", "heat.xyz"), ("a folder", "folder"), ("an empty path", ""),
                        ("a name without a suffix", "heat"), ("a folder under /proc", "/proc/driverloop/h.png"),
                        ("a file in the way", "taken.txt/h.png"), ("a 300-character name", "a" * 300 + ".png")):
        c.append(Case(k, f"profile show --plot {what}", ("profile", "show", "paper-scenario-1", "--plot", place),
                      ("--plot",), {**TAKEN, "folder": FOLDER}))
    for what, place in (("a folder", "folder"), ("a file in the way", "taken.txt/c.json"),
                        ("a folder under /proc", "/proc/driverloop/c.json"), ("an empty path", "")):
        c.append(Case(k, f"calibrate --calibration {what}", ("calibrate", "--calibration", place),
                      (("--calibration", "--device"),), {**TAKEN, "folder": FOLDER}))
    return c


PROFILE_READERS = {
    "profile show": lambda f: (("profile", "show", f), {}),
    "profile compare (first)": lambda f: (("profile", "compare", f, "paper-scenario-1"), {}),
    "profile compare (second)": lambda f: (("profile", "compare", "paper-scenario-1", f), {}),
    "tree --profile": lambda f: (("tree", "--profile", f, "--root", "0"), {}),
    "fit --prior": lambda f: (("fit", "data.tsv", f"--bins={BINS}", "--prior", f, "-o", "p.json"),
                              {"data.tsv": errors_tsv()}),
    "scenario driver.profile": lambda f: (("simulate", "--scenario", "s.toml", "--out", "out"),
                                          {"s.toml": scenario(driver={"profile": f})}),
    "scenario controller.profile": lambda f: (("simulate", "--scenario", "s.toml", "--out", "out"),
                                              {"s.toml": scenario(controller={"name": "passive", "profile": f})}),
    "reproduce --set driver.profile": lambda f: ((*REPRO, "--set", f'driver.profile="{f}"', "--out", "out"), {}),
    "sweep drivers": lambda f: (SWEEP, {"grid.toml": grid(drivers=[f])}),
    "session --synthetic markov:FILE": lambda f: (("session", "--participant", "P01", "--headless", "--synthetic",
                                                   f"markov:{f}", "--duration", "1", "--out", "out"), {}),
    "protocol population_profile": lambda f: ((*SESSION, "--protocol", "p.toml", "--out", "out"),
                                              {"p.toml": protocol({"population_profile": f})}),
}


def json_profiles() -> list[Case]:
    k = "json"
    c = []

    def add(what, reader, content, name="bad.json"):
        argv, files = PROFILE_READERS[reader](name)
        c.append(Case(k, f"{reader}: {what}", argv, (name,), {**files, name: content}))

    for reader in PROFILE_READERS:
        add("a list nested 100000 deep", reader, deep_list(100000))
        add("an object nested 50000 deep", reader, deep_object(50000))
        add("a profile whose prior is nested 5000 deep", reader, deep_in_field(5000))
    for reader in ("profile show", "tree --profile", "scenario driver.profile"):
        add("a list nested 2000 deep", reader, deep_list(2000))
    for reader in ("profile show", "tree --profile", "fit --prior", "session --synthetic markov:FILE"):
        add("n_samples with 5000 digits", reader, long_integer_profile())
    for reader in ("profile show", "tree --profile"):
        add("not UTF-8", reader, b'{"schema": "driverloop.profile/1", "driver_id": "caf\xe9"}')
    for reader in ("profile show", "scenario driver.profile"):
        add("a byte-order mark", reader, "\ufeff" + json.dumps(profile_doc()))
    add("an empty file", "profile show", "")
    add("null", "profile show", "null")
    add("an empty list", "tree --profile", "[]")
    add("NaN in Q", "profile show", json.dumps(profile_doc()).replace("0.78", "NaN"))
    add("Infinity in the bins", "tree --profile", json.dumps(profile_doc()).replace("-0.3,", "-Infinity,", 1))
    add("1e400 in Q", "profile show", json.dumps(profile_doc()).replace("0.78", "1e400"))
    add("Q of strings", "profile show", profile_with(Q=[["0.2"] * 5] * 5))
    add("no Q", "tree --profile", json.dumps({k2: v for k2, v in profile_doc().items() if k2 != "Q"}))
    add("ragged Q", "profile show", profile_with(Q=[[1.0], [0.5, 0.5]]))
    add("a folder", "profile show", FOLDER, "folder.json")
    add("a folder", "tree --profile", FOLDER, "folder.json")
    return c


def protocols() -> list[Case]:
    k = "protocol"
    argv = (*SESSION, "--protocol", "p.toml", "--out", "out")
    c = []
    for what, settings in (("no '='", ["bogus"]), ("an unknown key", ["controller.mpc.nonexistent=1"]),
                           ("a string horizon", ['controller.mpc.horizon_steps="ten"']),
                           ("tree k = 0", ["controller.mpc.tree.k=0"]), ("an unknown controller",
                                                                          ['controller.name="nope"']),
                           ("zeta width 0", ["controller.mpc.smoothing.zeta_width_mps2=0"]), ("an empty key", ["=1"]),
                           ("a negative step", ["world.step_s=-1"]),
                           ("a 100000-step horizon", ["controller.mpc.horizon_steps=100000"]),
                           ("a bogus tree method", ['controller.mpc.tree.method="bogus"']),
                           ("a number, not a string", [42])):
        c.append(Case(k, f"planner_settings: {what}", argv, ("p.toml", "planner_settings"),
                      {"p.toml": protocol({"planner_settings": settings})}))
    c += [
        Case(k, "first block's scenario missing", argv, ("missing.toml",),
             {"p.toml": protocol(block=0, scenario="missing.toml")}),
        Case(k, "last block's scenario missing", argv, ("missing.toml",),
             {"p.toml": protocol(block=2, scenario="missing.toml")}),
        Case(k, "practice scenario missing", argv, ("missing.toml",),
             {"p.toml": protocol(block=-1, scenario="missing.toml")}),
        Case(k, "a block's scenario 'paper-3'", argv, ("paper-3",), {"p.toml": protocol(block=1, scenario="paper-3")}),
        Case(k, "last block's scenario has an unknown key", argv, ("bad.toml", "colour"),
             {"p.toml": protocol(block=2, scenario="bad.toml"), "bad.toml": scenario(world={"colour": "red"})}),
        Case(k, "last block's scenario has a negative step", argv, ("bad.toml", "step_s"),
             {"p.toml": protocol(block=2, scenario="bad.toml"), "bad.toml": scenario(world={"step_s": -1.0})}),
        Case(k, "last block's scenario starts above v_max", argv, ("bad.toml", ("initial_speed_mps", "v_max_mps")),
             {"p.toml": protocol(block=2, scenario="bad.toml"),
              "bad.toml": scenario(world={"fleet": {"initial_speed_mps": 30.0}})}),
        Case(k, "second block's seed -1", argv, ("p.toml", "seed"), {"p.toml": protocol(block=1, seed=-1)}),
        Case(k, "last block's seed -7", argv, ("p.toml", "seed"), {"p.toml": protocol(block=2, seed=-7)}),
        Case(k, "a block seed 1.5", argv, ("p.toml", "seed"), {"p.toml": protocol(block=2, seed=1.5)}),
        Case(k, "population_profile missing", argv, ("missing.json",),
             {"p.toml": protocol({"population_profile": "missing.json"})}),
        Case(k, "population_profile names no shipped profile", argv, ("heavy",),
             {"p.toml": protocol({"population_profile": "heavy"})}),
        Case(k, "counterbalance random", argv, ("p.toml", "counterbalance"),
             {"p.toml": protocol({"counterbalance": "random"})}),
        Case(k, "no blocks", argv, ("p.toml", "blocks"),
             {"p.toml": toml_document({k2: v for k2, v in protocol_doc().items() if k2 != "blocks"} | {"blocks": []})}),
        Case(k, "last block's condition bogus", argv, ("p.toml", "condition"),
             {"p.toml": protocol(block=2, condition="bogus")}),
        Case(k, "second block's duration 0", ("session", "--participant", "P01", "--headless", "--synthetic",
                                              "markov:paper-scenario-1", "--protocol", "p.toml", "--out", "out"),
             ("p.toml", "duration_s"), {"p.toml": protocol(block=1, duration_s=0.0)}),
        Case(k, "practice duration -1", ("session", "--participant", "P01", "--headless", "--synthetic",
                                         "markov:paper-scenario-1", "--protocol", "p.toml", "--out", "out"),
             ("p.toml", "duration_s"), {"p.toml": protocol(block=-1, duration_s=-1.0)}),
        Case(k, "last block has an unknown key", argv, ("p.toml", "speed"), {"p.toml": protocol(block=2, speed=3)}),
        Case(k, "prior_strength -1", argv, ("p.toml", "prior_strength"),
             {"p.toml": protocol({"prior_strength": -1.0})}),
        Case(k, "lead_vehicle_gap_m -5", argv, ("p.toml", "lead_vehicle_gap_m"),
             {"p.toml": protocol({"lead_vehicle_gap_m": -5.0})}),
        Case(k, "--protocol names no file", (*SESSION, "--protocol", "nope.toml", "--out", "out"), ("nope.toml",)),
        Case(k, "--protocol names a folder", (*SESSION, "--protocol", "folder.toml", "--out", "out"), ("folder.toml",),
             {"folder.toml": FOLDER}),
        Case(k, "blocks is a string", argv, ("p.toml", "blocks"),
             {"p.toml": toml_document({k2: v for k2, v in protocol_doc().items() if k2 != "blocks"}
                                      | {"blocks": "b"})}),
        Case(k, "practice is a number", argv, ("p.toml", "practice"),
             {"p.toml": toml_document({k2: v for k2, v in protocol_doc().items() if k2 != "practice"}
                                      | {"practice": 5})}),
    ]
    return c


PARTICIPANTS = {
    "a newline": "P\n01", "a space": "P 01", "a slash": "P/01", "a backslash": "P\\01",
    "an Arabic-Indic digit": "P\u0663", "Arabic-Indic 07": "P\u0660\u0667", "fullwidth digits": "P\uff10\uff17",
    "a mathematical digit": "P\U0001d7d8\U0001d7d9", "300 characters": "x" * 299 + "1", "301 digits": "P" + "1" * 300,
    "an absolute path": "/tmp/P01", "a root path": "/P01", "../../P01": "../../P01", "..": "..", ".": ".",
    "empty": "", "a blank": " ", "a tab": "P01\t", "a hyphen": "P-01", "an underscore": "P_01", "a dot": "P.01",
    "a semicolon": "P01;", "an accented letter": "P\u00e901", "a zero-width space": "P\u200b01",
    "an escape sequence": "P\x1b[31m01", "a carriage return": "P01\r", "a sub- prefix": "sub-P01", "a star": "P*01",
    "a leading dash": "-P01", "a path in the middle": "P01/../../x", "a combining accent": "P0\u03011",
}


def participants() -> list[Case]:
    base = ("session", "--headless", "--synthetic", "markov:paper-scenario-1", "--duration", "1", "--out", "out")
    return [Case("participant", f"--participant with {what}", (*base, f"--participant={pid}"), ("--participant",))
            for what, pid in PARTICIPANTS.items()]


def names() -> list[Case]:
    k = "names"
    c = [Case(k, f"reproduce --label {what}", (*REPRO, f"--label={label}", "--out", "out"), ("--label",))
         for what, label in (("../../evil", "../../evil"), ("a/b", "a/b"), ("..", ".."), ("an absolute path", "/tmp/x"),
                             ("a newline", "a\nb"), ("300 characters", "x" * 300), ("a backslash", "a\\b"),
                             ("a colon", "a:b"), (".", "."))]
    for what, name in (("../../evil", "../../evil"), ("a/b", "a/b"), ("a newline", "a\nb"),
                       ("300 characters", "x" * 300),
                       ("empty", ""), ("..", "..")):
        c.append(Case(k, f"sweep variant name {what}", SWEEP, ("grid.toml", "name"),
                      {"grid.toml": grid(variants=[{"name": name, "settings": []}])}))
    for what, driver in (("a quote", 'a"b'), ("a TOML injection", 'paper-scenario-1"\ncontroller.name="ideal'),
                         ("a newline", "paper-scenario-1\nx"), ("a path up", "../../x")):
        c.append(Case(k, f"sweep driver name with {what}", SWEEP, (("grid.toml", "drivers", driver),),
                      {"grid.toml": grid(drivers=[driver])}))
    for what, name in (("../../evil", "../../evil"), ("a/b", "a/b"), ("a newline", "a\nb"),
                       ("300 characters", "x" * 300),
                       ("empty", "")):
        c.append(Case(k, f"reproduce a scenario named {what}",
                      ("reproduce", "--runs", "1", "--scenarios", "evil.toml", "--controllers", "glosa", "--duration",
                       "5", "--workers", "1", "--out", "out"), ("evil.toml", "name"),
                      {"evil.toml": toml_document(merged(SCENARIO, {"name": name}))}))
        c.append(Case(k, f"sweep a scenario named {what}",
                      SWEEP, ("evil.toml", "name"),
                      {"grid.toml": grid(scenarios=["evil.toml"]),
                       "evil.toml": toml_document(merged(SCENARIO, {"name": name}))}))
    sess = (*SESSION, "--screenshot", "shots", "--protocol", "p.toml", "--out", "out")
    c += [Case(k, "protocol practice named ../../evil with --screenshot", sess, ("p.toml", "name"),
               {"p.toml": protocol(block=-1, name="../../evil")}),
          Case(k, "protocol block named a/b with --screenshot", sess, ("p.toml", "name"),
               {"p.toml": protocol(block=1, name="a/b")})]
    c.append(Case(k, "a relative driver.profile resolved against the working folder, not the scenario's",
                  ("simulate", "--scenario", "sub/s.toml", "--out", "out"), (("driver.profile", "prof.json"),),
                  {"sub/s.toml": scenario(driver={"profile": "prof.json"}),
                   "prof.json": json.dumps(profile_doc())}))
    return c


def tomls() -> list[Case]:
    k = "toml"
    c = [
        sim_file("unknown top-level key", k, "durations", durations=5),
        sim_file("a typo in [world]", k, "duraton_s", world={"duraton_s": 5.0}),
        sim_file("unknown key in [world.vehicle]", k, "colour", world={"vehicle": {"colour": "red"}}),
        sim_file("unknown key in [controller.mpc.tree]", k, "depth", controller={"mpc": {"tree": {"depth": 3}}}),
        sim_file("duration as a string", k, "duration_s", world={"duration_s": "400"}),
        sim_file("step as a boolean", k, "step_s", world={"step_s": True}),
        sim_file("positions as a string", k, "initial_positions_m", world={"fleet": {"initial_positions_m": "0"}}),
        sim_file("a string among the bins", k, "bins_mps2", driver={"bins_mps2": [0.1, "a"]}),
        sim_file("transition as a number", k, "transition", driver={"transition": 5}),
        sim_file("controller name as a number", k, "name", controller={"name": 3}),
        sim_file("discounted as a string", k, "discounted", controller={"mpc": {"discounted": "smpc"}}),
        sim_file("a fractional capacity", k, "capacities", controller={"mpc": {"capacities": [1.5]}}),
        sim_file("a fractional route_light", k, "route_light", world={"route_light": 6.5}),
        sim_file("initial_bin with 23 digits", k, "initial_bin", driver={"initial_bin": 10 ** 22}),
        sim_file("duration inf", k, "duration_s", world={"duration_s": math.inf}),
        sim_file("duration nan", k, "duration_s", world={"duration_s": math.nan}),
        sim_file("learning enabled = 1", k, "enabled", controller={"learning": {"enabled": 1}}),
    ]
    sim = ("simulate", "--scenario", "s.toml", "--out", "out")
    c += [
        Case(k, "world = 5", sim, ("s.toml", "world"), {"s.toml": 'name = "x"\nworld = 5\n'}),
        Case(k, "tree = []", sim, ("s.toml", "tree"), {"s.toml": "[controller.mpc]\ntree = []\n"}),
        Case(k, "driver.human = 'x'", sim, ("s.toml", "human"), {"s.toml": '[driver]\nhuman = "x"\n'}),
        Case(k, "a scenario with a byte-order mark", sim, ("s.toml", ("BOM", "byte-order", "byte order")),
             {"s.toml": "\ufeff" + scenario()}),
        Case(k, "a syntax error", sim, ("s.toml",), {"s.toml": "world = {\n"}),
        Case(k, "Latin-1 bytes", sim, ("s.toml",), {"s.toml": b'name = "caf\xe9"\n'}),
        Case(k, "binary garbage", sim, ("s.toml",), {"s.toml": bytes(range(256)) * 4}),
        Case(k, "an array nested 10000 deep", sim, ("s.toml",), {"s.toml": "x = " + deep_list(10000) + "\n"}),
        Case(k, "inline tables nested 3000 deep", sim, ("s.toml",),
             {"s.toml": "x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n"}),
        Case(k, "a duplicate key", sim, ("s.toml",), {"s.toml": 'name = "a"\nname = "b"\n'}),
        Case(k, "--scenario names no file", ("simulate", "--scenario", "nope.toml", "--out", "out"), ("nope.toml",)),
        Case(k, "--scenario names a folder", ("simulate", "--scenario", "folder.toml", "--out", "out"),
             ("folder.toml",), {"folder.toml": FOLDER}),
        Case(k, "--scenario names a TSV", ("simulate", "--scenario", "data.tsv", "--out", "out"), ("data.tsv",),
             {"data.tsv": errors_tsv()}),
        Case(k, "reproduce --scenarios names a folder", (*REPRO[:3], "--scenarios", "folder.toml", *REPRO[5:],
                                                         "--out", "out"), ("folder.toml",), {"folder.toml": FOLDER}),
    ]
    c += [Case(k, f"grid: {what}", SWEEP, ("grid.toml", name), {"grid.toml": text}) for what, name, text in (
        ("an unknown key", "seed", grid(seed=0)),
        ("seeds as a string", "seeds", grid(seeds="0")),
        ("seeds count 0", "count", grid(seeds={"start": 0, "count": 0})),
        ("seeds start a string", "start", grid(seeds={"start": "a", "count": 1})),
        ("a bogus controller", "controllers", grid(controllers=["bogus"])),
        ("no controllers", "controllers", grid(controllers=[])),
        ("no scenarios", "scenarios", grid(scenarios=[])),
        ("two variants named alike", "variants", grid(variants=[{"name": "a"}, {"name": "a"}])),
        ("duration -1", "duration_s", grid(duration_s=-1.0)),
        ("a driver that is a number", "drivers", grid(drivers=[1])),
        ("a fractional seed", "seeds", grid(seeds=[0.5])),
        ("an unknown key in seeds", "step", grid(seeds={"start": 0, "count": 1, "step": 2})),
        ("variants as a string", "variants", grid(variants="x")),
        ("a syntax error", "grid.toml", "scenarios = [\n"),
    )]
    c += [
        Case(k, "grid: a scenario file missing", SWEEP, ("missing.toml",),
             {"grid.toml": grid(scenarios=["missing.toml"])}),
        Case(k, "grid: a driver profile missing", SWEEP, ("nonexistent-profile",),
             {"grid.toml": grid(drivers=["nonexistent-profile"])}),
        Case(k, "grid: a variant setting without '='", SWEEP, ("nokey", ("grid.toml", "variants")),
             {"grid.toml": grid(variants=[{"name": "v", "settings": ["nokey"]}])}),
        Case(k, "grid: a setting of an unknown key", SWEEP, ("bogus", ("grid.toml", "settings")),
             {"grid.toml": grid(settings=["bogus.key=1"])}),
        Case(k, "grid: a byte-order mark", SWEEP, ("grid.toml", ("BOM", "byte-order", "byte order")),
             {"grid.toml": "\ufeff" + grid()}),
        Case(k, "grid: no such file", ("sweep", "nope.toml", "--out", "out"), ("nope.toml",)),
    ]
    argv = (*SESSION, "--protocol", "p.toml", "--out", "out")
    c += [
        Case(k, "protocol: an unknown top-level key", argv, ("p.toml", "colour"),
             {"p.toml": protocol({"colour": "red"})}),
        Case(k, "protocol: a byte-order mark", argv, ("p.toml", ("BOM", "byte-order", "byte order")),
             {"p.toml": "\ufeff" + protocol()}),
        Case(k, "protocol: a syntax error", argv, ("p.toml",), {"p.toml": "[practice\n"}),
        Case(k, "protocol: blocks as a table", argv, ("p.toml", "blocks"),
             {"p.toml": toml_document({k2: v for k2, v in protocol_doc().items() if k2 != "blocks"}
                                      | {"blocks": {"name": "x"}})}),
    ]
    c += [Case(k, f"reproduce --set {what}", (*REPRO, "--set", setting, "--out", "out"), names_)
          for what, setting, names_ in (
              ("without '='", "noequals", ("--set",)), ("with an empty key", "=5", ("--set",)),
              ("with a value that is not TOML", "world.step_s=abc", ("step_s",)),
              ("of an unknown key", "world.nokey=1", ("nokey",)),
              ("below a number", "world.step_s.x=1", ("step_s",)),
              ("of a string step", 'world.step_s="0.5"', ("step_s",)),
              ("replacing a table", "world=5", ("world",)),
              ("of an unknown controller", 'controller.name="bogus"', ("controller.name",)),
              ("with a blank key", " =1", ("--set",)))]
    return c


def tables() -> list[Case]:
    k = "tables"

    def add(what, name, content, argv=None):
        c.append(Case(k, f"fit {what}", argv or ("fit", name, f"--bins={BINS}", "-o", "p.json"), (name,),
                      {name: content}))

    c: list[Case] = []
    add("a TSV with no error column", "data.tsv", "x\ty\n1\t2\n3\t4\n")
    add("a string among the errors", "data.tsv", "error_mps2\n0.1\nabc\n0.2\n")
    add("only missing values", "data.tsv", "error_mps2\nnan\nnan\nnan\n")
    add("an empty file", "data.tsv", "")
    add("a header only", "data.tsv", "error_mps2\n")
    add("binary garbage", "data.tsv", bytes(range(256)) * 8)
    add("a text file named .parquet", "data.parquet", errors_tsv())
    add("a CSV with tabs", "data.csv", "error_mps2\trun\n0.1\t1\n0.2\t1\n")
    add("negative bins", "data.tsv", "error_bin\n0\n-1\n2\n")
    add("fractional bins", "data.tsv", "error_bin\n0\n1.5\n2\n")
    add("bin 9 of 5", "data.tsv", "error_bin\n0\n9\n2\n")
    add("bin 1e30", "data.tsv", "error_bin\n0\n1000000000000000000000000000000\n2\n")
    add("an infinite error", "data.tsv", "error_mps2\n0.1\ninf\n0.2\n")
    add("a minus-infinite error", "data.tsv", "error_mps2\n0.1\n-inf\n0.2\n")
    add("a ragged row", "data.csv", "error_mps2,run\n0.1,1\n0.2,1,7,8\n0.1,1\n")
    add("an unterminated quote", "data.csv", 'error_mps2,run\n"0.1,1\n0.2,1\n')
    add("Latin-1 bytes", "data.tsv", b"error_mps2\tnote\n0.1\tcaf\xe9\n0.2\tb\n")
    add("one sample", "data.tsv", "error_mps2\n0.1\n")
    add("a parquet file of strings", "data.parquet", parquet({"error_mps2": ["a", "b", "c"]}))
    add("a parquet file of missing values", "data.parquet", parquet({"error_mps2": [None, None, None]}))
    add("a folder named .tsv", "data.tsv", FOLDER)
    c += [
        Case(k, "fit a folder without session files", ("fit", "folder", f"--bins={BINS}", "-o", "p.json"),
             ("folder",), {"folder/notes.txt": "nothing\n"}),
        Case(k, "fit a session folder with a malformed run", ("fit", "lab", f"--bins={BINS}", "-o", "p.json"),
             ("run-1_beh.tsv",), {"lab/sub-P01/ses-1/beh/sub-P01_ses-1_task-ecodrive_run-1_beh.tsv":
                                  "onset_s\tx\n0\t1\n"}),
        Case(k, "fit a session folder with garbage in a run", ("fit", "lab", f"--bins={BINS}", "-o", "p.json"),
             ("run-1_beh.tsv",), {"lab/sub-P01/ses-1/beh/sub-P01_ses-1_task-ecodrive_run-1_beh.tsv":
                                  bytes(range(256)) * 8}),
        Case(k, "fit a file that does not exist", ("fit", "missing.tsv", f"--bins={BINS}", "-o", "p.json"),
             ("missing.tsv",)),
        Case(k, "fit a .txt file", ("fit", "data.txt", f"--bins={BINS}", "-o", "p.json"), ("data.txt",),
             {"data.txt": errors_tsv()}),
        Case(k, "fit a good file and a broken one", ("fit", "good.tsv", "bad.tsv", f"--bins={BINS}", "-o", "p.json"),
             ("bad.tsv",), {"good.tsv": errors_tsv(), "bad.tsv": "error_mps2\nabc\n"}),
    ]
    return c


def flags() -> list[Case]:
    k = "flags"
    repro = lambda *extra, names=(): Case(k, "reproduce " + " ".join(extra), ("reproduce", "--runs", "1", "--duration",
                                                                               "5", "--workers", "1", *extra, "--out",
                                                                               "out"), names)
    c = [
        Case(k, "reproduce --runs 0", (*REPRO[:1], "--runs", "0", *REPRO[3:], "--out", "out"), ("--runs",)),
        Case(k, "reproduce --runs -1", (*REPRO[:1], "--runs", "-1", *REPRO[3:], "--out", "out"), ("--runs",)),
        Case(k, "reproduce --workers 0", (*REPRO[:-1], "0", "--out", "out"), ("--workers",)),
        Case(k, "reproduce --workers -1", (*REPRO[:-1], "-1", "--out", "out"), ("--workers",)),
        repro("--scenarios", "1", "--controllers=", names=("--controllers",)),
        repro("--scenarios", "1", "--controllers", "bogus", names=("--controllers",)),
        repro("--scenarios", "1", "--controllers", "glosa,,bogus", names=("--controllers",)),
        repro("--controllers", "glosa", "--scenarios=", names=("--scenarios",)),
        repro("--controllers", "glosa", "--scenarios", "3", names=(("--scenarios", "3"),)),
        repro("--controllers", "glosa", "--scenarios", ",", names=("--scenarios",)),
    ]
    for address in ("notaurl", "tcp://", "http://x:y"):
        c.append(Case(k, f"reproduce --scheduler {address}", ("reproduce", "--runs", "1", "--scenarios", "1",
                                                              "--controllers", "glosa", "--duration", "5",
                                                              "--scheduler", address, "--out", "out"),
                      ("--scheduler",), timeout_s=45))
    c += [Case(k, f"sweep --workers {n}", ("sweep", "grid.toml", f"--workers={n}", "--out", "out"), ("--workers",),
               {"grid.toml": grid()}) for n in ("0", "-1")]
    c.append(Case(k, "sweep --scheduler notaurl", ("sweep", "grid.toml", "--scheduler", "notaurl", "--out", "out"),
                  ("--scheduler",), {"grid.toml": grid()}, timeout_s=45))
    tree = ("tree", "--profile", "paper-scenario-1")
    c += [Case(k, f"tree --root {r}", (*tree, f"--root={r}"), ("--root",)) for r in ("-1", "5", str(10 ** 20))]
    c += [Case(k, f"tree {flag} {v}", (*tree, "--root", "2", "--method", method, f"{flag}={v}"), (flag,))
          for flag, v, method in (("--horizon", "0", "sampled"), ("--horizon", "-1", "most_probable"),
                                  ("--k", "0", "most_probable"), ("--k", "-1", "most_probable"),
                                  ("--n-max", "0", "sampled"), ("--n-max", "-5", "monte_carlo"))]
    c += [Case(k, "tree --profile ''", ("tree", "--profile", "", "--root", "0"), ("--profile",)),
          Case(k, "tree --profile names no file", ("tree", "--profile", "missing.json", "--root", "0"),
               ("missing.json",)),
          Case(k, "tree --profile names no shipped profile", ("tree", "--profile", "paper-scenario-3", "--root", "0"),
               ("paper-scenario-3",))]
    fit = lambda what, bins, names=("--bins",), data=None: Case(
        k, f"fit --bins {what}", ("fit", "data.tsv", f"--bins={bins}", "--prior", "uniform", "-o", "p.json"), names,
        {"data.tsv": data or errors_tsv()})
    c += [fit("empty", ""), fit("a", "a"), fit("one value", "1"), fit("auto:", "auto:"), fit("auto:x", "auto:x"),
          fit("auto:1", "auto:1"), fit("auto:-3", "auto:-3"), fit("0,0", "0,0"), fit("1,0", "1,0"),
          fit("nan,0,1", "nan,0,1"), fit("-inf,0", "-inf,0"), fit("0,,1", "0,,1"), fit("1e400,0", "0,1e400"),
          fit("auto:5 on bin data", "auto:5", data="error_bin\n0\n1\n2\n1\n0\n")]
    c += [Case(k, "fit --prior names nothing", ("fit", "data.tsv", f"--bins={BINS}", "--prior", "bogus-prior", "-o",
                                                "p.json"), ("bogus-prior",), {"data.tsv": errors_tsv()}),
          Case(k, "fit --prior paper with 3 bins", ("fit", "data.tsv", "--bins=-0.2,0,0.2", "-o", "p.json"),
               ("--prior",), {"data.tsv": errors_tsv()}),
          Case(k, "fit --prior names a folder", ("fit", "data.tsv", f"--bins={BINS}", "--prior", "folder", "-o",
                                                 "p.json"), ("folder",), {"data.tsv": errors_tsv(), "folder": FOLDER})]
    three = json.dumps(merged(profile_doc(), {
        "bins": {"values_mps2": [-0.2, 0.0, 0.2], "edges_mps2": [-0.2, -0.1, 0.1, 0.2]},
        "Q": [[0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.5, 0.5]], "counts": [[0] * 3] * 3,
        "intervals": {"level": 0.95, "lower": [[0.0] * 3] * 3, "upper": [[1.0] * 3] * 3}, "driver_id": "three"}))
    c += [Case(k, "profile show names no profile", ("profile", "show", "nope"), ("nope",)),
          Case(k, "profile compare of different bins", ("profile", "compare", "paper-scenario-1", "three.json"),
               (("three", "paper-scenario-1"),), {"three.json": three})]
    c += [Case(k, f"bench --problems {n}", ("bench", f"--problems={n}"), ("--problems",)) for n in ("0", "9", "-1")]
    s = ("session", "--participant", "P01", "--headless", "--synthetic", "markov:paper-scenario-1", "--duration", "1")
    c += [Case(k, f"session {flag} {v}", (*s, f"{flag}={v}", "--out", "out"), (flag,))
          for flag, v in (("--session", "0"), ("--session", "-1"), ("--window", "abc"), ("--window", "0x0"),
                          ("--window", "-1x5"), ("--window", "1280x"), ("--window", "1e3x720"))]
    c += [Case(k, f"session --duration {d}", ("session", "--participant", "P01", "--headless", "--synthetic",
                                              "markov:paper-scenario-1", f"--duration={d}", "--out", "out"),
               ("--duration",)) for d in ("0", "-1", "nan")]
    c += [Case(k, f"session --synthetic {v}", ("session", "--participant", "P01", "--headless", "--synthetic", v,
                                               "--duration", "1", "--out", "out"), (("--synthetic", v),))
          for v in ("bogus", "markov:", "markov:missing", "human:x")]
    c += [Case(k, "session --headless without --synthetic", ("session", "--participant", "P01", "--headless",
                                                             "--duration", "1", "--out", "out"), ("--synthetic",)),
          Case(k, "session --input joystick --device 99 (no joystick)",
               ("session", "--participant", "P01", "--input", "joystick", "--device", "99", "--duration", "1",
                "--out", "out"), ("--device",)),
          Case(k, "session --input joystick --device -1", ("session", "--participant", "P01", "--input", "joystick",
                                                           "--device=-1", "--duration", "1", "--out", "out"),
               ("--device",)),
          Case(k, "session --calibration names a folder", ("session", "--participant", "P01", "--input", "joystick",
                                                           "--calibration", "folder", "--duration", "1", "--out",
                                                           "out"), (("--calibration", "folder", "--device"),),
               {"folder": FOLDER})]
    c += [Case(k, f"calibrate {flag} {v}", ("calibrate", f"{flag}={v}"), (flag,))
          for flag, v in (("--device", "-1"), ("--device", "99"), ("--deadzone", "2"), ("--deadzone", "-0.1"),
                          ("--deadzone", "nan"), ("--deadzone", "0.5"), ("--deadzone", "1"))]
    c += [Case(k, "recover a path that does not exist", ("recover", "missing"), ("missing",)),
          Case(k, "recover ''", ("recover", ""), (("recover", "path", "PATH"),)),
          Case(k, "recover a text file", ("recover", "notes.txt"), ("notes.txt",), {"notes.txt": "hello\n"}),
          Case(k, "recover a table that is not a run", ("recover", "data.tsv"), ("data.tsv",),
               {"data.tsv": errors_tsv()})]
    return c


def reruns() -> list[Case]:
    """Reruns into recorded results: refused, naming what differs, and nothing of them changed."""
    k = "resume"

    def corrupt(pattern: str, content: bytes | str):
        def mutate(cwd: Path) -> None:
            for path in sorted(cwd.glob(pattern))[:1]:
                path.write_bytes(content if isinstance(content, bytes) else content.encode())
        return mutate

    R = ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "glosa", "--duration", "5", "--workers", "1")
    c = [
        Case(k, "simulate into an earlier result", (*SIM, "--out", "S"), (("--out", "--overwrite"),),
             fixture="simulate"),
        Case(k, "simulate into an earlier result with another seed", (*SIM, "--seed", "3", "--out", "S"),
             (("--out", "--overwrite"),), fixture="simulate"),
        Case(k, "fit -o an existing profile", (*FIT[:3], "-o", "old.json"), (("-o", "--output", "--overwrite"),),
             {"data.tsv": errors_tsv(), "old.json": json.dumps(profile_doc())}),
        Case(k, "reproduce rerun with another --set", (*R, "--set", "world.road.timing.red_s=[30.0, 35.0]",
                                                       "--out", "R"), ("red_s",), fixture="reproduce"),
        Case(k, "reproduce rerun with another glosa gain", (*R, "--set", "controller.glosa.gain_per_s=0.5",
                                                            "--out", "R"), ("gain_per_s",), fixture="reproduce"),
        Case(k, "reproduce rerun with another --duration",
             ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "glosa", "--duration", "6",
              "--workers", "1", "--out", "R"), (("--duration", "duration_s"),), fixture="reproduce"),
        Case(k, "reproduce rerun over a truncated episode JSON", (*R, "--out", "R"), ("episodes",),
             fixture="reproduce", mutate=corrupt("R/episodes/*.json", '{"scenario": ')),
        Case(k, "reproduce rerun over a corrupt episode parquet", (*R, "--out", "R"), ("episodes",),
             fixture="reproduce", mutate=corrupt("R/episodes/*.parquet", b"PAR1 not really")),
        Case(k, "reproduce rerun over a deeply nested meta.json", (*R, "--out", "R"), ("meta.json",),
             fixture="reproduce", mutate=corrupt("R/meta.json", deep_list(100000))),
        Case(k, "reproduce rerun over meta.json = []", (*R, "--out", "R"), ("meta.json",), fixture="reproduce",
             mutate=corrupt("R/meta.json", "[]")),
        Case(k, "sweep rerun with other settings", ("sweep", "grid2.toml", "--workers", "1", "--out", "W"),
             (("grid2.toml", "settings", "gain_per_s"),),
             {"grid2.toml": grid(settings=["controller.glosa.gain_per_s=0.5"])},
             fixture="sweep"),
        Case(k, "sweep rerun with another duration", ("sweep", "grid2.toml", "--workers", "1", "--out", "W"),
             (("grid2.toml", "duration_s"),), {"grid2.toml": grid(duration_s=6.0)}, fixture="sweep"),
        Case(k, "sweep rerun over a truncated episode JSON", ("sweep", "grid.toml", "--workers", "1", "--out", "W"),
             ("episodes",), fixture="sweep", mutate=corrupt("W/episodes/*.json", '{"scenario": ')),
    ]
    for what, sidecar in (("not JSON", "{\"status\": \"runn"), ("a JSON list", "[1, 2]"),
                          ("nested 100000 deep", deep_list(100000)),
                          ("a 5000-digit number", '{"status": "running", "run": ' + "1" * 5000 + "}"),
                          ("not UTF-8", b'{"status": "running", "x": "caf\xe9"}')):
        c.append(Case(k, f"recover a sidecar that is {what}", ("recover", "out"), ("run-1_beh.json",),
                      run_folder(sidecar)))
    c.append(Case(k, "recover a running run whose beh.tsv is a folder", ("recover", "out"), ("beh.tsv",),
                  run_folder('{"status": "running"}', beh=FOLDER)))
    return c


def flag_syntax() -> list[Case]:
    k = "flag-syntax"
    return [Case(k, what, argv, (name,)) for what, argv, name in (
        ("simulate --seed abc", ("simulate", "--seed", "abc", "--out", "out"), "--seed"),
        ("simulate --vehicles 2.5", ("simulate", "--vehicles", "2.5", "--out", "out"), "--vehicles"),
        ("simulate --duration abc", ("simulate", "--duration", "abc", "--out", "out"), "--duration"),
        ("simulate without --out", ("simulate",), "--out"),
        ("simulate --bogus", ("simulate", "--bogus", "--out", "out"), "--bogus"),
        ("simulate --controller bogus", ("simulate", "--controller", "bogus", "--out", "out"), "--controller"),
        ("tree --method bogus", ("tree", "--profile", "paper-scenario-1", "--root", "0", "--method", "bogus"),
         "--method"),
        ("tree without --root", ("tree", "--profile", "paper-scenario-1"), "--root"),
        ("reproduce --runs x", ("reproduce", "--runs", "x", "--out", "out"), "--runs"),
        ("session without --participant", ("session", "--out", "out"), "--participant"),
        ("profile without an action", ("profile",), "ACTION"),
        ("fit without inputs", ("fit", "--bins", "auto:5", "-o", "p.json"), "INPUT"),
        ("calibrate --device x", ("calibrate", "--device", "x"), "--device"),
        ("bench --problems x", ("bench", "--problems", "x"), "--problems"),
    )]


def corpus() -> list[Case]:
    from bad_input_analysis import analysis  # issue 12's class, in its own module (it imports this one)

    return (sizes() + nonsense() + output() + json_profiles() + protocols() + participants() + names() + tomls()
            + tables() + flags() + reruns() + flag_syntax() + analysis())
