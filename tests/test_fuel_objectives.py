"""The MPC's fuel objectives beside Eq. 2: what each prices."""

import math

from hypothesis import given, strategies as st

from sim.fuel import braked_fuel_rate_mlps, fuel_rate_mlps
from sim.params import FuelParams, VehicleParams
from study.cli import main


@given(st.floats(0.0, 30.0), st.floats(-3.0, 2.0))
def test_the_braked_speeds_fuel_is_eq2s_price_of_the_speed_braked_away(speed_mps, applied_mps2):
    fuel = FuelParams()
    per_mps = fuel.c0 + fuel.c1 * speed_mps + fuel.c2 * speed_mps ** 2  # Eq. 2's ml per m/s gained, at this speed
    expected = -applied_mps2 * per_mps if applied_mps2 < 0 else 0.0
    assert math.isclose(braked_fuel_rate_mlps(speed_mps, applied_mps2, fuel), expected, abs_tol=1e-12)


def test_braking_alone_is_charged_the_idle_rate_by_eq2_and_more_by_the_braked_objective():
    vehicle, fuel = VehicleParams(), FuelParams()
    assert fuel_rate_mlps(15.0, -1.0, vehicle, fuel) == fuel.idle_rate_mlps
    assert braked_fuel_rate_mlps(15.0, -1.0, fuel) > 10 * fuel.idle_rate_mlps


def test_a_plan_with_the_braked_objective_runs_and_an_unknown_objective_exits_2(tmp_path, capsys):
    assert main(["reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "passive", "--duration", "10",
                 "--set", 'controller.mpc.fuel_model="eq2-braked"', "--out", str(tmp_path / "ok")]) == 0
    capsys.readouterr()
    assert main(["reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "passive", "--duration", "10",
                 "--set", 'controller.mpc.fuel_model="copert"', "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "fuel_model" in err and "eq2-braked" in err
