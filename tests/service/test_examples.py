"""The shipped operations files: the systemd unit verifies, the Prometheus config and alert
rules load in promtool and fire on the series they are written for, the unit's config
file is a valid service config."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fleetlight.cli.service import load_service_file

ROOT = Path(__file__).resolve().parents[2]
SYSTEMD = ROOT / "examples" / "systemd"
PROMETHEUS = ROOT / "examples" / "prometheus"
DATA = Path(__file__).resolve().parent / "data"
PROMTOOL = shutil.which("promtool")
ANALYZE = shutil.which("systemd-analyze")
needs_promtool = pytest.mark.skipif(
    PROMTOOL is None, reason="promtool is not installed (Debian: apt-get install prometheus)"
)


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, capture_output=True, text=True, cwd=cwd, timeout=60)


@pytest.mark.skipif(ANALYZE is None, reason="systemd-analyze is not installed (Debian: systemd)")
def test_the_systemd_unit_verifies(tmp_path: Path) -> None:
    unit = (SYSTEMD / "fleetlight.service").read_text()
    for line in ("Type=notify", "WatchdogSec=", "Restart=on-failure", "User=fleetlight"):
        assert f"\n{line}" in unit
    assert "--config /etc/fleetlight/serve.toml" in unit
    # verify checks that ExecStart's program exists: point it at this environment's
    here = shutil.which("fleetlight") or sys.executable
    local = tmp_path / "fleetlight.service"
    local.write_text(unit.replace("/opt/fleetlight/venv/bin/fleetlight", here))
    out = run(str(ANALYZE), "verify", str(local))
    problems = [
        line for line in (out.stdout + out.stderr).splitlines() if "fleetlight.service" in line
    ]
    assert out.returncode == 0, out.stdout + out.stderr
    assert not problems, problems


def test_the_units_config_file_is_a_service_config() -> None:
    file = load_service_file(SYSTEMD / "serve.toml")
    assert file.service.metrics == "127.0.0.1:9464"
    assert file.service.ready_within == 1.0
    env = (SYSTEMD / "fleetlight.env").read_text()
    assert "FLEETLIGHT_ARGS=--vda5050 mqtt://" in env


@needs_promtool
def test_the_alert_rules_and_the_scrape_config_load() -> None:
    assert PROMTOOL is not None
    rules = run(PROMTOOL, "check", "rules", str(PROMETHEUS / "fleetlight-alerts.yml"))
    assert rules.returncode == 0, rules.stdout + rules.stderr
    assert "SUCCESS: 5 rules found" in rules.stdout
    config = run(PROMTOOL, "check", "config", str(PROMETHEUS / "prometheus.yml"))
    assert config.returncode == 0, config.stdout + config.stderr


@needs_promtool
def test_the_alerts_fire_on_the_series_they_are_written_for() -> None:
    assert PROMTOOL is not None
    out = run(PROMTOOL, "test", "rules", "fleetlight-alerts-test.yml", cwd=DATA)
    assert out.returncode == 0, out.stdout + out.stderr
