"""Bad inputs against the command line: the share that gets exit 2, one named line, no traceback.

Run: python bad_inputs/run.py [--only CLASS[,CLASS]] [--jobs 2] [--timeout 30] [--json] [--save FILE]
                               [--failed FILE] [--list]

Builds a corpus of bad inputs (over 400) for every command, across the classes of bad
input of issue 11 (sizes that never finish, values that make no sense, output places
that cannot be written, deeply nested JSON, protocols checked whole, participant ids,
names that become paths, malformed TOML, malformed tables for ``fit``, flags out of
range, reruns into recorded results, and argparse's own flag syntax), then issue 12's
``analysis``, issue 20's ``holds`` (reproductions of bad recordings, sessions and
recoveries that must stay refused with nothing changed) and issue 18's ``cohort`` (kinds,
counts, numbering, and roots a cohort must not mix into). Each case runs
``driverloop`` as a subprocess in a fresh temporary folder (cwd ``<root>/a/b/c/work``,
``TMPDIR=<root>/tmp``) with ``SDL_VIDEODRIVER=dummy SDL_AUDIODRIVER=dummy
MPLBACKEND=Agg``, a timeout, and a cap on its address space, and passes when

* it exits with status 2 (a timeout is "never finishes");
* stderr is exactly one non-empty line, and no ``Traceback`` is on stdout or stderr;
* nothing under ``<root>`` was created, changed or removed (no stray folders, no temp
  files, no run marked running; recorded results it was pointed at are unchanged);
* no process of its process group is left running;
* the line names what the case says it must (the flag, key or file); a case that only
  fails this is reported as its own kind of failure, "does not name".

Signals are not in the corpus (tests of the signal handling cover them). Prints the
share per class and overall, then every failing case with its argv and what went wrong.
Fixture runs (a recorded simulate, reproduce and sweep, 5 s GLOSA episodes) are built
first, once, for the cases that rerun into them.
"""

import argparse
import hashlib
import json
import os
import resource
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import analysis
import cohort
import edges
import files
import flags
import holds
import places
import questionnaires
import reruns
import values
from kit import FOLDER, ROOT, Case, grid


def corpus() -> list[Case]:
    """Every bad input, class by class in issue 11's order, then issue 12's ``analysis``,
    issue 20's ``holds``, issue 18's ``cohort``, issue 31's edges and issue 32's ``questionnaires``.

    Returns
    -------
    list of Case
        The cases of ``sizes``, ``nonsense``, ``output``, ``json``, ``protocol``,
        ``participant``, ``names``, ``toml``, ``tables``, ``flags``, ``resume``,
        ``flag-syntax``, ``analysis``, ``holds``, ``cohort``, ``short-block``, ``scheduler``,
        ``cohort-record``, ``cohort-places``, ``protocol-bounds``, ``step-flags`` and ``questionnaires``,
        in that order.
    """
    return (values.sizes() + values.nonsense() + places.output() + files.json_profiles() + files.protocols()
            + places.participants() + places.names() + files.tomls() + files.tables() + flags.flags()
            + reruns.reruns() + flags.flag_syntax() + analysis.analysis()
            + holds.holds() + cohort.cohort() + edges.edges() + questionnaires.questionnaires())


FIXTURES = {
    "simulate": [("simulate", "--controller", "glosa", "--duration", "5", "--out", "S")],
    "reproduce": [("reproduce", "--runs", "1", "--scenarios", "1", "--controllers", "glosa", "--duration", "5",
                   "--workers", "1", "--out", "R")],
    "sweep": [("sweep", "grid.toml", "--workers", "1", "--out", "W")],
    **cohort.FIXTURES,
    **questionnaires.FIXTURES,
}


def environment(tmp: Path) -> dict:
    env = dict(os.environ)
    env.update(SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy", MPLBACKEND="Agg", TMPDIR=str(tmp),
               PYTHONUNBUFFERED="1")
    env.pop("DRIVERLOOP_DEBUG", None)
    return env


def command() -> list[str]:
    binary = ROOT / ".venv" / "bin" / "driverloop"
    return [str(binary)] if binary.exists() else [sys.executable, "-m", "study.cli"]


def limit_memory(gigabytes: float) -> Callable:
    def apply() -> None:
        size = int(gigabytes * 2 ** 30)
        resource.setrlimit(resource.RLIMIT_AS, (size, size))
    return apply


def build_fixtures(names_: set[str], folder: Path, memory_gb: float) -> dict[str, Path | str]:
    """Record each fixture once; a fixture that cannot be built is reported by its message."""
    built: dict[str, Path | str] = {}
    for name in sorted(names_):
        target = folder / name
        target.mkdir(parents=True)
        (target / "grid.toml").write_text(grid())
        tmp = folder / f"{name}-tmp"
        tmp.mkdir()
        for argv in FIXTURES[name]:
            argv = [a.replace("{bench}", str(ROOT / "bench")).replace("{data}", str(ROOT / "data")) for a in argv]
            done = subprocess.run([*command(), *argv], cwd=target, env=environment(tmp), capture_output=True,
                                  text=True, timeout=600, preexec_fn=limit_memory(memory_gb))
            if done.returncode != 0:
                built[name] = f"fixture '{name}' failed: exit {done.returncode}: {done.stderr.strip()[-200:]}"
                break
        else:
            if name != "sweep":
                (target / "grid.toml").unlink()
            built[name] = target
    return built


def write_files(cwd: Path, files: dict) -> None:
    for relative, content in files.items():
        path = cwd / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        if content is FOLDER:
            path.mkdir(exist_ok=True)
        elif callable(content):
            content(path)
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")


def snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under ``root``: kind, and for files size and content hash."""
    entries = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(folder) / name
            relative = str(path.relative_to(root))
            if path.is_symlink():
                entries[relative] = ("link", os.readlink(path))
            elif path.is_dir():
                entries[relative] = ("dir",)
            elif not path.is_file():  # a pipe or a device: reading it would never end
                entries[relative] = ("special",)
            else:
                stat = path.stat()
                small = stat.st_size < 64 * 2 ** 20
                digest = hashlib.sha1(path.read_bytes()).hexdigest() if small else stat.st_mtime_ns
                entries[relative] = ("file", stat.st_size, digest)
    return entries


def differences(before: dict, after: dict) -> list[str]:
    out = [f"+{p}" for p in sorted(after.keys() - before.keys())]
    out += [f"-{p}" for p in sorted(before.keys() - after.keys())]
    out += [f"~{p}" for p in sorted(before.keys() & after.keys()) if before[p] != after[p]]
    return out


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except (ProcessLookupError, PermissionError):
        return False


def named(line: str, names_: tuple) -> list[str]:
    """The names the line fails to mention (each item a name, or a tuple of alternatives)."""
    missing = []
    for item in names_:
        options = item if isinstance(item, tuple) else (item,)
        if not any(option in line for option in options):
            missing.append(" or ".join(repr(o) for o in options))
    return missing


@dataclass
class Outcome:
    case: Case
    passed: bool
    problems: list
    exit_status: int | None
    first_line: str
    seconds: float

    @property
    def kind(self) -> str:
        return self.problems[0].split(":")[0] if self.problems else "passed"


def run_case(case: Case, fixtures: dict, timeout_s: float, memory_gb: float) -> Outcome:
    started = time.perf_counter()
    root = Path(tempfile.mkdtemp(prefix="driverloop-bad-input-"))
    try:
        cwd = root / "a" / "b" / "c" / "work"
        cwd.mkdir(parents=True)
        tmp = root / "tmp"
        tmp.mkdir()
        if case.fixture is not None:
            source = fixtures.get(case.fixture)
            if not isinstance(source, Path):
                return Outcome(case, False, [f"fixture: {source}"], None, "", 0.0)
            shutil.copytree(source, cwd, dirs_exist_ok=True, symlinks=True)
        write_files(cwd, case.files)
        if case.mutate is not None:
            case.mutate(cwd)
        before = snapshot(root)
        argv = [a.replace("{cwd}", str(cwd)) for a in case.argv]
        process = subprocess.Popen([*command(), *argv], cwd=cwd, env=environment(tmp), stdin=subprocess.DEVNULL,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                                   preexec_fn=limit_memory(memory_gb))
        timed_out = False
        try:
            out, err = process.communicate(timeout=case.timeout_s or timeout_s)
        except subprocess.TimeoutExpired:
            timed_out = True
            os.killpg(process.pid, signal.SIGKILL)
            out, err = process.communicate()
        stray = False
        for _ in range(30):  # let children that are on their way out go
            if not group_alive(process.pid):
                break
            time.sleep(0.1)
        else:
            stray = True
            os.killpg(process.pid, signal.SIGKILL)
        out_text, err_text = out.decode(errors="replace"), err.decode(errors="replace")
        lines = [line for line in err_text.splitlines() if line.strip()]
        first = next((line for line in lines if "error" in line), lines[0] if lines else "")
        problems = []
        if timed_out:
            problems.append(f"never finishes: killed after {case.timeout_s or timeout_s:g} s")
        elif process.returncode != 2:
            problems.append(f"exit {process.returncode}")
        if "Traceback" in out_text or "Traceback" in err_text:
            problems.append("traceback")
        if len(lines) != 1 and not timed_out:
            problems.append(f"stderr has {len(lines)} lines")
        changed = differences(before, snapshot(root))
        if changed:
            problems.append(f"files: {len(changed)} left or changed ({', '.join(changed[:3])[:160]})")
        if stray:
            problems.append("processes: left running after exit")
        if not problems:
            missing = named(" ".join(lines), case.names)
            if missing:
                problems.append(f"does not name: {', '.join(missing)}")
        return Outcome(case, not problems, problems, None if timed_out else process.returncode, first,
                       time.perf_counter() - started)
    finally:
        shutil.rmtree(root, ignore_errors=True)


def shown(argv) -> str:
    text = shlex.join(str(a) for a in argv)
    return text if len(text) <= 160 else text[:150] + f"... ({len(text)} chars)"


def report(outcomes: list[Outcome], wall_s: float) -> None:
    by_class = defaultdict(list)
    for o in outcomes:
        by_class[o.case.kind].append(o)
    print(f"{'class':<14}{'cases':>7}{'passed':>8}{'share':>8}   failures by kind")
    for name, items in by_class.items():
        passed = sum(o.passed for o in items)
        kinds = Counter(o.kind for o in items if not o.passed)
        print(f"{name:<14}{len(items):>7}{passed:>8}{passed / len(items):>8.1%}   "
              + ", ".join(f"{kind} {n}" for kind, n in kinds.most_common()))
    passed = sum(o.passed for o in outcomes)
    print(f"{'all':<14}{len(outcomes):>7}{passed:>8}{passed / max(len(outcomes), 1):>8.1%}   "
          + ", ".join(f"{kind} {n}" for kind, n in Counter(o.kind for o in outcomes if not o.passed).most_common()))
    print(f"({wall_s:.0f} s wall)")
    failing = [o for o in outcomes if not o.passed]
    if failing:
        print("\nfailing cases:")
    for o in failing:
        print(f"- [{o.case.kind}] {o.case.what}\n    driverloop {shown(o.case.argv)}\n    "
              f"{'; '.join(o.problems)}\n    stderr: {o.first_line[:200]!r}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", default=[], metavar="CLASS",
                        help="run only these classes (repeat or comma-separate)")
    parser.add_argument("--jobs", type=int, default=2, help="cases run at once (default 2)")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds before a case 'never finishes'")
    parser.add_argument("--memory-gb", type=float, default=4.0, help="address-space cap of each case (default 4)")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--save", metavar="FILE", help="also write every case's result as JSON to FILE")
    parser.add_argument("--failed", metavar="FILE", help="run only the cases that failed in a --save FILE")
    parser.add_argument("--list", action="store_true", help="list the cases without running them")
    args = parser.parse_args()
    cases = corpus()
    classes = list(dict.fromkeys(c.kind for c in cases))
    only = {name.strip() for text in args.only for name in text.split(",") if name.strip()}
    unknown = only - set(classes)
    if unknown:
        parser.error(f"--only: unknown class {', '.join(sorted(unknown))}; classes: {', '.join(classes)}")
    if only:
        cases = [c for c in cases if c.kind in only]
    if args.failed:
        earlier = {(r["class"], r["what"]) for r in json.loads(Path(args.failed).read_text())["results"]
                   if not r["passed"]}
        cases = [c for c in cases if (c.kind, c.what) in earlier]
    if args.list:
        for c in cases:
            print(f"[{c.kind}] {c.what}: driverloop {shown(c.argv)}")
        print(f"{len(cases)} cases in {len(set(c.kind for c in cases))} classes")
        return 0
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="driverloop-bad-input-fixtures-") as folder:
        fixtures = build_fixtures({c.fixture for c in cases if c.fixture}, Path(folder), args.memory_gb)
        order = {id(c): i for i, c in enumerate(cases)}
        outcomes = []
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            futures = [pool.submit(run_case, c, fixtures, args.timeout, args.memory_gb) for c in cases]
            for done, future in enumerate(as_completed(futures), 1):
                outcomes.append(future.result())
                if sys.stderr.isatty():
                    print(f"\r{done}/{len(cases)} cases", end="", file=sys.stderr, flush=True)
        if sys.stderr.isatty():
            print(file=sys.stderr)
        outcomes.sort(key=lambda o: order[id(o.case)])
    wall = time.perf_counter() - started
    if args.json or args.save:
        by_class = defaultdict(lambda: [0, 0])
        for o in outcomes:
            by_class[o.case.kind][0] += 1
            by_class[o.case.kind][1] += o.passed
        passed = sum(o.passed for o in outcomes)
        document = json.dumps({
            "cases": len(outcomes), "passed": passed, "share": passed / max(len(outcomes), 1), "wall_s": wall,
            "classes": {k: {"cases": n, "passed": p, "share": p / n} for k, (n, p) in by_class.items()},
            "results": [{"class": o.case.kind, "what": o.case.what, "argv": list(o.case.argv), "passed": o.passed,
                         "kind": o.kind, "problems": o.problems, "exit_status": o.exit_status,
                         "stderr": o.first_line, "seconds": round(o.seconds, 1)} for o in outcomes]}, indent=2)
        if args.save:
            Path(args.save).write_text(document + "\n")
        if args.json:
            print(document)
    if not args.json:
        report(outcomes, wall)
    return 0


if __name__ == "__main__":
    sys.exit(main())
