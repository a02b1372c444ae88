"""report.md: every conclusion is computed from the summary, and changes when the data does."""

import re

import numpy as np
import pandas as pd
import pytest

from study.headless.report import build_report

CONTROLLERS = ("ideal", "oracle", "smpc", "ce", "passive", "frozen")
SEEDS = range(8)
VEHICLES = (1, 2, 3)

OLD_FIXED_PROSE = (
    "Why: the fuel model (Eq. 2) is linear in the applied control above u^f = 0 and drops to the idle rate below it",
    "the cheapest way to drive is to accelerate and then glide in fuel cut just below u^f = 0",
    "A plan that glides there needs the driver to hit it exactly",
    "an error of either sign flips ζ and turns the fuel back on, which is what driver error costs",
    "The oracle, knowing each error, cancels it and glides like the ideal driver",
    "A controller that knows only the error's distribution cannot cancel its unpredictable part",
    "keeping every likely error below the kink means braking harder than gliding",
    "knowing the driver buys little",
    "what the SMPC can exploit is the part of the next errors that the last one predicts",
    "Personalisation pays for drivers whose errors persist",
    "the size of the whole effect depends on the optimiser's smoothing σ of the kink",
)
"""The sentences the old report printed whatever the data said."""


def summary_where(smpc_share: float, perfect: bool = False) -> pd.DataFrame:
    """Passive at about 48 mpg, ideal and oracle about 2 above, smpc ``smpc_share`` of the way, per seed."""
    rng = np.random.default_rng(5)
    rows = []
    for seed in SEEDS:
        for vehicle in VEHICLES:
            passive = 48.0 + rng.normal(0.0, 1.0)
            gain = 0.0 if perfect else 2.0 + rng.normal(0.0, 0.1)
            mpg = {"ideal": passive + gain, "oracle": passive + gain, "passive": passive,
                   "smpc": passive + smpc_share * gain + (0 if perfect else rng.normal(0.0, 0.05)),
                   "ce": passive + (0.0 if perfect else 0.1 * gain + rng.normal(0.0, 0.05)),
                   "frozen": passive - (0.0 if perfect else 0.5 + rng.normal(0.0, 0.05))}
            for controller in CONTROLLERS:
                rows.append({"scenario": "paper-1", "controller": controller, "seed": seed, "vehicle": vehicle,
                             "mpg": mpg[controller], "distance_m": 3000.0 + vehicle, "route_mpg": mpg[controller],
                             "travel_time_s": 250.0, "red_violations": 0, "collisions": 0, "min_gap_m": 4.0,
                             "fallbacks": 0, "solve_ms_median": 1.0, "solve_ms_p95": 2.0, "scenarios_median": 20.0,
                             "covered_probability_median": 0.12})
    return pd.DataFrame(rows)


def meta(episodes=None) -> dict:
    return {"runs": len(SEEDS), "seeds": list(SEEDS), "settings": [], "duration_s": 400.0, "route_light": 6,
            "zeta_width_mps2": 0.01, "tree": "sampled", "discount_per_step": 0.2, "discounted": ["passive"],
            "wall_time_s": 1.0, "workers": 1, "software_version": "test", "episodes": episodes}


def section(report: str, title: str) -> str:
    return report.split(f"## {title}")[1].split("\n## ")[0]


@pytest.fixture(scope="module")
def reports() -> dict[str, str]:
    return {"better": build_report(summary_where(0.8), meta()), "worse": build_report(summary_where(-0.5), meta())}


def test_the_gap_sentence_follows_the_data(reports):
    better, worse = (section(reports[k], "What the numbers say") for k in ("better", "worse"))
    assert re.search(r"smpc recovers \+0\.\d\d, \+0\.\d\d, \+0\.\d\d of the passive→ideal gap", better)
    assert "lies above 0 for 3, below 0 for 0 and includes 0 for 0 of 3 vehicles, and every lower bound is " \
           "above 0.5 (more than half the gap)" in better
    assert re.search(r"smpc recovers -0\.\d\d, -0\.\d\d, -0\.\d\d of the passive→ideal gap", worse)
    assert "lies above 0 for 0, below 0 for 3 and includes 0 for 0 of 3 vehicles." in worse
    assert re.search(r"ce recovers \+0\.\d\d, \+0\.\d\d, \+0\.\d\d of the passive→ideal gap for vehicles 1, 2, 3; "
                     r"its 95% interval lies above 0 for 3, below 0 for 0 and includes 0 for 0 of 3 vehicles, "
                     r"and every upper bound is below 0.5 \(less than half the gap\)", better)


def test_which_controllers_beat_passive_is_computed(reports):
    better, worse = (section(reports[k], "What the numbers say") for k in ("better", "worse"))
    assert "above 0 for ideal (vehicles 1, 2, 3), oracle (vehicles 1, 2, 3), smpc (vehicles 1, 2, 3), ce" in better
    assert "below 0 for smpc (vehicles 1, 2, 3), frozen (vehicles 1, 2, 3)" in worse
    assert "smpc − ce in mpg (paired): higher for vehicles 1, 2, 3." in better
    assert "smpc − ce in mpg (paired): lower for vehicles 1, 2, 3." in worse


def test_the_papers_ordering_is_checked_not_asserted(reports):
    assert "The paper's order ideal > smpc > passive holds in paired mean mpg for 3 of 3 vehicles " \
           "(vehicles 1, 2, 3), with every step's interval above 0 for 3." in reports["better"]
    assert "The paper's order ideal > smpc > passive holds in paired mean mpg for 0 of 3 vehicles." in reports["worse"]
    assert "worst stochastic controller: frozen" in reports["better"]
    assert "worst stochastic controller: smpc" in reports["worse"]


def test_no_sentence_of_the_old_fixed_prose_survives(reports):
    for report in reports.values():
        for sentence in OLD_FIXED_PROSE:
            assert sentence not in report


def test_a_perfect_driver_gives_undefined_gaps_not_a_crash():
    report = build_report(summary_where(0.0, perfect=True), meta())
    assert report.count("undefined (the reference equals the baseline on every seed)") == 2 * 3 * 3
    assert "ideal > passive: equal on every seed" in report and "the stochastic controllers' means are equal" in report
    assert "equal on every seed for ideal (vehicles 1, 2, 3)" in report
    assert "smpc recovers" not in report


def test_the_fuel_cut_shares_are_measured_from_the_episodes(tmp_path):
    summary = summary_where(0.8)
    moving = np.full(10, 10.0)
    glides = {"ideal": (np.r_[-np.ones(6), np.ones(4)], np.r_[-np.ones(6), np.ones(4)]),
              "passive": (np.r_[-np.ones(4), np.ones(6)], np.r_[-np.ones(2), np.ones(8)]),
              "frozen": (np.r_[-np.ones(4), np.ones(6)], np.r_[-np.ones(1), np.ones(9)])}
    for controller, (advised, applied) in glides.items():
        pd.DataFrame({"speed_mps": moving, "advised_control_mps2": advised, "applied_control_mps2": applied}) \
            .to_parquet(tmp_path / f"paper-1__{controller}__seed0.parquet")
    report = build_report(summary, meta(str(tmp_path)))
    assert "turned into fuel on: ideal 60%, 0%; passive 20%, 50%; frozen 10%, 75%." in report
    assert "Ranked by fuel-cut share (%): ideal (60) > passive (20) > frozen (10); by mean mpg: ideal" in report
    assert "Spearman's rank correlation of the two over the 3 controllers: +1.00." in report
