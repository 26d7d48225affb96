"""Where results came from: package version, git revision, interpreter and machine."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from functools import cache
from pathlib import Path
from typing import Any

import fleetlight

__all__ = ["environment", "git_dirty", "git_revision"]

_GIT_TIMEOUT = 10.0
"""Seconds; a hung git (network file system, lock) must not hold up a sweep."""


def _git(*args: str) -> str | None:
    # Ask about the repository holding the package's source, not the current directory: the
    # results describe the code that ran.
    here = Path(fleetlight.__file__).resolve().parent
    try:
        out = subprocess.run(
            # --no-optional-locks: read-only; plain `git status` may rewrite the index.
            ["git", "--no-optional-locks", *args],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=_GIT_TIMEOUT,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


@cache
def git_revision() -> str:
    """``git rev-parse HEAD`` of the source tree, or ``'unknown'`` (installed wheel, no git)."""
    return _git("rev-parse", "HEAD") or "unknown"


@cache
def git_dirty() -> bool | None:
    """Whether tracked files differ from HEAD; None when unknown."""
    out = _git("status", "--porcelain", "--untracked-files=no")
    return None if out is None else bool(out)


def environment() -> dict[str, Any]:
    """Version, git revision and machine facts, JSON-friendly."""
    return {
        "package": "fleetlight",
        "version": fleetlight.__version__,
        "git_rev": git_revision(),
        "git_dirty": git_dirty(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
    }
