"""Closed-loop identification of HUD participants' tracking: recovered against drawn (docs/design.md §11.8).

Run: python bench/identification.py [--seeds 1,2] [--excitation proportional,equal,none]

Pedal participants drawn with delays 0.2 and 0.6 s and lags 0.2, 0.55 and 0.9 s (gain
0.5 /s, noise 0.1 m/s^2) drive the default protocol's 120 s practice block with the
planned advice at the HUD (``tests/hud_tracking.py``); the learner identifies their
tracking by the prediction-error method (``drivermodel.tracking``). The excitation on the
marker is the shipped one (``proportional``: each line's amplitude in proportion to its
frequency), one of equal amplitudes, or none. Per case the table gives the identified
delay and lag, the lag's relative error, and whether the delay is within one control
step and the lag within 30% (the issue's target).
"""

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout, for tests.hud_tracking
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import drivermodel.excitation as excitation  # noqa: E402
from tests.hud_tracking import drive_planned_practice  # noqa: E402

DELAYS_S, LAGS_S, CONTROL_STEP_S = (0.2, 0.6), (0.2, 0.55, 0.9), 0.5
SHIPPED = excitation.Multisine.value_at


def equal_amplitudes(self, time_s):
    """The same lines and phases at equal amplitudes, scaled to the same peak."""
    unit = lambda t: np.sum(np.sin(2 * math.pi * np.asarray(self.lines_hz) * np.asarray(t, float)[..., None]
                                   + self._phases), axis=-1)
    scale = self.peak_mps / np.max(np.abs(unit(np.arange(0.0, excitation.PERIOD_S, 0.01))))
    value = scale * unit(time_s)
    return float(value) if np.ndim(value) == 0 else value


def silent(self, time_s):
    """No excitation drawn (the log and the identification as with one)."""
    return 0.0 if np.ndim(time_s) == 0 else np.zeros(np.shape(time_s))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="1,2", help="participants' noise seeds (default 1,2)")
    p.add_argument("--excitation", default="proportional,equal,none")
    args = p.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    variants = {"proportional": SHIPPED, "equal": equal_amplitudes, "none": silent}
    print(f"{'excitation':<14}{'seed':>5}{'delay':>7}{'lag':>6}{'id_delay':>10}{'id_lag':>8}{'lag_err':>9}{'ok':>4}")
    for name in args.excitation.split(","):
        excitation.Multisine.value_at = variants[name]
        errors, passed = [], 0
        for seed in seeds:
            for delay in DELAYS_S:
                for lag in LAGS_S:
                    m = drive_planned_practice(delay, lag, seed)
                    error = abs(m.lag_s - lag) / lag
                    ok = abs(m.delay_s - delay) <= CONTROL_STEP_S and error <= 0.3
                    errors.append(error)
                    passed += ok
                    print(f"{name:<14}{seed:>5}{delay:>7.2f}{lag:>6.2f}{m.delay_s:>10.2f}{m.lag_s:>8.2f}"
                          f"{100 * error:>8.0f}%{'yes' if ok else 'no':>4}", flush=True)
        print(f"-- {name}: {passed} of {len(errors)} within target; lag error median {100 * np.median(errors):.0f}%, "
              f"max {100 * max(errors):.0f}%")
    excitation.Multisine.value_at = SHIPPED


if __name__ == "__main__":
    main()
