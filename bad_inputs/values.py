"""The classes of bad values of issue 11: ``sizes`` and ``nonsense``.

``sizes`` are values that would never finish or never fit (durations of 1e12 s, a million
vehicles, steps of a nanosecond, trees of 5^1e9 paths, 10000 bins); ``nonsense`` are values
no run can have (negative seeds, a start above the speed limit, zero widths, red phases whose
minimum is above their maximum, transition rows that do not sum to one), in the flags and in
the scenario, grid and protocol files. Each builder returns :class:`kit.Case` objects.
"""

from kit import FIT, REPRO, SESSION, SIM, SWEEP, Case, errors_tsv, grid, protocol, scenario, sim_file


def sizes() -> list[Case]:
    """Class ``sizes``: runs that would never finish or never fit, in flags and files."""
    k = "sizes"
    c = [Case(k, f"simulate --duration {d}", ("simulate", "--controller", "glosa", "--duration", d, "--out", "out"),
              ("--duration",)) for d in ("1e12", "inf", "1e308", "1e7", "86400000")]
    c += [Case(k, f"simulate --vehicles {n}", (*SIM, "--vehicles", n, "--out", "out"), ("--vehicles",))
          for n in ("10000", "100000", "1000000000", str(2 ** 62))]
    c += [
        sim_file("a 1e-9 s step", k, "step_s", world={"step_s": 1e-9}),
        sim_file("a 1e-6 s step over 400 s", k, "step_s", world={"step_s": 1e-6, "duration_s": 400.0}),
        sim_file("duration_s = 1e12 in the file", k, "duration_s", world={"duration_s": 1e12}),
        sim_file("5000 vehicles in initial_positions_m", k, "initial_positions_m",
                 world={"fleet": {"initial_positions_m": [-10.0 * i for i in range(5000)]}}),
        sim_file("a light every micrometre", k, "light_spacing_m", world={"road": {"light_spacing_m": 1e-6}}),
        sim_file("light_count = 1e9", k, "light_count", world={"road": {"light_count": 10 ** 9}}),
        sim_file("red and green phases of a microsecond", k, ("red_s", "green_s"),
                 world={"road": {"timing": {"red_s": [1e-6, 1e-6], "green_s": [1e-6, 1e-6]}}}),
        sim_file("horizon_steps = 100000", k, "horizon_steps",
                 controller={"name": "passive", "mpc": {"horizon_steps": 100000}}),
        sim_file("tree n_max = 1e9", k, "n_max", controller={"name": "smpc", "mpc": {"tree": {"n_max": 10 ** 9}}}),
        sim_file("most_probable tree k = 1e7", k, "k",
                 controller={"name": "smpc", "mpc": {"tree": {"method": "most_probable", "k": 10 ** 7}}}),
        sim_file("a capacity of a million scenarios", k, "capacities",
                 controller={"name": "smpc", "mpc": {"capacities": [1, 1000000]}}),
        Case(k, "reproduce --set world.step_s=1e-9", (*REPRO, "--set", "world.step_s=1e-9", "--out", "out"),
             ("step_s",)),
        Case(k, "reproduce --set horizon_steps=100000",
             ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "passive", "--duration", "5",
              "--workers", "1", "--set", "controller.mpc.horizon_steps=100000", "--out", "out"), ("horizon_steps",)),
    ]
    c += [Case(k, f"reproduce --runs {n}", ("reproduce", "--runs", n, "--scenarios", "1", "--controllers", "glosa",
                                            "--duration", "5", "--workers", "1", "--out", "out"), ("--runs",))
          for n in ("1000000000", "10000000")]
    c += [Case(k, f"reproduce --duration {d}", ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers",
                                                "glosa", "--duration", d, "--workers", "1", "--out", "out"),
               ("--duration",)) for d in ("1e12", "inf")]
    c += [Case(k, "reproduce --workers 100000", ("reproduce", "--runs", "2", "--scenarios", "1", "--controllers",
                                                 "glosa", "--duration", "5", "--workers", "100000", "--out", "out"),
               ("--workers",)),
          Case(k, "sweep --workers 100000", ("sweep", "grid.toml", "--workers", "100000", "--out", "out"),
               ("--workers",), {"grid.toml": grid(seeds={"start": 0, "count": 2})})]
    c += [Case(k, f"sweep seeds count = {n}", SWEEP, ("grid.toml", "count"),
               {"grid.toml": grid(seeds={"start": 0, "count": n})}) for n in (10 ** 12, 10 ** 9)]
    c += [Case(k, "sweep duration_s = 1e12", SWEEP, ("grid.toml", "duration_s"), {"grid.toml": grid(duration_s=1e12)}),
          Case(k, "sweep settings with a 1e-9 s step", SWEEP, ("step_s",),
               {"grid.toml": grid(settings=["world.step_s=1e-9"])})]
    tree = ("tree", "--profile", "paper-scenario-1", "--root", "2")
    c += [Case(k, "tree --horizon 100000 --method most_probable",
               (*tree, "--horizon", "100000", "--method", "most_probable"), ("--horizon",)),
          Case(k, "tree --k 10000000", (*tree, "--method", "most_probable", "--k", "10000000"), ("--k",)),
          Case(k, "tree --k 1e18", (*tree, "--method", "most_probable", "--k", str(10 ** 18)), ("--k",)),
          Case(k, "tree --horizon 100000 --method sampled", (*tree, "--horizon", "100000", "--method", "sampled"),
               ("--horizon",)),
          Case(k, "tree --horizon 1000000 --method monte_carlo",
               (*tree, "--horizon", "1000000", "--method", "monte_carlo"), ("--horizon",)),
          Case(k, "tree --horizon 2^31 --method most_probable",
               (*tree, "--horizon", str(2 ** 31), "--method", "most_probable"), ("--horizon",)),
          Case(k, "tree --horizon 1e9 --method full (5^1e9 paths)", (*tree, "--horizon", "1000000000", "--method",
                                                                     "full"), ("--horizon",)),
          Case(k, "tree --n-max 1e9 --method sampled", (*tree, "--n-max", "1000000000", "--method", "sampled"),
               ("--n-max",)),
          Case(k, "tree --n-max 1e9 --method monte_carlo", (*tree, "--n-max", "1000000000", "--method",
                                                            "monte_carlo"), ("--n-max",))]
    c += [Case(k, f"session --screenshot-every {e}", (*SESSION, "--screenshot", "shots", "--screenshot-every", e,
                                                      "--out", "out"), ("--screenshot-every",))
          for e in ("0", "1e-9", "-1")]
    c += [Case(k, f"session --duration {d}", ("session", "--participant", "P01", "--headless", "--synthetic",
                                              "markov:paper-scenario-1", "--duration", d, "--out", "out"),
               ("--duration",)) for d in ("1e12", "inf")]
    c += [Case(k, f"session --window {w}", (*SESSION, "--window", w, "--out", "out"), ("--window",))
          for w in ("100000x100000", "1000000x1")]
    c += [Case(k, "protocol block duration_s = 1e12", ("session", "--participant", "P01", "--headless", "--synthetic",
                                                       "markov:paper-scenario-1", "--protocol", "p.toml", "--out",
                                                       "out"), ("p.toml", "duration_s"),
               {"p.toml": protocol(block=1, duration_s=1e12)}),
          Case(k, "protocol practice duration_s = 1e300", ("session", "--participant", "P01", "--headless",
                                                           "--synthetic", "markov:paper-scenario-1", "--protocol",
                                                           "p.toml", "--out", "out"), ("p.toml", "duration_s"),
               {"p.toml": protocol(block=-1, duration_s=1e300)})]
    c += [Case(k, f"bench --problems {n}", ("bench", "--problems", n), ("--problems",)) for n in ("1000000000",
                                                                                                "10000000")]
    c += [Case(k, "fit --bins with 10000 values", ("fit", "data.tsv", "--bins",
                                                   ",".join(f"{-1 + 2 * i / 9999:.5f}" for i in range(10000)),
                                                   "--prior", "uniform", "-o", "p.json"), ("--bins",),
               {"data.tsv": errors_tsv()}),
          Case(k, "fit --bins auto:100000 on 200000 errors", ("fit", "data.tsv", "--bins", "auto:100000", "--prior",
                                                              "uniform", "-o", "p.json"), ("--bins",),
               {"data.tsv": lambda p: p.write_text(errors_tsv(200000))})]
    return c


def nonsense() -> list[Case]:
    """Class ``nonsense``: values no run can have, in flags and files."""
    k = "nonsense"
    c = [Case(k, f"simulate --seed {s}", (*SIM, "--seed", s, "--out", "out"), ("--seed",))
         for s in ("-1", "-2147483648", "-99999999999999999999")]
    c += [Case(k, f"reproduce --seed {s}", (*REPRO, "--seed", s, "--out", "out"), ("--seed",)) for s in ("-1", "-3")]
    c += [Case(k, f"tree --seed -1 --method {m}", ("tree", "--profile", "paper-scenario-1", "--root", "2", "--method",
                                                   m, "--seed", "-1"), ("--seed",)) for m in ("sampled", "monte_carlo")]
    c += [Case(k, "bench --seed -1", ("bench", "--problems", "10", "--seed", "-1"), ("--seed",), timeout_s=60),
          Case(k, "sweep seeds start = -1", SWEEP, ("grid.toml", "start"),
               {"grid.toml": grid(seeds={"start": -1, "count": 1})}),
          Case(k, "sweep seeds = [-3]", SWEEP, ("grid.toml", "seeds"), {"grid.toml": grid(seeds=[-3])})]
    sess = ("session", "--participant", "P01", "--headless", "--synthetic", "markov:paper-scenario-1", "--duration",
            "1", "--protocol", "p.toml", "--out", "out")
    c += [Case(k, "protocol block seed = -1", sess, ("p.toml", "seed"), {"p.toml": protocol(block=1, seed=-1)}),
          Case(k, "protocol practice seed = -1", sess, ("p.toml", "seed"), {"p.toml": protocol(block=-1, seed=-1)})]
    speed = ("initial_speed_mps", "v_max_mps")
    c += [
        sim_file("initial speed 25 m/s above v_max 20", k, speed, world={"fleet": {"initial_speed_mps": 25.0}}),
        sim_file("initial speed 1e6 m/s", k, speed, world={"fleet": {"initial_speed_mps": 1e6}}),
        sim_file("v_max 5 m/s below the initial 10", k, speed, world={"vehicle": {"v_max_mps": 5.0}}),
        Case(k, "reproduce --set initial_speed_mps=30", (*REPRO, "--set", "world.fleet.initial_speed_mps=30.0",
                                                         "--out", "out"), (speed,)),
        sim_file("zeta_width_mps2 = 0", k, "zeta_width_mps2",
                 controller={"name": "passive", "mpc": {"smoothing": {"zeta_width_mps2": 0.0}}}),
        sim_file("zeta_width_mps2 = -0.01", k, "zeta_width_mps2",
                 controller={"name": "passive", "mpc": {"smoothing": {"zeta_width_mps2": -0.01}}}),
        sim_file("standing_width_mps = 0", k, "standing_width_mps",
                 controller={"name": "passive", "mpc": {"smoothing": {"standing_width_mps": 0.0}}}),
        sim_file("floor_width = 0", k, "floor_width",
                 controller={"name": "passive", "mpc": {"smoothing": {"floor_width": 0.0}}}),
        Case(k, "reproduce --set zeta_width_mps2=0", ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers",
                                                      "passive", "--duration", "5", "--workers", "1", "--set",
                                                      "controller.mpc.smoothing.zeta_width_mps2=0", "--out", "out"),
             ("zeta_width_mps2",)),
        sim_file("a 0.3 s step that does not divide 5 s", k, ("step_s", "duration_s"), world={"step_s": 0.3}),
    ]
    c += [Case(k, f"simulate --duration {d} (not a multiple of the 0.5 s step)",
               ("simulate", "--controller", "glosa", "--duration", d, "--out", "out"), ("--duration",))
          for d in ("5.2", "0.7")]
    c += [Case(k, "reproduce --duration 5.3", ("reproduce", "--runs", "1", "--scenarios", "1", "--controllers",
                                               "glosa", "--duration", "5.3", "--workers", "1", "--out", "out"),
               ("--duration",)),
          Case(k, "sweep duration_s = 5.3", SWEEP, ("grid.toml", "duration_s"), {"grid.toml": grid(duration_s=5.3)})]
    c += [Case(k, f"simulate --duration {d}", ("simulate", "--controller", "glosa", f"--duration={d}", "--out", "out"),
               ("--duration",)) for d in ("-5", "0", "nan", "-inf")]
    c += [Case(k, f"simulate --vehicles {n}", (*SIM, f"--vehicles={n}", "--out", "out"), ("--vehicles",))
          for n in ("0", "-3")]
    road = "road"
    c += [
        sim_file("red_s = [43, 37] (min above max)", k, "red_s", world={road: {"timing": {"red_s": [43.0, 37.0]}}}),
        sim_file("red_s = [-5, 10]", k, "red_s", world={road: {"timing": {"red_s": [-5.0, 10.0]}}}),
        sim_file("green_s = [0, 0]", k, "green_s", world={road: {"timing": {"green_s": [0.0, 0.0]}}}),
        sim_file("light_spacing_m = 0", k, "light_spacing_m", world={road: {"light_spacing_m": 0.0}}),
        sim_file("light_spacing_m = -500", k, "light_spacing_m", world={road: {"light_spacing_m": -500.0}}),
        sim_file("cars 1 m apart (4.5 m long)", k, "initial_positions_m",
                 world={"fleet": {"initial_positions_m": [0.0, -1.0, -2.0]}}),
        sim_file("two cars at the same place", k, "initial_positions_m",
                 world={"fleet": {"initial_positions_m": [0.0, 0.0]}}),
        sim_file("a transition row summing to 0.9", k, "transition",
                 driver={"transition": [[0.1, 0.3, 0.45, 0.1, 0.05], [0.05, 0.25, 0.45, 0.2, 0.05],
                                        [0.01, 0.1, 0.68, 0.1, 0.01], [0.05, 0.15, 0.45, 0.25, 0.1],
                                        [0.05, 0.15, 0.45, 0.3, 0.05]]}),
        sim_file("a negative transition entry", k, "transition",
                 driver={"transition": [[1.1, -0.1, 0.0, 0.0, 0.0], [0.05, 0.25, 0.45, 0.2, 0.05],
                                        [0.01, 0.1, 0.78, 0.1, 0.01], [0.05, 0.15, 0.45, 0.25, 0.1],
                                        [0.05, 0.15, 0.45, 0.3, 0.05]]}),
        sim_file("decreasing bins", k, "bins_mps2", driver={"bins_mps2": [0.3, 0.15, 0.0, -0.15, -0.3]}),
        sim_file("initial_bin = 7 of 5", k, "initial_bin", driver={"initial_bin": 7}),
        sim_file("human delay_s = -1", k, "delay_s", driver={"kind": "human", "human": {"delay_s": -1.0}}),
        sim_file("human lag_s = -0.5", k, "lag_s", driver={"kind": "human", "human": {"lag_s": -0.5}}),
        sim_file("human noise_mps2 = -0.1", k, "noise_mps2", driver={"kind": "human", "human": {"noise_mps2": -0.1}}),
        sim_file("human correlation_s = 0", k, "correlation_s",
                 driver={"kind": "human", "human": {"correlation_s": 0.0}}),
        sim_file("horizon_steps = 0", k, "horizon_steps", controller={"name": "passive", "mpc": {"horizon_steps": 0}}),
        sim_file("horizon_steps = -5", k, "horizon_steps",
                 controller={"name": "passive", "mpc": {"horizon_steps": -5}}),
        sim_file("discount_per_step = -1", k, "discount_per_step",
                 controller={"name": "passive", "mpc": {"discount_per_step": -1.0}}),
        sim_file("capacities = []", k, "capacities", controller={"name": "smpc", "mpc": {"capacities": []}}),
        sim_file("capacities = [0]", k, "capacities", controller={"name": "smpc", "mpc": {"capacities": [0]}}),
        sim_file("tree p_th = 1.5", k, "p_th", controller={"name": "smpc", "mpc": {"tree": {"p_th": 1.5}}}),
        sim_file("tree n_max = 0", k, "n_max", controller={"name": "smpc", "mpc": {"tree": {"n_max": 0}}}),
        sim_file("tree k = 0", k, "k",
                 controller={"name": "smpc", "mpc": {"tree": {"method": "most_probable", "k": 0}}}),
        sim_file("tree method bogus", k, "method", controller={"name": "smpc", "mpc": {"tree": {"method": "bogus"}}}),
        sim_file("forgetting = 0", k, "forgetting", controller={"learning": {"enabled": True, "forgetting": 0.0}}),
        sim_file("forgetting = 1.5", k, "forgetting", controller={"learning": {"enabled": True, "forgetting": 1.5}}),
        sim_file("learning prior_strength = -1", k, "prior_strength",
                 controller={"learning": {"prior_strength": -1.0}}),
        sim_file("target margin_s = -1", k, "margin_s", controller={"target": {"margin_s": -1.0}}),
        sim_file("target accel_mps2 = 0", k, "accel_mps2", controller={"target": {"accel_mps2": 0.0}}),
        sim_file("glosa time_headway_s = -1", k, "time_headway_s", controller={"glosa": {"time_headway_s": -1.0}}),
        sim_file("glosa reaction_s = -1", k, "reaction_s", controller={"glosa": {"reaction_s": -1.0}}),
        sim_file("reaction_steps = -1", k, "reaction_steps",
                 controller={"name": "passive", "mpc": {"reaction_steps": -1}}),
        sim_file("reaction_steps = 50 beyond the 10-step horizon", k, ("reaction_steps", "horizon_steps"),
                 controller={"name": "passive", "mpc": {"reaction_steps": 50}}),
        sim_file("fuel_per_m = -10", k, "fuel_per_m",
                 controller={"name": "passive", "mpc": {"weights": {"fuel_per_m": -10.0}}}),
        sim_file("gap_scale_m = 0", k, "gap_scale_m",
                 controller={"name": "passive", "mpc": {"weights": {"gap_scale_m": 0.0}}}),
        sim_file("mass_kg = 0", k, "mass_kg", world={"vehicle": {"mass_kg": 0.0}}),
        sim_file("v_min above v_max", k, ("v_min_mps", "v_max_mps"), world={"vehicle": {"v_min_mps": 25.0}}),
        sim_file("idle_rate_mlps = -1", k, "idle_rate_mlps", world={"fuel": {"idle_rate_mlps": -1.0}}),
        sim_file("restart_below_mps = -1", k, "restart_below_mps",
                 controller={"name": "passive", "mpc": {"restart_below_mps": -1.0}}),
        sim_file("route_light = 0", k, "route_light", world={"route_light": 0}),
        sim_file("solver bogus", k, "solver", controller={"name": "passive", "mpc": {"solver": "bogus"}}),
        sim_file("discounted names a bogus controller", k, "discounted",
                 controller={"name": "passive", "mpc": {"discounted": ["bogus"]}}),
        Case(k, "controller.profile names no profile", ("simulate", "--scenario", "s.toml", "--out", "out"),
             ("nope-profile",), {"s.toml": scenario(controller={"name": "passive", "profile": "nope-profile"})}),
        sim_file("driver kind robot", k, ("kind", "robot"), driver={"kind": "robot"}),
    ]
    tree = ("tree", "--profile", "paper-scenario-1", "--root", "2")
    c += [Case(k, f"tree --p-th {p}", (*tree, f"--p-th={p}"), ("--p-th",)) for p in ("nan", "inf", "-0.5", "1")]
    c += [Case(k, f"fit --prior-strength {a}", (*FIT[:3], f"--prior-strength={a}", "-o", "p.json"),
               ("--prior-strength",), {"data.tsv": errors_tsv()}) for a in ("nan", "inf", "-1")]
    c += [Case(k, f"session --speed-noise {s}", (*SESSION, f"--speed-noise={s}", "--out", "out"), ("--speed-noise",))
          for s in ("nan", "inf", "-1")]
    return c
