"""The plan looks past a green it is about to cross (docs/design.md §3.4): what the planner
is told, against the road's lights computed independently."""

from sim.lights import Phase
from study.cli import main
from study.lab import live

PROTOCOL = ('counterbalance = "fixed"\nlook_past_s = {look}\n'
            '[practice]\nname = "practice"\ncondition = "passive"\nseed = 100\nduration_s = 60.0\n'
            '[[blocks]]\nname = "passive"\ncondition = "passive"\nseed = 1\nduration_s = 90.0\n')


def planner_observations(root, monkeypatch, look_s: float) -> list:
    """(observation, the next light at its position) for every plan asked for in a headless session."""
    seen = []
    observation = live.BlockDrive._observation

    def spy(self, step, t, s, v, last_error, response=None):
        obs = observation(self, step, t, s, v, last_error, response)
        seen.append((obs, self.road.next_light(s)))
        return obs

    monkeypatch.setattr(live.BlockDrive, "_observation", spy)
    protocol = root / "p.toml"
    protocol.write_text(PROTOCOL.format(look=look_s))
    assert main(["session", "--participant", "P02", "--headless", "--synthetic", "pedal", "--protocol", str(protocol),
                 "--out", str(root)]) == 0
    return seen


def crosses_green_within(obs, light, look_s: float) -> bool:
    """The rule, worked from the light's own schedule: green now, the line reached at the
    observed speed within ``look_s``, and the green lasting at least twice that."""
    if obs.speed_mps <= 0 or light.phase_at(obs.time_s) is not Phase.GREEN:
        return False
    arrival_s = (light.position_m - obs.position_m) / obs.speed_mps
    return arrival_s <= look_s and light.spat(obs.time_s).time_to_change_s >= 2.0 * arrival_s


def test_the_planner_is_told_the_light_after_a_green_it_crosses_within_the_look(tmp_path, monkeypatch):
    seen = planner_observations(tmp_path, monkeypatch, 2.0)
    past = [(obs, light) for obs, light in seen if obs.spat.light != light.index]
    assert past, "the participant crossed no green with the plan looking past it"
    assert all(obs.spat.light == light.index + 1 for obs, light in past)
    assert all(crosses_green_within(obs, light, 2.0) == (obs.spat.light != light.index) for obs, light in seen)


def test_without_a_look_past_the_planner_is_told_the_next_light(tmp_path, monkeypatch):
    seen = planner_observations(tmp_path, monkeypatch, 0.0)
    assert any(crosses_green_within(obs, light, 2.0) for obs, light in seen)  # the same crossings ...
    assert all(obs.spat.light == light.index for obs, light in seen)  # ... planned towards the next light


def refusal_of(protocol_text: str, tmp_path, capsys) -> str:
    """The one line a headless session prints refusing a protocol ``p.toml`` of this text
    (checked: exit status 2, one line, nothing recorded)."""
    protocol = tmp_path / "p.toml"
    protocol.write_text(protocol_text)
    status = main(["session", "--participant", "P02", "--headless", "--synthetic", "pedal", "--protocol",
                   str(protocol), "--out", str(tmp_path / "out")])
    error = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(error) == 1
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*_beh.tsv"))
    return error[0]


def test_a_negative_look_past_is_refused_naming_the_protocol_and_field(tmp_path, capsys):
    error = refusal_of(PROTOCOL.format(look=-1.0), tmp_path, capsys)
    assert "p.toml" in error and "look_past_s" in error and "[0, 10]" in error
