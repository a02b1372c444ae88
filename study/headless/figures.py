"""Figures of headless episodes: space-time diagrams, speed profiles, paired runs and sweeps."""

import json
from pathlib import Path

import numpy as np
import pandas as pd

from study.figures import plt, saved

MAX_PANELS = 6
"""Most vehicles a figure draws one panel (or column) each for."""
MAX_LEGEND = 10
"""Most vehicles a space-time figure names in its legend."""


def shown_vehicles(vehicles) -> tuple[list, str]:
    """The vehicles a per-vehicle figure draws, and a note saying which, if not all.

    Up to :data:`MAX_PANELS` vehicles are all drawn; of more, that many evenly spaced
    from the leader to the last (both included), so a figure of any fleet stays small.
    """
    vehicles = sorted(vehicles)
    if len(vehicles) <= MAX_PANELS:
        return vehicles, ""
    picked = [vehicles[i] for i in sorted(set(np.linspace(0, len(vehicles) - 1, MAX_PANELS).round().astype(int)))]
    return picked, f" (vehicles {', '.join(str(v) for v in picked)} of {len(vehicles)})"


def draw_red_bars(ax, lights: pd.DataFrame, t_end_s: float, y_range: tuple[float, float]) -> None:
    """Red-light intervals as red bars at each stop line's position (the paper's Fig. 2)."""
    lo, hi = y_range
    red = lights[(lights["phase"] == "red") & lights["position_m"].between(lo, hi)]
    for row in red.itertuples():
        start, end = max(row.start_s, 0.0), min(row.end_s, t_end_s)
        if end > start:
            ax.hlines(row.position_m, start, end, colors="tab:red", linewidth=4, zorder=1)


def plot_space_time(trajectory: pd.DataFrame, lights: pd.DataFrame, path: Path, title: str) -> Path:
    """Position against time of every vehicle, with the red phases of the lights they meet."""
    fig, ax = plt.subplots(figsize=(9, 6))
    t_end = float(trajectory["time_s"].max())
    named = trajectory["vehicle"].nunique() <= MAX_LEGEND
    for vehicle, rows in trajectory.groupby("vehicle"):
        ax.plot(rows["time_s"], rows["position_m"], linewidth=1.4 if named else 0.8,
                label=f"vehicle {vehicle}" if named else None, zorder=2)
    draw_red_bars(ax, lights, t_end, (trajectory["position_m"].min(), trajectory["position_m"].max() + 50))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position (m)")
    ax.set_title(title)
    ax.set_xlim(0, t_end)
    ax.grid(alpha=0.3)
    if named:
        ax.legend(loc="lower right")
    return saved(fig, path)


def plot_speeds(trajectory: pd.DataFrame, path: Path, title: str) -> Path:
    """Speed and Eq. 4 target speed against time, one panel per vehicle (of at most :data:`MAX_PANELS`)."""
    vehicles, note = shown_vehicles(trajectory["vehicle"].unique())
    fig, axes = plt.subplots(len(vehicles), 1, figsize=(9, 2.4 * len(vehicles) + 0.6), sharex=True, squeeze=False)
    for ax, vehicle in zip(axes[:, 0], vehicles):
        rows = trajectory[trajectory["vehicle"] == vehicle]
        ax.plot(rows["time_s"], rows["speed_mps"], label="speed", linewidth=1.3)
        ax.plot(rows["time_s"], rows["target_speed_mps"], label="target (Eq. 4)", linewidth=0.9,
                linestyle="--", alpha=0.7)
        ax.set_ylabel(f"vehicle {vehicle}\nspeed (m/s)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right")
    axes[0, 0].set_title(title + note)
    axes[-1, 0].set_xlabel("time (s)")
    return saved(fig, path)


CONTROLLER_COLOURS = {"ideal": "tab:green", "passive": "tab:red", "smpc": "tab:blue", "ce": "tab:orange",
                      "frozen": "tab:purple", "oracle": "tab:gray", "glosa": "tab:brown"}


def plot_runs(summary: pd.DataFrame, scenario: str, controllers: tuple[str, ...], path: Path) -> Path:
    """mpg of each run by controller, one panel per vehicle (of at most :data:`MAX_PANELS`).

    The paper's 30-run figure.
    """
    rows = summary[(summary["scenario"] == scenario) & summary["controller"].isin(controllers)]
    vehicles, note = shown_vehicles(rows["vehicle"].unique())
    fig, axes = plt.subplots(1, len(vehicles), figsize=(4.2 * len(vehicles), 3.8), squeeze=False, sharey=True)
    for ax, vehicle in zip(axes[0], vehicles):
        for controller in controllers:
            runs = rows[(rows["vehicle"] == vehicle) & (rows["controller"] == controller)].sort_values("seed")
            ax.plot(runs["seed"], runs["mpg"], marker="o", markersize=3, linewidth=1, label=controller,
                    color=CONTROLLER_COLOURS.get(controller))
        ax.set_title(f"vehicle {vehicle}")
        ax.set_xlabel("run (seed)")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("mpg after the episode")
    axes[0, 0].legend()
    fig.suptitle(f"{scenario}: mpg per run{note}")
    return saved(fig, path)


def plot_speed_comparison(trajectories: dict[str, pd.DataFrame], path: Path, title: str) -> Path:
    """Speed profiles of several controllers on the same seed, one panel per vehicle (of at most
    :data:`MAX_PANELS`; Figs. 4 and 5)."""
    vehicles, note = shown_vehicles(next(iter(trajectories.values()))["vehicle"].unique())
    fig, axes = plt.subplots(len(vehicles), 1, figsize=(9, 2.4 * len(vehicles) + 0.6), sharex=True, squeeze=False)
    for ax, vehicle in zip(axes[:, 0], vehicles):
        for controller, trajectory in trajectories.items():
            rows = trajectory[trajectory["vehicle"] == vehicle]
            ax.plot(rows["time_s"], rows["speed_mps"], linewidth=1.1, label=controller,
                    color=CONTROLLER_COLOURS.get(controller))
        ax.set_ylabel(f"vehicle {vehicle}\nspeed (m/s)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="lower right", ncol=len(trajectories))
    axes[0, 0].set_title(title + note)
    axes[-1, 0].set_xlabel("time (s)")
    return saved(fig, path)


def plot_sweep(table: pd.DataFrame, path: Path) -> Path:
    """Mean mpg (with its standard deviation) of every variant and controller of a sweep."""
    variants = list(dict.fromkeys(table.index.get_level_values(0)))
    controllers = list(dict.fromkeys(table.index.get_level_values(1)))
    width = 0.8 / max(len(controllers), 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.6 * len(variants) * max(len(controllers), 1) / 2), 4.2))
    for j, controller in enumerate(controllers):
        xs, ys, es = [], [], []
        for i, variant in enumerate(variants):
            if (variant, controller) in table.index:
                row = table.loc[(variant, controller)]
                xs.append(i + (j - (len(controllers) - 1) / 2) * width)
                ys.append(row["mpg"])
                es.append(0.0 if pd.isna(row["mpg_std"]) else row["mpg_std"])
        ax.bar(xs, ys, width, yerr=es, capsize=3, label=controller, color=CONTROLLER_COLOURS.get(controller))
    ax.set_xticks(range(len(variants)), variants, rotation=15, ha="right")
    ax.set_ylabel("mpg (mean ± std)")
    ax.set_ylim(bottom=max(0.0, float(table["mpg"].min()) * 0.85))
    ax.legend(ncol=min(len(controllers), 4))
    ax.grid(axis="y", alpha=0.3)
    return saved(fig, path)


def plot_reproduction(summary: pd.DataFrame, tasks: list, folder, seed: int) -> None:
    """A reproduction's figures in ``folder.out``: paired runs, speed profiles and a space-time
    diagram per scenario for the first seed, listed in ``figures.json``."""
    out = folder.out
    present = set(summary["controller"])
    for scenario in dict.fromkeys(summary["scenario"]):
        safe = scenario.replace(":", "_")
        compared = tuple(c for c in ("smpc", "ce", "frozen") if c in present)
        if compared:
            plot_runs(summary, scenario, compared, out / f"{safe}_runs.png")
        first = {t.controller: t for t in tasks if t.seed == seed and t.name == scenario}
        speeds = {c: pd.read_parquet(folder.trajectory_path(first[c])) for c in ("ideal", "smpc", "passive")
                  if c in first}
        if speeds:
            plot_speed_comparison(speeds, out / f"{safe}_speeds.png",
                                  f"{scenario}, seed {seed}: speed profiles ({', '.join(speeds)})")
        shown = next((c for c in ("smpc", *first) if c in first), None)
        if shown is not None:
            lights = pd.read_csv(folder.lights_path(scenario, seed))
            plot_space_time(pd.read_parquet(folder.trajectory_path(first[shown])), lights,
                            out / f"{safe}_space_time.png", f"{scenario}, {shown}, seed {seed}")
    (out / "figures.json").write_text(json.dumps(sorted(p.name for p in out.glob("*.png"))))
