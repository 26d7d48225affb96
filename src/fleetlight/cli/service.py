"""``fleetlight serve`` and ``fleetlight sim``: the coordinator as a node, and the
simulator's robots on the same wire (registered on :data:`fleetlight.cli.app.app`).

    fleetlight serve --ros2 --connect tcp/127.0.0.1:7447
    fleetlight sim --robots 6 --ros2 --connect tcp/127.0.0.1:7447

The service's config file (``--config``, TOML or YAML) has the tables ``[service]``
(:class:`~fleetlight.service.ServiceConfig`), ``[coordinator]``
(:class:`~fleetlight.CoordinatorConfig`), ``[ros2]`` (the ROS 2 transport: ``connect``,
``domain_id``, ``distro``, ``node``, ``zones_topic``, and the fleet: ``pose``, ``plan``,
``lock``, ``frame``, ``robots``, ``discover``, ``[ros2.defaults]`` and
``[ros2.robot.<namespace>]`` with ``radius``, ``max_speed``, ``max_decel``) and
``[vda5050]``. Command-line options override the file.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from fleetlight.cli.common import CliError, config_file, err, live_view, note_compiling, prepare
from fleetlight.cli.output import print_trial
from fleetlight.cli.progress import progress
from fleetlight.cli.service_config import (
    ServiceFile,
    _in_option_words,
    _ros2_overrides,
    _service_overrides,
    load_service_file,
    parse_service_file,
)

if TYPE_CHECKING:
    from fleetlight.adapters.ros2.transport import Ros2Config
    from fleetlight.core.config import CoordinatorConfig
    from fleetlight.service import ServiceConfig, ServiceLoop, Transport

__all__ = ["ServiceFile", "load_service_file", "parse_service_file", "serve", "sim"]

log = logging.getLogger("fleetlight.service")

_FOXGLOVE_HELP = (
    "Serve a live view for Foxglove or Lichtblick (ws://HOST:PORT; HOST defaults to"
    " 127.0.0.1): robots by signal, paths, zones, events, status (the foxglove extra)."
)


def _needs_extra(option: str, extra: str, error: ImportError) -> Exception:
    """The one line for a missing extra: the option, the pip command, the missing module."""
    name = error.name or ""
    missing = f"; no module {name!r}" if name and not name.startswith("fleetlight") else ""
    return CliError(f"{option} needs the {extra} extra: pip install 'fleetlight[{extra}]'{missing}")


def _stop_on_signals(stop: Any) -> None:
    """SIGINT and SIGTERM end the run cleanly (the main thread only can install them)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop())


def serve(
    ros2: bool = typer.Option(False, "--ros2", help="Serve ROS 2 / Nav2 robots over Zenoh."),
    connect: str | None = typer.Option(
        None, "--connect", help="ROS 2: the Zenoh router [default: tcp/127.0.0.1:7447]."
    ),
    domain_id: int | None = typer.Option(None, "--domain-id", min=0, max=232, help="ROS 2 domain."),
    distro: str | None = typer.Option(
        None, "--distro", help="ROS 2: jazzy (also kilted, rolling) or humble [default: jazzy]."
    ),
    pose: str | None = typer.Option(
        None, "--pose", help="ROS 2 pose topic: amcl_pose or odom [default: amcl_pose]."
    ),
    frame: str | None = typer.Option(None, "--frame", help="Fixed frame [default: map]."),
    robot: list[str] | None = typer.Option(
        None, "--robot", help="A robot namespace to serve (repeat); others are still found."
    ),
    radius: float | None = typer.Option(None, "--radius", help="Every robot's radius, m."),
    max_speed: float | None = typer.Option(None, "--max-speed", help="Nominal speed, m/s."),
    max_decel: float | None = typer.Option(None, "--max-decel", help="Braking, m/s^2."),
    vda5050: str | None = typer.Option(
        None, "--vda5050", help="Serve VDA 5050 AGVs on this MQTT broker (mqtt://host:1883)."
    ),
    policy: str | None = typer.Option(
        None,
        "--policy",
        "-p",
        help="paper or precedence [default: the config's, else precedence].",
    ),
    rate: float | None = typer.Option(
        None, "--rate", help="Minimum update and republish rate, Hz [default: 10]."
    ),
    config: Path | None = typer.Option(None, "--config", "-c", help="TOML or YAML config."),
    record: Path | None = typer.Option(None, "--record", help="Write the session as MCAP."),
    foxglove: str | None = typer.Option(
        None, "--foxglove", metavar="[HOST:]PORT", help=_FOXGLOVE_HELP
    ),
    duration: float | None = typer.Option(
        None, "--duration", help="Stop after this many seconds, > 0 [default: until stopped]."
    ),
    log_format: str = typer.Option("text", "--log-format", help="text or json log lines."),
    status_every: float | None = typer.Option(
        None, "--status-every", min=0.0, help="Seconds between status lines [default: 5]."
    ),
    metrics: str | None = typer.Option(
        None,
        "--metrics",
        help="Serve /metrics, /healthz and /readyz on [HOST:]PORT, or off"
        " [default: the config's, else 127.0.0.1:9464].",
    ),
) -> None:
    """Run the coordinator as a node: robots report over ROS 2 or VDA 5050, it answers
    STOP or GO, until SIGINT or SIGTERM."""
    from fleetlight.configfile import ConfigError
    from fleetlight.core.coordinator import Coordinator
    from fleetlight.experiments.plan import parse_policies
    from fleetlight.service import ServiceLoop

    if not ros2 and vda5050 is None:
        raise CliError("choose a transport: --ros2 and/or --vda5050 URL")
    from fleetlight.configfile import LIMITS

    if rate is not None and not LIMITS["service.rate_hz"].holds(rate):
        raise CliError(f"--rate must be {LIMITS['service.rate_hz'].text()} Hz, got {rate:g}")
    if duration is not None and not duration > 0:
        raise CliError(
            f"--duration must be > 0 seconds (omit it to run until stopped), got {duration:g}"
        )
    restore_logging = _logging(log_format)
    # logging goes back as it was when serve returns (it may run inside a larger program)
    try:
        try:
            file = load_service_file(config)
        except ConfigError as e:
            raise CliError(str(e)) from None
        if (ros2 or record is not None) and file.ros2 is None:
            option = "--ros2" if ros2 else "--record"
            try:
                import fleetlight.adapters.ros2  # noqa: F401  (raises the extra's ImportError)
            except ImportError as e:
                raise _needs_extra(option, "ros2", e) from None
        try:
            svc = _service_overrides(file.service, rate, status_every, metrics)
            coord = file.coordinator
            if policy is not None:
                (name,) = parse_policies(policy)
                coord = dataclasses.replace(coord, policy=name)
            r2 = file.ros2
            if r2 is not None:
                r2 = _ros2_overrides(
                    r2, connect=connect, domain_id=domain_id, distro=distro, pose=pose,
                    frame=frame, robot=robot, radius=radius, max_speed=max_speed,
                    max_decel=max_decel,
                )  # fmt: skip
        except ValueError as e:
            raise CliError(_in_option_words(str(e))) from None

        transports = _transports(ros2, vda5050, r2, file)
        recorder, view = _recorders(record, foxglove, coord, r2)
        from fleetlight.service.notify import SystemdNotifier

        loop = ServiceLoop(
            Coordinator(coord),
            transports,
            config=svc,
            recorder=recorder,
            notifier=SystemdNotifier.from_env(),
        )
        if view is not None:
            view.stats = loop.stats  # the status channel's latency
        _run_until_stopped(loop, svc, coord, transports, vda5050, duration)
    finally:
        restore_logging()


def _run_until_stopped(
    loop: ServiceLoop,
    svc: ServiceConfig,
    coord: CoordinatorConfig,
    transports: list[Transport],
    vda5050: str | None,
    duration: float | None,
) -> None:
    """Run ``loop`` (with its metrics server) until SIGINT, SIGTERM or ``duration``."""
    server = _metrics_server(loop, svc.metrics)
    stop = threading.Event()
    stopper = loop.stop_on(stop)
    _stop_on_signals(stopper)
    timer = None
    if duration is not None:
        timer = threading.Timer(duration, stopper)
        timer.daemon = True
        timer.start()
    names = ", ".join(t.name for t in transports)
    log.info(
        "serving %s: policy %s, %.0f Hz", names, coord.policy, svc.rate_hz,
        extra={"policy": coord.policy, "rate_hz": svc.rate_hz},
    )  # fmt: skip
    if vda5050 is not None:
        _warn_while_no_broker(transports[-1], vda5050, stop)
    try:
        loop.run(stop)
    finally:
        if timer is not None:
            timer.cancel()
        if server is not None:
            server.close()
    stats = loop.stats()
    log.info("stopped: %s", stats.line(), extra={"status": stats})


def _logging(log_format: str) -> Callable[[], None]:
    """Set up ``--log-format`` logging; the function that puts logging back as it was."""
    from fleetlight.service.logs import setup_logging

    try:
        return setup_logging(log_format)
    except ValueError as e:
        raise CliError(f"--log-format: {e}") from None


def _transports(
    ros2: bool, vda5050: str | None, r2: Ros2Config | None, file: ServiceFile
) -> list[Transport]:
    """The transports of ``--ros2`` and ``--vda5050 URL``, in that order."""
    transports: list[Transport] = []
    if ros2:
        from fleetlight.adapters.ros2.transport import Ros2Transport

        assert r2 is not None  # checked by serve
        transports.append(Ros2Transport(r2))
    if vda5050 is not None:
        transports.append(_vda5050_transport(vda5050, file))
    return transports


def _recorders(
    record: Path | None, foxglove: str | None, coord: CoordinatorConfig, r2: Ros2Config | None
) -> tuple[Any, Any]:
    """The loop's recorder (``--record``'s MCAP file, ``--foxglove``'s live view, or both)
    and the live view alone (None without ``--foxglove``)."""
    recorder = None
    if record is not None:
        assert r2 is not None  # checked by serve
        recorder = _recorder(record, r2)
    view = _live_view(foxglove, coord, r2) if foxglove is not None else None
    if view is not None:  # beside the MCAP file, if any: both only read the ticks
        from fleetlight.adapters.foxglove.live import Recorders

        recorder = view if recorder is None else Recorders(recorder, view)
    return recorder, view


def _metrics_server(loop: Any, where: str) -> Any:
    """Start ``/metrics``, ``/healthz`` and ``/readyz`` at ``where`` (None when ``off``);
    a taken port is the one line of a CLI error."""
    from fleetlight.service.health import parse_metrics_address
    from fleetlight.service.metrics import MetricsServer

    address = parse_metrics_address(where)  # checked by ServiceConfig
    if address is None:
        return None
    server = MetricsServer(loop, address)
    try:
        server.start()
    except OSError as e:
        loop.close()
        raise CliError(
            f"--metrics {where}: cannot listen there ({e.strerror or e});"
            " choose another [HOST:]PORT, or --metrics off"
        ) from None
    log.info(
        "metrics on %s (probes %s, %s)", server.address.url("/metrics"),
        server.address.url("/healthz"), server.address.url("/readyz"),
        extra={"metrics": server.address.url()},
    )  # fmt: skip
    return server


BROKER_WAIT = 3.0
"""Seconds ``serve --vda5050`` waits for the broker before it says it is still retrying."""


def _warn_while_no_broker(transport: Transport, url: str, stop: threading.Event) -> None:
    """Say so, once, when the MQTT broker has not answered after :data:`BROKER_WAIT` seconds
    (paho retries in silence), as the ROS 2 side does for a missing router."""
    connected = getattr(transport, "connected", None)
    if not isinstance(connected, threading.Event):
        return

    def watch() -> None:
        if not connected.wait(BROKER_WAIT) and not stop.is_set():
            log.warning(
                "no MQTT broker answers at %s yet; retrying (is it running? e.g. mosquitto -p"
                " PORT)", url,
            )  # fmt: skip

    threading.Thread(target=watch, name="broker-watch", daemon=True).start()


def _vda5050_transport(url: str, file: ServiceFile) -> Transport:
    try:
        from fleetlight.adapters import vda5050 as vda
    except ImportError as e:
        raise _needs_extra("--vda5050", "vda5050", e) from None
    from fleetlight.configfile import ConfigError

    try:
        # parsed with the file (the extra is installed: the import above worked)
        cfg = file.vda5050 or vda.load_vda5050_config(file.vda5050_table)
        transport: Transport = vda.make_transport(url, cfg)
    except (ConfigError, ValueError) as e:
        raise CliError(f"--vda5050: {e}") from None
    return transport


def _live_view(address: str, coord: Any, r2: Ros2Config | None) -> Any:
    """``serve --foxglove``: the live view, in the robots' fixed frame."""
    frame = "map" if r2 is None else r2.fleet.frame
    return live_view(address, config={"coordinator": coord.to_dict()}, frame=frame)


def _recorder(path: Path, r2: Ros2Config) -> Any:
    if path.suffix.lower() != ".mcap":
        raise CliError(f"--record: {path} must end in .mcap")
    from fleetlight.adapters.ros2.recording import McapRecorder
    from fleetlight.adapters.ros2.wire import Distro

    return McapRecorder(
        path, frame=r2.fleet.frame, distro=Distro.parse(r2.distro), scene=None
    )  # with the live view's channels when the foxglove extra is installed


def sim(
    robots: int = typer.Option(6, "--robots", "-n", min=1, max=1000, help="Number of robots."),
    seed: int = typer.Option(0, "--seed", "-s", min=0, help="Scenario seed (starts, goals)."),
    ros2: bool = typer.Option(False, "--ros2", help="The robots as ROS 2 / Nav2 robots (Zenoh)."),
    connect: str = typer.Option("tcp/127.0.0.1:7447", "--connect", help="ROS 2: the Zenoh router."),
    domain_id: int = typer.Option(0, "--domain-id", min=0, max=232, help="ROS 2 domain."),
    distro: str = typer.Option("jazzy", "--distro", help="ROS 2: jazzy or humble."),
    pose: str = typer.Option("amcl_pose", "--pose", help="ROS 2 pose topic: amcl_pose or odom."),
    vda5050: str | None = typer.Option(
        None, "--vda5050", help="The robots as VDA 5050 AGVs on this MQTT broker."
    ),
    time_scale: float = typer.Option(
        1.0, "--time-scale", min=0.01, help="Simulated seconds per wall second."
    ),
    config: Path | None = typer.Option(None, "--config", "-c", help="TOML or YAML config file."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    foxglove: str | None = typer.Option(
        None, "--foxglove", metavar="[HOST:]PORT", help=_FOXGLOVE_HELP
    ),
) -> None:
    """Run one trial of the paper's world in real time, its robots talking to a
    coordinator in another process (fleetlight serve)."""
    from fleetlight.sim.scenario import Scenario

    if ros2 == (vda5050 is not None):
        raise CliError("choose one wire: --ros2 or --vda5050 URL")
    cfg = config_file(config)
    prepare(cfg.workload, cfg.sim)  # the pre-flight check of run and experiment
    if ros2:
        try:
            from fleetlight.wire_sim.ros2 import SimulatedRos2Robots
        except ImportError as e:
            raise _needs_extra("--ros2", "ros2", e) from None
    else:
        try:
            from fleetlight.wire_sim.vda5050 import run_agvs
        except ImportError as e:
            raise _needs_extra("--vda5050", "vda5050", e) from None
    try:
        scenario = Scenario.paper(robots, seed, config=cfg.sim)
    except ValueError as e:
        raise CliError(str(e)) from None
    note_compiling()
    view = None
    if foxglove is not None:  # the robots' side: their signals as received, no zones
        view = live_view(foxglove, occupied=scenario.world.occupied)
    stop = threading.Event()
    _stop_on_signals(stop.set)
    started = time.monotonic()
    timeout = scenario.config.timeout
    if ros2:
        try:
            fleet = SimulatedRos2Robots(
                scenario, connect=connect, domain_id=domain_id, distro=distro, pose=pose,
                time_scale=time_scale,
            )  # fmt: skip
        except ValueError as e:
            raise CliError(_in_option_words(str(e).replace("pose must", "--pose must"))) from None
        err.print(
            f"serve these robots with: fleetlight serve --ros2 {fleet.serve_hint()}",
            soft_wrap=True,
            markup=False,
        )
        with progress(err, "simulated", total=timeout, unit=" s") as update:
            watch = threading.Thread(
                target=_follow, args=(lambda: fleet.sim.t, update, stop), daemon=True
            )
            watch.start()
            try:
                result = fleet.run(stop, on_step=None if view is None else view.observe)
            except TimeoutError as e:
                raise CliError(str(e)) from None
            finally:
                stop.set()
                if view is not None:
                    view.close()
    else:
        assert vda5050 is not None

        def on_step(sim: Any, _agvs: Any) -> None:
            update(sim.t)
            if view is not None:
                view.observe(sim)

        with progress(err, "simulated", total=timeout, unit=" s") as update:
            try:
                result = run_agvs(
                    vda5050, scenario, stop=stop, time_scale=time_scale, on_step=on_step
                )
            finally:
                if view is not None:
                    view.close()
    # The simulator's own wall_time counts its computing only; a wire run is paced in real
    # time, so the time it took is the elapsed time.
    result = dataclasses.replace(result, wall_time=time.monotonic() - started)
    summary = {**result.summary(), "wire": "ros2" if ros2 else "vda5050"}
    for k in WIRE_UNKNOWN:  # the coordinator's, in the serve process: see its log
        summary.pop(k, None)
    if as_json:
        sys.stdout.write(json.dumps(summary, default=str) + "\n")
    else:
        print_trial(result, scenario.config.dt, "hybrid over " + summary["wire"], wire=True)


WIRE_UNKNOWN = ("max_zone_robots", "coordinator_deadlocks")
"""Figures only the coordinator knows; over a wire it runs in ``fleetlight serve``, which
logs them (zones, deadlocks), and the simulator side would print 0."""


def _follow(
    now: Callable[[], float],
    update: Callable[[float], None],
    stop: threading.Event,
    every: float = 0.5,
) -> None:
    """Pass ``now()`` to ``update`` every ``every`` s until ``stop`` (a wire run's clock)."""
    while not stop.wait(every):
        update(now())
