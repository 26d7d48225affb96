"""What the commands share: exit codes, :class:`CliError`, the consoles, the workload options
(declared once, for ``run`` and ``experiment``), the config and map checks every simulating
command makes before it starts, and the live view of ``--foxglove``.

Bad arguments raise :class:`CliError` (one line, exit code 2 unless said otherwise);
:func:`fleetlight.cli.app.main` prints it as ``fleetlight <command>: error: ...``.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import typer
from rich.console import Console

from fleetlight.configfile import ConfigError, RunConfig, load_config
from fleetlight.sim.workload import Prepared, Workload

if TYPE_CHECKING:
    from fleetlight.adapters.foxglove.live import LiveView
    from fleetlight.sim.config import SimConfig

__all__ = [
    "FAILURE_EXIT",
    "INTERRUPT_EXIT",
    "USAGE_EXIT",
    "CliError",
    "WorkloadFlags",
    "config_file",
    "err",
    "kernels_need_compiling",
    "live_view",
    "note_compiling",
    "out",
    "output_file",
    "parse",
    "prepare",
    "workload",
]

T = TypeVar("T")

USAGE_EXIT = 2
FAILURE_EXIT = 1
INTERRUPT_EXIT = 130

MAP_HELP = (
    "Map file: ROS map_server YAML (.yaml), MovingAI or text (.map, .txt), image (.png, .pgm"
    " ...); or a built-in map, warehouse-10-20-10-2-1 or crossdock [default: the config's"
    " workload, else the paper world]."
)
CELL_SIZE_HELP = "--map: simulation cells per map cell along each axis [default: 1]."
LIFELONG_HELP = "A robot that reaches its goal gets a new task at once."
DURATION_HELP = "--lifelong: simulated seconds, > 0 [default: the config's timeout]."
TASKS_HELP = (
    "--lifelong: CSV of x,y goals (cells), handed out in order [default: random free cells]."
)
DIAMETER_HELP = (
    "--map: the robot's diameter in the map's units (metres for a map_server map); the"
    " robot, its sensor range, clearances and planner inflation are scaled to it."
)
SPEED_HELP = "--map: the robot's top speed in map units per second (m/s for map_server)."
GUIDANCE_HELP = (
    "Traffic-flow guidance: every plan adds the cost of the fleet's planned flows (moving"
    " against them costs more than following); with the map's .oneway aisles if present."
    " The --config file's [guidance] table sets the prices (e.g. cross = 8.0 for open"
    " floors)."
)
WORKLOAD_FLAGS = {
    "robot_diameter": "--robot-diameter",
    "robot_speed": "--robot-speed",
    "cell_size": "--cell-size",
    "lifelong": "--lifelong",
    "duration": "--duration",
    "tasks": "--tasks",
    "map": "--map",
}
BUILTIN_CELL_SIZES = {"warehouse-10-20-10-2-1": 6, "crossdock": 3}
"""The cell size each built-in map is drawn for (its aisles fit the paper's 3-cell robot)."""

KERNELS = (
    ("fleetlight.nav._dwa_kernel", "control_kernel"),
    ("fleetlight.nav.lidar", "_scan_kernel"),
    ("fleetlight.nav.lidar", "_points_kernel"),
    ("fleetlight.nav.astar", "_astar_kernel"),
    ("fleetlight.core._kernels", "progress_offset"),
)
"""The numba kernels a simulation calls first (their callees compile with them); the
coordinator's kernels are in one module, whose cache goes stale as one (its source's
stamp), so one of them stands for all."""
COMPILE_NOTE = (
    "compiling the navigation and coordinator kernels once (LIDAR, DWA, A*, conflicts and"
    " zones), a minute or two on a slow machine; later runs start at once"
)

out = Console(highlight=False)
err = Console(stderr=True, highlight=False)

FOXGLOVE_HELP = (
    "Serve a live view for Foxglove or Lichtblick (ws://HOST:PORT; HOST defaults to"
    " 127.0.0.1, e.g. 8765): robots by signal, paths, zones, replans, deadlocks, status"
    " (needs the foxglove extra)."
)


class CliError(Exception):
    """A one-line error for the user; ``code`` is the exit status."""

    def __init__(self, message: str, code: int = USAGE_EXIT) -> None:
        super().__init__(message)
        self.code = code


# -- the workload options of run and experiment (declared once) ----------------------------

MAP_OPTION = typer.Option(None, "--map", help=MAP_HELP, show_default=False)
CELL_SIZE_OPTION = typer.Option(None, "--cell-size", min=1, help=CELL_SIZE_HELP)
LIFELONG_OPTION = typer.Option(False, "--lifelong", help=LIFELONG_HELP)
DURATION_OPTION = typer.Option(None, "--duration", help=DURATION_HELP, show_default=False)
TASKS_OPTION = typer.Option(None, "--tasks", help=TASKS_HELP, show_default=False)
DIAMETER_OPTION = typer.Option(None, "--robot-diameter", help=DIAMETER_HELP, show_default=False)
SPEED_OPTION = typer.Option(None, "--robot-speed", help=SPEED_HELP, show_default=False)
CONFIG_OPTION = typer.Option(None, "--config", "-c", help="TOML or YAML config file.")


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class WorkloadFlags:
    """The workload options as given on the command line (None, False: not given)."""

    map_file: str | None = None
    cell_size: int | None = None
    lifelong: bool = False
    duration: float | None = None
    tasks: Path | None = None
    robot_diameter: float | None = None
    robot_speed: float | None = None


# -- helpers -------------------------------------------------------------------------------


def kernels_need_compiling() -> bool:
    """Whether numba has no valid on-disk cache for the simulator's kernels yet (the first
    run after installing or after their source changed compiles them). False when unsure."""
    import importlib

    try:
        from numba.core.dispatcher import Dispatcher
    except ImportError:
        return False
    for module, name in KERNELS:
        try:
            kernel = getattr(importlib.import_module(module), name, None)
            if not isinstance(kernel, Dispatcher):
                continue
            # numba's own check: the index is empty when missing or stale (source changed).
            cache: Any = getattr(kernel, "_cache")  # noqa: B009 (numba's private attribute)
            if not cache._cache_file._load_index():
                return True
        except Exception:  # numba internals moved: no note rather than a crash
            return False
    return False


def note_compiling() -> None:
    """Say on stderr that the first run compiles the kernels, when it will."""
    if kernels_need_compiling():
        err.print(COMPILE_NOTE, soft_wrap=True)


def config_file(path: Path | None) -> RunConfig:
    """The run config of ``--config`` (the defaults without one); CliError naming the key."""
    if path is None:
        return RunConfig()
    try:
        return load_config(path)
    except ConfigError as e:
        raise CliError(str(e)) from None


def output_file(path: Path | None, option: str, suffixes: Sequence[str]) -> Path | None:
    """Check an output file's name and directory before the (long) run, not after."""
    if path is None:
        return None
    if path.suffix.lower() not in suffixes:
        raise CliError(f"{option} {path}: the file name must end in {' or '.join(suffixes)}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise CliError(f"{option} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise CliError(f"{option} {path}: directory {parent} is not writable")
    return path


def parse(fn: Callable[[str], T], text: str, option: str) -> T:
    """``fn(text)``, its ValueError as a CliError naming ``option``."""
    try:
        return fn(text)
    except ValueError as e:
        raise CliError(f"{option}: {e}") from None


def workload(base: Workload, flags: WorkloadFlags) -> Workload:
    """The config's workload with the command line's flags on top; CliError in the flags'
    words (``--duration needs --lifelong``)."""
    given: dict[str, Any] = {
        "map": flags.map_file,
        "cell_size": flags.cell_size,
        "duration": flags.duration,
        "tasks": None if flags.tasks is None else str(flags.tasks),
        "robot_diameter": flags.robot_diameter,
        "robot_speed": flags.robot_speed,
    }
    changes = {k: v for k, v in given.items() if v is not None}
    if flags.lifelong:
        changes["lifelong"] = True
    try:
        return dataclasses.replace(base, **changes)
    except ValueError as e:
        message = str(e).replace(" or None", "")
        for name, flag in WORKLOAD_FLAGS.items():
            message = message.replace(f"Workload.{name}", flag)
        raise CliError(message) from None


def prepare(work: Workload, sim: SimConfig) -> Prepared:
    """The workload's map loaded and its config scaled (CliError naming the file and line
    of a bad map), after the pre-flight check of every simulating command: a map too large
    to build is refused before it is built, a config asking too much work per step (or too
    many steps) once it is scaled to the robot (:func:`fleetlight.configfile.work_problems`)."""
    from fleetlight.configfile import grid_problem, work_problems
    from fleetlight.sim.maps import BUILTIN_MAPS, MapError, builtin_map, read_map

    if work.map is not None:
        path = Path(work.map)
        if not path.exists() and work.map in BUILTIN_MAPS:
            path = builtin_map(work.map)
        try:
            world = read_map(path).world  # at one cell per map cell: the file's own size
        except MapError as e:
            raise CliError(f"--map {e}") from None
        k = work.cell_size
        problem = grid_problem(
            world.width * k, world.height * k, f"--map {work.map} at --cell-size {k}"
        )
        if problem is not None:
            raise CliError(f"{problem}; use a smaller --cell-size")
        meant = BUILTIN_CELL_SIZES.get(work.map)
        if meant is not None and k < meant and work.robot_diameter is None:
            err.print(
                f"warning: --map {work.map} is drawn for --cell-size {meant} or more; at"
                f" {k} its aisles are narrower than the robot ({sim.robot.diameter:g} cells)"
                " and its figures mean little",
                soft_wrap=True,
                markup=False,
            )
    try:
        ready = work.prepare(sim)
    except ValueError as e:
        raise CliError(f"--map {e}") from None
    seconds = ready.sim.timeout if work.duration is None else work.duration
    problems = work_problems(ready.sim, seconds=seconds)
    if problems:
        scaled = " (the config scaled to --robot-diameter/--robot-speed)"
        where = scaled if ready.sim != sim else ""
        raise CliError(f"{problems[0]}{where}")
    return ready


def live_view(address: str, **kwargs: Any) -> LiveView:
    """The live view of ``--foxglove [HOST:]PORT`` (``kwargs``: :class:`LiveView`'s)."""
    try:
        from fleetlight.adapters.foxglove.live import Address, LiveView
    except ImportError as e:
        raise CliError(
            f"--foxglove: needs the foxglove extra (pip install 'fleetlight[foxglove]'): {e}"
        ) from None
    try:
        where = Address.parse(address)
    except ValueError as e:
        raise CliError(f"--foxglove: {e}") from None
    try:
        view = LiveView(where, **kwargs)
    except RuntimeError as e:  # the SDK's error for an address in use or not ours
        raise CliError(f"--foxglove {address}: {e}") from None
    err.print(
        f"live view: open ws://{view.address.host}:{view.address.port} in Foxglove or Lichtblick",
        soft_wrap=True,
        markup=False,
    )
    return view
