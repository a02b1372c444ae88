"""`driverloop analyze LAB_DIR --out DIR`: the study's tables from its recordings, and one line (exit 2) for bad input."""

import contextlib
import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from drivermodel.fitting import MAX_BINS
from study.analysis.results import CONTRAST_COLUMNS
from study.analysis.runs import RUN_COLUMNS
from study.cli import main
from study.recording.columns import BEH_COLUMNS
from tests.test_analysis_runs import beh_text, patch_sidecar, step_rows, write_dataset_files, write_run, write_session

MPG = {  # participant -> condition -> mpg, on the same lights (scenario paper-1, seed 1)
    "P01": {"passive": 30.0, "personalised": 33.0, "paper-smpc": 31.0},
    "P02": {"passive": 40.0, "personalised": 41.0, "paper-smpc": 42.0},
    "P03": {"passive": 35.0, "personalised": 39.0, "paper-smpc": 34.0},
    "P04": {"passive": 31.0, "personalised": 31.5, "paper-smpc": 33.0},
}
ORDERS = [("passive", "personalised", "paper-smpc"), ("personalised", "paper-smpc", "passive"),
          ("paper-smpc", "passive", "personalised"), ("passive", "paper-smpc", "personalised")]
RESULTS = ("runs.tsv", "conditions.tsv", "contrasts.tsv", "pairs.tsv", "exclusions.tsv", "report.md")


def write_study(root: Path, older_layout=()) -> Path:
    """Four participants in groups 1, 2, 0, 1 of the default protocol (its group 3 empty), each a practice
    block and three of its conditions in their own order
    (in ``ses-1/`` itself for those of ``older_layout``, as recorded before the ``beh/`` folder)."""
    for (participant, mpg), order in zip(MPG.items(), ORDERS):
        write_session(root, participant, mpg, order=order, group=int(participant[1:]) % 3,
                      older_layout=participant in older_layout)
    return root


def analyzed(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def analysis(tmp_path_factory):
    """One analysis of :func:`write_study` with ``--json``: (root, out, status, stdout, stderr)."""
    root = write_study(tmp_path_factory.mktemp("study") / "lab-data")
    out = root.parent / "analysis"
    return (root, out, *analyzed(["analyze", str(root), "--out", str(out), "--contrast", "personalised-paper-smpc",
                                  "--json"]))


def read_tsv(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, sep="\t", na_values=["n/a"], keep_default_na=False)


def test_analyze_writes_every_result_and_one_row_of_runs_tsv_per_run(analysis):
    root, out, status, _, _ = analysis
    assert status == 0
    assert all((out / name).is_file() for name in RESULTS) and list((out / "figures").glob("*.png"))
    runs = read_tsv(out / "runs.tsv")
    assert tuple(runs.columns[: len(RUN_COLUMNS)]) == RUN_COLUMNS
    assert len(runs) == len(list(root.rglob("*_beh.json"))) == 16
    experimental = runs[~runs["practice"]]
    for participant, mpg in MPG.items():
        mine = experimental[experimental["participant"] == participant].set_index("condition")["mpg"]
        assert mine.to_dict() == mpg


def test_contrasts_tsv_begins_with_the_contract_columns_three_methods_per_contrast(analysis):
    out = analysis[1]
    contrasts = read_tsv(out / "contrasts.tsv")
    assert tuple(contrasts.columns[: len(CONTRAST_COLUMNS)]) == CONTRAST_COLUMNS
    assert list(dict.fromkeys(contrasts["contrast"])) == ["personalised-passive", "paper-smpc-passive",
                                                          "personalised-paper-smpc"]
    assert contrasts.groupby("contrast")["method"].apply(sorted).map(tuple).unique().tolist() == [
        ("bootstrap-bca", "mixed-model", "paired-t")]


@pytest.mark.parametrize("a, b", [("personalised", "passive"), ("paper-smpc", "passive"),
                                  ("personalised", "paper-smpc")])
def test_the_paired_t_row_is_scipys_ttest_rel_on_the_participants_mpg(analysis, a, b):
    contrasts = read_tsv(analysis[1] / "contrasts.tsv")
    row = contrasts[(contrasts["contrast"] == f"{a}-{b}") & (contrasts["method"] == "paired-t")].iloc[0]
    xa, xb = [MPG[p][a] for p in MPG], [MPG[p][b] for p in MPG]
    interval = stats.ttest_rel(xa, xb).confidence_interval(0.95)
    assert row["estimate_mpg"] == pytest.approx(np.mean(np.subtract(xa, xb)), rel=1e-5)
    assert (row["ci_low"], row["ci_high"]) == pytest.approx((interval.low, interval.high), rel=1e-5)
    assert row["n_participants"] == len(MPG)


def test_json_is_one_strict_document_whose_contrasts_are_contrasts_tsv(analysis):
    _, out, _, stdout, _ = analysis
    document = json.loads(stdout, parse_constant=lambda name: pytest.fail(f"not strict JSON: {name}"))
    assert document["out"] == str(out)
    assert document["counts"]["runs"] == 16 and document["counts"]["participants"] == 4
    assert {"conditions", "contrasts", "exclusions", "warnings", "flags"} <= set(document)
    table = read_tsv(out / "contrasts.tsv")
    assert [list(r)[: len(CONTRAST_COLUMNS)] for r in document["contrasts"]] == [list(CONTRAST_COLUMNS)] * len(table)
    for row, (_, expected) in zip(document["contrasts"], table.iterrows(), strict=True):
        for column in CONTRAST_COLUMNS:
            want = expected[column]
            if isinstance(want, str):
                assert row[column] == want
            elif pd.isna(want):
                assert row[column] is None
            else:
                assert row[column] == pytest.approx(want, rel=1e-5)


def test_one_analyze_runs_the_checks_once_for_the_report_and_the_json(tmp_path, monkeypatch):
    import study.analysis.checks as checks
    import study.analysis.export as export
    import study.analysis.report as report
    calls, all_checks = [], checks.all_checks
    counted = lambda analysis: calls.append(analysis) or all_checks(analysis)  # noqa: E731
    for module in (checks, export, report):  # wherever the report or the JSON would run them again
        monkeypatch.setattr(module, "all_checks", counted)
    root = write_study(tmp_path / "lab-data")
    status, stdout, _ = analyzed(["analyze", str(root), "--out", str(tmp_path / "analysis"), "--json"])
    assert status == 0 and json.loads(stdout)["flags"]["empty_groups"] == 1
    assert len(calls) == 1


def test_json_flags_and_weaknesses_are_the_reports_own_checks(analysis):
    _, out, _, stdout, _ = analysis
    document = json.loads(stdout)
    weak = (out / "report.md").read_text().split("## What weakens the result\n")[1].split("Checked without")[0]
    assert [line[2:] for line in weak.splitlines() if line.startswith("- ")] == document["weaknesses"]
    flags = document["flags"]
    # four participants in groups 0-2 of the default protocol's four: one group holds nobody
    assert flags["unbalanced_groups"] is True and flags["empty_groups"] == 1
    assert any("1 of the protocol's 4 groups holds nobody" in s for s in document["weaknesses"])
    assert flags["aborted_runs"] == flags["running_runs"] == flags["few_steps_runs"] == 0
    assert flags["fixed_order"] is False and flags["fitted_without_position"] == []
    assert flags["reading_warnings"] == len(document["warnings"]) == 2


def test_warnings_go_to_stderr_one_line_each(analysis):
    root, _, _, _, stderr = analysis
    assert stderr.splitlines() == [
        f"driverloop: warning: {root}/{name} is missing: not a BIDS dataset (recordings made before driverloop "
        "wrote it); driverloop session writes it" for name in ("dataset_description.json", "participants.tsv")]


def test_the_summary_shows_the_contrast_table_and_the_paths_written(tmp_path):
    root = write_study(tmp_path / "lab")
    write_dataset_files(root, {p: int(p[1:]) % 3 for p in MPG})
    status, stdout, stderr = analyzed(["analyze", str(root), "--out", str(tmp_path / "out")])
    assert status == 0 and stderr == ""
    lines = stdout.splitlines()
    assert lines[0].startswith("16 runs of 4 participants")
    assert sum(line.startswith("personalised-passive ") for line in lines) == 3
    assert lines[-1].startswith(f"wrote {tmp_path / 'out' / 'runs.tsv'}, ")


def test_an_earlier_result_is_kept_unless_overwrite_is_passed(analysis, capsys):
    root, out = analysis[:2]
    before = {name: (out / name).read_bytes() for name in RESULTS}
    assert main(["analyze", str(root), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"driverloop: error: --out {out}: holds an earlier result (runs.tsv); choose another folder or "
                   "pass --overwrite\n")
    assert {name: (out / name).read_bytes() for name in RESULTS} == before


def test_overwrite_replaces_an_earlier_result(tmp_path):
    root = write_study(tmp_path / "lab")
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text("an earlier analysis\n")
    (out / "figures" / "q_hat").mkdir(parents=True)
    (out / "figures" / "q_hat" / "P99.png").write_bytes(b"a participant no longer there")
    status, _, _ = analyzed(["analyze", str(root), "--out", str(out), "--overwrite"])
    assert status == 0
    assert (out / "report.md").read_text().startswith("# ") and not (out / "figures" / "q_hat" / "P99.png").exists()


# -- bad input: one line naming the file, exit 2, nothing written -------------------
def no_runs(root: Path) -> str:
    (root / "sub-P01" / "ses-1").mkdir(parents=True)
    return f"{root}: no runs (expected sub-*/ses-*/..._beh.json)"


def not_a_folder(root: Path) -> str:
    root.rmdir()
    root.write_text("")
    return f"{root}: is a file"


def table_without_sidecar(root: Path) -> str:
    sidecar = write_run(root, "P01", 1, "practice", "passive")
    sidecar.unlink()
    return f"{str(sidecar)[:-5]}.tsv: the run's sidecar is missing"


def sidecar_without_table(root: Path) -> str:
    sidecar = write_run(root, "P01", 1, "practice", "passive")
    Path(str(sidecar)[:-5] + ".tsv").unlink()
    return f"{str(sidecar)[:-5]}.tsv: the run's step log is missing"


def table_of(root: Path, text: str | bytes) -> Path:
    """A run whose step log is ``text``."""
    beh = Path(str(write_run(root, "P01", 1, "practice", "passive"))[:-5] + ".tsv")
    beh.write_bytes(text if isinstance(text, bytes) else text.encode())
    return beh


def ragged_row(root: Path) -> str:
    lines = beh_text(step_rows(5)).splitlines()
    lines[3] = lines[3].rsplit("\t", 2)[0]
    n = len(BEH_COLUMNS)
    return f"{table_of(root, chr(10).join(lines) + chr(10))}: line 4 has {n - 2} fields, its header {n} (a ragged row)"


def too_many_fields(root: Path) -> str:
    lines = beh_text(step_rows(5)).splitlines()
    lines[2] += "\textra"
    return f"{table_of(root, chr(10).join(lines) + chr(10))}: line 3 has {len(BEH_COLUMNS) + 1} fields"


def non_numeric(root: Path) -> str:
    rows = step_rows(5)
    rows[2]["fuel_ml"] = "lots"
    return f'{table_of(root, beh_text(rows))}: line 4, column fuel_ml: "lots" is not a number'


def negative_cap_bound(root: Path) -> str:
    """A cap that bound -1 times, in a run whose sidecar counts no cap bindings (the count comes from the log)."""
    rows = step_rows(5)
    rows[3]["cap_bound"] = -1
    return f'{table_of(root, beh_text(rows))}: line 5, column cap_bound: "-1" is not a flag (expected 0, 1 or n/a)'


def late_solve_of_two(root: Path) -> str:
    rows = step_rows(5)
    rows[1]["late_solve"] = 2
    return f'{table_of(root, beh_text(rows))}: line 3, column late_solve: "2" is not a flag'


def wrong_header(root: Path) -> str:
    text = beh_text(step_rows(3)).replace("\t", ",")
    return f"{table_of(root, text)}: not a step log (its header lacks position_m, fuel_ml, error_mps2"


def not_utf8(root: Path) -> str:
    beh = table_of(root, beh_text(step_rows(3)).encode() + bytes([0xFF, 0xFE, 0x0A]))
    return f"{beh}: not a step log (not UTF-8"


def table_is_a_folder(root: Path) -> str:
    beh = Path(str(write_run(root, "P01", 1, "practice", "passive"))[:-5] + ".tsv")
    beh.unlink()
    beh.mkdir()
    return f"{beh}: not a run's step log (expected a file, found a folder)"


def sidecar_not_json(root: Path) -> str:
    sidecar = write_run(root, "P01", 1, "practice", "passive")
    sidecar.write_text("{not json")
    return f"{sidecar}: not a readable sidecar (not JSON"


def mpg_a_string(root: Path) -> str:
    sidecar = patch_sidecar(write_run(root, "P01", 1, "practice", "passive"), mpg="31.2")
    return f'{sidecar}: field mpg is "31.2", expected a finite number'


def q_not_square(root: Path) -> str:
    sidecar = patch_sidecar(write_run(root, "P01", 1, "practice", "passive"),
                            profile_after={"Q": [[0.5, 0.5], [1.0]], "bins_mps2": [0.0, 1.0]})
    return f"{sidecar}: field profile_after.Q is [[0.5, 0.5], [1.0]], expected a square matrix of finite numbers"


def q_with_more_bins_than_a_profile(root: Path) -> str:
    n = MAX_BINS + 1
    sidecar = patch_sidecar(write_run(root, "P01", 1, "practice", "passive"),
                            profile_after={"Q": [[1.0 / n] * n for _ in range(n)], "bins_mps2": list(range(n))})
    return f"{sidecar}: field profile_after.bins_mps2 is"


def sidecar_a_device(root: Path) -> str:
    sidecar = write_run(root, "P01", 1, "practice", "passive")
    sidecar.unlink()
    sidecar.symlink_to("/dev/zero")  # read whole, it would never end
    return f"{sidecar}: not a readable sidecar (not a regular file)"


def sidecar_a_pipe(root: Path) -> str:
    sidecar = write_run(root, "P01", 1, "practice", "passive")
    sidecar.unlink()
    os.mkfifo(sidecar)  # opened, it would wait for a writer for ever
    return f"{sidecar}: not a readable sidecar (not a regular file)"


BAD_INPUTS = [no_runs, not_a_folder, table_without_sidecar, sidecar_without_table, ragged_row, too_many_fields,
              non_numeric, negative_cap_bound, late_solve_of_two, wrong_header, not_utf8, table_is_a_folder, sidecar_not_json, mpg_a_string, q_not_square,
              q_with_more_bins_than_a_profile, sidecar_a_device, sidecar_a_pipe]


@pytest.mark.parametrize("case", BAD_INPUTS, ids=[c.__name__ for c in BAD_INPUTS])
def test_bad_input_is_one_line_naming_the_file_exit_2_and_nothing_is_written(case, tmp_path, capsys):
    root = tmp_path / "lab"
    root.mkdir()
    if case not in (no_runs, not_a_folder):
        write_session(root, "P02", MPG["P02"])  # a good participant beside the bad run
    expected = case(root)
    out = tmp_path / "analysis"
    assert main(["analyze", str(root), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith(f"driverloop: error: {expected}") and captured.err.count("\n") == 1
    assert not out.exists()


def test_an_unknown_contrast_is_refused_naming_the_flag_and_nothing_is_written(tmp_path, capsys):
    root = write_study(tmp_path / "lab")
    assert main(["analyze", str(root), "--out", str(tmp_path / "out"), "--contrast", "personalised-nothing"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("driverloop: error: --contrast 'personalised-nothing'") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_a_study_recorded_partly_in_the_older_layout_gives_the_same_results(analysis, tmp_path):
    root, out, _, _, _ = analysis
    older = write_study(tmp_path / "lab", older_layout=("P01", "P03"))
    assert len(list(older.glob("sub-*/ses-1/*_beh.json"))) == len(list(older.glob("sub-*/ses-1/beh/*_beh.json"))) == 8
    status, _, _ = analyzed(["analyze", str(older), "--out", str(tmp_path / "out"), "--contrast",
                             "personalised-paper-smpc"])
    assert status == 0
    for name in ("runs.tsv", "conditions.tsv", "contrasts.tsv", "pairs.tsv"):
        assert (tmp_path / "out" / name).read_bytes() == (out / name).read_bytes(), name


def test_out_inside_the_recordings_is_refused(tmp_path, capsys):
    root = write_study(tmp_path / "lab")
    out = root / "sub-P01" / "analysis"
    assert main(["analyze", str(root), "--out", str(out)]) == 2
    assert capsys.readouterr().err.startswith(f"driverloop: error: --out {out}: inside the recordings")
    assert not out.exists()


def test_an_aborted_and_a_recovered_run_are_read_and_reported_but_not_paired(tmp_path):
    root = write_study(tmp_path / "lab")
    aborted = root / "sub-P01" / "ses-1" / "beh" / "sub-P01_ses-1_task-ecodrive_run-3_beh.json"
    patch_sidecar(aborted, status="aborted", ended_by="participant")
    recovered = root / "sub-P02" / "ses-1" / "beh" / "sub-P02_ses-1_task-ecodrive_run-4_beh.json"
    document = {k: v for k, v in json.loads(recovered.read_text()).items() if k not in ("distance_m", "fuel_ml", "mpg")}
    recovered.write_text(json.dumps({**document, "status": "aborted", "recovered": "2026-01-01T00:00:00+0000"}))
    out = tmp_path / "out"
    status, stdout, _ = analyzed(["analyze", str(root), "--out", str(out), "--json"])
    assert status == 0
    runs = read_tsv(out / "runs.tsv").set_index(["participant", "run"])
    assert runs.loc[("P01", 3), "status"] == "aborted" and not runs.loc[("P01", 3), "recovered"]
    assert runs.loc[("P02", 4), "status"] == "aborted" and runs.loc[("P02", 4), "recovered"]
    assert runs.loc[("P02", 4), "results_source"] == "beh.tsv" and math.isfinite(runs.loc[("P02", 4), "mpg"])
    excluded = read_tsv(out / "exclusions.tsv")
    assert {("P01", 3), ("P02", 4)} <= set(zip(excluded["participant"], excluded["run"]))
    pairs = read_tsv(out / "pairs.tsv")
    p1_condition = runs.loc[("P01", 3), "condition"]
    assert not ((pairs["participant"] == "P01") & pairs["contrast"].str.contains(p1_condition)).any()
    flags = json.loads(stdout)["flags"]
    assert flags["aborted_runs"] == 2 and flags["recovered_runs"] == 1


def test_help_lists_analyze_with_examples(capsys):
    with pytest.raises(SystemExit):
        main(["analyze", "--help"])
    out = capsys.readouterr().out
    assert "driverloop analyze lab-data --out lab-analysis" in out and "--contrast" in out
