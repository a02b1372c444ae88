"""``report.md`` of a reproduction: the paper's tables beside ours, paired comparisons,
the gap recovered, the controllers' ordering, safety and solver statistics.

Every figure is computed from ``summary.csv``; nothing here is tuned or typed in but
the paper's own numbers, which are quoted for comparison.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from study.statistics import gap_recovered, paired_difference

PAPER_MPG = {
    "paper-1": {"ideal": (41.52, 40.58, 40.08), "passive": (37.51, 37.56, 36.78), "smpc": (40.65, 39.65, 39.32)},
    "paper-2": {"ideal": (41.52, 40.58, 40.08), "passive": (36.90, 36.35, 36.17), "smpc": (40.28, 39.38, 39.12)},
}
"""The paper's Tables 1 and 2: mpg after 400 s of vehicles 1, 2 and 3."""
PAPER_GAP = (0.69, 0.78)
ORDER = ("ideal", "oracle", "smpc", "ce", "passive", "frozen", "glosa")
STOCHASTIC = ("passive", "smpc", "ce", "frozen")


def controllers_in(summary: pd.DataFrame) -> list[str]:
    present = list(summary["controller"].unique())
    return [c for c in ORDER if c in present] + sorted(c for c in present if c not in ORDER)


def paired(summary: pd.DataFrame, scenario: str, vehicle: int, controller: str, column: str = "mpg") -> pd.Series:
    """One controller's values by seed, for one scenario and vehicle."""
    rows = summary[(summary["scenario"] == scenario) & (summary["vehicle"] == vehicle)
                   & (summary["controller"] == controller)]
    return rows.set_index("seed")[column].sort_index()


def aligned(*series: pd.Series) -> list[np.ndarray]:
    """Values on the seeds every series has (pairing by common random numbers)."""
    seeds = sorted(set.intersection(*(set(s.index) for s in series)))
    return [s.loc[seeds].to_numpy(dtype=float) for s in series]


def mean_std_table(summary: pd.DataFrame, scenario: str, column: str, digits: int = 2) -> list[str]:
    controllers = controllers_in(summary[summary["scenario"] == scenario])
    paper = PAPER_MPG.get(scenario, {}) if column == "mpg" else {}
    head = ["vehicle"]
    for c in controllers:
        head.append(c)
        if c in paper:
            head.append(f"{c} (paper)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for vehicle in sorted(summary["vehicle"].unique()):
        cells = [str(vehicle)]
        for c in controllers:
            values = paired(summary, scenario, vehicle, c, column).dropna()
            cells.append(f"{values.mean():.{digits}f} ± {values.std(ddof=1):.{digits}f}" if len(values) > 1
                         else (f"{values.mean():.{digits}f}" if len(values) else "-"))
            if c in paper:
                cells.append(f"{paper[c][vehicle - 1]:.2f}" if vehicle <= 3 else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def paired_table(summary: pd.DataFrame, scenario: str, baseline: str = "passive") -> list[str]:
    controllers = [c for c in controllers_in(summary[summary["scenario"] == scenario]) if c != baseline]
    lines = ["| vehicle | controller | Δmpg vs " + baseline + " [95% CI] | Δdistance (m) [95% CI] | n |",
             "|---|---|---|---|---|"]
    for vehicle in sorted(summary["vehicle"].unique()):
        base_mpg, base_dist = paired(summary, scenario, vehicle, baseline), \
            paired(summary, scenario, vehicle, baseline, "distance_m")
        for c in controllers:
            a, b = aligned(paired(summary, scenario, vehicle, c), base_mpg)
            da, db = aligned(paired(summary, scenario, vehicle, c, "distance_m"), base_dist)
            mpg, dist = paired_difference(a, b), paired_difference(da, db)
            lines.append(f"| {vehicle} | {c} | {mpg} | {dist.value:+.1f} [{dist.low:+.1f}, {dist.high:+.1f}] "
                         f"| {mpg.n} |")
    return lines


def gap_rows(summary: pd.DataFrame, scenario: str, method: str = "smpc", column: str = "mpg") -> list[dict]:
    """Gap recovered by ``method`` against ideal and against oracle, per vehicle."""
    out = []
    for vehicle in sorted(summary["vehicle"].unique()):
        series = {c: paired(summary, scenario, vehicle, c, column) for c in (method, "passive", "ideal", "oracle")}
        row = {"vehicle": vehicle}
        for reference in ("ideal", "oracle"):
            if len(series[reference]) and len(series[method]) and len(series["passive"]):
                m, b, r = aligned(series[method], series["passive"], series[reference])
                row[reference] = gap_recovered(m, b, r)
        out.append(row)
    return out


def gap_table(summary: pd.DataFrame, scenario: str, methods: tuple[str, ...]) -> list[str]:
    lines = ["| vehicle | controller | (c − passive)/(ideal − passive) [95% CI] | "
             "(c − passive)/(oracle − passive) [95% CI] |", "|---|---|---|---|"]
    for method in methods:
        for row in gap_rows(summary, scenario, method):
            lines.append(f"| {row['vehicle']} | {method} | {row.get('ideal', '-')} | {row.get('oracle', '-')} |")
    return lines


def ordering_lines(summary: pd.DataFrame, scenario: str) -> list[str]:
    """Where the controllers stand, by paired mean mpg per vehicle."""
    lines = []
    present = controllers_in(summary[summary["scenario"] == scenario])
    for vehicle in sorted(summary["vehicle"].unique()):
        means = {c: paired(summary, scenario, vehicle, c).mean() for c in present}
        ranked = sorted(means, key=lambda c: -means[c])
        text = " > ".join(f"{c} ({means[c]:.2f})" for c in ranked)
        checks = []
        if "ideal" in means and "passive" in means:
            a, b = aligned(paired(summary, scenario, vehicle, "ideal"), paired(summary, scenario, vehicle, "passive"))
            d = paired_difference(a, b)
            checks.append(f"ideal > passive: {'yes' if d.low > 0 else 'not significant' if d.value > 0 else 'no'} "
                          f"(Δ {d})")
        stochastic = [c for c in STOCHASTIC if c in means]
        if "frozen" in stochastic and len(stochastic) > 1:
            worst = min(stochastic, key=lambda c: means[c])
            checks.append(f"worst stochastic controller: {worst}")
        lines.append(f"- vehicle {vehicle}: {text}. " + "; ".join(checks))
    return lines


def solver_table(summary: pd.DataFrame) -> list[str]:
    lines = ["| scenario | controller | solve ms median | solve ms p95 (median over runs) | scenarios (median) | "
             "tree coverage (median) | fallbacks (total) |", "|---|---|---|---|---|---|---|"]
    for (scenario, controller), rows in summary.groupby(["scenario", "controller"], sort=True):
        if rows["solve_ms_median"].isna().all():
            continue
        coverage = rows["covered_probability_median"].median()
        lines.append(f"| {scenario} | {controller} | {rows['solve_ms_median'].median():.2f} | "
                     f"{rows['solve_ms_p95'].median():.2f} | {rows['scenarios_median'].median():.0f} | "
                     f"{'-' if pd.isna(coverage) else f'{coverage:.3f}'} | {int(rows['fallbacks'].sum())} |")
    return lines


def safety_lines(summary: pd.DataFrame) -> list[str]:
    violations, collisions = int(summary["red_violations"].sum()), int(summary["collisions"].sum())
    gaps = summary["min_gap_m"].dropna()
    text = (f"Red-light violations: {violations}; collisions: {collisions}, over {len(summary)} vehicle-episodes. "
            f"Smallest bumper-to-bumper gap: {gaps.min():.2f} m." if len(gaps) else "")
    bad = summary[(summary["red_violations"] > 0) | (summary["collisions"] > 0)]
    lines = [text]
    if len(bad):
        lines.append("Unsafe episodes: " + ", ".join(f"{r.scenario}/{r.controller}/seed {r.seed}/vehicle {r.vehicle}"
                                                     for r in bad.itertuples()))
    return lines


def fuel_cut_shares(episodes: Path, scenario: str, controllers: list[str]) -> dict[str, tuple[float, float]]:
    """Per controller: the share of moving time in fuel cut (u^f < 0), and the share of
    steps whose advice was a glide (u < 0) that the driver's error turned into fuel on."""
    shares = {}
    for controller in controllers:
        files = sorted(episodes.glob(f"{scenario}__{controller}__seed*.parquet"))
        if not files:
            continue
        frames = [pd.read_parquet(f, columns=["speed_mps", "advised_control_mps2", "applied_control_mps2"])
                  for f in files]
        t = pd.concat(frames)
        moving = t[t["speed_mps"] > 0.1]
        glides = moving[moving["advised_control_mps2"] < 0]
        shares[controller] = (float((moving["applied_control_mps2"] < 0).mean()),
                              float((glides["applied_control_mps2"] >= 0).mean()) if len(glides) else float("nan"))
    return shares


def interpretation(summary: pd.DataFrame, scenarios: list[str], episodes: Path | None) -> list[str]:
    """What the gap recovered says, and the mechanism behind it, from the numbers."""
    lines = []
    for scenario in scenarios:
        rows = gap_rows(summary, scenario)
        ideal = [r["ideal"] for r in rows if "ideal" in r]
        if ideal:
            values = ", ".join(f"{r['ideal'].value:+.2f}" for r in rows if "ideal" in r)
            significant = sum(r["ideal"].excludes_zero() for r in rows if "ideal" in r)
            lines.append(f"- {scenario}: smpc recovers {values} of the passive→ideal gap for vehicles 1–{len(ideal)} "
                         f"(paper: {PAPER_GAP[0]:.2f}–{PAPER_GAP[1]:.2f}); the 95% interval excludes zero for "
                         f"{significant} of {len(ideal)} vehicles.")
        if episodes is not None:
            shares = fuel_cut_shares(episodes, scenario, controllers_in(summary[summary["scenario"] == scenario]))
            if shares:
                lines.append(f"- {scenario}, share of moving time in fuel cut (u^f < 0), and of advised glides "
                             "(u < 0) that the driver's error turned into fuel on: " +
                             "; ".join(f"{c} {a:.0%}, {b:.0%}" for c, (a, b) in shares.items()))
    lines += [
        "",
        "Why: the fuel model (Eq. 2) is linear in the applied control above u^f = 0 and drops to the idle "
        "rate below it, so the cheapest way to drive is to accelerate and then glide in fuel cut just below "
        "u^f = 0. A plan that glides there needs the driver to hit it exactly: an error of either sign flips "
        "ζ and turns the fuel back on, which is what driver error costs. The oracle, knowing each error, "
        "cancels it and glides like the ideal driver. A controller that knows only the error's distribution "
        "cannot cancel its unpredictable part, and keeping every likely error below the kink means braking "
        "harder than gliding, whose lost speed costs more fuel to regain than the fuel cut saves. So under "
        "the paper's chain, whose errors are weakly correlated with small conditional means, knowing the "
        "driver buys little: what the SMPC can exploit is the part of the next errors that the last one "
        "predicts. Personalisation pays for drivers whose errors persist (see the persistent-driver study), "
        "and the size of the whole effect depends on the optimiser's smoothing σ of the kink (see the σ "
        "studies).",
    ]
    return lines


def build_report(summary: pd.DataFrame, meta: dict) -> str:
    """The markdown report of a reproduction."""
    scenarios = list(dict.fromkeys(summary["scenario"]))
    lines = [f"# {meta.get('title', 'driverloop reproduction of HomChaudhuri & Pisu')}", ""]
    lines += [
        f"- runs: {meta['runs']} paired seeds ({meta['seeds'][0]}–{meta['seeds'][-1]}), the same lights and driver "
        f"errors for every controller (common random numbers)",
        f"- scenarios: {', '.join(scenarios)}; controllers: {', '.join(controllers_in(summary))}",
        f"- episode: {meta['duration_s']:g} s, {summary['vehicle'].nunique()} vehicles",
        f"- settings: {', '.join(meta['settings']) or 'the shipped scenario files'}",
        f"- zeta smoothing σ = {meta['zeta_width_mps2']:g} m/s²; tree: {meta['tree']}; discount α = "
        f"{meta['discount_per_step']:g} for {', '.join(meta['discounted'])}",
        f"- wall time: {meta['wall_time_s']:.0f} s on {meta['workers']} (workers); driverloop "
        f"{meta['software_version']}",
        "",
        "mpg is the paper's fixed-time figure (after the episode, over whatever distance was covered); the "
        "distance is shown beside every difference. The fixed-route figures are to the stop line of light "
        f"{meta['route_light']}.",
    ]
    for scenario in scenarios:
        lines += ["", f"## {scenario}: mpg after {meta['duration_s']:g} s (mean ± std over runs)", ""]
        lines += mean_std_table(summary, scenario, "mpg")
        lines += ["", f"Distance (m) after {meta['duration_s']:g} s:", ""]
        lines += mean_std_table(summary, scenario, "distance_m", digits=0)
        lines += ["", "Fixed route: mpg to the route's end:", ""]
        lines += mean_std_table(summary, scenario, "route_mpg")
        lines += ["", "Fixed route: time to the route's end (s):", ""]
        lines += mean_std_table(summary, scenario, "travel_time_s", digits=1)
        if "passive" in set(summary["controller"]):
            lines += ["", "### Paired differences against passive (fixed time)", ""]
            lines += paired_table(summary, scenario)
        methods = tuple(c for c in ("smpc", "ce", "frozen") if c in set(summary["controller"]))
        if methods and "passive" in set(summary["controller"]):
            lines += ["", "### Gap recovered (fixed time, bootstrap 95% CI over seeds)", ""]
            lines += gap_table(summary, scenario, methods)
        lines += ["", "### Ordering", ""]
        lines += ordering_lines(summary, scenario)
    episodes = Path(meta["episodes"]) if meta.get("episodes") else None
    lines += ["", "## What the gain is", ""] + interpretation(summary, scenarios, episodes)
    lines += ["", "## Safety", ""] + safety_lines(summary)
    lines += ["", "## Solver", ""] + solver_table(summary)
    return "\n".join(lines) + "\n"
