from __future__ import annotations

import types

import fleetlight.nav as nav


def test_all_names_resolve_and_are_unique() -> None:
    assert len(set(nav.__all__)) == len(nav.__all__)
    for name in nav.__all__:
        assert getattr(nav, name) is not None


def test_all_lists_every_public_non_module_name() -> None:
    public = {
        name
        for name, value in vars(nav).items()
        if not name.startswith("_")
        and not isinstance(value, types.ModuleType)
        and name != "annotations"
    }
    assert public == set(nav.__all__)


def test_nav_does_not_import_the_simulator() -> None:
    import sys

    sim_loaded_before = "fleetlight.sim" in sys.modules
    for module in vars(nav).values():
        if isinstance(module, types.ModuleType):
            source = getattr(module, "__file__", "") or ""
            if source.endswith(".py"):
                with open(source, encoding="utf-8") as f:
                    assert "fleetlight.sim" not in f.read()
    assert sim_loaded_before == ("fleetlight.sim" in sys.modules)
