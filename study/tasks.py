"""One headless episode as a task for a process pool, and its result records.

A task is a small frozen description (scenario, overrides, controller, seed); the
worker loads the scenario, runs the episode, writes the trajectory Parquet file and the
per-vehicle records of the episode into the results folder, and returns the records.
A task whose record file exists is finished, so an interrupted study resumes.
"""

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from sim.files import write_json_atomically
from study.episodes import run_scenario
from study.scenario import load_scenario, with_overrides

SUMMARY_COLUMNS = (
    "scenario", "controller", "seed", "vehicle", "mpg", "fuel_ml", "distance_m", "idle_s", "stops",
    "red_violations", "collisions", "min_gap_m", "fallbacks", "solve_ms_median", "solve_ms_p95",
    "scenarios_median", "covered_probability_median", "route_mpg", "route_fuel_ml", "travel_time_s",
    "rms_tracking_error_mps2", "filtered_steps",
)


@dataclass(frozen=True)
class EpisodeTask:
    """One episode of a study.

    Attributes
    ----------
    scenario : str
        Shipped scenario name or scenario file.
    controller : str
    seed : int
    out : str
        Results folder.
    settings : tuple of str
        ``key=value`` scenario overrides.
    duration_s : float or None
        Episode length override.
    label : str
        Names the variant in file names and the ``scenario`` column (default: the
        scenario's own name).
    """

    scenario: str
    controller: str
    seed: int
    out: str
    settings: tuple[str, ...] = ()
    duration_s: float | None = None
    label: str = ""

    @property
    def key(self) -> str:
        name = self.label or Path(self.scenario).stem
        return f"{name}__{self.controller}__seed{self.seed:04d}"

    @property
    def record_path(self) -> Path:
        return Path(self.out) / "episodes" / f"{self.key}.json"

    @property
    def trajectory_path(self) -> Path:
        return Path(self.out) / "episodes" / f"{self.key}.parquet"

    def done(self) -> bool:
        return self.record_path.exists()


def run_episode_task(task: EpisodeTask) -> list[dict]:
    """Run the task's episode, write its files, and return its per-vehicle records."""
    scenario = with_overrides(load_scenario(task.scenario, task.settings), controller=task.controller,
                              duration_s=task.duration_s)
    result = run_scenario(scenario, task.seed)
    folder = task.record_path.parent
    folder.mkdir(parents=True, exist_ok=True)
    result.trajectory.to_parquet(task.trajectory_path, index=False)
    lights = Path(task.out) / "lights" / f"{task.label or scenario.name}__seed{task.seed:04d}.csv"
    lights.parent.mkdir(parents=True, exist_ok=True)
    result.lights.to_csv(lights, index=False)
    records = []
    for m in result.vehicles:
        metrics = asdict(m)
        metrics["vehicle"] = metrics.pop("id")
        records.append({"scenario": task.label or scenario.name, "controller": task.controller, "seed": task.seed,
                        **{k: metrics[k] for k in SUMMARY_COLUMNS if k in metrics}})
    write_json_atomically(task.record_path, {"task": asdict(task), "records": records,
                                             "events": result.events.to_dict("records")})
    return records


def read_records(task: EpisodeTask) -> list[dict]:
    """The records a finished task wrote."""
    return json.loads(task.record_path.read_text())["records"]
