"""``driverloop reproduce``: the paper's Tables 1 and 2, the 30-run comparison, and figures."""

import json
import time
from pathlib import Path

import pandas as pd

from assist.mpc_controller import MPC_CONTROLLERS
from sim import software_version
from sim.files import write_json_atomically
from study.errors import InputError
from study.subcommand import add_subcommand
from study.executor import default_workers, run_all
from study.figures import plot_runs, plot_space_time, plot_speed_comparison
from study.report import build_report
from study.scenario import load_scenario
from study.tasks import SUMMARY_COLUMNS, EpisodeTask, read_records, run_episode_task

EXAMPLES = """examples:
  driverloop reproduce --out results/reproduce
  driverloop reproduce --runs 5 --scenarios 1 --controllers ideal,passive,smpc --out results/quick
  driverloop reproduce --runs 30 --set controller.mpc.discounted='["smpc"]' --label paper-discount --out results/ablation
  driverloop reproduce --set driver.profile='"heavy-footed"' --label heavy --out results/heavy
"""


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "reproduce", help="the paper's tables and figures over paired seeds",
        description="Run every controller on the same seeds (common random numbers) for the paper's scenarios "
                    "and write summary.csv, report.md and the figures.",
        examples=EXAMPLES, run=run)
    p.add_argument("--runs", type=int, default=30, help="paired seeds per scenario (default 30)")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--scenarios", default="1,2", help="1, 2 (the paper's) or scenario files, comma-separated")
    p.add_argument("--controllers", default=",".join(MPC_CONTROLLERS), help="comma-separated (default: all)")
    p.add_argument("--duration", type=float, help="episode length in s (default: the scenario's, 400)")
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value, e.g. controller.mpc.smoothing.zeta_width_mps2=0.05")
    p.add_argument("--label", default="", help="name this variant (prefixes the scenario column)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=default_workers(), help="processes (default: one per core)")
    where.add_argument("--scheduler", help="run on a Dask distributed cluster, tcp://HOST:PORT")
    p.add_argument("--out", type=Path, required=True, help="results folder (a rerun resumes it)")


def scenario_names(text: str) -> list[str]:
    return [{"1": "paper-1", "2": "paper-2"}.get(item.strip(), item.strip()) for item in text.split(",") if item.strip()]


def run(args) -> int:
    if args.runs < 1:
        raise InputError(f"--runs: expected an integer >= 1, got {args.runs}")
    if args.workers < 1:
        raise InputError(f"--workers: expected an integer >= 1, got {args.workers}")
    controllers = [c.strip() for c in args.controllers.split(",") if c.strip()]
    unknown = [c for c in controllers if c not in MPC_CONTROLLERS + ("glosa",)]
    if unknown or not controllers:
        raise InputError(f"--controllers: expected names among {', '.join(MPC_CONTROLLERS + ('glosa',))}, "
                         f"got {args.controllers!r}")
    scenarios = scenario_names(args.scenarios)
    loaded = {name: load_scenario(name, tuple(args.settings)) for name in scenarios}  # validate before running
    seeds = list(range(args.seed, args.seed + args.runs))
    tasks = [EpisodeTask(name, controller, seed, str(args.out), tuple(args.settings), args.duration,
                         label=_label(args.label, loaded[name].name))
             for name in scenarios for controller in controllers for seed in seeds]
    args.out.mkdir(parents=True, exist_ok=True)
    pending = [t for t in tasks if not t.done()]
    earlier_s = _earlier_wall_time_s(args.out / "meta.json") if len(pending) < len(tasks) else 0.0
    started = time.perf_counter()
    for _ in run_all(run_episode_task, pending, args.workers, "reproduce", args.scheduler):
        pass
    wall = time.perf_counter() - started + earlier_s
    summary = pd.DataFrame([r for t in tasks for r in read_records(t)], columns=list(SUMMARY_COLUMNS))
    summary = summary.sort_values(["scenario", "controller", "seed", "vehicle"]).reset_index(drop=True)
    summary.to_csv(args.out / "summary.csv", index=False)
    first = next(iter(loaded.values()))
    meta = {
        "runs": args.runs, "seeds": seeds, "scenarios": scenarios, "controllers": controllers,
        "settings": list(args.settings), "label": args.label,
        "duration_s": args.duration or first.world.duration_s, "route_light": first.world.route_light,
        "zeta_width_mps2": first.controller.mpc.smoothing.zeta_width_mps2,
        "tree": f"{first.controller.mpc.tree.method} (N_max {first.controller.mpc.tree.n_max}, "
                f"p_th {first.controller.mpc.tree.p_th:g}, K {first.controller.mpc.tree.k})",
        "discount_per_step": first.controller.mpc.discount_per_step,
        "discounted": list(first.controller.mpc.discounted),
        "wall_time_s": wall, "episodes_run": len(pending),
        "workers": args.scheduler or args.workers,
        "software_version": software_version(), "episodes": str(args.out / "episodes"),
    }
    write_json_atomically(args.out / "meta.json", meta)
    (args.out / "report.md").write_text(build_report(summary, meta))
    _figures(summary, tasks, args.out, seeds[0])
    print(f"{len(tasks)} episodes ({len(pending)} run now) in {wall:.0f} s; wrote {args.out}/summary.csv, "
          f"report.md and figures")
    return 0


def _earlier_wall_time_s(meta_path: Path) -> float:
    """Wall time of the runs a resumed reproduction builds on (0 when they left no meta.json)."""
    if not meta_path.exists():
        return 0.0
    try:
        return float(json.loads(meta_path.read_text())["wall_time_s"])
    except (ValueError, KeyError, TypeError):
        raise InputError(f"{meta_path}: field 'wall_time_s': expected a JSON object with a number of seconds "
                         "(delete the file to resume without it)") from None


def _label(label: str, name: str) -> str:
    return f"{label}:{name}" if label else ""


def _figures(summary: pd.DataFrame, tasks: list[EpisodeTask], out: Path, seed: int) -> None:
    present = set(summary["controller"])
    for scenario in dict.fromkeys(summary["scenario"]):
        safe = scenario.replace(":", "_")
        compared = tuple(c for c in ("smpc", "ce", "frozen") if c in present)
        if compared:
            plot_runs(summary, scenario, compared, out / f"{safe}_runs.png")
        first = {t.controller: t for t in tasks if t.seed == seed and (t.label or Path(t.scenario).stem) == scenario}
        speeds = {c: pd.read_parquet(first[c].trajectory_path) for c in ("ideal", "smpc", "passive") if c in first}
        if speeds:
            plot_speed_comparison(speeds, out / f"{safe}_speeds.png",
                                  f"{scenario}, seed {seed}: speed profiles ({', '.join(speeds)})")
        shown = next((c for c in ("smpc", *first) if c in first), None)
        if shown is not None:
            lights = pd.read_csv(out / "lights" / f"{scenario}__seed{seed:04d}.csv")
            plot_space_time(pd.read_parquet(first[shown].trajectory_path), lights,
                            out / f"{safe}_space_time.png", f"{scenario}, {shown}, seed {seed}")
    (out / "figures.json").write_text(json.dumps(sorted(p.name for p in out.glob("*.png"))))
