"""``driverloop reproduce``: the paper's Tables 1 and 2, the 30-run comparison, and figures."""

from assist.mpc_controller import MPC_CONTROLLERS
from sim import software_version
from sim.files import write_json_atomically
from sim.fuel_models import NOT_AVAILABLE
from sim.sumo_emissions import sumo_available, sumo_version
from study.cli._outputs import output_folder
from study.cli._subcommand import add_subcommand
from study.errors import InputError
from study.executor import checked_workers, default_workers
from study.headless.figures import plot_reproduction
from study.headless.report import build_report
from study.headless.tasks import EpisodeFolder, EpisodeTask, collect, run_pending
from study.names import MAX_SEED, checked_name
from study.scenario import CONTROLLER_NAMES, load_scenario, scenario_labels, with_overrides
from study.scheduler import checked_scheduler

MAX_RUNS = 10_000
"""The most paired seeds a reproduction accepts (``--runs``)."""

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
    p.add_argument("--runs", type=int, default=30, help=f"paired seeds per scenario, 1 to {MAX_RUNS} (default 30)")
    p.add_argument("--seed", type=int, default=0, help=f"first seed, 0 to {MAX_SEED} (default 0)")
    p.add_argument("--scenarios", default="1,2", help="1, 2 (the paper's) or scenario files, comma-separated")
    p.add_argument("--controllers", default=",".join(MPC_CONTROLLERS), help="comma-separated (default: all)")
    p.add_argument("--duration", type=float, help="episode length in s (default: the scenario's, 400)")
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value, e.g. controller.mpc.smoothing.zeta_width_mps2=0.05")
    p.add_argument("--label", default="", help="name this variant (prefixes the scenario column): letters, digits, "
                                               "'.', '_' or '-'")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=default_workers(),
                       help="processes, 1 to 256 (default: one per core)")
    where.add_argument("--scheduler", help="run on a Dask distributed cluster, tcp://HOST:PORT")
    p.add_argument("--out", required=True, help="results folder (a rerun resumes it)")
    p.add_argument("--overwrite", action="store_true",
                   help="rerun the episodes in --out that were recorded with other settings or another version")


def scenario_names(text: str) -> list[str]:
    return [{"1": "paper-1", "2": "paper-2"}.get(item.strip(), item.strip()) for item in text.split(",") if item.strip()]


def checked_seeds(first: int, runs: int) -> list[int]:
    """The seeds ``first, ..., first + runs - 1``, checked against the documented limits."""
    if not 1 <= runs <= MAX_RUNS:
        raise InputError(f"--runs: expected an integer from 1 to {MAX_RUNS}, got {runs}")
    if not 0 <= first <= MAX_SEED - runs + 1:
        raise InputError(f"--seed: expected an integer from 0 to {MAX_SEED - runs + 1} (seeds run to {MAX_SEED}), "
                         f"got {first}")
    return list(range(first, first + runs))


def run(args) -> int:
    seeds = checked_seeds(args.seed, args.runs)
    checked_workers(args.workers)
    if args.label:
        checked_name(args.label, "--label")
    controllers = [c.strip() for c in args.controllers.split(",") if c.strip()]
    unknown = [c for c in controllers if c not in CONTROLLER_NAMES]
    if unknown or not controllers:
        raise InputError(f"--controllers: expected names among {', '.join(CONTROLLER_NAMES)}, "
                         f"got {args.controllers!r}")
    checked_scheduler(args.scheduler)
    scenarios = scenario_names(args.scenarios)
    if not scenarios:
        raise InputError(f"--scenarios: expected 1, 2 or scenario files, comma-separated, got {args.scenarios!r}")
    loaded = {name: load_scenario(name, tuple(args.settings)) for name in scenarios}
    resolved = {(name, c): with_overrides(loaded[name], controller=c, duration_s=args.duration)  # validate all
                for name in scenarios for c in controllers}                                    # before running
    labels = scenario_labels(scenarios)  # two unnamed road.toml files get distinct labels
    tasks = [EpisodeTask(resolved[name, controller], seed, _label(args.label, labels[name]))
             for name in scenarios for controller in controllers for seed in seeds]
    out = output_folder(args.out, "--out")  # "" is refused, not read as "."
    folder = EpisodeFolder(out)
    pending, wall = run_pending(folder, tasks, args.overwrite, args.workers, args.scheduler, "reproduce")
    summary = collect(tasks, folder)
    summary.to_csv(out / "summary.csv", index=False)
    first = resolved[scenarios[0], controllers[0]]
    meta = {
        "runs": args.runs, "seeds": seeds, "scenarios": scenarios, "controllers": controllers,
        "settings": list(args.settings), "label": args.label,
        "duration_s": first.world.duration_s, "route_light": first.world.route_light,
        "zeta_width_mps2": first.controller.mpc.smoothing.zeta_width_mps2,
        "tree": f"{first.controller.mpc.tree.method} (N_max {first.controller.mpc.tree.n_max}, "
                f"p_th {first.controller.mpc.tree.p_th:g}, K {first.controller.mpc.tree.k})",
        "discount_per_step": first.controller.mpc.discount_per_step,
        "discounted": list(first.controller.mpc.discounted),
        "fuel_models": list(first.world.scoring.scored()),
        "fuel_classes": {m: first.world.scoring.vehicle_class(m) for m in first.world.scoring.scored()},
        "sumo_version": sumo_version() if sumo_available() else NOT_AVAILABLE,
        "wall_time_s": wall, "episodes_run": len(pending),
        "workers": args.scheduler or args.workers,
        "software_version": software_version(), "episodes": str(out / "episodes"),
    }
    write_json_atomically(out / "meta.json", meta)
    (out / "report.md").write_text(build_report(summary, meta))
    plot_reproduction(summary, tasks, folder, seeds[0])
    print(f"{len(tasks)} episodes ({len(pending)} run now) in {wall:.0f} s; wrote {out}/summary.csv, "
          f"report.md and figures")
    return 0


def _label(label: str, name: str) -> str:
    """The name of a scenario's episodes: ``label:name``, or the scenario's own name."""
    checked_name(name, f"scenario {name!r}: name")
    return f"{label}:{name}" if label else name
