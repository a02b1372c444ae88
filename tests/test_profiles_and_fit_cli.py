"""Driver profiles on disk, and the fit and profile commands."""

import json
import warnings

import numpy as np
import pandas as pd
import pytest

from drivermodel.chain import MarkovChain
from drivermodel.profile import MAX_PROFILE_BYTES, SHIPPED_PROFILES, ProfileError, load_profile, save_profile
from study.cli import main

OVERSHOOT = MarkovChain(np.array([[0.02, 0.05, 0.18, 0.40, 0.35], [0.03, 0.07, 0.30, 0.40, 0.20],
                                  [0.10, 0.20, 0.40, 0.20, 0.10], [0.20, 0.40, 0.30, 0.07, 0.03],
                                  [0.35, 0.40, 0.18, 0.05, 0.02]]))
BIN_VALUES = np.array([-0.3, -0.15, 0.0, 0.15, 0.3])


def error_log(path, runs=3, steps=1500, seed=0):
    """A fit input of the contract: run and error_mps2, one row per 0.5 s step."""
    rng = np.random.default_rng(seed)
    rows = []
    for run in range(runs):
        states = OVERSHOOT.simulate(steps, seed=[seed, run])
        edges = np.array([-0.3, -0.225, -0.075, 0.075, 0.225, 0.3])
        errors = rng.uniform(edges[states], edges[states + 1])
        rows.append(pd.DataFrame({"run": run + 1, "onset_s": np.arange(steps) * 0.5, "error_mps2": errors}))
    pd.concat(rows).to_csv(path, sep="\t", index=False)
    return path


@pytest.mark.parametrize("name", SHIPPED_PROFILES)
def test_shipped_profiles_load_and_validate(name):
    profile = load_profile(name)
    assert profile.chain.size == profile.bins.size == 5
    if name in ("heavy-footed", "over-correcting", "persistent"):
        assert profile.extra["illustrative"] is True and profile.extra["measured"] is False


def test_the_heavy_footed_driver_has_positive_and_the_over_correcting_swinging_conditional_means():
    heavy, over = load_profile("heavy-footed"), load_profile("over-correcting")
    assert np.all(heavy.chain.transition @ heavy.bins.values_mps2 > 0)
    swing = over.chain.transition @ over.bins.values_mps2
    assert swing[0] > 0.1 and swing[-1] < -0.1


def test_a_profile_survives_a_round_trip(tmp_path):
    error_log(tmp_path / "errors.tsv")
    assert main(["fit", str(tmp_path / "errors.tsv"), "--bins", "-0.3,-0.15,0,0.15,0.3", "-o",
                 str(tmp_path / "a.json")]) == 0
    first = load_profile(tmp_path / "a.json")
    save_profile(first, tmp_path / "b.json")
    second = load_profile(tmp_path / "b.json")
    assert first.to_json() == second.to_json()
    assert json.loads((tmp_path / "a.json").read_text())["schema"] == "driverloop.profile/1"


def test_fit_reads_the_contract_tsv_and_recovers_the_chain(tmp_path, capsys):
    error_log(tmp_path / "errors.tsv", runs=4, steps=3000)
    assert main(["fit", str(tmp_path / "errors.tsv"), "--bins", "-0.3,-0.15,0,0.15,0.3", "--prior", "uniform",
                 "--prior-strength", "1", "-o", str(tmp_path / "driver.json")]) == 0
    doc = json.loads((tmp_path / "driver.json").read_text())
    for field in ("schema", "driver_id", "bins", "Q", "counts", "prior", "n_samples", "intervals", "sources",
                  "created", "software_version"):
        assert field in doc
    assert doc["n_samples"] == 12000 and np.sum(doc["counts"]) == 12000 - 4  # no transition across runs
    assert 0.5 * np.abs(np.array(doc["Q"]) - OVERSHOOT.transition).sum(axis=1).max() < 0.05
    assert doc["diagnostics"]["markov_vs_iid"]["p_value"] < 1e-6
    assert "fitted driver" in capsys.readouterr().out


@pytest.mark.parametrize("folders", [("ses-1", "beh"), ("ses-1",)], ids=["beh", "older-layout"])
def test_fit_reads_session_folders_csv_and_parquet_and_counts_errors_beyond_the_bins(tmp_path, folders):
    run = tmp_path.joinpath("sub-01", *folders)  # runs in beh/, or in ses-1/ as recorded before beh/
    run.mkdir(parents=True)
    errors = np.array([0.0, 0.1, -0.1, 0.5, -0.4, 0.0, np.nan, 0.2, 0.2])
    pd.DataFrame({"onset_s": np.arange(9) * 0.5, "error_mps2": errors}).to_csv(
        run / "sub-01_ses-1_task-ecodrive_run-1_beh.tsv", sep="\t", index=False)
    pd.DataFrame({"error_bin": [0, 1, 2, 2]}).to_csv(tmp_path / "bins.csv", index=False)
    pd.DataFrame({"error_mps2": [0.0, 0.15]}).to_parquet(tmp_path / "more.parquet")
    assert main(["fit", str(tmp_path / "sub-01"), str(tmp_path / "bins.csv"), str(tmp_path / "more.parquet"),
                 "--bins", "-0.3,-0.15,0,0.15,0.3", "-o", str(tmp_path / "p.json")]) == 0
    doc = json.loads((tmp_path / "p.json").read_text())
    assert doc["diagnostics"]["out_of_range_errors"] == 2
    assert doc["n_samples"] == 8 + 4 + 2
    assert np.sum(doc["counts"]) == (5 + 1) + 3 + 1  # the missing value splits the session's run


def test_quantile_bins_come_from_the_recorded_errors(tmp_path):
    error_log(tmp_path / "errors.tsv", runs=1, steps=2000)
    assert main(["fit", str(tmp_path / "errors.tsv"), "--bins", "auto:4", "--prior", "uniform", "-o",
                 str(tmp_path / "q.json")]) == 0
    values = json.loads((tmp_path / "q.json").read_text())["bins"]["values_mps2"]
    assert len(values) == 4 and values == sorted(values)


BAD_PROFILES = {
    "bad shape": (lambda d: d.update(Q=[[1.0, 0.0], [0.0, 1.0]]), "'Q'"),
    "rows not summing to 1": (lambda d: d["Q"][0].__setitem__(0, 0.5), "'Q'"),
    "negative entries": (lambda d: d["Q"][1].__setitem__(0, -0.05) or d["Q"][1].__setitem__(1, 0.30), "'Q'"),
    "NaN": (lambda d: d["Q"][2].__setitem__(2, float("nan")), "'Q'"),
    "unknown schema": (lambda d: d.update(schema="driverloop.profile/9"), "'schema'"),
    "bins not increasing": (lambda d: d["bins"].update(values_mps2=[0.3, 0.15, 0.0, -0.15, -0.3]),
                            "'bins.values_mps2'"),
    "missing field": (lambda d: d.pop("counts"), "'counts'"),
    "counts of the wrong shape": (lambda d: d.update(counts=[[0, 0], [0, 0]]), "'counts'"),
}


@pytest.mark.parametrize("case", sorted(BAD_PROFILES))
def test_every_profile_validation_failure_exits_2_with_one_line_naming_the_field(case, tmp_path, capsys):
    doc = json.loads(json.dumps(load_profile("paper-scenario-1").to_json()))
    change, field = BAD_PROFILES[case]
    change(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    assert main(["profile", "show", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err and str(path) in err and "Traceback" not in err


@pytest.mark.parametrize("content, named", [(None, "no such profile file"), ("{not json", "not JSON"),
                                            ("[1, 2]", "JSON object")])
def test_a_missing_or_non_json_profile_exits_2(content, named, tmp_path, capsys):
    path = tmp_path / "p.json"
    if content is not None:
        path.write_text(content)
    assert main(["profile", "show", str(path)]) == 2
    assert named in capsys.readouterr().err


def test_profile_show_prints_q_and_draws_a_heatmap(tmp_path, capsys):
    assert main(["profile", "show", "over-correcting", "--plot", str(tmp_path / "q.png")]) == 0
    out = capsys.readouterr().out
    assert "over-correcting (illustrative)" in out and "conditional mean" in out
    assert (tmp_path / "q.png").read_bytes()[:4] == b"\x89PNG"


def test_profile_compare_finds_the_rows_that_differ_beyond_uncertainty(tmp_path, capsys):
    error_log(tmp_path / "errors.tsv", runs=4, steps=3000)
    main(["fit", str(tmp_path / "errors.tsv"), "--bins", "-0.3,-0.15,0,0.15,0.3", "--prior", "uniform", "-o",
          str(tmp_path / "fitted.json")])
    capsys.readouterr()
    assert main(["profile", "compare", "over-correcting", str(tmp_path / "fitted.json"), "--json"]) == 0
    same = json.loads(capsys.readouterr().out)
    assert same["max_total_variation"] < 0.08
    assert main(["profile", "compare", "paper-scenario-1", str(tmp_path / "fitted.json"), "--json"]) == 0
    different = json.loads(capsys.readouterr().out)
    assert all(row["differs"] for row in different["rows"][1:4])


@pytest.mark.parametrize("argv, named", [
    (["--bins", "0.1,0.0"], "--bins"), (["--bins", "auto:1"], "--bins"),
    (["--bins", "-0.3,0,0.3", "--prior", "paper"], "--prior paper"),
])
def test_bad_fit_options_exit_2(argv, named, tmp_path, capsys):
    error_log(tmp_path / "e.tsv", runs=1, steps=50)
    assert main(["fit", str(tmp_path / "e.tsv"), *argv, "-o", str(tmp_path / "o.json")]) == 2
    assert named in capsys.readouterr().err


def test_fit_names_a_file_without_an_error_column(tmp_path, capsys):
    pd.DataFrame({"speed": [1, 2]}).to_csv(tmp_path / "x.csv", index=False)
    assert main(["fit", str(tmp_path / "x.csv"), "--bins", "-0.1,0,0.1", "-o", str(tmp_path / "o.json")]) == 2
    assert "error_mps2" in capsys.readouterr().err


def profile_document() -> dict:
    return json.loads(json.dumps(load_profile("paper-scenario-1").to_json()))


def one_line_error(capsys) -> str:
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "internal error" not in err, err
    return err


HOSTILE_PROFILES = {
    "16 MiB and more": (lambda path: path.write_bytes(b" " * MAX_PROFILE_BYTES + b"{}"), "16 MiB"),
    "nested deeper than Python's JSON reader goes": (lambda path: path.write_text("[" * 100_000), "nested"),
    "nested deeply in a field the schema leaves free": (
        lambda path: path.write_text(json.dumps({**profile_document(), "description": [[[[]]]]})
                                     .replace("[[[[]]]]", "[" * 900 + "]" * 900)), "nested"),
    "a driver id of two lines": (lambda path: path.write_text(json.dumps({**profile_document(),
                                                                          "driver_id": "a\nb"})), "'driver_id'"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE_PROFILES))
def test_load_profile_refuses_huge_or_deeply_nested_files_with_a_profile_error_naming_the_file(case, tmp_path):
    write, named = HOSTILE_PROFILES[case]
    path = tmp_path / "hostile.json"
    write(path)
    with pytest.raises(ProfileError, match=named) as caught:
        load_profile(path)
    assert str(path) in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize("case", ["16 MiB and more", "nested deeper than Python's JSON reader goes"])
@pytest.mark.parametrize("command", ["profile show", "fit --prior"])
def test_commands_that_read_profiles_exit_2_on_huge_or_deeply_nested_files(case, command, tmp_path, capsys):
    path = tmp_path / "hostile.json"
    HOSTILE_PROFILES[case][0](path)
    if command == "profile show":
        argv = ["profile", "show", str(path)]
    else:
        error_log(tmp_path / "e.tsv", runs=1, steps=50)
        argv = ["fit", str(tmp_path / "e.tsv"), "--bins", "-0.3,-0.15,0,0.15,0.3", "--prior", str(path),
                "-o", str(tmp_path / "o.json")]
    assert main(argv) == 2
    assert str(path) in one_line_error(capsys)
    assert not (tmp_path / "o.json").exists()


def test_fit_refuses_to_overwrite_its_output_unless_told_to(tmp_path, capsys):
    error_log(tmp_path / "e.tsv", runs=1, steps=200)
    target = tmp_path / "driver.json"
    target.write_text("an earlier profile")
    argv = ["fit", str(tmp_path / "e.tsv"), "--bins", "-0.3,-0.15,0,0.15,0.3", "-o", str(target)]
    assert main(argv) == 2
    assert "--overwrite" in one_line_error(capsys) and target.read_text() == "an earlier profile"
    assert main([*argv, "--overwrite"]) == 0
    assert load_profile(target).driver_id == "driver"


@pytest.mark.parametrize("output, named", [("folder", "is a folder"), ("profile.txt", ".json"),
                                           ("/proc/profile.json", "cannot write"), ("", "empty path")])
def test_fit_checks_its_output_place_before_reading_any_input(output, named, tmp_path, capsys):
    (tmp_path / "folder").mkdir()
    target = output if output.startswith("/") or not output else str(tmp_path / output)
    assert main(["fit", str(tmp_path / "missing.tsv"), "--bins", "auto:5", "-o", target]) == 2
    assert named in one_line_error(capsys)  # the output is refused first, not the missing input
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"] and not any((tmp_path / "folder").iterdir())


@pytest.mark.parametrize("driver_id", ["", "two\nlines", "x" * 201])
def test_a_driver_id_is_one_line_of_printable_text(driver_id, tmp_path, capsys):
    error_log(tmp_path / "e.tsv", runs=1, steps=50)
    assert main(["fit", str(tmp_path / "e.tsv"), "--bins", "-0.3,-0.15,0,0.15,0.3", "--driver-id", driver_id,
                 "-o", str(tmp_path / "o.json")]) == 2
    assert "--driver-id" in one_line_error(capsys) and not (tmp_path / "o.json").exists()


def test_a_driver_id_is_a_field_and_names_no_file(tmp_path):
    error_log(tmp_path / "e.tsv", runs=1, steps=50)
    assert main(["fit", str(tmp_path / "e.tsv"), "--bins", "-0.3,-0.15,0,0.15,0.3", "--driver-id", "../../x y",
                 "-o", str(tmp_path / "o.json")]) == 0
    assert load_profile(tmp_path / "o.json").driver_id == "../../x y"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.tsv", "o.json"]


@pytest.mark.parametrize("plot, named", [("q.txt", ".png"), ("figures", "is a folder"), ("q", ".png")])
def test_profile_show_refuses_a_plot_it_cannot_draw_before_printing_anything(plot, named, tmp_path, capsys):
    (tmp_path / "figures").mkdir()
    assert main(["profile", "show", "paper-scenario-1", "--plot", str(tmp_path / plot)]) == 2
    assert named in one_line_error(capsys)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["figures"]


@pytest.mark.parametrize("suffix, magic", [(".svg", b"<?xml"), (".pdf", b"%PDF")])
def test_profile_show_draws_svg_and_pdf_and_replaces_an_earlier_figure(suffix, magic, tmp_path, capsys):
    figure = tmp_path / f"q{suffix}"
    figure.write_text("an earlier figure")
    assert main(["profile", "show", "over-correcting", "--plot", str(figure)]) == 0
    assert figure.read_bytes().startswith(magic) and f"wrote {figure}" in capsys.readouterr().out


@pytest.mark.parametrize("action", ["show", "compare"])
def test_profile_show_and_compare_give_examples_under_help(action, capsys):
    with pytest.raises(SystemExit) as exited:
        main(["profile", action, "--help"])
    assert exited.value.code == 0
    out = capsys.readouterr().out
    examples = out[out.index("examples:"):].splitlines()[1:]
    assert examples and all(line.strip().startswith(f"driverloop profile {action} ") for line in examples if line)


BAD_TABLES = {  # file name, content, what the one line must name besides the file
    "an infinite error": ("e.tsv", "error_mps2\n0.1\ninf\n0.2\n", ("'error_mps2'", "row 2")),
    "a minus-infinite error": ("e.tsv", "error_mps2\n0.1\n-inf\n0.2\n", ("'error_mps2'", "row 2")),
    "a bin of 1e30": ("e.tsv", "error_bin\n0\n1000000000000000000000000000000\n2\n", ("'error_bin'", "row 2")),
    "a negative bin": ("e.tsv", "error_bin\n0\n1\n-1\n", ("'error_bin'", "row 3")),
    "a fractional bin": ("e.tsv", "error_bin\n0\n1.5\n2\n", ("'error_bin'", "row 2")),
    "a ragged CSV row": ("e.csv", "error_mps2,run\n0.1,1\n0.2,1,7,8\n0.1,1\n", ("cannot be read",)),
    "an unterminated quote": ("e.csv", 'error_mps2,run\n"0.1,1\n0.2,1\n', ("cannot be read",)),
    "only missing values": ("e.tsv", "error_mps2\nnan\nnan\nnan\n", ("fewer than two",)),
    "a header only": ("e.tsv", "error_mps2\n", ("fewer than two",)),
    "one sample": ("e.tsv", "error_mps2\n0.1\n", ("fewer than two",)),
}


@pytest.mark.parametrize("case", sorted(BAD_TABLES))
def test_fit_refuses_a_bad_table_in_one_line_naming_the_file_column_and_row_and_writes_nothing(case, tmp_path,
                                                                                              capsys):
    name, content, named = BAD_TABLES[case]
    (tmp_path / name).write_text(content)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning on the way either
        assert main(["fit", str(tmp_path / name), "--bins", "-0.3,-0.15,0,0.15,0.3", "-o",
                     str(tmp_path / "p.json")]) == 2
    err = one_line_error(capsys)
    assert all(part in err for part in (name, *named)), err
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


@pytest.mark.parametrize("bins", [",".join(f"{v:.4f}" for v in np.linspace(-1, 1, 51)),
                                  ",".join(f"{v:.5f}" for v in np.linspace(-1, 1, 10_000)), "auto:51", "auto:100000"])
def test_fit_takes_at_most_50_bins_and_says_so_before_reading_any_input(bins, tmp_path, capsys):
    assert main(["fit", str(tmp_path / "missing.tsv"), "--bins", bins, "--prior", "uniform", "-o",
                 str(tmp_path / "p.json")]) == 2
    err = one_line_error(capsys)
    assert "--bins" in err and "2 to 50 bins" in err and len(err) < 200


def test_fit_takes_50_bins(tmp_path):
    error_log(tmp_path / "e.tsv", runs=1, steps=400)
    assert main(["fit", str(tmp_path / "e.tsv"), "--bins", "auto:50", "--prior", "uniform", "-o",
                 str(tmp_path / "p.json")]) == 0
    assert np.array(json.loads((tmp_path / "p.json").read_text())["Q"]).shape == (50, 50)


@pytest.mark.parametrize("strength", ["nan", "inf", "-inf", "-1", "1e300"])
def test_fit_prior_strength_is_a_finite_number_from_0_to_a_million(strength, tmp_path, capsys):
    error_log(tmp_path / "e.tsv", runs=1, steps=50)
    assert main(["fit", str(tmp_path / "e.tsv"), "--bins", "-0.3,-0.15,0,0.15,0.3",
                 f"--prior-strength={strength}", "-o", str(tmp_path / "p.json")]) == 2
    assert "--prior-strength" in one_line_error(capsys)
    assert not (tmp_path / "p.json").exists()
