"""Figures of headless episodes, drawn with matplotlib's non-interactive backend."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import pandas as pd  # noqa: E402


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
    for vehicle, rows in trajectory.groupby("vehicle"):
        ax.plot(rows["time_s"], rows["position_m"], linewidth=1.4, label=f"vehicle {vehicle}", zorder=2)
    draw_red_bars(ax, lights, t_end, (trajectory["position_m"].min(), trajectory["position_m"].max() + 50))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position (m)")
    ax.set_title(title)
    ax.set_xlim(0, t_end)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_speeds(trajectory: pd.DataFrame, path: Path, title: str) -> Path:
    """Speed and Eq. 4 target speed against time, one panel per vehicle."""
    vehicles = sorted(trajectory["vehicle"].unique())
    fig, axes = plt.subplots(len(vehicles), 1, figsize=(9, 2.4 * len(vehicles) + 0.6), sharex=True, squeeze=False)
    for ax, vehicle in zip(axes[:, 0], vehicles):
        rows = trajectory[trajectory["vehicle"] == vehicle]
        ax.plot(rows["time_s"], rows["speed_mps"], label="speed", linewidth=1.3)
        ax.plot(rows["time_s"], rows["target_speed_mps"], label="target (Eq. 4)", linewidth=0.9,
                linestyle="--", alpha=0.7)
        ax.set_ylabel(f"vehicle {vehicle}\nspeed (m/s)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right")
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
