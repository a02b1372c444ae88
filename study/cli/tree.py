"""``driverloop tree``: the scenario tree an SMPC would plan with, from a driver profile."""

import json

import numpy as np

from assist.scenario_tree import (FULL_TREE_PATHS, MAX_HORIZON_STEPS, MAX_TREE_PATHS, TREE_METHODS, ScenarioTree,
                                  TreeConfig)
from drivermodel.profile import ProfileError, load_profile
from sim.validation import InvalidField
from study.cli._subcommand import add_subcommand
from study.errors import InputError
from study.names import MAX_SEED, check_seed

EXAMPLES = """examples:
  driverloop tree --profile paper-scenario-1 --root 2 --horizon 10 --method sampled --seed 0 --json
  driverloop tree --profile my-driver.json --root 0 --horizon 4 --method most_probable --k 8
  driverloop tree --profile paper-scenario-2 --root 2 --horizon 3 --method full --json
  driverloop tree --profile heavy-footed --root 3 --horizon 10 --method monte_carlo --n-max 40
"""


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "tree", help="print the scenario tree of a driver profile",
        description="Build the scenario tree of a driver profile from a root error bin. Each scenario's "
                    "probability is the product of the Q entries along its path from the root.",
        examples=EXAMPLES, run=run)
    p.add_argument("--profile", required=True, help="profile name (e.g. paper-scenario-1) or JSON file")
    p.add_argument("--root", type=int, required=True, help="the last measured error bin (0-based)")
    p.add_argument("--horizon", type=int, default=10,
                   help=f"M, future steps per path, 1..{MAX_HORIZON_STEPS} (default 10); full: at most "
                        f"{FULL_TREE_PATHS:,} paths")
    p.add_argument("--method", choices=TREE_METHODS, default="sampled",
                   help="sampled (the paper's Algorithm 1), most_probable, monte_carlo or full")
    p.add_argument("--k", type=int, default=20, help=f"paths of most_probable, 1..{MAX_TREE_PATHS} (default 20)")
    p.add_argument("--n-max", type=int, default=50,
                   help=f"N_max of sampled and monte_carlo, 1..{MAX_TREE_PATHS} (default 50)")
    p.add_argument("--p-th", type=float, default=1e-4, help="p_th of sampled, in [0, 1) (default 1e-4)")
    p.add_argument("--seed", type=int, default=0, help=f"seed of sampled and monte_carlo, 0 to {MAX_SEED} (default 0)")
    p.add_argument("--json", action="store_true", help="print the tree as JSON")


TREE_FLAGS = {"n_max": "--n-max", "p_th": "--p-th", "k": "--k", "method": "--method"}


def run(args) -> int:
    check_seed(args.seed)
    if not 1 <= args.horizon <= MAX_HORIZON_STEPS:
        raise InputError(f"--horizon: expected an integer in 1..{MAX_HORIZON_STEPS}, got {args.horizon}")
    try:
        config = TreeConfig(method=args.method, n_max=args.n_max, p_th=args.p_th, k=args.k)
    except InvalidField as exc:
        raise InputError(f"{TREE_FLAGS[exc.field]}: expected {exc.expected}, got {exc.got!r}") from None
    try:
        profile = load_profile(args.profile)
    except ProfileError as exc:
        raise InputError(f"--profile {exc}") from None
    n = profile.bins.size
    if not 0 <= args.root < n:
        raise InputError(f"--root: expected a bin index in 0..{n - 1}, got {args.root}")
    if args.method == "full" and n ** args.horizon > FULL_TREE_PATHS:
        raise InputError(f"--horizon: a full tree of {n}^{args.horizon} paths is more than {FULL_TREE_PATHS:,}; "
                         "use a smaller horizon or another method")
    chain, values = profile.chain, profile.bins.values_mps2
    tree = ScenarioTree.build(config, chain, args.root, args.horizon, np.random.default_rng(args.seed))
    order = np.argsort(-tree.probabilities, kind="stable")
    weights = tree.weights
    document = {
        "profile": profile.driver_id, "method": tree.method, "root": args.root, "horizon": args.horizon,
        "size": tree.size, "covered_probability": tree.covered_probability,
        "scenarios": [{"bins": tree.bins[i].tolist(), "errors_mps2": values[tree.bins[i]].tolist(),
                       "probability": float(tree.probabilities[i]), "weight": float(weights[i])} for i in order],
    }
    if args.method in ("sampled", "monte_carlo"):
        document.update({"n_max": args.n_max, "seed": args.seed} | ({"p_th": args.p_th} if args.method == "sampled"
                                                                    else {}))
    if args.method == "most_probable":
        document["k"] = args.k
    if args.json:
        print(json.dumps(document, indent=2))
        return 0
    print(f"{tree.method} tree of {profile.driver_id} from bin {args.root}: {tree.size} paths covering "
          f"probability {tree.covered_probability:.4f}")
    for item in document["scenarios"][:25]:
        print(f"  {item['probability']:.3e}  weight {item['weight']:.3f}  bins {item['bins']}")
    if tree.size > 25:
        print(f"  ... and {tree.size - 25} more (use --json)")
    return 0
