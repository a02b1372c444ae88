"""One headless episode as a task for a process pool or a Dask cluster, and its records.

A task is a small frozen description: the resolved scenario (every override, the
controller and the duration applied on the client), the seed, and the name its files
and summary rows carry. A worker runs it and returns everything the episode produced
(:class:`EpisodeOutcome`); it writes nothing, so workers need no disk shared with the
client. The client writes each outcome into the results folder
(:class:`EpisodeFolder`) as it arrives.

An episode's record is keyed by a hash of its configuration (the resolved scenario,
the seed and the software version). A rerun into the same folder keeps a recorded
episode only if its hash is the one the rerun would record; any other record is
refused, naming the first setting that differs, unless the rerun overwrites it.
"""

import contextlib
import json
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd
import pyarrow
import pyarrow.parquet

from sim import software_version
from sim.files import write_json_atomically
from sim.fuel_models import SUMO_MODELS
from sim.metrics import MODEL_COLUMNS
from sim.sumo_emissions import sumo_version
from study.episodes import run_scenario
from study.errors import InputError
from study.executor import run_all
from study.fingerprint import configuration_hash, first_difference, short
from study.headless.files import vehicle_record
from study.scenario import Scenario

SUMMARY_COLUMNS = (
    "scenario", "controller", "seed", "vehicle", "mpg", "fuel_ml", "distance_m", "idle_s", "stops",
    "red_violations", "collisions", "min_gap_m", "fallbacks", "solve_ms_median", "solve_ms_p95",
    "scenarios_median", "covered_probability_median", "route_mpg", "route_fuel_ml", "travel_time_s",
    "rms_tracking_error_mps2", "filtered_steps",
) + MODEL_COLUMNS

@dataclass(frozen=True)
class EpisodeTask:
    """One episode of a study.

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario: its file with every ``--set`` override, the controller
        and the duration applied, and validated.
    seed : int
    name : str
        Names the episode in file names and the ``scenario`` column (a label such as
        ``heavy:paper-1``, or the scenario's own name). Parts separated by ``:`` each
        follow :data:`study.names.NAME_PATTERN`.
    """

    scenario: Scenario
    seed: int
    name: str

    @property
    def controller(self) -> str:
        return self.scenario.controller.name

    @property
    def key(self) -> str:
        """The stem of the episode's file names."""
        return f"{self.name}__{self.controller}__seed{self.seed:04d}"

    def configuration(self) -> dict:
        """What the episode's numbers depend on: the resolved scenario, the seed, the
        software version and, when SUMO scores it, SUMO's (JSON-able)."""
        configuration = {"scenario": asdict(self.scenario), "seed": self.seed, "software_version": software_version()}
        if any(m in SUMO_MODELS for m in self.scenario.world.scoring.scored()):
            configuration["sumo_version"] = sumo_version()
        return configuration


@dataclass(frozen=True)
class EpisodeOutcome:
    """Everything an episode produced, returned by the worker for the client to write.

    Attributes
    ----------
    records : list of dict
        One summary row per vehicle (the columns :data:`SUMMARY_COLUMNS`).
    events : list of dict
        The episode's events (red-light violations, collisions, fallbacks).
    trajectory : pandas.DataFrame
    lights : pandas.DataFrame
    software_version : str
        The worker's driverloop version.
    """

    records: list
    events: list
    trajectory: pd.DataFrame
    lights: pd.DataFrame
    software_version: str


def run_episode_task(task: EpisodeTask) -> EpisodeOutcome:
    """Run the task's episode and return what it produced; writes no file."""
    result = run_scenario(task.scenario, task.seed)
    records = []
    for m in result.vehicles:
        metrics = vehicle_record(m)
        metrics["vehicle"] = metrics.pop("id")
        records.append({"scenario": task.name, "controller": task.controller, "seed": task.seed,
                        **{k: metrics[k] for k in SUMMARY_COLUMNS if k in metrics}})
    return EpisodeOutcome(records=records, events=result.events.to_dict("records"), trajectory=result.trajectory,
                          lights=result.lights, software_version=software_version())


@dataclass(frozen=True)
class EpisodeFolder:
    """A study's results folder: ``episodes/<key>.json`` and ``.parquet``, ``lights/``
    and ``meta.json``.

    Attributes
    ----------
    out : Path
        The folder (checked by :func:`study.cli._outputs.output_folder`).
    """

    out: Path

    def record_path(self, task: EpisodeTask) -> Path:
        return self.out / "episodes" / f"{task.key}.json"

    def trajectory_path(self, task: EpisodeTask) -> Path:
        return self.out / "episodes" / f"{task.key}.parquet"

    def lights_path(self, name: str, seed: int) -> Path:
        return self.out / "lights" / f"{name}__seed{seed:04d}.csv"

    def pending(self, tasks: list[EpisodeTask], overwrite: bool = False) -> list[EpisodeTask]:
        """The tasks to run: those without a record, and (with ``overwrite``) those whose
        record was made with another configuration.

        Raises
        ------
        InputError
            Without ``overwrite``, on the first record whose configuration hash differs
            from the task's (or that has none), naming the first setting that differs;
            or naming a recorded episode's file that cannot be read back. Raised before
            anything is run or written.
        """
        twice = [key for key, n in Counter(t.key for t in tasks).items() if n > 1]
        if twice:
            raise InputError(f"two episodes would share the files {twice[0]}.*: give the scenarios distinct names")
        pending = []
        for task in tasks:
            path = self.record_path(task)
            if not path.exists():
                pending.append(task)
                continue
            configuration = task.configuration()
            try:
                recorded = self._read(path)
            except InputError:
                if not overwrite:
                    raise
                pending.append(task)
                continue
            if recorded.get("configuration_hash") == configuration_hash(configuration):
                try:
                    self._check_readable(task)
                except InputError:
                    if not overwrite:
                        raise
                    pending.append(task)
                continue
            if not overwrite:
                raise InputError(f"--out {self.out}: {path.relative_to(self.out)} was "
                                 f"{_difference(recorded, configuration)}; pass --overwrite to rerun such "
                                 "episodes, or choose another folder")
            pending.append(task)
        return pending

    def write(self, task: EpisodeTask, outcome: EpisodeOutcome) -> None:
        """Write an episode's files; its record last, so a record means a complete episode.

        Raises
        ------
        InputError
            If the worker runs another driverloop version than this client.
        """
        configuration = task.configuration()
        if outcome.software_version != configuration["software_version"]:
            raise InputError(f"a worker runs driverloop {outcome.software_version}, this client "
                             f"{configuration['software_version']}: install the same version on every worker")
        self.trajectory_path(task).parent.mkdir(parents=True, exist_ok=True)
        outcome.trajectory.to_parquet(self.trajectory_path(task), index=False)
        lights = self.lights_path(task.name, task.seed)
        lights.parent.mkdir(parents=True, exist_ok=True)
        outcome.lights.to_csv(lights, index=False)
        write_json_atomically(self.record_path(task), {
            "task": {"name": task.name, "controller": task.controller, "seed": task.seed},
            "configuration_hash": configuration_hash(configuration), "configuration": configuration,
            "records": outcome.records, "events": outcome.events})

    def _check_readable(self, task: EpisodeTask) -> None:
        """An :class:`InputError` naming the first file of a recorded episode that cannot be read back.

        The trajectory is checked by its parquet footer (cheap: the table itself is not read).
        """
        trajectory, lights = self.trajectory_path(task), self.lights_path(task.name, task.seed)
        try:
            pyarrow.parquet.read_metadata(trajectory)
        except (OSError, pyarrow.ArrowException):
            raise InputError(f"--out {self.out}: {trajectory.relative_to(self.out)} cannot be read as the episode's "
                             "trajectory (parquet); delete its .json record or pass --overwrite") from None
        if not lights.is_file():
            raise InputError(f"--out {self.out}: {lights.relative_to(self.out)} is missing for a recorded episode; "
                             "pass --overwrite to rerun it")

    def records(self, task: EpisodeTask) -> list[dict]:
        """The summary rows of a recorded episode."""
        return self._read(self.record_path(task))["records"]

    def earlier_wall_time_s(self) -> float:
        """Wall time of the runs a resumed study builds on (0 when they left no meta.json)."""
        meta = self.out / "meta.json"
        if not meta.exists():
            return 0.0
        try:
            return float(json.loads(meta.read_text())["wall_time_s"])
        except (OSError, ValueError, KeyError, TypeError, RecursionError):  # RecursionError: nested too deeply
            raise InputError(f"{meta}: field 'wall_time_s': expected a JSON object with a number of seconds "
                             "(delete the file to resume without it)") from None

    def _read(self, path: Path) -> dict:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(doc, dict) or not isinstance(doc.get("records"), list):
                raise ValueError
        except (OSError, ValueError, RecursionError):  # RecursionError: nested too deeply
            raise InputError(f"--out {self.out}: {path.relative_to(self.out)} is not an episode record; "
                             "delete it or pass --overwrite") from None
        return doc


def _difference(recorded: dict, configuration: dict) -> str:
    """How a record's configuration differs from ``configuration``, phrased to follow "was"."""
    old = recorded.get("configuration")
    if not isinstance(old, dict) or "configuration_hash" not in recorded:
        return "recorded by an older driverloop without a configuration hash"
    differing = first_difference(old.get("scenario", {}), configuration["scenario"])
    if differing is not None:
        key, before, now = differing
        return f"recorded with {key}={short(before)}, this run has {key}={short(now)}"
    if old.get("software_version") != configuration["software_version"]:
        return (f"recorded by software_version {old.get('software_version')}, this run is "
                f"{configuration['software_version']}")
    return "recorded with another configuration"


def collect(tasks: list[EpisodeTask], folder: EpisodeFolder) -> pd.DataFrame:
    """The summary rows of every task, from their records in ``folder``."""
    summary = pd.DataFrame([r for t in tasks for r in folder.records(t)], columns=list(SUMMARY_COLUMNS))
    return summary.sort_values(["scenario", "controller", "seed", "vehicle"]).reset_index(drop=True)


def run_pending(folder: "EpisodeFolder", tasks: list["EpisodeTask"], overwrite: bool, workers: int,
                scheduler: str | None, what: str) -> tuple[list["EpisodeTask"], float]:
    """Run the tasks ``folder`` has no record of, writing each outcome as it arrives.

    The run loop of ``reproduce`` and ``sweep``: the episodes already recorded with the
    same configuration are kept (:meth:`EpisodeFolder.pending`), the others run on
    ``workers`` local processes or on the Dask cluster at ``scheduler``
    (:func:`study.executor.run_all`), and this process writes their files.

    Returns
    -------
    pending : list of EpisodeTask
        The tasks run now.
    wall_time_s : float
        This run's wall time plus the earlier runs' when it resumed a folder.
    """
    pending = folder.pending(tasks, overwrite=overwrite)
    earlier_s = folder.earlier_wall_time_s() if len(pending) < len(tasks) else 0.0
    started = time.perf_counter()
    with contextlib.closing(run_all(run_episode_task, pending, workers, what, scheduler)) as done:
        for task, outcome in done:
            folder.write(task, outcome)
    return pending, time.perf_counter() - started + earlier_s
