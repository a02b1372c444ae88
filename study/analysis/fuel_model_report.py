"""The report's section on whether a contrast holds under every fuel model (docs/design.md §3.10).

Every sentence is computed from the contrasts' paired-t rows under each fuel model
(``contrasts`` for Eq. 2, ``model_contrasts`` for SUMO's HBEFA4 and PHEMlight5), with each
model's minimal detectable effect, and from the pairs' differences in distance and time
driven (the like-with-like check of ``note``).
"""

import pandas as pd

from study.analysis.checks import estimate_of, interval, plain, signed
from study.analysis.power import POWER
from study.analysis.results import StudyAnalysis
from study.statistics import verdict

WORDS = {"higher": "above 0", "lower": "below 0", "not significant": "includes 0",
         "equal on every seed": "is 0 for every participant"}


def _paired_t(frame: pd.DataFrame, contrast: str) -> list:
    """The contrast's paired-t row under each fuel model of ``frame``."""
    rows = frame[(frame["contrast"] == contrast) & (frame["method"] == "paired-t")]
    return [row for _, row in rows.iterrows()]


def model_lines(analysis: StudyAnalysis) -> list[str]:
    """One bullet per contrast: its paired-t estimate and interval under each fuel model, with
    each model's MDE, whether it holds under every model, and any unequal driving."""
    frames = [analysis.contrasts] + ([analysis.model_contrasts] if len(analysis.model_contrasts) else [])
    lines = []
    for contrast in dict.fromkeys(analysis.contrasts["contrast"]):
        parts, verdicts, unequal = [], [], ""
        for row in (r for frame in frames for r in _paired_t(frame, contrast)):
            e = estimate_of(row)
            said = verdict(e)
            verdicts.append(said)
            mde = row.get("mde_mpg_80")
            power = f", {POWER:.0%}-power MDE {plain(mde)}" if pd.notna(mde) else ""
            body = f"{signed(e.value)} mpg {interval(e)}" if e.has_interval else said
            parts.append(f"{row.get('fuel_model', 'eq2')} {body} ({WORDS.get(said, said)}{power})")
            note = row.get("note")
            if not unequal and isinstance(note, str) and "unequal driving" in note:
                unequal = note[note.index("unequal driving"):]
        if not parts:
            continue
        every = ("holds above 0 under every model" if all(v == "higher" for v in verdicts)
                 else "lies below 0 under every model" if all(v == "lower" for v in verdicts)
                 else "does not hold under every model")
        line = f"- {contrast} (paired t, 95%): " + "; ".join(parts) + f". It {every}."
        if unequal:
            line += f" The pairs compare {unequal.removeprefix('unequal driving: ')}, so their mpg compare unequal driving."
        lines.append(line)
    return lines or ["- No contrast was computed."]
