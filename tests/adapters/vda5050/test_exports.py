"""``__all__`` of the VDA 5050 adapter's modules is honest."""

from __future__ import annotations

import importlib

import pytest

MODULES = [
    "fleetlight.adapters.vda5050",
    "fleetlight.adapters.vda5050.commands",
    "fleetlight.adapters.vda5050.config",
    "fleetlight.adapters.vda5050.fleet",
    "fleetlight.adapters.vda5050.messages",
    "fleetlight.adapters.vda5050.nurbs",
    "fleetlight.adapters.vda5050.outgoing",
    "fleetlight.adapters.vda5050.record",
    "fleetlight.adapters.vda5050.robot_messages",
    "fleetlight.adapters.vda5050.topics",
    "fleetlight.adapters.vda5050.transport",
    "fleetlight.adapters.vda5050.v2",
    "fleetlight.adapters.vda5050.validate",
    "fleetlight.adapters.vda5050.zones",
]


@pytest.mark.parametrize("name", MODULES)
def test_all_lists_only_existing_members(name: str) -> None:
    mod = importlib.import_module(name)
    for member in mod.__all__:
        assert hasattr(mod, member), member


@pytest.mark.parametrize("name", MODULES[1:])
def test_public_functions_and_classes_defined_here_are_listed(name: str) -> None:
    mod = importlib.import_module(name)
    public = {
        k
        for k, v in vars(mod).items()
        if not k.startswith("_")
        and getattr(v, "__module__", None) == name
        and (isinstance(v, type) or callable(v))
    }
    assert public <= set(mod.__all__), public - set(mod.__all__)
