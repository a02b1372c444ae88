"""Headless lab sessions end to end: the recording, its sidecars, the hot-plug pause and a crash.

The module's session shows the legacy advice (``--advice legacy``: the population's bins
and the error against the advice, no response), so that its step log and estimate can
be checked against the paper's bins; the followable advice has its own tests
(tests/test_followable_session.py)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pygame
import pytest

from drivermodel.personal import PersonalDriverModel
from drivermodel.profile import load_profile
from study.cli import main
from study.lab import session as lab_session
from study.lab.block_setup import set_up_block
from study.lab.hud import Hud
from study.lab.inputs import Pedals
from study.lab.live import BlockDrive, LiveSettings
from study.lab.protocol import load_protocol
from study.recording.bids import STEP_LOG, RunName
from study.recording.columns import BEH_COLUMNS, FRAME_COLUMNS
from study.recording.protocol import Block
from study.recording.recorder import RunRecorder

SIDECAR_FIELDS = ("participant", "session", "run", "block", "condition", "group", "protocol", "seed", "scenario",
                  "software_version", "input", "profile_before", "profile_after", "dropped_frames", "late_solves",
                  "status", "started", "ended")


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    out = tmp_path_factory.mktemp("lab")
    status = main(["session", "--participant", "P04", "--headless", "--synthetic", "markov:over-correcting",
                   "--advice", "legacy", "--duration", "15", "--screenshot", str(out / "shots"), "--out", str(out)])
    return out, status


def runs(folder: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*_beh.json"))]


def test_a_headless_session_records_every_block_in_the_counterbalanced_order(session):
    out, status = session
    assert status == 0
    folder = out / "sub-P04" / "ses-1" / "beh"
    sidecars = runs(folder)
    protocol = load_protocol("default")
    group, order = protocol.order_for(4)
    assert [s["block"] for s in sidecars] == ["practice"] + [b.name for b in order]
    assert [s["run"] for s in sidecars] == list(range(1, len(order) + 2)) and all(s["group"] == group for s in sidecars)
    for s in sidecars:
        assert set(SIDECAR_FIELDS) <= set(s) and s["status"] == "complete" and s["late_solves"] == 0
        assert s["input"]["driver"] == "markov:over-correcting" and s["participant"] == "P04"


def test_each_runs_sidecar_records_its_position_in_the_session_and_whether_it_is_the_practice(session):
    out, _ = session
    first = [s for s in runs(out / "sub-P04" / "ses-1" / "beh") if s["run"] <= 4]
    assert [(s["block"] == "practice", s["position"], s["practice"]) for s in first] == [
        (True, 0, True), (False, 1, False), (False, 2, False), (False, 3, False)]
    assert not any("error_scale" in s for s in first)  # no effect planted: the sidecar is as before


def test_the_step_log_holds_the_contract_columns_and_the_measured_error(session):
    out, _ = session
    beh = pd.read_csv(out / "sub-P04" / "ses-1" / "beh" / "sub-P04_ses-1_task-ecodrive_run-2_beh.tsv", sep="\t")
    assert list(beh.columns) == list(BEH_COLUMNS) and len(beh) == 30  # 15 s of 0.5 s steps
    np.testing.assert_allclose(beh["error_mps2"], beh["applied_control_mps2"] - beh["advised_control_mps2"],
                               atol=1e-5)
    edges = np.array([-0.3, -0.225, -0.075, 0.075, 0.225, 0.3])
    assert np.all(np.searchsorted(edges[1:-1], beh["error_mps2"], side="right") == beh["error_bin"])
    assert (beh["fuel_ml"] > 0).all() and beh["onset_s"].diff().dropna().round(6).eq(0.5).all()
    frames = pd.read_csv(out / "sub-P04" / "ses-1" / "beh" / "sub-P04_ses-1_task-ecodrive_run-2_frames.tsv", sep="\t")
    assert list(frames.columns) == list(FRAME_COLUMNS) and len(frames) == 15 * 60


def test_the_participants_profile_is_fitted_and_the_estimate_moves_towards_them(session):
    out, _ = session
    folder = out / "sub-P04" / "ses-1" / "beh"
    profile = load_profile(folder / "sub-P04_ses-1_profile.json")
    assert profile.driver_id == "P04" and profile.n_samples == 3 * 30  # the three experimental blocks
    last = runs(folder)[-1]
    truth = load_profile("over-correcting").chain.transition
    before, after = np.array(runs(folder)[0]["profile_before"]["Q"]), np.array(last["profile_after"]["Q"])
    tv = lambda q: 0.5 * np.abs(q - truth).sum(axis=1)[1:4].max()
    assert tv(after) < tv(before)
    assert main(["fit", str(out / "sub-P04"), "--bins", "-0.3,-0.15,0,0.15,0.3", "-o", str(out / "refit.json")]) == 0


def within_block_transitions(beh_tsv: Path, n: int) -> np.ndarray:
    """Transitions a -> b between consecutive steps of one block, counted from its step log."""
    bins = pd.read_csv(beh_tsv, sep="\t")["error_bin"].dropna().astype(int).to_numpy()
    counts = np.zeros((n, n))
    np.add.at(counts, (bins[:-1], bins[1:]), 1.0)
    return counts


def test_the_estimator_counts_transitions_only_within_each_block(session):
    out, _ = session
    folder = out / "sub-P04" / "ses-1" / "beh"
    sidecars = runs(folder)
    expected = np.zeros((5, 5))
    for sidecar in sidecars:
        beh = folder / RunName("P04", 1, sidecar["run"]).file(STEP_LOG)
        expected += within_block_transitions(beh, 5)
        np.testing.assert_array_equal(sidecar["profile_after"]["counts"], expected)
    for earlier, later in zip(sidecars, sidecars[1:]):
        assert later["profile_before"]["counts"] == earlier["profile_after"]["counts"]


def test_the_profile_is_fitted_from_this_sessions_advised_experimental_blocks_only(session):
    out, _ = session
    folder = out / "sub-P04" / "ses-1" / "beh"
    profile = load_profile(folder / "sub-P04_ses-1_profile.json")
    advised = [s["run"] for s in runs(folder) if 1 < s["run"] <= 5 and s["condition"] != "none"]
    assert len(advised) == 3 and profile.sources == [str(folder / RunName("P04", 1, r).file(STEP_LOG)) for r in advised]
    counts = sum(within_block_transitions(Path(source), 5) for source in profile.sources)
    np.testing.assert_array_equal(profile.counts, counts)


def test_screenshots_of_the_hud_are_saved(session):
    out, _ = session
    shots = sorted((out / "shots").glob("*.png"))
    assert any("instructions" in p.name for p in shots) and any("summary" in p.name for p in shots)
    assert any(p.name.endswith("_0000s.png") for p in shots)


def test_a_second_session_run_never_overwrites_the_first(session):
    out, _ = session
    folder = out / "sub-P04" / "ses-1" / "beh"
    before = {p.name: p.read_bytes() for p in folder.glob("*_run-1_*")}
    assert main(["session", "--participant", "P04", "--headless", "--synthetic", "human", "--duration", "2",
                 "--out", str(out)]) == 0
    assert {p.name: p.read_bytes() for p in folder.glob("*_run-1_*")} == before
    per_session = len(load_protocol("default").blocks) + 1
    assert len(runs(folder)) == 2 * per_session
    later = sorted((s for s in runs(folder) if s["run"] > per_session), key=lambda s: s["run"])
    assert [s["position"] for s in later] == list(range(per_session))  # a new session's order
    second = load_profile(folder / "sub-P04_ses-1_profile-2.json")  # from this invocation's blocks only
    assert second.sources == [str(folder / RunName("P04", 1, s["run"]).file(STEP_LOG)) for s in later
                              if s["run"] > per_session + 1 and s["condition"] != "none"]


class UnpluggedSource:
    """A joystick that is lost at frame 60 and comes back at frame 120."""

    name = "joystick"
    LOST, BACK = pygame.USEREVENT + 1, pygame.USEREVENT + 2

    def __init__(self):
        self.frames, self.connected = 0, True

    def read(self, frame):
        self.frames += 1
        if self.frames == 60:
            pygame.event.post(pygame.event.Event(self.LOST))
        if self.frames == 120:
            pygame.event.post(pygame.event.Event(self.BACK))
        return Pedals(0.3, 0.0) if self.connected else None

    def handle_event(self, event):
        if event.type == self.LOST:
            self.connected = False
            return "lost"
        if event.type == self.BACK:
            self.connected = True
            return "returned"
        return None

    def describe(self):
        return {"device": "test joystick"}


def test_losing_the_device_pauses_the_block_and_its_return_resumes_it(tmp_path, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    block = Block(name="unplugged", condition="none", duration_s=3.0)
    recorder = RunRecorder(tmp_path, "P9", 1, 1, {})
    hud = Hud((640, 360))
    population = load_profile("paper-scenario-1")
    learner = PersonalDriverModel(population.bins, population.chain.transition)
    drive = BlockDrive(block, set_up_block(block, "paper-scenario-1", ()), UnpluggedSource(), hud, recorder, learner,
                       LiveSettings(realtime=False), lead_gap_m=0.0)
    result = drive.run(lambda: False)
    recorder.close(result.status)
    pygame.quit()
    events = pd.read_csv(tmp_path / "sub-P9_ses-1_task-ecodrive_run-1_events.tsv", sep="\t")
    assert ["device_lost", "device_returned"] == [t for t in events["trial_type"] if t.startswith("device")]
    frames = pd.read_csv(tmp_path / "sub-P9_ses-1_task-ecodrive_run-1_frames.tsv", sep="\t")
    paused = frames[frames["paused"] == 1]
    assert 50 <= len(paused) <= 70 and paused["onset_s"].nunique() == 1  # time stands still while unplugged
    assert result.status == "complete" and len(frames) - len(paused) == 3 * 60


class EscAt:
    """The session's own input source, with the participant pressing Esc at one frame."""

    def __init__(self, source, frame: int):
        self.source, self.at, self.name = source, frame, source.name

    def read(self, frame):
        if frame.frame == self.at:
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE))
        return self.source.read(frame)

    def handle_event(self, event):
        return self.source.handle_event(event)

    def describe(self):
        return self.source.describe()


def test_a_participant_pressing_esc_ends_the_session_normally_with_the_run_marked_aborted(tmp_path, monkeypatch,
                                                                                        capsys):
    protocol = tmp_path / "no-advice.toml"
    protocol.write_text('counterbalance = "fixed"\nlead_vehicle_gap_m = 0.0\n'
                        '[practice]\nname = "practice"\ncondition = "none"\nduration_s = 3.0\n'
                        '[[blocks]]\nname = "b"\ncondition = "none"\nduration_s = 3.0\n')
    real = lab_session.make_source
    monkeypatch.setattr(lab_session, "make_source", lambda *args: EscAt(real(*args), 60))
    assert main(["session", "--participant", "P06", "--headless", "--synthetic", "human", "--protocol", str(protocol),
                 "--out", str(tmp_path)]) == 0
    sidecars = runs(tmp_path / "sub-P06" / "ses-1" / "beh")
    assert [(s["block"], s["status"], s["ended_by"]) for s in sidecars] == [("practice", "aborted", "participant")]
    assert sidecars[0]["beh_rows"] == 2  # Esc one second (60 frames) into the block
    assert "ended the session (Esc) in block practice" in capsys.readouterr().out


def test_a_sigkill_loses_at_most_the_last_second_and_recover_makes_the_run_fitable(tmp_path):
    protocol = tmp_path / "one-block.toml"
    protocol.write_text('counterbalance = "fixed"\nlead_vehicle_gap_m = 0.0\n'
                        '[practice]\nname = "practice"\ncondition = "passive"\nduration_s = 60.0\n'
                        '[[blocks]]\nname = "b"\ncondition = "passive"\n')
    cmd = [str(Path(sys.executable).with_name("driverloop")), "session", "--participant", "P05", "--headless",
           "--synthetic", "markov:paper-scenario-1", "--realtime", "--protocol", str(protocol), "--out", str(tmp_path)]
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    process = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    beh = tmp_path / "sub-P05" / "ses-1" / "beh" / "sub-P05_ses-1_task-ecodrive_run-1_beh.tsv"
    seen, deadline = [], time.monotonic() + 90
    while time.monotonic() < deadline:
        rows = beh.read_text().count("\n") - 1 if beh.exists() else 0
        seen.append((time.monotonic(), rows))
        if rows >= 12:  # six seconds into the block
            break
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    killed_at = time.monotonic()
    process.wait(timeout=30)
    rows_a_second_before = max(r for t, r in seen if t <= killed_at - 1.0)
    kept = pd.read_csv(beh, sep="\t")
    assert rows_a_second_before >= 8 and len(kept) >= rows_a_second_before
    sidecar = beh.with_name(beh.name.replace("_beh.tsv", "_beh.json"))
    assert json.loads(sidecar.read_text())["status"] == "running"
    assert main(["recover", str(tmp_path / "sub-P05")]) == 0
    assert json.loads(sidecar.read_text())["status"] == "aborted"
    assert main(["fit", str(tmp_path / "sub-P05"), "--bins", "-0.3,-0.15,0,0.15,0.3", "-o",
                 str(tmp_path / "p.json")]) == 0


def test_a_planted_error_scale_reaches_the_participant_of_its_conditions_blocks_and_their_sidecars(tmp_path,
                                                                                                 monkeypatch):
    path = tmp_path / "two.toml"
    path.write_text('counterbalance = "fixed"\nlead_vehicle_gap_m = 0.0\n'
                    '[practice]\nname = "practice"\ncondition = "none"\nduration_s = 2.0\n'
                    '[[blocks]]\nname = "b"\ncondition = "none"\nduration_s = 2.0\n'
                    '[[blocks]]\nname = "c"\ncondition = "passive"\nduration_s = 2.0\n')
    protocol = load_protocol(str(path))
    made, real = [], lab_session.make_participant
    monkeypatch.setattr(lab_session, "make_participant",
                        lambda *args, **kwargs: made.append(kwargs["error_scale"]) or real(*args, **kwargs))
    live = LiveSettings(realtime=False, population_profile=protocol.population_profile,
                        planner_settings=protocol.planner_settings, advice=protocol.advice,
                        preview_s=protocol.preview_s)
    lab_session.run_session(lab_session.SessionOptions(
        participant="P08", session=1, out=tmp_path / "lab", protocol=protocol, protocol_source=str(path),
        headless=True, synthetic="pedal", input_kind="keyboard", device=0, calibration_file=tmp_path / "none.json",
        duration_s=None, live=live, error_scale=(("passive", 2.5),)))
    sidecars = runs(tmp_path / "lab" / "sub-P08" / "ses-1" / "beh")
    assert made == [1.0, 1.0, 2.5]
    assert [(s["condition"], s["error_scale"]) for s in sidecars] == [("none", 1.0), ("none", 1.0), ("passive", 2.5)]
