"""``driverloop simulate``: one headless episode."""

import json
import sys

from tqdm import tqdm

from drivermodel.synthetic import DRIVER_KINDS
from sim.sumo_corridor import write_corridor
from sim.sumo_emissions import sumo_available
from study.cli._outputs import output_folder
from study.cli._subcommand import add_subcommand
from study.episodes import run_scenario
from study.errors import InputError
from study.headless.figures import MAX_PANELS, plot_space_time, plot_speeds
from study.headless.files import episode_summary, vehicle_table, write_episode
from study.names import MAX_SEED, check_seed
from study.scenario import (CONTROLLER_NAMES, MAX_DURATION_S, MAX_VEHICLE_STEPS, MAX_VEHICLES, MIN_STEP_S,
                            load_scenario, with_overrides)

EXAMPLES = f"""examples:
  driverloop simulate --scenario paper-1 --out results/paper-1
  driverloop simulate --scenario paper-2 --driver perfect --seed 7 --out results/ideal --json
  driverloop simulate --scenario paper-1 --driver human --controller passive --out results/human
  driverloop simulate --scenario my-road.toml --vehicles 5 --duration 600 --out results/five
  driverloop simulate --scenario paper-1 --controller sumo-glosa --sumo-corridor --out results/sumo

limits (also for scenario files): duration <= {MAX_DURATION_S:g} s and a whole number of steps,
step_s >= {MIN_STEP_S:g} s, at most {MAX_VEHICLES} vehicles and {MAX_VEHICLE_STEPS:,} vehicle-steps;
speeds.png draws at most {MAX_PANELS} vehicles (evenly spaced, named in its title).
"""


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "simulate", help="run one headless episode",
        description="Run one headless episode and write trajectory.parquet, summary.json and figures.",
        examples=EXAMPLES, run=run)
    p.add_argument("--scenario", default="paper-1", help="paper-1, paper-2 or a scenario TOML file (default paper-1)")
    p.add_argument("--controller", choices=CONTROLLER_NAMES, help="override the scenario's controller")
    p.add_argument("--driver", choices=DRIVER_KINDS, help="override the scenario's driver")
    p.add_argument("--vehicles", type=int, help=f"number of vehicles, 1..{MAX_VEHICLES} (default: the scenario's)")
    p.add_argument("--duration", type=float,
                   help=f"episode length in s, at most {MAX_DURATION_S:g} and a multiple of the scenario's step "
                        "(default: the scenario's)")
    p.add_argument("--seed", type=int, default=0, help=f"episode seed, 0 to {MAX_SEED} (default 0)")
    p.add_argument("--out", required=True, help="results folder (created; refused if it holds a summary.json)")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier result in --out")
    p.add_argument("--json", action="store_true", help="print the summary JSON on stdout and nothing else")
    p.add_argument("--sumo-corridor", action="store_true",
                   help="also write the road, this seed's lights and the fleet as SUMO files into OUT/sumo/ "
                        "(sumo-gui -c OUT/sumo/corridor.sumocfg shows them; needs driverloop[sumo])")


def run(args) -> int:
    check_seed(args.seed)
    scenario = with_overrides(load_scenario(args.scenario), controller=args.controller, driver=args.driver,
                              vehicles=args.vehicles, duration_s=args.duration)
    if args.sumo_corridor and not sumo_available():
        raise InputError("--sumo-corridor: SUMO's netconvert writes the network, and SUMO is not installed: "
                         "pip install 'driverloop[sumo]'")
    out = output_folder(args.out, "--out", results=("summary.json",), overwrite=args.overwrite)
    with tqdm(total=scenario.world.steps, desc=f"{scenario.name} {scenario.controller.name}", unit="step",
              file=sys.stderr, disable=None, leave=False) as bar:
        result = run_scenario(scenario, args.seed, on_step=lambda k: bar.update(1))
    summary = episode_summary(result, scenario, args.scenario)
    driver = "SUMO's Krauss" if scenario.controller.name == "sumo-glosa" else scenario.driver.kind
    title = f"{scenario.name}, {scenario.controller.name}, {driver} driver, seed {args.seed}"
    figures = {"space_time.png": lambda path: plot_space_time(result.trajectory, result.lights, path, title),
               "speeds.png": lambda path: plot_speeds(result.trajectory, path, title)}
    write_episode(result, summary, out, figures)
    if args.sumo_corridor:
        write_corridor(scenario.world, scenario.controller.sumo_glosa, args.seed, out / "sumo")
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        print(title)
        print(vehicle_table(summary))
        print(f"mpg_<model> is fixed-time (after {scenario.world.duration_s:g} s); route_mpg_<model> and "
              f"travel_time_s are to light {scenario.world.route_light}; fuel models and classes: "
              + ", ".join(f"{m} ({c})" for m, c in summary["fuel_classes"].items()) + ".")
        print(f"wrote {out}/: trajectory.parquet summary.json space_time.png speeds.png"
              + (" sumo/corridor.sumocfg" if args.sumo_corridor else ""))
    return 0
