"""Solvers for :class:`assist.mpc_problem.MpcProblem`.

* :class:`IpoptSolver` is the reference: IPOPT on the expanded NLP.
* :class:`SqpSolver` is the fast path: CasADi's ``sqpmethod`` with the exact Hessian
  (eigenvalue-clipped to be convex), the dense QP solver ``daqp``, and a monotone line
  search long enough to cross the smoothed zeta kink (CasADi's default of 3 backtracks
  makes it cycle there). Its derivatives are built per scenario and summed
  (:meth:`MpcProblem.derivatives`), 2-3 times cheaper than CasADi's own of the summed
  cost. Large scenario capacities use the mapped NLP and derivatives, compiled to C
  (when a C compiler is available) into a private per-user cache folder that processes
  share (:func:`compiled_library`). Optionally it continues in the zeta
  smoothing width: the kink makes the problem multi-modal (each control either coasts
  at the kink or drives), and a smooth problem solved first leads to a better basin
  than the warm start's.

Both report the solver status, iterations and wall time.
"""

import hashlib
import os
import shutil
import stat
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import platformdirs

from assist.buffered import BufferedFunction
from assist.mpc_problem import MpcProblem

SOLVER_NAMES = ("sqp", "ipopt")
COMPILE_FROM_CAPACITY = 8
"""Capacities from this size up are compiled (when a C compiler is found)."""
WARM_START_OPTIONS = {"ipopt.mu_init": 1e-4, "ipopt.warm_start_bound_push": 1e-8,
                      "ipopt.warm_start_mult_bound_push": 1e-8}
"""IPOPT's warm-start settings for a start that is a primal point only (the rescue's)."""


@dataclass(frozen=True, eq=False)
class SolveResult:
    """Outcome of one solve: the advised sequence u and how it was found."""

    controls_mps2: np.ndarray
    objective: float
    success: bool
    iterations: int
    """Solver iterations, or -1 where the solver does not report them."""
    status: str
    solve_ms: float
    speeds_mps: np.ndarray | None = None
    """Every scenario's planned speeds after each step, shape (capacity, M), from the optimiser's model."""
    bound_multipliers: np.ndarray | None = None
    """The multipliers of the control bounds at the answer (CasADi's ``lam_x``), shape (M,)."""
    limit_multipliers: np.ndarray | None = None
    """The multipliers of the speed limits at the answer (CasADi's ``lam_g``), shape (capacity, M)."""


class IpoptSolver:
    """IPOPT on the expanded NLP (the reference optimum).

    Parameters
    ----------
    problem : MpcProblem
    tol : float
        IPOPT's convergence tolerance.
    warm_start : bool
        Use IPOPT's warm-start settings (:data:`WARM_START_OPTIONS`: a small initial
        barrier parameter, starts pushed little from the bounds) instead of only taking
        the start as a guess.
    warm_start_options : dict, optional
        IPOPT options that replace :data:`WARM_START_OPTIONS` when ``warm_start`` is set.
    max_iter : int
        IPOPT's iteration limit.
    """

    name = "ipopt"

    def __init__(self, problem: MpcProblem, tol: float = 1e-8, warm_start: bool = False, max_iter: int = 300,
                 warm_start_options: dict | None = None):
        self.problem = problem
        options = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0, "ipopt.tol": tol,
                   "ipopt.max_iter": max_iter, "error_on_fail": False}
        if warm_start:
            options.update({"ipopt.warm_start_init_point": "yes",
                            **(WARM_START_OPTIONS if warm_start_options is None else warm_start_options)})
        self._solver = ca.nlpsol("mpc_ipopt", "ipopt", problem.nlp(), options)

    def solve(self, params: np.ndarray, lower: np.ndarray, upper: np.ndarray, start: np.ndarray,
              speed_limits: np.ndarray | None = None, bound_multipliers: np.ndarray | None = None,
              limit_multipliers: np.ndarray | None = None) -> SolveResult:
        """Solve from ``start`` and, if given, the multipliers of a previous answer.

        ``bound_multipliers`` (M,) and ``limit_multipliers`` (capacity, M) are CasADi's
        ``lam_x0`` and ``lam_g0``; IPOPT uses them only with its warm-start settings.
        """
        t0 = time.perf_counter()
        duals = {}
        if bound_multipliers is not None:
            duals["lam_x0"] = np.asarray(bound_multipliers, dtype=float)
        if limit_multipliers is not None:
            duals["lam_g0"] = np.asarray(limit_multipliers, dtype=float).ravel()
        out = self._solver(x0=np.clip(start, lower, upper), p=params, lbx=lower, ubx=upper,
                           lbg=-np.inf, ubg=self.problem.speed_limits() if speed_limits is None else speed_limits,
                           **duals)
        stats = self._solver.stats()
        status = stats.get("return_status", "unknown")
        ok = bool(stats.get("success")) or status == "Solved_To_Acceptable_Level"
        shape = (self.problem.capacity, self.problem.horizon)
        return SolveResult(np.asarray(out["x"]).ravel(), float(out["f"]), ok, int(stats.get("iter_count", 0)),
                           status, (time.perf_counter() - t0) * 1e3, np.asarray(out["g"]).reshape(shape),
                           np.asarray(out["lam_x"]).ravel(), np.asarray(out["lam_g"]).reshape(shape))


class SqpSolver:
    """CasADi ``sqpmethod`` with ``daqp``, tuned for this problem.

    Parameters
    ----------
    problem : MpcProblem
    continuation : tuple of float
        Wider zeta widths (m/s^2) solved first, each warm-starting the next; the last
        solve uses the problem's own width. Empty: a single solve.
    compile : bool or None
        Compile the mapped NLP to C; ``None`` decides by capacity and compiler.
    tol : float
        Dual infeasibility at which it stops.
    kkt_tol : float
        Largest stationarity residual accepted as converged (see :meth:`_converged`).
    """

    name = "sqp"

    def __init__(self, problem: MpcProblem, continuation: tuple[float, ...] = (), compile: bool | None = None,
                 tol: float = 1e-6, max_iter: int = 60, kkt_tol: float = 1e-4):
        self.problem, self.continuation, self.kkt_tol = problem, continuation, kkt_tol
        nlp = problem.nlp()
        if compile is None:
            compile = problem.capacity >= COMPILE_FROM_CAPACITY and c_compiler() is not None
        options = {"qpsol": "daqp", "qpsol_options": {"error_on_fail": False},
                   "hessian_approximation": "exact", "convexify_strategy": "eigen-clip", "convexify_margin": 1e-8,
                   "max_iter": max_iter, "max_iter_ls": 25, "merit_memory": 1, "tol_du": tol, "tol_pr": 1e-8,
                   "min_step_size": 1e-14, "print_header": False, "print_iteration": False, "print_status": False,
                   "print_time": False, "error_on_fail": False}
        self.compiled = False
        if compile:
            try:
                derivatives, compiled_nlp = compiled_problem(problem)
                self._solver = ca.nlpsol("mpc_sqp", "sqpmethod", compiled_nlp, {**options, **derivatives})
                self.compiled = True
            except RuntimeError:  # no working compiler after all: evaluate in CasADi's virtual machine
                compile = False
        if not compile:
            derivatives = problem.derivatives()
            self._solver = ca.nlpsol("mpc_sqp", "sqpmethod", nlp, {**options, **derivatives})
        self._call = BufferedFunction(self._solver)
        self._call.inputs["lbg"][:] = -np.inf
        x, p = ca.MX.sym("x", problem.horizon), ca.MX.sym("p", problem.n_params)
        _, grad, _, jac = derivatives["jac_fg"](x, p)
        self._gradients = BufferedFunction(ca.Function("mpc_gradients", [x, p], [grad, ca.densify(jac)],
                                                       ["x", "p"], ["grad", "jac"]))

    def solve(self, params: np.ndarray, lower: np.ndarray, upper: np.ndarray, start: np.ndarray,
              speed_limits: np.ndarray | None = None) -> SolveResult:
        t0 = time.perf_counter()
        limits = self.problem.speed_limits() if speed_limits is None else speed_limits
        u = np.clip(np.asarray(start, dtype=float), lower, upper)
        target = params[MpcProblem.SIGMA]
        call = self._call
        call.inputs["lam_x0"][:] = call.inputs["lam_g0"][:] = 0.0
        for sigma in [s for s in self.continuation if s > target] + [target]:
            staged = params.copy()
            staged[MpcProblem.SIGMA] = sigma
            out = call(x0=u, p=staged, lbx=lower, ubx=upper, ubg=limits)
            u = np.clip(out["x"], lower, upper)
        ok, status = self._converged(out, params, lower, upper, limits)
        shape = (self.problem.capacity, self.problem.horizon)
        return SolveResult(u.copy(), float(out["f"][0]), ok, -1, status, (time.perf_counter() - t0) * 1e3,
                           out["g"].reshape(shape).copy(), out["lam_x"].copy(), out["lam_g"].reshape(shape).copy())

    def _converged(self, out, params, lower, upper, limits) -> tuple[bool, str]:
        """Whether the answer is a KKT point, judged from the answer alone.

        CasADi's sqpmethod status is unreliable here: its ``stats()`` raises for some
        outcomes and otherwise may report a status left over from an earlier solve, which
        made results depend on what a process had solved before. So feasibility and
        stationarity, ``grad f + J' lam_g + lam_x = 0``, are checked directly. Controls
        fixed by equal bounds are set by clipping, so only the free ones are checked
        against their bounds.
        """
        x, lam_g, lam_x = out["x"], out["lam_g"], out["lam_x"]
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(lam_g)) and np.all(np.isfinite(lam_x))):
            return False, "not finite"
        free = lower < upper
        if np.any(x[free] < lower[free] - 1e-8) or np.any(x[free] > upper[free] + 1e-8):
            return False, "outside the bounds"
        if np.any(out["g"].ravel() > limits + 1e-4):
            return False, "speed limit violated"
        gradients = self._gradients(x=x, p=params)
        jac = gradients["jac"].reshape(self.problem.capacity * self.problem.horizon, -1, order="F")
        residual = np.abs(gradients["grad"] + jac.T @ lam_g + lam_x).max()
        if residual > self.kkt_tol:
            return False, f"not stationary ({residual:.1e})"
        return True, "converged"


def c_compiler() -> str | None:
    """A C compiler for the compiled problems, if one is on the PATH."""
    return shutil.which("gcc") or shutil.which("cc")


def compiled_problem(problem: MpcProblem) -> tuple[dict, dict]:
    """The mapped NLP and its derivatives, evaluated by compiled C code.

    The NLP ``(x, p) -> (f, g)``, its reverse derivative (``adj1_mpc_nlp``, which CasADi
    finds by name and uses for the gradients sqpmethod derives itself) and the
    derivatives of :meth:`MpcProblem.derivatives` go into one C library in the private
    :func:`jit_folder` (see :func:`compiled_library`), without changing the working
    directory. (CasADi's own ``jit`` of an ``nlpsol`` writes its C source to the working
    directory whatever its ``directory`` option says, so it is not used.)

    Returns
    -------
    (derivatives, nlp)
        ``{"jac_fg", "hess_lag"}`` for sqpmethod's options, and the NLP ``{x, p, f, g}``
        whose f and g call the library.

    Raises
    ------
    RuntimeError
        If there is no working C compiler.
    """
    nlp = problem.nlp(mapped=True)
    function = ca.Function("mpc_nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
    derivatives = problem.derivatives(mapped=True)
    library = ca.Importer(str(compiled_library([function, function.reverse(1), *derivatives.values()])), "dll")
    x, p = ca.MX.sym("x", problem.horizon), ca.MX.sym("p", problem.n_params)
    f, g = ca.external("mpc_nlp", library)(x, p)
    return ({key: ca.external(value.name(), library) for key, value in derivatives.items()},
            {"x": x, "p": p, "f": f, "g": g})


COMPILER_FLAGS = ("-O1", "-fPIC", "-shared")


def compiled_library(functions: list) -> Path:
    """A shared library of ``functions``' C code, compiled once and kept in :func:`jit_folder`.

    The library is named by a hash of the generated C source, the compiler, its flags and
    CasADi's version, so every process (each Dask or pool worker) that needs the same
    code loads the one compiled before instead of compiling it again. It is compiled to
    a temporary name and renamed into place, so a reader never sees a partial library and
    builds in threads or processes at once do not interfere. Only a regular file of this
    user's that nobody else can write is loaded.

    Raises
    ------
    RuntimeError
        If there is no C compiler or it fails.
    """
    compiler = c_compiler()
    if compiler is None:
        raise RuntimeError("no C compiler (gcc or cc) on the PATH")
    generator = ca.CodeGenerator("driverloop_mpc", {"with_header": False})
    for function in functions:
        generator.add(function)
    source = generator.dump()
    key = "\n".join([source, compiler, " ".join(COMPILER_FLAGS), ca.__version__])
    folder = jit_folder()
    library = folder / f"mpc_{hashlib.sha256(key.encode()).hexdigest()[:40]}.so"
    if not library.exists():
        handle, c_file = tempfile.mkstemp(prefix=f"{library.stem}-", suffix=".c", dir=folder)
        built = Path(c_file).with_suffix(".so")
        try:
            with os.fdopen(handle, "w") as stream:
                stream.write(source)
            try:
                subprocess.run([compiler, *COMPILER_FLAGS, c_file, "-o", str(built)], check=True,
                               capture_output=True, text=True)
            except (OSError, subprocess.CalledProcessError) as error:
                details = getattr(error, "stderr", "") or str(error)
                raise RuntimeError(f"{compiler} failed on the generated C code: {details.strip()[:500]}") from error
            os.replace(built, library)
        finally:
            Path(c_file).unlink(missing_ok=True)
            built.unlink(missing_ok=True)
    info = os.lstat(library)
    if not stat.S_ISREG(info.st_mode) or (hasattr(os, "getuid") and info.st_uid != os.getuid()) \
            or stat.S_IMODE(info.st_mode) & 0o022:
        raise PermissionError(f"{library} is not a regular file of yours that only you can write: remove it")
    return library


def jit_folder() -> Path:
    """The private per-user folder the JIT compiles into and loads code from, created 0700.

    It is ``driverloop/jit`` under ``$XDG_CACHE_HOME`` when that is set to an absolute path,
    otherwise under :func:`platformdirs.user_cache_dir` (``~/.cache`` on Linux); both
    ``driverloop`` and ``jit`` are created 0700. Compiled code is loaded from it, so nobody
    else may be able to write to either:

    * a folder that exists but is not a real directory (a symlink or a file), or that
      belongs to another user, is refused with a :class:`PermissionError` naming it;
    * a folder of this user's with looser permissions than 0700 is repaired: it is set to
      0700, and the ``jit`` folder is emptied, since files others could have put there
      while it was open are not to be trusted.

    Returns
    -------
    Path
    """
    base = os.environ.get("XDG_CACHE_HOME", "")
    root = _private_folder(Path(base if os.path.isabs(base) else platformdirs.user_cache_dir()) / "driverloop")
    return _private_folder(root / "jit", empty_if_repaired=True)


def _private_folder(folder: Path, empty_if_repaired: bool = False) -> Path:
    """``folder``, created 0700, or checked to be a real directory of this user's that only they can open."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    try:
        folder.mkdir(mode=0o700)
        os.chmod(folder, 0o700)  # exactly 0700, whatever the umask
    except FileExistsError:
        pass
    info = os.lstat(folder)
    if not stat.S_ISDIR(info.st_mode):
        raise PermissionError(f"{folder} is not a directory (a symlink or a file): remove it")
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        raise PermissionError(f"{folder} belongs to user id {info.st_uid}, not to you: "
                              "remove it, or set XDG_CACHE_HOME to a folder of your own")
    if stat.S_IMODE(info.st_mode) & 0o077:
        os.chmod(folder, 0o700)
        if empty_if_repaired:
            for entry in folder.iterdir():
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
    return folder


def make_solver(name: str, problem: MpcProblem, **options):
    """A solver by name: ``sqp`` (the fast path) or ``ipopt`` (the reference)."""
    if name == "sqp":
        return SqpSolver(problem, **options)
    if name == "ipopt":
        return IpoptSolver(problem, **options)
    raise ValueError(f"unknown solver {name!r}")
