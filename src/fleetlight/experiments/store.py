"""A sweep's results directory: manifest, one file per finished trial, consolidated tables.

Layout of ``DIR``::

    manifest.json          config (full), config hash, base seed, seed rule, runs (version,
                           git revision, backend, counts, status)
    config.toml            the same config as a file: ``--config DIR/config.toml`` reruns it
    trials/<key>.json      one per finished trial (``hybrid-paper-n08-t0017.json``), written
                           atomically
    trials.parquet/.csv    one row per trial
    robots.parquet/.csv    one row per robot per trial

A trial file appears only once its trial is complete (written to a temporary file, then
``os.replace``), so a killed sweep leaves either the whole record or none; a rerun skips the
trials whose files exist. All trials in a directory share one config and base seed: opening it
with another is an error (:class:`StoreMismatch`). The coordinator's ``policy`` is not part of
that config: it belongs to each trial's system (``hybrid-paper``, ``hybrid-precedence``), so one
directory holds every system of a study, and the manifest lists the systems run.

Directories written before systems had policies (trial keys ``hybrid-n08-t0017``, records
without ``system``) are read as the paper's policy: :func:`normalise_record`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from fleetlight.configfile import RunConfig, diff_keys, dump_toml
from fleetlight.experiments.plan import (
    SEED_RULE,
    SweepPlan,
    System,
    TrialSpec,
    canonical_key,
    ordered,
)
from fleetlight.sim.lifelong import LifelongResult
from fleetlight.sim.results import TrialResult

__all__ = [
    "FORMAT",
    "ResultStore",
    "StoreError",
    "StoreMismatch",
    "atomic_write_bytes",
    "atomic_write_text",
    "config_fingerprint",
    "normalise_record",
    "record_from_result",
    "sweep_config",
    "to_json",
]

FORMAT = 1
"""Version of the on-disk layout, recorded in the manifest and every trial file."""

MANIFEST = "manifest.json"
CONFIG_TOML = "config.toml"
TRIALS_DIR = "trials"
_TMP_PREFIX = ".tmp-"


class StoreError(OSError):
    """The results directory cannot be used (not writable, not ours, unreadable)."""


class StoreMismatch(ValueError):
    """The results directory holds a sweep with another config or base seed."""


def _jsonable(obj: Any) -> Any:
    """Plain JSON data: non-finite floats become None (strict JSON has no inf/nan)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, Enum):
        return _jsonable(obj.value)
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    return obj


def to_json(obj: Any, *, indent: int | None = None) -> str:
    """Strict JSON text of ``obj`` (non-finite floats as null, Enums as their values)."""
    return json.dumps(_jsonable(obj), indent=indent, allow_nan=False)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``path`` so that readers see the old file or the whole new one, never a part."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_TMP_PREFIX, suffix=path.suffix)
    try:
        # mkstemp makes the file private (0600); results are meant to be shared, so give
        # it the permissions an ordinary open() would (0666 less the umask)
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())  # the data is on disk before the name points at it
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def sweep_config(config: RunConfig) -> dict[str, Any]:
    """The config as a sweep records it: ``to_dict()`` without ``coordinator.policy``, which
    each trial's system sets."""
    d = config.to_dict()
    coordinator = d.get("coordinator")
    if isinstance(coordinator, dict):
        coordinator.pop("policy", None)
    return d


def config_fingerprint(config: RunConfig) -> str:
    """SHA-256 of the canonical JSON of :func:`sweep_config`: the hash a sweep directory and
    its trial records carry. Equal to the hash sweeps recorded before policies existed."""
    text = json.dumps(sweep_config(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def record_from_result(
    spec: TrialSpec,
    result: TrialResult | LifelongResult,
    *,
    config_hash: str,
    version: str,
    git_rev: str,
) -> dict[str, Any]:
    """The JSON record of one finished trial (what ``trials/<key>.json`` holds). A lifelong
    trial's summary carries the task metrics too (throughput, task times, STOP time), and
    its record every task: ``tasks`` rows of ``tasks_columns``."""
    life = result if isinstance(result, LifelongResult) else None
    trial = life.trial if life is not None else result
    assert isinstance(trial, TrialResult)
    summary = life.summary() if life is not None else trial.summary()
    summary["policy"] = spec.policy  # the system that ran, whatever the result reports
    record = {
        "format": FORMAT,
        "key": spec.key,
        "system": spec.system.name,
        "mode": spec.mode.value,
        "policy": spec.policy,
        "n_robots": spec.n_robots,
        "trial": spec.trial,
        "seed": spec.seed,
        "config_hash": config_hash,
        "version": version,
        "git_rev": git_rev,
        "summary": summary,
        "robots": [dataclasses.asdict(r) for r in trial.robots],
        "scenario": trial.scenario,
    }
    if "guidance" in trial.config:  # the guidance it ran with (records without: off)
        record["guidance"] = trial.config["guidance"]
    if life is not None:
        record["tasks"] = [[t.robot, *t.goal, t.started, t.finished] for t in life.tasks]
        record["tasks_columns"] = TASK_COLUMNS
    return record


TASK_COLUMNS = ["robot", "goal_x", "goal_y", "started_step", "finished_step"]
"""Columns of a lifelong record's ``tasks`` (steps; ``finished_step`` null: in progress)."""


def normalise_record(record: dict[str, Any]) -> dict[str, Any]:
    """A stored record in today's layout: legacy hybrid records (no ``system``) ran the
    paper's policy and get ``system``, ``policy`` and a canonical key."""
    if "system" in record:
        return record
    system = System.parse(str(record["mode"]))
    out = dict(record)
    out["system"] = system.name
    out["policy"] = system.policy
    out["key"] = canonical_key(str(record["key"]))
    summary = dict(out.get("summary") or {})
    summary["policy"] = system.policy
    out["summary"] = summary
    return out


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


class ResultStore:
    """Read and write one results directory. Create with :meth:`open` or :meth:`existing`."""

    def __init__(self, root: Path, manifest: dict[str, Any]) -> None:
        self.root = root
        self.manifest = manifest

    @property
    def trials_dir(self) -> Path:
        return self.root / TRIALS_DIR

    @property
    def config_hash(self) -> str:
        return str(self.manifest["config_hash"])

    # -- opening ---------------------------------------------------------------------------
    @classmethod
    def open(cls, root: Path, config: RunConfig, base_seed: int) -> ResultStore:
        """Create ``root`` for a sweep, or reopen it to resume; errors if it is not usable.

        Raises StoreError when ``root`` cannot be created or written, or exists with other
        content; StoreMismatch when it holds a sweep with another config or base seed.
        """
        try:
            root.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StoreError(f"cannot create results directory {root}: {e.strerror or e}") from None
        if not root.is_dir():
            raise StoreError(f"{root} is not a directory")
        manifest_path = root / MANIFEST
        if manifest_path.exists():
            manifest = _read_manifest(manifest_path)
            cls._check_same(root, manifest, config, base_seed)
        else:
            if any(p.name != TRIALS_DIR for p in root.iterdir()):
                raise StoreError(
                    f"{root} exists and is not a fleetlight results directory (no {MANIFEST});"
                    " choose an empty or new directory"
                )
            manifest = {
                "format": FORMAT,
                "created": _now(),
                "config_hash": config_fingerprint(config),
                "config": sweep_config(config),
                "base_seed": base_seed,
                "seed_rule": SEED_RULE,
                "pairing": "trial i with n robots uses the same seed in every system",
                "systems": [],
                "runs": [],
            }
        store = cls(root, manifest)
        try:
            store.trials_dir.mkdir(exist_ok=True)
            atomic_write_text(root / CONFIG_TOML, dump_toml(config))
            store.write_manifest()
        except OSError as e:
            raise StoreError(
                f"cannot write to results directory {root}: {e.strerror or e}"
            ) from None
        store._remove_temporaries()
        return store

    @classmethod
    def existing(cls, root: Path) -> ResultStore:
        """Open a results directory for reading; StoreError if it has no manifest."""
        manifest_path = root / MANIFEST
        if not manifest_path.is_file():
            raise StoreError(f"{root} is not a fleetlight results directory (no {MANIFEST})")
        return cls(root, _read_manifest(manifest_path))

    @staticmethod
    def _check_same(
        root: Path, manifest: dict[str, Any], config: RunConfig, base_seed: int
    ) -> None:
        if manifest.get("config_hash") != config_fingerprint(config):
            recorded = dict(manifest.get("config", {}))
            if isinstance(recorded.get("coordinator"), dict):
                recorded["coordinator"] = {
                    k: v for k, v in recorded["coordinator"].items() if k != "policy"
                }
            keys = diff_keys(recorded, sweep_config(config))
            shown = ", ".join(keys[:6]) + (", ..." if len(keys) > 6 else "")
            raise StoreMismatch(
                f"results directory {root} holds trials run with a different config"
                f" (differs in: {shown or '?'});"
                " use another --out directory, or the same config to resume"
            )
        if manifest.get("base_seed") != base_seed:
            raise StoreMismatch(
                f"results directory {root} holds trials run with base seed"
                f" {manifest.get('base_seed')}, not"
                f" {base_seed}; use another --out directory, or --seed"
                f" {manifest.get('base_seed')} to resume"
            )

    def _remove_temporaries(self) -> None:
        # Left by a sweep killed mid-write; never complete records, so safe to drop.
        for d in (self.root, self.trials_dir):
            for p in d.glob(f"{_TMP_PREFIX}*"):
                p.unlink(missing_ok=True)

    # -- manifest --------------------------------------------------------------------------
    def write_manifest(self) -> None:
        atomic_write_text(self.root / MANIFEST, to_json(self.manifest, indent=2) + "\n")

    def begin_run(self, plan: SweepPlan, environment: Mapping[str, Any], backend: str) -> int:
        """Append a run entry (status ``running``) to the manifest; returns its index."""
        runs: list[dict[str, Any]] = self.manifest.setdefault("runs", [])
        known = [System.parse(str(n)) for n in self.systems()]
        self.manifest["systems"] = [s.name for s in ordered([*known, *plan.systems])]
        runs.append(
            {
                "started": _now(),
                "finished": None,
                "status": "running",
                "plan": plan.to_dict(),
                "backend": backend,
                **environment,
            }
        )
        self.write_manifest()
        return len(runs) - 1

    def end_run(self, index: int, *, status: str, **counts: int) -> None:
        run = self.manifest["runs"][index]
        run.update(finished=_now(), status=status, **counts)
        self.write_manifest()

    def systems(self) -> list[str]:
        """Names of the systems run into this directory (from the manifest's plans)."""
        names: list[str] = list(self.manifest.get("systems") or [])
        for run in self.manifest.get("runs", []):
            plan = run.get("plan")
            if isinstance(plan, dict) and "robot_counts" in plan:
                names += [s.name for s in SweepPlan.from_dict(plan).systems]
        return [s.name for s in ordered(System.parse(n) for n in names)]

    def planned_keys(self) -> set[str]:
        """Keys of every trial the manifest's runs planned (canonical spelling)."""
        keys: set[str] = set()
        for run in self.manifest.get("runs", []):
            plan = run.get("plan")
            if isinstance(plan, dict) and "robot_counts" in plan:
                keys |= SweepPlan.from_dict(plan).keys()
        return keys

    # -- trial records ---------------------------------------------------------------------
    def path_of(self, key: str) -> Path:
        return self.trials_dir / f"{key}.json"

    def _files(self) -> dict[str, Path]:
        """Canonical key -> record file (legacy ``hybrid-n..`` names read as hybrid-paper)."""
        if not self.trials_dir.is_dir():
            return {}
        files = sorted(p for p in self.trials_dir.glob("*.json") if not p.name.startswith("."))
        return {canonical_key(p.stem): p for p in files}

    def finished_keys(self) -> set[str]:
        """Keys of the trials whose records are on disk (by file name; no parsing)."""
        return set(self._files())

    def save(self, record: Mapping[str, Any]) -> None:
        """Store one finished trial's record atomically."""
        atomic_write_text(self.path_of(str(record["key"])), to_json(record) + "\n")

    def records(self) -> Iterator[dict[str, Any]]:
        """Every stored trial record, in key order, in today's layout
        (:func:`normalise_record`); StoreError on a foreign or broken one."""
        for _, path in sorted(self._files().items()):
            try:
                record: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as e:
                raise StoreError(f"cannot read trial record {path}: {e}") from None
            if record.get("config_hash") != self.config_hash:
                raise StoreError(
                    f"trial record {path} was run with another config than {self.root}'s manifest"
                )
            yield normalise_record(record)


def _read_manifest(path: Path) -> dict[str, Any]:
    try:
        manifest: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise StoreError(f"cannot read {path}: {e}") from None
    if not isinstance(manifest, dict) or "config_hash" not in manifest:
        raise StoreError(f"{path} is not a fleetlight manifest")
    return manifest
