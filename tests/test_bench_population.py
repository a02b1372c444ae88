"""bench/population.py: the population benchmark's table is the arithmetic of its participants' sidecars."""

import importlib.util
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from study.lab.protocol import load_protocol
from study.recording.bids import RunName
from study.statistics import bootstrap_paired_difference

BENCH = Path(__file__).resolve().parents[1] / "bench"


def bench_module(name: str):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


pop = bench_module("population")

ORDER = ("practice", "passive", "personalised", "paper-smpc")


def write_session(folder: Path, mpg: dict, rms: float = 0.5, advised=(0.0, 0.5, -0.5, None, 1.0),
                  saturated=None, extra: dict | None = None, beh_saturated=None) -> Path:
    """A participant's recorded session under ``folder`` (as ``driverloop session --out``):
    one sidecar and step log per block, in ``ORDER``, in ``sub-P01/ses-1/beh/``; returns
    ``folder/sub-P01``, the folder :func:`bench.population.run_sessions` reads."""
    runs = folder / "sub-P01" / "ses-1" / "beh"
    runs.mkdir(parents=True)
    for run, block in enumerate(ORDER, start=1):
        condition = "passive" if block == "practice" else block
        sidecar = {"run": run, "block": block, "condition": condition, "mpg": mpg[block], "rms_error_mps2": rms,
                   "red_violations": run % 2, "collisions": 1 if block == "paper-smpc" else 0, "late_solves": 2,
                   "input": {"device": "synthetic", "driver": "keyboard"}, **(extra or {})}
        if saturated is not None:
            sidecar["saturated_share"] = saturated
        prefix = runs / RunName("P01", 1, run).stem
        Path(f"{prefix}_beh.json").write_text(json.dumps(sidecar))
        rows = ["advised_control_mps2" + ("\tsaturated" if beh_saturated is not None else "")]
        for i, u in enumerate(advised):
            cell = "n/a" if u is None else str(u)
            rows.append(cell + (f"\t{beh_saturated[i]}" if beh_saturated is not None else ""))
        Path(f"{prefix}_beh.tsv").write_text("\n".join(rows) + "\n")
    return folder / "sub-P01"


def test_the_share_of_perfect_is_each_conditions_mean_mpg_over_the_perfect_followers_mpg(tmp_path):
    group = {"P01": pop.block_records(write_session(tmp_path / "a", dict(zip(ORDER, (1.0, 30.0, 36.0, 33.0))))),
             "P02": pop.block_records(write_session(tmp_path / "b", dict(zip(ORDER, (1.0, 40.0, 42.0, 35.0)))))}
    perfect = pop.block_records(write_session(tmp_path / "ref", dict(zip(ORDER, (1.0, 50.0, 60.0, 55.0)))))
    table = pop.summarise(group, perfect)["conditions"]
    assert table["passive"]["mpg"] == pytest.approx(35.0) and table["passive"]["share_of_perfect"] == pytest.approx(0.7)
    assert table["personalised"]["share_of_perfect"] == pytest.approx(39.0 / 60.0)
    assert table["paper-smpc"]["share_of_perfect"] == pytest.approx(34.0 / 55.0)
    assert all(table[c]["n"] == 2 for c in pop.CONDITIONS)


def test_the_practice_block_counts_in_no_condition(tmp_path):
    records = pop.block_records(write_session(tmp_path / "a", dict(zip(ORDER, (99.0, 30.0, 36.0, 33.0)))))
    table = pop.summarise({"P01": records}, records)["conditions"]
    assert table["passive"]["mpg"] == 30.0 and table["passive"]["share_of_perfect"] == 1.0
    # runs 2, 3, 4: red violations 0, 1, 0 (run % 2); the practice's (run 1) is left out
    assert [table[c]["red_violations"] for c in pop.CONDITIONS] == [0, 1, 0]
    assert [table[c]["late_solves"] for c in pop.CONDITIONS] == [2, 2, 2]
    assert table["paper-smpc"]["collisions"] == 1 and table["passive"]["collisions"] == 0


def test_personalised_minus_passive_is_the_paired_t_interval_over_participants(tmp_path):
    passive, personal = [30.0, 40.0, 35.0, 31.0], [33.0, 41.0, 39.0, 31.5]
    group = {f"P0{i}": pop.block_records(write_session(tmp_path / str(i), dict(zip(ORDER, (1.0, a, b, 1.0)))))
             for i, (a, b) in enumerate(zip(passive, personal), start=1)}
    difference = pop.summarise(group, group["P01"])["personalised_minus_passive"]
    ci = stats.ttest_rel(personal, passive).confidence_interval(0.95)
    assert difference["t"]["value"] == pytest.approx(np.mean(np.subtract(personal, passive)))
    assert (difference["t"]["low"], difference["t"]["high"]) == pytest.approx((ci.low, ci.high))
    bca = difference["bca"]
    assert bca["n"] == 4 and bca["low"] <= bca["value"] <= bca["high"]
    assert min(np.subtract(personal, passive)) <= bca["low"] and bca["high"] <= max(np.subtract(personal, passive))


def test_the_bootstrap_gives_no_interval_for_two_participants_and_none_wide_for_equal_differences():
    two = bootstrap_paired_difference([3.0, 5.0], [1.0, 2.0])
    assert two.value == pytest.approx(2.5) and not two.has_interval and "fewer than 3 pairs" in two.undefined
    equal = bootstrap_paired_difference([3.0, 4.0, 5.0], [2.0, 3.0, 4.0])
    assert (equal.value, equal.low, equal.high) == (1.0, 1.0, 1.0)
    assert not bootstrap_paired_difference([1.0, math.nan, 2.0], [0.0, 0.0, 0.0]).has_value


def test_the_saturated_share_is_the_sidecars_else_the_step_logs_column(tmp_path):
    mpg = dict(zip(ORDER, (1.0, 2.0, 3.0, 4.0)))
    from_sidecar = pop.block_records(write_session(tmp_path / "a", mpg, saturated=0.25, beh_saturated=[0] * 5))
    from_column = pop.block_records(write_session(tmp_path / "b", mpg, beh_saturated=[1, 0, 0, 1, 0]))
    absent = pop.block_records(write_session(tmp_path / "c", mpg))
    assert {r["saturated_share"] for r in from_sidecar} == {0.25}
    assert {r["saturated_share"] for r in from_column} == {0.4}
    assert all(math.isnan(r["saturated_share"]) for r in absent)


def test_the_roughness_is_the_mean_absolute_change_of_the_advised_control_between_steps(tmp_path):
    records = pop.block_records(write_session(tmp_path / "a", dict(zip(ORDER, (1.0,) * 4)),
                                              advised=(0.0, 0.5, -0.5, None, 1.0, 1.25)))
    assert records[1]["roughness_mps2"] == pytest.approx((0.5 + 1.0 + 0.25) / 3)  # steps next to n/a have none


def test_the_identified_response_is_compared_with_the_participants_drawn_parameters_where_drawn(tmp_path):
    group = {}
    for i, (delay, drawn) in enumerate(((0.5, 0.6), (1.0, 0.7)), start=1):
        folder = write_session(tmp_path / str(i), dict(zip(ORDER, (1.0,) * 4)),
                               extra={"response_model": {"delay_s": delay, "gain": 0.9},
                                      "input": {"driver": "pedal", "params": {"delay_s": drawn}}})
        group[f"P0{i}"] = pop.block_records(folder)
    response = pop.summarise(group, group["P01"])["response"]
    assert set(response) == {"delay_s", "gain"}
    assert response["delay_s"]["identified"] == [0.5, 1.0] and response["delay_s"]["drawn"] == [0.6, 0.7]
    assert response["delay_s"]["mean_abs_error"] == pytest.approx(0.2)
    assert response["gain"]["identified"] == [0.9, 0.9] and math.isnan(response["gain"]["mean_abs_error"])


def test_each_session_runs_the_session_command_with_its_participant_kind_mode_and_advice(tmp_path):
    argv = pop.Session(pop.Cell("keyboard", "lever", "legacy"), "P03").argv(tmp_path, "default", 60.0)
    flags = dict(zip(argv, argv[1:]))
    assert argv[3] == "session" and "--headless" in argv
    assert (flags["--participant"], flags["--synthetic"], flags["--keyboard-mode"], flags["--advice"],
            flags["--duration"]) == ("P03", "keyboard", "lever", "legacy", "60")
    pedal = pop.Session(pop.Cell("pedal", None, "followable"), "P01").argv(tmp_path, "default", None)
    assert "--keyboard-mode" not in pedal and "--duration" not in pedal
    assert [c.label for c in pop.cells(("keyboard", "pedal"), ("ramp", "lever"), ("legacy",))] == \
        ["keyboard-ramp-legacy", "keyboard-lever-legacy", "pedal-legacy"]
    literal = pop.Session(pop.Cell("keyboard", "lever", "followable", "literal"), "P02").argv(tmp_path, "default", None)
    assert dict(zip(literal, literal[1:]))["--keyboard-reading"] == "literal" and "--keyboard-reading" not in argv
    assert [c.label for c in pop.cells(("keyboard", "pedal"), ("lever",), ("legacy",), ("band", "literal"))] == \
        ["keyboard-lever-legacy", "keyboard-lever-literal-legacy", "pedal-legacy"]
    assert pop.Cell("keyboard", "lever", "planned", "literal").title == "keyboard (lever, literal reading), planned advice"
    assert pop.participants(12)[0] == "P01" and pop.participants(12)[-1] == "P12"


def test_the_protocol_copy_adds_the_planner_setting_and_keeps_every_block(tmp_path):
    session = bench_module("session")
    default = load_protocol("default")
    copy = load_protocol(str(session.protocol_copy(session.DEFAULT_PROTOCOL, tmp_path / "p.toml",
                                                   ('controller.glosa.reaction_s=1.5',))))
    assert copy.planner_settings == (*default.planner_settings, "controller.glosa.reaction_s=1.5")
    assert (copy.blocks, copy.practice, copy.counterbalance) == (default.blocks, default.practice, "latin")
    scaled = tomllib.loads(session.protocol_copy(BENCH / "personalisation.toml", tmp_path / "s.toml",
                                                 total_s=300.0).read_text())
    assert [b["duration_s"] for b in (scaled["practice"], *scaled["blocks"])] == [60.0, 120.0, 120.0]


def test_the_printed_table_names_its_reference_and_writes_strict_json(tmp_path):
    records = pop.block_records(write_session(tmp_path / "a", dict(zip(ORDER, (1.0, 30.0, 36.0, 33.0)))))
    table = pop.summarise({"P01": records}, records)
    lines = pop.table_lines(pop.Cell("pedal", None, "legacy"), table, "the perfect follower (P01, legacy advice)")
    assert "pedal, legacy advice" in lines[0] and "perfect follower (P01, legacy advice)" in lines[1]
    assert [line.split()[0] for line in lines[3:6]] == list(pop.CONDITIONS)
    assert "no interval: one seed" in lines[6]  # one participant: a difference, no interval
    json.dumps(pop.finite_json(table), allow_nan=False)


def test_two_keyboard_participants_and_the_perfect_follower_give_a_full_table(tmp_path, capsys):
    document = pop.run_population(2, 10.0, 2, ("keyboard",), ("ramp",), ("followable",), "default", 6, tmp_path)
    (table,) = document["tables"]
    assert table["participants"] == ["P01", "P02"] and "NOT balanced" in capsys.readouterr().out
    for condition in pop.CONDITIONS:
        row = table["conditions"][condition]
        assert row["n"] == 2 and row["share_of_perfect"] == pytest.approx(row["mpg"] / row["reference_mpg"])
        assert 0.0 <= row["saturated_share"] <= 1.0
    assert set(table["response"]) == set(pop.RESPONSE_KEYS)
    json.dumps(pop.finite_json(document), allow_nan=False)


def test_the_speed_error_and_the_time_inside_the_band_are_taken_over_the_steps_with_a_marker():
    beh = pd.DataFrame({"speed_mps": [10.0, 11.0, 12.0, 13.0], "advised_speed_mps": [np.nan, 12.0, 12.0, 12.0],
                        "advised_band_low_mps": [np.nan, 11.5, 11.0, np.nan],
                        "advised_band_high_mps": [np.nan, 12.5, 13.0, np.nan]})
    errors, inside = pop._marker_tracking(beh)
    np.testing.assert_allclose(errors, [-1.0, 0.0, 1.0])  # the first step has no marker
    assert inside.tolist() == [False, True]  # the last has a marker but no band (legacy)


def test_the_fuel_count_line_counts_the_won_blocks_and_averages_what_each_model_predicted():
    blocks = [{"mpg": 40.0, "personal_share": 0.5,
               "fuel_count": {"personal_mpg": [44.0, 46.0], "population_mpg": [40.0, 42.0], "passed": True}},
              {"mpg": 30.0, "personal_share": 0.0,
               "fuel_count": {"personal_mpg": [30.0, 30.0], "population_mpg": [36.0, 38.0], "passed": False}},
              {"mpg": 20.0, "personal_share": 0.0,
               "fuel_count": {"personal_mpg": [], "population_mpg": [], "passed": False}},  # lost undriven
              {"mpg": 99.0, "personal_share": 1.0, "fuel_count": None}]  # not counted: left out
    summary = pop.fuel_count_summary(blocks)
    assert summary == {"counted": 3, "won": 1, "undriven": 1, "predicted_personal_mpg": 37.5,
                       "predicted_population_mpg": 39.0, "realised_mpg": 30.0, "personal_share": 0.5 / 3}
    assert pop.fuel_count_summary(blocks[3:]) is None


def test_the_personal_share_is_the_share_of_advised_steps_the_participants_model_planned():
    beh = pd.DataFrame({"driver_model": ["population", "personal", None, "personal"]})
    assert pop._personal_share(beh) == pytest.approx(2 / 3)
    assert math.isnan(pop._personal_share(pd.DataFrame({"speed_mps": [1.0]})))
