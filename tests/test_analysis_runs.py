"""study.analysis.runs.read_study: one row per run of a recordings root, read only, from its sidecars and step logs.

The recordings are written by hand (:func:`write_run`, :func:`write_session`) with the
recorder's real columns, so that every number the table holds can be checked against
the fixture's own arithmetic.
"""

import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st

from study.analysis.runs import RUN_COLUMNS, q_max_row_change, read_study
from study.errors import InputError
from study.lab.protocol import load_protocol
from study.recording.bids import RunName, run_folder, session_folder
from study.recording.columns import BEH_COLUMNS
from study.recording.protocol import williams_order
from study.recording.recorder import RunRecorder

METRES_PER_MILE, ML_PER_US_GALLON = 1609.344, 3785.41
STEP_M, STEP_FUEL_ML = 5.0, 0.4
BINS = [-1.0, 0.0, 1.0]
Q_BEFORE = [[0.5, 0.3, 0.2], [0.2, 0.6, 0.2], [0.1, 0.3, 0.6]]
Q_AFTER = [[0.3, 0.3, 0.4], [0.2, 0.5, 0.3], [0.1, 0.3, 0.6]]
ORDER = ("passive", "personalised", "paper-smpc")


def step_rows(steps: int, saturated_every: int = 4) -> list[dict]:
    """``steps`` rows of the step log: 5 m and 0.4 ml per step, errors +-0.3, every 4th step saturated."""
    return [{"onset_s": 0.5 * i, "block": "b", "condition": "c", "step": i, "position_m": STEP_M * i, "speed_mps": 10.0,
             "advised_control_mps2": 0.0, "applied_control_mps2": 0.3 * (-1) ** i, "error_mps2": 0.3 * (-1) ** i,
             "error_bin": 1, "fuel_ml": STEP_FUEL_ML, "late_solve": int(i == 1), "cue": "hold",
             "saturated": int(i % saturated_every == 0), "driver_model": "population"} for i in range(steps)]


def beh_text(rows: list[dict], columns=BEH_COLUMNS) -> str:
    cell = lambda v: "n/a" if v is None else str(v)
    return "\n".join(["\t".join(columns), *("\t".join(cell(r.get(c)) for c in columns) for r in rows)]) + "\n"


def write_run(root: Path, participant: str, run: int, block: str, condition: str, *, session: int = 1,
              steps: int = 120, mpg: float | None = 40.0, status: str = "complete", seed: int = 1, group: int = 1,
              scenario: str = "paper-1", results: bool = True, drop: tuple[str, ...] = (), older_layout: bool = False,
              **fields) -> Path:
    """One run's sidecar and step log in ``sub-<id>/ses-<n>/beh/``; returns the sidecar's path.
    ``results=False`` writes a sidecar closed without results (as ``recover`` leaves one);
    ``drop`` leaves fields out; ``older_layout`` writes the run in ``ses-<n>/`` itself, as
    driverloop recorded runs before the ``beh/`` folder."""
    folder = (session_folder if older_layout else run_folder)(root, participant, session)
    folder.mkdir(parents=True, exist_ok=True)
    prefix = folder / RunName(participant, session, run).stem
    sidecar = {"participant": participant, "session": session, "run": run, "status": status, "block": block,
               "condition": condition, "group": group, "participant_number": int(participant[1:]),
               "protocol": "default", "protocol_source": "default", "scenario": scenario, "seed": seed, "duration_s": 60.0,
               "software_version": "test", "input": {"device": "synthetic", "driver": "pedal"},
               "advice": "followable", "beh_rows": steps,
               "profile_before": {"Q": Q_BEFORE, "counts": [[0] * 3] * 3, "bins_mps2": BINS, "bins_source": "t"},
               "profile_after": {"Q": Q_AFTER, "counts": [[1] * 3] * 3, "bins_mps2": BINS, "bins_source": "t"}}
    if results:
        sidecar.update(distance_m=1000.0, fuel_ml=50.0, mpg=mpg, rms_error_mps2=0.25, late_solves=2,
                       dropped_frames=1, frame_ms_p50=16.0, frame_ms_p99=20.0, red_violations=0, collisions=0,
                       saturated_share=0.1)
    sidecar.update(fields)
    for name in drop:
        sidecar.pop(name, None)
    Path(f"{prefix}_beh.json").write_text(json.dumps(sidecar))
    Path(f"{prefix}_beh.tsv").write_text(beh_text(step_rows(steps)))
    return Path(f"{prefix}_beh.json")


def patch_sidecar(path: Path, **fields) -> Path:
    """The sidecar at ``path`` with ``fields`` replaced."""
    path.write_text(json.dumps({**json.loads(path.read_text()), **fields}))
    return path


def write_session(root: Path, participant: str, mpg: dict, order=ORDER, **fields) -> list[Path]:
    """A practice block (other lights) and one block per condition of ``order``, with mpg[condition]."""
    paths = [write_run(root, participant, 1, "practice", "passive", seed=100, mpg=30.0, **fields)]
    for run, condition in enumerate(order, start=2):
        paths.append(write_run(root, participant, run, condition, condition, mpg=mpg[condition], **fields))
    return paths


def write_dataset_files(root: Path, groups: dict) -> None:
    (root / "dataset_description.json").write_text(json.dumps({"Name": "t", "BIDSVersion": "1.9.0"}))
    (root / "participants.tsv").write_text("participant_id\tgroup\n"
                                           + "".join(f"sub-{p}\t{g}\n" for p, g in groups.items()))


def write_protocol(path: Path, name: str = "quick", practice: str = "warmup", blocks=("passive", "personalised"),
                   counterbalance: str = "latin") -> Path:
    """A protocol TOML as ``driverloop session --protocol`` reads it; returns its path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f'name = "{name}"\ncounterbalance = "{counterbalance}"\n'
                    f'[practice]\nname = "{practice}"\ncondition = "passive"\nseed = 100\n'
                    + "".join(f'[[blocks]]\nname = "{b}"\ncondition = "{b}"\n' for b in blocks))
    return path


def row_of(study, participant: str, run: int):
    rows = study.runs[(study.runs["participant"] == participant) & (study.runs["run"] == run)]
    assert len(rows) == 1
    return rows.iloc[0]


def test_every_run_is_one_row_with_the_run_columns_first_sorted_by_participant_session_and_run(tmp_path):
    write_session(tmp_path, "P02", dict(passive=30.0, personalised=33.0, **{"paper-smpc": 31.0}))
    write_session(tmp_path, "P01", dict(passive=40.0, personalised=41.0, **{"paper-smpc": 42.0}))
    study = read_study(tmp_path)
    runs = study.runs
    assert tuple(runs.columns[: len(RUN_COLUMNS)]) == RUN_COLUMNS
    assert list(zip(runs["participant"], runs["run"])) == [(p, r) for p in ("P01", "P02") for r in (1, 2, 3, 4)]
    assert list(runs["mpg"]) == [30.0, 40.0, 41.0, 42.0, 30.0, 30.0, 33.0, 31.0]
    assert list(runs["steps"]) == [120] * 8 and list(runs["seed"]) == [100, 1, 1, 1] * 2
    assert runs["practice"].dtype == bool and runs["recovered"].dtype == bool
    assert set(study.models) == {(p, 1, r) for p in ("P01", "P02") for r in (1, 2, 3, 4)}
    assert np.array_equal(study.models["P01", 1, 2].before, np.array(Q_BEFORE))
    assert study.models["P01", 1, 2].bins_after_mps2 == tuple(BINS)


def test_runs_of_the_older_layout_without_the_beh_folder_are_read_as_the_same_runs(tmp_path):
    mpg = dict(passive=40.0, personalised=41.0, **{"paper-smpc": 42.0})
    older = write_session(tmp_path, "P01", mpg, older_layout=True)
    newer = write_session(tmp_path, "P02", mpg)
    assert {p.parent.name for p in older} == {"ses-1"} and {p.parent.name for p in newer} == {"beh"}
    runs = read_study(tmp_path).runs
    assert list(runs["participant"]) == ["P01"] * 4 + ["P02"] * 4
    same = list(RUN_COLUMNS[1:])  # all but the participant
    first, second = (runs[same].iloc[rows].reset_index(drop=True) for rows in (slice(0, 4), slice(4, 8)))
    pd.testing.assert_frame_equal(first, second)


def test_a_session_continued_in_beh_after_runs_of_the_older_layout_is_one_session(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive", seed=100, older_layout=True)
    write_run(tmp_path, "P01", 2, "passive", "passive", older_layout=True)
    write_run(tmp_path, "P01", 3, "personalised", "personalised")
    runs = read_study(tmp_path).runs
    assert list(runs["run"]) == [1, 2, 3] and list(runs["position"]) == [0, 1, 2]


def test_an_aborted_run_closed_with_its_results_keeps_the_sidecars_numbers(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive", status="aborted", mpg=22.5, ended_by="participant")
    row = row_of(read_study(tmp_path), "P01", 1)
    assert row["status"] == "aborted" and not row["recovered"]
    assert (row["mpg"], row["distance_m"], row["fuel_ml"], row["results_source"]) == (22.5, 1000.0, 50.0, "sidecar")


def test_a_recovered_run_without_results_gets_them_from_its_step_log(tmp_path):
    steps = 57
    write_run(tmp_path, "P01", 1, "practice", "passive", status="aborted", results=False, steps=steps,
              recovered="2026-01-01T00:00:00+0000", last_onset_s=28.0)
    row = row_of(read_study(tmp_path), "P01", 1)
    distance = STEP_M * (steps - 1)  # the first to the last step's start
    fuel = STEP_FUEL_ML * (steps - 1)  # the steps in between (fuel_ml is per step)
    assert row["status"] == "aborted" and row["recovered"] and row["steps"] == steps
    assert row["distance_m"] == pytest.approx(distance) and row["fuel_ml"] == pytest.approx(fuel)
    assert row["mpg"] == pytest.approx((distance / METRES_PER_MILE) / (fuel / ML_PER_US_GALLON))
    assert row["results_source"] == "beh.tsv"
    assert row["rms_error_mps2"] == pytest.approx(0.3)
    assert row["saturated_share"] == pytest.approx(np.mean([i % 4 == 0 for i in range(steps)]))
    assert row["late_solves"] == 1 and math.isnan(row["frame_ms_p99"]) and row["red_violations"] is pd.NA


def test_a_null_in_the_sidecar_is_nan_not_recomputed(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "none", mpg=None, rms_error_mps2=None, saturated_share=None)
    row = row_of(read_study(tmp_path), "P01", 1)
    assert math.isnan(row["mpg"]) and math.isnan(row["rms_error_mps2"]) and math.isnan(row["saturated_share"])


def test_a_run_that_closed_before_its_first_step_has_no_results(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive", status="aborted", results=False, steps=0)
    row = row_of(read_study(tmp_path), "P01", 1)
    assert row["steps"] == 0 and math.isnan(row["mpg"]) and math.isnan(row["distance_m"])


def test_a_live_run_is_listed_as_running_with_a_warning_and_left_untouched(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive")
    folder = run_folder(tmp_path, "P01", 1)
    recorder = RunRecorder(folder, "P01", 1, 2, {"block": "passive", "condition": "passive", "seed": 1})
    try:
        for row in step_rows(10):
            recorder.beh(row)
        recorder.sync()
        with open(recorder.step_log, "a") as handle:
            handle.write("5.0\tpassive\tpas")  # the line being written
        files = sorted(folder.iterdir())
        before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in files}
        study = read_study(tmp_path)
        row = row_of(study, "P01", 2)
        assert row["status"] == "running" and row["steps"] == 10 and not row["recovered"]
        assert [w for w in study.warnings if "live run" in w] == [
            f"{recorder.sidecar_path}: a live run (still being recorded by pid {os.getpid()}): listed as running "
            "and left alone; analyze again when its session has ended"]
        assert sorted(folder.iterdir()) == files
        assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in files} == before
    finally:
        recorder.close()


def test_an_interrupted_run_that_was_not_recovered_is_listed_as_running_with_a_warning(tmp_path):
    sidecar = write_run(tmp_path, "P01", 1, "practice", "passive", status="running", results=False, drop=("beh_rows",))
    beh = Path(str(sidecar).replace("_beh.json", "_beh.tsv"))
    beh.write_text(beh.read_text() + "60.0\tpractice\tpass")  # the line the crash cut off
    study = read_study(tmp_path)
    row = row_of(study, "P01", 1)
    assert row["status"] == "running" and row["steps"] == 120 and row["results_source"] == "beh.tsv"
    assert any(w.startswith(f"{sidecar}: an interrupted run") and "driverloop recover" in w for w in study.warnings)
    assert json.loads(sidecar.read_text())["status"] == "running"


def test_position_and_practice_come_from_the_sidecar_when_it_records_them(tmp_path):
    write_run(tmp_path, "P01", 1, "warmup", "passive", position=0, practice=True)
    write_run(tmp_path, "P01", 2, "personalised", "personalised", position=2, practice=False)
    write_run(tmp_path, "P01", 3, "passive", "passive", position=1, practice=False)
    runs = read_study(tmp_path).runs
    assert list(runs["position"]) == [0, 2, 1] and list(runs["practice"]) == [True, False, False]


def test_older_runs_fall_back_to_the_practice_block_and_the_order_of_run_numbers(tmp_path):
    for run, block in enumerate(("practice", "passive", "personalised", "paper-smpc"), start=1):
        write_run(tmp_path, "P01", run, block, "passive" if run == 1 else block)
    for run, block in enumerate(("warmup", "paper-smpc", "passive"), start=3):  # a custom practice name: run 3 first
        write_run(tmp_path, "P02", run, block, "passive" if block == "warmup" else block)
    # a second session into the same folder: its practice block starts the positions again
    for run, block in enumerate(("practice", "passive", "personalised"), start=5):
        write_run(tmp_path, "P01", run, block, "passive" if block == "practice" else block)
    runs = read_study(tmp_path).runs
    p1, p2 = runs[runs["participant"] == "P01"], runs[runs["participant"] == "P02"]
    assert list(p1["practice"]) == [True, False, False, False, True, False, False]
    assert list(p1["position"]) == [0, 1, 2, 3, 0, 1, 2]
    assert list(p2["practice"]) == [True, False, False] and list(p2["position"]) == [0, 1, 2]


def test_older_runs_of_a_protocol_that_reads_use_its_practice_block_name(tmp_path):
    protocol = write_protocol(tmp_path / "protocols" / "quick.toml", practice="warmup")
    names = {"protocol": "quick", "protocol_source": str(protocol)}
    root = tmp_path / "lab"
    # the older layout, no practice or position fields; the session was started again after run 2
    for run, block in enumerate(("warmup", "passive", "warmup", "passive", "personalised"), start=1):
        write_run(root, "P01", run, block, "passive" if block == "warmup" else block, older_layout=True,
                  status="aborted" if run == 2 else "complete", **names)
    runs = read_study(root).runs
    assert list(runs["practice"]) == [True, False, True, False, False]
    assert list(runs["position"]) == [0, 1, 0, 1, 2]
    protocol.unlink()  # without the protocol, only the session's first run is known to be the practice
    runs = read_study(root).runs
    assert list(runs["practice"]) == [True, False, False, False, False]
    assert list(runs["position"]) == [0, 1, 2, 3, 4]


# -- the protocol's counterbalancing groups ---------------------------------------------
def distinct_orders(blocks: int) -> int:
    """How many different orders the rows of the Williams square give (by its rows, not Protocol.groups)."""
    return len({tuple(williams_order(blocks, row)) for row in range(4 * blocks)})


def protocol_warnings(study) -> list[str]:
    return [w for w in study.warnings if "counterbalancing groups" in w]


def test_runs_of_the_default_protocol_have_its_four_counterbalancing_groups(tmp_path):
    write_session(tmp_path, "P01", dict(passive=30.0, personalised=33.0, **{"paper-smpc": 31.0}))
    write_session(tmp_path, "P02", dict(passive=40.0, personalised=41.0, **{"paper-smpc": 42.0}))
    study = read_study(tmp_path)
    assert study.protocol_groups == distinct_orders(len(load_protocol(None).blocks)) == 4
    assert protocol_warnings(study) == []


@pytest.mark.parametrize("blocks, counterbalance, groups", [
    (("passive", "personalised"), "latin", distinct_orders(2)),
    (("passive", "personalised", "paper-smpc", "none"), "latin", distinct_orders(4)),
    (("passive", "personalised", "paper-smpc"), "fixed", 1),
])
def test_runs_of_a_protocol_file_have_its_counterbalancing_groups(tmp_path, blocks, counterbalance, groups):
    protocol = write_protocol(tmp_path / "quick.toml", blocks=blocks, counterbalance=counterbalance)
    write_run(tmp_path / "lab", "P01", 1, "warmup", "passive", protocol="quick", protocol_source=str(protocol))
    study = read_study(tmp_path / "lab")
    assert study.protocol_groups == groups and protocol_warnings(study) == []


def test_a_protocol_file_that_is_gone_gives_no_groups_and_a_warning(tmp_path):
    protocol = write_protocol(tmp_path / "quick.toml")
    write_run(tmp_path / "lab", "P01", 1, "warmup", "passive", protocol="quick", protocol_source=str(protocol))
    protocol.unlink()
    study = read_study(tmp_path / "lab")
    assert study.protocol_groups is None
    assert protocol_warnings(study) == [
        f"{protocol}: the runs' protocol file is gone; its counterbalancing groups are not checked"]


def test_a_relative_protocol_path_is_tried_from_here_then_from_the_root_and_the_warning_says_so(tmp_path,
                                                                                                monkeypatch):
    root, elsewhere = tmp_path / "lab", tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    write_run(root, "P01", 1, "warmup", "passive", protocol="quick", protocol_source="protocols/quick.toml")
    study = read_study(root)
    assert study.protocol_groups is None
    assert protocol_warnings(study) == [
        f"protocols/quick.toml: the runs' protocol file is gone (a path relative to where driverloop session ran: "
        f"tried from where analyze runs, {elsewhere}, and from the recordings root, {root}); its counterbalancing "
        "groups are not checked"]
    write_protocol(root / "protocols" / "quick.toml", blocks=("passive", "personalised"))
    assert read_study(root).protocol_groups == distinct_orders(2)


def test_a_protocol_file_that_does_not_read_gives_no_groups_and_a_warning(tmp_path):
    protocol = tmp_path / "quick.toml"
    protocol.write_text('name = "quick"\ncounterbalance = "sideways"\n[[blocks]]\nname = "passive"\n')
    write_run(tmp_path / "lab", "P01", 1, "practice", "passive", protocol="quick", protocol_source=str(protocol))
    study = read_study(tmp_path / "lab")
    assert study.protocol_groups is None
    assert protocol_warnings(study) == [
        f"the runs' protocol does not read: {protocol}: 'counterbalance': expected latin or fixed, got 'sideways'; "
        "its counterbalancing groups are not checked"]


def test_a_protocol_file_that_now_names_another_protocol_gives_no_groups_and_a_warning(tmp_path):
    protocol = write_protocol(tmp_path / "quick.toml", name="renamed")
    write_run(tmp_path / "lab", "P01", 1, "warmup", "passive", protocol="quick", protocol_source=str(protocol))
    study = read_study(tmp_path / "lab")
    assert study.protocol_groups is None
    assert protocol_warnings(study) == [
        f"{protocol}: names protocol renamed, but the runs recorded with it say quick (it changed since): its "
        "counterbalancing groups are not checked"]


def test_runs_of_different_protocols_give_no_groups_and_a_warning_naming_them(tmp_path):
    protocol = write_protocol(tmp_path / "quick.toml")
    root = tmp_path / "lab"
    write_session(root, "P01", dict(passive=30.0, personalised=33.0, **{"paper-smpc": 31.0}))
    write_run(root, "P02", 1, "warmup", "passive", protocol="quick", protocol_source=str(protocol))
    write_run(root, "P02", 2, "passive", "passive", protocol="quick", protocol_source=str(protocol))
    study = read_study(root)
    assert study.protocol_groups is None
    assert protocol_warnings(study) == [
        f"the runs name 2 protocols: default (protocol_source default, 4 runs), quick (protocol_source {protocol}, "
        "2 runs); their counterbalancing groups are not checked"]
    assert list(study.runs["practice"]) == [True, False, False, False, True, False]


def test_runs_that_do_not_record_their_protocol_source_give_no_groups_and_a_warning(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive", drop=("protocol_source",))
    study = read_study(tmp_path)
    assert study.protocol_groups is None
    assert protocol_warnings(study) == [
        "the runs do not record their protocol_source: their counterbalancing groups are not checked"]


def test_q_max_row_change_is_the_largest_total_variation_of_a_row(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive")
    write_run(tmp_path, "P01", 2, "passive", "passive", profile_after={"Q": Q_AFTER, "bins_mps2": [-2.0, 0.0, 2.0]})
    write_run(tmp_path, "P01", 3, "none", "none", drop=("profile_after",))
    runs = read_study(tmp_path).runs
    # rows: 1/2 (0.2 + 0 + 0.2) = 0.2, 1/2 (0 + 0.1 + 0.1) = 0.1, 0
    assert runs["q_max_row_change"].iloc[0] == pytest.approx(0.2)
    assert math.isnan(runs["q_max_row_change"].iloc[1])  # the bins changed within the block
    assert math.isnan(runs["q_max_row_change"].iloc[2])  # no Q after


stochastic_rows = st.integers(2, 6).flatmap(lambda n: st.tuples(
    *(st.lists(st.floats(0.01, 1.0), min_size=n * n, max_size=n * n) for _ in range(2))).map(
    lambda pair: [np.reshape(p, (n, n)) / np.reshape(p, (n, n)).sum(axis=1, keepdims=True) for p in pair]))


@settings(max_examples=50, deadline=None)
@given(stochastic_rows)
def test_q_max_row_change_of_stochastic_matrices_is_a_symmetric_share_from_0_to_1(pair):
    a, b = pair
    bins = tuple(np.linspace(-1, 1, len(a)))
    change = q_max_row_change(a, b, bins, bins)
    assert 0.0 <= change <= 1.0 + 1e-12
    assert change == pytest.approx(q_max_row_change(b, a, bins, bins))
    assert q_max_row_change(a, a, bins, bins) == 0.0
    assert change == pytest.approx(max(0.5 * sum(abs(x - y) for x, y in zip(ra, rb)) for ra, rb in zip(a, b)))


def test_missing_bids_dataset_files_are_warned_of_one_line_each(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive")
    warnings = read_study(tmp_path).warnings
    assert warnings == (
        f"{tmp_path}/dataset_description.json is missing: not a BIDS dataset (recordings made before driverloop "
        "wrote it); driverloop session writes it",
        f"{tmp_path}/participants.tsv is missing: not a BIDS dataset (recordings made before driverloop wrote it); "
        "driverloop session writes it")


def test_a_bids_dataset_whose_groups_agree_reads_without_warnings(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive", group=2)
    write_dataset_files(tmp_path, {"P01": 2})
    assert read_study(tmp_path).warnings == ()


def test_a_group_in_participants_tsv_that_disagrees_with_the_runs_is_warned_of(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive", group=2)
    write_run(tmp_path, "P02", 1, "practice", "passive", group=1)
    write_dataset_files(tmp_path, {"P01": 3})
    warnings = read_study(tmp_path).warnings
    assert f"{tmp_path}/participants.tsv: sub-P01's group is 3, but its runs' sidecars say 2" in warnings
    assert f"{tmp_path}/participants.tsv: lacks sub-P02, whose runs are recorded" in warnings


def test_a_step_count_that_disagrees_with_the_sidecar_is_warned_of(tmp_path):
    sidecar = write_run(tmp_path, "P01", 1, "practice", "passive", steps=30, beh_rows=31)
    assert f"{str(sidecar)[:-5]}.tsv: 30 step rows, but its sidecar says beh_rows 31" in read_study(tmp_path).warnings


def test_reading_changes_no_file_of_the_recordings(tmp_path):
    write_session(tmp_path, "P01", dict(passive=30.0, personalised=33.0, **{"paper-smpc": 31.0}))
    write_run(tmp_path, "P02", 1, "practice", "passive", status="running", results=False)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    read_study(tmp_path)
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("field, value, named", [
    ("mpg", "fast", "field mpg"), ("seed", 1.5, "field seed"), ("seed", -1, "field seed"),
    ("group", True, "field group"), ("status", "done", "field status"), ("condition", 3, "field condition"),
    ("run", 7, "field run"), ("practice", "yes", "field practice"), ("input", [1], "field input"),
    ("profile_before", {"Q": [[1.0, 0.0]], "bins_mps2": [0.0, 1.0]}, "field profile_before.Q"),
    ("profile_after", {"Q": [[1.0, "a"], [0.0, 1.0]]}, "field profile_after.Q"),
    ("profile_after", {"Q": Q_AFTER, "bins_mps2": [0.0, 1.0]}, "field profile_after.Q"),
    ("distance_m", 10**400, "field distance_m"),
])
def test_a_sidecar_field_of_the_wrong_type_is_refused_naming_the_file_and_the_field(tmp_path, field, value, named):
    sidecar = patch_sidecar(write_run(tmp_path, "P01", 1, "practice", "passive"), **{field: value})
    with pytest.raises(InputError) as error:
        read_study(tmp_path)
    assert str(error.value).startswith(f"{sidecar}: {named}") and "\n" not in str(error.value)


def test_a_sidecar_without_its_condition_is_refused(tmp_path):
    sidecar = write_run(tmp_path, "P01", 1, "practice", "passive", drop=("condition",))
    with pytest.raises(InputError) as error:
        read_study(tmp_path)
    assert str(error.value) == f"{sidecar}: field condition is missing (expected a string of at most 64 characters)"


def test_a_step_log_larger_than_the_bound_is_refused(tmp_path, monkeypatch):
    import study.analysis.run_values as run_values
    sidecar = write_run(tmp_path, "P01", 1, "practice", "passive")
    monkeypatch.setattr(run_values, "MAX_TABLE_BYTES", 1000)
    with pytest.raises(InputError, match="more than 1,000 bytes") as error:
        read_study(tmp_path)
    assert str(error.value).startswith(str(sidecar).replace("_beh.json", "_beh.tsv"))


@pytest.mark.parametrize("text, why", [
    ("participant_id\tgroup\nsub-P01\t2\textra\n", "not a participants table (line 2 has 3 cells, its header 2)"),
    ("subject\tgroup\nsub-P01\t2\n", "not a participants table (its first column is 'subject', expected "
                                     "participant_id)"),
    ("participant_id\tgroup\nsub-P01\tsecond\n", "not a participants table (line 2: group 'second' is not an "
                                                "integer or n/a)"),
    (None, "not a readable participants table (not a regular file)"),
])
def test_a_participants_table_that_does_not_read_is_one_warning_and_the_runs_are_still_read(tmp_path, text, why):
    write_run(tmp_path, "P01", 1, "practice", "passive", group=2)
    write_dataset_files(tmp_path, {"P01": 2})
    path = tmp_path / "participants.tsv"
    path.unlink()
    if text is None:
        os.mkfifo(path)  # opened, it would wait for a writer for ever
    else:
        path.write_text(text)
    study = read_study(tmp_path)
    assert [w for w in study.warnings if "groups" in w] == [f"{path}: {why}; its groups were not checked"]
    assert len(study.runs) == 1


def test_a_participants_tsv_group_of_n_a_is_not_a_disagreement(tmp_path):
    write_run(tmp_path, "P01", 1, "practice", "passive", group=2)
    write_dataset_files(tmp_path, {"P01": 2})
    (tmp_path / "participants.tsv").write_text("participant_id\tgroup\nsub-P01\tn/a\n")
    assert read_study(tmp_path).warnings == ()


def test_the_default_protocol_is_read_for_its_structure_without_loading_its_scenarios(tmp_path, monkeypatch):
    import study.lab.protocol as protocol

    def never(*args):
        raise AssertionError("the default protocol's blocks were checked")
    monkeypatch.setattr(protocol, "check_protocol", never)
    monkeypatch.setattr(protocol, "load_scenario", never)
    write_session(tmp_path, "P01", dict(passive=30.0, personalised=33.0, **{"paper-smpc": 31.0}))
    study = read_study(tmp_path)
    assert study.protocol_groups == 4 and protocol_warnings(study) == []


def test_a_sidecar_larger_than_the_bound_is_refused_reading_no_more_than_the_bound(tmp_path, monkeypatch):
    import study.analysis.runs as runs
    sidecar = write_run(tmp_path, "P01", 1, "practice", "passive")
    monkeypatch.setattr(runs, "MAX_SIDECAR_BYTES", 100)
    with pytest.raises(InputError) as error:
        read_study(tmp_path)
    assert str(error.value) == (f"{sidecar}: not a readable sidecar (more than 100 bytes, the largest sidecar "
                                "read); nothing was changed")
