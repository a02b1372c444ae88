"""``driverloop profile show|compare``: read, draw and compare driver profiles."""

import json

import numpy as np

from drivermodel.profile import DriverProfile, ProfileError, load_profile
from study.cli._outputs import output_file
from study.cli._subcommand import add_subcommand
from study.errors import InputError
from study.figures import plot_transition_heatmap

EXAMPLES = """examples:
  driverloop profile show paper-scenario-1
  driverloop profile show profiles/sub-07.json --plot sub-07.png
  driverloop profile compare paper-scenario-1 profiles/sub-07.json
"""
SHOW_EXAMPLES = """examples:
  driverloop profile show paper-scenario-1
  driverloop profile show profiles/sub-07.json --plot sub-07.png
  driverloop profile show over-correcting --plot figures/over-correcting.svg
  driverloop profile show profiles/sub-07.json --json > sub-07-validated.json
"""
COMPARE_EXAMPLES = """examples:
  driverloop profile compare paper-scenario-1 profiles/sub-07.json
  driverloop profile compare profiles/sub-07.json profiles/sub-08.json --json
"""
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "profile", help="show or compare driver profiles",
        description="Show a driver profile (Q with counts and intervals) or compare two.",
        examples=EXAMPLES, run=None)
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    show = add_subcommand(
        sub, "show", help="print Q with counts and intervals; --plot draws a heatmap",
        description="Print a profile's Q with each entry's credible interval and count, its stationary "
                    "distribution and conditional means; --plot also draws Q as a heatmap.",
        examples=SHOW_EXAMPLES, run=run_show)
    show.add_argument("profile", help="profile name or JSON file")
    show.add_argument("--plot",
                      help="figure to draw the heatmap into: .png, .pdf or .svg (an existing figure is replaced)")
    show.add_argument("--json", action="store_true", help="print the validated profile as JSON")
    compare = add_subcommand(
        sub, "compare", help="row-wise total variation and KL, and rows that differ",
        description="Compare two profiles with the same bins row by row: total variation, KL(first || second), "
                    "and the cells whose credible intervals do not overlap.",
        examples=COMPARE_EXAMPLES, run=run_compare)
    compare.add_argument("first", help="profile A (name or JSON file)")
    compare.add_argument("second", help="profile B (name or JSON file)")
    compare.add_argument("--json", action="store_true", help="print the comparison as JSON")


def read(name: str) -> DriverProfile:
    try:
        return load_profile(name)
    except ProfileError as exc:
        raise InputError(str(exc)) from None


def run_show(args) -> int:
    # a figure is redrawn from the profile in a moment, so an existing one is replaced rather than kept
    plot = output_file(args.plot, "--plot", PLOT_SUFFIXES, overwrite=True) if args.plot is not None else None
    profile = read(args.profile)
    if args.json:
        print(json.dumps(profile.to_json(), indent=2))
    else:
        print(describe(profile))
    if plot is not None:
        plot_transition_heatmap(profile.chain.transition, profile.bins.values_mps2, plot,
                                f"{profile.driver_id}: Q", profile.counts)
        print(f"wrote {plot}")
    return 0


def describe(profile: DriverProfile) -> str:
    """Q with counts and intervals, the stationary distribution and conditional means."""
    q, values = profile.chain.transition, profile.bins.values_mps2
    kind = "illustrative" if profile.extra.get("illustrative") else ("measured" if profile.n_samples else "given")
    lines = [f"{profile.driver_id} ({kind}): {profile.bins.size} bins {np.round(values, 3).tolist()} m/s^2, "
             f"{profile.n_samples} samples; prior {profile.prior.get('kind')}",
             f"Q[a, b] with {profile.interval_level:.0%} interval and count (rows: current error, columns: next):"]
    for a in range(q.shape[0]):
        cells = [f"{q[a, b]:.3f} [{profile.lower[a, b]:.3f},{profile.upper[a, b]:.3f}] n={int(profile.counts[a, b])}"
                 for b in range(q.shape[1])]
        lines.append(f"  {values[a]:+.3f}: " + " | ".join(cells))
    pi = profile.chain.stationary()
    lines.append("stationary distribution: " + ", ".join(f"{p:.3f}" for p in pi)
                 + f"; stationary mean error {pi @ values:+.4f} m/s^2")
    lines.append("conditional mean of the next error: " + ", ".join(f"{m:+.3f}" for m in q @ values))
    diagnostics = profile.extra.get("diagnostics")
    if diagnostics:
        iid = diagnostics["markov_vs_iid"]
        lines.append(f"first order vs iid: G2 = {iid['g2']:.1f} (df {iid['df']}), p = {iid['p_value']:.3g}; "
                     f"homogeneity of halves p = {diagnostics['homogeneity_halves']['p_value']:.3g}")
        held = diagnostics["held_out_loglik_per_transition"]
        if held.get("chain") is not None:
            lines.append(f"held-out log-likelihood per transition: chain {held['chain']:.4f}, iid {held['iid']:.4f}, "
                         f"prior {held['prior']:.4f} ({held['transitions']} transitions)")
    return "\n".join(lines)


def compare(a: DriverProfile, b: DriverProfile) -> dict:
    """Row-wise total variation and KL(A || B), and the rows whose intervals do not overlap."""
    if a.bins.size != b.bins.size or not np.allclose(a.bins.values_mps2, b.bins.values_mps2):
        raise InputError(f"{a.driver_id} and {b.driver_id} have different bins: nothing to compare row by row")
    qa, qb = a.chain.transition, b.chain.transition
    tv = 0.5 * np.abs(qa - qb).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        kl = np.where(qa > 0, qa * np.log(qa / np.maximum(qb, 1e-12)), 0.0).sum(axis=1)
    apart = (a.lower > b.upper) | (b.lower > a.upper)
    return {"first": a.driver_id, "second": b.driver_id, "bins_mps2": a.bins.values_mps2.tolist(),
            "rows": [{"row": i, "error_mps2": float(a.bins.values_mps2[i]), "total_variation": float(tv[i]),
                      "kl": float(kl[i]), "differs": bool(apart[i].any()),
                      "cells_apart": np.flatnonzero(apart[i]).tolist()} for i in range(len(tv))],
            "max_total_variation": float(tv.max())}


def run_compare(args) -> int:
    result = compare(read(args.first), read(args.second))
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{result['first']} vs {result['second']} (KL is KL(first || second)):")
    for row in result["rows"]:
        verdict = f"differs beyond uncertainty in cells {row['cells_apart']}" if row["differs"] \
            else "within uncertainty"
        print(f"  row {row['error_mps2']:+.3f}: TV {row['total_variation']:.3f}, KL {row['kl']:.3f}, {verdict}")
    print(f"max row TV {result['max_total_variation']:.3f}")
    return 0
