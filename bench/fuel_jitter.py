"""How each fuel model prices a driver's jitter: why ideal − passive changes sign across models.

    python bench/fuel_jitter.py [--seeds 8] [--scenarios paper-1,paper-2] [--jobs 2]

``ideal`` (a driver who follows the plan exactly) and ``passive`` (the paper's Markov
driver, whose errors the plan ignores) plan with the same Eq. 2 objective and cross light
6 at the same time; they differ in the driver's 0.5 s tracking errors. Two tables per
scenario, each a paired difference over seeds in % of route mpg (to light 6) with 95% t
intervals:

1. **Jitter alone.** The ideal's own trace with zero-mean white noise of standard
   deviation sigma added to its applied control, re-run through Eq. 1 from the same start
   (seeded; the noise has no plan behind it) and scored to the same time. A model that
   credits this noise rewards a trace for its jitter, not for its plan.
2. **The scoring's time base.** ideal − passive with every model scored on samples of
   0.5, 1 and 2 s (the speed at each sample's start and the mean applied control over it).
"""

import argparse
import contextlib

import numpy as np
import pandas as pd

from sim.fuel_models import FUEL_MODELS, score_trace
from sim.vehicle import step as vehicle_step
from study.executor import run_all
from study.headless.fuel_report import relative_saving
from study.headless.tasks import EpisodeTask, run_episode_task
from study.scenario import load_scenario, with_overrides

SIGMAS_MPS2 = (0.05, 0.10, 0.15, 0.30)
SAMPLES_S = (0.5, 1.0, 2.0)
NOISE_STREAM = 97
"""The noise's stream in the episode seed (the episode's own streams are 1-3)."""


def route_steps(outcome, step_s: float) -> int:
    """Whole steps of the trace before it crosses light 6."""
    return int(outcome.records[0]["travel_time_s"] // step_s)


def economy(speeds, applied, world, sample_steps: int = 1) -> dict:
    """Distance over fuel (m/ml, proportional to mpg) under every model, on samples of ``sample_steps``."""
    n = speeds.size // sample_steps * sample_steps
    sampled = applied[:n].reshape(-1, sample_steps).mean(axis=1)
    fuel = score_trace(speeds[:n:sample_steps], sampled, world.step_s * sample_steps, world.vehicle, world.fuel,
                       world.scoring).step_fuel_ml
    distance = float(np.sum(speeds[:n]) * world.step_s)
    return {f"route_mpg_{m}": distance / float(np.sum(fuel[m])) for m in FUEL_MODELS if m in fuel}


def jittered(speeds, applied, sigma: float, world, rng) -> tuple[np.ndarray, np.ndarray]:
    """The trace re-run through Eq. 1 from its first speed with white noise added to the control."""
    noisy = np.clip(applied + rng.normal(0.0, sigma, applied.size), world.vehicle.u_min_mps2,
                    world.vehicle.u_max_mps2)
    out, v = np.empty_like(speeds), float(speeds[0])
    for k, u in enumerate(noisy):
        out[k] = v
        _, v = vehicle_step(0.0, v, float(u), world.step_s, world.vehicle)
    return out, noisy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--scenarios", default="paper-1,paper-2")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    tasks = [EpisodeTask(with_overrides(load_scenario(name), controller=controller, vehicles=1), seed, name)
             for name in args.scenarios.split(",") for controller in ("ideal", "passive")
             for seed in range(args.seeds)]
    jitter, sampled = [], []
    with contextlib.closing(run_all(run_episode_task, tasks, args.jobs, "jitter")) as done:
        for task, outcome in done:
            world = task.scenario.world
            k = route_steps(outcome, world.step_s)
            speeds = outcome.trajectory["speed_mps"].to_numpy()[:k]
            applied = outcome.trajectory["applied_control_mps2"].to_numpy()[:k]
            key = {"scenario": task.name, "seed": task.seed, "vehicle": 1}
            for seconds in SAMPLES_S:
                steps = int(round(seconds / world.step_s))
                sampled.append({**key, "controller": f"{task.controller}@{seconds:g}s",
                                **economy(speeds, applied, world, steps)})
            if task.controller == "ideal":
                jitter.append({**key, "controller": "ideal", **economy(speeds, applied, world)})
                rng = np.random.default_rng([task.seed, NOISE_STREAM])
                for sigma in SIGMAS_MPS2:
                    jitter.append({**key, "controller": f"sigma={sigma:g}",
                                   **economy(*jittered(speeds, applied, sigma, world, rng), world)})
    jitter, sampled = pd.DataFrame(jitter), pd.DataFrame(sampled)
    models = [m for m in FUEL_MODELS if f"route_mpg_{m}" in jitter]
    for name in args.scenarios.split(","):
        print(f"\n{name}: the ideal's trace with white noise on its control, against itself (% route mpg)\n")
        print("| noise sigma (m/s^2) | " + " | ".join(models) + " |")
        print("|" + "---|" * (len(models) + 1))
        for sigma in SIGMAS_MPS2:
            cells = [relative_saving(jitter, name, f"sigma={sigma:g}", "ideal", f"route_mpg_{m}").format(2)
                     for m in models]
            print(f"| {sigma:g} | " + " | ".join(cells) + " |")
        print(f"\n{name}: ideal − passive with each model scored on samples of (% route mpg)\n")
        print("| sample (s) | " + " | ".join(models) + " |")
        print("|" + "---|" * (len(models) + 1))
        for seconds in SAMPLES_S:
            cells = [relative_saving(sampled, name, f"ideal@{seconds:g}s", f"passive@{seconds:g}s",
                                     f"route_mpg_{m}").format(2) for m in models]
            print(f"| {seconds:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
