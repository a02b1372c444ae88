"""Lab-session benchmarks: personalisation in a 10-minute headless session, and frame timing.

Run:
  python bench/session.py personalisation [--driver heavy-footed]   # fast, headless
  python bench/session.py frames [--duration 120]                    # real time, headless

``personalisation`` drives bench/personalisation.toml (120 s practice, 240 s passive,
240 s personalised, the same lights) with a synthetic Markov driver whose chain differs
from the paper's prior, and prints each block's mpg and the max-row total variation of
the online estimate Q-hat against the driver's true chain. ``frames`` runs a real-time
session with the SMPC re-planning and prints the frame-interval percentiles, dropped
frames and late solves.
"""

import argparse
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from drivermodel.profile import load_profile  # noqa: E402
from study.cli import main as driverloop  # noqa: E402

HERE = Path(__file__).resolve().parent


def sidecars(folder: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(folder.rglob("*_beh.json"))]


def personalisation(driver: str) -> None:
    with tempfile.TemporaryDirectory() as out:
        driverloop(["session", "--participant", "P01", "--headless", "--synthetic", f"markov:{driver}",
                    "--protocol", str(HERE / "personalisation.toml"), "--out", out])
        runs = sidecars(Path(out))
        truth = load_profile(driver).chain.transition
        prior = load_profile("paper-scenario-1").chain.transition
        estimate = np.array(runs[-1]["profile_after"]["Q"])
        tv = lambda q: 0.5 * np.abs(q - truth).sum(axis=1)
        print(f"driver {driver}; prior paper-scenario-1 (strength 10); {sum(r['beh_rows'] for r in runs)} steps")
        print(f"{'block':<14}{'condition':<14}{'mpg':>8}{'distance_m':>12}{'rms_error':>11}")
        for r in runs:
            print(f"{r['block']:<14}{r['condition']:<14}{r['mpg']:>8.2f}{r['distance_m']:>12.0f}"
                  f"{r['rms_error_mps2']:>11.3f}")
        print("row-wise TV of the prior:    " + " ".join(f"{x:.3f}" for x in tv(prior)) + f"  max {tv(prior).max():.3f}")
        print("row-wise TV of Q-hat at end: " + " ".join(f"{x:.3f}" for x in tv(estimate))
              + f"  max {tv(estimate).max():.3f}")
        passive, personal = runs[1]["mpg"], runs[2]["mpg"]
        print(f"personalised - passive (same lights, same driver errors): {personal - passive:+.2f} mpg")


def frames(duration_s: float) -> None:
    with tempfile.TemporaryDirectory() as out:
        driverloop(["session", "--participant", "P02", "--headless", "--synthetic", "markov:heavy-footed",
                    "--realtime", "--duration", str(duration_s), "--protocol", str(HERE / "personalisation.toml"),
                    "--out", out])
        print(f"real-time headless session, {duration_s:g} s per block, 60 fps target")
        print(f"{'block':<14}{'condition':<14}{'frames':>8}{'p50_ms':>8}{'p95_ms':>8}{'p99_ms':>8}{'max_ms':>8}"
              f"{'dropped':>9}{'late':>6}")
        for sidecar in sorted(Path(out).rglob("*_beh.json")):
            r = json.loads(sidecar.read_text())
            ms = pd.read_csv(str(sidecar).replace("_beh.json", "_frames.tsv"), sep="\t")["frame_ms"].to_numpy()[1:]
            print(f"{r['block']:<14}{r['condition']:<14}{ms.size:>8}{np.percentile(ms, 50):>8.1f}"
                  f"{np.percentile(ms, 95):>8.1f}{np.percentile(ms, 99):>8.1f}{ms.max():>8.1f}"
                  f"{r['dropped_frames']:>9}{r['late_solves']:>6}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("personalisation", "frames"))
    parser.add_argument("--driver", default="heavy-footed")
    parser.add_argument("--duration", type=float, default=120.0)
    args = parser.parse_args()
    personalisation(args.driver) if args.what == "personalisation" else frames(args.duration)
