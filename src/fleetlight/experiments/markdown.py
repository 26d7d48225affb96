"""The text of ``report.md``: one function per section, from the report's tables.

Sections: what the report covers (and what is wrong with the design, if anything), the
paper's claims beside ours (its two systems only), the figures, the paper's systems per
robot count, the precedence policy beside both others, every system per robot count, safety
(contacts by kind), and the method.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import pandas as pd

from fleetlight.experiments.claims import ERRATIC_FACTOR, RATIO_BAND, Claim, Verdict
from fleetlight.experiments.claims import observations as claim_observations
from fleetlight.experiments.coverage import Coverage, ranges
from fleetlight.experiments.markdown_format import _ci, _diff, _f, _i, _join, _p, _rows, _table
from fleetlight.experiments.markdown_safety import _safety, _signals
from fleetlight.experiments.plan import (
    DECENTRALIZED,
    GUIDED,
    HYBRID_PAPER,
    HYBRID_PRECEDENCE,
    SEED_RULE,
)

__all__ = ["FIGURE_CAPTIONS", "render_markdown"]

H, P, D = HYBRID_PAPER.name, HYBRID_PRECEDENCE.name, DECENTRALIZED.name

FIGURE_CAPTIONS = {
    "success_rate": (
        "Success rate (robots reaching their goal within the timeout, %) against the number of"
        " robots; large hollow markers: the paper's reported values at 8 robots (96% and 81%)."
        " Shaded: the Wilson score 95% interval of the robots of a point, pooled over its"
        " trials (it stays within 0-100%)."
    ),
    "speed": (
        "Average speed (cells per step x 100, the paper's pixels/step x 100), from the start"
        " until each robot reached its goal or timed out. Shaded: 95% CI of the mean over"
        " trials (Student t)."
    ),
    "replans": (
        "Patience replans per simulation run (all robots; a robot replans after being stuck"
        " for its patience; replans the coordinator asks for are not counted here). Shaded:"
        " 95% CI of the mean over trials (Student t)."
    ),
    "stop_time": (
        "Seconds each robot was held at a STOP, mean over robots and trials; systems with a"
        " coordinator. Shaded: 95% CI of the mean over trials (Student t)."
    ),
    "zone_size": (
        "The largest zone of a run (most robots in one zone at any step), mean over trials;"
        " systems with a coordinator. Shaded: 95% CI of the mean over trials (Student t)."
    ),
}

SYSTEM_TEXT = {
    H: "the paper's system: the coordinator with the paper's policy (per transitive cluster,"
    " robots queued by distance to the zone centre)",
    P: "the coordinator with the precedence policy (local zones, a passing order kept per"
    " conflict, robots held at their critical points, deadlocks found and repaired)",
    D: "no coordinator: the robots' own DWA and LIDAR only",
}


def describe_system(system: str) -> str:
    """A system's one-line description for reports; ``...-guided``: the same system with
    traffic-flow guidance."""
    suffix = f"-{GUIDED}"
    base = system.removesuffix(suffix)
    text = SYSTEM_TEXT.get(base, "a system this report does not describe")
    if system.endswith(suffix) and base in SYSTEM_TEXT:
        text += (
            ", with traffic-flow guidance (the fleet's planned flows, priced into each robot's A*)"
        )
    return text


_VERDICT_MARK = {
    Verdict.AGREES: "agrees",
    Verdict.PARTLY: "partly",
    Verdict.DIFFERS: "**differs**",
    Verdict.UNTESTED: "not tested",
}


def _pair(comparison: pd.DataFrame, a: str, b: str) -> dict[int, dict[str, object]]:
    if comparison.empty or "a" not in comparison:
        return {}
    g = comparison[(comparison["a"] == a) & (comparison["b"] == b)]
    return {int(r["n_robots"]): {str(k): v for k, v in r.items()} for _, r in g.iterrows()}


# -- sections -----------------------------------------------------------------------------------


def _header(
    results_dir: Path, manifest: Mapping[str, object], trials: pd.DataFrame, cov: Coverage
) -> list[str]:
    versions = sorted({str(v) for v in trials["version"].dropna()}) if "version" in trials else []
    revs = sorted({str(v) for v in trials["git_rev"].dropna()}) if "git_rev" in trials else []
    runs = manifest.get("runs")
    sources = {
        str(r.get("git_source"))
        for r in (runs if isinstance(runs, list) else [])
        if isinstance(r, dict) and r.get("git_source")
    }
    source = (
        " (of the working directory's checkout, which need not be the installed code)"
        if sources == {"working directory"}
        else ""
    )
    cfg_hash = str(manifest.get("config_hash", ""))[:12]
    out = ["# Virtual traffic lights: our simulation study beside the paper's", ""]
    out += [
        f"Results directory `{results_dir}`. {cov.summary()} fleetlight {_join(versions)},"
        f" git revision {_join([r[:12] for r in revs])}{source}; config `{cfg_hash}` (full"
        f" config in `{results_dir / 'config.toml'}`), timeout {_timeout(manifest)} s; seeds"
        f" `{SEED_RULE}` with base seed {manifest.get('base_seed')}, the same seed in every"
        " system for each trial (paired design).",
        "",
    ]
    out += [f"- **{s}**: {describe_system(s)}." for s in cov.systems]
    out += [
        "",
        "The paper (Gupta et al., *Virtual Traffic Lights for Multi-Robot Navigation:"
        " Decentralized Planning with Centralized Conflict Resolution*)"
        " compares its hybrid system with a decentralized one; its claims below are checked"
        " against hybrid-paper and decentralized only. The numbers are whatever our simulation"
        " gives: nothing was tuned towards the paper's results. Where ours differ, the tables"
        " say by how much, and the notes suggest why; a suggestion is a hypothesis, not a"
        " finding.",
        "",
    ]
    return out


def _warnings(cov: Coverage, trials: pd.DataFrame) -> list[str]:
    notes = cov.warnings()
    revs = {str(v) for v in trials["git_rev"].dropna()} if "git_rev" in trials else set()
    versions = {str(v) for v in trials["version"].dropna()} if "version" in trials else set()
    if len(revs) > 1 or len(versions) > 1:
        notes.append(
            "**Mixed code:** these trials were run by more than one code revision"
            f" ({', '.join(sorted(r[:12] for r in revs))}); results of different revisions may"
            " not be comparable. Rerun into a fresh directory for a clean sweep."
        )
    per = sorted(set(cov.per_point.values()))
    if per and per != [50]:
        notes.append(
            f"The paper ran 50 trials per point; this report has {_join(per)}. With fewer"
            " trials, the intervals are wider and the verdicts less certain."
        )
    out: list[str] = []
    for n in notes:
        out += [f"> {n}", ""]
    return out


def _claims(
    claims: Sequence[Claim], summary: pd.DataFrame, comparison: pd.DataFrame, systems: Sequence[str]
) -> list[str]:
    out = ["## The paper's results beside ours", ""]
    if H not in systems or D not in systems:
        out += [
            "Not tested: the paper's claims compare hybrid-paper with decentralized, and this"
            f" report covers {', '.join(systems)}.",
            "",
        ]
        return out
    out += _table(
        ["Paper (Sec. 4.2)", "Ours (hybrid-paper vs decentralized)", "Verdict"],
        [[c.paper, c.ours, _VERDICT_MARK[c.verdict]] for c in claims],
    )
    out += [""]
    notes = [c for c in claims if c.note]
    if notes:
        out += ["### Where we differ, by how much, and possibly why", ""]
        out += [f"- **{c.paper}** ({c.verdict.value}): {c.note}" for c in notes]
        out += [""]
    facts = claim_observations(summary, comparison)
    if facts:
        out += ["### Observations", ""]
        out += [f"- {f}" for f in facts]
        out += [""]
    return out


def _figures(names: Sequence[str]) -> list[str]:
    out = ["## Figures", ""]
    for k, name in enumerate(names, start=1):
        out += [
            f"![{name}]({name}.png)",
            "",
            f"*Figure {k}. {FIGURE_CAPTIONS.get(name, name)} Lines: mean over trials."
            f" Vector version: `{name}.svg`.*",
            "",
        ]
    return out


def _paper_per_count(summary: pd.DataFrame, comparison: pd.DataFrame) -> list[str]:
    by, comp = _rows(summary), _pair(comparison, H, D)
    ns = sorted({n for s, n in by if s in (H, D)})
    if not any((H, n) in by and (D, n) in by for n in ns):
        return []
    rows = []
    for n in ns:
        h, d, c = by.get((H, n)), by.get((D, n)), comp.get(n)
        diff = _diff(c, "success_rate") if c else "-"
        mc = f"{_p(c['mcnemar_p'])} ({_i(c['only_a'])} / {_i(c['only_b'])})" if c else "-"
        pair = (h, d)
        rows.append(
            [
                str(n),
                " / ".join(_i(r["trials"]) if r else "-" for r in pair),
                _ci(h, "success_rate") if h else "-",
                _ci(d, "success_rate") if d else "-",
                diff,
                mc,
                " / ".join(_f(r["speed_mean"], 2) if r else "-" for r in pair),
                " / ".join(_f(r["replans_mean"], 2) if r else "-" for r in pair),
                " / ".join(_i(r.get("robot_collisions")) if r else "-" for r in pair),
                " / ".join(_i(r.get("obstacle_collisions")) if r else "-" for r in pair),
            ]
        )
    return [
        "## Per robot count: the paper's systems",
        "",
        *_table(
            [
                "Robots",
                "Trials H / D",
                "Success % hybrid-paper [Wilson 95% CI]",
                "Success % decentralized [Wilson 95% CI]",
                "Difference H - D, points [paired bootstrap 95% CI]",
                "McNemar p (reached: H only / D only)",
                "Speed x100 H / D",
                "Patience replans H / D",
                "Robot-robot contacts H / D",
                "Robot-obstacle contacts H / D",
            ],
            rows,
        ),
        "",
    ]


def _precedence(comparison: pd.DataFrame, systems: Sequence[str]) -> list[str]:
    others = [s for s in (H, D) if s in systems]
    if P not in systems or not others:
        return []
    out = [
        "## The precedence policy beside both others",
        "",
        "Paired by trial (same seed) and, for McNemar's test, by robot; differences are"
        " hybrid-precedence minus the other system, with paired bootstrap 95% intervals.",
        "",
    ]
    for other in others:
        comp = _pair(comparison, P, other)
        if not comp:
            continue
        rows = [
            [
                str(n),
                _i(c["pairs"]),
                _diff(c, "success_rate"),
                f"{_p(c['mcnemar_p'])} ({_i(c['only_a'])} / {_i(c['only_b'])})",
                _diff(c, "speed", 2),
                _diff(c, "replans", 2),
                _diff(c, "stop_time", 2),
                _diff(c, "robot_contacts", 2),
                _diff(c, "obstacle_contacts", 2),
            ]
            for n, c in sorted(comp.items())
        ]
        ahead = [n for n, c in comp.items() if float(str(c["d_success_rate_low"])) > 0]
        behind = [n for n, c in comp.items() if float(str(c["d_success_rate_high"])) < 0]
        out += [f"### hybrid-precedence against {other}", ""]
        out += _table(
            [
                "Robots",
                "Pairs",
                "Success, points",
                f"McNemar p (reached: precedence only / {other} only)",
                "Speed x100",
                "Patience replans",
                "STOP s per robot",
                "Robot-robot contacts per run",
                "Robot-obstacle contacts per run",
            ],
            rows,
        )
        out += [
            "",
            f"Success rate clearly different (interval excludes 0): precedence ahead at"
            f" {ranges(ahead) or 'none'}, behind at {ranges(behind) or 'none'}; at the other"
            " counts the two cannot be told apart with these trials.",
            "",
        ]
    return out


def _every_system(summary: pd.DataFrame) -> list[str]:
    rows = []
    for (s, n), r in sorted(_rows(summary).items(), key=lambda kv: (kv[0][1], kv[0][0])):
        coord = s != D
        zone = f"{_f(r.get('zone_size_mean'))} ({_i(r.get('zone_size_max'))})" if coord else "-"
        rows.append(
            [
                str(n),
                s,
                _i(r["trials"]),
                _ci(r, "success_rate"),
                _f(r.get("speed_mean"), 2),
                _f(r.get("replans_mean"), 2),
                _f(r.get("requested_replans_mean"), 2) if coord else "-",
                _f(r.get("stop_time_mean"), 2) if coord else "-",
                zone,
                _i(r.get("deadlocks")),
                _i(r.get("coordinator_deadlocks")) if coord else "-",
                _i(r.get("robot_collisions")),
                _i(r.get("obstacle_collisions")),
            ]
        )
    return [
        "## Every system per robot count",
        "",
        *_table(
            [
                "Robots",
                "System",
                "Runs",
                "Success % [Wilson 95% CI]",
                "Speed x100",
                "Patience replans / run",
                "Requested replans / run",
                "STOP s per robot",
                "Largest zone: mean (max)",
                "Deadlock events",
                "Coordinator deadlocks",
                "Robot-robot contacts",
                "Robot-obstacle contacts",
            ],
            rows,
        ),
        "",
        "Patience replans: a robot stuck for its patience (3-6 s) plans again. Requested"
        " replans: the coordinator asked a robot to plan again (deadlock repair); counted apart."
        " Deadlock events: every unfinished robot stood still for longer than"
        " `deadlock_after`. Coordinator deadlocks: cycles of robots waiting on each other that"
        " the coordinator found and repaired. n/a: not recorded by the code that ran the trials.",
        "",
    ]


def _method(resamples: int) -> list[str]:
    return [
        "## Method",
        "",
        "- **Protocol** (paper Sec. 4.1): random starts and goals at least 75% of the map width"
        " apart on the 50 x 50 world with 4 x 4 pillars; each trial is run once per system on"
        " the same scenario (same starts, goals and replanning patience).",
        "- **Success rate** per point = robots that reached the goal / robots, pooled over the"
        " point's trials (equal to the mean of the trials' rates, since every trial of a point"
        " has the same robot count). **Speed** per trial = mean over robots of distance /"
        " steps, steps counted until the robot's goal or the timeout. **Replans** = all robots'"
        " patience replans in the run; replans the coordinator requests are counted apart.",
        "- **Intervals**: success rates, the Wilson score 95% interval of the point's robots"
        " (it stays within 0-100% and is not degenerate at 100%; it treats the robots of a trial"
        " as independent, so read it as slightly narrow); other means, the Student t 95%"
        " interval over the trials of a point.",
        f"- **Paired bootstrap**: the difference between two systems per trial (same seed),"
        f" {resamples:,} resamples of trial pairs, percentile 95% interval; the resampling seed"
        " is fixed per robot count, so the report is reproducible.",
        '- **McNemar\'s exact test**: per robot, "reached its goal" under each system, paired by'
        " (seed, robot index): the same robot with the same start and goal; the two-sided"
        " binomial test (scipy.stats.binomtest) on the discordant pairs. The robots of one trial"
        " are not independent of each other, so read its p-value as indicative; the counts are"
        " tested without correction for multiple comparisons.",
        '- **Verdicts** are mechanical: a reported number "agrees" when it lies inside our 95%'
        f" interval; the replan ratio agrees within {RATIO_BAND[0]:g}-{RATIO_BAND[1]:g}x;"
        ' orderings ("Hybrid above Decentralized") compare means, and "above at every count"'
        " differs when Hybrid is clearly below anywhere (paired CI under 0) or above at fewer"
        ' than half the counts; "erratic at 9-10 robots" agrees when the between-trial'
        f" standard deviation of Hybrid's success rate there is at least {ERRATIC_FACTOR:g}x"
        ' that at 2-8 robots; "partly" means some counts or the direction agree but not the'
        " rest.",
        '- The paper\'s captions say "500 trials" per point: that is 50 trials x 10 robot'
        " counts per system; each point is 50 trials.",
        "",
        "Tables: `summary.csv`, `comparison.csv`, `collisions.csv`, `claims.csv` in this"
        " directory; per-trial and per-robot data in the results directory (`trials.parquet`,"
        " `robots.parquet`, CSV beside them).",
        "",
    ]


def _timeout(manifest: Mapping[str, object]) -> str:
    cfg = manifest.get("config")
    if isinstance(cfg, dict) and "timeout" in cfg:
        return f"{float(cfg['timeout']):g}"
    return "?"


def render_markdown(
    *,
    results_dir: Path,
    manifest: Mapping[str, object],
    trials: pd.DataFrame,
    summary: pd.DataFrame,
    comparison: pd.DataFrame,
    claims: Sequence[Claim],
    coverage: Coverage,
    figure_names: Sequence[str],
    resamples: int,
) -> str:
    """The report text (GitHub-flavoured Markdown), figures linked by relative path."""
    systems = coverage.systems
    out = _header(results_dir, manifest, trials, coverage)
    out += _warnings(coverage, trials)
    out += _claims(claims, summary, comparison, systems)
    out += _figures(figure_names)
    out += _paper_per_count(summary, comparison)
    out += _precedence(comparison, systems)
    out += _every_system(summary)
    out += _signals(summary)
    out += _safety(summary)
    out += _method(resamples)
    return "\n".join(out)
