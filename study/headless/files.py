"""Result files of headless episodes: trajectories (Parquet), summaries (JSON), lights (CSV)."""

import dataclasses
import math
import platform
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from sim import software_version
from sim.episode import EpisodeResult
from sim.files import write_json_atomically
from sim.fuel_models import FUEL_MODELS, NOT_AVAILABLE
from sim.metrics import VehicleMetrics
from sim.sumo_emissions import sumo_available, sumo_version
from study.scenario import Scenario


def episode_summary(result: EpisodeResult, scenario: Scenario, source: str) -> dict:
    """The ``summary.json`` document of one episode.

    Fuel economy is reported both ways (docs/design.md §3.9): ``mpg`` is the paper's fixed-time
    figure after ``duration_s``; ``route_mpg`` and ``travel_time_s`` are over the fixed
    route that ends at light ``route_light``. Each vehicle carries them under every fuel
    model too (``mpg_<model>``, ``route_mpg_<model>``, docs/design.md §3.10), and
    ``fuel_classes`` names the vehicle class each model scored with.
    """
    return {
        "scenario": scenario.name,
        "scenario_source": source,
        "controller": scenario.controller.name,
        "driver": scenario.driver.kind,
        "seed": result.seed,
        "duration_s": scenario.world.duration_s,
        "step_s": scenario.world.step_s,
        "route_light": scenario.world.route_light,
        "route_end_m": scenario.world.road.first_light_m
        + (scenario.world.route_light - 1) * scenario.world.road.light_spacing_m,
        "software_version": software_version(),
        "sumo_version": sumo_version() if sumo_available() else NOT_AVAILABLE,
        "python": platform.python_version(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "config": dataclasses.asdict(scenario),
        "fuel_classes": {e.model: e.vehicle_class for e in result.vehicles[0].economy},
        "vehicles": [_finite(vehicle_record(m)) for m in result.vehicles],
        "events": int(len(result.events)),
    }


EPISODE_FILES = {"trajectory": "trajectory.parquet", "lights": "lights.csv", "crossings": "crossings.csv",
                 "events": "events.csv", "summary": "summary.json"}
"""The files of one episode by kind; ``summary.json`` is written last, so its presence means a whole result."""


def write_episode(result: EpisodeResult, summary: dict, out: Path,
                  figures: dict[str, Callable[[Path], object]] | None = None) -> dict[str, Path]:
    """Write an episode's files into the existing folder ``out``; returns their paths by kind.

    ``figures`` maps file names to functions that draw a figure into the path they are
    given; they are drawn after the tables. ``summary.json`` is written last and atomically. If
    anything fails or the run is interrupted on the way, the files written so far are
    removed, so that ``out`` never holds a partial result.
    """
    paths = {kind: out / name for kind, name in EPISODE_FILES.items()}
    written: list[Path] = []
    try:
        for kind, table in (("trajectory", result.trajectory), ("lights", result.lights),
                            ("crossings", result.crossings), ("events", result.events)):
            written.append(paths[kind])
            if kind == "trajectory":
                table.to_parquet(paths[kind], index=False)
            else:
                table.to_csv(paths[kind], index=False)
        for name, draw in (figures or {}).items():
            written.append(out / name)
            draw(out / name)
        write_json_atomically(paths["summary"], summary, indent=2, allow_nan=False)
    except BaseException:
        for path in written:
            Path(path).unlink(missing_ok=True)
        raise
    return paths


def vehicle_record(metrics: VehicleMetrics) -> dict:
    """One vehicle's metrics as flat fields: every metric, and each fuel model's as ``<figure>_<model>``."""
    record = dataclasses.asdict(metrics)
    del record["economy"]
    return {**record, **metrics.by_model()}


def vehicle_table(summary: dict) -> str:
    """The per-vehicle table printed after a simulation: mpg under each fuel model scored."""
    rows = pd.DataFrame(summary["vehicles"]).set_index("id")
    models = [m for m in FUEL_MODELS if m in summary.get("fuel_classes", {"eq2": ""})]
    shown = rows[["distance_m", "travel_time_s", "stops", "idle_s"] + [f"mpg_{m}" for m in models]
                 + [f"route_mpg_{m}" for m in models] + ["red_violations", "min_gap_m", "collisions",
                                                         "rms_tracking_error_mps2"]]
    return shown.to_string(float_format=lambda x: f"{x:.2f}", na_rep="-")


def _finite(record: dict) -> dict:
    """JSON has no NaN or infinity: those become null."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in record.items()}
