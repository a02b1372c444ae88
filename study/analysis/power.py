"""What a study's paired contrasts could detect, and how many participants they would need.

For each contrast A-B the participants' differences (docs/design.md §12.2) have a size
``n`` and a standard deviation ``sd``. With a two-sided paired t test at ``alpha = 1 -
LEVEL`` and a power of :data:`POWER`:

* ``mde_mpg_80``, the minimal detectable effect: the difference in mpg that ``n``
  participants detect with that power (statsmodels' ``TTestPower`` solves Cohen's
  ``d``; the effect is ``d * sd``);
* ``n_needed_80``: the participants the observed mean difference would need for that
  power (``d = |mean| / sd``), rounded up;
* ``n_needed_80_at_effect``: the same for an effect the researcher names
  (``driverloop analyze --power-effect MPG``).

Each is NaN where it is undefined: fewer than 2 participants, a zero or undefined spread,
a zero effect, or more participants than :data:`MAX_PARTICIPANTS`.
"""

import math
import warnings

import numpy as np
import pandas as pd

from study.statistics import LEVEL

POWER = 0.8
ALPHA = 1.0 - LEVEL
MAX_PARTICIPANTS = 100_000
"""Beyond this many participants an effect counts as undetectable (NaN)."""
POWER_COLUMNS = ("mde_mpg_80", "n_needed_80")
AT_EFFECT_COLUMN = "n_needed_80_at_effect"


def minimal_detectable_effect(sd_mpg: float, n: int) -> float:
    """The mpg difference ``n`` participants detect with :data:`POWER` (two-sided paired t)."""
    if n < 2 or not np.isfinite(sd_mpg) or sd_mpg <= 0:
        return math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = _t_test_power().solve_power(effect_size=None, nobs=n, alpha=ALPHA, power=POWER, alternative="two-sided")
    return float(d) * sd_mpg


def participants_needed(effect_mpg: float, sd_mpg: float) -> float:
    """The fewest participants that detect ``effect_mpg`` with :data:`POWER` (two-sided paired t)."""
    if not (np.isfinite(effect_mpg) and np.isfinite(sd_mpg)) or effect_mpg == 0 or sd_mpg <= 0:
        return math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            n = _t_test_power().solve_power(effect_size=abs(effect_mpg) / sd_mpg, nobs=None, alpha=ALPHA, power=POWER,
                                         alternative="two-sided")
        except (ValueError, RuntimeError):
            return math.nan
    n = float(np.ravel(n)[0])
    return float(max(2, math.ceil(n - 1e-9))) if np.isfinite(n) and n <= MAX_PARTICIPANTS else math.nan


def with_power(contrasts: pd.DataFrame, differences: pd.DataFrame, effect_mpg: float | None = None) -> pd.DataFrame:
    """``contrasts`` with the power columns, the same on every row of a contrast.

    Parameters
    ----------
    contrasts : pandas.DataFrame
        One row per contrast and method (``contrast`` names it).
    differences : pandas.DataFrame
        The participants' differences (``contrast``, ``difference_mpg``).
    effect_mpg : float, optional
        An effect to size the study for: adds ``n_needed_80_at_effect``.
    """
    out = contrasts.copy()
    columns = [*POWER_COLUMNS, *([AT_EFFECT_COLUMN] if effect_mpg is not None else [])]
    for column in columns:
        out[column] = math.nan
    for contrast, of in differences.groupby("contrast", sort=False):
        d = of["difference_mpg"].to_numpy(dtype=float)
        d = d[np.isfinite(d)]
        sd = float(np.std(d, ddof=1)) if d.size >= 2 else math.nan
        rows = out["contrast"] == contrast
        out.loc[rows, "mde_mpg_80"] = minimal_detectable_effect(sd, d.size)
        out.loc[rows, "n_needed_80"] = participants_needed(float(np.mean(d)) if d.size else math.nan, sd)
        if effect_mpg is not None:
            out.loc[rows, AT_EFFECT_COLUMN] = participants_needed(effect_mpg, sd)
    return out


def _t_test_power():
    """statsmodels' power of a one-sample (paired) t test, imported where it is used, as the
    mixed model is: importing the analysis stays light (docs/design.md §12.2)."""
    from statsmodels.stats.power import TTestPower

    return TTestPower()
