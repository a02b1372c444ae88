"""Which fuel objective's savings survive every fuel model: the MPC planning with each.

    python bench/fuel_objectives.py [--seeds 8] [--scenarios paper-1,paper-2] [--vehicles 1]
        [--controllers passive,ideal,oracle,none] [--objectives eq2,hbefa4,phemlight5,sumo,sumo-max]
        [--set KEY=VALUE] [--jobs 2]

Every controller of the MPC family plans with each ``controller.mpc.fuel_model`` on the
same seeds, and every trace is scored by Eq. 2, HBEFA4 and PHEMlight5 (SUMO's own code).
Per scenario it prints, for each controller, objective and fuel weight c1
(``--fuel-weights``), the saving in route mpg (to light 6: equal road) against ``passive``
planning with Eq. 2 at the first weight (today's baseline) under each model, paired over
seeds, as % with 95% t intervals, the travel time's difference, the
stops and the standard deviation of the acceleration (pulse-and-glide shows there). The
oracle planning with a model's own objective is the limit of what a plan can save under
that model. ``none`` (driving without advice) plans nothing, so it runs once.
"""

import argparse
import contextlib

import numpy as np
import pandas as pd

from sim.fuel_fit import OBJECTIVES
from sim.fuel_models import FUEL_MODELS, kinematic_acceleration_mps2
from sim.params import VehicleParams
from study.executor import run_all
from study.headless.fuel_report import relative_saving
from study.headless.tasks import EpisodeTask, run_episode_task
from study.scenario import load_scenario, with_overrides



def tasks_for(scenarios, controllers, objectives, weights, seeds, vehicles, settings=()) -> list[EpisodeTask]:
    """Every controller with every objective at every fuel weight (``none``, which plans nothing, once)."""
    tasks = []
    for name in scenarios:
        for weight in weights:
            for objective in objectives:
                base = load_scenario(name, (*settings, f'controller.mpc.fuel_model="{objective}"',
                                            f"controller.mpc.weights.fuel_per_m={weight}"))
                for controller in controllers:
                    if controller == "none" and (objective, weight) != (objectives[0], weights[0]):
                        continue
                    scenario = with_overrides(base, controller=controller, vehicles=vehicles)
                    tasks += [EpisodeTask(scenario, seed, name) for seed in seeds]
    return tasks


def label(task: EpisodeTask) -> str:
    """``controller/objective/c1=weight``, or ``none``."""
    mpc = task.scenario.controller.mpc
    return "none" if task.controller == "none" else f"{task.controller}/{mpc.fuel_model}/c1={mpc.weights.fuel_per_m:g}"


def acceleration_spread(outcome, vehicle: VehicleParams, step_s: float) -> float:
    rows = outcome.trajectory
    return float(np.std(kinematic_acceleration_mps2(rows["speed_mps"].to_numpy(),
                                                    rows["applied_control_mps2"].to_numpy(), step_s, vehicle)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--scenarios", default="paper-1,paper-2")
    parser.add_argument("--vehicles", type=int, default=1)
    parser.add_argument("--controllers", default="passive,ideal,oracle,none")
    parser.add_argument("--objectives", default=",".join(OBJECTIVES))
    parser.add_argument("--fuel-weights", default="10", help="c1, the cost's weight on fuel per metre (default: "
                                                              "the scenarios' 10); the first with eq2 is the baseline")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario setting for every episode, e.g. "
                             "controller.mpc.weights.fuel_per_m=40")
    args = parser.parse_args()
    scenarios, objectives = args.scenarios.split(","), args.objectives.split(",")
    if "eq2" not in objectives or "passive" not in args.controllers.split(","):
        parser.error("the baseline, passive planning with eq2, must run: keep eq2 and passive")
    weights = [float(w) for w in args.fuel_weights.split(",")]
    baseline = f"passive/eq2/c1={weights[0]:g}"
    tasks = tasks_for(scenarios, args.controllers.split(","), objectives, weights, range(args.seeds), args.vehicles,
                      tuple(args.settings))
    rows, spread = [], {}
    with contextlib.closing(run_all(run_episode_task, tasks, args.jobs, "objectives")) as done:
        for task, outcome in done:
            for record in outcome.records:
                rows.append({**record, "controller": label(task)})
            spread.setdefault((task.name, label(task)), []).append(
                acceleration_spread(outcome, task.scenario.world.vehicle, task.scenario.world.step_s))
    summary = pd.DataFrame(rows)
    for name in scenarios:
        print(f"\n{name}, {args.vehicles} vehicle(s), seeds 0-{args.seeds - 1}: route mpg against {baseline} (%)\n")
        head = ["controller/objective"] + list(FUEL_MODELS) + ["travel time (%)", "stops", "std a (m/s^2)"]
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for controller in dict.fromkeys(summary.loc[summary["scenario"] == name, "controller"]):
            if controller == baseline:
                continue
            cells = [relative_saving(summary, name, controller, baseline, f"route_mpg_{m}").format(2)
                     for m in FUEL_MODELS]
            time = relative_saving(summary, name, controller, baseline, "travel_time_s").format(2)
            stops = summary.loc[(summary["scenario"] == name) & (summary["controller"] == controller), "stops"].mean()
            print(f"| {controller} | " + " | ".join(cells) + f" | {time} | {stops:.2f} | "
                  f"{np.mean(spread[name, controller]):.3f} |")
        print(f"\n{name}: route mpg against passive planning with the same objective (%)\n")
        print("| controller/objective | " + " | ".join(FUEL_MODELS) + " |")
        print("|" + "---|" * (len(FUEL_MODELS) + 1))
        for controller in dict.fromkeys(summary.loc[summary["scenario"] == name, "controller"]):
            kind, _, objective = controller.partition("/")
            if kind in ("passive", "none"):
                continue
            cells = [relative_saving(summary, name, controller, f"passive/{objective}", f"route_mpg_{m}").format(2)
                     for m in FUEL_MODELS]
            print(f"| {controller} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
