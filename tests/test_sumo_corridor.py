"""SUMO's GLOSA device on driverloop's corridor: the same road, lights and fleet, SUMO's drivers."""

import json
import os
import subprocess
import xml.etree.ElementTree as ElementTree
from dataclasses import replace

import numpy as np
from hypothesis import given, settings, strategies as st

import study.scenario as scenario_module
from sim.lights import Phase, Road
from sim.sumo_corridor import SumoGlosaConfig, run_sumo_glosa, sumo_phases, write_corridor
from sim.sumo_emissions import sumo_home
from sim.vehicle import step as vehicle_step
from study.cli import main
from study.scenario import load_scenario

STEP_S = 0.5


def world(duration_s: float = 120.0):
    return replace(load_scenario("paper-1").world, duration_s=duration_s)


@st.composite
def schedules(draw):
    """A light's driverloop schedule: alternating red and green from a start before 0."""
    start = -draw(st.floats(0.0, 60.0))
    phase, t, rows = Phase.RED, start, []
    for _ in range(draw(st.integers(2, 12))):
        length = draw(st.floats(0.3, 45.0))
        rows.append((phase, t, t + length))
        phase, t = (Phase.GREEN if phase is Phase.RED else Phase.RED), t + length
    return rows


@settings(max_examples=200, deadline=None)
@given(schedules(), st.floats(0.0, 5.0))
def test_sumos_green_and_yellow_lie_inside_driverloops_green_on_the_step_grid(schedule, yellow_s):
    phases = sumo_phases(schedule, schedule[-1][2], STEP_S, yellow_s)
    t = 0.0
    for state, duration in phases:
        assert duration > 0 and abs(duration / STEP_S - round(duration / STEP_S)) < 1e-9
        if state in "Gy":
            for probe in np.arange(t, t + duration, STEP_S / 4):
                assert any(p is Phase.GREEN and a <= probe < b for p, a, b in schedule), (state, probe)
        t += duration
    assert phases[-1][0] == "r" and t >= schedule[-1][2]


def test_sumo_runs_driverloops_own_light_programme(tmp_path):
    w = world()
    folder = tmp_path / "corridor"
    configuration = write_corridor(w, SumoGlosaConfig(), 3, folder)
    (folder / "save.add.xml").write_text('<additional><timedEvent type="SaveTLSStates" source="L1" '
                                         'dest="tls.xml"/></additional>')
    home = sumo_home()
    subprocess.run([str(home / "bin" / "sumo"), "-c", str(configuration), "--additional-files",
                    "programs.add.xml,save.add.xml", "--no-step-log", "--no-warnings"], check=True, cwd=folder,
                   env=dict(os.environ, SUMO_HOME=str(home)), capture_output=True)
    light = Road(w.road, 3, w.reach_m).lights[0]
    states = [(float(e.get("time")), e.get("state"), e.get("programID"))
              for e in ElementTree.parse(folder / "tls.xml").getroot().iter("tlsState")]
    assert {program for _, _, program in states} == {"driverloop"}
    for time_s, state, _ in states:
        if state in "Gy":
            assert light.phase_at(time_s) is Phase.GREEN, time_s
    assert sum(state == "G" for _, state, _ in states) > 0


def test_a_sumo_glosa_episode_keeps_every_vehicle_on_the_corridor_and_its_control_gives_sumos_speeds():
    w = world()
    result = run_sumo_glosa(w, SumoGlosaConfig(), 1)
    rows = result.trajectory
    assert len(rows) == w.steps * w.vehicles
    for i, start in enumerate(w.fleet.initial_positions_m, start=1):
        mine = rows[rows["vehicle"] == i]
        assert mine["position_m"].iloc[0] == start
        assert abs(mine["speed_mps"].iloc[0] - w.fleet.initial_speed_mps) < 1e-6
        v, u = mine["speed_mps"].to_numpy(), mine["applied_control_mps2"].to_numpy()
        for k in range(len(v) - 1):  # Eq. 1 with the recorded control reproduces SUMO's next speed
            assert abs(vehicle_step(0.0, v[k], u[k], w.step_s, w.vehicle)[1] - v[k + 1]) < 1e-6
    assert all(m.red_violations == 0 and m.collisions == 0 for m in result.vehicles)
    assert {e.model for e in result.vehicles[0].economy} >= {"eq2", "hbefa4", "phemlight5"}


def test_the_same_seed_gives_the_same_sumo_episode_and_another_seed_another():
    w = world(60.0)
    a, b, c = (run_sumo_glosa(w, SumoGlosaConfig(), seed).trajectory for seed in (4, 4, 5))
    assert a.equals(b) and not a.equals(c)


def test_simulate_writes_the_corridor_that_sumo_gui_can_open(tmp_path):
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", "paper-1", "--controller", "sumo-glosa", "--duration", "30",
                 "--sumo-corridor", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert all(isinstance(v["mpg_hbefa4"], float) for v in summary["vehicles"])
    assert (out / "sumo" / "corridor.sumocfg").is_file() and (out / "sumo" / "corridor.net.xml").is_file()


def test_sumo_glosa_without_sumo_exits_2_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(scenario_module, "sumo_available", lambda: False)
    assert main(["simulate", "--controller", "sumo-glosa", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "sumo-glosa" in err and "driverloop[sumo]" in err
    assert not (tmp_path / "out").exists()


def test_a_sumo_glosa_setting_out_of_range_exits_2_naming_the_key(tmp_path, capsys):
    assert main(["reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "sumo-glosa",
                 "--set", "controller.sumo_glosa.sigma=2", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "sigma" in err and "[0, 1]" in err
