"""``driverloop sweep``: a grid of scenarios x controllers x driver profiles x parameters x seeds.

The grid is TOML::

    scenarios = ["paper-1"]                      # shipped names or files
    controllers = ["passive", "smpc"]
    drivers = ["paper-scenario-1", "persistent"] # driver profiles; "" is the scenario's own driver
    seeds = {start = 0, count = 10}              # or a list [0, 1, 2]
    duration_s = 400.0                           # optional
    settings = ["controller.mpc.tree.k=20"]      # optional, applied to every episode

    [[variants]]                                 # optional parameter overrides; each is one variant
    name = "sigma-0.05"
    settings = ["controller.mpc.smoothing.zeta_width_mps2=0.05"]

Every cell is one episode, run on the local process pool or, with ``--scheduler``, on
a Dask distributed cluster. Each episode's files are written as it finishes, and a rerun
skips finished ones, so an interrupted sweep resumes.
"""

import time
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from assist.mpc_controller import MPC_CONTROLLERS
from sim.files import write_json_atomically
from sim.validation import require
from study.configfile import build, read_toml
from study.errors import InputError
from study.subcommand import add_subcommand
from study.executor import default_workers, run_all
from study.figures import plot_sweep
from study.scenario import load_scenario
from study.tasks import SUMMARY_COLUMNS, EpisodeTask, read_records, run_episode_task

EXAMPLES = """examples:
  driverloop sweep grid.toml --out results/sweep
  driverloop sweep grid.toml --out results/sweep --workers 8
  driverloop sweep grid.toml --out results/sweep --scheduler tcp://10.0.0.5:8786
"""


@dataclass(frozen=True)
class SeedRange:
    start: int = 0
    count: int = 1

    def __post_init__(self):
        require(self.count >= 1, "count", "an integer >= 1", self.count)


@dataclass(frozen=True)
class Variant:
    """A named set of ``key=value`` scenario overrides."""

    name: str = "base"
    settings: tuple[str, ...] = ()


@dataclass(frozen=True)
class Grid:
    """A sweep's grid (see the module docstring for the file)."""

    scenarios: tuple[str, ...] = ("paper-1",)
    controllers: tuple[str, ...] = ("passive", "smpc")
    drivers: tuple[str, ...] = ("",)
    seeds: SeedRange = SeedRange()
    seed_list: tuple[int, ...] = ()
    duration_s: float = 0.0
    settings: tuple[str, ...] = ()
    variants: tuple[Variant, ...] = (Variant(),)

    def __post_init__(self):
        names = MPC_CONTROLLERS + ("glosa",)
        require(all(c in names for c in self.controllers) and self.controllers, "controllers",
                "names among " + ", ".join(names), list(self.controllers))
        require(len(self.scenarios) >= 1, "scenarios", "at least one scenario")
        require(len({v.name for v in self.variants}) == len(self.variants), "variants", "distinct names")
        require(self.duration_s >= 0, "duration_s", "a number >= 0 (0: the scenario's)", self.duration_s)

    def seed_values(self) -> list[int]:
        return list(self.seed_list) or list(range(self.seeds.start, self.seeds.start + self.seeds.count))

    def tasks(self, out: Path) -> list[EpisodeTask]:
        """One episode task per cell of the grid."""
        tasks = []
        for scenario in self.scenarios:
            for driver in self.drivers:
                for variant in self.variants:
                    settings = self.settings + variant.settings + ((f'driver.profile="{driver}"',) if driver else ())
                    label = f"{variant.name}:{driver or 'own'}:{Path(scenario).stem}"
                    for controller in self.controllers:
                        for seed in self.seed_values():
                            tasks.append(EpisodeTask(scenario, controller, seed, str(out), settings,
                                                     self.duration_s or None, label=label))
        return tasks


def load_grid(path: Path) -> Grid:
    data = read_toml(path)
    if isinstance(data.get("seeds"), list):  # a plain list of seeds is allowed too
        data["seed_list"] = data.pop("seeds")
    return build(Grid, data, str(path))


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "sweep", help="run a grid of episodes on a process pool or a Dask cluster",
        description="Run every cell of a grid (scenarios x controllers x driver profiles x variants x seeds), "
                    "writing each episode as it finishes; a rerun resumes.",
        examples=EXAMPLES, run=run)
    p.add_argument("grid", type=Path, help="grid TOML")
    p.add_argument("--out", type=Path, required=True, help="results folder (a rerun resumes it)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=default_workers(), help="local processes (default: cores)")
    where.add_argument("--scheduler", help="a Dask distributed scheduler, tcp://HOST:PORT")


def run(args) -> int:
    grid = load_grid(args.grid)
    if args.workers < 1:
        raise InputError(f"--workers: expected an integer >= 1, got {args.workers}")
    tasks = grid.tasks(args.out)
    for scenario in grid.scenarios:  # validate every combination before running any
        for driver in grid.drivers:
            for variant in grid.variants:
                load_scenario(scenario, grid.settings + variant.settings
                              + ((f'driver.profile="{driver}"',) if driver else ()))
    args.out.mkdir(parents=True, exist_ok=True)
    pending = [t for t in tasks if not t.done()]
    started = time.perf_counter()
    for _ in run_all(run_episode_task, pending, args.workers, "sweep", args.scheduler):
        pass
    wall = time.perf_counter() - started
    summary = collect(tasks)
    summary.to_csv(args.out / "summary.csv", index=False)
    table = summary_table(summary)
    (args.out / "summary_table.csv").write_text(table.to_csv())
    plot_sweep(table, args.out / "sweep.png")
    write_json_atomically(args.out / "meta.json", {"grid": str(args.grid), "episodes": len(tasks),
                                                   "run_now": len(pending), "wall_time_s": wall,
                                                   "executor": args.scheduler or f"{args.workers} local processes"})
    print(table.to_string(float_format=lambda x: f"{x:.2f}"))
    print(f"{len(tasks)} episodes ({len(pending)} run now) in {wall:.0f} s; wrote {args.out}/summary.csv and sweep.png")
    return 0


def collect(tasks: list[EpisodeTask]) -> pd.DataFrame:
    summary = pd.DataFrame([r for t in tasks for r in read_records(t)], columns=list(SUMMARY_COLUMNS))
    return summary.sort_values(["scenario", "controller", "seed", "vehicle"]).reset_index(drop=True)


def summary_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Mean mpg, distance and safety by variant (the ``scenario`` column) and controller."""
    grouped = summary.groupby(["scenario", "controller"])
    return pd.DataFrame({
        "mpg": grouped["mpg"].mean(), "mpg_std": grouped["mpg"].std(), "distance_m": grouped["distance_m"].mean(),
        "runs": grouped["seed"].nunique(), "red_violations": grouped["red_violations"].sum(),
        "collisions": grouped["collisions"].sum(), "solve_ms_median": grouped["solve_ms_median"].median()})
