"""Issue 11's class ``resume``: reruns into recorded results.

A rerun that would mix with what is recorded (another seed, setting or duration, over a
corrupt episode or ``meta.json``) and a ``driverloop recover`` of a sidecar that is not one
must be refused, naming what differs, with nothing recorded changed. The builder returns
:class:`kit.Case` objects; the recorded runs are the runner's fixtures.
"""

import json
from pathlib import Path

from kit import FIT, FOLDER, SIM, Case, deep_list, errors_tsv, grid, profile_doc, run_folder


def reruns() -> list[Case]:
    """Reruns into recorded results: refused, naming what differs, and nothing of them changed."""
    k = "resume"

    def corrupt(pattern: str, content: bytes | str):
        def mutate(cwd: Path) -> None:
            for path in sorted(cwd.glob(pattern))[:1]:
                path.write_bytes(content if isinstance(content, bytes) else content.encode())
        return mutate

    R = ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "glosa", "--duration", "5", "--workers", "1")
    c = [
        Case(k, "simulate into an earlier result", (*SIM, "--out", "S"), (("--out", "--overwrite"),),
             fixture="simulate"),
        Case(k, "simulate into an earlier result with another seed", (*SIM, "--seed", "3", "--out", "S"),
             (("--out", "--overwrite"),), fixture="simulate"),
        Case(k, "fit -o an existing profile", (*FIT[:3], "-o", "old.json"), (("-o", "--output", "--overwrite"),),
             {"data.tsv": errors_tsv(), "old.json": json.dumps(profile_doc())}),
        Case(k, "reproduce rerun with another --set", (*R, "--set", "world.road.timing.red_s=[30.0, 35.0]",
                                                       "--out", "R"), ("red_s",), fixture="reproduce"),
        Case(k, "reproduce rerun with another glosa gain", (*R, "--set", "controller.glosa.gain_per_s=0.5",
                                                            "--out", "R"), ("gain_per_s",), fixture="reproduce"),
        Case(k, "reproduce rerun with another --duration",
             ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "glosa", "--duration", "6",
              "--workers", "1", "--out", "R"), (("--duration", "duration_s"),), fixture="reproduce"),
        Case(k, "reproduce rerun over a truncated episode JSON", (*R, "--out", "R"), ("episodes",),
             fixture="reproduce", mutate=corrupt("R/episodes/*.json", '{"scenario": ')),
        Case(k, "reproduce rerun over a corrupt episode parquet", (*R, "--out", "R"), ("episodes",),
             fixture="reproduce", mutate=corrupt("R/episodes/*.parquet", b"PAR1 not really")),
        Case(k, "reproduce rerun over a deeply nested meta.json", (*R, "--out", "R"), ("meta.json",),
             fixture="reproduce", mutate=corrupt("R/meta.json", deep_list(100000))),
        Case(k, "reproduce rerun over meta.json = []", (*R, "--out", "R"), ("meta.json",), fixture="reproduce",
             mutate=corrupt("R/meta.json", "[]")),
        Case(k, "sweep rerun with other settings", ("sweep", "grid2.toml", "--workers", "1", "--out", "W"),
             (("grid2.toml", "settings", "gain_per_s"),),
             {"grid2.toml": grid(settings=["controller.glosa.gain_per_s=0.5"])},
             fixture="sweep"),
        Case(k, "sweep rerun with another duration", ("sweep", "grid2.toml", "--workers", "1", "--out", "W"),
             (("grid2.toml", "duration_s"),), {"grid2.toml": grid(duration_s=6.0)}, fixture="sweep"),
        Case(k, "sweep rerun over a truncated episode JSON", ("sweep", "grid.toml", "--workers", "1", "--out", "W"),
             ("episodes",), fixture="sweep", mutate=corrupt("W/episodes/*.json", '{"scenario": ')),
    ]
    for what, sidecar in (("not JSON", "{\"status\": \"runn"), ("a JSON list", "[1, 2]"),
                          ("nested 100000 deep", deep_list(100000)),
                          ("a 5000-digit number", '{"status": "running", "run": ' + "1" * 5000 + "}"),
                          ("not UTF-8", b'{"status": "running", "x": "caf\xe9"}')):
        c.append(Case(k, f"recover a sidecar that is {what}", ("recover", "out"), ("run-1_beh.json",),
                      run_folder(sidecar)))
    c.append(Case(k, "recover a running run whose beh.tsv is a folder", ("recover", "out"), ("beh.tsv",),
                  run_folder('{"status": "running"}', beh=FOLDER)))
    return c
