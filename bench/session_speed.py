"""How fast a headless synthetic session runs, where its time goes, and whether it still records the same.

Run: python bench/session.py speed [--synthetic pedal] [--keyboard-mode ramp] [--duration S] [--profile 15]
                                   [--against REF]

One ``driverloop session --headless --synthetic KIND`` through the default protocol runs in
a fresh Python process pinned to one core, in that process (the fast path: no pixels, the
planner inline, its problems built as needed; docs/design.md §13.1). The table gives the
simulated seconds, the wall and CPU time with and without the start-up (imports), and the
ratio to real time. ``--profile N`` adds cProfile's top N functions by own time (from a second run).
``--against REF`` runs the same session with the code of git commit REF (checked out into
a temporary folder and run from there) and compares the two recordings run by run: every
``_beh.tsv``, ``_frames.tsv`` and ``_events.tsv`` cell apart from the measured wall-clock
columns (``solve_ms``, ``frame_ms``).
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
WALL_CLOCK_COLUMNS = ("solve_ms", "frame_ms")
TABLES = ("beh.tsv", "frames.tsv", "events.tsv")

TIMED = """
import cProfile, io, json, os, pstats, sys, time
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
wall0, cpu0 = time.perf_counter(), time.process_time()
from study.cli import main
from study.cli import session
wall1, cpu1 = time.perf_counter(), time.process_time()
argv, top = json.loads(sys.argv[1]), int(sys.argv[2])
profile = cProfile.Profile() if top else None
if profile: profile.enable()
code = main(argv)
if profile: profile.disable()
wall2, cpu2 = time.perf_counter(), time.process_time()
stats = ""
if profile:
    out = io.StringIO()
    pstats.Stats(profile, stream=out).sort_stats("tottime").print_stats(top)
    stats = out.getvalue()
print(json.dumps({"code": code, "import_wall_s": wall1 - wall0, "import_cpu_s": cpu1 - cpu0,
                  "session_wall_s": wall2 - wall1, "session_cpu_s": cpu2 - cpu1, "profile": stats}))
"""


def session_argv(synthetic: str, keyboard_mode: str, duration_s: float | None, out: Path) -> list[str]:
    """The session's command line (participant P02, the default protocol)."""
    return ["session", "--participant", "P02", "--headless", "--synthetic", synthetic,
            *(("--keyboard-mode", keyboard_mode) if synthetic == "keyboard" else ()),
            *(("--duration", f"{duration_s:g}") if duration_s is not None else ()), "--out", str(out)]


def timed_session(argv: list[str], top: int, code_dir: Path | None = None) -> dict:
    """Run ``driverloop argv`` in a fresh process on one core (with the code in ``code_dir``
    if given, else the installed one); its timings, and cProfile's top ``top`` entries."""
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "MPLBACKEND": "Agg"}
    if code_dir is not None:
        env["PYTHONPATH"] = str(code_dir)
    done = subprocess.run([sys.executable, "-c", TIMED, json.dumps(argv), str(top)], capture_output=True,
                          text=True, env=env, cwd=code_dir or Path.cwd())
    if done.returncode != 0:
        raise RuntimeError(f"the timed session failed (exit {done.returncode}):\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def simulated_s(root: Path) -> float:
    """The simulated time of every run in ``root`` (their sidecars' ``duration_s``)."""
    return sum(json.loads(p.read_text())["duration_s"] for p in root.glob("sub-*/ses-*/beh/*_beh.json"))


def compare_recordings(new: Path, old: Path) -> list[str]:
    """The differences between two roots' runs (none: identical apart from wall-clock columns)."""
    differences = []
    new_runs = sorted(p.relative_to(new) for p in new.glob("sub-*/ses-*/beh/*_beh.tsv"))
    old_runs = sorted(p.relative_to(old) for p in old.glob("sub-*/ses-*/beh/*_beh.tsv"))
    if new_runs != old_runs:
        return [f"different runs: {[str(p) for p in new_runs]} against {[str(p) for p in old_runs]}"]
    for run in new_runs:
        stem = str(run)[: -len("beh.tsv")]
        for table in TABLES:
            a, b = (pd.read_csv(root / f"{stem}{table}", sep="\t", dtype=str, keep_default_na=False)
                    for root in (new, old))
            a, b = (t.drop(columns=[c for c in WALL_CLOCK_COLUMNS if c in t]) for t in (a, b))
            if list(a.columns) != list(b.columns):
                differences.append(f"{stem}{table}: columns {list(a.columns)} against {list(b.columns)}")
            elif not a.equals(b):
                cells = int((a != b).to_numpy().sum()) if a.shape == b.shape else -1
                differences.append(f"{stem}{table}: {a.shape} against {b.shape}, {cells} cell(s) differ")
    return differences


def checkout(ref: str, into: Path) -> None:
    """The tree of git commit ``ref`` of this repository, written into ``into``."""
    archive = subprocess.run(["git", "-C", str(HERE.parent), "archive", ref], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)


def speed(args) -> None:
    with tempfile.TemporaryDirectory(prefix="driverloop-speed-") as tmp:
        tmp = Path(tmp)
        argv = session_argv(args.synthetic, args.keyboard_mode, args.duration, tmp / "new")
        result = timed_session(argv, 0)  # timed without the profiler, which slows Python code down
        simulated = simulated_s(tmp / "new")
        who = args.synthetic + (f" ({args.keyboard_mode})" if args.synthetic == "keyboard" else "")
        total_wall = result["import_wall_s"] + result["session_wall_s"]
        print(f"headless session, synthetic {who}, default protocol, {simulated:g} s simulated, one core")
        print(f"{'':<22}{'wall_s':>9}{'cpu_s':>9}{'x_real_time':>13}")
        for label, wall, cpu in (("start-up (imports)", result["import_wall_s"], result["import_cpu_s"]),
                                 ("session", result["session_wall_s"], result["session_cpu_s"]),
                                 ("in all", total_wall, result["import_cpu_s"] + result["session_cpu_s"])):
            ratio = f"{simulated / wall:.1f}" if label != "start-up (imports)" else ""
            print(f"{label:<22}{wall:>9.2f}{cpu:>9.2f}{ratio:>13}")
        if args.profile:
            profiled = timed_session(session_argv(args.synthetic, args.keyboard_mode, args.duration, tmp / "profiled"),
                                     args.profile)
            print("\n(a second run, under cProfile)\n"
                  + "\n".join(line for line in profiled["profile"].splitlines() if line.strip()))
        if args.against:
            old_root = tmp / "old"
            code = tmp / "code"
            code.mkdir()
            checkout(args.against, code)
            timed_session(session_argv(args.synthetic, args.keyboard_mode, args.duration, old_root), 0, code)
            differences = compare_recordings(tmp / "new", old_root)
            runs = len(list((tmp / "new").glob("sub-*/ses-*/beh/*_beh.tsv")))
            print(f"\nagainst {args.against}: " + ("; ".join(differences) if differences else
                  f"identical recordings ({runs} runs: every cell of {', '.join(TABLES)} apart from "
                  f"{', '.join(WALL_CLOCK_COLUMNS)})"))
