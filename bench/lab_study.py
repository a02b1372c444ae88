"""The study benchmark: ``driverloop cohort`` of synthetic participants, then ``driverloop analyze`` (design §13).

Run: python bench/lab_study.py [--participants 12] [--kinds pedal,keyboard-ramp,keyboard-lever] [--duration S]
         [--workers 2 | --scheduler ADDR] [--error-scale CONDITION=FACTOR ...] [--out DIR] [--json FILE]

Per kind, participants P01..PN drive the default protocol headless into a root of their
own (``driverloop cohort --synthetic KIND``, with ``--error-scale`` passed on: a planted
effect, their errors FACTOR times larger in that condition's blocks), which ``driverloop
analyze ROOT --power-effect 1`` and ``--power-effect 2`` then analyze. All experimental
blocks of the default protocol share seed 1 (the same lights), and the participants'
parameters are drawn from their number, so a rerun prints the same table (a rerun into
the same ``--out`` resumes the cohorts).

The table gives, per kind, contrast and method (paired t, BCa bootstrap, mixed model), the
estimate of the mpg difference with its 95% interval and the participants paired, the
minimal detectable effect at 80% power and the participants needed for the observed effect
and for 1 and 2 mpg; then the wall time of each cohort and analysis, and in all. A planted
effect in condition A moves the contrast A - passive by a known sign: for pedal
participants down (a noisier foot wastes fuel), for keyboard participants up (a wider band
lets them coast past the braking the capped advice asks for).

(The file is ``lab_study.py``: a ``bench/study.py`` would shadow the ``study`` package for
every script run from bench/, whose folder Python puts first on the path.)
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

DRIVERLOOP = [sys.executable, "-m", "study.cli"]
ENV = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "MPLBACKEND": "Agg"}
KINDS = {"pedal": ("pedal",), "keyboard-ramp": ("keyboard", "--keyboard-mode", "ramp"),
         "keyboard-lever": ("keyboard", "--keyboard-mode", "lever")}
EFFECTS_MPG = (1.0, 2.0)


def driverloop(*argv: str) -> float:
    """Run ``driverloop argv`` (its progress bar passed through); its wall time (s). RuntimeError if it fails."""
    started = time.perf_counter()
    done = subprocess.run([*DRIVERLOOP, *argv], stdout=subprocess.PIPE, text=True, env=ENV)
    if done.returncode != 0:
        raise RuntimeError(f"driverloop {' '.join(argv)}: exit {done.returncode}")
    return time.perf_counter() - started


def interval(value: float, low: float, high: float) -> str:
    """An estimate and its interval (n/a where undefined)."""
    if pd.isna(value):
        return "n/a"
    if pd.isna(low) or pd.isna(high):
        return f"{value:.2f} (no interval)"
    return f"{value:.2f} [{low:.2f}, {high:.2f}]"


def count(value) -> str:
    return "n/a" if pd.isna(value) else f"{int(value)}"


def study(kind: str, args, root: Path) -> dict:
    """One kind's cohort and its analyses: the contrasts with the N needed for each effect, and the wall times."""
    where = ("--scheduler", args.scheduler) if args.scheduler else ("--workers", str(args.workers))
    cohort_s = driverloop("cohort", "--synthetic", *KINDS[kind], "--participants", str(args.participants),
                          *(("--duration", f"{args.duration:g}") if args.duration else ()),
                          *(a for scale in args.error_scale for a in ("--error-scale", scale)), *where,
                          "--out", str(root / kind))
    analysis_s, contrasts = 0.0, None
    for effect in EFFECTS_MPG:
        out = root / f"{kind}-analysis-{effect:g}mpg"
        analysis_s += driverloop("analyze", str(root / kind), "--out", str(out), "--overwrite",
                                 "--power-effect", f"{effect:g}")
        table = pd.read_csv(out / "contrasts.tsv", sep="\t", na_values="n/a")
        if contrasts is None:
            contrasts = table.drop(columns=["n_needed_80_at_effect"])
        contrasts[f"n_needed_80_at_{effect:g}mpg"] = table["n_needed_80_at_effect"]
    return {"kind": kind, "contrasts": contrasts, "cohort_s": cohort_s, "analysis_s": analysis_s}


def table_lines(results: list[dict]) -> list[str]:
    """Per kind, contrast and method: the estimate, its interval, N, the MDE and the N needed."""
    head = (f"{'kind':<16}{'contrast':<22}{'method':<15}{'estimate_mpg [95% interval]':<32}{'n':>4}"
            f"{'mde_80':>8}{'n_obs':>7}" + "".join(f"{f'n_{e:g}mpg':>8}" for e in EFFECTS_MPG))
    lines = [head]
    for result in results:
        for _, r in result["contrasts"].iterrows():
            lines.append(f"{result['kind']:<16}{r['contrast']:<22}{r['method']:<15}"
                         f"{interval(r['estimate_mpg'], r['ci_low'], r['ci_high']):<32}{int(r['n_participants']):>4}"
                         f"{'n/a' if pd.isna(r['mde_mpg_80']) else f'{r.mde_mpg_80:.2f}':>8}"
                         f"{count(r['n_needed_80']):>7}"
                         + "".join(f"{count(r[f'n_needed_80_at_{e:g}mpg']):>8}" for e in EFFECTS_MPG))
    return lines


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--participants", type=int, default=12,
                   help="participants P01..PN per kind (default 12; a multiple of the protocol's 6 counterbalancing "
                        "groups balances the orders)")
    p.add_argument("--kinds", default="pedal",
                   help=f"comma-separated, among {', '.join(KINDS)} (default pedal)")
    p.add_argument("--duration", type=float, help="every block's duration (s; default: the protocol's)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=2, help="local processes per cohort (default 2)")
    where.add_argument("--scheduler", help="a Dask scheduler's address, for the cohorts")
    p.add_argument("--error-scale", action="append", default=[], metavar="CONDITION=FACTOR",
                   help="a planted effect: errors FACTOR times larger in that condition's blocks (repeatable)")
    p.add_argument("--out", type=Path, help="the studies' folder, kept (default: a new temporary folder, printed)")
    p.add_argument("--json", type=Path, help="write the tables and timings to this file")
    return p


def main(argv=None) -> int:
    p = parser()
    args = p.parse_args(argv)
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    if not kinds or any(k not in KINDS for k in kinds):
        p.error(f"--kinds: expected names among {', '.join(KINDS)}, got {args.kinds!r}")
    root = args.out or Path(tempfile.mkdtemp(prefix="driverloop-study-"))
    print(f"study benchmark: {args.participants} participant(s) of {', '.join(kinds)}, default protocol, blocks "
          f"{'as in the protocol' if args.duration is None else f'{args.duration:g} s'}, "
          f"{args.scheduler or f'{args.workers} worker(s)'}; planted: {', '.join(args.error_scale) or 'none'}; "
          f"root {root}", flush=True)
    started = time.perf_counter()
    results = [study(kind, args, root) for kind in kinds]
    total_s = time.perf_counter() - started
    print("\n".join(table_lines(results)))
    print("\n(n: participants paired; mde_80: the least effect (mpg) a paired t test of them detects with 80% "
          "power at alpha 0.05; n_obs, n_1mpg, n_2mpg: participants needed for 80% power at the observed effect, "
          "1 and 2 mpg)")
    for r in results:
        print(f"wall time {r['kind']}: cohort {r['cohort_s']:.0f} s, analyses {r['analysis_s']:.0f} s")
    print(f"wall time in all: {total_s:.0f} s")
    if args.json:
        document = {"settings": {"participants": args.participants, "kinds": kinds, "duration_s": args.duration,
                                 "workers": args.scheduler or args.workers, "error_scale": args.error_scale,
                                 "root": str(root)},
                    "results": [{**r, "contrasts": json.loads(r["contrasts"].to_json(orient="records"))}
                                for r in results], "wall_s": total_s}
        args.json.write_text(json.dumps(document, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
