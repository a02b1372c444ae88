"""Linear mixed models of a lab study's runs: a random intercept per participant
(docs/design.md §12.2).

:func:`fit_mixed` fits a :func:`statsmodels.formula.api.mixedlm` model by REML and
returns one coefficient with its 95% Wald interval and p value. It never raises: a fit
that fails, does not converge, or whose interval is not finite (a singular Hessian) is
undefined and says why, and every warning statsmodels gives is kept as one line.

Optimisers are tried in turn (:data:`FIT_METHODS`): statsmodels' own sequence (bfgs,
then lbfgs, then cg), then lbfgs, then Powell's derivative-free method, which copes with
a likelihood that is flat towards a zero random-intercept variance. The first fit that
converges with a finite interval is kept. A fit on the boundary (the participants'
intercepts do not vary, "The MLE may be on the boundary of the parameter space") is
kept, with its warning: its fixed effects are then those of ordinary least squares,
still valid; only the random-intercept variance is at its bound.

:func:`contrast_model` and :func:`order_model` are the two models of ``driverloop
analyze``: a contrast's ``mpg ~ C(condition, Treatment(reference=B)) + position`` and the
block-position effect of ``mpg ~ C(condition) + position``, each with ``+ C(lights)``
when the runs span several lights (scenario, seed).
"""

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
import statsmodels.formula.api as smf

FIT_METHODS = (None, "lbfgs", "powell")
"""The optimisers tried in turn; ``None`` is statsmodels' default sequence."""
LEVEL = 0.95


@dataclass(frozen=True)
class MixedFit:
    """One coefficient of a mixed model.

    Parameters
    ----------
    estimate, low, high : float
        The coefficient and its Wald interval (:meth:`conf_int`); NaN when undefined.
    p_value : float
        Its Wald test's p value; NaN when undefined.
    note : str
        Why it is undefined, or which optimiser gave it if not the first; empty otherwise.
    warnings : tuple of str
        What statsmodels warned of, one line each (``Category: message``), deduplicated.
    """

    estimate: float
    low: float
    high: float
    p_value: float
    note: str = ""
    warnings: tuple[str, ...] = ()

    @property
    def has_value(self) -> bool:
        return bool(np.isfinite(self.estimate))


def undefined_fit(note: str, caught: tuple[str, ...] = ()) -> MixedFit:
    """A :class:`MixedFit` without a value, saying why."""
    return MixedFit(np.nan, np.nan, np.nan, np.nan, note, caught)


def full_rank(data: pd.DataFrame, formula: str, groups: str = "participant") -> bool:
    """Whether the fixed effects of ``formula`` can be told apart on ``data`` (the design
    matrix has full column rank); e.g. not when position is confounded with condition."""
    exog = smf.mixedlm(formula, data, groups=data[groups]).exog
    return bool(np.linalg.matrix_rank(exog) == exog.shape[1])


def _one_line(caught) -> list[str]:
    return [f"{w.category.__name__}: {' '.join(str(w.message).split())}" for w in caught]


def _method_name(method) -> str:
    return "bfgs/lbfgs/cg" if method is None else method


def fit_mixed(data: pd.DataFrame, formula: str, coefficient: str, groups: str = "participant") -> MixedFit:
    """The coefficient ``coefficient`` of ``formula`` with a random intercept per ``groups``.

    Parameters
    ----------
    data : pandas.DataFrame
        One row per run; no missing values in the formula's columns.
    formula : str
        The fixed effects, e.g. ``mpg ~ C(condition, Treatment(reference='passive')) + position``.
    coefficient : str
        The name of the fixed effect wanted, as statsmodels names it.
    groups : str
        The column whose levels get a random intercept.

    Returns
    -------
    MixedFit
        Undefined (with the reason) when the design is rank deficient, when no optimiser of
        :data:`FIT_METHODS` converges, or when the interval is not finite.
    """
    try:
        model = smf.mixedlm(formula, data, groups=data[groups])
    except Exception as error:  # a formula that cannot be built on these data: say so, never crash
        return undefined_fit(f"the model cannot be built ({type(error).__name__}: {error})")
    if np.linalg.matrix_rank(model.exog) < model.exog.shape[1]:
        return undefined_fit("the fixed effects are collinear (rank-deficient design)")
    if coefficient not in model.exog_names:
        return undefined_fit(f"no coefficient {coefficient} in the model")
    failures, caught_all = [], []
    for method in FIT_METHODS:
        with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
            warnings.simplefilter("always")
            try:
                fit = model.fit(reml=True) if method is None else model.fit(reml=True, method=method)
            except Exception as error:  # singular matrices, failed line searches: try the next optimiser
                caught_all += _one_line(caught)
                failures.append((method, f"failed ({type(error).__name__}: {error})"))
                continue
        caught_all += _one_line(caught)
        if not fit.converged:
            failures.append((method, "did not converge"))
            continue
        estimate = float(fit.fe_params[coefficient])
        low, high = (float(x) for x in fit.conf_int(alpha=1 - LEVEL).loc[coefficient])
        if not np.all(np.isfinite([estimate, low, high])):
            failures.append((method, "gave no finite interval (singular fit)"))
            continue
        note = "; ".join([_failure_text(failures), f"fitted with {_method_name(method)}"]) if failures else ""
        return MixedFit(estimate, low, high, float(fit.pvalues[coefficient]), note,
                        tuple(dict.fromkeys(caught_all)))
    return undefined_fit(_failure_text(failures), tuple(dict.fromkeys(caught_all)))


def _failure_text(failures: list[tuple]) -> str:
    """``optimiser: why`` for each failed fit, or one ``why`` when all failed alike."""
    reasons = [why for _, why in failures]
    if len(failures) > 1 and len(set(reasons)) == 1:
        return f"every optimiser ({', '.join(_method_name(m) for m, _ in failures)}) {reasons[0]}"
    return "; ".join(f"{_method_name(m)} {why}" for m, why in failures)


def _condition_formula(a: str, b: str, with_position: bool, with_lights: bool) -> str:
    return (f"mpg ~ C(condition, Treatment(reference={b!r}))" + (" + position" if with_position else "")
            + (" + C(lights)" if with_lights else ""))


def contrast_model(runs: pd.DataFrame, a: str, b: str) -> tuple[MixedFit, int, int]:
    """``mpg ~ C(condition, Treatment(reference=b)) + position [+ C(lights)]``, random
    intercept per participant, on every analyzable run of ``a`` and ``b``.

    Parameters
    ----------
    runs : pandas.DataFrame
        Experimental runs with the columns ``analyzable`` (bool) and ``lights`` (text
        naming scenario and seed) beside the runs table's.
    a, b : str
        The conditions: the estimate is ``a``'s coefficient, ``a`` - ``b`` in mpg.

    Returns
    -------
    fit : MixedFit
        Undefined with fewer than 2 participants with runs of both. ``C(lights)`` is added
        when the runs span several lights; position is left out (and ``note`` says so)
        when it cannot be told from condition.
    n_participants : int
        The participants with analyzable runs of both ``a`` and ``b``.
    n_unused : int
        The runs of ``a`` and ``b`` not fitted (not analyzable, or without a position).
    """
    of_both = runs[runs["condition"].isin((a, b))]
    data = of_both[of_both["analyzable"] & np.isfinite(of_both["position"])]
    unused = len(of_both) - len(data)
    both = int((data.groupby("participant")["condition"].nunique() == 2).sum()) if len(data) else 0
    if both < 2:
        return undefined_fit(f"fewer than 2 participants with analyzable runs of both {a} and {b}"), both, unused
    notes, with_lights = [], data["lights"].nunique() > 1
    if with_lights:
        notes.append(f"C(lights) added: the runs span {data['lights'].nunique()} lights")
    if without_position := not full_rank(data, _condition_formula(a, b, True, with_lights)):
        notes.append("fitted without position, which cannot be told from condition here "
                     "(the estimate includes any order effect)")
    formula = _condition_formula(a, b, not without_position, with_lights)
    fit = fit_mixed(data, formula, f"C(condition, Treatment(reference={b!r}))[T.{a}]")
    if with_lights and fit.note.startswith("the fixed effects are collinear"):
        fit = undefined_fit(f"{a} - {b} cannot be told from a difference of lights (each condition on its own)",
                            fit.warnings)
    note = "; ".join(notes + ([fit.note] if fit.note else []))
    return MixedFit(fit.estimate, fit.low, fit.high, fit.p_value, note, fit.warnings), both, unused


def order_model(runs: pd.DataFrame) -> tuple[MixedFit, int]:
    """The position coefficient of ``mpg ~ C(condition) + position [+ C(lights)]`` with a
    random intercept per participant, on every analyzable run with a position (mpg per
    block position; ``runs`` as for :func:`contrast_model`), and the participants fitted."""
    data = runs[runs["analyzable"] & np.isfinite(runs["position"])]
    n = int(data["participant"].nunique())
    if n < 2:
        return undefined_fit("fewer than 2 participants with analyzable runs"), n
    with_lights = data["lights"].nunique() > 1
    fit = fit_mixed(data, "mpg ~ C(condition) + position" + (" + C(lights)" if with_lights else ""), "position")
    if fit.note.startswith("the fixed effects are collinear"):
        fit = undefined_fit("position cannot be told from condition (a fixed order?)", fit.warnings)
    if with_lights:
        fit = MixedFit(fit.estimate, fit.low, fit.high, fit.p_value,
                       "; ".join(filter(None, [f"C(lights) added: the runs span {data['lights'].nunique()} lights",
                                               fit.note])), fit.warnings)
    return fit, n
