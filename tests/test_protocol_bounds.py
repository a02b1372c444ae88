"""A protocol's numbers and text are bounded where the TOML is read, and the parser's work
is bounded before it starts: huge integers, numbers that would reach a sidecar as NaN,
text the HUD cannot draw, and TOML bombs are refused in one line (issue 31)."""

import re
import time
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from study.configfile import MAX_INTEGER, MAX_KEY_PARTS, MAX_MAGNITUDE, build, read_toml
from study.errors import InputError
from study.recording.protocol import Block
from tests.test_bad_input import refused

DEFAULT = (Path(__file__).parents[1] / "data" / "protocols" / "default.toml").read_text()
SESSION = ["session", "--participant", "P01", "--headless", "--synthetic", "perfect", "--duration", "0.5"]
HUGE = "1" + "0" * 399


def with_key(key: str, value: str) -> str:
    """The default protocol with a top-level ``key`` set to the TOML ``value``."""
    text, count = re.subn(rf"^{key} = [^\n#]*", f"{key} = {value}", DEFAULT, count=1, flags=re.M)
    assert count == 1, key
    return text


@pytest.mark.parametrize("key", ["marker_share", "fuel_count_s", "prior_strength", "look_past_s"])
def test_an_integer_of_400_digits_is_refused_naming_its_key(tmp_path, capsys, key):
    (tmp_path / "p.toml").write_text(with_key(key, HUGE))
    refused(capsys, tmp_path, [*SESSION, "--protocol", str(tmp_path / "p.toml"), "--out", str(tmp_path / "r")],
            "p.toml", key, "400 digits")


def test_an_integer_of_400_digits_in_a_planner_setting_is_refused_naming_the_setting(tmp_path, capsys):
    text = DEFAULT.replace('"controller.target.opening_margin_s=3.0"',
                           f'"controller.target.opening_margin_s={HUGE}"')
    (tmp_path / "p.toml").write_text(text)
    err = refused(capsys, tmp_path, ["cohort", "--synthetic", "perfect", "--participants", "1", "--workers", "1",
                                     "--protocol", str(tmp_path / "p.toml"), "--out", str(tmp_path / "r")],
                  "planner_settings[", "opening_margin_s")
    assert HUGE not in err, "the setting is shown cut, not in full"


@pytest.mark.parametrize("key, value", [("prior_strength", "1e20"), ("prior_strength", "2e6"),
                                        ("lead_vehicle_gap_m", "1e300"), ("lead_vehicle_gap_m", "5000.0")])
def test_a_number_that_would_reach_a_sidecar_unbounded_is_refused_before_any_run(tmp_path, capsys, key, value):
    (tmp_path / "p.toml").write_text(with_key(key, value))
    refused(capsys, tmp_path, [*SESSION, "--protocol", str(tmp_path / "p.toml"), "--out", str(tmp_path / "r")],
            "p.toml", key)


@pytest.mark.parametrize("text, named", [("Pra\\u0000ctice", "printable"), ("x" * 3_000_000, "2000 characters"),
                                         ("bell \\u0007", "printable")], ids=["nul", "3-mb", "a-bell"])
def test_instructions_the_hud_cannot_draw_are_refused(tmp_path, capsys, text, named):
    (tmp_path / "p.toml").write_text(DEFAULT.replace('instructions = "Practice.', f'instructions = "{text}', 1))
    refused(capsys, tmp_path, [*SESSION, "--protocol", str(tmp_path / "p.toml"), "--out", str(tmp_path / "r")],
            "practice.instructions", named)


def test_instructions_of_several_lines_and_any_script_are_accepted():
    assert Block(instructions="Practice.\nKeep the needle in the band. Übung: 練習").instructions.count("\n") == 1


@pytest.mark.parametrize("document, named", [
    ("a" + ".a" * 150_000 + " = 1\n", f"more than {MAX_KEY_PARTS} parts"),
    ("x = {" + "a." * 1000 + "b = 1}\n", f"more than {MAX_KEY_PARTS} parts"),
    ("".join(f"k{i} = 1\n" for i in range(60_000)), "keys"),
    ("x = '" + "x" * 4_000_000 + "\n", "not valid TOML"),
    ("x = '" + "a." * 2_000_000 + "\n", f"more than {MAX_KEY_PARTS} parts"),
], ids=["a-150000-part-dotted-key", "a-deep-key-in-an-inline-table", "60000-keys", "4-mb-of-one-word",
        "4-mb-of-dots"])
def test_a_toml_bomb_is_refused_before_it_is_parsed(tmp_path, document, named):
    path = tmp_path / "bomb.toml"
    path.write_text(document)
    started = time.monotonic()
    with pytest.raises(InputError, match=re.escape(named)):
        read_toml(path)
    assert time.monotonic() - started < 2.0


def test_30000_planner_settings_are_refused_within_seconds(tmp_path, capsys):
    settings_ = "planner_settings = [" + ",".join(['"controller.mpc.tree.k=16"'] * 30_000) + "]\n"
    text = re.sub(r"^planner_settings = \[.*?\]\n", settings_, DEFAULT, count=1, flags=re.M | re.S)
    (tmp_path / "p.toml").write_text(text)
    started = time.monotonic()
    refused(capsys, tmp_path, [*SESSION, "--protocol", str(tmp_path / "p.toml"), "--out", str(tmp_path / "r")],
            "planner_settings", "at most 100")
    assert time.monotonic() - started < 10.0


def test_a_key_of_32_parts_is_read(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text(".".join(["a"] * MAX_KEY_PARTS) + " = 1\n")
    assert read_toml(path)


@settings(max_examples=80, deadline=None)
@given(st.integers(min_value=-(10 ** 400), max_value=10 ** 400))
def test_an_integer_is_read_for_a_number_exactly_when_a_float_holds_it_within_the_bound(value):
    """Any integer the TOML holds, for a float field (``duration_s``): within the bound it is
    that number, beyond it a one-line refusal, never an OverflowError."""
    try:
        block = build(Block, {"duration_s": value}, "p.toml", "practice")
    except InputError as exc:
        assert abs(value) > MAX_MAGNITUDE or not 0 < value <= 3600, exc
        return
    assert block.duration_s == float(value) and abs(value) <= MAX_MAGNITUDE


@settings(max_examples=50, deadline=None)
@given(st.integers(min_value=-(10 ** 100), max_value=10 ** 100))
def test_an_integer_field_takes_any_64_bit_integer_and_refuses_the_rest_in_one_line(value):
    try:
        block = build(Block, {"seed": value}, "p.toml", "practice")
    except InputError as exc:
        assert "seed" in str(exc) and len(str(exc).splitlines()) == 1
        assert abs(value) > MAX_INTEGER or not 0 <= value <= 2 ** 32 - 1
        return
    assert block.seed == value


def test_every_key_of_a_shipped_protocol_says_what_it_does_in_one_line():
    for path in (Path(__file__).parents[1] / "data" / "protocols").glob("*.toml"):
        lines = path.read_text().splitlines()
        first_key = next(i for i, line in enumerate(lines) if "=" in line and not line.lstrip().startswith("#"))
        for number, line in enumerate(lines[first_key:], start=first_key + 1):
            assert not line.lstrip().startswith("#"), f"{path.name}:{number}: a comment of its own line: {line!r}"
