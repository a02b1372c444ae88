"""``driverloop fit``: recorded sessions or error logs to a driver profile."""

import math
import sys

import numpy as np
from tqdm import tqdm

from drivermodel.bins import ErrorBins
from drivermodel.estimation import DirichletPrior
from drivermodel.fitting import MAX_BINS, fit_profile
from drivermodel.profile import MAX_DRIVER_ID_CHARS, ProfileError, load_profile, save_profile
from drivermodel.synthetic import PAPER_TRANSITION
from sim.validation import InvalidField
from study.cli._outputs import output_file
from study.cli._subcommand import add_subcommand
from study.errors import InputError
from study.recording.error_logs import input_files, read_runs

MAX_PRIOR_STRENGTH = 1e6
"""The most pseudo-observations per row of the prior ``--prior-strength`` accepts."""

EXAMPLES = """examples:
  driverloop fit results/lab/sub-07 --bins -0.3,-0.15,0,0.15,0.3 -o profiles/sub-07.json
  driverloop fit errors.tsv --bins auto:5 --prior uniform --prior-strength 5 -o driver.json
  driverloop fit a.parquet b.csv --bins -0.5,-0.2,0,0.2,0.5 --prior profiles/population.json -o driver.json
  driverloop fit results/lab/sub-07 --bins auto:5 --driver-id "sub-07 (lab)" -o profiles/sub-07.json --overwrite
"""


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "fit", help="fit a driver profile from recorded errors",
        description="Fit a driver's error bins and transition matrix from session folders or TSV/CSV/Parquet files "
                    "with a column error_mps2 (or error_bin) and optionally run.",
        examples=EXAMPLES, run=run)
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="session folders or data files")
    p.add_argument("--bins", required=True, help=f"bin values v1,v2,... (m/s^2) or auto:K for K quantile bins; "
                                                 f"2 to {MAX_BINS} bins")
    p.add_argument("--prior", default="paper", help="paper (the paper's Q), uniform, or a profile file (default paper)")
    p.add_argument("--prior-strength", type=float, default=10.0,
                   help=f"pseudo-observations per row of the prior, 0 to {MAX_PRIOR_STRENGTH:,.0f} (default 10)")
    p.add_argument("--driver-id", help="driver id recorded in the profile, any text on one line (default: the "
                                        "output file's name without .json); it names no file")
    p.add_argument("-o", "--output", required=True, help="profile JSON to write (a new file)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing -o file")


def check_bin_count(text: str) -> str:
    """``--bins`` names at most MAX_BINS bins (Q has K^2 cells and is fitted row by row)."""
    count = int(text[5:]) if text.startswith("auto:") and text[5:].strip().isdigit() else text.count(",") + 1
    if count > MAX_BINS:
        raise InputError(f"--bins: expected 2 to {MAX_BINS} bins, got {count}")
    return text


def parse_bins(text: str, errors: np.ndarray | None) -> ErrorBins:
    """Bins from ``v1,v2,...`` or ``auto:K`` (quantiles of the recorded errors), 2 to MAX_BINS of them."""
    check_bin_count(text)
    try:
        if text.startswith("auto:"):
            k = int(text[5:])
            if k < 2:
                raise ValueError
            if errors is None or errors.size < k:
                raise InputError(f"--bins {text}: quantile bins need at least {k} continuous errors (error_mps2)")
            return ErrorBins.from_quantiles(errors, k)
        return ErrorBins(np.array([float(v) for v in text.split(",")]))
    except (ValueError, InvalidField):
        raise InputError(f"--bins {text[:60]!r}: expected increasing values v1,v2,... or auto:K with K >= 2") from None


def check_prior_strength(strength: float) -> float:
    """``--prior-strength``: pseudo-observations per row, a number from 0 to MAX_PRIOR_STRENGTH.

    Beyond that bound (and at inf or NaN) the posterior's Beta quantiles are no longer
    finite; a million pseudo-observations per row already outweighs any recording.
    """
    if not math.isfinite(strength) or not 0 <= strength <= MAX_PRIOR_STRENGTH:
        raise InputError(f"--prior-strength: expected a number from 0 to {MAX_PRIOR_STRENGTH:,.0f}, got {strength}")
    return strength


def make_prior(text: str, strength: float, n: int) -> DirichletPrior:
    if text == "uniform":
        return DirichletPrior.uniform(n, strength)
    if text == "paper":
        if n != len(PAPER_TRANSITION):
            raise InputError(f"--prior paper: the paper's Q has {len(PAPER_TRANSITION)} bins, these bins are {n}; "
                             "use --prior uniform or a profile with matching bins")
        return DirichletPrior.from_matrix(np.array(PAPER_TRANSITION), strength, "paper")
    try:
        profile = load_profile(text)
    except ProfileError as exc:
        raise InputError(f"--prior: {exc}") from None
    if profile.bins.size != n:
        raise InputError(f"--prior {text}: its Q has {profile.bins.size} bins, these bins are {n}")
    return DirichletPrior.from_matrix(profile.chain.transition, strength, f"profile:{profile.driver_id}")


def check_driver_id(text: str) -> str:
    """``--driver-id``: a label on one line (it is a field of the profile, and names no file)."""
    if not text.strip() or len(text) > MAX_DRIVER_ID_CHARS or not text.isprintable():
        raise InputError(f"--driver-id {text!r}: expected 1 to {MAX_DRIVER_ID_CHARS} printable characters "
                         "on one line")
    return text


def run(args) -> int:
    output = output_file(args.output, "-o", (".json",), args.overwrite)
    driver_id = check_driver_id(args.driver_id if args.driver_id is not None else output.stem)
    strength = check_prior_strength(args.prior_strength)
    check_bin_count(args.bins)  # before any input is read
    files = input_files(args.inputs)
    runs = []
    for path in tqdm(files, desc="reading", unit="file", file=sys.stderr, disable=None):
        runs += read_runs(path)
    continuous = [r.errors_mps2 for r in runs if r.errors_mps2 is not None]
    bins = parse_bins(args.bins, np.concatenate(continuous) if continuous else None)
    sequences, out_of_range = [], 0
    for r in runs:
        if r.errors_mps2 is not None:
            sequences.append(np.asarray(bins.bin_of(r.errors_mps2)))
            out_of_range += int(bins.out_of_range(r.errors_mps2).sum())
        else:
            if r.bins.max() >= bins.size:
                raise InputError(f"{r.source}: 'error_bin' {int(r.bins.max())} is beyond the {bins.size} bins given")
            sequences.append(r.bins)
    if sum(len(s) for s in sequences) < 2:
        named = ", ".join(args.inputs[:3]) + (f" and {len(args.inputs) - 3} more" if len(args.inputs) > 3 else "")
        raise InputError(f"{named}: fewer than two error samples (missing values left out): nothing to fit")
    prior = make_prior(args.prior, strength, bins.size)
    profile = fit_profile(sequences, bins, prior, driver_id, sources=[str(f) for f in files],
                          out_of_range=out_of_range)
    save_profile(profile, output)
    d = profile.extra["diagnostics"]
    print(f"fitted {profile.driver_id}: {profile.n_samples} samples, {d['transitions']} transitions in "
          f"{d['runs']} runs, {out_of_range} errors beyond the bins (put in the end bins)")
    print(f"first order vs iid: G2 = {d['markov_vs_iid']['g2']:.1f}, df {d['markov_vs_iid']['df']}, "
          f"p = {d['markov_vs_iid']['p_value']:.3g}; homogeneity of halves: p = "
          f"{d['homogeneity_halves']['p_value']:.3g}")
    print(f"wrote {output}")
    return 0
