"""The documentation site builds with `mkdocs build --strict`, and that build fails on what a
reader would trip over: a broken link, anchor or image, an unresolved reference, a nav entry
without its page. The command pages' --help comes from the parser (docs/hooks.py)."""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).parents[2]
PACKAGE_FOLDERS = ("common", "plant", "observer", "controller")


def build(root: Path, site: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                           str(site)], cwd=root, env=env, capture_output=True, text=True,
                          timeout=300)


def test_the_site_builds_strict(tmp_path):
    res = build(ROOT, tmp_path / "site")
    assert res.returncode == 0, res.stdout + res.stderr
    site = tmp_path / "site"
    run = (site / "commands" / "run" / "index.html").read_text()
    assert "usage: etc-cosim run" in run and "--transport" in run
    api = (site / "api" / "index.html").read_text()
    for name in ("etc_cosim.core.plugins.Trigger", "etc_cosim.core.plugins.LoopLaw",
                 "etc_cosim.core.plugins.Observer", "etc_cosim.core.plugins.TriggerContext",
                 "etc_cosim.registry.Registry",
                 "etc_cosim.observer.fxo.FixedTimeObserver"):   # a mapped sub-package
        assert f'id="{name}"' in api, name
    home = (site / "index.html").read_text()
    assert "How it compares with the paper" in home and 'src="figures/tracking.png"' in home


def test_a_broken_page_fails_the_build(tmp_path, hooks):
    """The site's own configuration and hooks on a few pages: one broken in each way beside a
    sound link, a nav entry to a missing page, a page without a nav entry."""
    root = tmp_path / "repo"
    docs = root / "docs"
    docs.mkdir(parents=True)
    shutil.copy(ROOT / "docs" / "hooks.py", docs)
    shutil.copy(ROOT / "pyproject.toml", root)
    for folder in PACKAGE_FOLDERS:
        (root / folder).symlink_to(ROOT / folder)
    (root / "README.md").write_text("# etc-cosim\n\n[a page](docs/target.md#a-part)\n")
    (docs / "index.md").write_text("<!-- readme -->\n")
    (docs / "target.md").write_text("# Target\n\n## A part\n")
    (docs / "orphan.md").write_text("# A page no nav entry leads to\n")
    markers = [f"<!-- etc-cosim-help: {name} -->" if name else "<!-- etc-cosim-help -->"
               for name in hooks._helps()]
    (docs / "commands.md").write_text("\n\n".join(markers) + "\n")
    (docs / "broken.md").write_text(
        "# Broken\n\n[a sound link](target.md#a-part), [a broken link](no-such-page.md),"
        " [a broken anchor](target.md#no-such-part), ![a missing image](figures/no-such.png),"
        " [a missing reference][etc_cosim.core.plugins.NoSuchThing]\n")
    config = (ROOT / "mkdocs.yml").read_text()
    head, nav = config.split("\nnav:\n")
    assert "broken.md" not in nav
    (root / "mkdocs.yml").write_text(head + "\nnav:\n  - index.md\n  - broken.md\n  - target.md\n"
                                     "  - commands.md\n  - gone.md\n")
    res = build(root, tmp_path / "site")
    out = res.stdout + res.stderr
    assert res.returncode != 0, out
    warnings = re.findall(r"^WARNING.*(?:\n[ \t]+.*)*", out, re.M)   # with continuation lines
    for what in ("no-such-page.md", "#no-such-part", "figures/no-such.png",
                 "etc_cosim.core.plugins.NoSuchThing", "gone.md", "orphan.md"):
        assert any(what in warning for warning in warnings), (what, out)
    assert not any("#a-part" in warning for warning in warnings), out
    assert len(warnings) == 6, out


pytestmark = pytest.mark.xdist_group("site")   # its module fixture: once, on one worker


@pytest.fixture(scope="module")
def hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def page(path: str) -> SimpleNamespace:
    return SimpleNamespace(file=SimpleNamespace(src_path=path))


def test_the_help_on_a_command_page_is_the_parsers(hooks):
    from etc_cosim.shell import cli

    hooks._state.update(shown=set())
    out = hooks.on_page_markdown("x\n<!-- etc-cosim-help: sweep -->\ny\n", page("c.md"), None, None)
    os.environ["COLUMNS"], old = str(hooks.WIDTH), os.environ.get("COLUMNS")
    try:
        expected = cli._parser()._subparsers._group_actions[0].choices["sweep"].format_help()
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old
    assert out == f"x\n```text\n{expected.rstrip()}\n```\ny\n"
    assert "--vary KEY=V1,V2,..." in out


def test_an_unknown_command_and_a_command_without_page_fail(hooks):
    from mkdocs.exceptions import PluginError

    hooks._state.update(shown=set())
    with pytest.raises(PluginError, match="no command 'swep'"):
        hooks.on_page_markdown("<!-- etc-cosim-help: swep -->\n", page("c.md"), None, None)
    hooks.on_page_markdown("<!-- etc-cosim-help: run -->\n", page("c.md"), None, None)
    with pytest.raises(PluginError, match=r"without their --help.*\bsweep\b"):
        hooks.on_post_build(None)


def test_the_readme_is_the_home_page_with_its_links_into_the_site(hooks):
    text = hooks._readme()
    assert "](usage.md)" in text and "](figures/tracking.png)" in text
    assert "](docs/" not in text
