"""The population benchmark: synthetic HUD participants through the default protocol (docs/design.md §11.6).

Run: python bench/session.py population [--participants 12] [--duration S] [--jobs 2]
         [--kinds keyboard,pedal] [--keyboard-modes ramp,lever] [--keyboard-readings band,literal]
         [--advice legacy,followable,planned] [--json FILE]

Every participant P01..PN of each kind (and, for the keyboard, each keyboard mode and
reading, docs/design.md §11.1) drives the whole protocol headless once per advice
(``driverloop session --synthetic KIND --keyboard-mode MODE [--keyboard-reading READING]
--advice ADVICE``), and the ``perfect`` follower (P01) drives it once
per advice as the reference. All experimental blocks of the default protocol share seed 1,
so every participant and the reference meet the same lights in every condition; the
participants' parameters are drawn from their number, so a rerun prints the same table.
Sessions run ``--jobs`` at a time as ``driverloop`` subprocesses (each spawns its own
planner process), each into its own temporary folder.

Per (kind, keyboard mode, advice) the table gives per condition the mean mpg, the mpg as
a share of the perfect follower's in the same condition, the rms tracking error (of the
control), the rms speed error against the drawn marker (RMSSE) and the share of steps
inside the drawn band, the share of saturated steps, red-light violations, collisions,
cap bindings and late solves (sums over participants), then the paired personalised -
passive mpg difference with its t interval
(:func:`study.statistics.paired_difference`) and its BCa bootstrap interval, and the
identified response model against the participants' drawn parameters. With the legacy
advice among those run, each other advice's passive mpg is compared with legacy's.
"""

import json
import math
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from study.lab.inputs import KEYBOARD_MODES  # noqa: F401  (the bench scripts read it from here)
from study.lab.participants import DEFAULT_KEYBOARD_READING, KEYBOARD_READINGS  # noqa: F401  (likewise)
from study.recording.bids import SIDECAR, find_runs
from study.statistics import BOOTSTRAP_METHOD, Estimate, bootstrap_paired_difference, paired_difference

KINDS = ("keyboard", "pedal")
ADVICES = ("legacy", "followable", "planned")
CONDITIONS = ("passive", "personalised", "paper-smpc")
REFERENCE_KIND, REFERENCE_PARTICIPANT = "perfect", "P01"
RESPONSE_KEYS = ("delay_s", "lag_s", "gain")
"""The response model's parameters (docs/design.md §11.3) compared with the drawn ones."""
ENV = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "MPLBACKEND": "Agg"}


@dataclass(frozen=True)
class Cell:
    """One table: a kind of participant, its keyboard mode (None for pedals), an advice (None:
    the CLI's) and a keyboard participant's reading (None: the default, band)."""

    kind: str
    keyboard_mode: str | None = None
    advice: str | None = None
    reading: str | None = None

    @property
    def label(self) -> str:
        return "-".join(str(x) for x in (self.kind, self.keyboard_mode, self.reading, self.advice) if x) \
            .replace(":", "_")

    @property
    def who(self) -> str:
        """The participants, with their keyboard mode and any reading other than the default."""
        details = [x for x in (self.keyboard_mode, self.reading and f"{self.reading} reading") if x]
        return self.kind + (f" ({', '.join(details)})" if details else "")

    @property
    def title(self) -> str:
        return f"{self.who}, {self.advice or 'default'} advice"

    def under(self, advice: str | None) -> "Cell":
        """The same participants under another advice."""
        return Cell(self.kind, self.keyboard_mode, advice, self.reading)


@dataclass(frozen=True)
class Session:
    """One headless session of one participant."""

    cell: Cell
    participant: str

    def argv(self, out: Path, protocol: str, duration_s: float | None) -> list[str]:
        """The ``driverloop session`` command line of this session."""
        c = self.cell
        return [sys.executable, "-m", "study.cli", "session", "--participant", self.participant, "--headless",
                "--synthetic", c.kind, *(("--keyboard-mode", c.keyboard_mode) if c.keyboard_mode else ()),
                *(("--keyboard-reading", c.reading) if c.reading else ()),
                *(("--advice", c.advice) if c.advice else ()), "--protocol", protocol,
                *(("--duration", f"{duration_s:g}") if duration_s is not None else ()), "--out", str(out)]


def participants(n: int) -> list[str]:
    """P01..PN: numbered so that the protocol's Latin square assigns their groups in turn."""
    return [f"P{i:02d}" for i in range(1, n + 1)]


def cells(kinds, keyboard_modes, advices, readings=(DEFAULT_KEYBOARD_READING,)) -> list[Cell]:
    """Every (kind, keyboard mode, reading, advice) to tabulate; pedals have no keyboard mode or reading."""
    keyboards = [(mode, None if reading == DEFAULT_KEYBOARD_READING else reading)
                 for mode in keyboard_modes for reading in readings]
    return [Cell(kind, mode, advice, reading) for kind in kinds
            for mode, reading in (keyboards if kind == "keyboard" else [(None, None)]) for advice in advices]


# -- running --------------------------------------------------------------------------
def run_sessions(sessions: list[Session], root: Path, protocol: str, duration_s: float | None,
                 jobs: int) -> dict[Session, list[dict]]:
    """Run the sessions, ``jobs`` at a time, each into ``root/<cell>/``; their block records.

    Each finished session is reported on stderr. Raises RuntimeError naming the session and
    the end of its stderr if one fails (the sessions not yet started are cancelled).
    """
    def one(session: Session) -> list[dict]:
        out, started = root / session.cell.label, time.perf_counter()
        done = subprocess.run(session.argv(out, protocol, duration_s), capture_output=True, text=True, env=ENV)
        if done.returncode != 0:
            raise RuntimeError(f"{session.cell.label} {session.participant}: exit {done.returncode}\n"
                               + "\n".join(done.stderr.strip().splitlines()[-8:]))
        print(f"  {session.cell.label} {session.participant}: {time.perf_counter() - started:.0f} s",
              file=sys.stderr, flush=True)
        return block_records(out / f"sub-{session.participant}")

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {pool.submit(one, s): s for s in sessions}
        try:
            results = {futures[f]: f.result() for f in as_completed(futures)}
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    return {s: results[s] for s in sessions}


def block_records(folder: Path) -> list[dict]:
    """One record per run of a participant's session, in run order; the first is the practice block.

    A record holds the sidecar's numbers (``mpg``, ``rms_error_mps2``, ``red_violations``,
    ``collisions``, ``late_solves``, ``cap_bindings``), ``saturated_share`` (the sidecar's,
    else the share of the ``_beh.tsv``'s ``saturated`` steps, else NaN), ``roughness_mps2``
    (mean |u(k) - u(k-1)| of the advised control), ``rmsse_mps`` (the rms of the speed
    against the drawn marker over the advised steps), ``in_band_share`` (the share of
    those steps with the speed inside the drawn band; NaN without a band, as for the
    legacy advice), ``personal_share`` (the share of advised steps the participant's own
    model planned, the step log's ``driver_model``), the sidecar's ``fuel_count``
    (docs/design.md §11.9) and ``response_model`` and the drawn ``params`` of the
    participant (``input.params``), each None when absent.
    """
    runs = sorted((r for r in find_runs(Path(folder)) if r.name is not None and r.has(SIDECAR)),
                  key=lambda r: r.name.run)
    records = []
    for index, run in enumerate(runs):
        sidecar = json.loads(run.sidecar.read_text())
        beh = pd.read_csv(run.step_log, sep="\t", na_values="n/a")
        advised = beh["advised_control_mps2"].to_numpy(dtype=float)
        steps = np.abs(np.diff(advised))
        speed_error, inside = _marker_tracking(beh)
        saturated = sidecar.get("saturated_share")
        if saturated is None and "saturated" in beh:
            flags = beh["saturated"].dropna().to_numpy(dtype=float)
            saturated = float(flags.mean()) if flags.size else None
        records.append({
            "run": sidecar["run"], "block": sidecar["block"], "condition": sidecar["condition"],
            "practice": index == 0, "mpg": _number(sidecar.get("mpg")),
            "rms_error_mps2": _number(sidecar.get("rms_error_mps2")), "saturated_share": _number(saturated),
            "red_violations": int(sidecar.get("red_violations", 0)), "collisions": int(sidecar.get("collisions", 0)),
            "late_solves": int(sidecar.get("late_solves", 0)), "cap_bindings": int(sidecar.get("cap_bindings", 0)),
            "roughness_mps2": float(np.nanmean(steps)) if np.isfinite(steps).any() else math.nan,
            "rmsse_mps": float(np.sqrt(np.mean(speed_error ** 2))) if speed_error.size else math.nan,
            "in_band_share": float(inside.mean()) if inside.size else math.nan,
            "personal_share": _personal_share(beh), "fuel_count": sidecar.get("fuel_count"),
            "response_model": sidecar.get("response_model"), "params": sidecar.get("input", {}).get("params")})
    return records


def _personal_share(beh: pd.DataFrame) -> float:
    """The share of the advised steps that the participant's own model planned (NaN without the column)."""
    models = beh["driver_model"].dropna() if "driver_model" in beh else pd.Series(dtype=object)
    return float((models == "personal").mean()) if models.size else math.nan


def _marker_tracking(beh: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """The speed's error against the drawn marker over the advised steps, and whether each step with a
    band drawn had the speed inside it (both empty where the step log has no such columns)."""
    columns = {"speed_mps", "advised_speed_mps", "advised_band_low_mps", "advised_band_high_mps"}
    if not columns <= set(beh.columns):
        return np.zeros(0), np.zeros(0, dtype=bool)
    shown = beh.dropna(subset=["advised_speed_mps"])
    banded = shown.dropna(subset=["advised_band_low_mps", "advised_band_high_mps"])
    inside = (banded["advised_band_low_mps"] <= banded["speed_mps"]) & \
        (banded["speed_mps"] <= banded["advised_band_high_mps"])
    return (shown["speed_mps"] - shown["advised_speed_mps"]).to_numpy(dtype=float), inside.to_numpy(dtype=bool)


def _number(value) -> float:
    return math.nan if value is None else float(value)


# -- the table's arithmetic ----------------------------------------------------------
def by_condition(records: list[dict]) -> dict[str, dict]:
    """A participant's experimental blocks (the practice block left out) by condition."""
    return {r["condition"]: r for r in records if not r["practice"]}


def summarise(group: dict[str, list[dict]], reference: list[dict]) -> dict:
    """The table of one cell from its participants' block records and the perfect follower's.

    Parameters
    ----------
    group : dict
        Participant id -> :func:`block_records` of their session.
    reference : list of dict
        The perfect follower's block records (same protocol, same advice).

    Returns
    -------
    dict
        ``conditions``: per condition the mean mpg, ``share_of_perfect`` (mean mpg over
        the reference's mpg in that condition), the mean rms error and saturated share, the
        summed violations, collisions and late solves, and n; ``personalised_minus_passive``:
        the paired mpg differences' ``t`` and ``bca`` estimates; ``response``: identified
        against drawn parameters.
    """
    blocks = {p: by_condition(r) for p, r in sorted(group.items())}
    ref = by_condition(reference)
    conditions = {}
    for c in CONDITIONS:
        rows = [b[c] for b in blocks.values() if c in b]
        mean = lambda key: float(np.mean([r[key] for r in rows])) if rows else math.nan
        total = lambda key: int(sum(r[key] for r in rows))
        ref_mpg = ref[c]["mpg"] if c in ref else math.nan
        conditions[c] = {"mpg": mean("mpg"), "reference_mpg": ref_mpg, "share_of_perfect": mean("mpg") / ref_mpg,
                         "rms_error_mps2": mean("rms_error_mps2"), "saturated_share": mean("saturated_share"),
                         "red_violations": total("red_violations"), "collisions": total("collisions"),
                         "late_solves": total("late_solves"), "roughness_mps2": mean("roughness_mps2"),
                         "rmsse_mps": mean("rmsse_mps"), "in_band_share": mean("in_band_share"),
                         "cap_bindings": total("cap_bindings"), "n": len(rows)}
    paired = [b for b in blocks.values() if "personalised" in b and "passive" in b]
    personal = [b["personalised"]["mpg"] for b in paired]
    passive = [b["passive"]["mpg"] for b in paired]
    difference = {"t": asdict(paired_difference(personal, passive)), "bca": asdict(bootstrap_paired_difference(personal,
                                                                                                          passive))}
    return {"participants": list(blocks), "conditions": conditions, "personalised_minus_passive": difference,
            "response": response_comparison(group),
            "fuel_count": fuel_count_summary([b["personalised"] for b in blocks.values() if "personalised" in b])}


def fuel_count_summary(blocks: list[dict]) -> dict | None:
    """The gate's fuel counts over personalised blocks: how many were counted and won, how many
    were lost undriven (no usable tracking), the mean predicted mpg under each model over
    those driven, the mean mpg the blocks made, and the mean share of their steps the
    personal model planned (None where no block was counted)."""
    counted = [b for b in blocks if b.get("fuel_count")]
    if not counted:
        return None
    driven = [b for b in counted if b["fuel_count"]["personal_mpg"]]
    mean = lambda values: float(np.mean(values)) if len(values) else math.nan
    return {"counted": len(counted), "won": sum(bool(b["fuel_count"]["passed"]) for b in counted),
            "undriven": len(counted) - len(driven),
            "predicted_personal_mpg": mean([mean(b["fuel_count"]["personal_mpg"]) for b in driven]),
            "predicted_population_mpg": mean([mean(b["fuel_count"]["population_mpg"]) for b in driven]),
            "realised_mpg": mean([b["mpg"] for b in counted]),
            "personal_share": mean([b["personal_share"] for b in counted])}


def response_comparison(group: dict[str, list[dict]]) -> dict:
    """Per response parameter: each participant's identified value (their last run's
    ``response_model``) and, where their ``input.params`` draws the same name, the drawn one.

    The keyboard and pedal participants draw ``delay_s`` (and pedals ``lag_s``); their
    ``gain_per_s`` is a speed-tracking gain, not the response's gain, so it is not compared.
    """
    out = {}
    for key in RESPONSE_KEYS:
        identified, drawn = [], []
        for records in group.values():
            models = [r["response_model"] for r in records if r["response_model"] and key in r["response_model"]]
            params = next((r["params"] for r in records if r["params"]), None) or {}
            if models:
                identified.append(float(models[-1][key]))
                drawn.append(float(params[key]) if key in params else math.nan)
        if identified:
            i, d = np.array(identified), np.array(drawn)
            both = np.isfinite(d)
            out[key] = {"identified": identified, "drawn": drawn,
                        "mean_abs_error": float(np.mean(np.abs(i[both] - d[both]))) if both.any() else math.nan}
    return out


# -- printing ---------------------------------------------------------------------------
def estimate(d: dict, digits: int = 2) -> str:
    return Estimate(**d).format(digits)


def spread(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():.2f} ± {v.std(ddof=1) if v.size > 1 else 0.0:.2f} [{v.min():.2f}, {v.max():.2f}]"


def table_lines(cell: Cell, table: dict, reference_label: str) -> list[str]:
    """The printed table of one cell."""
    n = len(table["participants"])
    lines = [f"== {cell.title}: {n} participant(s) {table['participants'][0]}..{table['participants'][-1]}",
             f"   share = mpg / mpg of {reference_label} in the same condition, on the same lights (seed 1)",
             f"{'condition':<14}{'mpg':>8}{'ref_mpg':>9}{'share':>7}{'rms_mps2':>10}{'rmsse':>7}{'in_band':>8}"
             f"{'saturated':>10}{'red':>5}{'coll':>5}{'capped':>7}{'late':>5}{'n':>4}"]
    for c, r in table["conditions"].items():
        lines.append(f"{c:<14}{r['mpg']:>8.2f}{r['reference_mpg']:>9.2f}{r['share_of_perfect']:>7.3f}"
                     f"{r['rms_error_mps2']:>10.3f}{r['rmsse_mps']:>7.2f}{r['in_band_share']:>8.3f}"
                     f"{r['saturated_share']:>10.3f}{r['red_violations']:>5}{r['collisions']:>5}"
                     f"{r['cap_bindings']:>7}{r['late_solves']:>5}{r['n']:>4}")
    d = table["personalised_minus_passive"]
    lines.append(f"personalised - passive (mpg, paired, n={d['t']['n']}): t 95% {estimate(d['t'])}; "
                 f"{BOOTSTRAP_METHOD} 95% {estimate(d['bca'])}")
    count = table.get("fuel_count")
    if count:
        lines.append(f"fuel count (personalised blocks): won {count['won']} of {count['counted']} "
                     f"({count['undriven']} lost undriven: no usable tracking); predicted "
                     f"{count['predicted_personal_mpg']:.2f} mpg personal vs {count['predicted_population_mpg']:.2f} "
                     f"population, made {count['realised_mpg']:.2f}; the personal model planned "
                     f"{count['personal_share']:.1%} of the steps")
    if cell.advice == "legacy":
        return lines + ["response model: none (the legacy advice plans with u^f = u + omega, docs/design.md §11.3)"]
    for key, r in table["response"].items():
        drawn = np.array(r["drawn"])
        against = (f" vs drawn {spread(drawn[np.isfinite(drawn)])}; mean |identified - drawn| "
                   f"{r['mean_abs_error']:.3f}") if np.isfinite(drawn).any() else " (not drawn)"
        lines.append(f"response {key}: identified {spread(r['identified'])}{against} (n={len(r['identified'])})")
    return lines


def against_legacy_line(cell: Cell, tables: dict[Cell, dict], advices) -> str | None:
    """Each advice's passive mpg against the legacy advice's, in per cent (None without legacy)."""
    if "legacy" not in advices or len(advices) < 2:
        return None
    passive = {a: tables[cell.under(a)]["conditions"]["passive"]["mpg"] for a in advices}
    return (f"-- {cell.who} passive mpg against legacy passive ({passive['legacy']:.2f}): "
            + "; ".join(f"{a} {passive[a]:.2f} ({100 * (passive[a] / passive['legacy'] - 1):+.1f}%)"
                        for a in advices if a != "legacy"))


def comparison_line(cell: Cell, tables: dict[Cell, dict], advices) -> str | None:
    """Share of perfect per condition for each advice of this kind and keyboard mode (None for one advice)."""
    if len(advices) < 2:
        return None
    shares = [[tables[cell.under(a)]["conditions"][c]["share_of_perfect"] for a in advices] for c in CONDITIONS]
    return (f"-- {cell.who} share of perfect, {' vs '.join(advices)} (each against the perfect follower "
            f"under its own advice): " + "; ".join(f"{c} " + " vs ".join(f"{s:.3f}" for s in row)
                                                   for c, row in zip(CONDITIONS, shares)))


def finite_json(value):
    """``value`` with NaN and infinities as None (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


# -- the benchmark ------------------------------------------------------------------
def run_population(n: int, duration_s: float | None, jobs: int, kinds, keyboard_modes, advices, protocol: str,
                   groups: int, root: Path, reference_kind: str = REFERENCE_KIND,
                   readings=(DEFAULT_KEYBOARD_READING,)) -> dict:
    """Run the benchmark into ``root``, print its tables and return every number (for ``--json``).

    ``groups`` is the protocol's number of counterbalancing orders: a participant count
    that is not a multiple of it leaves the orders unbalanced, which the header says.
    """
    ids, table_cells = participants(n), cells(kinds, keyboard_modes, advices, readings)
    references = {a: Session(Cell(reference_kind, None, a), REFERENCE_PARTICIPANT) for a in advices}
    sessions = [Session(c, p) for c in table_cells for p in ids] + list(references.values())
    balance = "balanced" if n % groups == 0 else f"NOT balanced: use a multiple of {groups}"
    blocks = "as in the protocol" if duration_s is None else f"{duration_s:g} s"
    print(f"population benchmark: {n} participant(s) x {len(table_cells)} cell(s) + {len(references)} reference "
          f"session(s), protocol {protocol}, blocks {blocks}, {jobs} job(s); counterbalancing {groups} group(s), "
          f"{balance}", flush=True)
    records = run_sessions(sessions, root, protocol, duration_s, jobs)
    document = {"settings": {"participants": n, "duration_s": duration_s, "jobs": jobs, "kinds": list(kinds),
                             "keyboard_modes": list(keyboard_modes), "keyboard_readings": list(readings),
                             "advices": list(advices), "protocol": protocol,
                             "counterbalancing_groups": groups,
                             "reference": f"{reference_kind} {REFERENCE_PARTICIPANT}"},
                "reference": {}, "tables": [], "comparisons": []}
    for advice, session in references.items():
        ref = by_condition(records[session])
        document["reference"][str(advice)] = {"records": records[session]}
        print(f"reference {reference_kind} {REFERENCE_PARTICIPANT}, {advice or 'default'} advice: "
              + ", ".join(f"{c} {ref[c]['mpg']:.2f} mpg" for c in CONDITIONS if c in ref))
    tables = {}
    for cell in table_cells:
        group = {p: records[Session(cell, p)] for p in ids}
        tables[cell] = summarise(group, records[references[cell.advice]])
        label = f"the {reference_kind} follower ({REFERENCE_PARTICIPANT}, {cell.advice or 'default'} advice)"
        print("\n" + "\n".join(table_lines(cell, tables[cell], label)))
        document["tables"].append({**asdict(cell), **tables[cell], "records": group})
    print()
    for cell in table_cells:
        if cell.advice == advices[0] and (line := comparison_line(cell, tables, advices)):
            print(line)
            shares = {c: {a: tables[cell.under(a)]["conditions"][c]["share_of_perfect"] for a in advices}
                      for c in CONDITIONS}
            document["comparisons"].append({"kind": cell.kind, "keyboard_mode": cell.keyboard_mode,
                                            "reading": cell.reading, "share_of_perfect": shares, "line": line})
        if cell.advice == advices[0] and (line := against_legacy_line(cell, tables, advices)):
            print(line)
            document["comparisons"].append({"kind": cell.kind, "keyboard_mode": cell.keyboard_mode,
                                            "reading": cell.reading, "line": line})
    return document
