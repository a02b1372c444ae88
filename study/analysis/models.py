"""Linear mixed models of a lab study's runs: a random intercept per participant
(docs/design.md §12.2).

:func:`fit_mixed` fits a :func:`statsmodels.formula.api.mixedlm` model by REML and
returns one coefficient with its 95% interval and p value. statsmodels' own
(:meth:`MixedLMResults.conf_int`, ``pvalues``) are normal (z) ones, too narrow with a
few participants (with 6, the t interval is about 30% wider); here they use Student's t: the
coefficient ± ``t.ppf(0.975, df)`` times its standard error (``bse_fe``) and the
two-sided p value of ``coefficient / se`` under t with ``df`` degrees of freedom
(:mod:`scipy.stats`). ``df`` is the number of participants less one by default, the
paired t's: conservative, as statsmodels has no Satterthwaite or Kenward-Roger degrees
of freedom. It never raises: a fit that fails, does not converge, or whose interval is
not finite (a singular Hessian) is undefined and says why, and every warning statsmodels
gives is kept as one line.

Optimisers are tried in turn (:data:`FIT_METHODS`): statsmodels' own sequence (bfgs,
then lbfgs, then cg), then lbfgs, then Powell's derivative-free method, which copes with
a likelihood that is flat towards a zero random-intercept variance. The first fit that
converges with a finite interval is kept. A fit on the boundary (the participants'
intercepts do not vary, "The MLE may be on the boundary of the parameter space") is
kept, with its warning: its fixed effects are then those of ordinary least squares,
still valid; only the random-intercept variance is at its bound.

:func:`contrast_model` and :func:`order_model` are the two models of ``driverloop
analyze``. A contrast's ``mpg ~ C(condition, Treatment(reference=B)) + position`` is
fitted on the runs behind its pairs only: the analyzable runs of A and B of a
participant on lights (scenario, seed) on which they have analyzable runs of both, so
never a run the pairing refuses (one on other lights, or without lights recorded). The
block-position effect ``mpg ~ C(condition) + position`` is not a paired comparison and
is fitted on every analyzable run. Each gets ``+ C(lights)`` when its runs span several
lights, and t degrees of freedom of its participants less one.
"""

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from study.statistics import LEVEL

FIT_METHODS = (None, "lbfgs", "powell")
"""The optimisers tried in turn; ``None`` is statsmodels' default sequence."""
COLLINEAR = "the fixed effects are collinear (rank-deficient design)"
"""Why a fit is undefined when its design matrix is rank deficient."""


@dataclass(frozen=True)
class MixedFit:
    """One coefficient of a mixed model.

    Parameters
    ----------
    estimate, low, high : float
        The coefficient and its t interval (estimate ± ``t.ppf(0.975, df)`` times its
        standard error); NaN when undefined.
    p_value : float
        The two-sided p value of its t statistic with ``df`` degrees of freedom; NaN when
        undefined.
    note : str
        Why it is undefined, or which optimiser gave it if not the first; empty otherwise.
    warnings : tuple of str
        What statsmodels warned of, one line each (``Category: message``), deduplicated.
    formula : str
        The fixed effects as fitted (or tried); empty when no model was built.
    df : float
        The t distribution's degrees of freedom; NaN when no model was fitted.
    rank_deficient : bool
        Whether it is undefined because the fixed effects are collinear (the design
        matrix is rank deficient), as :func:`fit_mixed` found.
    """

    estimate: float
    low: float
    high: float
    p_value: float
    note: str = ""
    warnings: tuple[str, ...] = ()
    formula: str = ""
    df: float = np.nan
    rank_deficient: bool = False

    @property
    def has_value(self) -> bool:
        return bool(np.isfinite(self.estimate))


def undefined_fit(note: str, caught: tuple[str, ...] = (), formula: str = "") -> MixedFit:
    """A :class:`MixedFit` without a value, saying why (and the formula tried, if any)."""
    return MixedFit(np.nan, np.nan, np.nan, np.nan, note, caught, formula)


def t_interval(estimate: float, se: float, df: float, level: float = LEVEL) -> tuple[float, float, float]:
    """``(low, high, p)``: ``estimate`` ± ``t.ppf((1 + level) / 2, df) * se`` and the
    two-sided p value of ``estimate / se`` under Student's t with ``df`` degrees of freedom."""
    with np.errstate(all="ignore"):
        half = float(stats.t.ppf((1 + level) / 2, df)) * se
        p = float(2 * stats.t.sf(abs(estimate / se), df)) if se > 0 else np.nan
    return estimate - half, estimate + half, p


def _one_line(caught) -> list[str]:
    return [f"{w.category.__name__}: {' '.join(str(w.message).split())}" for w in caught]


def _method_name(method) -> str:
    return "bfgs/lbfgs/cg" if method is None else method


def fit_mixed(data: pd.DataFrame, formula: str, coefficient: str, groups: str = "participant",
              df: float | None = None) -> MixedFit:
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
    df : float, optional
        The degrees of freedom of the t interval and p value; by default the number of
        levels of ``groups`` less one (the paired t's, with one difference per participant).

    Returns
    -------
    MixedFit
        Undefined (with the reason) when the design is rank deficient, when no optimiser of
        :data:`FIT_METHODS` converges, when ``df`` is below 1, or when the interval is not
        finite; ``rank_deficient`` is set in the first case.
    """
    import statsmodels.formula.api as smf  # here, not at import: statsmodels is slow to load (~150 ms)

    try:
        model = smf.mixedlm(formula, data, groups=data[groups])
    except Exception as error:  # a formula that cannot be built on these data: say so, never crash
        return undefined_fit(f"the model cannot be built ({type(error).__name__}: {error})")
    if np.linalg.matrix_rank(model.exog) < model.exog.shape[1]:
        return MixedFit(np.nan, np.nan, np.nan, np.nan, COLLINEAR, formula=formula, rank_deficient=True)
    if coefficient not in model.exog_names:
        return undefined_fit(f"no coefficient {coefficient} in the model", formula=formula)
    df = float(data[groups].nunique() - 1 if df is None else df)
    if not df >= 1:
        return undefined_fit(f"no t interval with {df:g} degrees of freedom", formula=formula)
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
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)  # a singular covariance: its NaN is caught below
            estimate, se = float(fit.fe_params[coefficient]), float(fit.bse_fe[coefficient])
        low, high, p = t_interval(estimate, se, df)
        if not np.all(np.isfinite([estimate, low, high])):
            failures.append((method, "gave no finite interval (singular fit)"))
            continue
        note = "; ".join([_failure_text(failures), f"fitted with {_method_name(method)}"]) if failures else ""
        return MixedFit(estimate, low, high, p, note, tuple(dict.fromkeys(caught_all)), formula, df)
    return undefined_fit(_failure_text(failures), tuple(dict.fromkeys(caught_all)), formula)


def _failure_text(failures: list[tuple]) -> str:
    """``optimiser: why`` for each failed fit, or one ``why`` when all failed alike."""
    reasons = [why for _, why in failures]
    if len(failures) > 1 and len(set(reasons)) == 1:
        return f"every optimiser ({', '.join(_method_name(m) for m, _ in failures)}) {reasons[0]}"
    return "; ".join(f"{_method_name(m)} {why}" for m, why in failures)


def _condition_formula(a: str, b: str, with_position: bool, with_lights: bool) -> str:
    return (f"mpg ~ C(condition, Treatment(reference={b!r}))" + (" + position" if with_position else "")
            + (" + C(lights)" if with_lights else ""))


def paired_model_runs(runs: pd.DataFrame, a: str, b: str) -> pd.DataFrame:
    """The runs behind the pairs of ``a``-``b``: analyzable runs of ``a`` and ``b`` with a
    position and lights, of a participant who has analyzable runs of both on those lights."""
    of_both = runs[runs["condition"].isin((a, b)) & runs["analyzable"] & np.isfinite(runs["position"])
                   & (runs["lights"] != "")]
    kinds = of_both.groupby(["participant", "lights"])["condition"].transform("nunique")
    return of_both[kinds == 2]


def contrast_model(runs: pd.DataFrame, a: str, b: str) -> tuple[MixedFit, int, int]:
    """``mpg ~ C(condition, Treatment(reference=b)) + position [+ C(lights)]``, random
    intercept per participant, on the runs behind the pairs (:func:`paired_model_runs`).

    Parameters
    ----------
    runs : pandas.DataFrame
        Experimental runs with the columns ``analyzable`` (bool) and ``lights`` (text
        naming scenario and seed, empty when not recorded) beside the runs table's.
    a, b : str
        The conditions: the estimate is ``a``'s coefficient, ``a`` - ``b`` in mpg.

    Returns
    -------
    fit : MixedFit
        Undefined with fewer than 2 participants with pairs. ``C(lights)`` is added when
        the pairs span several lights; position is left out (and ``note`` says so) when it
        cannot be told from condition. Its t interval has n_participants - 1 degrees of
        freedom.
    n_participants : int
        The participants fitted (those with pairs).
    n_unused : int
        The experimental runs of ``a`` and ``b`` not fitted (not analyzable, without
        lights or a position, or without a partner of the other condition on their lights).
    """
    data = paired_model_runs(runs, a, b)
    unused = int(runs["condition"].isin((a, b)).sum()) - len(data)
    both = int(data["participant"].nunique())
    if both < 2:
        return undefined_fit(f"fewer than 2 participants with analyzable runs of both {a} and {b} "
                             "on the same lights"), both, unused
    notes, with_lights = [], data["lights"].nunique() > 1
    if with_lights:
        notes.append(f"C(lights) added: the pairs span {data['lights'].nunique()} lights")
    coefficient = f"C(condition, Treatment(reference={b!r}))[T.{a}]"
    fit = fit_mixed(data, _condition_formula(a, b, True, with_lights), coefficient, df=both - 1)
    if fit.rank_deficient:  # position cannot be told from condition (a fixed order): refit without it
        fit = fit_mixed(data, _condition_formula(a, b, False, with_lights), coefficient, df=both - 1)
        # the lights explain everything: not expected, as every participant's lights have runs of both conditions
        if fit.rank_deficient:
            reason = f"{a} - {b} cannot be told from a difference of lights" if with_lights else COLLINEAR
            return undefined_fit("; ".join(notes + [reason]), formula=fit.formula), both, unused
        notes.append("fitted without position, which cannot be told from condition here "
                     "(the estimate includes any order effect)")
    note = "; ".join(notes + ([fit.note] if fit.note else []))
    return MixedFit(fit.estimate, fit.low, fit.high, fit.p_value, note, fit.warnings, fit.formula, fit.df), \
        both, unused


def order_model(runs: pd.DataFrame) -> tuple[MixedFit, int]:
    """The position coefficient of ``mpg ~ C(condition) + position [+ C(lights)]`` with a
    random intercept per participant, on every analyzable run with a position (mpg per
    block position; ``runs`` as for :func:`contrast_model`), and the participants fitted.
    Not a paired comparison: every condition and every participant's runs enter; the t
    interval has participants - 1 degrees of freedom."""
    data = runs[runs["analyzable"] & np.isfinite(runs["position"])]
    n = int(data["participant"].nunique())
    if n < 2:
        return undefined_fit("fewer than 2 participants with analyzable runs"), n
    with_lights = data["lights"].nunique() > 1
    fit = fit_mixed(data, "mpg ~ C(condition) + position" + (" + C(lights)" if with_lights else ""), "position",
                    df=n - 1)
    if fit.rank_deficient:
        fit = undefined_fit("position cannot be told from condition (a fixed order?)", fit.warnings, fit.formula)
    if with_lights:
        fit = MixedFit(fit.estimate, fit.low, fit.high, fit.p_value,
                       "; ".join(filter(None, [f"C(lights) added: the runs span {data['lights'].nunique()} lights",
                                               fit.note])), fit.warnings, fit.formula, fit.df)
    return fit, n
