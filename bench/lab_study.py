"""The study benchmark: synthetic HUD participants into one recordings root, then ``driverloop analyze`` (docs/design.md §12.5).

Run: python bench/lab_study.py [--participants 12] [--duration S] [--jobs 2] [--kind pedal|keyboard]
         [--keyboard-mode ramp|lever] [--error-scale CONDITION=FACTOR ...] [--out DIR] [--json FILE]

Participants P01..PN of one kind drive the default protocol headless (``driverloop session
--synthetic KIND``, with ``--error-scale`` passed on: a planted effect, their errors FACTOR
times larger in that condition's blocks), ``--jobs`` at a time as ``driverloop``
subprocesses, all into one recordings root, as a lab's sessions are: the root's BIDS files
(``dataset_description.json``, ``participants.tsv``) are shared. All experimental blocks of
the default protocol share seed 1 (the same lights), and the participants' parameters are
drawn from their number, so a rerun prints the same table. Then ``driverloop analyze ROOT
--out ROOT/analysis`` analyzes the whole root.

The table gives, per contrast and method (paired t, BCa bootstrap, mixed model), the
estimate of the mpg difference with its 95% interval and the participants paired, then the
condition means with their t intervals, then the wall time of the sessions and of the
analysis. A planted effect in condition A moves the contrast A - passive by a known sign:
for pedal participants down (a noisier foot wastes fuel; with 6 participants and 30 s
blocks, paper-smpc x5 gives -12.8 mpg against -0.1 unplanted), for keyboard participants
up (a band 5 times wider lets them coast past the braking the capped advice asks for:
+30.3 mpg against +0.1). The planted condition's later blocks move too: the session's
personal model learns from the planted block's errors.

(The file is ``lab_study.py``: a ``bench/study.py`` would shadow the ``study`` package for
every script run from bench/, whose folder Python puts first on the path.)
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import population as pop  # noqa: E402
from session import json_file  # noqa: E402
from study.errors import InputError  # noqa: E402
from study.lab.session import SCALED_PARTICIPANTS, error_scales  # noqa: E402
from study.lab.protocol import load_protocol  # noqa: E402

DRIVERLOOP = [sys.executable, "-m", "study.cli"]
PROTOCOL = "default"


def session_argv(participant: str, root: Path, kind: str, keyboard_mode: str, duration_s: float | None,
                 scales: tuple[tuple[str, float], ...]) -> list[str]:
    """The ``driverloop session`` command line of one participant's session into ``root``."""
    return [*DRIVERLOOP, "session", "--participant", participant, "--headless", "--synthetic", kind,
            *(("--keyboard-mode", keyboard_mode) if kind == "keyboard" else ()),
            *(("--duration", f"{duration_s:g}") if duration_s is not None else ()),
            *(a for condition, factor in scales for a in ("--error-scale", f"{condition}={factor:g}")),
            "--out", str(root)]


def run_sessions(argvs: dict[str, list[str]], jobs: int) -> dict[str, float]:
    """Run each participant's session, ``jobs`` at a time; each one's wall time (s).

    Each finished session is reported on stderr. Raises RuntimeError naming the participant
    and the end of their stderr if a session fails (those not yet started are cancelled).
    """
    def one(participant: str) -> float:
        started = time.perf_counter()
        done = subprocess.run(argvs[participant], capture_output=True, text=True, env=pop.ENV)
        if done.returncode != 0:
            raise RuntimeError(f"session of {participant}: exit {done.returncode}\n"
                               + "\n".join(done.stderr.strip().splitlines()[-8:]))
        wall_s = time.perf_counter() - started
        print(f"  {participant}: {wall_s:.0f} s", file=sys.stderr, flush=True)
        return wall_s

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {pool.submit(one, p): p for p in argvs}
        try:
            return {futures[f]: f.result() for f in as_completed(futures)}
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def analyze(root: Path, out: Path) -> None:
    """``driverloop analyze root --out out``; RuntimeError with its stderr if it fails."""
    done = subprocess.run([*DRIVERLOOP, "analyze", str(root), "--out", str(out)], capture_output=True, text=True,
                          env=pop.ENV)
    if done.returncode != 0:
        raise RuntimeError(f"driverloop analyze {root}: exit {done.returncode}\n" + done.stderr.strip())


def interval(value: float, low: float, high: float) -> str:
    """An estimate and its interval (n/a where undefined)."""
    if pd.isna(value):
        return "n/a"
    if pd.isna(low) or pd.isna(high):
        return f"{value:.2f} (no interval)"
    return f"{value:.2f} [{low:.2f}, {high:.2f}]"


def table_lines(contrasts: pd.DataFrame, conditions: pd.DataFrame) -> list[str]:
    """The printed table: per contrast and method the estimate and interval, then the condition means."""
    lines = [f"{'contrast':<22}{'method':<15}{'estimate_mpg [95% interval]':<32}{'n':>3}  note"]
    for _, r in contrasts.iterrows():
        note = r.get("note")
        lines.append(f"{r['contrast']:<22}{r['method']:<15}{interval(r['estimate_mpg'], r['ci_low'], r['ci_high']):<32}{int(r['n_participants']):>3}  "
                     f"{'' if pd.isna(note) else note}")
    lines += ["", f"{'condition':<14}{'mean_mpg [95% t]':<30}{'runs':>5}{'participants':>13}{'rms_error_mps2':>15}"]
    for _, r in conditions.iterrows():
        rms = r.get("mean_rms_error_mps2")
        lines.append(f"{r['condition']:<14}{interval(r['mean_mpg'], r['ci_low'], r['ci_high']):<30}{int(r['n_runs']):>5}"
                     f"{int(r['n_participants']):>13}{'' if pd.isna(rms) else f'{rms:.3f}':>15}")
    return lines


def _empty_folder(text: str) -> Path:
    """A folder that does not exist yet or is empty: the study's root."""
    path = Path(text)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise argparse.ArgumentTypeError(f"{text!r} is not an empty folder (the study's root is made afresh)")
    return path


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--participants", type=int, default=12,
                   help="participants P01..PN (default 12; a multiple of the protocol's 6 counterbalancing groups "
                        "balances the orders)")
    p.add_argument("--duration", type=float, help="every block's duration (s; default: the protocol's)")
    p.add_argument("--jobs", type=int, default=2, help="sessions run at once (default 2)")
    p.add_argument("--kind", choices=SCALED_PARTICIPANTS, default="pedal", help="the participants (default pedal)")
    p.add_argument("--keyboard-mode", choices=pop.KEYBOARD_MODES, default="ramp",
                   help="the keyboard participants' keyboard (default ramp)")
    p.add_argument("--error-scale", action="append", default=[], metavar="CONDITION=FACTOR",
                   help="a planted effect: errors FACTOR times larger in that condition's blocks (repeatable)")
    p.add_argument("--out", type=_empty_folder,
                   help="the study's root, kept (default: a new temporary folder, kept and printed)")
    p.add_argument("--json", type=json_file, help="write the tables and timings to this file")
    return p


def main(argv=None) -> int:
    p = parser()
    args = p.parse_args(argv)
    if not 1 <= args.participants <= 99:
        p.error(f"--participants: expected 1 to 99, got {args.participants}")
    if args.duration is not None and not 0 < args.duration <= 3600:
        p.error(f"--duration: expected seconds in (0, 3600], got {args.duration:g}")
    if not 1 <= args.jobs <= 64:
        p.error(f"--jobs: expected 1 to 64, got {args.jobs}")
    protocol = load_protocol(PROTOCOL)
    try:
        scales = error_scales(args.error_scale, args.kind, protocol)
    except InputError as exc:
        p.error(str(exc))
    root = args.out or Path(tempfile.mkdtemp(prefix="driverloop-study-"))
    ids = pop.participants(args.participants)
    groups = protocol.groups()
    who = args.kind + (f" ({args.keyboard_mode})" if args.kind == "keyboard" else "")
    planted = ", ".join(f"{c} x{f:g}" for c, f in scales) or "none"
    print(f"study benchmark: {len(ids)} {who} participant(s) {ids[0]}..{ids[-1]}, protocol {PROTOCOL}, blocks "
          f"{'as in the protocol' if args.duration is None else f'{args.duration:g} s'}, {args.jobs} job(s); "
          f"planted error scale: {planted}; counterbalancing {groups} group(s), "
          f"{'balanced' if len(ids) % groups == 0 else f'NOT balanced: use a multiple of {groups}'}; root {root}",
          flush=True)
    started = time.perf_counter()
    session_s = run_sessions({p_: session_argv(p_, root, args.kind, args.keyboard_mode, args.duration, scales)
                              for p_ in ids}, args.jobs)
    sessions_wall_s = time.perf_counter() - started
    out = root / "analysis"
    analyze(root, out)
    analysis_wall_s = time.perf_counter() - started - sessions_wall_s
    contrasts = pd.read_csv(out / "contrasts.tsv", sep="\t", na_values="n/a")
    conditions = pd.read_csv(out / "conditions.tsv", sep="\t", na_values="n/a")
    print("\n".join(table_lines(contrasts, conditions)))
    print(f"\nwall time: sessions {sessions_wall_s:.0f} s (mean {sum(session_s.values()) / len(session_s):.0f} s "
          f"each, {args.jobs} at a time), analysis {analysis_wall_s:.0f} s; report {out / 'report.md'}")
    if args.json:
        document = {"settings": {"participants": len(ids), "duration_s": args.duration, "jobs": args.jobs,
                                 "kind": args.kind,
                                 "keyboard_mode": args.keyboard_mode if args.kind == "keyboard" else None,
                                 "error_scale": dict(scales), "protocol": PROTOCOL, "root": str(root)},
                    "contrasts": contrasts.to_dict(orient="records"),
                    "conditions": conditions.to_dict(orient="records"),
                    "wall_s": {"sessions": sessions_wall_s, "analysis": analysis_wall_s, "per_session": session_s}}
        Path(args.json).write_text(json.dumps(pop.finite_json(document), indent=1, allow_nan=False) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
