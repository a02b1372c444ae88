"""``driverloop cohort``: N synthetic participants through a protocol into one recordings root."""

import math
import shlex
import sys
from dataclasses import replace

from drivermodel.profile import SHIPPED_PROFILES
from sim.fuel_models import FUEL_MODELS
from study.cli._outputs import output_folder, path_argument
from study.cli._subcommand import add_subcommand
from study.cli.session import (add_questionnaire_arguments, add_reading_argument, check_driver_choices,
                               check_recordings_root, questionnaire_choice)
from study.errors import InputError
from study.executor import check_reachable, checked_workers, default_workers
from study.lab.cohort import MAX_PARTICIPANT_NUMBER, CohortPlan, participant_ids, run_cohort
from study.lab.inputs import DEFAULT_KEYBOARD_MODE
from study.lab.protocol import check_duration, load_protocol
from study.lab.session import error_scales
from study.scenario import SHIPPED_SCENARIOS
from study.scheduler import checked_scheduler

EXAMPLES = """examples:
  driverloop cohort --synthetic pedal --participants 24 --out study-root
  driverloop cohort --synthetic pedal --participants 24 --first-participant 25 --out study-root
  driverloop cohort --synthetic keyboard --keyboard-mode lever --participants 12 --out lever-root
  driverloop cohort --protocol my-protocol.toml --synthetic pedal --participants 6 --duration 60 --out /tmp/rehearsal
  driverloop cohort --synthetic pedal --participants 6 --error-scale paper-smpc=5 --duration 30 --out /tmp/planted
  driverloop cohort --synthetic pedal --participants 6 --answers answers.toml --duration 30 --out /tmp/rated
  driverloop cohort --synthetic pedal --participants 100 --scheduler tcp://127.0.0.1:8786 --out study-root
  driverloop analyze study-root --out study-results
"""


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "cohort", help="run N synthetic participants through a protocol into one recordings root",
        description="Rehearse a study: synthetic participants drive the protocol's blocks headless, in their "
                    "counterbalanced orders, into one BIDS-style root ready for driverloop analyze. A rerun "
                    "resumes: participants already recorded whole with the same configuration are kept.",
        examples=EXAMPLES, run=run)
    p.add_argument("--protocol", help="protocol TOML (default: the shipped default protocol)")
    p.add_argument("--synthetic", required=True,
                   help="the participants: keyboard, pedal or perfect (HUD participants who see only the screen), "
                        "human or markov:PROFILE")
    p.add_argument("--participants", type=int, required=True,
                   help=f"how many, 1 to {MAX_PARTICIPANT_NUMBER} (a multiple of the protocol's counterbalancing "
                        "groups balances the orders)")
    p.add_argument("--first-participant", type=int, default=1,
                   help=f"the first participant's number: they are P01, P02, ... from it, as driverloop session "
                        f"names them (default 1; the last is at most {MAX_PARTICIPANT_NUMBER})")
    p.add_argument("--keyboard-mode", default=DEFAULT_KEYBOARD_MODE,
                   help=f"a keyboard participant's keys: lever or ramp (default {DEFAULT_KEYBOARD_MODE})")
    add_reading_argument(p)
    p.add_argument("--advice", help="how advice is shown: followable, planned or legacy (default: the protocol's advice key)")
    p.add_argument("--error-scale", action="append", default=[], metavar="CONDITION=FACTOR",
                   help="a planted effect: with --synthetic keyboard or pedal, errors FACTOR times larger, in "
                        "(0, 10], in that condition's blocks (repeatable, one per condition)")
    p.add_argument("--duration", type=float, help="override every block's duration (s, at most 3600)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=default_workers(),
                       help="local processes, 1 to 256 (default: one per core)")
    where.add_argument("--scheduler", help="run on a Dask distributed cluster, tcp://HOST:PORT (its workers need "
                                           "driverloop installed, not the client's disk)")
    add_questionnaire_arguments(p, person=False)
    p.add_argument("--out", type=path_argument, required=True, help="the recordings root (a rerun resumes it)")
    p.add_argument("--overwrite", action="store_true",
                   help="rerun the participants in --out, those recorded with another configuration too")


def run(args) -> int:
    check_driver_choices(args)
    if not 1 <= args.participants <= MAX_PARTICIPANT_NUMBER:
        raise InputError(f"--participants: expected an integer from 1 to {MAX_PARTICIPANT_NUMBER}, "
                         f"got {args.participants}")
    last_first = MAX_PARTICIPANT_NUMBER - args.participants + 1
    if not 1 <= args.first_participant <= last_first:
        raise InputError(f"--first-participant: expected an integer from 1 to {last_first} (with --participants "
                         f"{args.participants} the last is P{MAX_PARTICIPANT_NUMBER} at most), "
                         f"got {args.first_participant}")
    checked_workers(args.workers)
    checked_scheduler(args.scheduler)
    protocol = load_protocol(args.protocol)
    check_duration(protocol, args.duration)
    scales = error_scales(args.error_scale, args.synthetic, protocol)
    _, script = questionnaire_choice(args, protocol)
    if args.scheduler is not None:
        shipped_only(protocol, args.synthetic)
        check_reachable(args.scheduler)  # before the root is created
    if args.advice is not None:
        protocol = replace(protocol, advice=args.advice)
    check_recordings_root(args.out)
    out = output_folder(args.out, "--out")
    plan = CohortPlan(protocol, args.protocol or "default", args.synthetic, args.keyboard_mode, scales, args.duration,
                      args.keyboard_reading, script)
    ids = participant_ids(args.participants, args.first_participant)
    command = shlex.join(["driverloop", *sys.argv[1:]]) if sys.argv[1:2] == ["cohort"] else "driverloop cohort"
    result = run_cohort(plan, ids, out, command, args.workers, args.scheduler, args.overwrite)
    who = args.synthetic + (f" ({args.keyboard_mode}, {args.keyboard_reading} reading)" if args.synthetic == "keyboard"
                            else "")
    print(f"cohort of {len(ids)} {who} participant(s) {ids[0]}..{ids[-1]}, protocol {protocol.name}: "
          f"{len(result.run)} run now, {len(result.kept)} kept, in {result.wall_s:.0f} s; root {out}")
    if result.run:  # each participant's blocks in the protocol's order, whatever order they drove them in
        names = [protocol.practice.name, *(b.name for b in protocol.blocks)]
        print(f"{'participant':<12}{'group':>6}  " + "".join(f"{n[:13]:>14}" for n in names) + "   (mpg)")
        for r in result.run:
            driven = {name: (status, mpg) for name, status, mpg in r.summary}
            cells = [driven.get(n, ("-", math.nan)) for n in names]
            print(f"{r.participant:<12}{r.group:>6}  "
                  + "".join(f"{mpg:>14.2f}" if math.isfinite(mpg) else f"{status:>14}" for status, mpg in cells))
        print(model_means(result.run, names))
    if result.others_kept:
        print(f"note: {len(result.others_kept)} participant(s) in the root were recorded with another configuration "
              f"and kept ({', '.join(result.others_kept[:5])}{', ...' if len(result.others_kept) > 5 else ''})")
    print(f"analyze with: driverloop analyze {shlex.quote(str(out))} --out RESULTS")
    return 0


def model_means(recorded, names: list[str]) -> str:
    """Per block, the mean over the participants run now of the time and distance driven and of the mpg
    under each fuel model (complete blocks only; "n/a" where SUMO scored none)."""
    lines = [f"{'mean of complete blocks':<24}" + "".join(f"{n[:13]:>14}" for n in names)]
    for field in ("travel_time_s", "distance_m", *(f"mpg_{m}" for m in FUEL_MODELS)):
        cells = []
        for name in names:
            values = [f[field] for r in recorded for (block, status, _), f in zip(r.summary, r.figures)
                      if block == name and status == "complete" and isinstance(f.get(field), (int, float))]
            cells.append(f"{sum(values) / len(values):>14.2f}" if values else f"{'n/a':>14}")
        lines.append(f"{field:<24}" + "".join(cells))
    return "\n".join(lines)


def shipped_only(protocol, synthetic: str) -> None:
    """With ``--scheduler``, the workers share no disk: every scenario and profile must be a shipped one."""
    named = [("the protocol's population_profile", protocol.population_profile, SHIPPED_PROFILES)]
    named += [(f"the protocol's {key}.scenario", block.scenario, SHIPPED_SCENARIOS)
              for key, block in (("practice", protocol.practice),
                                 *((f"blocks[{i}]", b) for i, b in enumerate(protocol.blocks)))]
    if synthetic.startswith("markov:"):
        named.append(("--synthetic markov:PROFILE", synthetic.partition(":")[2], SHIPPED_PROFILES))
    for key, name, shipped in named:
        if name not in shipped:
            raise InputError(f"--scheduler: {key} {name!r} is a file, which Dask workers sharing no "
                             f"disk cannot read; use a shipped one ({', '.join(shipped)}) or --workers")
