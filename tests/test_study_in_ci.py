"""A study in CI: six synthetic participants through the default protocol's advised blocks with
a planted effect, one block lost and one run recovered after a crash, analyzed end to end by
``driverloop analyze`` (docs/design.md §12.5).

The protocol is the default one without its block without advice (:func:`advised_protocol`):
three blocks, whose Williams square has six orders. P01..P06 are pedal participants at the
HUD, one per counterbalancing group of that protocol, each running
``driverloop session`` headless with blocks of :data:`DURATION_S` and their errors
:data:`PLANTED_SCALE` times larger in the ``paper-smpc`` blocks, two sessions at a time, into
one recordings root. The planted condition is ``paper-smpc`` because, for these
participants and blocks, it drives as passive does without the plant (paper-smpc - passive
-0.12 mpg, t interval [-2.84, +2.61]), whereas personalised is already far below passive
(-8.50 mpg, [-20.77, +3.77]): only the plant can make paper-smpc - passive negative. With
it, paper-smpc - passive is -12.69 mpg, t interval [-18.48, -6.91] (``python
bench/lab_study.py --participants 6 --duration 30 [--error-scale paper-smpc=5]``, with the
default protocol's 2 s time gap in the plan; before it, -12.8 [-18.5, -7.1], and -14.0 and
-14.3 mpg for P07..P12 and P13..P18, every interval below 0).
Then P05's personalised run is deleted (a block missing) and P02's personalised run is
turned back into the crashed run it would have been and recovered, and the study is
analyzed. The whole module takes about a minute on an idle 2-core machine.
"""

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sim.files import write_json_atomically
from study.analysis.results import CONTRAST_COLUMNS, CONTRAST_METHODS, MIN_BOOTSTRAP_PARTICIPANTS, MIN_RUN_STEPS
from study.analysis.runs import RUN_COLUMNS
from study.cli import main
from study.lab.protocol import load_protocol
from study.recording.protocol import participant_number

PARTICIPANTS = tuple(f"P{i:02d}" for i in range(1, 7))
DURATION_S = 30
PLANTED, PLANTED_SCALE = "paper-smpc", 5.0
PLANTED_CONTRAST = "paper-smpc-passive"
MISSING = ("P05", "personalised")
"""The participant whose block of this condition is lost (its run's four files deleted)."""
RECOVERED = ("P02", "personalised")
"""The participant whose run of this condition crashed and was closed by ``driverloop recover``."""
OTHER_CONTRAST = "personalised-passive"
RUN_FILES = ("beh.tsv", "frames.tsv", "events.tsv", "beh.json")
DEFAULT_PROTOCOL = Path(__file__).resolve().parents[1] / "data" / "protocols" / "default.toml"
ENV = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "MPLBACKEND": "Agg"}


@dataclass(frozen=True)
class Study:
    root: Path
    out: Path
    document: dict
    stderr: str
    missing_run: int
    recovered_run: int
    protocol: Path

    def table(self, name: str) -> pd.DataFrame:
        return pd.read_csv(self.out / name, sep="\t", na_values="n/a", keep_default_na=False)


def advised_protocol(folder: Path) -> Path:
    """The default protocol without its block of condition ``none``, as a file in ``folder``."""
    text = DEFAULT_PROTOCOL.read_text()
    head, *blocks = text.split("\n[[blocks]]\n")
    kept = [b for b in blocks if 'condition = "none"' not in b]
    assert len(kept) == len(blocks) - 1
    path = folder / "advised.toml"
    path.write_text("\n[[blocks]]\n".join([head.replace('name = "default"', 'name = "advised"'), *kept]))
    return path


def session(participant: str, root: Path, protocol: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "study.cli", "session", "--participant", participant, "--headless",
                           "--synthetic", "pedal", "--duration", str(DURATION_S), "--error-scale",
                           f"{PLANTED}={PLANTED_SCALE:g}", "--protocol", str(protocol), "--out", str(root)],
                          capture_output=True, text=True, env=ENV)


def sidecars(root: Path, participant: str) -> list[dict]:
    return sorted((json.loads(p.read_text()) for p in run_sidecars(root) if p.name.startswith(f"sub-{participant}_")),
                  key=lambda s: s["run"])


def run_of(root: Path, participant: str, condition: str) -> tuple[int, Path]:
    """The run number of a participant's block of ``condition`` and its files' common prefix."""
    (sidecar,) = [p for p in (root / f"sub-{participant}").rglob("*_beh.json")
                  if (s := json.loads(p.read_text()))["condition"] == condition and not s["practice"]]
    return json.loads(sidecar.read_text())["run"], Path(str(sidecar)[: -len("_beh.json")])


def run_sidecars(root: Path) -> list[Path]:
    """Every run's sidecar below the participants' folders (the root's own JSON files are not runs)."""
    return [p for sub in sorted(root.glob("sub-*")) for p in sub.rglob("*_beh.json")]


def crash(prefix: Path) -> None:
    """Turn a closed run back into what a crash in its block leaves: the sidecar the recorder
    wrote when it opened the run (status running and every field before the ``ended`` that
    closing adds, so no results), half a line at the end of each table, and no lock held
    (no process has the run open)."""
    sidecar = Path(f"{prefix}_beh.json")
    closed = json.loads(sidecar.read_text())
    fields = list(closed)
    write_json_atomically(sidecar, {**{k: closed[k] for k in fields[:fields.index("ended")]}, "status": "running"})
    for kind in ("beh", "frames"):
        with open(f"{prefix}_{kind}.tsv", "a", encoding="utf-8") as table:
            table.write("29.5\tpersonal")  # the line being written when the process died


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Study:
    root, out = tmp_path_factory.mktemp("lab"), tmp_path_factory.mktemp("analysis") / "out"
    protocol = advised_protocol(tmp_path_factory.mktemp("protocol"))
    with ThreadPoolExecutor(max_workers=2) as pool:
        done = dict(zip(PARTICIPANTS, pool.map(lambda p: session(p, root, protocol), PARTICIPANTS)))
    for participant, result in done.items():
        assert result.returncode == 0, f"{participant}: {result.stderr}"
    missing_run, prefix = run_of(root, *MISSING)
    for name in RUN_FILES:
        Path(f"{prefix}_{name}").unlink()
    recovered_run, prefix = run_of(root, *RECOVERED)
    crash(prefix)
    assert main(["recover", str(root / f"sub-{RECOVERED[0]}")]) == 0
    analyzed = subprocess.run([sys.executable, "-m", "study.cli", "analyze", str(root), "--out", str(out), "--json"],
                              capture_output=True, text=True, env=ENV)
    assert analyzed.returncode == 0, analyzed.stderr
    return Study(root, out, json.loads(analyzed.stdout), analyzed.stderr, missing_run, recovered_run, protocol)


def test_each_participant_drives_the_protocol_in_their_own_counterbalanced_order_with_the_plant(study):
    protocol = load_protocol(str(study.protocol))
    groups = set()
    for participant in PARTICIPANTS:
        group, order = protocol.order_for(participant_number(participant))
        groups.add(group)
        runs = sidecars(study.root, participant)
        driven = [s["block"] for s in runs]
        expected = ["practice"] + [b.name for b in order]
        if participant == MISSING[0]:
            expected.remove(next(b.name for b in order if b.condition == MISSING[1]))
        assert driven == expected and all(s["group"] == group for s in runs)
        for s in runs:
            assert s.get("error_scale", 1.0) == (PLANTED_SCALE if s["condition"] == PLANTED and not s["practice"]
                                                 else 1.0)
    assert len(groups) == protocol.groups() == 6  # one participant per order: balanced


def test_the_root_is_a_bids_dataset_listing_every_participant_and_their_group(study):
    description = json.loads((study.root / "dataset_description.json").read_text())
    assert description["DatasetType"] == "raw" and "BIDSVersion" in description
    listed = pd.read_csv(study.root / "participants.tsv", sep="\t", dtype=str)
    protocol = load_protocol(str(study.protocol))
    assert sorted(listed["participant_id"]) == [f"sub-{p}" for p in PARTICIPANTS]
    for row in listed.itertuples():
        assert int(row.group) == protocol.order_for(participant_number(row.participant_id[4:]))[0]
    assert not [w for w in study.document["warnings"] if "missing" in w]  # analyze finds the dataset files
    assert "Traceback" not in study.stderr


def test_runs_tsv_holds_one_row_per_run_file_left(study):
    runs = study.table("runs.tsv")
    assert tuple(runs.columns[:len(RUN_COLUMNS)]) == RUN_COLUMNS
    on_disk = sorted((p.name.split("_")[0][4:], int(p.name.split("_run-")[1].split("_")[0]))
                     for p in run_sidecars(study.root))
    assert sorted(zip(runs["participant"], runs["run"])) == on_disk and len(on_disk) == 6 * 4 - 1
    assert (MISSING[0], study.missing_run) not in on_disk
    assert runs["status"].value_counts().to_dict() == {"complete": 22, "aborted": 1}


def test_the_participant_missing_a_block_is_excluded_from_that_contrast_and_in_none_of_its_pairs(study):
    pairs, exclusions = study.table("pairs.tsv"), study.table("exclusions.tsv")
    contrast = f"{MISSING[1]}-passive"
    theirs = exclusions[(exclusions["contrast"] == contrast) & (exclusions["participant"] == MISSING[0])]
    assert not theirs.empty and theirs["reason"].str.startswith("missing block").all()
    assert MISSING[0] not in set(pairs.loc[pairs["contrast"] == contrast, "participant"])
    assert MISSING[0] in set(pairs.loc[pairs["contrast"] == PLANTED_CONTRAST, "participant"])  # only that contrast


def test_the_recovered_run_is_reported_aborted_and_recovered_and_left_out_of_the_pairing(study):
    runs, pairs, exclusions = study.table("runs.tsv"), study.table("pairs.tsv"), study.table("exclusions.tsv")
    participant, condition = RECOVERED
    row = runs[(runs["participant"] == participant) & (runs["run"] == study.recovered_run)].iloc[0]
    assert row["status"] == "aborted" and bool(row["recovered"]) and row["condition"] == condition
    excluded = exclusions[(exclusions["participant"] == participant) & (exclusions["run"] == study.recovered_run)]
    assert set(excluded["contrast"]) == {f"{condition}-passive"} and set(excluded["reason"]) == {"recovered"}
    assert participant not in set(pairs.loc[pairs["contrast"] == f"{condition}-passive", "participant"])
    assert study.document["counts"]["recovered"] == 1 and study.document["counts"]["aborted"] == 1


def test_contrasts_tsv_has_the_contract_columns_first_and_three_methods_per_contrast_and_fuel_model(study):
    contrasts = study.table("contrasts.tsv")
    assert tuple(contrasts.columns[:len(CONTRAST_COLUMNS)]) == CONTRAST_COLUMNS
    for contrast in (OTHER_CONTRAST, PLANTED_CONTRAST):
        for model in ("eq2", "hbefa4", "phemlight5"):
            rows = contrasts[(contrasts["contrast"] == contrast) & (contrasts["fuel_model"] == model)]
            assert sorted(rows["method"]) == sorted(CONTRAST_METHODS)
    counted = contrasts[contrasts["fuel_model"] == "eq2"].set_index(["contrast", "method"])["n_participants"]
    assert counted[(PLANTED_CONTRAST, "paired-t")] == 6 and counted[(OTHER_CONTRAST, "paired-t")] == 4
    eq2 = contrasts[contrasts["fuel_model"] == "eq2"]
    assert [row["contrast"] for row in study.document["contrasts"]] == list(eq2["contrast"])


def test_the_planted_effect_comes_out_negative_in_every_method_without_a_bootstrap_interval_for_six(study):
    contrasts = study.table("contrasts.tsv")
    contrasts = contrasts[contrasts["fuel_model"] == "eq2"].set_index(["contrast", "method"])
    runs = study.table("runs.tsv")
    experimental = runs[~runs["practice"].astype(bool)].pivot(index="participant", columns="condition", values="mpg")
    paired = stats.ttest_rel(experimental[PLANTED], experimental["passive"])  # every participant has both
    t_row = contrasts.loc[(PLANTED_CONTRAST, "paired-t")]
    difference = (experimental[PLANTED] - experimental["passive"]).mean()
    interval = paired.confidence_interval()
    np.testing.assert_allclose([t_row["estimate_mpg"], t_row["ci_low"], t_row["ci_high"]],
                               [difference, interval.low, interval.high], rtol=1e-4)
    assert t_row["estimate_mpg"] < 0 and t_row["ci_high"] < 0  # larger errors waste fuel
    assert contrasts.loc[(PLANTED_CONTRAST, "mixed-model"), "estimate_mpg"] < 0
    boot = contrasts.loc[(PLANTED_CONTRAST, "bootstrap-bca")]
    assert boot["estimate_mpg"] < 0  # the estimate's sign; six participants are too few for a BCa interval:
    assert len(PARTICIPANTS) < MIN_BOOTSTRAP_PARTICIPANTS and np.isnan(boot["ci_low"]) and np.isnan(boot["ci_high"])
    assert f"fewer than {MIN_BOOTSTRAP_PARTICIPANTS} participants" in boot["note"]
    report = (study.out / "report.md").read_text()
    assert f"with no bootstrap interval (fewer than {MIN_BOOTSTRAP_PARTICIPANTS} participants" in report


def test_the_report_names_the_aborted_run_and_the_excluded_participant(study):
    lines = (study.out / "report.md").read_text().splitlines()
    recovered = f"{RECOVERED[0]} ses-1 run-{study.recovered_run}"
    assert any("aborted" in line and recovered in line for line in lines)
    assert any(f"{MISSING[1]}-passive" in line and MISSING[0] in line and "missing block" in line for line in lines)
    assert any("recovered" in w for w in study.document["weaknesses"])
    flags = study.document["flags"]
    assert flags["aborted_runs"] == 1 and flags["recovered_runs"] == 1 and flags["running_runs"] == 0
    assert flags["unbalanced_groups"] is False and flags["empty_groups"] == 0  # one participant in each of 6 groups
    assert "The 6 counterbalancing groups of the protocol hold 1 participant each." in "\n".join(lines)
    assert DURATION_S / 0.5 < MIN_RUN_STEPS  # the CI's short blocks (0.5 s steps) are flagged as such:
    assert flags["few_steps_runs"] == 6 * 3 - 1 - 1  # every complete experimental run, all but the lost and recovered


def test_the_figures_are_drawn(study):
    figures = study.out / "figures"
    for name in ("mpg_by_participant.png", "condition_means.png", "mpg_by_position.png"):
        assert (figures / name).stat().st_size > 0
    assert sorted(p.stem for p in (figures / "q_hat").glob("*.png")) == list(PARTICIPANTS)
    assert sorted(study.document["figures"]) == sorted(str(p) for p in figures.rglob("*.png"))
