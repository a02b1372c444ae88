"""The classes of malformed input files of issue 11: ``json``, ``protocol``, ``toml`` and ``tables``.

``json`` are driver profiles that are not profiles (nested deep, huge numbers, not UTF-8, NaN)
for every command that reads one; ``protocol`` are study protocols wrong in one block or
setting; ``toml`` are scenario, grid and protocol files and ``--set`` values of the wrong type,
key or syntax; ``tables`` are the error tables ``driverloop fit`` cannot fit. Each builder
returns :class:`kit.Case` objects.
"""

import json
import math

from kit import (BINS, FOLDER, REPRO, SESSION, SWEEP, Case, deep_in_field, deep_list, deep_object,
                           errors_tsv, grid, long_integer_profile, parquet, profile_doc, profile_with, protocol,
                           protocol_doc, scenario, sim_file, toml_document)


PROFILE_READERS = {
    "profile show": lambda f: (("profile", "show", f), {}),
    "profile compare (first)": lambda f: (("profile", "compare", f, "paper-scenario-1"), {}),
    "profile compare (second)": lambda f: (("profile", "compare", "paper-scenario-1", f), {}),
    "tree --profile": lambda f: (("tree", "--profile", f, "--root", "0"), {}),
    "fit --prior": lambda f: (("fit", "data.tsv", f"--bins={BINS}", "--prior", f, "-o", "p.json"),
                              {"data.tsv": errors_tsv()}),
    "scenario driver.profile": lambda f: (("simulate", "--scenario", "s.toml", "--out", "out"),
                                          {"s.toml": scenario(driver={"profile": f})}),
    "scenario controller.profile": lambda f: (("simulate", "--scenario", "s.toml", "--out", "out"),
                                              {"s.toml": scenario(controller={"name": "passive", "profile": f})}),
    "reproduce --set driver.profile": lambda f: ((*REPRO, "--set", f'driver.profile="{f}"', "--out", "out"), {}),
    "sweep drivers": lambda f: (SWEEP, {"grid.toml": grid(drivers=[f])}),
    "session --synthetic markov:FILE": lambda f: (("session", "--participant", "P01", "--headless", "--synthetic",
                                                   f"markov:{f}", "--duration", "1", "--out", "out"), {}),
    "protocol population_profile": lambda f: ((*SESSION, "--protocol", "p.toml", "--out", "out"),
                                              {"p.toml": protocol({"population_profile": f})}),
}


def json_profiles() -> list[Case]:
    """Class ``json``: driver profiles that are not profiles, for each reader of :data:`PROFILE_READERS`."""
    k = "json"
    c = []

    def add(what, reader, content, name="bad.json"):
        argv, files = PROFILE_READERS[reader](name)
        c.append(Case(k, f"{reader}: {what}", argv, (name,), {**files, name: content}))

    for reader in PROFILE_READERS:
        add("a list nested 100000 deep", reader, deep_list(100000))
        add("an object nested 50000 deep", reader, deep_object(50000))
        add("a profile whose prior is nested 5000 deep", reader, deep_in_field(5000))
    for reader in ("profile show", "tree --profile", "scenario driver.profile"):
        add("a list nested 2000 deep", reader, deep_list(2000))
    for reader in ("profile show", "tree --profile", "fit --prior", "session --synthetic markov:FILE"):
        add("n_samples with 5000 digits", reader, long_integer_profile())
    for reader in ("profile show", "tree --profile"):
        add("not UTF-8", reader, b'{"schema": "driverloop.profile/1", "driver_id": "caf\xe9"}')
    for reader in ("profile show", "scenario driver.profile"):
        add("a byte-order mark", reader, "\ufeff" + json.dumps(profile_doc()))
    add("an empty file", "profile show", "")
    add("null", "profile show", "null")
    add("an empty list", "tree --profile", "[]")
    add("NaN in Q", "profile show", json.dumps(profile_doc()).replace("0.78", "NaN"))
    add("Infinity in the bins", "tree --profile", json.dumps(profile_doc()).replace("-0.3,", "-Infinity,", 1))
    add("1e400 in Q", "profile show", json.dumps(profile_doc()).replace("0.78", "1e400"))
    add("Q of strings", "profile show", profile_with(Q=[["0.2"] * 5] * 5))
    add("no Q", "tree --profile", json.dumps({k2: v for k2, v in profile_doc().items() if k2 != "Q"}))
    add("ragged Q", "profile show", profile_with(Q=[[1.0], [0.5, 0.5]]))
    add("a folder", "profile show", FOLDER, "folder.json")
    add("a folder", "tree --profile", FOLDER, "folder.json")
    return c


def protocols() -> list[Case]:
    """Class ``protocol``: study protocols wrong in one block or setting (checked whole, before a block runs)."""
    k = "protocol"
    argv = (*SESSION, "--protocol", "p.toml", "--out", "out")
    c = []
    for what, settings in (("no '='", ["bogus"]), ("an unknown key", ["controller.mpc.nonexistent=1"]),
                           ("a string horizon", ['controller.mpc.horizon_steps="ten"']),
                           ("tree k = 0", ["controller.mpc.tree.k=0"]), ("an unknown controller",
                                                                          ['controller.name="nope"']),
                           ("zeta width 0", ["controller.mpc.smoothing.zeta_width_mps2=0"]), ("an empty key", ["=1"]),
                           ("a negative step", ["world.step_s=-1"]),
                           ("a 100000-step horizon", ["controller.mpc.horizon_steps=100000"]),
                           ("a bogus tree method", ['controller.mpc.tree.method="bogus"']),
                           ("a number, not a string", [42])):
        c.append(Case(k, f"planner_settings: {what}", argv, ("p.toml", "planner_settings"),
                      {"p.toml": protocol({"planner_settings": settings})}))
    c += [
        Case(k, "first block's scenario missing", argv, ("missing.toml",),
             {"p.toml": protocol(block=0, scenario="missing.toml")}),
        Case(k, "last block's scenario missing", argv, ("missing.toml",),
             {"p.toml": protocol(block=2, scenario="missing.toml")}),
        Case(k, "practice scenario missing", argv, ("missing.toml",),
             {"p.toml": protocol(block=-1, scenario="missing.toml")}),
        Case(k, "a block's scenario 'paper-3'", argv, ("paper-3",), {"p.toml": protocol(block=1, scenario="paper-3")}),
        Case(k, "last block's scenario has an unknown key", argv, ("bad.toml", "colour"),
             {"p.toml": protocol(block=2, scenario="bad.toml"), "bad.toml": scenario(world={"colour": "red"})}),
        Case(k, "last block's scenario has a negative step", argv, ("bad.toml", "step_s"),
             {"p.toml": protocol(block=2, scenario="bad.toml"), "bad.toml": scenario(world={"step_s": -1.0})}),
        Case(k, "last block's scenario starts above v_max", argv, ("bad.toml", ("initial_speed_mps", "v_max_mps")),
             {"p.toml": protocol(block=2, scenario="bad.toml"),
              "bad.toml": scenario(world={"fleet": {"initial_speed_mps": 30.0}})}),
        Case(k, "second block's seed -1", argv, ("p.toml", "seed"), {"p.toml": protocol(block=1, seed=-1)}),
        Case(k, "last block's seed -7", argv, ("p.toml", "seed"), {"p.toml": protocol(block=2, seed=-7)}),
        Case(k, "a block seed 1.5", argv, ("p.toml", "seed"), {"p.toml": protocol(block=2, seed=1.5)}),
        Case(k, "population_profile missing", argv, ("missing.json",),
             {"p.toml": protocol({"population_profile": "missing.json"})}),
        Case(k, "population_profile names no shipped profile", argv, ("heavy",),
             {"p.toml": protocol({"population_profile": "heavy"})}),
        Case(k, "counterbalance random", argv, ("p.toml", "counterbalance"),
             {"p.toml": protocol({"counterbalance": "random"})}),
        Case(k, "no blocks", argv, ("p.toml", "blocks"),
             {"p.toml": toml_document({k2: v for k2, v in protocol_doc().items() if k2 != "blocks"} | {"blocks": []})}),
        Case(k, "last block's condition bogus", argv, ("p.toml", "condition"),
             {"p.toml": protocol(block=2, condition="bogus")}),
        Case(k, "second block's duration 0", ("session", "--participant", "P01", "--headless", "--synthetic",
                                              "markov:paper-scenario-1", "--protocol", "p.toml", "--out", "out"),
             ("p.toml", "duration_s"), {"p.toml": protocol(block=1, duration_s=0.0)}),
        Case(k, "practice duration -1", ("session", "--participant", "P01", "--headless", "--synthetic",
                                         "markov:paper-scenario-1", "--protocol", "p.toml", "--out", "out"),
             ("p.toml", "duration_s"), {"p.toml": protocol(block=-1, duration_s=-1.0)}),
        Case(k, "last block has an unknown key", argv, ("p.toml", "speed"), {"p.toml": protocol(block=2, speed=3)}),
        Case(k, "prior_strength -1", argv, ("p.toml", "prior_strength"),
             {"p.toml": protocol({"prior_strength": -1.0})}),
        Case(k, "lead_vehicle_gap_m -5", argv, ("p.toml", "lead_vehicle_gap_m"),
             {"p.toml": protocol({"lead_vehicle_gap_m": -5.0})}),
        Case(k, "excitation_mps beyond the band's floor", argv, ("p.toml", "excitation_mps"),
             {"p.toml": protocol({"advice": "planned", "excitation_mps": 2.0})}),
        Case(k, "excitation_mps negative", argv, ("p.toml", "excitation_mps"),
             {"p.toml": protocol({"excitation_mps": -0.5})}),
        Case(k, "fuel_count_s beyond its bound", argv, ("p.toml", "fuel_count_s"),
             {"p.toml": protocol({"fuel_count_s": 1e6})}),
        Case(k, "fuel_count_s a word", argv, ("p.toml", "fuel_count_s"),
             {"p.toml": protocol({"fuel_count_s": "long"})}),
        Case(k, "excitation_in_blocks a number", argv, ("p.toml", "excitation_in_blocks"),
             {"p.toml": protocol({"excitation_in_blocks": 3})}),
        Case(k, "advice planed (misspelt)", argv, ("p.toml", "advice"), {"p.toml": protocol({"advice": "planed"})}),
        Case(k, "--protocol names no file", (*SESSION, "--protocol", "nope.toml", "--out", "out"), ("nope.toml",)),
        Case(k, "--protocol names a folder", (*SESSION, "--protocol", "folder.toml", "--out", "out"), ("folder.toml",),
             {"folder.toml": FOLDER}),
        Case(k, "blocks is a string", argv, ("p.toml", "blocks"),
             {"p.toml": toml_document({k2: v for k2, v in protocol_doc().items() if k2 != "blocks"}
                                      | {"blocks": "b"})}),
        Case(k, "practice is a number", argv, ("p.toml", "practice"),
             {"p.toml": toml_document({k2: v for k2, v in protocol_doc().items() if k2 != "practice"}
                                      | {"practice": 5})}),
    ]
    return c

def tomls() -> list[Case]:
    """Class ``toml``: scenario, grid and protocol files, and ``--set`` values, of the wrong key, type or syntax."""
    k = "toml"
    c = [
        sim_file("unknown top-level key", k, "durations", durations=5),
        sim_file("a typo in [world]", k, "duraton_s", world={"duraton_s": 5.0}),
        sim_file("unknown key in [world.vehicle]", k, "colour", world={"vehicle": {"colour": "red"}}),
        sim_file("unknown key in [controller.mpc.tree]", k, "depth", controller={"mpc": {"tree": {"depth": 3}}}),
        sim_file("duration as a string", k, "duration_s", world={"duration_s": "400"}),
        sim_file("step as a boolean", k, "step_s", world={"step_s": True}),
        sim_file("positions as a string", k, "initial_positions_m", world={"fleet": {"initial_positions_m": "0"}}),
        sim_file("a string among the bins", k, "bins_mps2", driver={"bins_mps2": [0.1, "a"]}),
        sim_file("transition as a number", k, "transition", driver={"transition": 5}),
        sim_file("controller name as a number", k, "name", controller={"name": 3}),
        sim_file("discounted as a string", k, "discounted", controller={"mpc": {"discounted": "smpc"}}),
        sim_file("a fractional capacity", k, "capacities", controller={"mpc": {"capacities": [1.5]}}),
        sim_file("a fractional route_light", k, "route_light", world={"route_light": 6.5}),
        sim_file("initial_bin with 23 digits", k, "initial_bin", driver={"initial_bin": 10 ** 22}),
        sim_file("duration inf", k, "duration_s", world={"duration_s": math.inf}),
        sim_file("duration nan", k, "duration_s", world={"duration_s": math.nan}),
        sim_file("learning enabled = 1", k, "enabled", controller={"learning": {"enabled": 1}}),
    ]
    sim = ("simulate", "--scenario", "s.toml", "--out", "out")
    c += [
        Case(k, "world = 5", sim, ("s.toml", "world"), {"s.toml": 'name = "x"\nworld = 5\n'}),
        Case(k, "tree = []", sim, ("s.toml", "tree"), {"s.toml": "[controller.mpc]\ntree = []\n"}),
        Case(k, "driver.human = 'x'", sim, ("s.toml", "human"), {"s.toml": '[driver]\nhuman = "x"\n'}),
        Case(k, "a scenario with a byte-order mark", sim, ("s.toml", ("BOM", "byte-order", "byte order")),
             {"s.toml": "\ufeff" + scenario()}),
        Case(k, "a syntax error", sim, ("s.toml",), {"s.toml": "world = {\n"}),
        Case(k, "Latin-1 bytes", sim, ("s.toml",), {"s.toml": b'name = "caf\xe9"\n'}),
        Case(k, "binary garbage", sim, ("s.toml",), {"s.toml": bytes(range(256)) * 4}),
        Case(k, "an array nested 10000 deep", sim, ("s.toml",), {"s.toml": "x = " + deep_list(10000) + "\n"}),
        Case(k, "inline tables nested 3000 deep", sim, ("s.toml",),
             {"s.toml": "x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n"}),
        Case(k, "a duplicate key", sim, ("s.toml",), {"s.toml": 'name = "a"\nname = "b"\n'}),
        Case(k, "--scenario names no file", ("simulate", "--scenario", "nope.toml", "--out", "out"), ("nope.toml",)),
        Case(k, "--scenario names a folder", ("simulate", "--scenario", "folder.toml", "--out", "out"),
             ("folder.toml",), {"folder.toml": FOLDER}),
        Case(k, "--scenario names a TSV", ("simulate", "--scenario", "data.tsv", "--out", "out"), ("data.tsv",),
             {"data.tsv": errors_tsv()}),
        Case(k, "reproduce --scenarios names a folder", (*REPRO[:3], "--scenarios", "folder.toml", *REPRO[5:],
                                                         "--out", "out"), ("folder.toml",), {"folder.toml": FOLDER}),
    ]
    c += [Case(k, f"grid: {what}", SWEEP, ("grid.toml", name), {"grid.toml": text}) for what, name, text in (
        ("an unknown key", "seed", grid(seed=0)),
        ("seeds as a string", "seeds", grid(seeds="0")),
        ("seeds count 0", "count", grid(seeds={"start": 0, "count": 0})),
        ("seeds start a string", "start", grid(seeds={"start": "a", "count": 1})),
        ("a bogus controller", "controllers", grid(controllers=["bogus"])),
        ("no controllers", "controllers", grid(controllers=[])),
        ("no scenarios", "scenarios", grid(scenarios=[])),
        ("two variants named alike", "variants", grid(variants=[{"name": "a"}, {"name": "a"}])),
        ("duration -1", "duration_s", grid(duration_s=-1.0)),
        ("a driver that is a number", "drivers", grid(drivers=[1])),
        ("a fractional seed", "seeds", grid(seeds=[0.5])),
        ("an unknown key in seeds", "step", grid(seeds={"start": 0, "count": 1, "step": 2})),
        ("variants as a string", "variants", grid(variants="x")),
        ("a syntax error", "grid.toml", "scenarios = [\n"),
    )]
    c += [
        Case(k, "grid: a scenario file missing", SWEEP, ("missing.toml",),
             {"grid.toml": grid(scenarios=["missing.toml"])}),
        Case(k, "grid: a driver profile missing", SWEEP, ("nonexistent-profile",),
             {"grid.toml": grid(drivers=["nonexistent-profile"])}),
        Case(k, "grid: a variant setting without '='", SWEEP, ("nokey", ("grid.toml", "variants")),
             {"grid.toml": grid(variants=[{"name": "v", "settings": ["nokey"]}])}),
        Case(k, "grid: a setting of an unknown key", SWEEP, ("bogus", ("grid.toml", "settings")),
             {"grid.toml": grid(settings=["bogus.key=1"])}),
        Case(k, "grid: a byte-order mark", SWEEP, ("grid.toml", ("BOM", "byte-order", "byte order")),
             {"grid.toml": "\ufeff" + grid()}),
        Case(k, "grid: no such file", ("sweep", "nope.toml", "--out", "out"), ("nope.toml",)),
    ]
    argv = (*SESSION, "--protocol", "p.toml", "--out", "out")
    c += [
        Case(k, "protocol: an unknown top-level key", argv, ("p.toml", "colour"),
             {"p.toml": protocol({"colour": "red"})}),
        Case(k, "protocol: a byte-order mark", argv, ("p.toml", ("BOM", "byte-order", "byte order")),
             {"p.toml": "\ufeff" + protocol()}),
        Case(k, "protocol: a syntax error", argv, ("p.toml",), {"p.toml": "[practice\n"}),
        Case(k, "protocol: blocks as a table", argv, ("p.toml", "blocks"),
             {"p.toml": toml_document({k2: v for k2, v in protocol_doc().items() if k2 != "blocks"}
                                      | {"blocks": {"name": "x"}})}),
    ]
    c += [Case(k, f"reproduce --set {what}", (*REPRO, "--set", setting, "--out", "out"), names_)
          for what, setting, names_ in (
              ("without '='", "noequals", ("--set",)), ("with an empty key", "=5", ("--set",)),
              ("with a value that is not TOML", "world.step_s=abc", ("step_s",)),
              ("of an unknown key", "world.nokey=1", ("nokey",)),
              ("below a number", "world.step_s.x=1", ("step_s",)),
              ("of a string step", 'world.step_s="0.5"', ("step_s",)),
              ("replacing a table", "world=5", ("world",)),
              ("of an unknown controller", 'controller.name="bogus"', ("controller.name",)),
              ("with a blank key", " =1", ("--set",)))]
    return c


def tables() -> list[Case]:
    """Class ``tables``: the error tables and session folders ``driverloop fit`` cannot fit."""
    k = "tables"

    def add(what, name, content, argv=None):
        c.append(Case(k, f"fit {what}", argv or ("fit", name, f"--bins={BINS}", "-o", "p.json"), (name,),
                      {name: content}))

    c: list[Case] = []
    add("a TSV with no error column", "data.tsv", "x\ty\n1\t2\n3\t4\n")
    add("a string among the errors", "data.tsv", "error_mps2\n0.1\nabc\n0.2\n")
    add("only missing values", "data.tsv", "error_mps2\nnan\nnan\nnan\n")
    add("an empty file", "data.tsv", "")
    add("a header only", "data.tsv", "error_mps2\n")
    add("binary garbage", "data.tsv", bytes(range(256)) * 8)
    add("a text file named .parquet", "data.parquet", errors_tsv())
    add("a CSV with tabs", "data.csv", "error_mps2\trun\n0.1\t1\n0.2\t1\n")
    add("negative bins", "data.tsv", "error_bin\n0\n-1\n2\n")
    add("fractional bins", "data.tsv", "error_bin\n0\n1.5\n2\n")
    add("bin 9 of 5", "data.tsv", "error_bin\n0\n9\n2\n")
    add("bin 1e30", "data.tsv", "error_bin\n0\n1000000000000000000000000000000\n2\n")
    add("an infinite error", "data.tsv", "error_mps2\n0.1\ninf\n0.2\n")
    add("a minus-infinite error", "data.tsv", "error_mps2\n0.1\n-inf\n0.2\n")
    add("a ragged row", "data.csv", "error_mps2,run\n0.1,1\n0.2,1,7,8\n0.1,1\n")
    add("an unterminated quote", "data.csv", 'error_mps2,run\n"0.1,1\n0.2,1\n')
    add("Latin-1 bytes", "data.tsv", b"error_mps2\tnote\n0.1\tcaf\xe9\n0.2\tb\n")
    add("one sample", "data.tsv", "error_mps2\n0.1\n")
    add("a parquet file of strings", "data.parquet", parquet({"error_mps2": ["a", "b", "c"]}))
    add("a parquet file of missing values", "data.parquet", parquet({"error_mps2": [None, None, None]}))
    add("a folder named .tsv", "data.tsv", FOLDER)
    c += [
        Case(k, "fit a folder without session files", ("fit", "folder", f"--bins={BINS}", "-o", "p.json"),
             ("folder",), {"folder/notes.txt": "nothing\n"}),
        Case(k, "fit a session folder with a malformed run", ("fit", "lab", f"--bins={BINS}", "-o", "p.json"),
             ("run-1_beh.tsv",), {"lab/sub-P01/ses-1/beh/sub-P01_ses-1_task-ecodrive_run-1_beh.tsv":
                                  "onset_s\tx\n0\t1\n"}),
        Case(k, "fit a session folder with garbage in a run", ("fit", "lab", f"--bins={BINS}", "-o", "p.json"),
             ("run-1_beh.tsv",), {"lab/sub-P01/ses-1/beh/sub-P01_ses-1_task-ecodrive_run-1_beh.tsv":
                                  bytes(range(256)) * 8}),
        Case(k, "fit a file that does not exist", ("fit", "missing.tsv", f"--bins={BINS}", "-o", "p.json"),
             ("missing.tsv",)),
        Case(k, "fit a .txt file", ("fit", "data.txt", f"--bins={BINS}", "-o", "p.json"), ("data.txt",),
             {"data.txt": errors_tsv()}),
        Case(k, "fit a good file and a broken one", ("fit", "good.tsv", "bad.tsv", f"--bins={BINS}", "-o", "p.json"),
             ("bad.tsv",), {"good.tsv": errors_tsv(), "bad.tsv": "error_mps2\nabc\n"}),
    ]
    return c
