"""``fleetlight duckietown``: the paper's Duckietown demonstration (Section 5), simulated or
on real camera frames (registered on :data:`fleetlight.cli.app.app`).

    fleetlight duckietown --map small_town --robots 6 --seed 1 --duration 120 --json
    fleetlight duckietown --map town.yaml --robots 4 --gif town.gif
    fleetlight duckietown --map town.yaml --frames shots/ --markers 10:duckie1,11:duckie2

``--map`` is a Duckietown map YAML file or the name of a shipped map (``small_town``,
``figure_eight``). Without ``--frames`` a seeded trial runs: the coordinator sees the true
poses, or with ``--camera`` / ``--gif`` rendered camera frames through the ArUco pipeline
(needs the ``[camera]`` extra); ``--json`` prints one JSON object (``contacts``,
``crossings``, ``max_occupancy``, ``gridlocks``, ...). With ``--frames DIR`` (a folder of
images or a video) the pipeline runs over real frames and prints each frame's go/no-go
per robot.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from fleetlight.cli.common import CliError, err, live_view
from fleetlight.cli.progress import progress

if TYPE_CHECKING:
    from fleetlight.adapters.foxglove.live import LiveView
    from fleetlight.duckietown.maps import Town
    from fleetlight.duckietown.sim import TownResult, TownSim

__all__ = ["duckietown"]

DEFAULT_FPS = 10.0
DEFAULT_DICTIONARY = "DICT_4X4_50"
MAX_DURATION = 86_400.0
"""Simulated seconds of one demo run at most (a day)."""


def _pairs(text: str, option: str) -> list[tuple[str, str]]:
    out = []
    for item in filter(None, (t.strip() for t in text.split(";" if ";" in text else ","))):
        key, sep, value = item.partition(":")
        if not sep or not key.strip() or not value.strip():
            raise CliError(f"{option}: expected ID:VALUE items, got {item!r}")
        out.append((key.strip(), value.strip()))
    return out


def _markers(text: str | None, robots: int) -> dict[int, str]:
    if text is None:
        return {10 + i: f"duckie{i + 1}" for i in range(robots)}
    out: dict[int, str] = {}
    for k, v in _pairs(text, "--markers"):
        try:
            out[int(k)] = v
        except ValueError:
            raise CliError(f"--markers: marker id {k!r} is not an integer") from None
    return out


def _anchors(text: str | None, size: tuple[float, float]) -> dict[int, tuple[float, float]]:
    if text is None:
        w, h = size
        return {0: (0.0, 0.0), 1: (w, 0.0), 2: (w, h), 3: (0.0, h)}
    out: dict[int, tuple[float, float]] = {}
    for k, v in _pairs(text, "--anchors"):
        try:
            x_s, y_s = v.split("/")
            out[int(k)] = (float(x_s), float(y_s))
        except ValueError:
            raise CliError(f"--anchors: expected ID:X/Y (metres), got {k}:{v}") from None
    return out


def duckietown(
    map_: str = typer.Option(
        "small_town", "--map", "-m", help="Map YAML file, or a shipped map's name."
    ),
    robots: int = typer.Option(6, "--robots", "-n", min=1, max=50, help="Number of Duckiebots."),
    seed: int = typer.Option(0, "--seed", "-s", min=0, help="Trial seed."),
    duration: float = typer.Option(
        120.0, "--duration", min=0.1, max=MAX_DURATION, help="Simulated seconds."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    gif: Path | None = typer.Option(
        None, "--gif", help="Write the camera view with zones and decisions as a GIF."
    ),
    camera: bool = typer.Option(
        False, "--camera", help="Coordinator sees rendered frames through the ArUco pipeline."
    ),
    frames: Path | None = typer.Option(
        None, "--frames", help="Run on real frames: a folder of images or a video file."
    ),
    fps: float = typer.Option(
        DEFAULT_FPS, "--fps", min=0.1, max=1000.0, help="--frames: frames per second."
    ),
    markers: str | None = typer.Option(
        None,
        "--markers",
        help="--frames: marker id -> robot, '10:duckie1,11:duckie2' [default: 10+i].",
    ),
    anchors: str | None = typer.Option(
        None,
        "--anchors",
        help="--frames: anchor id -> floor x/y (m), '0:0/0,1:4.095/0,...' [default: the"
        " map's corners].",
    ),
    dictionary: str = typer.Option(
        DEFAULT_DICTIONARY, "--dictionary", help="--frames: the ArUco dictionary."
    ),
    compatible: bool = typer.Option(
        False, "--compatible", help="Movements whose lanes never touch may cross together."
    ),
    foxglove: str | None = typer.Option(
        None,
        "--foxglove",
        metavar="[HOST:]PORT",
        help="Serve a live view for Foxglove or Lichtblick (ws://HOST:PORT; HOST defaults to"
        " 127.0.0.1): the tiles, the bots by signal, the intersections (the foxglove extra);"
        " the simulated run only (not with --camera, --gif or --frames).",
    ),
) -> None:
    """The Duckietown demo: pre-defined intersections granted first come, first served."""
    path, town = _town(map_, compatible)
    _check_outputs(gif, foxglove, camera, frames)
    if frames is not None:
        _on_frames(town, frames, fps, markers, anchors, dictionary, robots, gif, as_json)
        return
    _check_frames_only(markers, anchors, fps, dictionary)
    result, extra = _simulate(town, robots, seed, duration, gif, camera, foxglove)
    _print_town_result(path, result, extra, robots, duration, seed, gif, as_json)


def _town(map_: str, compatible: bool) -> tuple[Path, Town]:
    """``--map``: the file, or the shipped map of that name; and its town (CLI errors)."""
    from fleetlight.duckietown.maps import MapError, example_map, example_maps, load_town

    path = Path(map_)
    if not path.suffix and not path.exists():
        if map_ not in example_maps():
            raise CliError(
                f"--map {map_}: no such file or shipped map ({', '.join(example_maps())})"
            )
        path = example_map(map_)
    try:
        town = load_town(path, compatible="disjoint" if compatible else "none")
    except MapError as e:
        raise CliError(f"--map: {e}") from None
    return path, town


def _check_outputs(
    gif: Path | None, foxglove: str | None, camera: bool, frames: Path | None
) -> None:
    """``--gif`` names a GIF in a folder that exists; ``--foxglove`` is for the simulated run."""
    if gif is not None and gif.suffix.lower() != ".gif":
        raise CliError(f"--gif {gif}: the file name must end in .gif")
    if gif is not None and not (gif.parent if str(gif.parent) else Path(".")).is_dir():
        raise CliError(f"--gif {gif}: directory {gif.parent} does not exist")
    if foxglove is not None and (camera or gif is not None or frames is not None):
        raise CliError("--foxglove shows the simulated run: leave out --camera, --gif, --frames")


def _check_frames_only(
    markers: str | None, anchors: str | None, fps: float, dictionary: str
) -> None:
    """Without ``--frames``: none of its options given (their defaults aside)."""
    given = [
        option
        for option, value in (
            ("--markers", markers),
            ("--anchors", anchors),
            ("--fps", None if fps == DEFAULT_FPS else fps),
            ("--dictionary", None if dictionary == DEFAULT_DICTIONARY else dictionary),
        )
        if value is not None
    ]
    if given:
        # Rendered frames carry the shipped markers (10 + i, anchors at the corners).
        raise CliError(f"{given[0]} applies to --frames (real camera frames) only")


def _simulate(
    town: Town,
    robots: int,
    seed: int,
    duration: float,
    gif: Path | None,
    camera: bool,
    foxglove: str | None,
) -> tuple[TownResult, dict[str, Any]]:
    """A seeded trial: through rendered camera frames (``--camera`` / ``--gif``), else on
    the true poses (with ``--foxglove``'s live view); its result and the extra figures."""
    if camera or gif is not None:
        try:
            from fleetlight.duckietown.loop import run_rendered
        except ImportError:
            raise CliError("--camera/--gif need OpenCV: pip install 'fleetlight[camera]'") from None
        with progress(err, "simulated", total=duration, unit=" s") as update:
            run = run_rendered(
                town, robots=robots, seed=seed, duration=duration, gif=gif, on_step=update
            )
        result = run.result
        extra: dict[str, Any] = {"camera_frames": run.frames, "missed_detections": run.missed}
    else:
        from fleetlight.duckietown.sim import run_town

        view = None if foxglove is None else _town_view(foxglove, town)

        def on_step(sim: TownSim) -> None:
            update(sim.t)
            if view is not None:
                _show_town(view, sim)

        try:
            with progress(err, "simulated", total=duration, unit=" s") as update:
                result = run_town(
                    town, robots=robots, seed=seed, duration=duration, on_step=on_step
                )
        except ValueError as e:
            raise CliError(str(e)) from None
        finally:
            if view is not None:
                view.close()
        extra = {}
    return result, extra


def _print_town_result(
    path: Path,
    result: TownResult,
    extra: dict[str, Any],
    robots: int,
    duration: float,
    seed: int,
    gif: Path | None,
    as_json: bool,
) -> None:
    """The trial's figures: one JSON object (``--json``), else one line (and the GIF's)."""
    d = result.to_dict()
    d.update(extra, map=str(path))
    if as_json:
        sys.stdout.write(json.dumps(d) + "\n")
        return
    typer.echo(
        f"{path.name}: {robots} robots, {duration:g} s, seed {seed}: "
        f"contacts {result.contacts}, crossings {result.crossings} "
        f"({result.crossings_per_minute:.1f}/min), max occupancy {result.max_occupancy}, "
        f"waits {result.waits} (longest {result.longest_wait:.1f} s), "
        f"gridlocks {result.gridlocks} ({result.gridlocks_broken} broken), "
        f"starved {list(result.starved) or 'none'}"
    )
    if gif is not None:
        typer.echo(f"wrote {gif}")


def _town_view(address: str, town: Town) -> LiveView:
    """``--foxglove``: the live view of a town; its map: the tiles, floor occupied."""
    import numpy as np

    # tiles' row 0 is the northern one; the grid's row 0 is y = 0 (the southern one)
    floor = np.array([[not t.kind.is_road for t in row] for row in town.tiles[::-1]])
    return live_view(address, occupied=floor, cell=town.tile_size)


def _show_town(view: LiveView, sim: TownSim) -> None:
    """Offer the view one step of the town: the bots' poses, the coordinator's last answer
    and zones (the intersections). Reads only."""
    from fleetlight.adapters.foxglove.scene import RobotPose

    radius = sim.config.spec.radius

    def robots() -> list[RobotPose]:
        return [
            RobotPose(robot_id=rid, x=p[0], y=p[1], heading=p[2], radius=radius, path=None)
            for rid, p in sorted(sim.poses().items())
        ]

    view.offer(t=sim.t, robots=robots, signals=sim.coordinator.signals, zones=sim.coordinator.zones)


def _on_frames(
    town: Any,
    frames: Path,
    fps: float,
    markers: str | None,
    anchors: str | None,
    dictionary: str,
    robots: int,
    gif: Path | None,
    as_json: bool,
) -> None:

    try:
        from fleetlight.adapters.camera import Localizer
        from fleetlight.duckietown.loop import run_frames
    except ImportError:
        raise CliError("--frames needs OpenCV: pip install 'fleetlight[camera]'") from None
    if not frames.exists():
        raise CliError(f"--frames {frames}: no such folder or file")
    try:
        loc = Localizer(
            anchors=_anchors(anchors, town.size),
            robots=_markers(markers, robots),
            dictionary=dictionary,
        )
        with progress(err, "frames", total=None) as update:
            steps = run_frames(town, frames, loc, fps=fps, gif=gif, on_frame=update)
    except ValueError as e:
        raise CliError(f"--frames: {e}") from None
    rows: list[dict[str, Any]] = [
        {
            "t": s.stamp,
            "poses": {r: [p[0], p[1], p[2]] for r, p in s.poses.items()},
            "go": s.go,
            "grants": s.grants,
            "stale": list(s.stale),
            "problems": list(s.problems),
        }
        for s in steps
    ]
    if as_json:
        sys.stdout.write(json.dumps({"frames": len(rows), "steps": rows}) + "\n")
        return
    for r in rows:
        go = ", ".join(f"{k} {'GO' if v else 'no'}" for k, v in sorted(r["go"].items()))
        seen = ", ".join(
            f"{k} ({p[0]:.2f}, {p[1]:.2f}, {math.degrees(p[2]):.0f} deg)"
            for k, p in sorted(r["poses"].items())
        )
        typer.echo(f"t {r['t']:7.2f} s  {seen or 'no robots seen'}  |  {go}")
        for p in r["problems"]:
            typer.echo(f"    problem: {p}", err=True)
