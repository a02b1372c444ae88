"""The compiled MPC code: a private per-user cache folder, and no change of working directory."""

import os
import stat
import threading

import numpy as np
import pytest

from assist.mpc_controller import MpcConfig
from assist.mpc_problem import MpcProblem, ProblemData
from assist.solvers import SqpSolver, c_compiler, jit_folder
from sim.params import FuelParams, VehicleParams

needs_compiler = pytest.mark.skipif(c_compiler() is None, reason="no C compiler (gcc or cc) on the PATH")
CAPACITY = 8  # the smallest capacity that is compiled


def problem() -> MpcProblem:
    config = MpcConfig()
    return MpcProblem(VehicleParams(), FuelParams(), config.weights, config.smoothing, config.horizon_steps, 0.5,
                      CAPACITY)


def solve(solver: SqpSolver):
    rng = np.random.default_rng(3)
    errors = rng.normal(0.0, 0.3, (CAPACITY, 10))
    data = ProblemData(0.0, 10.0, 14.0, None, None, 200.0, np.zeros(10, dtype=bool), errors,
                       np.full(CAPACITY, 1.0 / CAPACITY), 0.2, np.array([]))
    lower, upper = solver.problem.control_bounds(errors)
    return solver.solve(solver.problem.pack(data), lower, upper, np.zeros(10))


@pytest.fixture(scope="module")
def shared_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@needs_compiler
def test_compiled_code_goes_to_a_private_folder_under_xdg_cache_home(shared_cache, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(shared_cache))
    solver = SqpSolver(problem())
    folder = shared_cache / "driverloop" / "jit"
    assert solver.compiled
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert stat.S_IMODE((shared_cache / "driverloop").stat().st_mode) == 0o700
    assert list(folder.glob("*.so")), "the compiled library is kept in the cache folder"


@needs_compiler
def test_compiling_never_changes_the_working_directory(shared_cache, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(shared_cache))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)

    def refuse(path):
        raise AssertionError(f"os.chdir({path!r}) changes every thread's working directory")

    monkeypatch.setattr(os, "chdir", refuse)
    solver = SqpSolver(problem())
    assert solver.compiled and os.getcwd() == str(work)
    assert list(work.iterdir()) == [], "no generated C source or library is left in the working directory"
    (work / "out").mkdir()
    assert os.path.abspath("out") == str(work / "out")


@needs_compiler
def test_two_threads_compiling_at_once_do_not_interfere(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    start = os.getcwd()
    seen, solvers, errors, done = set(), [], [], threading.Event()

    def watch():
        while not done.is_set():
            seen.add(os.getcwd())

    def build():
        try:
            solvers.append(SqpSolver(problem()))
        except BaseException as error:  # reported below, in the test's thread
            errors.append(error)

    watcher = threading.Thread(target=watch)
    builders = [threading.Thread(target=build) for _ in range(2)]
    watcher.start()
    for thread in builders:
        thread.start()
    for thread in builders:
        thread.join()
    done.set()
    watcher.join()
    assert not errors
    assert seen == {start} and os.getcwd() == start
    reference = solve(SqpSolver(problem(), compile=False))
    for solver in solvers:
        assert solver.compiled
        np.testing.assert_allclose(solve(solver).controls_mps2, reference.controls_mps2, atol=1e-9)


def test_a_cache_folder_with_loose_permissions_is_closed_and_emptied(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folder = tmp_path / "driverloop" / "jit"
    folder.mkdir(parents=True)
    folder.chmod(0o777)
    (folder / "planted.so").write_text("not ours")
    assert jit_folder() == folder
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert list(folder.iterdir()) == []


def test_a_cache_folder_of_another_user_or_a_symlink_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    (tmp_path / "elsewhere").mkdir(mode=0o700)
    (tmp_path / "driverloop").mkdir(mode=0o700)
    (tmp_path / "driverloop" / "jit").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(PermissionError, match="not a directory"):
        jit_folder()
    (tmp_path / "driverloop" / "jit").unlink()
    uid = os.getuid()
    monkeypatch.setattr(os, "getuid", lambda: uid + 1)
    with pytest.raises(PermissionError, match="belongs to user id"):
        jit_folder()


def test_a_failing_compiler_leaves_the_solver_uncompiled_and_no_files(tmp_path, monkeypatch):
    import assist.solvers

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(assist.solvers, "c_compiler", lambda: str(tmp_path / "no-such-cc"))
    solver = SqpSolver(problem(), compile=True)
    assert not solver.compiled
    assert list((tmp_path / "driverloop" / "jit").iterdir()) == []
    np.testing.assert_allclose(solve(solver).controls_mps2, solve(SqpSolver(problem(), compile=False)).controls_mps2)
