"""Metadata is as readable as the data it describes: JSON files get the same permissions as the TSVs beside them."""

import os
import stat

import pytest

from study.cli import main


@pytest.fixture
def lab_umask():
    """The usual umask of a lab account: group and others may read, not write."""
    previous = os.umask(0o022)
    yield
    os.umask(previous)


def mode(path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_sidecars_profiles_and_result_json_files_are_0644_like_the_tsvs_under_umask_022(lab_umask, tmp_path):
    lab = tmp_path / "lab"
    protocol = tmp_path / "passive.toml"  # two short blocks without advice: a session in seconds
    protocol.write_text('counterbalance = "fixed"\nlead_vehicle_gap_m = 0.0\n'
                        '[practice]\nname = "practice"\ncondition = "passive"\n'
                        '[[blocks]]\nname = "b"\ncondition = "passive"\n')
    assert main(["session", "--participant", "P1", "--headless", "--synthetic", "markov:paper-scenario-1",
                 "--protocol", str(protocol), "--duration", "5", "--out", str(lab)]) == 0
    folder = lab / "sub-P1" / "ses-1" / "beh"
    sidecars, tsvs = sorted(folder.glob("*_beh.json")), sorted(folder.glob("*.tsv"))
    assert len(sidecars) == 2 and len(tsvs) == 6
    session_profile = folder / "sub-P1_ses-1_profile.json"

    profile = tmp_path / "profiles" / "p1.json"
    assert main(["fit", str(lab / "sub-P1"), "--bins", "-0.3,-0.15,0,0.15,0.3", "-o", str(profile)]) == 0

    results = tmp_path / "results"
    assert main(["reproduce", "--runs", "1", "--duration", "5", "--scenarios", "1", "--controllers", "passive",
                 "--workers", "1", "--out", str(results)]) == 0
    result_json = sorted(results.rglob("*.json"))
    assert results / "meta.json" in result_json

    files = [*sidecars, *tsvs, session_profile, profile, *result_json]
    assert {path.name: oct(mode(path)) for path in files} == {path.name: oct(0o644) for path in files}
    assert not [p for p in tmp_path.rglob("*.tmp")]  # no temporary file of the atomic writer is left
