"""Every step on which the safety cap overrules the plan is counted (docs/design.md §8, issue 19).

A session whose car ahead starts close behind meets the cap; one with no car ahead never
does. The count is the same in the step log (``cap_bound``), the sidecar
(``cap_bindings``), the block's ``cap_bindings`` event and ``analyze``'s runs table.
"""

import json

import pandas as pd
import pytest

from study.cli import main
from study.recording.bids import find_runs

PROTOCOL = ('counterbalance = "fixed"\nlead_vehicle_gap_m = {gap}\nplanner_settings = '
            '["controller.mpc.safety_filter=true", "controller.glosa.reaction_s=1.0"]\n'
            '[practice]\nname = "practice"\ncondition = "passive"\nduration_s = 20.0\n'
            '[[blocks]]\nname = "b"\ncondition = "passive"\nduration_s = 20.0\n')


def session(tmp_path, gap_m: float):
    protocol = tmp_path / "protocol.toml"
    protocol.write_text(PROTOCOL.format(gap=gap_m))
    root = tmp_path / "root"
    assert main(["session", "--participant", "P01", "--headless", "--synthetic", "perfect", "--protocol",
                 str(protocol), "--out", str(root)]) == 0
    return root


@pytest.mark.parametrize("gap_m", [3.0, 0.0], ids=["close-car-ahead", "no-car-ahead"])
def test_each_step_the_cap_lowers_the_advice_is_counted_alike_in_the_step_log_sidecar_events_and_runs_table(
        tmp_path, gap_m):
    root = session(tmp_path, gap_m)
    counts = []
    for run in find_runs(root):
        steps = pd.read_csv(run.step_log, sep="\t", na_values="n/a")
        sidecar = json.loads(run.sidecar.read_text())
        events = pd.read_csv(run.path("events.tsv"), sep="\t", keep_default_na=False)
        bound = int(steps["cap_bound"].sum())
        assert sidecar["cap_bindings"] == bound
        noted = events[events["trial_type"] == "cap_bindings"]["detail"].tolist()
        assert noted == ([f"the safety cap lowered the plan's advice on {bound} step(s)"] if bound else [])
        if gap_m == 0.0:
            assert bound == 0 and steps["gap_m"].isna().all()
        counts.append(bound)
    if gap_m > 0:
        assert sum(counts) > 0, "a car 3 m ahead at the start binds the cap"
    assert main(["analyze", str(root), "--out", str(tmp_path / "analysis")]) == 0
    runs = pd.read_csv(tmp_path / "analysis" / "runs.tsv", sep="\t", na_values="n/a")
    assert runs.sort_values("run")["cap_bindings"].tolist() == counts
