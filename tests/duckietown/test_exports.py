"""``__all__`` of the Duckietown package and the camera adapter is honest."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest


def public(mod: object) -> set[str]:
    return {
        k
        for k, v in vars(mod).items()
        if not k.startswith("_")
        and getattr(v, "__module__", "").startswith("fleetlight")
        and not isinstance(v, type(importlib))
    }


@pytest.mark.parametrize(
    "name",
    [
        "fleetlight.duckietown",
        "fleetlight.duckietown.maps",
        "fleetlight.duckietown.bots",
        "fleetlight.duckietown.sim",
        "fleetlight.duckietown.render",
        "fleetlight.duckietown.loop",
        "fleetlight.adapters.camera",
    ],
)
def test_all_lists_exactly_the_public_members(name: str) -> None:
    if name.endswith(("render", "loop", "camera")):
        pytest.importorskip("cv2")
    mod = importlib.import_module(name)
    exported = set(mod.__all__)
    for member in exported:
        assert hasattr(mod, member), member
    mine = {k for k in public(mod) if getattr(vars(mod)[k], "__module__", "") == name}
    assert mine <= exported, mine - exported


@pytest.mark.slow
def test_the_simulator_needs_no_opencv() -> None:
    code = (
        "import sys; sys.modules['cv2'] = None\n"
        "from fleetlight.duckietown import example_map, load_town, run_town\n"
        "print(run_town(load_town(example_map('small_town')), robots=2, seed=0, duration=2)"
        ".contacts)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"
