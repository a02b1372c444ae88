"""Plotting shared by every study: matplotlib's non-interactive backend, saving, Q-hat heatmaps.

The headless episodes' figures are :mod:`study.headless.figures`'s; a lab study's are
:mod:`study.analysis.figures`'s.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402


def saved(fig, path: Path) -> Path:
    """Lay out, write to ``path`` (PNG, 120 dpi) and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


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
