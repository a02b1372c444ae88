"""Profile JSON that Python's parser chokes on: integers over its conversion limit, a top level that is no object."""

import json
import sys

import pytest

from drivermodel.profile import ProfileError, load_profile, profile_path
from study.cli import main

OVERLONG = "7" * (sys.get_int_max_str_digits() + 700)
"""An integer with more digits than Python converts from a string (4300 by default)."""


def shipped_profile_text(field: str, number_text: str) -> str:
    """The shipped paper-scenario-1 profile with ``field`` set to the JSON number spelled ``number_text``."""
    doc = json.loads(profile_path("paper-scenario-1").read_text(encoding="utf-8"))
    doc[field] = "@@"
    return json.dumps(doc).replace('"@@"', number_text)


@pytest.mark.parametrize(("field", "number_text", "named"), [
    ("n_samples", OVERLONG, "'n_samples'"),
    ("n_samples", "-" + OVERLONG, "'n_samples'"),
    ("diagnostics", "[0, {\"runs\": " + OVERLONG + "}]", "'diagnostics[1].runs'"),
])
def test_load_profile_names_the_field_of_an_integer_over_the_conversion_limit(tmp_path, field, number_text, named):
    path = tmp_path / "long.json"
    path.write_text(shipped_profile_text(field, number_text))
    with pytest.raises(ProfileError) as raised:
        load_profile(path)
    message = str(raised.value)
    assert message.startswith(f"{path}: {named}: ") and f"{len(OVERLONG)} digits" in message
    assert len(message.splitlines()) == 1


def test_load_profile_still_reads_a_long_integer_under_the_limit(tmp_path):
    path = tmp_path / "big.json"
    path.write_text(shipped_profile_text("n_samples", "9" * 400))
    assert load_profile(path).n_samples == 10 ** 400 - 1


@pytest.mark.parametrize(("text", "kind"), [("null", "null"), ("[]", "a list"), ('"profile"', "a string"),
                                            ("3", "a number"), ("true", "a boolean")])
def test_a_profile_whose_top_level_is_not_an_object_is_refused_as_such(tmp_path, text, kind):
    path = tmp_path / "top.json"
    path.write_text(text)
    with pytest.raises(ProfileError, match=r"expected a JSON object") as raised:
        load_profile(path)
    assert str(raised.value) == f"{path}: expected a JSON object (a profile), got {kind}"


@pytest.mark.parametrize("reader", [
    lambda f: ["profile", "show", f],
    lambda f: ["tree", "--profile", f, "--root", "0"],
], ids=["profile show", "tree --profile"])
def test_commands_reading_a_profile_with_an_overlong_integer_exit_2_with_one_line(tmp_path, capsys, reader):
    path = tmp_path / "long.json"
    path.write_text(shipped_profile_text("n_samples", OVERLONG))
    assert main(reader(str(path))) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "n_samples" in err and "internal error" not in err
