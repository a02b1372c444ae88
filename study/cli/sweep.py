"""``driverloop sweep``: run a grid of episodes (:mod:`study.headless.grid`) on a process pool
or a Dask cluster; a rerun resumes."""

from pathlib import Path

from sim.files import write_json_atomically
from study.cli._outputs import output_folder
from study.cli._subcommand import add_subcommand
from study.executor import checked_workers, default_workers
from study.headless.figures import plot_sweep
from study.headless.grid import load_grid, summary_table
from study.headless.tasks import EpisodeFolder, collect, run_pending
from study.scheduler import checked_scheduler

EXAMPLES = """examples:
  driverloop sweep grid.toml --out results/sweep
  driverloop sweep grid.toml --out results/sweep --workers 8
  driverloop sweep grid.toml --out results/sweep --scheduler tcp://10.0.0.5:8786
"""


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "sweep", help="run a grid of episodes on a process pool or a Dask cluster",
        description="Run every cell of a grid (scenarios x controllers x driver profiles x variants x seeds), "
                    "writing each episode as it finishes; a rerun resumes.",
        examples=EXAMPLES, run=run)
    p.add_argument("grid", type=Path, help="grid TOML")
    p.add_argument("--out", required=True, help="results folder (a rerun resumes it)")
    p.add_argument("--overwrite", action="store_true",
                   help="rerun the episodes in --out that were recorded with other settings or another version")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=default_workers(),
                       help="local processes, 1 to 256 (default: cores)")
    where.add_argument("--scheduler", help="a Dask distributed scheduler, tcp://HOST:PORT")


def run(args) -> int:
    grid = load_grid(args.grid)
    checked_workers(args.workers)
    checked_scheduler(args.scheduler)
    tasks = grid.tasks(str(args.grid))  # validates every combination before running any
    out = output_folder(args.out, "--out")  # "" is refused, not read as "."
    folder = EpisodeFolder(out)
    pending, wall = run_pending(folder, tasks, args.overwrite, args.workers, args.scheduler, "sweep")
    summary = collect(tasks, folder)
    summary.to_csv(out / "summary.csv", index=False)
    table = summary_table(summary)
    (out / "summary_table.csv").write_text(table.to_csv())
    plot_sweep(table, out / "sweep.png")
    write_json_atomically(out / "meta.json", {"grid": str(args.grid), "episodes": len(tasks),
                                                   "run_now": len(pending), "wall_time_s": wall,
                                                   "executor": args.scheduler or f"{args.workers} local processes"})
    print(table.to_string(float_format=lambda x: f"{x:.2f}"))
    print(f"{len(tasks)} episodes ({len(pending)} run now) in {wall:.0f} s; wrote {out}/summary.csv and sweep.png")
    return 0


