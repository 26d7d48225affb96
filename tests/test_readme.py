"""The examples of the README and of the documentation site work as a newcomer would use them.

Every page counts: ``README.md``, ``CONTRIBUTING.md``, ``CHANGELOG.md`` and every Markdown
file under ``docs/``. Every ``python`` block runs as a script of its own, in a fresh
interpreter, in a temporary directory holding the pages' named TOML files (a block whose
first line is ``# name.toml``). Every ``fleetlight`` command line of a ``bash`` block uses
only options its command has. Every ``toml`` block loads as the config it is (a service
file if it has a ``[service]``, ``[ros2]`` or ``[vda5050]`` table, else a simulation
config), and every ``yaml`` block parses. A block without a language is an error: nothing
would check it.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml

from fleetlight.cli import app

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [
    README,
    ROOT / "CONTRIBUTING.md",
    ROOT / "CHANGELOG.md",
    *sorted((ROOT / "docs").rglob("*.md")),
]
_FENCE = re.compile(r"^```(\S*)[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
CHECKED = {"python", "bash", "toml", "yaml", "text"}
"""Languages a block may have: the first four are checked here, ``text`` is output."""


def page_blocks(page: Path) -> list[tuple[str, str]]:
    """(language, body) of every fenced block of one page, in order."""
    return [(lang, body) for lang, body in _FENCE.findall(page.read_text())]


def blocks(language: str, pages: list[Path] = PAGES) -> list[str]:
    """The bodies of every ``language`` block of the pages, each distinct body once."""
    out: list[str] = []
    for page in pages:
        for lang, body in page_blocks(page):
            if lang == language and body not in out:
                out.append(body)
    return out


def named_files() -> dict[str, str]:
    """The TOML blocks that name their file on their first line (``# slow-robots.toml``)."""
    out: dict[str, str] = {}
    for body in blocks("toml"):
        m = re.match(r"#\s*(\S+\.toml)\s*\n", body)
        if m:
            assert out.get(m.group(1), body) == body, f"two different {m.group(1)}"
            out[m.group(1)] = body
    return out


PYTHON = blocks("python")


def test_every_block_has_a_language_that_is_checked() -> None:
    for page in PAGES:
        for lang, body in page_blocks(page):
            assert lang in CHECKED, (page.relative_to(ROOT), lang, body[:60])


def test_the_pages_have_python_examples() -> None:
    assert len(blocks("python", [README])) >= 1
    assert len(PYTHON) >= 5


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    "code", PYTHON, ids=[f"block{i}-{b.splitlines()[0][:30]}" for i, b in enumerate(PYTHON)]
)
def test_python_example_runs_as_a_script(code: str, tmp_path: Path) -> None:
    for name, text in named_files().items():
        (tmp_path / name).write_text(text)
    script = tmp_path / "example.py"
    script.write_text(code)
    proc = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=280,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr


def command_lines(pages: list[Path] = PAGES) -> list[list[str]]:
    lines = []
    for body in blocks("bash", pages):
        for raw in body.replace("\\\n", " ").splitlines():
            line = raw.split("#", 1)[0].split("|", 1)[0].strip()
            for part in line.split("&&"):
                words = part.split()
                if words[:1] == ["fleetlight"]:
                    lines.append(words[1:])
    return lines


def test_readme_commands_use_only_existing_options() -> None:
    import typer

    commands = typer.main.get_command(app).commands  # type: ignore[attr-defined]
    seen = 0
    for words in command_lines():
        if not words or words[0].startswith("-"):
            continue  # `fleetlight --version`: the group's own option
        command = commands[words[0]]
        known = {o for p in command.params for o in (*p.opts, *p.secondary_opts)}
        for w in words[1:]:
            if w.startswith("-"):
                assert w.split("=", 1)[0] in known, (words, w)
        seen += 1
    assert seen >= 40
    assert len(command_lines([README])) >= 5


TOML = blocks("toml")


@pytest.mark.parametrize("body", TOML, ids=[b.splitlines()[0][:40] for b in TOML])
def test_toml_example_loads_as_its_config(body: str, tmp_path: Path) -> None:
    from fleetlight.cli.service import load_service_file
    from fleetlight.configfile import load_config

    tables = tomllib.loads(body)
    path = tmp_path / "example.toml"
    path.write_text(body)
    if {"service", "ros2", "vda5050"} & set(tables):
        load_service_file(path)
    else:
        load_config(path)


def test_yaml_examples_parse() -> None:
    bodies = blocks("yaml")
    assert bodies
    for body in bodies:
        assert isinstance(yaml.safe_load(body), dict)
