"""bench/mutation.py without running mutmut: the installed layout, the allow-list of equivalent
mutants keyed by file and text (not line), the score, and refusals that name the value."""

from __future__ import annotations

import importlib.util
import sys
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]
_spec = importlib.util.spec_from_file_location("bench_mutation", ROOT / "bench" / "mutation.py")
assert _spec is not None and _spec.loader is not None
mutation = importlib.util.module_from_spec(_spec)
sys.modules["bench_mutation"] = mutation
_spec.loader.exec_module(mutation)


def test_repo_paths_map_to_the_installed_layout():
    dirs = mutation.package_dirs()
    assert mutation.staged("common/wire/inbox.py", dirs) == "etc_cosim/wire/inbox.py"
    assert mutation.staged("plant/node.py", dirs) == "etc_cosim/plant/node.py"
    assert mutation.staged("common/core", dirs) == "etc_cosim/core"
    with pytest.raises(mutation.Refused, match=r"bench/x\.py"):
        mutation.staged("bench/x.py", dirs)
    files = mutation.source_files(dirs)
    assert files["etc_cosim/observer/fxo.py"] == ROOT / "observer" / "fxo.py"
    assert files["etc_cosim/__main__.py"] == ROOT / "common" / "__main__.py"


def test_every_group_module_exists_and_lies_in_the_package():
    dirs = mutation.package_dirs()
    seen: dict[str, str] = {}
    for name, group in mutation.GROUPS.items():
        files = mutation.group_files(group, dirs)
        assert files, name
        for rel in files.values():
            assert rel not in seen, f"{rel} in both {seen.get(rel)} and {name}"
            seen[rel] = name
        for t in group.tests:
            assert (ROOT / t.split("::")[0]).exists(), t


def test_module_patterns_select_one_module_not_its_neighbours():
    import fnmatch
    pats = mutation.module_patterns("etc_cosim/core/triggers/__init__.py")
    assert any(fnmatch.fnmatch("etc_cosim.core.triggers.x_make__mutmut_1", p) for p in pats)
    assert not any(fnmatch.fnmatch("etc_cosim.core.triggers.paper.x_f__mutmut_1", p)
                   for p in pats)


def _doc(tmp_path: Path, entries: str) -> Path:
    doc = tmp_path / "testing.md"
    doc.write_text(f"# T\n\n### Equivalent mutants\n\ntext\n\n```toml\n{entries}```\n\n## Next\n"
                   "\n```toml\n[[equivalent]]\nfile = 'x'\n```\n")
    return doc


def _survivor(line: int, removed: str, added: str, status: str = "survived"):
    return mutation.Mutant("etc_cosim.wire.inbox.xǁInboxǁget__mutmut_13", "common/wire/inbox.py",
                           line, status, [removed], [added])


def test_an_allow_listed_survivor_is_equivalent_wherever_its_line_moved(tmp_path):
    entries = mutation.allow_list(_doc(tmp_path, '''[[equivalent]]
file = "common/wire/inbox.py"
function = "Inbox.get"
removed = "if left <= 0 or not bell.acquire(timeout=left):"
added = "if left  <  0 or not bell.acquire(timeout=left):"
reason = "why"
'''))
    assert len(entries) == 1
    moved = _survivor(99, "if left <= 0 or not bell.acquire(timeout=left):",
                      "if left < 0 or not bell.acquire(timeout=left):")
    other = _survivor(52, "if left <= 0 or not bell.acquire(timeout=left):",
                      "if left <= 1 or not bell.acquire(timeout=left):")
    killed = _survivor(52, "if left <= 0 or not bell.acquire(timeout=left):",
                       "if left < 0 or not bell.acquire(timeout=left):", status="killed")
    mutation.mark_equivalents([moved, other, killed], entries)
    assert (moved.status, moved.reason) == ("equivalent", "why")
    assert other.status == "survived" and killed.status == "killed"
    assert entries[0].used == 1


def test_an_entry_for_another_function_does_not_match(tmp_path):
    entries = mutation.allow_list(_doc(tmp_path, '''[[equivalent]]
file = "common/wire/inbox.py"
function = "Inbox.put"
removed = "a"
added = "b"
reason = "why"
'''))
    m = _survivor(1, "a", "b")
    mutation.mark_equivalents([m], entries)
    assert m.status == "survived" and entries[0].used == 0


def test_the_docs_allow_list_parses_and_names_real_files():
    entries = mutation.allow_list()
    assert entries, "docs/testing.md lists no equivalent mutant, or its block did not parse"
    for e in entries:
        assert (ROOT / e.file).is_file(), e.file
        assert e.reason.strip() and e.removed.strip() != e.added.strip(), e


def test_the_score_counts_timeouts_as_caught_and_leaves_equivalents_out():
    c = Counter({"total": 10, "killed": 6, "timeout": 1, "survived": 1, "equivalent": 2})
    assert mutation.score(c) == pytest.approx(100 * 7 / 8)
    assert mutation.score(Counter({"total": 2, "not checked": 2})) is None
    m = _survivor(3, "x", "y")
    assert m.function == "Inbox.get"
    assert mutation.counts([m, _survivor(4, "x", "z", "suspicious")])["survived"] == 2


@pytest.mark.parametrize(("argv", "named"), [
    (["--changed-since", "no-such-rev-xyz"], "no-such-rev-xyz"),
    (["--group", "wire", "--module", "common/nothing.py"], "common/nothing.py"),
])
def test_bad_input_is_refused_naming_it(argv, named, capsys):
    assert mutation.main([*argv, "--report-only"]) == 2
    assert named in capsys.readouterr().err


def test_a_folder_selects_its_modules_and_only_the_measured_ones_are_reported(tmp_path, capsys):
    # --report-only on an empty work folder: nothing measured, each module of the folder listed
    argv = ["--group", "core", "--module", "common/core/triggers/", "--report-only",
            "--work", str(tmp_path)]
    assert mutation.main(argv) == 0
    out = capsys.readouterr().out
    assert "== core: 6 module(s)" in out


def test_a_bad_option_value_exits_2_naming_it(capsys):
    with pytest.raises(SystemExit) as e:
        mutation.main(["--max-children", "0"])
    assert e.value.code == 2 and "--max-children" in capsys.readouterr().err


def test_processes_left_working_in_the_stage_are_killed_and_no_other(tmp_path):
    import subprocess
    stage = tmp_path / "wire"
    (stage / "mutants").mkdir(parents=True)
    sleep = [sys.executable, "-c", "import time; time.sleep(60)"]
    inside = subprocess.Popen(sleep, cwd=stage / "mutants", start_new_session=True)
    outside = subprocess.Popen(sleep, cwd=tmp_path)
    try:
        assert mutation.leftovers(stage) == [inside.pid]
        assert inside.wait(10) == -9
        assert outside.poll() is None
    finally:
        for p in (inside, outside):
            p.kill()
            p.wait()


@pytest.mark.slow
def test_a_measured_module_has_its_mutants_killed(tmp_path, capsys):
    """End to end: mutmut on one small module, through the group's real tests. Its mutants are
    found by tests (the tests run in mutmut's own process, not in parallel workers, where its
    hooks would see none) and nearly all are killed."""
    argv = ["--group", "core", "--module", "common/core/triggers/periodic.py",
            "--work", str(tmp_path)]
    assert mutation.main(argv) == 0
    row = next(line for line in capsys.readouterr().out.splitlines()
               if line.startswith("common/core/triggers/periodic.py"))
    killed, total, _, no_tests = (int(x) for x in row.split()[1:5])
    assert total >= 10 and no_tests == 0 and killed >= total - 2, row


@pytest.mark.slow
def test_a_terminated_check_leaves_nothing_running(tmp_path):
    """CI's timeout sends SIGTERM: the bench stops mutmut's whole process group and exits 130,
    with no mutmut process left behind to load the steps after it."""
    import os
    import signal
    import subprocess
    import time

    bench = Path(__file__).parents[2] / "bench" / "mutation.py"
    proc = subprocess.Popen([sys.executable, str(bench), "--group", "core", "--module",
                             "common/core/triggers/periodic.py", "--work", str(tmp_path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    def in_stage() -> list[int]:
        """The processes working in the stage under --work, and what mutmut started there."""
        pids = []
        for d in filter(str.isdigit, os.listdir("/proc")):
            try:
                if os.readlink(f"/proc/{d}/cwd").startswith(str(tmp_path)):
                    pids.append(int(d))
            except OSError:
                pass
        return pids

    def mutmut_running() -> bool:
        for pid in in_stage():
            try:
                if b"mutmut" in Path(f"/proc/{pid}/cmdline").read_bytes():
                    return True
            except OSError:
                pass
        return False

    deadline = time.monotonic() + 300
    while not mutmut_running():
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    time.sleep(1)
    assert in_stage() == []
