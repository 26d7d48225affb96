"""The documentation site: every page reachable from the README, links that land, the API
reference covering every exported name, and the figures' scripts.

``mkdocs build --strict`` (run by ``.ci/run``) checks the site's own links, anchors and
navigation; these tests check what it cannot see: the README (not a page of the site),
that the reference documents each name of ``fleetlight.__all__`` and
``fleetlight.core.__all__``, and that a page's link to a file outside ``docs/`` is not
made at all (it would break on the site).
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
import yaml

import fleetlight
import fleetlight.core

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_CODE = re.compile(r"^```.*?^```|`[^`\n]*`", re.MULTILINE | re.DOTALL)


def links(page: Path) -> list[str]:
    """The link targets of a Markdown page, code spans and blocks left out."""
    return _LINK.findall(_CODE.sub("", page.read_text()))


def local_target(page: Path, target: str) -> Path | None:
    """The file a relative link points at, or None for a URL or an anchor on the page."""
    if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
        return None
    return (page.parent / target.split("#", 1)[0]).resolve()


def site_pages() -> set[Path]:
    return {p.resolve() for p in DOCS.rglob("*.md")}


def nav_pages(nav: Any) -> list[str]:
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, list):
        return [p for item in nav for p in nav_pages(item)]
    if isinstance(nav, dict):
        return [p for value in nav.values() for p in nav_pages(value)]
    return []


def mkdocs_config() -> dict[str, Any]:
    class Loader(yaml.SafeLoader):
        pass

    # mkdocs.yml may use !!python/name tags (none today); read them as plain strings
    Loader.add_multi_constructor("tag:yaml.org,2002:python/", lambda _l, _s, n: n.value)
    config: dict[str, Any] = yaml.load((ROOT / "mkdocs.yml").read_text(), Loader=Loader)
    return config


def test_every_page_is_reachable_from_the_readme() -> None:
    seen: set[Path] = set()
    todo = [README.resolve()]
    while todo:
        page = todo.pop()
        if page in seen:
            continue
        seen.add(page)
        for target in links(page):
            path = local_target(page, target)
            if path is not None and path.suffix == ".md" and path.is_file():
                todo.append(path)
    missing = sorted(str(p.relative_to(ROOT)) for p in site_pages() - seen)
    assert not missing, f"pages no link from README.md leads to: {missing}"


def test_every_relative_link_of_the_readme_and_the_root_pages_lands() -> None:
    for page in (README, ROOT / "CONTRIBUTING.md", ROOT / "CHANGELOG.md"):
        for target in links(page):
            path = local_target(page, target)
            assert path is None or path.exists(), (page.name, target)


def test_site_pages_link_only_into_the_site() -> None:
    # the site is built from docs/ alone: a link out of it works in the repository only
    for page in DOCS.rglob("*.md"):
        for target in links(page):
            path = local_target(page, target)
            if path is not None:
                assert path.is_relative_to(DOCS.resolve()), (page.relative_to(ROOT), target)
                assert path.exists(), (page.relative_to(ROOT), target)


def test_the_navigation_lists_every_page_once() -> None:
    listed = nav_pages(mkdocs_config()["nav"])
    assert len(listed) == len(set(listed))
    assert {(DOCS / p).resolve() for p in listed} == site_pages()


def test_the_readme_is_a_short_front_page_that_starts_with_the_two_commands() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= 150
    first = re.search(r"^```bash\n(.*?)^```", text, re.MULTILINE | re.DOTALL)
    assert first is not None
    commands = [line.split("#", 1)[0].strip() for line in first.group(1).splitlines()]
    assert commands == [
        "pip install . && fleetlight reproduce",
        'pip install -e ".[test]" && python -m pytest -n auto -m "not network"'
        " && python -m pytest -m network",
    ]
    # nothing but prose before them: they are the first thing a newcomer types
    assert text.index("```bash") == text.index("```")


# -- the API reference ------------------------------------------------------------------


def directives() -> list[str]:
    """The objects the reference pages document (``::: fleetlight.Coordinator``)."""
    return [
        m.group(1)
        for page in sorted((DOCS / "reference").glob("*.md"))
        for m in re.finditer(r"^::: ([\w.]+)\s*$", page.read_text(), re.MULTILINE)
    ]


def resolve(path: str) -> object:
    """The object a dotted public path names: the longest importable module, then attributes."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(path)


def documented(package: ModuleType, name: str) -> bool:
    """Whether ``package.name`` is on a reference page, as itself, as the same object under
    another public path, or as a member of a documented module that exports it."""
    wanted = getattr(package, name)
    for d in directives():
        obj = resolve(d)
        if d.endswith(f".{name}") and (obj is wanted or d == f"{package.__name__}.{name}"):
            return True
        if isinstance(obj, ModuleType) and name in getattr(obj, "__all__", ()):
            return getattr(obj, name) is wanted
    return False


def test_every_reference_directive_names_a_public_object() -> None:
    names = directives()
    assert len(names) == len(set(names))
    for d in names:
        resolve(d)  # raises if the path is not importable
        assert not any(p.startswith("_") and p != "__version__" for p in d.split(".")), d


@pytest.mark.parametrize("name", sorted(fleetlight.__all__))
def test_the_reference_covers_fleetlight_all(name: str) -> None:
    assert documented(fleetlight, name), f"fleetlight.{name} is on no page of docs/reference"


@pytest.mark.parametrize("name", sorted(fleetlight.core.__all__))
def test_the_reference_covers_fleetlight_core_all(name: str) -> None:
    assert documented(fleetlight.core, name), f"fleetlight.core.{name}: on no reference page"


def test_reference_pages_use_public_paths_only() -> None:
    # a path through a module behind __all__ would break when that module moves
    for d in directives():
        parent, _, name = d.rpartition(".")
        if not isinstance(resolve(d), ModuleType):  # a public package documents itself
            owner = resolve(parent)
            assert isinstance(owner, ModuleType), d
            assert name in getattr(owner, "__all__", ()), f"{d}: not in {parent}.__all__"


# -- the docstrings as Markdown ---------------------------------------------------------


def test_the_griffe_extension_turns_roles_and_doctests_into_markdown() -> None:
    pytest.importorskip("griffe", reason="the docs extra: pip install -e '.[docs]'")
    spec = importlib.util.spec_from_file_location("griffe_rst", DOCS / "griffe_rst.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    failed, attempted = doctest.testmod(module)
    assert attempted > 0
    assert failed == 0
    assert module.markdown(":meth:`fleetlight.Coordinator.update`") == (
        "`fleetlight.Coordinator.update`"
    )


# -- the figures ------------------------------------------------------------------------


@pytest.mark.slow
def test_the_concepts_figure_is_drawn_from_a_coordinator_update(tmp_path: Path) -> None:
    out = tmp_path / "concepts-zones.png"
    proc = subprocess.run(
        [sys.executable, str(DOCS / "img" / "render_concepts.py"), str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (DOCS / "img" / "concepts-zones.png").is_file()
