"""Result files of headless episodes: trajectories (Parquet), summaries (JSON), lights (CSV)."""

import dataclasses
import json
import math
import platform
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from sim import software_version
from sim.episode import EpisodeResult
from study.scenario import Scenario


def episode_summary(result: EpisodeResult, scenario: Scenario, source: str) -> dict:
    """The ``summary.json`` document of one episode.

    Fuel economy is reported both ways (DESIGN 3.9): ``mpg`` is the paper's fixed-time
    figure after ``duration_s``; ``route_mpg`` and ``travel_time_s`` are over the fixed
    route that ends at light ``route_light``.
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
        "python": platform.python_version(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "config": dataclasses.asdict(scenario),
        "vehicles": [_finite(dataclasses.asdict(m)) for m in result.vehicles],
        "events": int(len(result.events)),
    }


def write_episode(result: EpisodeResult, summary: dict, out: Path) -> dict[str, Path]:
    """Write an episode's files into ``out``; returns their paths by kind."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "trajectory": out / "trajectory.parquet",
        "summary": out / "summary.json",
        "lights": out / "lights.csv",
        "crossings": out / "crossings.csv",
        "events": out / "events.csv",
    }
    result.trajectory.to_parquet(paths["trajectory"], index=False)
    result.lights.to_csv(paths["lights"], index=False)
    result.crossings.to_csv(paths["crossings"], index=False)
    result.events.to_csv(paths["events"], index=False)
    paths["summary"].write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return paths


def vehicle_table(summary: dict) -> str:
    """The per-vehicle table printed after a simulation."""
    rows = pd.DataFrame(summary["vehicles"]).set_index("id")
    shown = rows[["distance_m", "fuel_ml", "mpg", "route_mpg", "travel_time_s", "idle_s", "stops",
                  "red_violations", "min_gap_m", "collisions", "rms_tracking_error_mps2"]]
    return shown.to_string(float_format=lambda x: f"{x:.2f}", na_rep="-")


def _finite(record: dict) -> dict:
    """JSON has no NaN or infinity: those become null."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in record.items()}
