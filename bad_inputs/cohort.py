"""Issue 18's class of bad inputs, ``cohort``: what ``driverloop cohort`` must refuse.

A part of the corpus that ``corpus()`` of ``bad_inputs/run.py`` lists, built with
:mod:`kit` only: kinds, counts and numbering out of range, flags that do not
go together, protocols it cannot run, places it cannot write, and roots it must not mix
into (another protocol's runs, a session's own participant, a cohort of another
configuration, a corrupt cohort record). Each must exit 2 with one line naming the flag,
key or file, and leave the root as it was (the runner compares the whole folder).
"""

from kit import FOLDER, Case, protocol

KIND = "cohort"
COHORT = ("cohort", "--synthetic", "perfect", "--duration", "2", "--workers", "1")
"""A small cohort: perfect followers, 2 s blocks, in this process."""


def cohort() -> list[Case]:
    """Bad input to ``driverloop cohort``: refused in one line with nothing written."""
    k, run = KIND, (*COHORT, "--participants", "1")
    c = [
        Case(k, "an unknown kind", ("cohort", "--synthetic", "robot", "--participants", "2", "--out", "C"),
             ("--synthetic",)),
        Case(k, "an empty kind", ("cohort", "--synthetic", "", "--participants", "2", "--out", "C"), ("--synthetic",)),
        Case(k, "a markov kind without a profile", ("cohort", "--synthetic", "markov:", "--participants", "2",
                                                    "--out", "C"), ("--synthetic",)),
        Case(k, "a markov profile that is not JSON", ("cohort", "--synthetic", "markov:p.json", "--participants", "2",
                                                      "--out", "C"), ("p.json",), {"p.json": "{not json"}),
        Case(k, "no participants", (*COHORT, "--participants", "0", "--out", "C"), ("--participants",)),
        Case(k, "negative participants", (*COHORT, "--participants=-3", "--out", "C"), ("--participants",)),
        Case(k, "a thousand participants", (*COHORT, "--participants", "1000", "--out", "C"), ("--participants",)),
        Case(k, "participants beyond 64 bits", (*COHORT, "--participants", str(2 ** 64), "--out", "C"),
             ("--participants",)),
        Case(k, "participants not a number", (*COHORT, "--participants", "twelve", "--out", "C"), ("--participants",)),
        Case(k, "a first participant of 0", (*run, "--first-participant", "0", "--out", "C"), ("--first-participant",)),
        Case(k, "numbering beyond P999", (*COHORT, "--participants", "10", "--first-participant", "995",
                                          "--out", "C"), ("--first-participant",)),
        Case(k, "a first participant beyond 64 bits", (*run, "--first-participant", str(2 ** 70), "--out", "C"),
             ("--first-participant",)),
        Case(k, "no workers", (*run[:-2], "--workers", "0", "--participants", "1", "--out", "C"), ("--workers",)),
        Case(k, "workers and a scheduler", (*run, "--scheduler", "tcp://127.0.0.1:1", "--out", "C"),
             (("--workers", "--scheduler"),)),
        Case(k, "a scheduler that is no address", ("cohort", "--synthetic", "perfect", "--participants", "1",
                                                   "--scheduler", "nowhere", "--out", "C"), ("--scheduler",)),
        Case(k, "a scheduler nobody answers at", ("cohort", "--synthetic", "perfect", "--participants", "1",
                                                  "--duration", "2", "--scheduler", "tcp://127.0.0.1:9",
                                                  "--out", "C"), ("--scheduler",), timeout_s=60),
        Case(k, "a scheduler with a protocol's scenario file", (
            "cohort", "--synthetic", "perfect", "--participants", "1", "--scheduler", "tcp://127.0.0.1:9",
            "--protocol", "p.toml", "--out", "C"), ("--scheduler", "road.toml"),
             {"p.toml": protocol(block=0, scenario="road.toml"), "road.toml": 'name = "road"\n'}),
        Case(k, "a duration of 0", (*run, "--duration", "0", "--out", "C"), ("--duration",)),
        Case(k, "a duration of NaN", (*run, "--duration", "nan", "--out", "C"), ("--duration",)),
        Case(k, "an unknown advice", (*run, "--advice", "loud", "--out", "C"), ("--advice",)),
        Case(k, "an unknown keyboard mode", ("cohort", "--synthetic", "keyboard", "--participants", "1",
                                             "--keyboard-mode", "pogo", "--out", "C"), ("--keyboard-mode",)),
        Case(k, "an error scale for perfect followers", (*run, "--error-scale", "passive=2", "--out", "C"),
             ("--error-scale",)),
        Case(k, "an error scale of an unknown condition", (
            "cohort", "--synthetic", "pedal", "--participants", "1", "--error-scale", "loud=2", "--out", "C"),
             ("--error-scale",)),
        Case(k, "a protocol that is not TOML", (*run, "--protocol", "p.toml", "--out", "C"), ("p.toml",),
             {"p.toml": "blocks = [\n"}),
        Case(k, "a protocol with a seed beyond 2**32 - 1", (*run, "--protocol", "p.toml", "--out", "C"),
             ("p.toml", "seed"), {"p.toml": protocol(block=0, seed=2 ** 32)}),
        Case(k, "--out a file", (*run, "--out", "taken.txt"), ("--out",), {"taken.txt": "a file\n"}),
        Case(k, "--out empty", (*run, "--out", ""), ("--out",)),
        Case(k, "a root with another protocol's runs", (*run, "--out", "C"), ("--out", "protocol"),
             fixture="cohort-other-protocol"),
        Case(k, "a root with a session's participant", (*run, "--out", "C"), ("--out", "sub-P01"),
             fixture="cohort-session"),
        Case(k, "a cohort rerun with another duration", (*COHORT[:3], "--duration", "3", "--workers", "1",
                                                         "--participants", "1", "--out", "C"),
             ("--out", "duration_s"), fixture="cohort"),
        Case(k, "a cohort rerun with another kind", ("cohort", "--synthetic", "pedal", "--duration", "2",
                                                     "--workers", "1", "--participants", "1", "--out", "C"),
             ("--out", "synthetic"), fixture="cohort"),
        Case(k, "a cohort record that is not JSON", (*run, "--out", "C"), ("driverloop-cohort.json",),
             fixture="cohort", mutate=lambda cwd: (cwd / "C" / "code" / "driverloop-cohort.json").write_text("{")),
        Case(k, "a cohort record whose participants are a list", (*run, "--out", "C"), ("participants",),
             fixture="cohort", mutate=lambda cwd: (cwd / "C" / "code" / "driverloop-cohort.json").write_text(
                 '{"participants": ["P01"]}')),
        Case(k, "a cohort record that is a folder", (*run, "--out", "C"), ("driverloop-cohort.json",),
             {"C/code/driverloop-cohort.json": FOLDER}),
    ]
    return c


FIXTURES = {
    "cohort": [(*COHORT, "--participants", "1", "--out", "C")],
    "cohort-session": [("session", "--participant", "P01", "--headless", "--synthetic", "perfect", "--duration", "2",
                        "--out", "C")],
    "cohort-other-protocol": [("session", "--participant", "P05", "--headless", "--synthetic", "perfect",
                               "--duration", "2", "--protocol", "{bench}/personalisation.toml", "--out", "C")],
}
"""The recorded roots the cases rerun into, as ``bad_inputs/run.py`` builds its fixtures."""
