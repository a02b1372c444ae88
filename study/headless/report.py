"""``report.md`` of a reproduction: the paper's tables beside ours, paired comparisons,
the gap recovered, the controllers' ordering, safety and solver statistics.

Every figure and every conclusion is computed from ``summary.csv`` (and the episodes'
trajectories, for the fuel-cut shares); nothing here is tuned or typed in but the paper's
own numbers, which are quoted for comparison. A sentence whose numbers are missing is
left out.
"""

from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from study.headless.fuel_report import fuel_model_section, scored_models
from study.statistics import BOOTSTRAP_METHOD, Estimate, gap_recovered, paired_difference, ranked, verdict

PAPER_MPG = {
    "paper-1": {"ideal": (41.52, 40.58, 40.08), "passive": (37.51, 37.56, 36.78), "smpc": (40.65, 39.65, 39.32)},
    "paper-2": {"ideal": (41.52, 40.58, 40.08), "passive": (36.90, 36.35, 36.17), "smpc": (40.28, 39.38, 39.12)},
}
"""The paper's Tables 1 and 2: mpg after 400 s of vehicles 1, 2 and 3."""
ORDER = ("ideal", "oracle", "smpc", "ce", "passive", "frozen", "glosa")
STOCHASTIC = ("passive", "smpc", "ce", "frozen")
GAP_METHODS = ("smpc", "ce", "frozen")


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


def vehicles_of(summary: pd.DataFrame) -> list[int]:
    return [int(v) for v in sorted(summary["vehicle"].unique())]


def difference(summary: pd.DataFrame, scenario: str, vehicle: int, a: str, b: str, column: str = "mpg") -> Estimate:
    """Paired mean of ``a - b`` over the seeds both have."""
    return paired_difference(*aligned(paired(summary, scenario, vehicle, a, column),
                                      paired(summary, scenario, vehicle, b, column)))


def vehicle_list(vehicles: list[int]) -> str:
    return ("vehicle " if len(vehicles) == 1 else "vehicles ") + ", ".join(str(v) for v in vehicles)


def mean_std_table(summary: pd.DataFrame, scenario: str, column: str, digits: int = 2) -> list[str]:
    controllers = controllers_in(summary[summary["scenario"] == scenario])
    paper = PAPER_MPG.get(scenario, {}) if column == "mpg" else {}
    head = ["vehicle"]
    for c in controllers:
        head.append(c)
        if c in paper:
            head.append(f"{c} (paper)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for vehicle in vehicles_of(summary):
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
    for vehicle in vehicles_of(summary):
        for c in controllers:
            mpg = difference(summary, scenario, vehicle, c, baseline)
            dist = difference(summary, scenario, vehicle, c, baseline, "distance_m")
            lines.append(f"| {vehicle} | {c} | {mpg} | {dist.format(1)} | {mpg.n} |")
    return lines


def gap_rows(summary: pd.DataFrame, scenario: str, method: str = "smpc", column: str = "mpg") -> list[dict]:
    """Gap recovered by ``method`` against ideal and against oracle, per vehicle."""
    out = []
    for vehicle in vehicles_of(summary):
        series = {c: paired(summary, scenario, vehicle, c, column) for c in (method, "passive", "ideal", "oracle")}
        row = {"vehicle": vehicle}
        for reference in ("ideal", "oracle"):
            if len(series[reference]) and len(series[method]) and len(series["passive"]):
                m, b, r = aligned(series[method], series["passive"], series[reference])
                row[reference] = gap_recovered(m, b, r)
        out.append(row)
    return out


def gap_table(summary: pd.DataFrame, scenario: str, methods: tuple[str, ...],
              gaps: dict[tuple[str, str], list[dict]] | None = None) -> list[str]:
    """The gap recovered by each method, per vehicle (from ``gaps`` by (scenario, method) if given)."""
    lines = ["| vehicle | controller | (c − passive)/(ideal − passive) [95% CI] | "
             "(c − passive)/(oracle − passive) [95% CI] |", "|---|---|---|---|"]
    for method in methods:
        for row in (gaps or {}).get((scenario, method)) or gap_rows(summary, scenario, method):
            lines.append(f"| {row['vehicle']} | {method} | {row.get('ideal', '-')} | {row.get('oracle', '-')} |")
    return lines


def ordering_lines(summary: pd.DataFrame, scenario: str) -> list[str]:
    """Where the controllers stand, by paired mean mpg per vehicle."""
    lines = []
    present = controllers_in(summary[summary["scenario"] == scenario])
    for vehicle in vehicles_of(summary):
        means = {c: paired(summary, scenario, vehicle, c).mean() for c in present}
        means = {c: v for c, v in means.items() if np.isfinite(v)}
        if not means:
            continue
        checks = []
        if "ideal" in means and "passive" in means:
            d = difference(summary, scenario, vehicle, "ideal", "passive")
            answer = {"higher": "yes", "lower": "no, significantly lower"}.get(verdict(d), verdict(d))
            checks.append(f"ideal > passive: {answer} (Δ {d})")
        stochastic = [c for c in STOCHASTIC if c in means]
        if len(stochastic) > 1:
            low = min(means[c] for c in stochastic)
            worst = [c for c in stochastic if means[c] == low]
            checks.append("the stochastic controllers' means are equal" if len(worst) == len(stochastic)
                          else f"worst stochastic controller: {' and '.join(worst)}")
        lines.append(f"- vehicle {vehicle}: {ranked(means)}." + (" " + "; ".join(checks) + "." if checks else ""))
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
    lines = [f"Red-light violations: {violations}; collisions: {collisions}, over {len(summary)} vehicle-episodes."
             + (f" Smallest bumper-to-bumper gap: {gaps.min():.2f} m." if len(gaps) else "")]
    bad = summary[(summary["red_violations"] > 0) | (summary["collisions"] > 0)]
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
        if not len(moving):
            continue
        glides = moving[moving["advised_control_mps2"] < 0]
        shares[controller] = (float((moving["applied_control_mps2"] < 0).mean()),
                              float((glides["applied_control_mps2"] >= 0).mean()) if len(glides) else float("nan"))
    return shares


def by_verdict(estimates: dict[int, Estimate]) -> dict[str, list[int]]:
    """Vehicles grouped by the verdict of their estimate, in the order higher, lower, not significant, others."""
    groups: dict[str, list[int]] = {}
    for vehicle, d in estimates.items():
        groups.setdefault(verdict(d), []).append(vehicle)
    first = ("higher", "lower", "not significant", "equal on every seed")
    return {k: groups[k] for k in first if k in groups} | {k: v for k, v in groups.items() if k not in first}


def against_passive_line(summary: pd.DataFrame, scenario: str, vehicles: list[int]) -> str:
    """Which controllers' paired Δmpg against passive lies above 0, below 0, or includes 0."""
    words = {"higher": "above 0", "lower": "below 0", "not significant": "includes 0"}
    parts = {}
    for c in (c for c in controllers_in(summary[summary["scenario"] == scenario]) if c != "passive"):
        for word, vs in by_verdict({v: difference(summary, scenario, v, c, "passive") for v in vehicles}).items():
            parts.setdefault(words.get(word, word), []).append(f"{c} ({vehicle_list(vs)})")
    return ("Δmpg against passive (paired, 95% t interval): " +
            "; ".join(f"{word} for {', '.join(items)}" for word, items in parts.items()) + ".")


def paper_gap(scenario: str, vehicles: list[int]) -> list[float]:
    """The gap the paper's SMPC recovers, from its own tables, for the vehicles it reports."""
    paper = PAPER_MPG.get(scenario)
    if not paper:
        return []
    return [(paper["smpc"][v - 1] - paper["passive"][v - 1]) / (paper["ideal"][v - 1] - paper["passive"][v - 1])
            for v in vehicles if 1 <= v <= 3]


def gap_line(scenario: str, method: str, reference: str, estimates: dict[int, Estimate]) -> str:
    """What the gap recovered by one method against one reference says, vehicle by vehicle."""
    defined = {v: e for v, e in estimates.items() if e.has_value}
    text = f"{method} recovers "
    if defined:
        text += (", ".join(f"{e.value:+.2f}" for e in defined.values()) +
                 f" of the passive→{reference} gap for {vehicle_list(list(defined))}")
        paper = paper_gap(scenario, list(defined)) if method == "smpc" and reference == "ideal" else []
        if paper:
            text += f" (the paper's SMPC: {', '.join(f'{g:.2f}' for g in paper)})"
        with_interval = {v: e for v, e in defined.items() if e.has_interval}
        if with_interval:
            above = sum(e.low > 0 for e in with_interval.values())
            below = sum(e.high < 0 for e in with_interval.values())
            text += (f"; its 95% interval lies above 0 for {above}, below 0 for {below} and includes 0 for "
                     f"{len(with_interval) - above - below} of {len(with_interval)} vehicles")
            highs, lows = [e.high for e in with_interval.values()], [e.low for e in with_interval.values()]
            if max(highs) < 0.5 and below < len(with_interval):
                text += ", and every upper bound is below 0.5 (less than half the gap)"
            elif min(lows) > 0.5:
                text += ", and every lower bound is above 0.5 (more than half the gap)"
    else:
        text = f"{method}'s gap against {reference}: "
    without = [v for v, e in estimates.items() if e.has_value and not e.has_interval]
    undefined = [v for v, e in estimates.items() if not e.has_value]
    notes = ([f"no interval for {vehicle_list(without)}"] if without else []) + \
        ([f"undefined for {vehicle_list(undefined)}"] if undefined else [])
    if notes:
        text += ("; " if defined else "") + "; ".join(notes) + " (the gap table says why)"
    return text + "."


def paper_order_line(summary: pd.DataFrame, scenario: str, vehicles: list[int]) -> str | None:
    """Whether the paper's order of mean mpg (from its tables) holds here, vehicle by vehicle."""
    paper = PAPER_MPG.get(scenario)
    present = set(summary.loc[summary["scenario"] == scenario, "controller"])
    shown = [v for v in vehicles if 1 <= v <= 3]
    if not paper or not set(paper) <= present or not shown:
        return None
    order = sorted(paper, key=lambda c: -np.mean(paper[c]))
    if any(not all(paper[a][v - 1] > paper[b][v - 1] for a, b in zip(order, order[1:])) for v in shown):
        return None
    holds, significant = [], []
    for v in shown:
        steps = [difference(summary, scenario, v, a, b) for a, b in zip(order, order[1:])]
        if all(d.has_value and d.value > 0 for d in steps):
            holds.append(v)
            if all(d.has_interval and d.low > 0 for d in steps):
                significant.append(v)
    text = f"The paper's order {' > '.join(order)} holds in paired mean mpg for {len(holds)} of {len(shown)} vehicles"
    if holds:
        text += f" ({vehicle_list(holds)}), with every step's interval above 0 for {len(significant)}"
    return text + "."


def fuel_cut_lines(summary: pd.DataFrame, scenario: str, shares: dict[str, tuple[float, float]]) -> list[str]:
    """The fuel-cut shares measured, and whether they rank the controllers as their mpg does."""
    lines = ["Share of moving time in fuel cut (u^f < 0), and of advised glides (u < 0) that the driver's error "
             "turned into fuel on: " + "; ".join(
                 f"{c} {a:.0%}, " + ("no advised glides" if np.isnan(b) else f"{b:.0%}") for c, (a, b) in shares.items())
             + "."]
    rows = summary[summary["scenario"] == scenario]
    mpg = {c: float(rows.loc[rows["controller"] == c, "mpg"].mean()) for c in shares}
    mpg = {c: v for c, v in mpg.items() if np.isfinite(v)}
    if len(mpg) > 2:
        share = {c: 100 * shares[c][0] for c in mpg}
        rho = stats.spearmanr([share[c] for c in mpg], [mpg[c] for c in mpg]).statistic
        lines.append(f"Ranked by fuel-cut share (%): {ranked(share, 0)}; by mean mpg: {ranked(mpg)}; Spearman's rank "
                     f"correlation of the two over the {len(mpg)} controllers: {rho:+.2f}.")
    return lines


def conclusions(summary: pd.DataFrame, scenarios: list[str], episodes: Path | None,
                gaps: dict[tuple[str, str], list[dict]] | None = None) -> list[str]:
    """Every conclusion the numbers support, one bullet each, per scenario."""
    lines = []
    vehicles = vehicles_of(summary)
    for scenario in scenarios:
        present = set(summary.loc[summary["scenario"] == scenario, "controller"])
        bullets = []
        if "passive" in present and len(present) > 1:
            bullets.append(against_passive_line(summary, scenario, vehicles))
            for reference in ("ideal", "oracle"):
                if reference not in present:
                    continue
                for method in (m for m in GAP_METHODS if m in present):
                    rows = (gaps or {}).get((scenario, method)) or gap_rows(summary, scenario, method)
                    estimates = {r["vehicle"]: r[reference] for r in rows if reference in r}
                    if estimates:
                        bullets.append(gap_line(scenario, method, reference, estimates))
        order = paper_order_line(summary, scenario, vehicles)
        if order:
            bullets.append(order)
        for a, b in (("oracle", "ideal"), ("smpc", "ce")):
            if {a, b} <= present:
                groups = by_verdict({v: difference(summary, scenario, v, a, b) for v in vehicles})
                bullets.append(f"{a} − {b} in mpg (paired): " +
                               "; ".join(f"{word} for {vehicle_list(vs)}" for word, vs in groups.items()) + ".")
        if episodes is not None:
            shares = fuel_cut_shares(episodes, scenario, controllers_in(summary[summary["scenario"] == scenario]))
            if shares:
                bullets += fuel_cut_lines(summary, scenario, shares)
        if bullets:
            lines += ["", f"### {scenario}", ""] + [f"- {b}" for b in bullets]
    return lines[1:]


def numeric(summary: pd.DataFrame, column: str) -> pd.DataFrame:
    """The summary with ``column`` as numbers ("not available" cells become NaN)."""
    return summary.assign(**{column: pd.to_numeric(summary[column], errors="coerce")})


def vehicle_class(meta: dict, model: str) -> str:
    """The vehicle class a model scored with, from ``meta.json``."""
    return meta.get("fuel_classes", {}).get(model, "class not recorded")


def seed_range(seeds: list[int]) -> str:
    seeds = sorted(int(s) for s in seeds)
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}–{seeds[-1]}" if len(seeds) > 1 else f"{seeds[0]}"
    return ", ".join(str(s) for s in seeds)


def build_report(summary: pd.DataFrame, meta: dict) -> str:
    """The markdown report of a reproduction.

    Parameters
    ----------
    summary : pandas.DataFrame
        The rows of ``summary.csv``.
    meta : dict
        The contents of ``meta.json``.

    Returns
    -------
    str
        The report, in markdown.
    """
    scenarios = list(dict.fromkeys(summary["scenario"]))
    lines = [f"# {meta.get('title', 'driverloop reproduction of HomChaudhuri & Pisu')}", ""]
    lines += [
        f"- runs: {meta['runs']} paired seeds ({seed_range(meta['seeds'])}), the same lights and driver "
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
    controllers = set(summary["controller"])
    methods = tuple(c for c in GAP_METHODS if c in controllers) if "passive" in controllers else ()
    gaps = {(scenario, method): gap_rows(summary, scenario, method) for scenario in scenarios for method in methods}
    for scenario in scenarios:
        lines += ["", f"## {scenario}: mpg after {meta['duration_s']:g} s (mean ± std over runs)", ""]
        lines += mean_std_table(summary, scenario, "mpg")
        lines += ["", f"Distance (m) after {meta['duration_s']:g} s:", ""]
        lines += mean_std_table(summary, scenario, "distance_m", digits=0)
        lines += ["", "Fixed route: mpg to the route's end:", ""]
        lines += mean_std_table(summary, scenario, "route_mpg")
        for model in (m for m in scored_models(summary) if m != "eq2"):
            lines += ["", f"Fixed route: mpg to the route's end under {model} ({vehicle_class(meta, model)}):", ""]
            lines += mean_std_table(numeric(summary, f"route_mpg_{model}"), scenario, f"route_mpg_{model}")
        lines += ["", "Fixed route: time to the route's end (s):", ""]
        lines += mean_std_table(summary, scenario, "travel_time_s", digits=1)
        if "passive" in controllers:
            lines += ["", "### Paired differences against passive (fixed time, 95% t intervals)", ""]
            lines += paired_table(summary, scenario)
        if methods:
            lines += ["", f"### Gap recovered (fixed time, paired {BOOTSTRAP_METHOD} bootstrap 95% CI over seeds)", ""]
            lines += gap_table(summary, scenario, methods, gaps)
        lines += ["", "### Ordering", ""]
        lines += ordering_lines(summary, scenario)
    by_model = fuel_model_section(summary, scenarios, meta["route_light"])
    if by_model:
        lines += [""] + by_model
    episodes = Path(meta["episodes"]) if meta.get("episodes") else None
    found = conclusions(summary, scenarios, episodes, gaps)
    if found:
        lines += ["", "## What the numbers say", ""] + found
    lines += ["", "## Safety", ""] + safety_lines(summary)
    lines += ["", "## Solver", ""] + solver_table(summary)
    return "\n".join(lines) + "\n"
