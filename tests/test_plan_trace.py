"""The plan's trace on the HUD: the speeds the plan asks for over the next seconds (docs/design.md §11.5)."""

import csv
import dataclasses

import numpy as np
import pygame
import pytest

from sim.messages import Plan
from sim.params import VehicleParams
from study.cli import main
from study.lab.advice_shown import AdviceShown
from study.lab.hud import ADVICE, Hud
from study.lab.preview import plan_trace
from tests.test_hud_drawing import BANDED
from tests.test_look_past_session import refusal_of

VEHICLE = VehicleParams()


def slowing_plan(now_s: float = 0.0) -> Plan:
    """A plan from 15 m/s slowing by 0.5 m/s every control step of 0.5 s (5 s ahead)."""
    times = now_s + 0.5 * np.arange(11)
    speeds = 15.0 - 0.5 * np.arange(11)
    return Plan(times, np.zeros(11), speeds, np.full(10, -1.0))


def test_the_trace_reads_the_plans_speeds_at_evenly_spaced_times_and_holds_its_last_beyond_it():
    plan = slowing_plan()
    np.testing.assert_allclose(plan_trace(plan, 1.0, 5.0), 15.0 - np.minimum(1.0 + 0.5 * np.arange(11), 5.0))
    marked = dataclasses.replace(plan, advised_speeds_mps=np.full(11, 9.0))
    np.testing.assert_allclose(plan_trace(marked, 0.0, 2.0, points=3), [9.0, 9.0, 9.0])  # its markers, when planned


@pytest.mark.parametrize("share", [0.6, 1.0])
def test_the_followable_trace_passes_through_the_marker_preview_s_ahead_at_the_markers_share(share):
    advice = AdviceShown("followable", 2.0, VEHICLE, 0.5, share=share)
    shown = advice.begin_step(-1.0, slowing_plan(), 14.0, 0.0)
    trace = advice.trace_at(0.0, 14.0, 5.0)
    assert len(trace) == 11 and trace[4] == pytest.approx(shown.speed_mps)  # 2 s of 5, every 0.5 s
    # drawn the share of the way from the needle, as the marker is: v + share (m - v)
    np.testing.assert_allclose(trace, 14.0 + share * (15.0 - 0.5 * np.arange(11) - 14.0))


def test_the_planned_trace_starts_at_the_marker_and_the_legacy_advice_has_none():
    plan = dataclasses.replace(slowing_plan(), advised_speeds_mps=12.0 - 0.25 * np.arange(11))
    advice = AdviceShown("planned", 2.0, VEHICLE, 0.5, share=0.6)  # the share is the followable marker's alone
    shown = advice.begin_step(-1.0, plan, 14.0, 0.0)
    assert advice.trace_at(0.0, 14.0, 5.0)[0] == pytest.approx(shown.speed_mps)
    legacy = AdviceShown("legacy", 2.0, VEHICLE, 0.5)
    legacy.begin_step(-1.0, slowing_plan(), 14.0, 0.0)
    assert legacy.trace_at(0.0, 14.0, 5.0) is None
    assert AdviceShown("followable", 2.0, VEHICLE, 0.5).trace_at(0.0, 14.0, 5.0) is None  # no advice yet
    assert advice.trace_at(0.0, 14.0, 0.0) is None  # the protocol draws none


def test_the_hud_draws_the_trace_only_when_the_display_has_one():
    hud = Hud((1280, 720))
    inside = hud.trace_box.inflate(-4, -4)  # within its frame
    box = (slice(inside.left, inside.right), slice(inside.top, inside.bottom))
    pixels = lambda: pygame.surfarray.array3d(hud.screen)[box].astype(int)  # [x, y] inside the trace's box
    advice_pixels = lambda: int(np.all(np.abs(pixels() - ADVICE) < 8, axis=-1).sum())
    hud.draw(BANDED)
    assert advice_pixels() == 0
    traced = dataclasses.replace(BANDED, plan_trace_mps=tuple(np.linspace(30, 40, 11) / 3.6), plan_trace_s=5.0)
    display = hud.draw(traced)
    assert display.plan_trace_kmh == tuple(int(np.floor(x + 0.5)) for x in np.linspace(30, 40, 11))
    assert display.plan_trace_s == 5.0 and advice_pixels() > 300


PROTOCOL = ('counterbalance = "fixed"\nplan_trace_s = {trace}\n'
            '[practice]\nname = "practice"\ncondition = "passive"\nseed = 100\nduration_s = 5.0\n'
            '[[blocks]]\nname = "passive"\ncondition = "passive"\nseed = 1\nduration_s = 5.0\n')


def recorded_steps(tmp_path, trace: float) -> list[dict]:
    protocol = tmp_path / f"p{trace}.toml"
    protocol.write_text(PROTOCOL.format(trace=trace))
    out = tmp_path / f"out{trace}"
    assert main(["session", "--participant", "P02", "--headless", "--synthetic", "keyboard", "--protocol",
                 str(protocol), "--out", str(out)]) == 0
    rows = []
    for beh in sorted(out.rglob("*_beh.tsv")):
        with beh.open() as f:
            rows += [{k: v for k, v in row.items() if k != "solve_ms"} for row in csv.DictReader(f, delimiter="\t")]
    return rows


def test_a_trace_changes_nothing_a_participant_who_reads_the_marker_does(tmp_path):
    assert recorded_steps(tmp_path, 5.0) == recorded_steps(tmp_path, 0.0)


@pytest.mark.parametrize("trace", [-1.0, 6.0])
def test_a_trace_beyond_zero_to_five_seconds_is_refused_naming_the_protocol_and_field(tmp_path, capsys, trace):
    error = refusal_of(PROTOCOL.format(trace=trace), tmp_path, capsys)
    assert "p.toml" in error and "plan_trace_s" in error and "[0, 5]" in error
