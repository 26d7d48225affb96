"""``__all__`` is honest: everything listed exists, everything public is listed."""

from __future__ import annotations

import importlib

import pytest

MODULES = ["fleetlight", "fleetlight.core"]


@pytest.mark.parametrize("name", MODULES)
def test_all_lists_exactly_the_public_members(name: str) -> None:
    mod = importlib.import_module(name)
    exported = set(mod.__all__)
    for member in exported:
        assert hasattr(mod, member), member
    public = {
        k
        for k, v in vars(mod).items()
        if not k.startswith("_")
        and getattr(v, "__module__", "").startswith("fleetlight")
        and not isinstance(v, type(importlib))
    }
    assert public <= exported, public - exported
