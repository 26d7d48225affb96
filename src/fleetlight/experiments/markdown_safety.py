"""The report's sections on how safe and how steady the coordination was: the signals
(STOP episodes and short STOPs, where the trials recorded them) and the contacts."""

from __future__ import annotations

import math

import pandas as pd

from fleetlight.experiments.claims import PAPER
from fleetlight.experiments.coverage import ranges
from fleetlight.experiments.markdown_format import _f, _i, _number, _rows, _table
from fleetlight.experiments.plan import DECENTRALIZED
from fleetlight.experiments.stats import wilson

D = DECENTRALIZED.name


def _signals(summary: pd.DataFrame) -> list[str]:
    """How steady the signals were, for the systems with a coordinator; nothing when no
    trial recorded it (sweeps from before the counts existed)."""
    by = {k: r for k, r in _rows(summary).items() if k[0] != D}
    rows = []
    for (s, n), r in sorted(by.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        episodes, short = _number(r.get("stop_episodes")), _number(r.get("short_stops"))
        if math.isnan(episodes):
            continue
        runs = _number(r["trials"])
        share = 100 * short / episodes if episodes > 0 else math.nan
        rows.append(
            [
                str(n),
                s,
                _i(r["trials"]),
                _f(_number(r.get("signal_changes")) / runs, 1),
                _f(episodes / runs, 1),
                _i(short),
                _f(share, 1),
            ]
        )
    if not rows:
        return []
    return [
        "## Signals: STOP episodes and short STOPs",
        "",
        *_table(
            [
                "Robots",
                "System",
                "Runs",
                "Signal changes / run",
                "STOP episodes / run",
                "STOPs under 1 s",
                "Under 1 s, % of episodes",
            ],
            rows,
        ),
        "",
        "A STOP episode is a STOP after a GO, until the next GO (the STOP a robot gets"
        " before its first GO is not one; a robot at its goal is not counted). A STOP under"
        " 1 s is a pulse: on a real robot, a jerk through its velocity mux or a pause and"
        " resume to an AGV.",
        "",
    ]


def _safety(summary: pd.DataFrame) -> list[str]:
    by = _rows(summary)
    rows = [
        [
            str(n),
            s,
            _i(r["trials"]),
            _i(r.get("robot_collisions")),
            _i(r.get("obstacle_collisions")),
            _i(r.get("trials_with_robot_contact")),
            _i(r.get("trials_with_obstacle_contact")),
        ]
        for (s, n), r in sorted(by.items(), key=lambda kv: (kv[0][1], kv[0][0]))
    ]
    out = ["## Safety: contacts", ""]
    out += _table(
        [
            "Robots",
            "System",
            "Runs",
            "Robot-robot contacts",
            "Robot-obstacle contacts",
            "Runs with a robot-robot contact",
            "Runs with a robot-obstacle contact",
        ],
        rows,
    )
    out += [""]
    for s in sorted({s for s, _ in by}):
        g = summary[summary["system"] == s]
        runs = int(g["trials"].sum())
        anyc = int(g["trials_with_collision"].sum())
        low, high = wilson(anyc, runs)
        out.append(
            f"- **{s}**: {runs:,} runs at {ranges(int(n) for n in g['n_robots'])} robots;"
            f" {_i(g['robot_collisions'].sum())} robot-robot and"
            f" {_i(g['obstacle_collisions'].sum())} robot-obstacle contacts; runs with any"
            f" contact: {anyc:,} ({_f(100 * anyc / runs, 2)}%, Wilson 95% CI"
            f" {_f(100 * low, 2)}-{_f(100 * high, 2)}%)."
        )
    out += [
        "",
        f"The paper reports {PAPER.collisions} collisions in {PAPER.runs:,} runs. A contact is one"
        " event: two robots' centres closer than one diameter (robot-robot), or a robot's disc"
        " over an occupied cell (robot-obstacle), counted once per contact.",
        "",
    ]
    return out
