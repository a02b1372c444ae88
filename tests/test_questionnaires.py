"""Questionnaires after blocks: scored as the instruments define, answered on the HUD with
keys or a script, recorded with their run and in the dataset's phenotype tables, and bad
input refused in one line (issue 32)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pygame
import pytest
from hypothesis import given
from hypothesis import strategies as st

from study.cli import main
from study.instruments import INSTRUMENTS, NASA_RTLX, VAN_DER_LAAN
from study.lab.answering import AnswerScript, KeyControls, ScriptedAnswerer
from study.lab.hud import Hud
from study.lab.protocol import load_protocol
from study.lab.questionnaire import Pace, Questionnaire, ask
from study.recording.bids import ANSWERS, find_runs
from study.recording.phenotype import phenotype_path, read_answers, read_phenotype
from tests.terminal import as_from_a_terminal
from tests.test_bad_input import refused

DEFAULT = Path(__file__).parents[1] / "data" / "protocols" / "default.toml"
MIRRORED = (3, 6, 8)
"""Van der Laan's items whose positive word is on the right (Van der Laan et al. 1997)."""


def answer_file(path: Path, shift_personalised: float = 1.0, spread: float = 0.0) -> Path:
    """A script answering every condition of the default protocol; personalised is rated ``shift`` higher."""
    lines = [f"spread_steps = {spread}"]
    for condition in ("passive", "personalised", "paper-smpc", "none"):
        up = shift_personalised if condition == "personalised" else 0.0
        lines += [f"[{condition}]", f"van-der-laan = [{', '.join([str(up)] * 9)}]",
                  f"nasa-rtlx = [{', '.join(['40'] * 6)}]"]
    path.write_text("\n".join(lines) + "\n")
    return path


# --- scoring ----------------------------------------------------------------------------------

@given(st.lists(st.integers(0, 4), min_size=9, max_size=9))
def test_van_der_laan_scores_mirror_items_3_6_8_and_average_the_two_subscales(boxes):
    # independently: a box counted from the left is +2 at the left end unless the item is mirrored
    coded = [b - 2 if number in MIRRORED else 2 - b for number, b in enumerate(boxes, start=1)]
    values = [VAN_DER_LAAN.value(k, b) for k, b in enumerate(boxes)]
    assert values == coded
    scores = VAN_DER_LAAN.score(values)
    assert scores["usefulness"] == pytest.approx(np.mean([coded[i - 1] for i in (1, 3, 5, 7, 9)]))
    assert scores["satisfying"] == pytest.approx(np.mean([coded[i - 1] for i in (2, 4, 6, 8)]))
    assert [VAN_DER_LAAN.position(k, v) for k, v in enumerate(values)] == boxes


@given(st.lists(st.integers(0, 20), min_size=6, max_size=6))
def test_the_raw_tlx_is_the_mean_of_six_subscales_of_0_to_100_in_steps_of_5(boxes):
    values = [NASA_RTLX.value(k, b) for k, b in enumerate(boxes)]
    assert values == [5 * b for b in boxes]
    assert NASA_RTLX.score(values)["rtlx"] == pytest.approx(5 * np.mean(boxes))


# --- answering ------------------------------------------------------------------------------------

def test_an_answer_can_be_changed_before_it_is_confirmed_and_after_by_going_back():
    q = Questionnaire(["van-der-laan"], now_s=0.0)
    for intent in ("left", "left", "left", "right"):  # three lefts stop at the end: box 0, then box 1
        q.apply(intent, 1.0)
    q.apply("confirm", 2.0)
    q.apply("back", 3.0)
    assert q.shown().item == 0 and q.shown().cursor == 1
    q.apply("left", 3.5)
    q.apply("confirm", 4.0)
    first = q.answers[0]
    assert (first.position, first.value, first.moves) == (0, 2, 4)  # box 0: "useful", +2
    assert first.onset_s == 4.0 and first.response_time_s == 1.0  # since it was shown again


@pytest.mark.parametrize("spread", [0.0, 10.0], ids=["exact", "beyond-the-scale"])
def test_a_scripted_answerer_reading_the_screen_gives_the_answers_it_draws_within_the_scale(spread):
    centres = {("passive", "van-der-laan"): (2, -2, 2, -2, 1, -1, 0, 2, -2), ("passive", "nasa-rtlx"): (0, 100, 55, 5,
                                                                                                        50, 95)}
    answerer = ScriptedAnswerer(AnswerScript(centres, spread_steps=spread, change_share=0.5), "passive",
                                np.random.default_rng(3))
    q, t = Questionnaire(["van-der-laan", "nasa-rtlx"]), 0.0
    while not q.done:
        intent = answerer.poll(q.shown(), t)
        if intent:
            q.apply(intent, t)
        t += 1 / 60
    answers = q.result()
    for a in answers:
        scale = INSTRUMENTS[a.instrument]
        assert scale.lowest <= a.value <= scale.highest and scale.value(a.item - 1, a.position) == a.value
    if spread == 0:
        assert [a.value for a in answers] == [*centres[("passive", "van-der-laan")], *centres[("passive", "nasa-rtlx")]]


def test_the_keys_answer_on_the_hud_and_escape_ends_the_questionnaire(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    hud = Hud((640, 360))
    try:
        press = lambda key: pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode=""))
        for key in (pygame.K_LEFT, pygame.K_RETURN, *[pygame.K_RIGHT, pygame.K_RIGHT, pygame.K_SPACE] * 8):
            press(key)  # item 1 one box left of the middle (+1); the other eight at the right end
        answers = ask(hud, ["van-der-laan"], KeyControls(), Pace(False, 60.0), render=True)
        assert [a.position for a in answers] == [1] + [4] * 8
        assert [a.value for a in answers] == [1, -2, 2, -2, -2, 2, -2, 2, -2]
        press(pygame.K_ESCAPE)
        assert ask(hud, ["nasa-rtlx"], KeyControls(), Pace(False, 60.0), render=False) is None
    finally:
        pygame.quit()


# --- a session, recorded --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def answered(tmp_path_factory):
    """Two participants of the default protocol with one-step blocks, answering by a script."""
    base = tmp_path_factory.mktemp("answered")
    script = answer_file(base / "answers.toml", spread=0.7)
    root = base / "root"
    for participant in ("P01", "P02"):
        assert main(["session", "--participant", participant, "--headless", "--synthetic", "pedal", "--duration",
                     "0.5", "--answers", str(script), "--out", str(root)]) == 0
    return root


def test_every_experimental_run_has_its_answers_and_the_practice_none(answered):
    runs = [r for r in find_runs(answered) if r.name is not None]
    practice = [r for r in runs if r.name.run == 1]
    assert practice and not any(r.has(ANSWERS) for r in practice)
    for run in runs:
        if run.name.run > 1:
            values = read_answers(run.path(ANSWERS))
            assert {k: len(v) for k, v in values.items()} == {"van-der-laan": 9, "nasa-rtlx": 6}
            rows = pd.read_csv(run.path(ANSWERS), sep="\t")
            assert (rows["response_time_s"] > 0).all() and rows["onset_s"].is_monotonic_increasing


def test_the_phenotype_tables_hold_one_row_per_participant_and_what_each_run_answered(answered):
    recorded = {(r.name.participant, r.name.session, r.name.run):
                (pd.read_json(r.sidecar, typ="series")["condition"], r.path(ANSWERS) if r.has(ANSWERS) else None)
                for r in find_runs(answered)}
    tables = read_phenotype(answered, recorded)
    for instrument in ("van-der-laan", "nasa-rtlx"):
        raw = pd.read_csv(phenotype_path(answered, instrument), sep="\t")
        assert list(raw["participant_id"]) == ["sub-P01", "sub-P02"]
        assert len(tables[instrument]) == 2 * len(load_protocol(None).blocks)
    for row in tables["van-der-laan"].itertuples():
        coded = read_answers(recorded[(row.participant, row.session, row.run)][1])["van-der-laan"]
        assert row.usefulness == pytest.approx(np.mean([coded[i] for i in (0, 2, 4, 6, 8)]))


def test_a_cohort_answering_by_script_records_what_sessions_do_and_analyze_finds_the_planted_rating(answered,
                                                                                                      tmp_path):
    root = tmp_path / "cohort"
    assert main(["cohort", "--synthetic", "pedal", "--participants", "4", "--duration", "0.5", "--workers", "1",
                 "--answers", str(answered.parent / "answers.toml"), "--out", str(root)]) == 0
    for instrument in ("van-der-laan", "nasa-rtlx"):  # P01 and P02 answered as their own sessions did
        cohort = pd.read_csv(phenotype_path(root, instrument), sep="\t", dtype=str).set_index("participant_id")
        sessions = pd.read_csv(phenotype_path(answered, instrument), sep="\t", dtype=str).set_index("participant_id")
        pd.testing.assert_frame_equal(cohort.loc[sessions.index, sessions.columns], sessions)
    out = tmp_path / "analysis"
    assert main(["analyze", str(root), "--out", str(out)]) == 0
    contrasts = pd.read_csv(out / "contrasts.tsv", sep="\t")
    found = contrasts[(contrasts["measure"] == "van-der-laan-usefulness") & (contrasts["method"] == "paired-t")
                      & (contrasts["contrast"] == "personalised-passive")].iloc[0]
    assert found["n_participants"] == 4 and found["ci_low"] > 0 and found["ci_low"] < 1.0 < found["ci_high"]
    assert "rated more useful than passive" in (out / "report.md").read_text()


def test_the_python_validator_accepts_the_phenotype_files(answered):
    from bids_validator import BIDSValidator
    for instrument in ("van-der-laan", "nasa-rtlx"):
        for suffix in (".tsv", ".json"):
            assert BIDSValidator().is_bids(f"/phenotype/{instrument}{suffix}")


def test_the_official_validator_finds_no_error_in_a_dataset_with_questionnaires(answered):
    validator = shutil.which("bids-validator-deno", path=str(Path(sys.executable).parent))
    assert validator, "bids-validator-deno is a test dependency (pyproject.toml)"
    found = subprocess.run([validator, "--format", "json", str(answered)], capture_output=True, text=True,
                           timeout=240)
    issues = json.loads(found.stdout)["issues"]["issues"]
    errors = [(i["code"], i.get("location")) for i in issues if i["severity"] == "error"]
    assert errors == []


def test_escape_in_a_questionnaire_ends_the_session_with_its_run_complete_and_no_answers(tmp_path, monkeypatch,
                                                                                        capsys):
    import study.lab.session
    monkeypatch.setattr(study.lab.session, "ask", lambda *args, **kwargs: None)  # the participant pressed Esc
    root = tmp_path / "root"
    assert main([*HEADLESS, "--answers", str(answer_file(tmp_path / "answers.toml")), "--out", str(root)]) == 0
    assert "ended the session (Esc) after block" in capsys.readouterr().out
    runs = find_runs(root)
    assert len(runs) == 2 and not any(r.has(ANSWERS) for r in runs) and not (root / "phenotype").exists()
    assert {pd.read_json(r.sidecar, typ="series")["status"] for r in runs} == {"complete"}


def test_a_session_without_answers_skips_the_questionnaires_and_records_no_phenotype(tmp_path):
    root = tmp_path / "root"
    assert main(["session", "--participant", "P01", "--headless", "--synthetic", "pedal", "--duration", "0.5",
                 "--out", str(root)]) == 0
    assert not (root / "phenotype").exists() and not any(r.has(ANSWERS) for r in find_runs(root))


# --- bad input ------------------------------------------------------------------------------------

def protocol_with(tmp_path: Path, old: str, new: str) -> Path:
    path = tmp_path / "protocol.toml"
    text = DEFAULT.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


HEADLESS = ["session", "--participant", "P01", "--headless", "--synthetic", "pedal", "--duration", "0.5"]


@pytest.mark.parametrize("old,new,named", [
    ('"nasa-rtlx"]', '"nasa-tlx-weighted"]', "questionnaires[1]"),
    ('"van-der-laan", "nasa-rtlx"', '"van-der-laan", "van-der-laan"', "questionnaires"),
    ('after = "each-block"', 'after = "every-block"', "after"),
    ('after = "each-block"', 'after = ["passive", "drive-home"]', "after[1]"),
    ('after = "each-block"', "after = 3", "after"),
], ids=["unknown-instrument", "twice", "unknown-after", "unknown-block", "after-a-number"])
def test_a_protocol_asking_what_cannot_be_asked_is_refused(tmp_path, capsys, old, new, named):
    protocol = protocol_with(tmp_path, old, new)
    refused(capsys, tmp_path, [*HEADLESS, "--protocol", str(protocol), "--out", str(tmp_path / "root")], named)


def test_a_headless_session_asked_for_questionnaires_without_an_answerer_is_refused(tmp_path, capsys):
    refused(capsys, tmp_path, [*HEADLESS, "--questionnaires", "ask", "--out", str(tmp_path / "root")],
            "--questionnaires ask", "--answers")


@pytest.mark.parametrize("text,named", [
    ("[passive]\nvan-der-laan = [0, 0, 0, 0, 0, 0, 0, 0, 0]\n", "missing key"),
    ("[passive]\nvan-der-laan = [0, 0, 0]\n", "passive.van-der-laan"),
    ("[passive]\nvan-der-laan = [0, 0, 0, 0, 0, 0, 0, 0, 3]\n", "passive.van-der-laan"),
    ("[passive]\nsus = [1, 2, 3]\n", "unknown instrument"),
    ("spread_steps = -1\n", "spread_steps"),
    ("read_s = 11\n", "read_s"),
    ("[pasive]\nvan-der-laan = [0, 0, 0, 0, 0, 0, 0, 0, 0]\n", "pasive"),
], ids=["missing-key", "too-few-items", "off-the-scale", "unknown-instrument", "negative-spread", "slow-reader",
        "misspelt-condition"])
def test_an_answer_file_that_cannot_answer_is_refused_naming_the_key(tmp_path, capsys, text, named):
    script = tmp_path / "answers.toml"
    script.write_text(text)
    refused(capsys, tmp_path, [*HEADLESS, "--answers", str(script), "--out", str(tmp_path / "root")], named)


def test_answers_for_a_person_are_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    script = answer_file(tmp_path / "answers.toml")
    refused(capsys, tmp_path, ["session", "--participant", "P01", "--duration", "0.5", "--answers", str(script),
                               "--out", str(tmp_path / "root")], "--answers", "--synthetic")


@pytest.mark.parametrize("tamper,named", [
    (lambda t: t.replace("personalised\t", "passive\t", 1), "personalised_condition"),
    (lambda t: t.replace("\nsub-P02\t", "\nsub-P01\t", 1), "a second row"),
    (lambda t: t.replace("run-", "run-9", 1), "not recorded"),
], ids=["condition", "a-participant-twice", "a-run-not-recorded"])
def test_a_tampered_phenotype_table_is_refused_by_analyze_with_nothing_written(answered, tmp_path, capsys, tamper,
                                                                              named):
    root = tmp_path / "root"
    shutil.copytree(answered, root)
    table = phenotype_path(root, "van-der-laan")
    table.write_text(tamper(table.read_text()))
    refused(capsys, tmp_path, ["analyze", str(root), "--out", str(tmp_path / "analysis")], str(table), named)


def test_recover_writes_the_phenotype_a_crash_left_without_a_participant(answered, tmp_path):
    root = tmp_path / "root"
    shutil.copytree(answered, root)
    table = phenotype_path(root, "nasa-rtlx")
    before = table.read_text()
    table.write_text("\n".join(line for line in before.splitlines() if not line.startswith("sub-P02")) + "\n")
    assert main(["analyze", str(root), "--out", str(tmp_path / "a")]) == 2
    assert main(["recover", str(root)]) == 0
    assert table.read_text() == before


def test_sigterm_during_a_questionnaire_ends_the_session_with_its_run_complete_and_no_answers(tmp_path):
    protocol = tmp_path / "asked.toml"
    protocol.write_text('questionnaires = ["van-der-laan"]\nlead_vehicle_gap_m = 0.0\ncounterbalance = "fixed"\n'
                        '[practice]\nname = "practice"\nduration_s = 0.5\n'
                        '[[blocks]]\nname = "b"\ncondition = "passive"\nduration_s = 1.0\n')
    root = tmp_path / "root"
    cmd = [str(Path(sys.executable).with_name("driverloop")), "session", "--participant", "P08", "--headless",
           "--synthetic", "pedal", "--realtime", "--protocol", str(protocol), "--answers",
           str(answer_file(tmp_path / "answers.toml")), "--out", str(root)]
    process = subprocess.Popen(cmd, env={**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"},
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
                               preexec_fn=as_from_a_terminal)
    sidecar = root / "sub-P08" / "ses-1" / "beh" / "sub-P08_ses-1_task-ecodrive_run-2_beh.json"
    deadline = time.monotonic() + 120
    while not (sidecar.exists() and json.loads(sidecar.read_text() or "{}").get("status") == "complete"):
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, "the block never ended"
        time.sleep(0.05)
    time.sleep(1.0)  # the scripted answerer reads the first item for 1.5 s (real time): mid-questionnaire
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=30) == 143
    assert process.stderr.read().strip().splitlines() == ["driverloop: terminated by SIGTERM"]
    assert json.loads(sidecar.read_text())["status"] == "complete"
    assert not any(r.has(ANSWERS) for r in find_runs(root)) and not (root / "phenotype").exists()
