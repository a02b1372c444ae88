"""Lab-session benchmarks: personalisation, frame timing, the population of HUD participants, the advice-change weight, speed.

Run:
  python bench/session.py personalisation [--driver heavy-footed]        # fast, headless
  python bench/session.py frames [--duration 600] [--advice A] [--plan-trace S] [--view driver|top]  # real time
  python bench/session.py draw [--frames 600]                            # one frame's drawing, per view
  python bench/session.py population [--participants 12] [--duration S] [--jobs 2] [--kinds keyboard,pedal]
                                     [--keyboard-modes ramp,lever] [--keyboard-readings band,literal]
                                     [--advice legacy,followable,planned] [--json FILE]
  python bench/session.py advice-change [--weights 0,1,4] [--participants 6] [--duration S] [--jobs 2] [--json FILE]
  python bench/session.py speed [--synthetic pedal] [--keyboard-mode ramp] [--profile 15] [--against REF]

``personalisation`` drives bench/personalisation.toml (120 s practice, 240 s passive,
240 s personalised, the same lights) with a synthetic Markov driver whose chain differs
from the paper's prior, and prints each block's mpg and the max-row total variation of
the online estimate Q-hat against the driver's true chain (with the legacy advice: the
paper's bins, on which that chain is defined). ``frames`` runs that protocol in real time,
with the default protocol's planner settings it lacks added (the advice-change and
time-gap terms), its fuel count (``fuel_count_s``, before the personalised block) and its
look past the next light (``look_past_s``), its marker share (``marker_share``) and its
view of the road (``view``, or ``--view``), a synthetic keyboard participant at the HUD
and the followable advice, its block durations scaled to ``--duration`` seconds in all
(600: as written), and prints the
frame-interval percentiles, dropped frames and late solves (the target: p99 <= 20 ms,
no late solve). ``draw`` times the drawing of one HUD frame in each view (the driver's
and the top-down, docs/design.md §11.10), in one run. ``population`` is
bench/population.py (docs/design.md §11.6).
``advice-change`` runs followable keyboard (ramp) and pedal participants, and the perfect
follower, on a copy of the default protocol with ``controller.mpc.weights.advice_change=W``
added to its planner settings, per weight W (docs/design.md §11.5), and prints the share of
perfect, personalised - passive, the rms error and the advice's roughness.
``speed`` is bench/session_speed.py: one session's ratio to real time on one core, its
profile, and its recordings against an earlier commit's (docs/design.md §13.1).
"""

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import population as pop  # noqa: E402
from session_speed import speed  # noqa: E402
from driverloop_data import resource  # noqa: E402
from drivermodel.profile import load_profile  # noqa: E402
from study.cli import main as driverloop  # noqa: E402
from study.lab.protocol import load_protocol  # noqa: E402
from study.recording.bids import SIDECAR, find_runs  # noqa: E402

DEFAULT_PROTOCOL = Path(str(resource("protocols/default.toml")))


def run_sidecars(folder: Path) -> list[Path]:
    """The runs' sidecars below ``folder`` (not the root's ``task-ecodrive_beh.json`` data dictionary)."""
    return [run.sidecar for run in find_runs(folder) if run.name is not None and run.has(SIDECAR)]


def sidecars(folder: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in run_sidecars(folder)]


def personalisation(driver: str) -> None:
    with tempfile.TemporaryDirectory() as out:
        driverloop(["session", "--participant", "P01", "--headless", "--synthetic", f"markov:{driver}",
                    "--advice", "legacy", "--protocol", str(HERE / "personalisation.toml"), "--out", out])
        runs = sidecars(Path(out))
        truth = load_profile(driver).chain.transition
        prior = load_profile("paper-scenario-1").chain.transition
        estimate = np.array(runs[-1]["profile_after"]["Q"])
        tv = lambda q: 0.5 * np.abs(q - truth).sum(axis=1)
        steps = sum(r["beh_rows"] for r in runs)
        print(f"driver {driver}; legacy advice; prior paper-scenario-1 (strength 10); {steps} steps")
        print(f"{'block':<14}{'condition':<14}{'mpg':>8}{'distance_m':>12}{'rms_error':>11}")
        for r in runs:
            print(f"{r['block']:<14}{r['condition']:<14}{r['mpg']:>8.2f}{r['distance_m']:>12.0f}"
                  f"{r['rms_error_mps2']:>11.3f}")
        print("row-wise TV of the prior:    " + " ".join(f"{x:.3f}" for x in tv(prior))
              + f"  max {tv(prior).max():.3f}")
        print("row-wise TV of Q-hat at end: " + " ".join(f"{x:.3f}" for x in tv(estimate))
              + f"  max {tv(estimate).max():.3f}")
        passive, personal = runs[1]["mpg"], runs[2]["mpg"]
        print(f"personalised - passive (same lights, same driver errors): {personal - passive:+.2f} mpg")


def toml_value(value) -> str:
    """``value`` (bool, number, string or list of them) as TOML; JSON's string escapes are TOML's."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    return "[" + ", ".join(toml_value(v) for v in value) + "]"


def protocol_copy(source: Path, target: Path, extra_settings=(), total_s: float | None = None,
                  keys: dict | None = None) -> Path:
    """A copy of protocol ``source`` at ``target``, with ``extra_settings`` after its planner settings,
    the top-level ``keys`` set and, given ``total_s``, every block's duration scaled so that the whole
    session lasts that long."""
    data = {**tomllib.loads(Path(source).read_text()), **(keys or {})}
    data["planner_settings"] = [*load_protocol(str(source)).planner_settings, *extra_settings]
    blocks = [data.setdefault("practice", {}), *data.get("blocks", [])]
    if total_s is not None:
        scale = total_s / sum(b.get("duration_s", 300.0) for b in blocks)
        for b in blocks:
            b["duration_s"] = b.get("duration_s", 300.0) * scale
    lines = [f"{k} = {toml_value(v)}" for k, v in data.items() if k not in ("practice", "blocks")]
    lines += ["", "[practice]", *(f"{k} = {toml_value(v)}" for k, v in data["practice"].items())]
    for b in data.get("blocks", []):
        lines += ["", "[[blocks]]", *(f"{k} = {toml_value(v)}" for k, v in b.items())]
    Path(target).write_text("\n".join(lines) + "\n")
    load_protocol(str(target))  # the copy reads back as a protocol
    return Path(target)


def frames(duration_s: float, advice: str = "followable", plan_trace_s: float | None = None,
           view: str | None = None) -> None:
    with tempfile.TemporaryDirectory() as out:
        default = load_protocol("default")  # the lab's planner (its advice-change and time-gap terms) and fuel count
        trace_s = default.plan_trace_s if plan_trace_s is None else plan_trace_s
        view = default.view if view is None else view
        added = tuple(x for x in default.planner_settings
                      if x not in load_protocol(str(HERE / "personalisation.toml")).planner_settings)
        protocol = protocol_copy(HERE / "personalisation.toml", Path(out) / "frames.toml", added, total_s=duration_s,
                                 keys={"fuel_count_s": default.fuel_count_s, "look_past_s": default.look_past_s,
                                       "marker_share": default.marker_share,
                                       "plan_trace_s": trace_s, "view": view})
        driverloop(["session", "--participant", "P02", "--headless", "--synthetic", "keyboard", "--advice",
                    advice, "--realtime", "--protocol", str(protocol), "--out", out])
        print(f"real-time headless session of {duration_s:g} s, keyboard participant, {advice} advice, 60 fps target"
              f" (target p99 <= 20 ms, 0 late solves); the default protocol's planner settings added: {', '.join(added)};"
              f" its fuel count, fuel_count_s = {default.fuel_count_s:g}; look_past_s = {default.look_past_s:g};"
              f" marker_share = {default.marker_share:g};"
              f" plan_trace_s = {trace_s:g}; view = {view}")
        print(f"{'block':<14}{'condition':<14}{'frames':>8}{'p50_ms':>8}{'p95_ms':>8}{'p99_ms':>8}{'max_ms':>8}"
              f"{'dropped':>9}{'late':>6}")
        for sidecar in run_sidecars(Path(out)):
            r = json.loads(sidecar.read_text())
            ms = pd.read_csv(str(sidecar).replace("_beh.json", "_frames.tsv"), sep="\t")["frame_ms"].to_numpy()[1:]
            print(f"{r['block']:<14}{r['condition']:<14}{ms.size:>8}{np.percentile(ms, 50):>8.1f}"
                  f"{np.percentile(ms, 95):>8.1f}{np.percentile(ms, 99):>8.1f}{ms.max():>8.1f}"
                  f"{r['dropped_frames']:>9}{r['late_solves']:>6}")


def draw(frames_n: int) -> None:
    """What drawing one HUD frame costs in each view, in one run: a car 30 m behind another,
    80 m from a red, advancing 0.2 m a frame (1280 x 720, SDL's dummy video driver)."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    from study.lab.hud import Hud, HudState
    state = HudState(block="passive", remaining_s=200.0, speed_mps=12.0, advised_speed_mps=10.5,
                     advised_band_low_mps=9.7, advised_band_high_mps=11.3, preview_s=2.0, cue="ease off",
                     position_m=1000.0, lead_position_m=1034.5, light_position_m=1080.0, light_phase="red",
                     light_countdown_s=12.3, mpg=45.2)
    cost = {}
    for view in ("top", "driver"):
        hud = Hud((1280, 720), view=view)
        hud.draw(state)
        start = time.perf_counter()
        for k in range(frames_n):
            hud.draw(dataclasses.replace(state, position_m=1000.0 + 0.2 * k, lead_position_m=1034.5 + 0.2 * k))
            hud.present()
        cost[view] = (time.perf_counter() - start) / frames_n * 1e3
    print(f"{'view':<8}{'ms per frame':>14}")
    for view, ms in cost.items():
        print(f"{view:<8}{ms:>14.2f}")
    print(f"driver / top: {cost['driver'] / cost['top']:.2f} ({frames_n} frames each)")


def population(args) -> None:
    protocol = load_protocol("default")
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="driverloop-population-") as root:
        document = pop.run_population(args.participants, args.duration, args.jobs, args.kinds, args.keyboard_modes,
                                      args.advice, str(DEFAULT_PROTOCOL), protocol.groups(), Path(root),
                                      readings=args.keyboard_readings)
    wall_s = time.perf_counter() - started
    print(f"wall time {wall_s:.0f} s")
    if args.json:
        document["wall_s"] = wall_s
        Path(args.json).write_text(json.dumps(pop.finite_json(document), indent=1, allow_nan=False) + "\n")
        print(f"wrote {args.json}")


def advice_change(args) -> None:
    ids = pop.participants(args.participants)
    cells = [pop.Cell("keyboard", "ramp", "followable"), pop.Cell("pedal", None, "followable")]
    reference = pop.Session(pop.Cell(pop.REFERENCE_KIND, None, "followable"), pop.REFERENCE_PARTICIPANT)
    print(f"advice-change weight: {len(ids)} participant(s) of {', '.join(c.title for c in cells)}, and the perfect "
          f"follower, per weight; default protocol, blocks "
          f"{'as in the protocol' if args.duration is None else f'{args.duration:g} s'}")
    print(f"{'weight':>7} {'participants':<17}{'share pas':>10}{'share per':>10}{'share pap':>10}{'rms_mps2':>9}"
          f"{'rough_mps2':>11}  personalised - passive (mpg, t 95%)")
    started = time.perf_counter()
    results = []
    for weight in args.weights:
        with tempfile.TemporaryDirectory(prefix="driverloop-advice-change-") as root:
            protocol = protocol_copy(DEFAULT_PROTOCOL, Path(root) / "protocol.toml",
                                     (f"controller.mpc.weights.advice_change={float(weight)!r}",))
            sessions = [pop.Session(c, p) for c in cells for p in ids] + [reference]
            records = pop.run_sessions(sessions, Path(root), str(protocol), args.duration, args.jobs)
        for cell in cells:
            table = pop.summarise({p: records[pop.Session(cell, p)] for p in ids}, records[reference])
            conditions = table["conditions"]
            blocks = [r for p in ids for r in records[pop.Session(cell, p)] if not r["practice"]]
            rms = float(np.mean([r["rms_error_mps2"] for r in blocks]))
            rough = float(np.mean([r["roughness_mps2"] for r in blocks]))
            shares = [conditions[c]["share_of_perfect"] for c in pop.CONDITIONS]
            who = cell.kind + (f" ({cell.keyboard_mode})" if cell.keyboard_mode else "")
            print(f"{weight:>7g} {who:<17}" + "".join(f"{s:>10.3f}" for s in shares) + f"{rms:>9.3f}"
                  f"{rough:>11.4f}  {pop.estimate(table['personalised_minus_passive']['t'])}")
            results.append({"weight": weight, **pop.asdict(cell), "rms_error_mps2": rms, "roughness_mps2": rough,
                            **table})
    print(f"(share pas/per/pap: mpg over the perfect follower's under the same weight in passive, personalised, "
          f"paper-smpc; rough: mean |u(k) - u(k-1)| of the advised control over the experimental blocks)\n"
          f"wall time {time.perf_counter() - started:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(pop.finite_json(results), indent=1, allow_nan=False) + "\n")


def _choices(allowed):
    def parse(text: str) -> tuple[str, ...]:
        items = tuple(x.strip() for x in text.split(",") if x.strip())
        bad = [x for x in items if x not in allowed]
        if bad or not items:
            raise argparse.ArgumentTypeError(f"expected a comma-separated list of {', '.join(allowed)}, got {text!r}")
        return items
    return parse


def _positive(kind, most: float, what: str):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not 0 < value <= most:
            raise argparse.ArgumentTypeError(f"expected {what} in (0, {most:g}], got {text!r}")
        return value
    return parse


def json_file(text: str) -> str:
    """A file whose folder exists and is writable (checked before any session runs)."""
    folder = Path(text).parent
    if Path(text).is_dir() or not folder.is_dir() or not os.access(folder, os.W_OK):
        raise argparse.ArgumentTypeError(f"cannot write {text!r} (expected a file in a writable folder)")
    return text


def _weights(text: str) -> tuple[float, ...]:
    try:
        weights = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers >= 0, got {text!r}") from None
    if not weights or any(not np.isfinite(w) or w < 0 for w in weights):
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers >= 0, got {text!r}")
    return weights


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    sub.add_parser("personalisation").add_argument("--driver", default="heavy-footed")
    q = sub.add_parser("frames")
    q.add_argument("--duration", type=_positive(float, 3600, "seconds"), default=600.0,
                   help="the whole session's length (s, default 600)")
    q.add_argument("--advice", choices=pop.ADVICES, default="followable",
                   help="the advice shown (default followable; planned plans the drawn markers)")
    q.add_argument("--plan-trace", type=_positive(float, 5, "seconds"), default=None,
                   help="draw the plan's trace this far ahead (default: the default protocol's plan_trace_s)")
    q.add_argument("--view", choices=("driver", "top"), default=None,
                   help="how the HUD draws the road (default: the default protocol's view)")
    sub.add_parser("draw").add_argument("--frames", type=_positive(int, 100_000, "a whole number"), default=600)
    for name, default_n in (("population", 12), ("advice-change", 6)):
        q = sub.add_parser(name)
        q.add_argument("--participants", type=_positive(int, 99, "a whole number"), default=default_n,
                       help=f"participants per kind (default {default_n}; a multiple of the protocol's "
                            "counterbalancing groups balances the orders)")
        q.add_argument("--duration", type=_positive(float, 3600, "seconds"),
                       help="every block's duration (s; default: the protocol's)")
        q.add_argument("--jobs", type=_positive(int, 64, "a whole number"), default=2,
                       help="sessions run at once (default 2)")
        q.add_argument("--json", type=json_file, help="write every number to this file")
    q = sub.choices["population"]
    q.add_argument("--kinds", type=_choices(pop.KINDS), default=pop.KINDS)
    q.add_argument("--keyboard-modes", type=_choices(pop.KEYBOARD_MODES), default=pop.KEYBOARD_MODES)
    q.add_argument("--keyboard-readings", type=_choices(pop.KEYBOARD_READINGS), default=(pop.DEFAULT_KEYBOARD_READING,))
    q.add_argument("--advice", type=_choices(pop.ADVICES), default=pop.ADVICES)
    sub.choices["advice-change"].add_argument("--weights", type=_weights, default=(0.0, 1.0, 4.0))
    q = sub.add_parser("speed", help="a headless synthetic session's ratio to real time on one core")
    q.add_argument("--synthetic", choices=("pedal", "keyboard", "perfect"), default="pedal")
    q.add_argument("--keyboard-mode", choices=pop.KEYBOARD_MODES, default="ramp")
    q.add_argument("--duration", type=_positive(float, 3600, "seconds"),
                   help="every block's duration (s; default: the protocol's)")
    q.add_argument("--profile", type=_positive(int, 200, "a whole number"), default=0,
                   help="print cProfile's top N functions by own time (default: no profile)")
    q.add_argument("--against", metavar="REF", help="compare the recordings with those of git commit REF")
    return p


if __name__ == "__main__":
    args = parser().parse_args()
    if args.what == "personalisation":
        personalisation(args.driver)
    elif args.what == "frames":
        frames(args.duration, args.advice, args.plan_trace, args.view)
    elif args.what == "draw":
        draw(args.frames)
    elif args.what == "population":
        population(args)
    elif args.what == "speed":
        speed(args)
    else:
        advice_change(args)
