"""Headless sessions with the followable advice and HUD participants (docs/design.md §11).

Four short sessions (a 20 s practice, then a 20 s personalised block) run side by side:
the keyboard, pedal and perfect participants with the followable advice, and the pedal
participant with ``--advice legacy``.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from drivermodel.bins import ErrorBins
from drivermodel.personal import PlanningModel, StepReading
from drivermodel.profile import load_profile
from sim.messages import DriverResponse
from sim.vehicle import resistance_mps2
from study.cli import main
from study.lab import session as lab_session
from study.lab.cue import CUES
from study.lab.inputs import KeyboardInput
from study.lab.learning import BlockLearning
from study.lab.planner import DriverModelInUse
from study.recording.bids import EVENTS, FRAMES, STEP_LOG, RunName
from study.recording.columns import BEH_COLUMNS
from study.scenario import load_scenario

PROTOCOL = ('counterbalance = "fixed"\n'
            '[practice]\nname = "practice"\ncondition = "passive"\nseed = 100\nduration_s = 20.0\n'
            '[[blocks]]\nname = "personalised"\ncondition = "personalised"\nseed = 1\nduration_s = 20.0\n')
SESSIONS = {"keyboard": ("--synthetic", "keyboard", "--keyboard-mode", "ramp"), "pedal": ("--synthetic", "pedal"),
            "perfect": ("--synthetic", "perfect"), "legacy": ("--synthetic", "pedal", "--advice", "legacy")}
NEW_COLUMNS = ("advised_band_low_mps", "advised_band_high_mps", "preview_s", "cue", "residual_mps2", "saturated",
               "driver_model")
PAPER_BINS = [-0.3, -0.15, 0.0, 0.15, 0.3]
FRAME_RATE = 60


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    """Each session's folder, recorded by ``driverloop session`` (all four run at once)."""
    root = tmp_path_factory.mktemp("followable")
    protocol = root / "short.toml"
    protocol.write_text(PROTOCOL)
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    command = [str(Path(sys.executable).with_name("driverloop")), "session", "--participant", "P03", "--headless",
               "--protocol", str(protocol), "--window", "640x360"]
    running = {name: subprocess.Popen([*command, *flags, "--out", str(root / name)], env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for name, flags in SESSIONS.items()}
    finished = {name: process.communicate(timeout=300) for name, process in running.items()}
    for name, process in running.items():
        assert process.returncode == 0, finished[name][1]
    return {name: root / name / "sub-P03" / "ses-1" / "beh" for name in SESSIONS}


def sidecars(folder: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*_beh.json"))]


def steps(folder: Path, run: int) -> pd.DataFrame:
    return pd.read_csv(folder / RunName("P03", 1, run).file(STEP_LOG), sep="\t")


@pytest.mark.parametrize("name", ["keyboard", "pedal", "perfect"])
def test_hud_participants_complete_a_session_that_records_the_advice_shown_and_the_learner(sessions, name):
    folder = sessions[name]
    runs = sidecars(folder)
    assert [(s["block"], s["status"]) for s in runs] == [("practice", "complete"), ("personalised", "complete")]
    for run in runs:
        assert run["advice"] == "followable" and run["preview_s"] == 2.0 and run["input"]["driver"] == name
        assert set(run["response_model"]) >= {"delay_s", "lag_s", "gain", "delay_sd_s", "lag_sd_s", "gain_sd"}
        assert isinstance(run["bins_source"], str) and isinstance(run["personal_model_events"], list)
        assert run["driver_model_at_end"] in ("population", "personal") and 0 <= run["saturated_share"] <= 1
        assert run["profile_after"]["bins_mps2"] == runs[-1]["bins_mps2"]  # the bins Q-hat is on, said
    assert runs[0]["bins_source"].startswith("population") and runs[1]["bins_source"].startswith("practice")
    beh = steps(folder, 2)
    assert list(beh.columns) == list(BEH_COLUMNS) and set(NEW_COLUMNS) <= set(beh.columns) and len(beh) == 40
    assert set(beh["cue"]) <= set(CUES) and set(beh["driver_model"]) <= {"population", "personal"}


@pytest.mark.parametrize("name", ["keyboard", "pedal", "perfect"])
def test_the_followable_marker_lies_within_its_band(sessions, name):
    for run in (1, 2):
        beh = steps(sessions[name], run)
        assert (beh["preview_s"] == 2.0).all()
        assert (beh["advised_band_low_mps"] <= beh["advised_speed_mps"] + 1e-4).all()
        assert (beh["advised_speed_mps"] <= beh["advised_band_high_mps"] + 1e-4).all()


def test_the_gates_switches_are_events_and_sidecar_entries_alike(sessions):
    for name in ("keyboard", "pedal", "perfect"):
        for run in sidecars(sessions[name]):
            events = pd.read_csv(sessions[name] / RunName("P03", 1, run["run"]).file(EVENTS),
                                 sep="\t")
            switches = events[events["trial_type"] == "personal_model"]
            assert len(switches) == len(run["personal_model_events"])
            for switch, onset in zip(run["personal_model_events"], switches["onset"]):
                assert switch["model"] in ("population", "personal") and switch["onset_s"] == pytest.approx(onset)
                assert {"step", "population_mse", "personal_mse"} <= set(switch)


def test_the_perfect_follower_leaves_no_residual_and_never_saturates(sessions):
    folder = sessions["perfect"]
    for run in sidecars(folder):
        beh = steps(folder, run["run"])
        np.testing.assert_allclose(beh["residual_mps2"], 0.0, atol=1e-9)
        assert run["saturated_share"] == 0.0 and (beh["saturated"] == 0).all()


def test_the_legacy_marker_is_the_speed_one_step_of_advice_gives(sessions):
    """Eq. 1 from the recorded speed and advice: v + dt (u - resistance(v)), at least 0."""
    vehicle = load_scenario("paper-1").world.vehicle
    for run in (1, 2):
        beh = steps(sessions["legacy"], run)
        expected = [max(v + 0.5 * (u - resistance_mps2(v, vehicle)), 0.0)
                    for v, u in zip(beh["speed_mps"], beh["advised_control_mps2"])]
        np.testing.assert_allclose(beh["advised_speed_mps"], expected, rtol=1e-5, atol=1e-5)
        assert beh[["advised_band_low_mps", "advised_band_high_mps", "preview_s"]].isna().all().all()
        assert set(beh["cue"]) <= set(CUES)


def test_legacy_advice_keeps_the_population_bins_and_identifies_no_response(sessions):
    folder = sessions["legacy"]
    for run in sidecars(folder):
        assert run["advice"] == "legacy" and run["preview_s"] is None
        assert run["bins_source"] == "population:paper-scenario-1" and run["bins_mps2"] == PAPER_BINS
        model = run["response_model"]
        assert (model["delay_s"], model["lag_s"], model["gain"]) == (0.0, 0.0, 1.0)
        assert run["personal_model_events"] == [] and run["driver_model_at_end"] == "population"
        beh = steps(folder, run["run"])
        edges = np.array(PAPER_BINS)
        bins = np.searchsorted((edges[:-1] + edges[1:]) / 2, beh["error_mps2"], side="right")
        np.testing.assert_array_equal(bins, beh["error_bin"])
        np.testing.assert_allclose(beh["residual_mps2"], beh["error_mps2"], atol=1e-9)
        assert (beh["driver_model"] == "population").all()


def test_the_profile_is_fitted_on_the_bins_the_learner_ended_on_and_records_the_response(sessions):
    for name in ("keyboard", "legacy"):
        folder = sessions[name]
        last = sidecars(folder)[-1]
        profile = load_profile(folder / "sub-P03_ses-1_profile.json")
        np.testing.assert_allclose(profile.bins.values_mps2, last["bins_mps2"])
        assert profile.extra["response_model"] == last["response_model"]
        assert profile.extra["bins_source"] == last["bins_source"]
        assert profile.n_samples == 40  # the personalised block's steps; the practice is left out


def test_the_keyboard_participants_throttle_never_rises_faster_than_the_keys_ramp(sessions):
    press_per_frame = KeyboardInput().press / FRAME_RATE
    assert sidecars(sessions["keyboard"])[0]["keyboard_mode"] == "ramp"
    pressed = 0.0
    for run in (1, 2):
        frames = pd.read_csv(sessions["keyboard"] / RunName("P03", 1, run).file(FRAMES), sep="\t")
        assert frames["throttle"].diff().dropna().max() <= press_per_frame + 1e-5
        pressed = max(pressed, frames["throttle"].max())
    assert pressed > 0


NO_ADVICE = ('counterbalance = "fixed"\nlead_vehicle_gap_m = 0.0\n'
             '[practice]\nname = "practice"\ncondition = "none"\nduration_s = 6.0\n'
             '[[blocks]]\nname = "b"\ncondition = "none"\nduration_s = 1.0\n')


class Watching:
    """The session's input source, keeping every frame's ``display``."""

    def __init__(self, source, seen: list):
        self.source, self.seen, self.name = source, seen, source.name

    def read(self, frame):
        self.seen.append(frame.display)
        return self.source.read(frame)

    def handle_event(self, event):
        return self.source.handle_event(event)

    def describe(self):
        return self.source.describe()


def test_every_frame_the_source_sees_the_display_drawn_before_and_a_lever_holds_whole_steps(tmp_path, monkeypatch):
    protocol = tmp_path / "none.toml"
    protocol.write_text(NO_ADVICE)
    seen, real = [], lab_session.make_source
    monkeypatch.setattr(lab_session, "make_source", lambda *args: Watching(real(*args), seen))
    assert main(["session", "--participant", "P03", "--headless", "--synthetic", "keyboard", "--keyboard-mode",
                 "lever", "--protocol", str(protocol), "--out", str(tmp_path)]) == 0
    folder = tmp_path / "sub-P03" / "ses-1" / "beh"
    frames = pd.read_csv(folder / "sub-P03_ses-1_task-ecodrive_run-1_frames.tsv", sep="\t")
    practice = seen[:len(frames)]
    assert practice[0] is None and all(d is not None for d in practice[1:])
    drawn_kmh = frames["speed_mps"].to_numpy()[:-1] * 3.6  # the speed drawn on each frame but the last
    assert np.all(np.abs([d.speed_kmh for d in practice[1:]] - drawn_kmh) <= 0.5 + 1e-3)
    assert all(d.advised_kmh is None and d.cue is None for d in practice[1:])  # a block without advice
    assert sidecars(folder)[0]["keyboard_mode"] == "lever" and sidecars(folder)[0]["input"]["keyboard_mode"] == "lever"
    levels = frames["throttle"] - frames["brake"]
    np.testing.assert_allclose(levels * 10, np.round(levels * 10), atol=1e-4)  # multiples of the 0.1 step
    assert levels.abs().max() > 0


@pytest.mark.parametrize("flags, flag", [
    (("--synthetic", "keyboards"), "--synthetic"), (("--synthetic", "markov"), "--synthetic"),
    (("--synthetic", "Perfect"), "--synthetic"), (("--keyboard-mode", "toggle"), "--keyboard-mode"),
    (("--keyboard-mode", ""), "--keyboard-mode"), (("--advice", "followable\nlegacy"), "--advice"),
    (("--advice", "paper"), "--advice")], ids=lambda v: " ".join(v) if isinstance(v, tuple) else "")
def test_bad_participant_keyboard_and_advice_values_exit_2_in_one_line(tmp_path, capsys, flags, flag):
    protocol = tmp_path / "none.toml"
    protocol.write_text(NO_ADVICE)
    args = ["session", "--participant", "P03", "--headless", "--protocol", str(protocol), "--out", str(tmp_path / "o")]
    status = main([*args, *(("--synthetic", "perfect") if "--synthetic" not in flags else ()), *flags])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith(f"driverloop: error: {flag} ") and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("line, key", [('advice = "paper"\n', "advice"), ("preview_s = 0.5\n", "preview_s"),
                                       ("preview_s = nan\n", "preview_s")])
def test_a_protocol_with_a_bad_advice_or_preview_names_the_key(tmp_path, capsys, line, key):
    protocol = tmp_path / "bad.toml"
    protocol.write_text(line + NO_ADVICE)
    status = main(["session", "--participant", "P03", "--headless", "--synthetic", "perfect", "--protocol",
                   str(protocol), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert status == 2 and str(protocol) in err and key in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


class RecordingController:
    """A controller that records which driver model it is told to plan with."""

    def __init__(self, bins, chain):
        self.bins, self.error_model, self.calls = bins, type("Model", (), {"chain": chain})(), []

    def use_driver_model(self, bins, chain=None):
        self.calls.append((bins, chain))


def test_the_planner_plans_with_the_learners_model_and_returns_to_the_configured_one_without_it():
    population = load_profile("paper-scenario-1")
    controller = RecordingController(population.bins, population.chain)
    in_use = DriverModelInUse(controller)
    in_use.use(None)
    assert controller.calls == []  # the configured model, as built
    personal_bins = ErrorBins(np.array(PAPER_BINS) * 4)
    in_use.use(PlanningModel(personal_bins, np.eye(5) * 0.5 + 0.1, None, None))
    bins, chain = controller.calls[-1]
    assert bins is personal_bins and np.allclose(chain.transition, np.eye(5) * 0.5 + 0.1)
    in_use.use(None)
    assert controller.calls[-1] == (population.bins, population.chain) and len(controller.calls) == 2


class GivenModel:
    """A learner whose planning model is fixed."""

    personal, active = True, "personal"

    def __init__(self, model):
        self.model = model

    def planning(self):
        return self.model

    def observe(self, advised, applied, identify=True):
        return StepReading(applied - advised, 0.0, 2, False, advised, advised, None)


def test_the_response_sent_is_run_on_through_the_advice_of_the_step_under_way():
    """x(k) = a x(k-1) + (1 - a) u(k - d), for the plan of step k + 1 (DriverResponse.lagged_mps2)."""
    response = DriverResponse(delay_steps=2, lag_factor=0.6, gain=0.8, lagged_mps2=0.5)
    model = PlanningModel(ErrorBins(np.array(PAPER_BINS)), np.full((5, 5), 0.2), response, -0.1)
    learning = BlockLearning(GivenModel(model), recorder=None, personalised=True)
    for k, u in enumerate([1.0, -0.5, 0.25, 0.75]):
        learning.advice_given(u)
        if k > 0:
            learning.close_step(0.5 * k, k - 1, [1.0, -0.5, 0.25][k - 1], 0.0)
    sent, sent_response, last_error = learning.request()
    assert sent is model and last_error == -0.1
    assert sent_response.lagged_mps2 == pytest.approx(0.6 * 0.5 + 0.4 * -0.5)  # u(k - 2) with k = 3
    assert (sent_response.delay_steps, sent_response.lag_factor, sent_response.gain) == (2, 0.6, 0.8)
    population = BlockLearning(GivenModel(None), recorder=None, personalised=True)
    population.advice_given(1.0)
    population.close_step(0.5, 0, 1.0, 1.25)
    assert population.request() == (None, None, 0.25)  # the configured model and the raw error
