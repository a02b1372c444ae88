"""The classes of bad places and names of issue 11: ``output``, ``participant`` and ``names``.

``output`` are places results cannot be written to (a file in the way, ``/proc``, ``/dev/null``,
empty or over-long paths) for every command that writes; ``participant`` are participant ids
that are not ids (paths, control characters, digits of other scripts); ``names`` are labels,
variant, driver, scenario and block names that would become paths or inject TOML. Each builder
returns :class:`kit.Case` objects.
"""

import json

from kit import (FIT, FOLDER, REPRO, SCENARIO, SESSION, SIM, SWEEP, TAKEN, Case, errors_tsv, grid, merged,
                           profile_doc, protocol, scenario, toml_document)


def output() -> list[Case]:
    """Class ``output``: places no result can be written to, for every command that writes."""
    k = "output"
    places = [("an existing file", "taken.txt"), ("a file in the way", "taken.txt/sub"),
              ("a folder under /proc", "/proc/driverloop-bad-input/out"), ("the read-only /proc/self", "/proc/self"),
              ("an empty path", ""), ("a blank path", " "), ("/dev/null", "/dev/null"),
              ("a 300-character name", "a" * 300), ("a 4200-character path", "x/" * 2100)]
    commands = {"simulate": (*SIM,), "reproduce": REPRO, "session": SESSION}
    c = []
    for command, base in commands.items():
        for what, place in places:
            if command != "simulate" and what in ("a blank path", "a 4200-character path", "the read-only /proc/self"):
                continue
            c.append(Case(k, f"{command} --out {what}", (*base, "--out", place), ("--out",), dict(TAKEN)))
    for what, place in places[:5]:
        c.append(Case(k, f"sweep --out {what}", ("sweep", "grid.toml", "--workers", "1", "--out", place), ("--out",),
                      {**TAKEN, "grid.toml": grid()}))
    for what, place in (("an existing file", "taken.txt"), ("a file in the way", "taken.txt/sub"),
                        ("a folder under /proc", "/proc/driverloop-bad-input/shots"), ("an empty path", "")):
        c.append(Case(k, f"session --screenshot {what}", (*SESSION, "--screenshot", place, "--out", "out"),
                      ("--screenshot",), dict(TAKEN)))
    fit_o = ("-o", "--output")
    for what, place in (("a folder", "folder"), ("a .txt name", "profile.txt"), ("an empty path", ""),
                        ("a name without a suffix", "profile"), ("a folder under /proc", "/proc/driverloop/p.json"),
                        ("a file in the way", "taken.txt/p.json"), ("a 300-character name", "a" * 300 + ".json"),
                        ("the read-only /proc/self", "/proc/self/p.json")):
        c.append(Case(k, f"fit -o {what}", (*FIT[:3], "-o", place), (fit_o,),
                      {**TAKEN, "data.tsv": errors_tsv(), "folder": FOLDER}))
    for what, place in (("an unknown extension", "heat.xyz"), ("a folder", "folder"), ("an empty path", ""),
                        ("a name without a suffix", "heat"), ("a folder under /proc", "/proc/driverloop/h.png"),
                        ("a file in the way", "taken.txt/h.png"), ("a 300-character name", "a" * 300 + ".png")):
        c.append(Case(k, f"profile show --plot {what}", ("profile", "show", "paper-scenario-1", "--plot", place),
                      ("--plot",), {**TAKEN, "folder": FOLDER}))
    for what, place in (("a folder", "folder"), ("a file in the way", "taken.txt/c.json"),
                        ("a folder under /proc", "/proc/driverloop/c.json"), ("an empty path", "")):
        c.append(Case(k, f"calibrate --calibration {what}", ("calibrate", "--calibration", place),
                      (("--calibration", "--device"),), {**TAKEN, "folder": FOLDER}))
    return c

PARTICIPANTS = {
    "a newline": "P\n01", "a space": "P 01", "a slash": "P/01", "a backslash": "P\\01",
    "an Arabic-Indic digit": "P\u0663", "Arabic-Indic 07": "P\u0660\u0667", "fullwidth digits": "P\uff10\uff17",
    "a mathematical digit": "P\U0001d7d8\U0001d7d9", "300 characters": "x" * 299 + "1", "301 digits": "P" + "1" * 300,
    "an absolute path": "/tmp/P01", "a root path": "/P01", "../../P01": "../../P01", "..": "..", ".": ".",
    "empty": "", "a blank": " ", "a tab": "P01\t", "a hyphen": "P-01", "an underscore": "P_01", "a dot": "P.01",
    "a semicolon": "P01;", "an accented letter": "P\u00e901", "a zero-width space": "P\u200b01",
    "an escape sequence": "P\x1b[31m01", "a carriage return": "P01\r", "a sub- prefix": "sub-P01", "a star": "P*01",
    "a leading dash": "-P01", "a path in the middle": "P01/../../x", "a combining accent": "P0\u03011",
}


def participants() -> list[Case]:
    """Class ``participant``: ``session --participant`` ids that are not ids (:data:`PARTICIPANTS`)."""
    base = ("session", "--headless", "--synthetic", "markov:paper-scenario-1", "--duration", "1", "--out", "out")
    return [Case("participant", f"--participant with {what}", (*base, f"--participant={pid}"), ("--participant",))
            for what, pid in PARTICIPANTS.items()]


def names() -> list[Case]:
    """Class ``names``: labels and names of variants, drivers, scenarios and blocks that would become paths."""
    k = "names"
    c = [Case(k, f"reproduce --label {what}", (*REPRO, f"--label={label}", "--out", "out"), ("--label",))
         for what, label in (("../../evil", "../../evil"), ("a/b", "a/b"), ("..", ".."), ("an absolute path", "/tmp/x"),
                             ("a newline", "a\nb"), ("300 characters", "x" * 300), ("a backslash", "a\\b"),
                             ("a colon", "a:b"), (".", "."))]
    for what, name in (("../../evil", "../../evil"), ("a/b", "a/b"), ("a newline", "a\nb"),
                       ("300 characters", "x" * 300),
                       ("empty", ""), ("..", "..")):
        c.append(Case(k, f"sweep variant name {what}", SWEEP, ("grid.toml", "name"),
                      {"grid.toml": grid(variants=[{"name": name, "settings": []}])}))
    for what, driver in (("a quote", 'a"b'), ("a TOML injection", 'paper-scenario-1"\ncontroller.name="ideal'),
                         ("a newline", "paper-scenario-1\nx"), ("a path up", "../../x")):
        c.append(Case(k, f"sweep driver name with {what}", SWEEP, (("grid.toml", "drivers", driver),),
                      {"grid.toml": grid(drivers=[driver])}))
    for what, name in (("../../evil", "../../evil"), ("a/b", "a/b"), ("a newline", "a\nb"),
                       ("300 characters", "x" * 300),
                       ("empty", "")):
        c.append(Case(k, f"reproduce a scenario named {what}",
                      ("reproduce", "--runs", "1", "--scenarios", "evil.toml", "--controllers", "glosa", "--duration",
                       "5", "--workers", "1", "--out", "out"), ("evil.toml", "name"),
                      {"evil.toml": toml_document(merged(SCENARIO, {"name": name}))}))
        c.append(Case(k, f"sweep a scenario named {what}",
                      SWEEP, ("evil.toml", "name"),
                      {"grid.toml": grid(scenarios=["evil.toml"]),
                       "evil.toml": toml_document(merged(SCENARIO, {"name": name}))}))
    sess = (*SESSION, "--screenshot", "shots", "--protocol", "p.toml", "--out", "out")
    c += [Case(k, "protocol practice named ../../evil with --screenshot", sess, ("p.toml", "name"),
               {"p.toml": protocol(block=-1, name="../../evil")}),
          Case(k, "protocol block named a/b with --screenshot", sess, ("p.toml", "name"),
               {"p.toml": protocol(block=1, name="a/b")})]
    c.append(Case(k, "a relative driver.profile resolved against the working folder, not the scenario's",
                  ("simulate", "--scenario", "sub/s.toml", "--out", "out"), (("driver.profile", "prof.json"),),
                  {"sub/s.toml": scenario(driver={"profile": "prof.json"}),
                   "prof.json": json.dumps(profile_doc())}))
    return c
