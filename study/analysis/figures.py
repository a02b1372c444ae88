"""The figures of a study's analysis, drawn from a :class:`StudyAnalysis` alone
(docs/design.md §12.3).

* ``mpg_by_participant.png``: each participant's mpg by condition, a thin line joining
  their analyzable runs (complete, not recovered, experimental, with an mpg);
* ``condition_means.png``: each condition's mean mpg with its 95% t interval;
* ``mpg_by_position.png``: mpg by block position, one jittered point per run coloured by
  condition, and each position's mean with its 95% interval;
* ``scales_by_participant.png``, for a study with questionnaires: one panel per measure,
  each participant's score by condition as in ``mpg_by_participant.png`` (their answered
  experimental runs, a line joining their per-condition means);
* ``q_hat/<participant>.png``: the participant's Q-hat before their first experimental
  block and after their last complete run, side by side (:func:`q_hat_choice`), for at
  most :data:`MAX_PARTICIPANT_FIGURES` participants.
"""

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from study.analysis.results import StudyAnalysis, _flag, ordered_conditions
from study.analysis.runs import q_max_row_change
from study.figures import draw_transition_heatmap, plt, saved
from study.instruments import measures

MAX_PANEL_IN = 12.0
"""The largest side of a Q-hat panel (inches): a 50-bin Q would otherwise ask for a 36-inch one."""
MAX_PARTICIPANT_FIGURES = 64
"""Most participants a Q-hat figure is drawn for (the first, by label); the report says when cut."""
MAX_LEGEND_PARTICIPANTS = 12
"""Most participants ``mpg_by_participant.png`` names in its legend."""
MAX_ANNOTATED_BINS = 8
"""Most bins a Q-hat heatmap writes its entries into (more would not be legible)."""
CONDITION_COLOURS = {"none": "tab:gray", "passive": "tab:red", "personalised": "tab:blue", "paper-smpc": "tab:orange"}
OTHER_COLOURS = ("tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def condition_colours(conditions: list[str]) -> dict[str, str]:
    others = iter(OTHER_COLOURS * (1 + len(conditions) // len(OTHER_COLOURS)))
    return {c: CONDITION_COLOURS.get(c) or next(others) for c in conditions}


def participant_colours(participants: list[str]) -> tuple[dict[str, object], bool]:
    """Each participant's colour, as the by-participant figures draw them, and whether the legend names them
    (at most :data:`MAX_LEGEND_PARTICIPANTS`)."""
    named = len(participants) <= MAX_LEGEND_PARTICIPANTS
    colours = plt.get_cmap("tab20" if named else "viridis")
    return {p: colours(i % 20) if named else colours(i / max(len(participants) - 1, 1))
            for i, p in enumerate(participants)}, named


def _offset(i: int, n: int) -> float:
    """The horizontal offset of the ``i``-th of ``n`` participants beside a condition's tick."""
    return 0.0 if n == 1 else 0.16 * (i / (n - 1) - 0.5)


def _plotted(analysis: StudyAnalysis) -> pd.DataFrame:
    """The runs the figures plot, ``analysis.analyzable`` (complete, not recovered, experimental, with
    an mpg; docs/design.md §12.2), with ``mpg`` and ``position`` as numbers."""
    runs = analysis.analyzable
    if runs.empty:
        return runs
    return runs.assign(mpg=pd.to_numeric(runs["mpg"], errors="coerce"),
                       position=pd.to_numeric(runs["position"], errors="coerce"))


def _empty(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def _condition_axis(ax, conditions: list[str]) -> None:
    ax.set_xticks(range(len(conditions)), conditions)
    ax.set_xlim(-0.6, len(conditions) - 0.4)
    ax.set_xlabel("condition")
    ax.grid(axis="y", alpha=0.3)


def plot_mpg_by_participant(analysis: StudyAnalysis, path: Path) -> Path:
    """Each participant's mpg by condition; a line joins their per-condition means."""
    runs = _plotted(analysis)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    if runs.empty:
        _empty(ax, "no analyzable run (complete, not recovered, experimental, with an mpg)")
        ax.set_title("mpg by participant")
        return saved(fig, path)
    conditions = ordered_conditions(runs["condition"].dropna().astype(str))
    x_of = {c: i for i, c in enumerate(conditions)}
    participants = sorted(runs["participant"].astype(str).unique())
    colour_of, named = participant_colours(participants)
    for i, participant in enumerate(participants):
        mine = runs[runs["participant"].astype(str) == participant]
        offset, colour = _offset(i, len(participants)), colour_of[participant]
        means = mine.groupby("condition")["mpg"].mean()
        order = [c for c in conditions if c in means.index]
        ax.plot([x_of[c] + offset for c in order], [means[c] for c in order], linewidth=0.9 if named else 0.5,
                alpha=0.8, color=colour, marker="o", markersize=3.5, label=participant if named else None)
        ax.scatter([x_of[c] + offset for c in mine["condition"]], mine["mpg"], s=9, color=colour, alpha=0.8, zorder=3)
    _condition_axis(ax, conditions)
    ax.set_ylabel("mpg")
    ax.set_title(f"mpg by participant ({len(participants)} participants, {len(runs)} runs)")
    if named:
        ax.legend(title="participant", fontsize=7, title_fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5),
                  frameon=False)
    return saved(fig, path)


def plot_scales_by_participant(analysis: StudyAnalysis, path: Path) -> Path:
    """Each participant's questionnaire scores by condition, one panel per measure on its scale's range;
    a line joins their per-condition means. Participants keep their colours of ``mpg_by_participant.png``
    when both figures show the same participants."""
    scores, shown = analysis.scales.scores, analysis.scales.measures
    runs = _plotted(analysis)
    participants = sorted(set(runs["participant"].astype(str) if not runs.empty else ())
                          | set(scores["participant"].astype(str)))
    colour_of, named = participant_colours(participants)
    fig, axes = plt.subplots(1, max(len(shown), 1), figsize=(4.2 * max(len(shown), 1) + 1.6, 4.6), squeeze=False)
    for ax, measure in zip(axes[0], shown):
        mine = scores[scores["measure"] == measure]
        conditions = ordered_conditions(mine["condition"].astype(str))
        x_of = {c: i for i, c in enumerate(conditions)}
        for i, participant in enumerate(participants):
            theirs = mine[mine["participant"].astype(str) == participant]
            if theirs.empty:
                continue
            offset, colour = _offset(i, len(participants)), colour_of[participant]
            means = theirs.groupby("condition")["score"].mean()
            order = [c for c in conditions if c in means.index]
            ax.plot([x_of[c] + offset for c in order], [means[c] for c in order], linewidth=0.9 if named else 0.5,
                    alpha=0.8, color=colour, marker="o", markersize=3.5, label=participant if named else None)
            ax.scatter([x_of[c] + offset for c in theirs["condition"]], theirs["score"], s=9, color=colour, alpha=0.8,
                       zorder=3)
        _condition_axis(ax, conditions)
        scale = measures().get(measure)
        if scale is not None:
            low, high = scale[0].lowest, scale[0].highest
            margin = 0.05 * (high - low)
            ax.set_ylim(low - margin, high + margin)
            ax.set_ylabel(f"score ({low:+d} to {high:+d})" if low < 0 else f"score ({low} to {high})")
        ax.set_title(f"{measure} ({mine['participant'].nunique()} participants, {len(mine)} runs)", fontsize=9)
    if named and shown:
        axes[0][-1].legend(title="participant", fontsize=7, title_fontsize=8, loc="center left",
                           bbox_to_anchor=(1.01, 0.5), frameon=False)
    fig.suptitle("questionnaire scores by participant (answered experimental runs)", fontsize=10)
    return saved(fig, path)


def _interval_error(frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Means, and the distances below and above to their interval (0 where there is no interval)."""
    mean = pd.to_numeric(frame["mean_mpg"], errors="coerce").to_numpy(dtype=float)
    low = pd.to_numeric(frame["ci_low"], errors="coerce").to_numpy(dtype=float)
    high = pd.to_numeric(frame["ci_high"], errors="coerce").to_numpy(dtype=float)
    below, above = np.where(np.isfinite(low), mean - low, 0.0), np.where(np.isfinite(high), high - mean, 0.0)
    return mean, np.nan_to_num(below), np.nan_to_num(above)


def plot_condition_means(analysis: StudyAnalysis, path: Path) -> Path:
    """Each condition's mean mpg with its 95% t interval, and how many runs and participants it rests on."""
    table = analysis.conditions
    fig, ax = plt.subplots(figsize=(6.5, 4.4))
    if table.empty:
        _empty(ax, "no condition has an analyzable run")
        ax.set_title("mean mpg by condition")
        return saved(fig, path)
    conditions = ordered_conditions(table["condition"].dropna().astype(str))
    rows = table.set_index(table["condition"].astype(str)).loc[conditions].reset_index(drop=True)
    mean, below, above = _interval_error(rows)
    colours = condition_colours(conditions)
    for i, c in enumerate(conditions):
        if np.isfinite(mean[i]):
            ax.errorbar(i, mean[i], yerr=[[below[i]], [above[i]]], fmt="o", capsize=6, markersize=7,
                        color=colours[c], linewidth=1.5)
    ax.set_xticks(range(len(conditions)),
                  [f"{c}\n{int(n)} run{'s' * (int(n) != 1)}, {int(p)} part." for c, n, p in
                   zip(conditions, rows["n_runs"].fillna(0), rows["n_participants"].fillna(0))])
    ax.set_xlim(-0.6, len(conditions) - 0.4)
    ax.grid(axis="y", alpha=0.3)
    ax.set_ylabel("mean mpg (95% t interval)")
    ax.set_title("mean mpg by condition (participants' means of their analyzable runs)", fontsize=10)
    return saved(fig, path)


def plot_mpg_by_position(analysis: StudyAnalysis, path: Path) -> Path:
    """mpg by block position: a jittered point per run, coloured by condition, and each position's mean."""
    positions = analysis.positions
    runs = _plotted(analysis)
    runs = runs[np.isfinite(pd.to_numeric(runs["position"], errors="coerce").to_numpy(dtype=float))] \
        if not runs.empty else runs
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    if runs.empty and positions.empty:
        _empty(ax, "no analyzable run (complete, not recovered, experimental, with an mpg)")
        ax.set_title("mpg by block position")
        return saved(fig, path)
    conditions = ordered_conditions(runs["condition"].dropna().astype(str)) if not runs.empty else []
    colours = condition_colours(conditions)
    jitter = np.random.default_rng(0)
    for c in conditions:
        mine = runs[runs["condition"] == c]
        x = mine["position"].to_numpy(dtype=float) + jitter.uniform(-0.18, 0.18, len(mine))
        ax.scatter(x, mine["mpg"], s=14, alpha=0.6, color=colours[c], label=c, zorder=2)
    if not positions.empty:
        mean, below, above = _interval_error(positions)
        x = pd.to_numeric(positions["position"], errors="coerce").to_numpy(dtype=float)
        shown = np.isfinite(mean) & np.isfinite(x)
        ax.errorbar(x[shown], mean[shown], yerr=[below[shown], above[shown]], fmt="s", color="black", capsize=6,
                    markersize=6, linewidth=1.4, label="position mean (95% CI)", zorder=3)
    ticks = sorted({int(p) for p in runs.get("position", [])}
                   | {int(p) for p in pd.to_numeric(positions.get("position", pd.Series(dtype=float)),
                                                   errors="coerce").dropna()})
    if ticks:
        ax.set_xticks(ticks)
        ax.set_xlim(min(ticks) - 0.6, max(ticks) + 0.6)
    ax.set_xlabel("block position (1 = first experimental block)")
    ax.set_ylabel("mpg")
    ax.grid(axis="y", alpha=0.3)
    ax.set_title("mpg by block position")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    return saved(fig, path)


@dataclass(frozen=True)
class QHatChoice:
    """The two Q-hats a participant's figure shows: ``before`` (of its first experimental
    block, the estimate every experimental block starts from once the practice has fitted
    the bins) and ``after`` (of its last complete run, the latest estimate). ``*_run`` is
    (session, run); a Q is None when the sidecar has none."""

    participant: str
    before: np.ndarray | None
    bins_before_mps2: tuple[float, ...]
    before_run: tuple[int, int] | None
    after: np.ndarray | None
    bins_after_mps2: tuple[float, ...]
    after_run: tuple[int, int] | None


def _model(models: dict, row) -> object | None:
    key = (str(row.participant), int(row.session), int(row.run))
    return models.get(key, models.get((row.participant, row.session, row.run)))


def q_hat_choice(analysis: StudyAnalysis, participant: str) -> QHatChoice | None:
    """Q-hat before ``participant``'s first experimental block and after their last complete
    run, in (session, run) order; None when neither is recorded."""
    runs = analysis.study.runs
    mine = runs[runs["participant"].astype(str) == participant].sort_values(["session", "run"])
    experimental = mine[~_flag(mine["practice"])]
    complete = mine[(mine["status"] == "complete") & ~_flag(mine["recovered"])]
    first = next((r for r in experimental.itertuples() if _model(analysis.study.models, r) is not None), None)
    last = next((r for r in reversed(list(complete.itertuples())) if _model(analysis.study.models, r) is not None),
                None)
    before = _model(analysis.study.models, first) if first is not None else None
    after = _model(analysis.study.models, last) if last is not None else None
    q_before = before.before if before is not None else None
    q_after = after.after if after is not None else None
    if q_before is None and q_after is None:
        return None
    return QHatChoice(participant, q_before, tuple(before.bins_before_mps2) if before is not None else (),
                      (int(first.session), int(first.run)) if first is not None else None,
                      q_after, tuple(after.bins_after_mps2) if after is not None else (),
                      (int(last.session), int(last.run)) if last is not None else None)


def q_hat_participants(analysis: StudyAnalysis) -> tuple[list[str], int]:
    """The participants whose Q-hat figure is drawn (at most :data:`MAX_PARTICIPANT_FIGURES`,
    by label), and how many have a Q-hat at all."""
    if not analysis.study.models or analysis.study.runs.empty:
        return [], 0
    having = sorted({str(key[0]) for key, m in analysis.study.models.items()
                     if m is not None and (m.before is not None or m.after is not None)})
    return having[:MAX_PARTICIPANT_FIGURES], len(having)


def _draw_q(ax, q: np.ndarray | None, bins_mps2: tuple[float, ...], title: str):
    """One Q-hat as a heatmap on ``ax`` (:func:`study.figures.draw_transition_heatmap`), its bins
    labelled by index when their values do not match its size; "not recorded" if None."""
    ax.set_title(title, fontsize=9)
    if q is None:
        _empty(ax, "not recorded")
        return None
    q = np.asarray(q, dtype=float)
    return draw_transition_heatmap(ax, q, bins_mps2 if len(bins_mps2) == q.shape[0] else None, quantity="bin",
                                   fontsize=7, tick_fontsize=8, rotate_over=5, max_annotated=MAX_ANNOTATED_BINS)


def plot_q_hat(choice: QHatChoice, path: Path) -> Path:
    """A participant's Q-hat before and after, side by side, with the largest row change between them."""
    size = max(len(choice.bins_before_mps2), len(choice.bins_after_mps2), 3)
    side = min(0.7 * size + 1.6, MAX_PANEL_IN)
    fig, axes = plt.subplots(1, 2, figsize=(2 * side + 2.0, side), layout="constrained")
    run = lambda r: f"ses-{r[0]} run-{r[1]}" if r else "none"  # noqa: E731
    image = _draw_q(axes[0], choice.before, choice.bins_before_mps2,
                    f"before the first experimental block ({run(choice.before_run)})")
    image = _draw_q(axes[1], choice.after, choice.bins_after_mps2,
                    f"after the last complete run ({run(choice.after_run)})") or image
    change = q_max_row_change(choice.before, choice.after, choice.bins_before_mps2, choice.bins_after_mps2)
    fig.suptitle(f"sub-{choice.participant}: Q-hat; largest row change "
                 + ("n/a (different bins)" if not np.isfinite(change) else f"{change:.2f}"), fontsize=10)
    if image is not None:
        fig.colorbar(image, ax=list(axes), shrink=0.8, label="probability")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _file_name(participant: str) -> str:
    return re.sub(r"[^A-Za-z0-9]", "_", participant) + ".png"


def draw_figures(analysis: StudyAnalysis, folder: Path) -> list[Path]:
    """Draw every figure of ``analysis`` into ``folder`` (created); the paths written.

    Parameters
    ----------
    analysis : StudyAnalysis
        The analysis (docs/design.md §12.2); nothing else is read.
    folder : Path
        Where the figures go; Q-hat figures go into its ``q_hat`` subfolder.

    Returns
    -------
    list of Path
        The three summary figures, the questionnaires' figure when the study has
        questionnaire scores, then one Q-hat figure per participant drawn
        (:func:`q_hat_participants`).
    """
    with plt.rc_context({"text.parse_math": False}):  # names from the recordings are text, never mathtext
        return _draw_figures(analysis, Path(folder))


def _draw_figures(analysis: StudyAnalysis, folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = [plot_mpg_by_participant(analysis, folder / "mpg_by_participant.png"),
             plot_condition_means(analysis, folder / "condition_means.png"),
             plot_mpg_by_position(analysis, folder / "mpg_by_position.png")]
    if analysis.scales.measures:
        paths.append(plot_scales_by_participant(analysis, folder / "scales_by_participant.png"))
    chosen, _ = q_hat_participants(analysis)
    for participant in chosen:
        choice = q_hat_choice(analysis, participant)
        if choice is not None:
            (folder / "q_hat").mkdir(exist_ok=True)
            paths.append(plot_q_hat(choice, folder / "q_hat" / _file_name(participant)))
    return paths
