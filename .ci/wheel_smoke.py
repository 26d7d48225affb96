"""The release check's smoke test, run by .ci/run with the python of a fresh venv that has
only the built wheel installed (and the extra the schemas need), from outside the checkout.

    python .ci/wheel_smoke.py CHECKOUT VERSION

Fails, naming the file or the command, if the installed package is not the wheel, lacks a
file the checkout's package has (a module, a schema, a map: every file git tracks under
src/fleetlight/), cannot load what it ships, or if the `fleetlight` command it installed
does not run: --version (the built version), --help (listing the commands), one simulated
trial (which compiles the numba kernels from the installed files), and the README's
coordinator example.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(*args: str) -> str:
    proc = subprocess.run(args, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        sys.exit(f"wheel smoke: `{' '.join(args)}` failed ({proc.returncode}):\n{proc.stderr}")
    return proc.stdout


def main(checkout: Path, version: str) -> None:
    start = time.monotonic()
    import fleetlight

    installed = Path(fleetlight.__file__).resolve().parent
    if installed.is_relative_to(checkout.resolve()):
        sys.exit(f"wheel smoke: fleetlight imported from the checkout ({installed})")

    # every file of the checkout's package is in the installed one
    tracked = run("git", "-C", str(checkout), "ls-files", "src/fleetlight").split()
    package = [Path(p).relative_to("src/fleetlight") for p in tracked]
    missing = [str(p) for p in package if not (installed / p).is_file()]
    if missing:
        sys.exit(f"wheel smoke: the wheel lacks {len(missing)} package files: {missing}")

    # ... and what it ships loads from there
    from fleetlight.adapters.vda5050.topics import Release
    from fleetlight.adapters.vda5050.validate import topics_of, validate
    from fleetlight.duckietown import example_map, example_maps, load_town
    from fleetlight.sim import load_map
    from fleetlight.sim.maps import BUILTIN_MAPS, builtin_map

    schemas = 0
    for release in Release:
        for topic in topics_of(release):
            validate(topic, {}, release)  # reads the shipped schema and compiles its validator
            schemas += 1
    for name in BUILTIN_MAPS:
        load_map(builtin_map(name))
    for name in example_maps():
        load_town(example_map(name))

    loaded = time.monotonic()

    # the command it installed
    exe = str(Path(sys.executable).with_name("fleetlight"))
    shown = run(exe, "--version")
    if version not in shown:
        sys.exit(f"wheel smoke: `fleetlight --version` says {shown!r}, built {version}")
    commands = re.findall(r"^\s{2}(\w+)\s{2,}", run(exe, "--help"), re.MULTILINE)
    if not {"run", "experiment", "report", "reproduce", "serve"} <= set(commands):
        sys.exit(f"wheel smoke: `fleetlight --help` lists {commands}")
    cli = time.monotonic()
    trial = json.loads(run(exe, "run", "--robots", "2", "--seed", "1", "--json"))
    tried = time.monotonic()
    if trial["success_rate"] != 1.0:
        sys.exit(f"wheel smoke: the two-robot trial did not succeed: {trial['success_rate']}")

    readme = (checkout / "README.md").read_text()
    example = re.search(r"^```python\n(.*?)^```", readme, re.MULTILINE | re.DOTALL)
    if example is None:
        sys.exit("wheel smoke: the README has no python example")
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "example.py"
        script.write_text(example.group(1))
        out = run(sys.executable, str(script))
    print(
        f"wheel smoke: fleetlight {version} from {installed}: {len(tracked)} package files,"
        f" {schemas} VDA 5050 schemas, {len(BUILTIN_MAPS)} maps, {len(commands)} commands, a"
        f" trial ({trial['success_rate']:.0%} reached), the README example"
        f" ({out.splitlines()[0]}); seconds: files {loaded - start:.1f}, CLI {cli - loaded:.1f},"
        f" trial {tried - cli:.1f}, example {time.monotonic() - tried:.1f}"
    )


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2])
