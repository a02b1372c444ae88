"""The part of a reproduction's report that asks whether a saving survives every fuel model.

Eq. 2 is the model the MPC optimises; HBEFA4 and PHEMlight5 are SUMO's (docs/design.md
§3.10). Each saving is a paired difference over seeds of the fleet's mean route mpg, as a
percentage of the baseline's: the route ends at the same stop line for every controller,
so the road is equal, and the travel time to it is shown beside (docs/design.md §3.9).
The baselines are ``passive`` (the paper's) and ``none``, driving without advice.
"""

import numpy as np
import pandas as pd

from sim.fuel_models import FUEL_MODELS, NOT_AVAILABLE
from study.statistics import Estimate, paired_difference

BASELINES = ("passive", "none")


def scored_models(summary: pd.DataFrame) -> list[str]:
    """The fuel models the summary holds numbers for (a column of "not available" is left out)."""
    models = []
    for model in FUEL_MODELS:
        column = f"route_mpg_{model}"
        if column in summary and not (summary[column].astype(str) == NOT_AVAILABLE).all():
            models.append(model)
    return models


def fleet_means(summary: pd.DataFrame, scenario: str, controller: str, column: str) -> pd.Series:
    """Per seed, the mean of ``column`` over the vehicles of one controller's episode."""
    rows = summary[(summary["scenario"] == scenario) & (summary["controller"] == controller)]
    return pd.to_numeric(rows[column], errors="coerce").groupby(rows["seed"]).mean().sort_index()


def relative_saving(summary: pd.DataFrame, scenario: str, controller: str, baseline: str, column: str) -> Estimate:
    """``100 (c / b - 1)`` of the fleet's mean ``column`` per seed, paired over the seeds both ran."""
    c, b = fleet_means(summary, scenario, controller, column), fleet_means(summary, scenario, baseline, column)
    seeds = sorted(set(c.index) & set(b.index))
    ratio = 100.0 * (c.loc[seeds].to_numpy() / b.loc[seeds].to_numpy() - 1.0)
    return paired_difference(ratio, np.zeros(len(seeds)))


def saving_table(summary: pd.DataFrame, scenario: str, baseline: str, controllers: list[str],
                 models: list[str]) -> list[str]:
    """Rows of ``controller − baseline`` in route mpg (%) under each model, with the travel time's difference."""
    head = ["controller"] + [f"{m} route mpg (%)" for m in models] + ["travel time (%)", "stops per vehicle", "n"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in controllers:
        savings = [relative_saving(summary, scenario, c, baseline, f"route_mpg_{m}") for m in models]
        time = relative_saving(summary, scenario, c, baseline, "travel_time_s")
        stops = fleet_means(summary, scenario, c, "stops").mean() if "stops" in summary else np.nan
        lines.append(f"| {c} | " + " | ".join(s.format(2) for s in savings)
                     + f" | {time.format(2)} | {stops:.2f} | {savings[0].n} |")
    return lines


def verdict_line(summary: pd.DataFrame, scenario: str, baseline: str, controllers: list[str],
                 models: list[str]) -> str:
    """Which controllers save against ``baseline`` under every model, by the interval, and which do not."""
    every, some = [], []
    for c in controllers:
        above = [m for m in models if (e := relative_saving(summary, scenario, c, baseline, f"route_mpg_{m}"))
                 .excludes_zero() and e.value > 0]
        (every if len(above) == len(models) else some).append(f"{c} ({', '.join(above) or 'none'})")
    parts = []
    if every:
        parts.append(f"above 0 under every model: {', '.join(every)}")
    if some:
        parts.append(f"not under every model (models where the interval lies above 0): {', '.join(some)}")
    return f"Against {baseline}, the saving in route mpg is " + "; ".join(parts) + "."


def fuel_model_section(summary: pd.DataFrame, scenarios: list[str], route_light: int) -> list[str]:
    """The report's section on savings under each fuel model (empty without a baseline)."""
    models = scored_models(summary)
    if not models:
        return []
    lines = ["## Savings under each fuel model", "",
             f"Fuel models: {', '.join(models)}; savings in route mpg to light {route_light} (equal road), paired "
             "over seeds on the fleet's mean, as % of the baseline's, with 95% t intervals."]
    if len(models) < len(FUEL_MODELS):
        missing = [m for m in FUEL_MODELS if m not in models]
        lines.append(f"Not available: {', '.join(missing)} (SUMO is not installed: pip install 'driverloop[sumo]').")
    found = False
    for scenario in scenarios:
        present = list(dict.fromkeys(summary.loc[summary["scenario"] == scenario, "controller"]))
        for baseline in (b for b in BASELINES if b in present):
            others = [c for c in present if c != baseline]
            if not others:
                continue
            found = True
            lines += ["", f"### {scenario}: controller − {baseline}", ""]
            lines += saving_table(summary, scenario, baseline, others, models)
            lines += ["", verdict_line(summary, scenario, baseline, others, models)]
    return lines if found else []
