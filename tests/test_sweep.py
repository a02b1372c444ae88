"""``driverloop sweep``: the grid, the local pool, a Dask cluster, and resuming."""

import json
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from study.cli import main
from study.headless.grid import load_grid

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
    tasks = load_grid(grid_file).tasks()
    assert len(tasks) == 1 * 2 * 2 * 2 * 2
    assert {t.name for t in tasks} == {"base:own:paper-1", "base:persistent:paper-1", "slow-target:own:paper-1",
                                         "slow-target:persistent:paper-1"}


def test_a_local_sweep_writes_every_episode_a_summary_and_a_figure(local_sweep):
    summary = pd.read_csv(local_sweep / "summary.csv")
    assert len(summary) == 16 * 3 and summary["scenario"].nunique() == 4
    assert len(list((local_sweep / "episodes").glob("*.parquet"))) == 16
    assert (local_sweep / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    persistent = summary[summary["scenario"].str.contains("persistent") & (summary["controller"] == "passive")]
    own = summary[summary["scenario"].str.contains(":own:") & (summary["controller"] == "passive")]
    assert not persistent["mpg"].reset_index(drop=True).equals(own["mpg"].reset_index(drop=True))


def test_a_dask_cluster_whose_workers_share_no_folder_with_the_client_gives_the_local_pools_numbers(
        grid_file, local_sweep, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")

    def own_folder():  # each worker works in, and keeps its temporary files in, a folder of its own
        import os
        import tempfile

        folder = tempfile.mkdtemp(prefix="worker-")
        os.chdir(folder)
        os.environ["TMPDIR"] = tempfile.tempdir = folder
        return folder

    client_folder = tmp_path / "client"
    client_folder.mkdir()
    monkeypatch.chdir(client_folder)  # the client writes to a relative --out that no worker can resolve
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        worker_folders = client.run(own_folder)
        assert main(["sweep", str(grid_file), "--scheduler", cluster.scheduler_address, "--out", "results"]) == 0
    assert len(set(worker_folders.values())) == 2
    pd.testing.assert_frame_equal(numbers(client_folder / "results"), numbers(local_sweep))
    assert len(list((client_folder / "results" / "episodes").glob("*.parquet"))) == 16
    for folder in worker_folders.values():
        assert not [p for p in Path(folder).rglob("*") if p.suffix in (".json", ".parquet", ".csv")]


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


SMALL = {"controllers": '["passive"]', "seeds": "[0]", "duration_s": "20.0"}
"""A one-episode grid, which each bad grid below changes in one key."""


@pytest.mark.parametrize("key, value, named", [
    ("controllers", '["magic"]', "controllers"),
    ("seeds", "{start = 0, count = 0}", "seeds.count"), ("seeds", "{start = 0, count = 1000000000}", "seeds.count"),
    ("seeds", "{start = -1, count = 2}", "seeds.start"), ("seeds", "[-1]", "seeds"),
    ("drivers", '["nope"]', "nope"), ("drivers", '["a\\"b"]', "drivers"),
    ("drivers", '["../../outside.json"]', "outside.json"), ("drivers", '["persistent", "x/persistent.json"]', "drivers"),
    ("variants", '[{name = "../../outside"}]', "name"), ("variants", '[{name = "a b"}]', "name"),
    ("duration_s", "0.1", "duration_s = 0.1"),
])
def test_a_bad_grid_exits_2_with_one_line_naming_the_key(key, value, named, tmp_path, capsys):
    path = tmp_path / "g.toml"
    path.write_text("".join(f"{k} = {v}\n" for k, v in {**SMALL, key: value}.items()))
    assert main(["sweep", str(path), "--workers", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert named in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists() and not (tmp_path.parent / "outside").exists()


@pytest.mark.parametrize("key, value, named", [
    ("seeds", "[0, 0.5]", "'seeds[1]'"), ("seed_list", "[0]", "unknown key 'seed_list'"),
    ("settings", '["bogus.key=1"]', "'settings[0]'"),
    ("settings", '["controller.target.accel_mps2=1.0", "nokey"]', "'settings[1]'"),
    ("variants", '[{name = "a"}, {name = "v", settings = ["world.nokey=1"]}]', "'variants[1].settings[0]'"),
    ("variants", '[{name = "a"}, {name = "v", settings = ["x=not toml"]}]', "'variants[1].settings[0]'"),
])
def test_a_bad_grid_entry_is_named_by_its_key_in_the_grid_file(key, value, named, tmp_path, capsys):
    path = tmp_path / "g.toml"
    path.write_text("".join(f"{k} = {v}\n" for k, v in {**SMALL, key: value}.items()))
    assert main(["sweep", str(path), "--workers", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {named}" in err and "--set" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address", ["notaurl", "tcp://", "http://x:y", "tcp://host:port", "tcp://:8786",
                                     "tcp://host:99999"])
def test_a_malformed_scheduler_address_exits_2_before_creating_out(address, grid_file, tmp_path, capsys):
    assert main(["sweep", str(grid_file), "--scheduler", address, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--scheduler" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("workers", ["0", "100000"])
def test_a_sweep_with_workers_out_of_bounds_exits_2(grid_file, workers, tmp_path, capsys):
    assert main(["sweep", str(grid_file), "--workers", workers, "--out", str(tmp_path)]) == 2
    assert "--workers" in capsys.readouterr().err


def test_a_driver_file_whose_path_holds_a_quote_reaches_the_scenario_intact(tmp_path):
    folder = tmp_path / 'we"ird\\dir'
    folder.mkdir()
    (folder / "mine.json").write_text((Path(__file__).parents[1] / "data" / "profiles" / "persistent.json").read_text())
    grid = tmp_path / "g.toml"
    grid.write_text(f'controllers = ["passive"]\nseeds = [0]\nduration_s = 20.0\n'
                    f'drivers = [{json.dumps(str(folder / "mine.json"))}]\n')
    assert main(["sweep", str(grid), "--workers", "1", "--out", str(tmp_path / "o")]) == 0
    summary = pd.read_csv(tmp_path / "o" / "summary.csv")
    assert set(summary["scenario"]) == {"base:mine:paper-1"}


def test_an_unreachable_scheduler_exits_2(grid_file, tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr("study.scheduler.CONNECT_TIMEOUT_S", 2.0)  # keep the test fast (the default is 10 s)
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
