"""Resuming ``reproduce`` and ``sweep``: an episode is kept only if it was recorded with the same configuration."""

import json

import pandas as pd
import pytest

from study.cli import main

QUICK = ["reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "passive", "--duration", "20",
         "--workers", "1"]
ACCEL = "controller.target.accel_mps2"
TIMING = ["solve_ms_median", "solve_ms_p95"]


def numbers(folder) -> pd.DataFrame:
    return pd.read_csv(folder / "summary.csv").drop(columns=TIMING)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("recorded")
    assert main([*QUICK, "--out", str(out)]) == 0
    return out


@pytest.fixture
def folder(recorded, tmp_path):
    """A copy of a finished reproduction, for a test to rerun into."""
    copy = tmp_path / "out"
    for path in recorded.rglob("*"):
        if path.is_file():
            (copy / path.relative_to(recorded)).parent.mkdir(parents=True, exist_ok=True)
            (copy / path.relative_to(recorded)).write_bytes(path.read_bytes())
    return copy


def test_each_episode_records_its_resolved_configuration(recorded):
    record = json.loads((recorded / "episodes" / "paper-1__passive__seed0000.json").read_text())
    assert record["configuration"]["seed"] == 0
    assert record["configuration"]["scenario"]["world"]["duration_s"] == 20
    assert record["configuration"]["scenario"]["controller"]["name"] == "passive"
    assert len(record["configuration_hash"]) == 64


def test_resume_refuses_episodes_recorded_with_other_settings(folder, capsys):
    kept = (folder / "summary.csv").read_text()
    assert main([*QUICK, "--set", f"{ACCEL}=1.0", "--out", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{ACCEL}=" in err and "1.0" in err and "--overwrite" in err
    assert (folder / "summary.csv").read_text() == kept


def test_resume_refuses_a_changed_duration_naming_world_duration(folder, capsys):
    assert main([*QUICK[:-4], "--duration", "25", "--workers", "1", "--out", str(folder)]) == 2
    assert "world.duration_s=20" in capsys.readouterr().err


def test_overwrite_reruns_the_episodes_whose_settings_changed(folder, tmp_path):
    assert main([*QUICK, "--set", f"{ACCEL}=1.0", "--overwrite", "--out", str(folder)]) == 0
    fresh = tmp_path / "fresh"
    assert main([*QUICK, "--set", f"{ACCEL}=1.0", "--out", str(fresh)]) == 0
    pd.testing.assert_frame_equal(numbers(folder), numbers(fresh))
    record = json.loads((folder / "episodes" / "paper-1__passive__seed0000.json").read_text())
    assert record["configuration"]["scenario"]["controller"]["target"]["accel_mps2"] == 1.0


def test_resume_refuses_records_of_an_older_driverloop_without_a_hash(folder, capsys):
    path = folder / "episodes" / "paper-1__passive__seed0000.json"
    record = json.loads(path.read_text())
    path.write_text(json.dumps({"task": record["task"], "records": record["records"], "events": []}))
    assert main([*QUICK, "--out", str(folder)]) == 2
    assert "older driverloop without a configuration hash" in capsys.readouterr().err


def test_a_record_that_is_not_json_is_refused_and_overwrite_reruns_it(folder, capsys):
    path = folder / "episodes" / "paper-1__passive__seed0000.json"
    path.write_text("{not json")
    assert main([*QUICK, "--out", str(folder)]) == 2
    assert "is not an episode record" in capsys.readouterr().err
    assert main([*QUICK, "--overwrite", "--out", str(folder)]) == 0
    assert "configuration_hash" in json.loads(path.read_text())


def test_resume_refuses_episodes_of_another_software_version(folder, capsys, monkeypatch):
    monkeypatch.setattr("study.headless.tasks.software_version", lambda: "99.0")
    assert main([*QUICK, "--out", str(folder)]) == 2
    assert "software_version" in capsys.readouterr().err


def test_a_resumed_reproduction_adds_the_earlier_wall_time(folder):
    earlier = json.loads((folder / "meta.json").read_text())["wall_time_s"]
    assert main([*QUICK, "--runs", "2", "--out", str(folder)]) == 0
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["episodes_run"] == 1 and meta["wall_time_s"] > earlier


def test_sweep_resume_refuses_a_changed_variant(tmp_path, capsys):
    grid = tmp_path / "grid.toml"
    text = 'controllers = ["passive"]\nseeds = [0]\nduration_s = 20.0\n[[variants]]\nname = "v"\nsettings = [{}]\n'
    grid.write_text(text.format(f'"{ACCEL}=2.0"'))
    assert main(["sweep", str(grid), "--workers", "1", "--out", str(tmp_path / "out")]) == 0
    grid.write_text(text.format(f'"{ACCEL}=1.0"'))
    assert main(["sweep", str(grid), "--workers", "1", "--out", str(tmp_path / "out")]) == 2
    assert f"{ACCEL}=2.0" in capsys.readouterr().err
    assert main(["sweep", str(grid), "--workers", "1", "--overwrite", "--out", str(tmp_path / "out")]) == 0


def test_a_resume_over_an_unreadable_trajectory_exits_2_before_rewriting_anything(folder, capsys):
    trajectory = folder / "episodes" / "paper-1__passive__seed0000.parquet"
    trajectory.write_bytes(b"PAR1 not really")
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    assert main([*QUICK, "--out", str(folder)]) == 2
    err = capsys.readouterr().err
    assert trajectory.name in err and "--overwrite" in err and len(err.strip().splitlines()) == 1
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before
    assert main([*QUICK, "--overwrite", "--out", str(folder)]) == 0
    assert len(pd.read_parquet(trajectory)) > 0


def test_a_resume_over_a_deeply_nested_meta_file_exits_2_naming_it(folder, capsys):
    (folder / "meta.json").write_text("[" * 100_000 + "]" * 100_000)
    assert main([*QUICK, "--out", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "meta.json" in err and "internal error" not in err and len(err.strip().splitlines()) == 1
