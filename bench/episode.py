"""Wall time of one 400 s, 3-vehicle GLOSA episode: the floor under every study.

Run: python bench/episode.py [--repeats N]
Prints a table of the median and best time per driver over the repeats.
"""

import argparse
import statistics
import time

from study.episodes import run_scenario
from study.scenario import load_scenario, with_overrides


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    print(f"{'scenario':<10}{'driver':<10}{'steps':>7}{'median_s':>10}{'best_s':>10}{'us/vehicle-step':>17}")
    for name in ("paper-1", "paper-2"):
        for driver in ("perfect", "markov"):
            scenario = with_overrides(load_scenario(name), controller="glosa", driver=driver)
            times = []
            for seed in range(args.repeats):
                start = time.perf_counter()
                run_scenario(scenario, seed)
                times.append(time.perf_counter() - start)
            median = statistics.median(times)
            per_step = median / (scenario.world.steps * scenario.world.vehicles) * 1e6
            print(f"{name:<10}{driver:<10}{scenario.world.steps:>7}{median:>10.3f}{min(times):>10.3f}{per_step:>17.1f}")


if __name__ == "__main__":
    main()
