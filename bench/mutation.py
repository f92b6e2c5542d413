"""The mutation score per module, measured by mutmut 3: what the tests catch, not their number.

    python bench/mutation.py [--group G ...] [--module PATH ...] [--changed-since REV]
                             [--max-children 1] [--budget-s S] [--fail-under PCT] [--fresh]

For each group (core, nodes, wire, security, report, batch) it lays the package out as it is
installed (common/ as etc_cosim/, plant/ observer/ controller/ inside it) in a work folder outside
the repository, runs `mutmut run` there on the group's modules with the group's fast tests, and
prints per module: killed / total, survivors, mutants no test reaches, timeouts, equivalents and the
score, then every surviving mutant (file:line, function, and the lines it changed).

Why the work folder: mutmut names a mutant after its file's path and only activates it in a module
of that name, so the sources must sit at etc_cosim/... (not common/...); and the processes the
tests start (`python -P -m etc_cosim ...`) must import the mutated copy too, which the folder's
conftest.py arranges through PYTHONPATH (the editable install's finder comes after sys.path).

A survivor whose lines are listed under "Equivalent mutants" in docs/testing.md (file, the lines
before and after, the reason) counts as equivalent, not as a survivor; an entry that matches no
mutant any more is reported as stale.

Results are cached in the work folder (a changed function is measured again, an unchanged one is
not); --fresh starts the group over. `--changed-since REV` limits the run to the modules changed
since REV (`git diff REV`), for CI. Exit 0 when the run completed (and the score is at least
--fail-under, if given), 1 when it did not, 2 on bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "testing.md"
# mutmut's console script, run by this interpreter (under `python -m mutmut` its fork server
# imports mutmut.__main__ a second time, which it warns about)
MUTMUT = [sys.executable, "-c", "import sys; from mutmut.__main__ import cli; sys.exit(cli())"]


@dataclass(frozen=True)
class Group:
    """Modules (files or folders, repo paths) and the pytest arguments that select their tests."""

    modules: tuple[str, ...]
    tests: tuple[str, ...]
    data: tuple[str, ...] = ()          # repo files and folders the tests read, copied beside them


# The fast tests that can see each group: its unit and property tests, plus the few integration
# tests that are the only ones to exercise a module (memory runs first: they run in the test's
# process). mutmut runs, for each mutant, only those of these that called the mutated function in
# the stats run, in the test's process or one it started.
IMPAIRED_MEMORY = tuple(f"tests/integration/test_impaired_run.py::{t}" for t in (
    "test_the_same_impaired_scenario_twice_gives_identical_traces",
    "test_a_different_seed_gives_a_different_run",
    "test_the_ledger_matches_an_independent_replay_of_the_impairments",
    "test_loss_and_delay_cost_tracking_but_the_run_completes"))

GROUPS: dict[str, Group] = {
    "core": Group(
        modules=("common/core", "plant/dynamics.py", "plant/disturbance.py", "plant/sensor.py",
                 "plant/actuator.py", "observer/fxo.py"),
        tests=("tests/unit/test_laws.py", "tests/unit/test_triggers.py",
               "tests/unit/test_trigger_params.py", "tests/unit/test_arm.py",
               "tests/unit/test_pinocchio_arm.py", "tests/unit/test_dynamics.py",
               "tests/unit/test_observer.py", "tests/unit/test_brake.py",
               "tests/unit/test_compare_figures.py", "tests/property/test_core_properties.py",
               "tests/property/test_trigger_properties.py"),
        data=("scenarios",),
    ),
    "nodes": Group(
        modules=("plant/node.py", "plant/trace.py", "observer/node.py", "controller/node.py",
                 "common/protocol.py"),
        tests=("tests/unit/test_trace.py", "tests/unit/test_sequence.py",
               "tests/unit/test_brake.py", "tests/property/test_schema.py",
               "tests/integration/test_reference_run.py",
               "tests/integration/test_outage.py::"
               "test_the_brake_holds_the_arm_within_0_05_rad_where_the_fault_found_it",
               "tests/integration/test_outage.py::"
               "test_the_brake_holds_the_arm_within_0_05_rad_for_30_s_and_the_run_converges_again",
               *IMPAIRED_MEMORY,
               "tests/integration/test_impaired_run.py::"
               "test_resend_after_costs_messages_and_buys_tracking_under_heavy_loss"),
        data=("scenarios",),
    ),
    "wire": Group(
        modules=("common/wire",),
        tests=("tests/unit/test_inbox.py", "tests/unit/test_impair.py",
               "tests/unit/test_sequence.py", "tests/property/test_schema.py",
               "tests/integration/test_hot_link.py",
               "tests/integration/test_fabric.py::"
               "test_a_role_announces_itself_only_once_its_publishers_reach_a_subscriber",
               *IMPAIRED_MEMORY,
               "tests/integration/test_zenoh_run.py::"
               "test_every_link_through_python_callbacks_gives_the_same_run"),
        data=("scenarios",),
    ),
    "security": Group(
        modules=("common/security",),
        tests=("tests/integration/test_security.py",),
        data=("scenarios",),
    ),
    "report": Group(
        modules=("common/outputs/report.py", "common/outputs/metrics.py",
                 "common/outputs/store.py"),
        tests=("tests/unit/test_report.py", "tests/unit/test_compare_figures.py",
               "tests/integration/test_reference_run.py", "tests/integration/test_sweep.py"),
        data=("scenarios",),
    ),
    "batch": Group(
        modules=("common/shell/batch.py", "common/shell/executor.py", "common/shell/sweep.py",
                 "common/shell/compare.py", "common/shell/montecarlo.py"),
        tests=("tests/unit/test_compare_figures.py", "tests/unit/test_scenarios.py",
               "tests/integration/test_batch.py", "tests/integration/test_sweep.py",
               "tests/integration/test_compare.py"),
        data=("scenarios",),
    ),
}

# mutmut's exit codes, as its stats module names them, folded into what this report counts.
STATUS = {1: "killed", 3: "killed", 37: "killed", -11: "killed", -9: "timeout",
          0: "survived", 2: "not checked", 33: "no tests", 5: "no tests", 34: "skipped",
          None: "not checked", 36: "timeout", 24: "timeout", -24: "timeout", 152: "timeout",
          255: "timeout"}

# The stage's conftest.py: the processes the tests start import the mutated copy, and a mutant's
# worker stopped for its time takes the processes it started with it.
STAGE_CONFTEST = '''\
"""Written by bench/mutation.py: the mutated etc_cosim for every process the tests start."""
import os
import signal

import pytest

import etc_cosim

HERE = os.path.dirname(os.path.abspath(__file__))
if not os.path.abspath(etc_cosim.__file__).startswith(HERE + os.sep):
    raise RuntimeError(f"etc_cosim comes from {etc_cosim.__file__}, not the mutated copy in {HERE}")
_paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != HERE]
os.environ["PYTHONPATH"] = os.pathsep.join([HERE, *_paths])


def _descendants(pid):
    kids = {}
    for d in os.listdir("/proc"):
        try:
            with open(f"/proc/{d}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        kids.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for k in kids.get(todo.pop(), []):
            out.append(k)
            todo.append(k)
    return out


def _stopped_for_time(signum, _frame):
    for pid in _descendants(os.getpid()):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


signal.signal(signal.SIGXCPU, _stopped_for_time)

# In the stats run, the processes a test starts write the mutated functions they call here
# (sitecustomize.py), and the test is credited with them before mutmut files the test's hits.
HITS = os.path.join(HERE, ".child-hits")
os.makedirs(HITS, exist_ok=True)
os.environ["ETC_COSIM_MUTATION_HITS"] = HITS


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_teardown(item, nextitem):
    if os.environ.get("MUTANT_UNDER_TEST") != "stats":
        return
    from mutmut.state import state
    for name in os.listdir(HITS):
        path = os.path.join(HITS, name)
        with open(path, encoding="utf-8") as f:
            state()._stats.update(f.read().split())
        os.unlink(path)
'''

# Imported first by every Python process whose PYTHONPATH holds the stage (the processes the
# tests start): in the stats run it reports each mutated function the process calls.
STAGE_SITECUSTOMIZE = '''\
"""Written by bench/mutation.py: a process a test started tells mutmut's stats run what it ran."""
import os

if os.environ.get("MUTANT_UNDER_TEST") == "stats" and os.environ.get("ETC_COSIM_MUTATION_HITS"):
    import mutmut.stats

    _seen = set()
    _file = os.path.join(os.environ["ETC_COSIM_MUTATION_HITS"], f"{os.getpid()}.hits")

    def _record(name, caller=None):
        if name not in _seen:
            _seen.add(name)
            with open(_file, "a", encoding="utf-8") as f:
                f.write(name + "\\n")

    mutmut.stats.record_trampoline_hit = _record
'''


class Refused(Exception):
    """Bad input: the message names the option and the value."""


# -- the staged package -------------------------------------------------------------------------

def package_dirs() -> dict[str, str]:
    """Repo folder -> folder in the installed layout, from pyproject's package-dir."""
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())
    mapping = meta["tool"]["setuptools"]["package-dir"]
    return {src: pkg.replace(".", "/") for pkg, src in mapping.items()}


def staged(path: str, dirs: dict[str, str]) -> str:
    """A repo path (common/wire/inbox.py) as it lies installed (etc_cosim/wire/inbox.py)."""
    best = max((d for d in dirs if path == d or path.startswith(d + "/")), key=len, default=None)
    if best is None:
        raise Refused(f"{path}: not inside the package ({', '.join(sorted(dirs))})")
    return dirs[best] + path[len(best):]


def source_files(dirs: dict[str, str]) -> dict[str, Path]:
    """Staged path -> repo file, for every tracked or new file of the package."""
    out: dict[str, Path] = {}
    for src in dirs:
        for f in sorted((REPO / src).rglob("*")):
            rel = f.relative_to(REPO).as_posix()
            if f.is_file() and "__pycache__" not in rel and not rel.endswith((".pyc", ".pyo")):
                out[staged(rel, dirs)] = f
    return out


def top_package(dirs: dict[str, str]) -> str:
    return next(pkg for pkg in dirs.values() if "/" not in pkg)


def sync(files: dict[str, Path], root: Path, owned: list[str]) -> None:
    """Make root/<rel> equal to files (rewriting only what differs, so mutmut's cache holds) and
    remove what else lies under the owned folders."""
    for rel, src in files.items():
        dst = root / rel
        data = src.read_bytes()
        if not dst.exists() or dst.read_bytes() != data:
            dst.parent.mkdir(parents=True, exist_ok=True)
            dst.write_bytes(data)
    keep = {root / rel for rel in files}
    for top in owned:
        for f in sorted((root / top).rglob("*"), reverse=True) if (root / top).exists() else []:
            if f.is_file() and f not in keep and "__pycache__" not in f.parts:
                f.unlink()


def tree(rel: str) -> dict[str, Path]:
    base = REPO / rel
    if base.is_file():
        return {rel: base}
    return {f.relative_to(REPO).as_posix(): f for f in base.rglob("*")
            if f.is_file() and "__pycache__" not in f.parts and ".hypothesis" not in f.parts}


def mutmut_config(group: Group, dirs: dict[str, str]) -> str:
    only = []
    for m in group.modules:
        s = staged(m, dirs)
        only.append(s if s.endswith(".py") else s + "/*")
    conf = {
        "source_paths": [top_package(dirs)],
        "only_mutate": only,
        "pytest_add_cli_args_test_selection": list(group.tests),
        # in mutmut's own process: its hooks see no test that ran in an xdist worker; every test
        # of the group's files, the slow ones too (a test moved under `slow` still kills)
        "pytest_add_cli_args": ["-n", "0", "-m", "not quarantine and not docker"],
        "also_copy": ["conftest.py", "sitecustomize.py", *group.data],
        # a mutant's tests get 15 times (their clean time + 5 s): the machine is shared, and the
        # clean time was measured under the same load
        "timeout_multiplier": 15.0,
        "timeout_constant": 5.0,
        "use_git_change_detection": False,
        # pytest and Zenoh's threads stay out of mutmut's own process: forked from it (its
        # default) the workers inherit the sessions the stats run opened, and it crashed (SIGSEGV)
        "process_isolation": "forkserver",
    }
    lines = ["", "[tool.mutmut]"] + [f"{k} = {json.dumps(v)}" for k, v in conf.items()]
    return "\n".join(lines) + "\n"


def stage(name: str, group: Group, work: Path, fresh: bool) -> Path:
    """The group's work folder, brought up to date with the repository."""
    root = work / name
    if fresh and root.exists():
        shutil.rmtree(root)
    root.mkdir(parents=True, exist_ok=True)
    dirs = package_dirs()
    files = source_files(dirs)
    files.update(tree("tests"))
    for d in group.data:
        files.update(tree(d))
    sync(files, root, [top_package(dirs), "tests", *group.data])
    pyproject = (REPO / "pyproject.toml").read_text() + mutmut_config(group, dirs)
    for rel, text in (("pyproject.toml", pyproject), ("conftest.py", STAGE_CONFTEST),
                      ("sitecustomize.py", STAGE_SITECUSTOMIZE)):
        if not (root / rel).exists() or (root / rel).read_text() != text:
            (root / rel).write_text(text)
    # mutmut's copy of the tests and data: files removed here must not linger there
    sync({rel: root / rel for rel in files if not rel.startswith(top_package(dirs) + "/")},
         root / "mutants", ["tests", *group.data])
    return root


# -- reading mutmut's results -------------------------------------------------------------------

@dataclass
class Mutant:
    key: str                 # mutmut's name, e.g. etc_cosim.wire.inbox.xǁInboxǁget__mutmut_3
    module: str              # repo path
    line: int
    status: str
    removed: list[str] = field(default_factory=list)
    added: list[str] = field(default_factory=list)
    reason: str | None = None   # set when an allow-list entry calls it equivalent

    @property
    def function(self) -> str:
        name = self.key.rsplit(".", 1)[1].split("__mutmut_")[0]
        return name[2:].replace("ǁ", ".")     # x_f for a function, xǁCǁm for a method


def module_patterns(staged_file: str) -> list[str]:
    mod = staged_file[:-3].replace("/", ".").removesuffix(".__init__")
    return [f"{mod}.x_*", f"{mod}.xǁ*"]


def read_results(root: Path, repo_of: dict[str, str], keep: set[str]) -> list[Mutant]:
    """Every mutant of the modules in keep (repo paths), with its diff for the ones not killed."""
    from mutmut.configuration import reset_config
    from mutmut.mutation.diff_apply import get_diff_for_mutant

    out: list[Mutant] = []
    cwd = os.getcwd()
    os.chdir(root)
    reset_config()
    try:
        for meta in sorted((root / "mutants").rglob("*.py.meta")):
            rel = meta.relative_to(root / "mutants").as_posix()[: -len(".meta")]
            module = repo_of.get(rel)
            if module is None or module not in keep:
                continue
            data = json.loads(meta.read_text())
            spans = data.get("source_span_by_key", {})
            for key, code in data["exit_code_by_key"].items():
                status = STATUS.get(code, "suspicious")
                m = Mutant(key, module, (spans.get(key) or [0])[0], status)
                if status in ("survived", "no tests", "suspicious"):
                    diff = get_diff_for_mutant(key, path=rel).splitlines()
                    m.removed = [d[1:].strip() for d in diff if d.startswith("-")
                                 and not d.startswith("---")]
                    m.added = [d[1:].strip() for d in diff if d.startswith("+")
                               and not d.startswith("+++")]
                out.append(m)
    finally:
        os.chdir(cwd)
        reset_config()
    return out


@dataclass
class Equivalent:
    file: str
    removed: str
    added: str
    reason: str
    function: str | None = None
    used: int = 0


def norm(text: str) -> str:
    return "\n".join(" ".join(line.split()) for line in text.strip().splitlines())


def allow_list(doc: Path = DOC) -> list[Equivalent]:
    """The toml block under the heading "Equivalent mutants" in docs/testing.md."""
    if not doc.exists():
        return []
    text = doc.read_text()
    part = re.search(r"^#+ Equivalent mutants[^\n]*\n(.*?)(?=^#+ |\Z)", text, re.M | re.S)
    block = re.search(r"^```toml\n(.*?)^```", part.group(1), re.M | re.S) if part else None
    if block is None:
        return []
    entries = tomllib.loads(block.group(1)).get("equivalent", [])
    return [Equivalent(e["file"], e["removed"], e["added"], e["reason"], e.get("function"))
            for e in entries]


def mark_equivalents(mutants: list[Mutant], entries: list[Equivalent]) -> None:
    for m in mutants:
        if m.status != "survived":
            continue
        for e in entries:
            if (e.file == m.module and norm(e.removed) == norm("\n".join(m.removed))
                    and norm(e.added) == norm("\n".join(m.added))
                    and (e.function is None or e.function == m.function)):
                m.status, m.reason = "equivalent", e.reason
                e.used += 1
                break


# -- the report ---------------------------------------------------------------------------------

COLUMNS = ("killed", "total", "survived", "no tests", "timeout", "equivalent", "not checked")


def score(c: Counter) -> float | None:
    """Caught (killed or timed out) over the mutants that are not equivalent and were checked."""
    judged = c["total"] - c["equivalent"] - c["not checked"] - c["skipped"]
    return None if judged <= 0 else 100.0 * (c["killed"] + c["timeout"]) / judged


def counts(mutants: list[Mutant]) -> Counter:
    c = Counter(m.status for m in mutants)
    c["total"] = len(mutants)
    c["survived"] += c.pop("suspicious", 0)
    return c


def table(rows: list[tuple[str, Counter]]) -> str:
    width = max([len(r[0]) for r in rows] + [6])
    head = f"{'module':<{width}}  " + "  ".join(f"{h:>8}" for h in COLUMNS) + "     score"
    lines = [head, "-" * len(head)]
    for name, c in rows:
        s = score(c)
        lines.append(f"{name:<{width}}  " + "  ".join(f"{c[h]:>8}" for h in COLUMNS)
                     + (f"  {s:7.1f} %" if s is not None else "        -"))
    return "\n".join(lines)


def survivors(mutants: list[Mutant]) -> str:
    out = []
    for m in sorted(mutants, key=lambda m: (m.module, m.line, m.key)):
        if m.status in ("survived", "no tests", "suspicious"):
            tag = "" if m.status == "survived" else f" [{m.status}]"
            out.append(f"{m.module}:{m.line}  {m.function}{tag}  ({m.key.rsplit('.', 1)[1]})")
            out += [f"    - {line}" for line in m.removed] + [f"    + {line}" for line in m.added]
    return "\n".join(out)


# -- running ------------------------------------------------------------------------------------

def changed_since(rev: str) -> set[str]:
    res = subprocess.run(["git", "diff", "--name-only", rev, "--"], cwd=REPO,
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise Refused(f"--changed-since {rev}: not a git revision here ({res.stderr.strip()})")
    new = subprocess.run(["git", "ls-files", "--others", "--exclude-standard"], cwd=REPO,
                         capture_output=True, text=True, check=True).stdout
    return set(res.stdout.split()) | set(new.split())


def group_files(group: Group, dirs: dict[str, str]) -> dict[str, str]:
    """Staged path -> repo path for every .py file of the group's modules."""
    out = {}
    for m in group.modules:
        base = REPO / m
        if not base.exists():
            raise Refused(f"group module {m}: no such file or folder")
        for f in [base] if base.is_file() else sorted(base.rglob("*.py")):
            rel = f.relative_to(REPO).as_posix()
            if "__pycache__" not in rel:
                out[staged(rel, dirs)] = rel
    return out


def run_mutmut(root: Path, patterns: list[str], max_children: int, deadline: float | None,
               verbose: bool) -> tuple[int, float]:
    """mutmut run in the stage, its output in mutmut.log there: (exit code, wall s), the code -1
    when the budget stopped it."""
    env = dict(os.environ)
    env.pop("MUTANT_UNDER_TEST", None)
    env.pop("PYTHONPATH", None)
    log = open(root / "mutmut.log", "w")     # noqa: SIM115 - closed below, after the process
    cmd = [*MUTMUT, "run", "--max-children", str(max_children), *patterns]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=None if verbose else log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        while proc.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                os.killpg(proc.pid, signal.SIGINT)     # mutmut stops and keeps what it measured
                try:
                    proc.wait(60)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
                return -1, time.monotonic() - t0
            time.sleep(0.5)
    except KeyboardInterrupt:   # Ctrl-C, or SIGTERM (CI's timeout): mutmut's whole group goes too
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        raise
    finally:
        log.close()
        leftovers(root)
    return proc.returncode, time.monotonic() - t0


def leftovers(root: Path) -> list[int]:
    """Kill what this run left behind: every process working in the stage (a worker whose mutmut
    died, the router its test had started). Returns their pids."""
    killed = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == os.getpid():
            continue
        try:
            cwd = Path(os.readlink(f"/proc/{d}/cwd"))
        except OSError:
            continue
        if cwd == root or root in cwd.parents:
            with contextlib.suppress(OSError):
                os.kill(int(d), signal.SIGKILL)
                killed.append(int(d))
    if killed:
        print(f"   killed {len(killed)} process(es) left in {root}: {killed}")
    return killed


GENERATE = """
import os
from mutmut.__main__ import create_mutants
from mutmut.configuration import get_mutants_dir
from mutmut.utils.file_utils import copy_also_copy_files, copy_src_dir, setup_source_paths
os.makedirs(get_mutants_dir(), exist_ok=True)
copy_src_dir(); copy_also_copy_files(); setup_source_paths(); create_mutants(1)
"""


def generate(root: Path) -> None:
    """Write the group's mutants (what `mutmut run` does first), running no test."""
    res = subprocess.run([sys.executable, "-c", GENERATE], cwd=root, capture_output=True,
                         text=True)
    if res.returncode != 0:
        raise RuntimeError(f"mutant generation failed in {root}:\n{res.stderr[-2000:]}")


def checked(root: Path) -> int:
    """How many of the stage's mutants have a verdict."""
    n = 0
    for meta in (root / "mutants").rglob("*.py.meta"):
        codes = json.loads(meta.read_text())["exit_code_by_key"].values()
        n += sum(c is not None and c != 2 for c in codes)
    return n


def default_work() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "etc-cosim-mutation" / hashlib.sha1(str(REPO).encode()).hexdigest()[:10]


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--group", action="append", choices=sorted(GROUPS),
                    help="a group to measure (repeatable; default: all)")
    ap.add_argument("--module", action="append", default=[],
                    help="only this module (repo path, file or folder) of the chosen groups;"
                    " repeatable")
    ap.add_argument("--changed-since", metavar="REV",
                    help="only the modules changed since this git revision")
    ap.add_argument("--max-children", type=int, default=1, help="mutmut's workers (default 1)")
    ap.add_argument("--budget-s", type=float, help="stop starting new mutants after this long")
    ap.add_argument("--fail-under", type=float, metavar="PCT",
                    help="exit 1 when a group's score is below PCT")
    ap.add_argument("--work", type=Path, default=default_work(),
                    help="work folder (default: %(default)s)")
    ap.add_argument("--fresh", action="store_true", help="forget the cached results first")
    ap.add_argument("--report-only", action="store_true",
                    help="print the cached results, run nothing")
    ap.add_argument("--count-only", action="store_true",
                    help="write the mutants and count them, run no test")
    ap.add_argument("--verbose", action="store_true", help="show mutmut's own output")
    args = ap.parse_args(argv)
    if args.max_children < 1:
        ap.error(f"--max-children: must be at least 1, got {args.max_children}")
    if args.budget_s is not None and args.budget_s <= 0:
        ap.error(f"--budget-s: must be positive, got {args.budget_s:g}")
    return args


def _terminated(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    signal.signal(signal.SIGTERM, _terminated)   # stop as on Ctrl-C: nothing left running
    try:
        return measure(args)
    except Refused as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stopped: the mutants measured so far are cached", file=sys.stderr)
        return 130


def measure(args: argparse.Namespace) -> int:
    dirs = package_dirs()
    names = args.group or list(GROUPS)
    changed = changed_since(args.changed_since) if args.changed_since else None
    entries = allow_list()
    deadline = time.monotonic() + args.budget_s if args.budget_s else None
    all_files = {rel for n in names for rel in group_files(GROUPS[n], dirs).values()}
    wanted_modules: set[str] = set()
    for m in (m.rstrip("/") for m in args.module):     # a file, or a folder of them
        inside = {f for f in all_files if f == m or f.startswith(m + "/")}
        if not inside:
            raise Refused(f"--module {m}: not a module of the groups {', '.join(names)}")
        wanted_modules |= inside

    ok, below = True, []
    all_mutants: list[Mutant] = []
    for name in names:
        group = GROUPS[name]
        files = group_files(group, dirs)            # staged -> repo
        keep = set(files.values())
        if wanted_modules:
            keep &= wanted_modules
        if changed is not None:
            keep &= changed
        if not keep:
            print(f"== {name}: nothing to measure" + (" (no module changed)" if changed is not None
                                                      else ""))
            continue
        root = stage(name, group, args.work, args.fresh)
        partial = keep != set(files.values())
        patterns = [p for s, r in files.items() if r in keep for p in module_patterns(s)]
        print(f"== {name}: {len(keep)} module(s), tests: {' '.join(group.tests)}", flush=True)
        if args.count_only:
            generate(root)
        elif not args.report_only:
            if deadline is not None and time.monotonic() > deadline:
                print(f"   skipped: the budget of {args.budget_s:g} s is spent")
                ok = False
                continue
            before = checked(root)
            cpu0 = os.times()
            code, wall = run_mutmut(root, patterns if partial else [], args.max_children,
                                    deadline, args.verbose)
            cpu1 = os.times()
            cpu = cpu1.children_user + cpu1.children_system - cpu0.children_user \
                - cpu0.children_system
            done = checked(root) - before
            print(f"   mutmut run: {wall:.0f} s wall, {cpu:.0f} s CPU, {done} mutant(s) checked"
                  + (f" ({wall / done:.1f} s each)" if done else "")
                  + (", stopped by the budget" if code == -1 else f", exit {code}"), flush=True)
            if code not in (0, -1):
                ok = False
                tail = (root / "mutmut.log").read_text(errors="replace")[-3000:]
                print(f"   mutmut failed; the end of {root / 'mutmut.log'}:\n{tail}")
                continue
            if code == -1:
                ok = False
        mutants = read_results(root, {s: r for s, r in files.items()}, keep)
        mark_equivalents(mutants, entries)
        all_mutants += mutants
        by_module = sorted({m.module for m in mutants})
        rows = [(mod, counts([m for m in mutants if m.module == mod])) for mod in by_module]
        rows.append((f"[{name}]", counts(mutants)))
        print(table(rows))
        s = score(counts(mutants))
        if args.fail_under is not None and s is not None and s < args.fail_under:
            below.append(f"{name} {s:.1f} %")
        listed = survivors(mutants)
        print("\nsurviving mutants:\n" + (listed or "(none)") + "\n", flush=True)

    equiv = [m for m in all_mutants if m.status == "equivalent"]
    if equiv:
        print("equivalent (docs/testing.md):")
        for m in equiv:
            print(f"  {m.module}:{m.line}  {m.function}: {m.reason}")
    measured = {m.module for m in all_mutants}
    stale = [e for e in entries if e.used == 0 and e.file in measured]
    for e in stale:
        print(f"stale allow-list entry (matches no surviving mutant): {e.file}: {e.removed!r}")
    if below:
        print(f"below --fail-under {args.fail_under:g} %: {', '.join(below)}")
    return 0 if ok and not below else 1


if __name__ == "__main__":
    sys.exit(main())
