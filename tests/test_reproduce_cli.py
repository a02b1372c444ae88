"""``driverloop reproduce``: paired seeds, the summary contract, the report, figures and resuming."""

import numpy as np
import pandas as pd
import pytest

from study.cli import main
from study.headless.report import PAPER_MPG

SUMMARY_CONTRACT = ["scenario", "controller", "seed", "vehicle", "mpg", "fuel_ml", "distance_m", "idle_s", "stops",
                    "red_violations", "collisions", "min_gap_m", "fallbacks", "solve_ms_median", "solve_ms_p95",
                    "scenarios_median"]
ARGS = ["reproduce", "--runs", "2", "--scenarios", "1,2", "--controllers", "ideal,passive,frozen", "--duration",
        "30", "--workers", "1"]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main([*ARGS, "--out", str(out)]) == 0
    return out


def test_summary_has_one_row_per_scenario_controller_seed_and_vehicle(reproduced):
    summary = pd.read_csv(reproduced / "summary.csv")
    assert list(summary.columns[:len(SUMMARY_CONTRACT)]) == SUMMARY_CONTRACT
    assert len(summary) == 2 * 3 * 2 * 3
    assert set(summary["scenario"]) == {"paper-1", "paper-2"}
    assert (summary["red_violations"] == 0).all() and (summary["collisions"] == 0).all()
    assert summary.loc[summary["controller"] == "passive", "solve_ms_median"].gt(0).all()


def test_every_controller_faces_the_same_driver_errors_on_a_seed(reproduced):
    passive = pd.read_parquet(reproduced / "episodes" / "paper-1__passive__seed0001.parquet")
    frozen = pd.read_parquet(reproduced / "episodes" / "paper-1__frozen__seed0001.parquet")
    np.testing.assert_allclose(passive["driver_error_mps2"], frozen["driver_error_mps2"], atol=1e-12)
    ideal = pd.read_parquet(reproduced / "episodes" / "paper-1__ideal__seed0001.parquet")
    assert (ideal["driver_error_mps2"] == 0).all()


def test_report_shows_the_paper_tables_beside_ours(reproduced):
    report = (reproduced / "report.md").read_text()
    assert "paper-1: mpg after 30 s" in report and "paper-2: mpg after 30 s" in report
    assert f"{PAPER_MPG['paper-1']['passive'][0]:.2f}" in report
    assert f"{PAPER_MPG['paper-2']['passive'][2]:.2f}" in report
    assert "Paired differences against passive" in report and "Red-light violations: 0; collisions: 0" in report


def test_reproduce_draws_the_papers_figures(reproduced):
    for name in ("paper-1_runs.png", "paper-1_speeds.png", "paper-1_space_time.png", "paper-2_runs.png"):
        assert (reproduced / name).read_bytes()[:4] == b"\x89PNG"


def test_a_rerun_resumes_without_redoing_finished_episodes(reproduced, capsys):
    before = (reproduced / "summary.csv").read_text()
    assert main([*ARGS, "--out", str(reproduced)]) == 0
    assert "(0 run now)" in capsys.readouterr().out
    assert (reproduced / "summary.csv").read_text() == before


def test_a_resume_over_an_unreadable_meta_file_exits_2_and_keeps_the_episodes(reproduced, capsys):
    meta = reproduced / "meta.json"
    kept, episodes = meta.read_text(), sorted(p.name for p in (reproduced / "episodes").iterdir())
    meta.write_text("{not json")
    try:
        assert main([*ARGS, "--out", str(reproduced)]) == 2
        err = capsys.readouterr().err
        assert "meta.json" in err and "wall_time_s" in err and len(err.strip().splitlines()) == 1
        assert sorted(p.name for p in (reproduced / "episodes").iterdir()) == episodes
    finally:
        meta.write_text(kept)


@pytest.mark.parametrize("argv, named", [
    (["--runs", "0"], "--runs"), (["--runs", "100000"], "--runs"), (["--seed", "-1"], "--seed"),
    (["--seed", str(2**32)], "--seed"), (["--workers", "0"], "--workers"), (["--workers", "100000"], "--workers"),
    (["--controllers", "magic"], "--controllers"),
    (["--scenarios", "nope.toml"], "nope.toml"), (["--set", "world.duration_s=\"x\""], "world.duration_s"),
    (["--set", "nonsense"], "--set"), (["--duration", "-5"], "--duration"), (["--duration", "0.1"], "--duration"),
    (["--scenarios", "1,1"], "distinct names"), (["--label", "../outside"], "--label"), (["--label", "a\"b"], "--label"), (["--label", "x" * 65], "--label"),
])
def test_bad_reproduce_input_exits_2_with_one_line_before_any_episode(argv, named, tmp_path, capsys):
    assert main(["reproduce", "--scenarios", "1", "--controllers", "passive", "--runs", "1", "--duration", "20",
                 *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert named in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "episodes").exists() and not (tmp_path / "outside").exists()


@pytest.mark.parametrize("argv, named", [
    (["--scenarios="], "--scenarios"), (["--scenarios", ","], "--scenarios"),
    (["--scheduler", "notaurl"], "--scheduler"), (["--scheduler", "tcp://"], "--scheduler"),
    (["--scheduler", "http://x:y"], "--scheduler"),
])
def test_an_empty_scenario_list_or_a_malformed_scheduler_exits_2_before_creating_out(argv, named, tmp_path,
                                                                                      capsys):
    argv = ["reproduce", "--runs", "1", "--duration", "20", "--controllers", "passive", *argv]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert named in err and "internal error" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_the_whole_resolved_scenario_is_checked_before_the_first_episode(tmp_path, capsys):
    argv = ["reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "passive,oracle", "--duration", "20",
            "--workers", "1", "--set", 'driver.kind="human"', "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "oracle" in capsys.readouterr().err
    assert not list(tmp_path.rglob("*.json"))


@pytest.mark.parametrize("out", ["taken", "", " "])
def test_an_out_that_names_a_file_or_nothing_exits_2(out, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "taken").write_text("")
    assert main([*ARGS, "--out", out]) == 2
    assert "--out" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["taken"]


def test_two_unnamed_scenario_files_of_one_file_name_keep_their_rows_apart(tmp_path):
    for folder, spacing in (("a", 500.0), ("b", 400.0)):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "road.toml").write_text(f"[world.road]\nlight_spacing_m = {spacing}\n")
    out = tmp_path / "out"
    status = main(["reproduce", "--runs", "1", "--scenarios", f"{tmp_path}/a/road.toml,{tmp_path}/b/road.toml",
                   "--controllers", "passive", "--duration", "20", "--workers", "1", "--out", str(out)])
    assert status == 0
    summary = pd.read_csv(out / "summary.csv")
    assert summary["scenario"].nunique() == 2
    assert len(list((out / "episodes").glob("*.json"))) == 2
