"""Figures of headless episodes, drawn with matplotlib's non-interactive backend."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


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


def saved(fig, path: Path) -> Path:
    """Lay out, write to ``path`` (PNG, 120 dpi) and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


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


def draw_transition_heatmap(ax, q: np.ndarray, values_mps2, counts: np.ndarray | None = None, *,
                            quantity: str = "error", fontsize: float = 8, tick_fontsize: float | None = None,
                            rotate_over: int | None = None, max_annotated: int | None = None):
    """Draw a transition matrix on ``ax`` as a heatmap with its entries (and counts) written in.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    q : numpy.ndarray
        The square transition matrix; rows are the current bin, columns the next.
    values_mps2 : sequence of float or None
        The bins' values, which label the rows and columns (``+0.50``); None labels them
        by index (``0``, ``1`` ...).
    counts : numpy.ndarray, optional
        Transition counts, written under each entry when any is above 0.
    quantity : str
        What the bins are of, in the axis labels (``next error (m/s²)``).
    fontsize : float
        The entries' font size.
    tick_fontsize : float, optional
        The bin labels' font size (matplotlib's default if None).
    rotate_over : int, optional
        Above this many bins the column labels are turned 45°.
    max_annotated : int, optional
        Above this many bins no entry is written in (all are if None).

    Returns
    -------
    matplotlib.image.AxesImage
        The heatmap, for a colour bar (0 to 1, ``viridis``).
    """
    image = ax.imshow(q, cmap="viridis", vmin=0.0, vmax=1.0)
    labels = [str(i) for i in range(len(q))] if values_mps2 is None else [f"{v:+.2f}" for v in values_mps2]
    style = {} if tick_fontsize is None else {"fontsize": tick_fontsize}
    turned = {"rotation": 45 if len(labels) > rotate_over else 0} if rotate_over is not None else {}
    ax.set_xticks(range(len(labels)), labels, **turned, **style)
    ax.set_yticks(range(len(labels)), labels, **style)
    ax.set_xlabel(f"next {quantity} (m/s²)")
    ax.set_ylabel(f"current {quantity} (m/s²)")
    if max_annotated is not None and q.shape[0] > max_annotated:
        return image
    counted = counts is not None and counts.sum() > 0
    for a in range(q.shape[0]):
        for b in range(q.shape[1]):
            finite = np.isfinite(q[a, b])
            text = (f"{q[a, b]:.2f}" if finite else "n/a") + (f"\nn={int(counts[a, b])}" if counted else "")
            ax.text(b, a, text, ha="center", va="center", fontsize=fontsize,
                    color="white" if not finite or q[a, b] < 0.6 else "black")
    return image


def plot_transition_heatmap(q: np.ndarray, values_mps2: np.ndarray, path: Path, title: str,
                            counts: np.ndarray | None = None) -> Path:
    """A transition matrix as a heatmap with its entries (and counts) written in
    (:func:`draw_transition_heatmap`), with a colour bar."""
    fig, ax = plt.subplots(figsize=(1.1 * len(values_mps2) + 2.5, 1.0 * len(values_mps2) + 1.6))
    image = draw_transition_heatmap(ax, q, values_mps2, counts)
    fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04, label="probability")
    ax.set_title(title)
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
