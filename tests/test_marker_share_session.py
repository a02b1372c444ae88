"""The protocol's marker_share draws the followable marker nearer the needle (docs/design.md §11.5)."""

import csv

import pytest

from study.cli import main
from tests.test_look_past_session import refusal_of

PROTOCOL = ('counterbalance = "fixed"\nmarker_share = {share}\n'
            '[practice]\nname = "practice"\ncondition = "passive"\nseed = 100\nduration_s = 5.0\n'
            '[[blocks]]\nname = "passive"\ncondition = "passive"\nseed = 1\nduration_s = 5.0\n')


def first_step(tmp_path, share: float) -> dict:
    """The practice's first step row of a headless session with this marker share."""
    protocol = tmp_path / f"p{share}.toml"
    protocol.write_text(PROTOCOL.format(share=share))
    out = tmp_path / f"out{share}"
    assert main(["session", "--participant", "P02", "--headless", "--synthetic", "pedal", "--protocol",
                 str(protocol), "--out", str(out)]) == 0
    beh = next(out.rglob("*run-1_beh.tsv"))
    with beh.open() as f:
        return next(csv.DictReader(f, delimiter="\t"))


def test_the_first_marker_is_drawn_the_share_of_the_way_from_the_needle_to_the_plans_speed(tmp_path):
    full, half = first_step(tmp_path, 1.0), first_step(tmp_path, 0.5)
    speed = float(full["speed_mps"])
    assert float(half["speed_mps"]) == speed  # the same start and the same first plan
    assert float(half["advised_speed_mps"]) == pytest.approx(speed + 0.5 * (float(full["advised_speed_mps"]) - speed),
                                                             abs=1e-4)


@pytest.mark.parametrize("share", [0.0, 1.5])
def test_a_marker_share_outside_zero_to_one_is_refused_naming_the_protocol_and_field(tmp_path, capsys, share):
    error = refusal_of(PROTOCOL.format(share=share), tmp_path, capsys)
    assert "p.toml" in error and "marker_share" in error and "(0, 1]" in error
