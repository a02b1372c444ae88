"""What weakens the result of a lab study's analysis (docs/design.md §12.3).

Each check looks at one thing that could weaken the contrasts (the counterbalancing
groups, aborted or recovered runs, exclusions from pairing, an order effect, a fixed
order, runs with too few steps, the mixed models' warnings, the reading's warnings) and
gives a :class:`Check`: whether it found a weakness, the sentence the report prints either
way, and the numbers that sentence rests on. ``report.md`` lists the flagged sentences
under "What weakens the result" and the others under "Checked without a finding";
``driverloop analyze --json`` prints :func:`flags` (the same checks' numbers) and the
flagged sentences. The cell formats (:func:`number`, :func:`text` ...) are those of the
report's tables, so that a sentence quotes a number as its table prints it.
"""

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from study.analysis.results import MIN_RUN_STEPS, _flag, ordered_conditions
from study.statistics import Estimate

SIGNIFICANCE = 0.05
"""The level below which the groups' one-way ANOVA is flagged (its 95% counterpart)."""
MAX_LISTED = 20
"""Most runs or participants a sentence names; the tables list them all."""
CONFOUNDED = "cannot be told from condition"
"""What the order model's note says when position is a function of condition (:mod:`study.analysis.models`)."""


@dataclass(frozen=True)
class Check:
    """One check of what could weaken the result.

    Parameters
    ----------
    topic : str
        What was checked: ``groups``, ``group means``, ``runs``, ``exclusions``, ``order``,
        ``fixed order``, ``few steps``, ``safety``, ``model`` or ``reading``.
    flagged : bool
        Whether it found a weakness.
    sentence : str
        The report's sentence, with the numbers it checked, flagged or not.
    numbers : dict
        Those numbers (JSON-ready scalars, lists and dicts).
    """

    topic: str
    flagged: bool
    sentence: str
    numbers: dict = field(default_factory=dict)


# -- numbers as the report's tables print them -----------------------------------------
def number(x, digits: int = 2, signed: bool = False) -> str:
    """``x`` to ``digits`` decimals (``+`` before positive values if ``signed``); ``n/a`` if missing."""
    if x is None or (isinstance(x, str) and not x) or pd.isna(x):
        return "n/a"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, str):
        return x
    return f"{float(x):+.{digits}f}" if signed else f"{float(x):.{digits}f}"


def count(x) -> str:
    """An integer, or ``n/a``."""
    return "n/a" if x is None or pd.isna(x) else str(int(x))


def text(x) -> str:
    """A table cell's text: ``n/a`` if missing, ``|`` escaped."""
    if x is None or (not isinstance(x, str) and pd.isna(x)):
        return "n/a"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (float, np.floating)) and float(x).is_integer():
        return str(int(x))
    return str(x).replace("|", "\\|").replace("\n", " ")


def signed(x) -> str:
    return number(x, 2, True)


def plain(x) -> str:
    return number(x, 2)


def three(x) -> str:
    return number(x, 3)


def plural(n: int, word: str, many: str | None = None) -> str:
    """``1 run``, ``2 runs`` (``many`` for an irregular plural)."""
    return f"{n} {word if n == 1 else many or word + 's'}"


def sentence(words: str) -> str:
    """``words`` ending with a full stop."""
    words = words.rstrip()
    return words if words.endswith((".", "!", "?")) else words + "."


def estimate_of(row) -> Estimate:
    """A contrasts/order row as an :class:`Estimate` (its note as why it is undefined)."""
    n, note = row.get("n_participants"), row.get("note", "")
    value = lambda column: float(row[column]) if pd.notna(row[column]) else np.nan  # noqa: E731
    return Estimate(value("estimate_mpg"), value("ci_low"), value("ci_high"),
                    0 if n is None or pd.isna(n) else int(n), note if isinstance(note, str) else "")


def interval(e: Estimate) -> str:
    return f"[{signed(e.low)}, {signed(e.high)}]"


def run_name(row) -> str:
    return f"{row['participant']} ses-{count(row['session'])} run-{count(row['run'])}"


def listed(names: list[str]) -> str:
    shown = ", ".join(names[:MAX_LISTED])
    return shown + (f" and {len(names) - MAX_LISTED} more (see the runs table)" if len(names) > MAX_LISTED else "")


def _integer(x) -> int | None:
    return None if x is None or pd.isna(x) else int(x)


# -- the checks --------------------------------------------------------------------------
def group_checks(analysis) -> list[Check]:
    """Whether the groups hold as many participants each, every group of the protocol
    included (``group_test["expected_groups"]``), and whether their mean mpg differ."""
    groups, test = analysis.groups, analysis.group_test or {}
    expected = _integer(test.get("expected_groups"))
    if groups.empty:
        runs = analysis.study.runs
        grouped = pd.to_numeric(runs["group"], errors="coerce").dropna() if not runs.empty else pd.Series(dtype=float)
        numbers = {"groups": {}, "expected_groups": expected, "empty_groups": expected, "runs_with_group": len(grouped)}
        if len(grouped):
            named = sorted({int(g) for g in grouped})
            return [Check("groups", True, "No analyzable run (complete, not recovered, experimental, with an mpg) "
                          "has a counterbalancing group, though "
                          + (f"all {len(runs)} runs read record" if len(grouped) == len(runs) else
                             f"{len(grouped)} of the {len(runs)} runs read record")
                          + f" group{'s' * (len(named) != 1)} {', '.join(map(str, named))}: "
                          "whether block order is balanced cannot be checked.", numbers)]
        return [Check("groups", True, "No run records a counterbalancing group: whether block order is balanced "
                                      "cannot be checked.", numbers)]
    counts = {int(g): int(n) for g, n in zip(groups["group"], groups["n_participants"].fillna(0)) if n > 0}
    empty = max(expected - len(counts), 0) if expected is not None else 0
    extra = max(len(counts) - expected, 0) if expected is not None else 0
    unequal = len(set(counts.values())) > 1
    flagged = unequal or empty > 0 or extra > 0 or not test.get("balanced", True)
    numbers = {"groups": {str(g): n for g, n in counts.items()}, "expected_groups": expected, "empty_groups": empty}
    if flagged:
        held = ", ".join(f"group {g} holds {plural(n, 'participant')}" for g, n in counts.items())
        found = [Check("groups", True, f"The counterbalancing groups are unbalanced: {held}"
                       + (f"; {empty} of the protocol's {expected} groups {'holds' if empty == 1 else 'hold'} nobody" if empty else "")
                       + (f"; the protocol has {expected} groups, {len(counts)} are recorded" if extra else "")
                       + ": block order is not spread evenly over the conditions, so an order effect can bias "
                         "the contrasts.", numbers)]
    else:
        n = next(iter(counts.values()))
        whose = ("counterbalancing group of the protocol holds" if len(counts) == 1 else
                 "counterbalancing groups of the protocol hold") if expected is not None else (
                 "counterbalancing group recorded holds" if len(counts) == 1 else
                 "counterbalancing groups recorded hold")
        found = [Check("groups", False, f"The {len(counts)} {whose} {plural(n, 'participant')}"
                       + (" each" if len(counts) > 1 else "")
                       + ("." if expected is not None else " (the runs name no protocol whose number of groups "
                                                         "could be checked)."), numbers)]
    p, f = test.get("p_value"), test.get("statistic")
    numbers = {"statistic": f, "p_value": p, "n_groups": test.get("n_groups", len(counts))}
    if p is not None and pd.notna(p):
        words = f"(one-way ANOVA F = {plain(f)}, p = {three(p)}, {count(numbers['n_groups'])} groups)"
        found.append(Check("group means", p < SIGNIFICANCE, (
            f"The counterbalancing groups' mean mpg differ {words}: block order, or who was in which group, moved "
            "fuel economy." if p < SIGNIFICANCE else
            f"The counterbalancing groups' mean mpg do not differ at the {SIGNIFICANCE:g} level {words}."), numbers))
    elif test.get("note"):
        found.append(Check("group means", False, sentence(
            f"No one-way ANOVA of the counterbalancing groups' mean mpg: {test['note']}"), numbers))
    return found


def run_checks(analysis) -> list[Check]:
    """Aborted runs, runs not closed, and complete runs marked recovered."""
    runs = analysis.study.runs
    if runs.empty:
        return [Check("runs", True, "No run was read.", {"runs": 0})]
    recovered, status = _flag(runs["recovered"]), runs["status"].fillna("unknown").astype(str)
    aborted, others = runs[status == "aborted"], runs[~status.isin(["complete", "aborted"])]
    late = runs[(status == "complete") & recovered]
    numbers = {"runs": len(runs), "aborted": len(aborted),
               "aborted_recovered": int(recovered[status == "aborted"].sum()), "recovered": int(recovered.sum()),
               "running": int((status == "running").sum()),
               "not_closed": len(others), "complete_recovered": len(late)}
    found = []
    if len(aborted):
        names = [run_name(r) + f" ({text(r['condition'])}" + (", recovered after a crash" if recovered[i] else "") + ")"
                 for i, r in aborted.iterrows()]
        found.append(Check("runs", True, ("1 run was aborted" if len(aborted) == 1 else
                                          f"{len(aborted)} runs were aborted, {numbers['aborted_recovered']} of them "
                                          "recovered after a crash,") + f" and left out of every pairing: "
                                                                        f"{listed(names)}.", numbers))
    if len(others):
        names = [run_name(r) + f" ({text(r['status'])}, {text(r['condition'])})" for _, r in others.iterrows()]
        found.append(Check("runs", True, f"{len(others)} run{'s were' if len(others) != 1 else ' was'} not closed "
                                         f"when read (still running or of an unknown status), and left out: "
                                         f"{listed(names)}.", numbers))
    if len(late):
        found.append(Check("runs", True, f"{len(late)} complete run{'s are' if len(late) != 1 else ' is'} marked "
                                         f"recovered: {listed([run_name(r) for _, r in late.iterrows()])}.", numbers))
    return found or [Check("runs", False, f"No run was aborted, recovered or left running: all {len(runs)} runs are "
                                          "complete.", numbers)]


def exclusion_checks(analysis) -> list[Check]:
    """Per contrast, the participants and runs left out of its pairing, with the reasons."""
    out = analysis.exclusions
    if out.empty:
        return [Check("exclusions", False, "No participant or run was left out of a contrast's pairing.",
                      {"contrast": None, "rows": 0, "participants": 0})]
    found = []
    for name, rows in out.groupby(out["contrast"].astype(str), sort=False):
        why = {}
        for _, r in rows.iterrows():
            run = "" if pd.isna(r["run"]) else f"ses-{count(r['session'])} run-{count(r['run'])} "
            why.setdefault(str(r["participant"]), {})[run + text(r["reason"])] = None
        named = [f"{p} ({'; '.join(w)})" for p, w in sorted(why.items())]
        found.append(Check("exclusions", True, f"{name} leaves {plural(len(why), 'participant')}, or some of their "
                                               f"runs, out of its pairing: {listed(named)}.",
                           {"contrast": name, "rows": len(rows), "participants": len(why)}))
    return found


def order_estimate(analysis) -> Estimate | None:
    """The block-position effect of ``analysis.order`` (its ``position`` row), or None."""
    order = analysis.order
    if order.empty:
        return None
    rows = order[order["term"] == "position"] if "term" in order.columns else order
    return estimate_of((rows if not rows.empty else order).iloc[0])


def order_check(analysis) -> Check:
    """The block-position effect: flagged when its interval excludes 0."""
    e = order_estimate(analysis)
    numbers = {"estimate_mpg": None if e is None else e.value, "ci_low": None if e is None else e.low,
               "ci_high": None if e is None else e.high, "n_participants": None if e is None else e.n,
               "excludes_zero": bool(e is not None and e.has_interval and e.excludes_zero())}
    if e is None or not e.has_value:
        return Check("order", False, "The block-position effect was not estimated"
                     + (f" ({e.undefined})." if e is not None and e.undefined else "."), numbers)
    if not e.has_interval:
        return Check("order", False, f"The block-position effect is {signed(e.value)} mpg per block, without an "
                                     "interval.", numbers)
    if numbers["excludes_zero"]:
        rose = e.value > 0
        return Check("order", True, (
            f"Mean mpg {'rose' if rose else 'fell'} by {signed(e.value)} mpg per block position (mixed model 95% "
            f"interval {interval(e)}, {e.n} participants): the interval excludes 0, so "
            + ("participants drove more economically block after block (learning across blocks)" if rose else
               "participants drove less economically block after block (fatigue or lost attention across blocks)")
            + "; the contrasts rely on the counterbalancing to spread it evenly over conditions."), numbers)
    return Check("order", False, f"The block-position effect, {signed(e.value)} mpg per block (mixed model 95% "
                                 f"interval {interval(e)}), includes 0: no order effect can be told.", numbers)


def _terms(formula: str) -> list[str]:
    return [t.strip() for t in formula.split("~", 1)[-1].split("+")] if formula else []


def without_position(row) -> bool:
    """Whether a mixed-model row of ``contrasts`` was fitted without position (its ``formula``, else its note)."""
    formula = row.get("formula", "")
    if isinstance(formula, str) and formula.strip():
        return "position" not in _terms(formula)
    note = row.get("note", "")
    return isinstance(note, str) and "fitted without position" in note


def condition_positions(analysis) -> dict[str, list[int]]:
    """Each condition's block positions among the analyzable runs, in the protocol's order of conditions."""
    runs = analysis.analyzable
    if runs.empty:
        return {}
    position = pd.to_numeric(runs["position"], errors="coerce")
    data = runs[position.notna()].assign(position=position[position.notna()])
    return {c: sorted({int(p) for p in data.loc[data["condition"].astype(str) == c, "position"]})
            for c in ordered_conditions(data["condition"].dropna().astype(str))}


def fixed_order_checks(analysis) -> list[Check]:
    """Position told from condition: flagged when every analyzable run of each condition holds the
    same block position (or the order model says position cannot be told from condition), and for
    every contrast whose mixed model was fitted without position."""
    positions = condition_positions(analysis)
    n = int(analysis.analyzable["participant"].nunique()) if not analysis.analyzable.empty else 0
    fixed_by_runs = n >= 2 and len(positions) >= 2 and all(len(p) == 1 for p in positions.values())
    shown = sorted(positions.items(), key=lambda item: item[1]) if fixed_by_runs else positions.items()
    at = "; ".join(f"{c} at position{'s' * (len(p) != 1)} {', '.join(map(str, p))}" for c, p in shown)
    e = order_estimate(analysis)
    fixed_by_model = e is not None and not e.has_value and CONFOUNDED in e.undefined
    found = []
    if fixed_by_runs or fixed_by_model:
        found.append(Check("fixed order", True, (
            f"Position cannot be told from condition: over the {plural(n, 'participant')} with analyzable runs, "
            f"{at}" + (" (a fixed order)" if fixed_by_runs else f" (the order model: {e.undefined})")
            + ", so no order effect can be estimated and any there is lies inside every contrast."),
            {"condition_positions": positions, "participants": n}))
    fitted = analysis.contrasts[analysis.contrasts["method"] == "mixed-model"] if not analysis.contrasts.empty \
        else analysis.contrasts
    for _, row in fitted.iterrows():
        if pd.notna(row["estimate_mpg"]) and without_position(row):
            formula = row.get("formula", "")
            found.append(Check("fixed order", True, (
                f"The mixed model of {row['contrast']} was fitted without position"
                + (f" (`{formula}`)" if isinstance(formula, str) and formula else "")
                + ", which cannot be told from condition in its runs: its estimate includes any order effect."),
                {"contrast": str(row["contrast"]), "formula": formula if isinstance(formula, str) else ""}))
    if not found and at:
        found.append(Check("fixed order", False, f"Position can be told from condition: over the "
                                                 f"{plural(n, 'participant')} with analyzable runs, {at}.",
                           {"condition_positions": positions, "participants": n}))
    return found


def step_check(analysis) -> Check:
    """Complete experimental runs with fewer than :data:`MIN_RUN_STEPS` steps."""
    few = analysis.few_steps
    if few.empty:
        return Check("few steps", False, f"No complete experimental run has fewer than {MIN_RUN_STEPS} recorded "
                                         "steps.", {"runs": 0, "participants": 0})
    names = [run_name(r) + f" ({text(r['condition'])}, {count(r['steps'])} steps)" for _, r in few.iterrows()]
    participants = few["participant"].astype(str).nunique()
    return Check("few steps", True, (
        f"{len(few)} complete experimental run{'s' * (len(few) != 1)} of {plural(participants, 'participant')} "
        f"{'have' if len(few) != 1 else 'has'} fewer than {MIN_RUN_STEPS} recorded steps, so too little driving for "
        f"its mpg and Q-hat: {listed(names)}."), {"runs": len(few), "participants": participants})


SAFETY_COUNTS = (("red_violations", "red-light violation"), ("collisions", "collision"), ("late_solves", "late solve"))
"""The safety and timing counts of ``runs.tsv`` that a lab must see: each is 0 in a sound run."""


def safety_check(analysis) -> Check:
    """Red-light violations, collisions and late solves in any run read (the practice included)."""
    runs = analysis.study.runs
    totals = {column: int(pd.to_numeric(runs[column], errors="coerce").fillna(0).sum()) for column, _ in SAFETY_COUNTS}
    if not any(totals.values()):
        return Check("safety", False, f"No run read has a red-light violation, a collision or a late solve "
                                      f"({plural(len(runs), 'run')}).", totals)
    parts = []
    for column, word in SAFETY_COUNTS:
        hit = runs[pd.to_numeric(runs[column], errors="coerce").fillna(0) > 0]
        if len(hit):
            names = [run_name(r) + f" ({text(r['condition'])}, {count(r[column])})" for _, r in hit.iterrows()]
            parts.append(f"{plural(totals[column], word)} in {plural(len(hit), 'run')}: {listed(names)}")
    return Check("safety", True, sentence("The recordings hold " + "; ".join(parts)), totals)


def all_checks(analysis) -> list[Check]:
    """Every check of what could weaken the result of ``analysis`` (a :class:`StudyAnalysis`), in the report's order."""
    found = group_checks(analysis) + run_checks(analysis) + exclusion_checks(analysis)
    order, fixed = order_check(analysis), fixed_order_checks(analysis)
    confounded = any(c.flagged and "condition_positions" in c.numbers for c in fixed)
    found += ([order] if order.numbers["estimate_mpg"] is not None and np.isfinite(order.numbers["estimate_mpg"])
              or not confounded else []) + fixed + [step_check(analysis), safety_check(analysis)]
    found += ([Check("model", True, sentence(f"The mixed model warned: {note}"), {"note": note})
               for note in analysis.model_notes] or [Check("model", False, "The mixed-model fits gave no warning.")])
    found += ([Check("reading", True, sentence(f"Reading the recordings: {w}"), {"warning": w})
               for w in analysis.study.warnings]
              or [Check("reading", False, "Reading the recordings gave no warning.")])
    return found


def weaknesses(analysis, found: list[Check] | None = None) -> list[str]:
    """The sentences of what weakens the result (empty when no check flags anything), from
    ``found`` (the checks of :func:`all_checks`, run on ``analysis`` if None)."""
    return [c.sentence for c in (all_checks(analysis) if found is None else found) if c.flagged]


def flags(found: list[Check]) -> dict:
    """What weakens the result as numbers, from the checks of :func:`all_checks` (``--json``'s ``flags``)."""
    of = lambda topic: [c for c in found if c.topic == topic]  # noqa: E731
    runs = next((c.numbers for c in of("runs")), {})
    groups = next((c.numbers for c in of("groups")), {})
    order = next((c.numbers for c in of("order")), {})
    return {"unbalanced_groups": any(c.flagged for c in of("groups")),
            "empty_groups": groups.get("empty_groups") or 0,
            "groups_differ": any(c.flagged for c in of("group means")),
            "aborted_runs": runs.get("aborted", 0), "recovered_runs": runs.get("recovered", 0),
            "running_runs": runs.get("running", 0), "not_closed_runs": runs.get("not_closed", 0),
            "order_effect_excludes_zero": bool(order.get("excludes_zero", False)),
            "fixed_order": any(c.flagged and "condition_positions" in c.numbers for c in of("fixed order")),
            "fitted_without_position": [c.numbers["contrast"] for c in of("fixed order")
                                        if c.flagged and "contrast" in c.numbers],
            "few_steps_runs": sum(c.numbers.get("runs", 0) for c in of("few steps")),
            **{column: sum(c.numbers.get(column, 0) for c in of("safety")) for column, _ in SAFETY_COUNTS},
            "excluded_from_pairing": sum(c.numbers.get("rows", 0) for c in of("exclusions")),
            "model_notes": [c.numbers["note"] for c in of("model") if c.flagged],
            "reading_warnings": sum(c.flagged for c in of("reading"))}
