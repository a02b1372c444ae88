"""The classes of bad flags of issue 11: ``flags`` and ``flag-syntax``.

``flags`` are flag values out of range or naming nothing (zero workers, a scheduler that is
not an address, bins that are not bins, a root outside the profile, devices that do not exist);
``flag-syntax`` are what argparse itself refuses (a word for a number, an unknown flag, a
missing required one). Each builder returns :class:`kit.Case` objects.
"""

import json

from kit import BINS, FOLDER, REPRO, Case, errors_tsv, grid, merged, profile_doc


def flags() -> list[Case]:
    """Class ``flags``: flag values out of range or naming nothing, for every command."""
    k = "flags"
    repro = lambda *extra, names=(): Case(k, "reproduce " + " ".join(extra), ("reproduce", "--runs", "1", "--duration",
                                                                               "5", "--workers", "1", *extra, "--out",
                                                                               "out"), names)
    c = [
        Case(k, "reproduce --runs 0", (*REPRO[:1], "--runs", "0", *REPRO[3:], "--out", "out"), ("--runs",)),
        Case(k, "reproduce --runs -1", (*REPRO[:1], "--runs", "-1", *REPRO[3:], "--out", "out"), ("--runs",)),
        Case(k, "reproduce --workers 0", (*REPRO[:-1], "0", "--out", "out"), ("--workers",)),
        Case(k, "reproduce --workers -1", (*REPRO[:-1], "-1", "--out", "out"), ("--workers",)),
        repro("--scenarios", "1", "--controllers=", names=("--controllers",)),
        repro("--scenarios", "1", "--controllers", "bogus", names=("--controllers",)),
        repro("--scenarios", "1", "--controllers", "glosa,,bogus", names=("--controllers",)),
        repro("--controllers", "glosa", "--scenarios=", names=("--scenarios",)),
        repro("--controllers", "glosa", "--scenarios", "3", names=(("--scenarios", "3"),)),
        repro("--controllers", "glosa", "--scenarios", ",", names=("--scenarios",)),
    ]
    for address in ("notaurl", "tcp://", "http://x:y"):
        c.append(Case(k, f"reproduce --scheduler {address}", ("reproduce", "--runs", "1", "--scenarios", "1",
                                                              "--controllers", "glosa", "--duration", "5",
                                                              "--scheduler", address, "--out", "out"),
                      ("--scheduler",), timeout_s=45))
    c += [Case(k, f"sweep --workers {n}", ("sweep", "grid.toml", f"--workers={n}", "--out", "out"), ("--workers",),
               {"grid.toml": grid()}) for n in ("0", "-1")]
    c.append(Case(k, "sweep --scheduler notaurl", ("sweep", "grid.toml", "--scheduler", "notaurl", "--out", "out"),
                  ("--scheduler",), {"grid.toml": grid()}, timeout_s=45))
    tree = ("tree", "--profile", "paper-scenario-1")
    c += [Case(k, f"tree --root {r}", (*tree, f"--root={r}"), ("--root",)) for r in ("-1", "5", str(10 ** 20))]
    c += [Case(k, f"tree {flag} {v}", (*tree, "--root", "2", "--method", method, f"{flag}={v}"), (flag,))
          for flag, v, method in (("--horizon", "0", "sampled"), ("--horizon", "-1", "most_probable"),
                                  ("--k", "0", "most_probable"), ("--k", "-1", "most_probable"),
                                  ("--n-max", "0", "sampled"), ("--n-max", "-5", "monte_carlo"))]
    c += [Case(k, "tree --profile ''", ("tree", "--profile", "", "--root", "0"), ("--profile",)),
          Case(k, "tree --profile names no file", ("tree", "--profile", "missing.json", "--root", "0"),
               ("missing.json",)),
          Case(k, "tree --profile names no shipped profile", ("tree", "--profile", "paper-scenario-3", "--root", "0"),
               ("paper-scenario-3",))]
    fit = lambda what, bins, names=("--bins",), data=None: Case(
        k, f"fit --bins {what}", ("fit", "data.tsv", f"--bins={bins}", "--prior", "uniform", "-o", "p.json"), names,
        {"data.tsv": data or errors_tsv()})
    c += [fit("empty", ""), fit("a", "a"), fit("one value", "1"), fit("auto:", "auto:"), fit("auto:x", "auto:x"),
          fit("auto:1", "auto:1"), fit("auto:-3", "auto:-3"), fit("0,0", "0,0"), fit("1,0", "1,0"),
          fit("nan,0,1", "nan,0,1"), fit("-inf,0", "-inf,0"), fit("0,,1", "0,,1"), fit("1e400,0", "0,1e400"),
          fit("auto:5 on bin data", "auto:5", data="error_bin\n0\n1\n2\n1\n0\n")]
    c += [Case(k, "fit --prior names nothing", ("fit", "data.tsv", f"--bins={BINS}", "--prior", "bogus-prior", "-o",
                                                "p.json"), ("bogus-prior",), {"data.tsv": errors_tsv()}),
          Case(k, "fit --prior paper with 3 bins", ("fit", "data.tsv", "--bins=-0.2,0,0.2", "-o", "p.json"),
               ("--prior",), {"data.tsv": errors_tsv()}),
          Case(k, "fit --prior names a folder", ("fit", "data.tsv", f"--bins={BINS}", "--prior", "folder", "-o",
                                                 "p.json"), ("folder",), {"data.tsv": errors_tsv(), "folder": FOLDER})]
    three = json.dumps(merged(profile_doc(), {
        "bins": {"values_mps2": [-0.2, 0.0, 0.2], "edges_mps2": [-0.2, -0.1, 0.1, 0.2]},
        "Q": [[0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.5, 0.5]], "counts": [[0] * 3] * 3,
        "intervals": {"level": 0.95, "lower": [[0.0] * 3] * 3, "upper": [[1.0] * 3] * 3}, "driver_id": "three"}))
    c += [Case(k, "profile show names no profile", ("profile", "show", "nope"), ("nope",)),
          Case(k, "profile compare of different bins", ("profile", "compare", "paper-scenario-1", "three.json"),
               (("three", "paper-scenario-1"),), {"three.json": three})]
    c += [Case(k, f"bench --problems {n}", ("bench", f"--problems={n}"), ("--problems",)) for n in ("0", "9", "-1")]
    s = ("session", "--participant", "P01", "--headless", "--synthetic", "markov:paper-scenario-1", "--duration", "1")
    c += [Case(k, f"session {flag} {v}", (*s, f"{flag}={v}", "--out", "out"), (flag,))
          for flag, v in (("--session", "0"), ("--session", "-1"), ("--window", "abc"), ("--window", "0x0"),
                          ("--window", "-1x5"), ("--window", "1280x"), ("--window", "1e3x720"))]
    c += [Case(k, f"session --duration {d}", ("session", "--participant", "P01", "--headless", "--synthetic",
                                              "markov:paper-scenario-1", f"--duration={d}", "--out", "out"),
               ("--duration",)) for d in ("0", "-1", "nan")]
    c += [Case(k, f"session --synthetic {v}", ("session", "--participant", "P01", "--headless", "--synthetic", v,
                                               "--duration", "1", "--out", "out"), (("--synthetic", v),))
          for v in ("bogus", "markov:", "markov:missing", "human:x")]
    c += [Case(k, "session --headless without --synthetic", ("session", "--participant", "P01", "--headless",
                                                             "--duration", "1", "--out", "out"), ("--synthetic",)),
          Case(k, "session --input joystick --device 99 (no joystick)",
               ("session", "--participant", "P01", "--input", "joystick", "--device", "99", "--duration", "1",
                "--out", "out"), ("--device",)),
          Case(k, "session --input joystick --device -1", ("session", "--participant", "P01", "--input", "joystick",
                                                           "--device=-1", "--duration", "1", "--out", "out"),
               ("--device",)),
          Case(k, "session --calibration names a folder", ("session", "--participant", "P01", "--input", "joystick",
                                                           "--calibration", "folder", "--duration", "1", "--out",
                                                           "out"), (("--calibration", "folder", "--device"),),
               {"folder": FOLDER})]
    c += [Case(k, f"calibrate {flag} {v}", ("calibrate", f"{flag}={v}"), (flag,))
          for flag, v in (("--device", "-1"), ("--device", "99"), ("--deadzone", "2"), ("--deadzone", "-0.1"),
                          ("--deadzone", "nan"), ("--deadzone", "0.5"), ("--deadzone", "1"))]
    c += [Case(k, "recover a path that does not exist", ("recover", "missing"), ("missing",)),
          Case(k, "recover ''", ("recover", ""), (("recover", "path", "PATH"),)),
          Case(k, "recover a text file", ("recover", "notes.txt"), ("notes.txt",), {"notes.txt": "hello\n"}),
          Case(k, "recover a table that is not a run", ("recover", "data.tsv"), ("data.tsv",),
               {"data.tsv": errors_tsv()})]
    return c

def flag_syntax() -> list[Case]:
    """Class ``flag-syntax``: what argparse itself refuses."""
    k = "flag-syntax"
    return [Case(k, what, argv, (name,)) for what, argv, name in (
        ("simulate --seed abc", ("simulate", "--seed", "abc", "--out", "out"), "--seed"),
        ("simulate --vehicles 2.5", ("simulate", "--vehicles", "2.5", "--out", "out"), "--vehicles"),
        ("simulate --duration abc", ("simulate", "--duration", "abc", "--out", "out"), "--duration"),
        ("simulate without --out", ("simulate",), "--out"),
        ("simulate --bogus", ("simulate", "--bogus", "--out", "out"), "--bogus"),
        ("simulate --controller bogus", ("simulate", "--controller", "bogus", "--out", "out"), "--controller"),
        ("tree --method bogus", ("tree", "--profile", "paper-scenario-1", "--root", "0", "--method", "bogus"),
         "--method"),
        ("tree without --root", ("tree", "--profile", "paper-scenario-1"), "--root"),
        ("reproduce --runs x", ("reproduce", "--runs", "x", "--out", "out"), "--runs"),
        ("session without --participant", ("session", "--out", "out"), "--participant"),
        ("profile without an action", ("profile",), "ACTION"),
        ("fit without inputs", ("fit", "--bins", "auto:5", "-o", "p.json"), "INPUT"),
        ("calibrate --device x", ("calibrate", "--device", "x"), "--device"),
        ("bench --problems x", ("bench", "--problems", "x"), "--problems"),
    )]
