"""``driverloop sweep``: the grid, the local pool, a Dask cluster, and resuming."""

import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from study.cli import main
from study.sweep import load_grid

GRID = """
scenarios = ["paper-1"]
controllers = ["ideal", "passive"]
drivers = ["", "persistent"]
seeds = [3, 4]
duration_s = 20.0

[[variants]]
name = "base"

[[variants]]
name = "slow-target"
settings = ["controller.target.accel_mps2=1.0"]
"""
TIMING = ["solve_ms_median", "solve_ms_p95"]


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "grid.toml"
    path.write_text(GRID)
    return path


@pytest.fixture(scope="module")
def local_sweep(grid_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    assert main(["sweep", str(grid_file), "--workers", "2", "--out", str(out)]) == 0
    return out


def numbers(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "summary.csv").drop(columns=TIMING)


def test_the_grid_is_every_combination(grid_file, tmp_path):
    tasks = load_grid(grid_file).tasks(tmp_path)
    assert len(tasks) == 1 * 2 * 2 * 2 * 2
    assert {t.label for t in tasks} == {"base:own:paper-1", "base:persistent:paper-1", "slow-target:own:paper-1",
                                         "slow-target:persistent:paper-1"}


def test_a_local_sweep_writes_every_episode_a_summary_and_a_figure(local_sweep):
    summary = pd.read_csv(local_sweep / "summary.csv")
    assert len(summary) == 16 * 3 and summary["scenario"].nunique() == 4
    assert len(list((local_sweep / "episodes").glob("*.parquet"))) == 16
    assert (local_sweep / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    persistent = summary[summary["scenario"].str.contains("persistent") & (summary["controller"] == "passive")]
    own = summary[summary["scenario"].str.contains(":own:") & (summary["controller"] == "passive")]
    assert not persistent["mpg"].reset_index(drop=True).equals(own["mpg"].reset_index(drop=True))


def test_a_dask_cluster_gives_the_same_numbers_as_the_local_pool(grid_file, local_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert main(["sweep", str(grid_file), "--scheduler", cluster.scheduler_address, "--out", str(tmp_path)]) == 0
    pd.testing.assert_frame_equal(numbers(tmp_path), numbers(local_sweep))


def test_an_interrupted_sweep_resumes_without_redoing_finished_episodes(grid_file, local_sweep, tmp_path):
    exe = Path(sys.executable).with_name("driverloop")
    process = subprocess.Popen([str(exe), "sweep", str(grid_file), "--workers", "1", "--out", str(tmp_path)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((tmp_path / "episodes").glob("*.json"))) < 3:
        time.sleep(0.1)
    process.kill()
    process.wait(timeout=30)
    finished = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "episodes").glob("*.json")}
    assert 3 <= len(finished) < 16
    assert main(["sweep", str(grid_file), "--workers", "1", "--out", str(tmp_path)]) == 0
    assert all((tmp_path / "episodes" / name).stat().st_mtime_ns == mtime for name, mtime in finished.items())
    pd.testing.assert_frame_equal(numbers(tmp_path), numbers(local_sweep))


@pytest.mark.parametrize("text, named", [('controllers = ["magic"]\n', "controllers"),
                                         ('seeds = {start = 0, count = 0}\n', "seeds.count"),
                                         ('drivers = ["nope"]\n', "nope")])
def test_a_bad_grid_exits_2_naming_the_key(text, named, tmp_path, capsys):
    path = tmp_path / "g.toml"
    path.write_text(text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    assert named in capsys.readouterr().err


def test_an_unreachable_scheduler_exits_2(grid_file, tmp_path, capsys):
    assert main(["sweep", str(grid_file), "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path)]) == 2
    assert "--scheduler" in capsys.readouterr().err


def test_bench_reports_every_backend_in_its_json_contract(capsys):
    import json

    assert main(["bench", "--problems", "12", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["problems"] == 12 and doc["scenarios"] >= 1
    names = {b["name"] for b in doc["backends"]}
    assert {"smpc", "sqp", "ipopt-cold", "ipopt-warm"} <= names
    for b in doc["backends"]:
        assert {"name", "median_ms", "p95_ms", "speedup_vs_ipopt_cold", "speedup_vs_ipopt_warm",
                "max_rel_objective_diff"} <= set(b)
    cold = next(b for b in doc["backends"] if b["name"] == "ipopt-cold")
    assert cold["speedup_vs_ipopt_cold"] == 1.0 and cold["max_rel_objective_diff"] == 0.0
