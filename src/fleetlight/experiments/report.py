"""The report of a sweep: the paper's three figures, tables, and a Markdown comparison.

``write_report(DIR)`` reads the finished trials of a results directory and writes to
``DIR/report/`` (or another directory):

    success_rate.png/.svg   Fig. 4 of the paper: success rate (%) vs robot count
    speed.png/.svg          Fig. 5: average speed (cells/step x 100)
    replans.png/.svg        Fig. 6: replans per run
    summary.csv             per (system, robot count): means and 95% CIs of the three metrics
    comparison.csv          per robot count: paired differences (bootstrap CI), McNemar's test
    collisions.csv          per (system, robot count): collision totals
    claims.csv              the paper's reported results beside ours, with verdicts
    report.md               all of it in words, with the figures
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from fleetlight.experiments.claims import (
    PAPER,
    RATIO_BAND,
    Claim,
    Verdict,
    check_claims,
    observations,
)
from fleetlight.experiments.plan import SEED_RULE
from fleetlight.experiments.store import ResultStore, atomic_write_text
from fleetlight.experiments.summary import METRICS, compare, summarise
from fleetlight.experiments.tables import load_tables
from fleetlight.sim.results import Mode

__all__ = ["ReportError", "ReportPaths", "write_report"]

H, D = Mode.HYBRID.value, Mode.DECENTRALIZED.value
BOOTSTRAP_RESAMPLES = 10_000


class ReportError(ValueError):
    """Nothing to report (no finished trials)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ReportPaths:
    out_dir: Path
    markdown: Path
    figures: tuple[Path, ...]
    tables: tuple[Path, ...]


def write_report(results_dir: Path, out_dir: Path | None = None) -> ReportPaths:
    """Write the figures, tables and ``report.md`` of the sweep in ``results_dir``.

    Raises StoreError if ``results_dir`` is not a results directory, ReportError if it holds
    no finished trial.
    """
    from fleetlight.viz.figures import metric_figure, save_figure  # matplotlib: only here

    store = ResultStore.existing(results_dir)
    trials, robots = load_tables(store)
    if trials.empty:
        raise ReportError(f"{results_dir} holds no finished trials yet")
    out = out_dir if out_dir is not None else results_dir / "report"
    out.mkdir(parents=True, exist_ok=True)

    summary = summarise(trials)
    comparison = compare(trials, robots, resamples=BOOTSTRAP_RESAMPLES)
    claims = check_claims(summary, comparison)

    figures: list[Path] = []
    reference = {
        Mode.HYBRID: [(8, PAPER.success_8_hybrid)],
        Mode.DECENTRALIZED: [(8, PAPER.success_8_decentralized)],
    }
    for m in METRICS:
        is_rate = m.name == "success_rate"
        fig = metric_figure(
            summary,
            name=m.name,
            label=m.label,
            title=m.title,
            bounds=(0.0, 100.0) if is_rate else (0.0, None),
            reference=reference if is_rate else None,
        )
        figures += save_figure(fig, out / m.name)

    collisions = _collisions_table(summary)
    claims_df = pd.DataFrame(
        [
            {
                "claim": c.claim_id,
                "paper": c.paper,
                "ours": c.ours,
                "verdict": c.verdict.value,
                "note": c.note,
            }
            for c in claims
        ]
    )
    tables = []
    for name, df in (
        ("summary", summary),
        ("comparison", comparison),
        ("collisions", collisions),
        ("claims", claims_df),
    ):
        p = out / f"{name}.csv"
        atomic_write_text(p, df.to_csv(index=False))
        tables.append(p)

    md = render_markdown(
        results_dir=results_dir,
        manifest=store.manifest,
        trials=trials,
        summary=summary,
        comparison=comparison,
        collisions=collisions,
        claims=claims,
        figure_names=[m.name for m in METRICS],
    )
    md_path = out / "report.md"
    atomic_write_text(md_path, md)
    return ReportPaths(out_dir=out, markdown=md_path, figures=tuple(figures), tables=tuple(tables))


def _collisions_table(summary: pd.DataFrame) -> pd.DataFrame:
    cols = [
        "mode",
        "n_robots",
        "trials",
        "collisions",
        "robot_collisions",
        "obstacle_collisions",
        "trials_with_collision",
    ]
    return summary[[c for c in cols if c in summary]].copy()


# -- Markdown ---------------------------------------------------------------------------------


def _f(x: object, digits: int = 1) -> str:
    try:
        v = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return "n/a"
    return "n/a" if math.isnan(v) else f"{v:.{digits}f}"


def _ci(row: pd.Series, name: str, digits: int = 1) -> str:
    mean, low, high = (_f(row[f"{name}_{k}"], digits) for k in ("mean", "low", "high"))
    return f"{mean} [{low}, {high}]"


def _p(p: float) -> str:
    if math.isnan(p):
        return "n/a"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


_VERDICT_MARK = {
    Verdict.AGREES: "agrees",
    Verdict.PARTLY: "partly",
    Verdict.DIFFERS: "**differs**",
    Verdict.UNTESTED: "not tested",
}

_FIG_CAPTIONS = {
    "success_rate": (
        "Success rate (robots reaching their goal within the timeout, %) against the number of"
        " robots; hollow markers: the paper's reported values at 8 robots (96% and 81%)."
    ),
    "speed": (
        "Average speed (cells per step x 100, the paper's pixels/step x 100), from the start"
        " until each robot reached its goal or timed out."
    ),
    "replans": "Global path replans per simulation run (all robots).",
}


def render_markdown(
    *,
    results_dir: Path,
    manifest: dict[str, object],
    trials: pd.DataFrame,
    summary: pd.DataFrame,
    comparison: pd.DataFrame,
    collisions: pd.DataFrame,
    claims: Sequence[Claim],
    figure_names: Sequence[str],
) -> str:
    """The report text (GitHub-flavoured Markdown), figures linked by relative path."""
    n_trials = len(trials)
    per_point = sorted({int(x) for x in summary["trials"]}) if not summary.empty else []
    counts = sorted({int(n) for n in trials["n_robots"]})
    modes = sorted({str(m) for m in trials["mode"]})
    versions = sorted({str(v) for v in trials["version"].dropna()})
    revs = sorted({str(v) for v in trials["git_rev"].dropna()})
    cfg_hash = str(manifest.get("config_hash", ""))[:12]
    timeout = _timeout(manifest)

    out: list[str] = ["# Virtual traffic lights: our simulation study beside the paper's", ""]
    out += [
        f"Results directory `{results_dir}`: {n_trials:,} simulations"
        f" ({_join(per_point)} trials per system and robot count), robot counts {_ranges(counts)},"
        f" systems: {', '.join(modes)}. fleetlight {_join(versions)}, git revision"
        f" {_join([r[:12] for r in revs])}; config `{cfg_hash}` (full config in"
        f" `{results_dir / 'config.toml'}`), timeout {timeout} s; seeds"
        f" `{SEED_RULE}` with base seed {manifest.get('base_seed')}, the same seed for both"
        " systems in each trial (paired design).",
        "",
        "The numbers below are whatever our simulation gives: nothing was tuned towards the"
        " paper's results. Where ours differ, the tables say by how much, and the notes suggest"
        " why; a suggestion is a hypothesis, not a finding.",
        "",
    ]
    if len(revs) > 1 or len(versions) > 1:
        out += [
            "> **Note:** these trials were run by more than one code revision"
            f" ({', '.join(r[:12] for r in revs)}); results of different revisions may not be"
            " comparable. Rerun into a fresh directory for a clean sweep.",
            "",
        ]
    if per_point and per_point != [50]:
        out += [
            f"> The paper ran 50 trials per point; this sweep ran {_join(per_point)}. With fewer"
            " trials, the intervals are wider and the verdicts less certain.",
            "",
        ]

    out += ["## The paper's results beside ours", ""]
    out += _table(
        ["Paper (Sec. 4.2)", "Ours", "Verdict"],
        [[c.paper, c.ours, _VERDICT_MARK[c.verdict]] for c in claims],
    )
    out += [""]
    notes = [c for c in claims if c.note]
    if notes:
        out += ["### Where we differ, by how much, and possibly why", ""]
        out += [f"- **{c.paper}** ({c.verdict.value}): {c.note}" for c in notes]
        out += [""]
    facts = observations(summary, comparison)
    if facts:
        out += ["### Observations", ""]
        out += [f"- {f}" for f in facts]
        out += [""]

    out += ["## Figures", ""]
    for k, name in enumerate(figure_names, start=1):
        out += [
            f"![{name}]({name}.png)",
            "",
            f"*Figure {k}. {_FIG_CAPTIONS.get(name, name)} Lines: mean over trials; shaded:"
            f" 95% confidence interval (Student t). Vector version: `{name}.svg`.*",
            "",
        ]

    out += ["## Per robot count", ""]
    out += _per_count(summary, comparison)
    out += [""]

    out += ["## Collisions", ""]
    out += _table(
        [
            "Robots",
            "System",
            "Runs",
            "Collisions",
            "Robot-robot",
            "Robot-obstacle",
            "Runs with any",
        ],
        [
            [
                str(int(r["n_robots"])),
                str(r["mode"]),
                str(int(r["trials"])),
                str(int(r.get("collisions", 0))),
                str(int(r.get("robot_collisions", 0))),
                str(int(r.get("obstacle_collisions", 0))),
                str(int(r.get("trials_with_collision", 0))),
            ]
            for _, r in collisions.sort_values(["n_robots", "mode"]).iterrows()
        ],
    )
    totals = collisions.groupby("mode")["collisions"].sum() if not collisions.empty else pd.Series()
    out += [
        "",
        "Totals: "
        + "; ".join(f"{m}: {int(v)}" for m, v in totals.items())
        + f" (the paper: {PAPER.collisions} in {PAPER.runs:,} runs). A collision is one contact"
        " event: two robots' centres closer than one diameter, or a robot's disc over an occupied"
        " cell, counted once per contact.",
        "",
    ]

    out += ["## Method", ""]
    out += [
        "- **Protocol** (paper Sec. 4.1): random starts and goals at least 75% of the map width"
        " apart on the 50 x 50 world with 4 x 4 pillars; each trial is run once per system on"
        " the same scenario (same starts, goals and replanning patience).",
        "- **Success rate** per trial = robots that reached the goal / robots; the figure shows"
        " the mean over trials (equal to the pooled rate, since every trial of a point has the"
        " same robot count). **Speed** per trial = mean over robots of distance / steps, steps"
        " counted until the robot's goal or the timeout. **Replans** = all robots' replans in"
        " the run.",
        "- **Confidence intervals** of means: Student t, 95%, over the trials of a point.",
        f"- **Paired bootstrap**: the Hybrid minus Decentralized difference per trial (same"
        f" seed), {BOOTSTRAP_RESAMPLES:,} resamples of trial pairs, percentile 95% interval;"
        " the resampling seed is fixed per robot count, so the report is reproducible.",
        '- **McNemar\'s exact test**: per robot, "reached its goal" under each system, paired by'
        " (seed, robot index): the same robot with the same start and goal; the two-sided"
        " binomial test (scipy.stats.binomtest) on the discordant pairs. The robots of one trial"
        " are not independent of each other, so read its p-value as indicative; ten counts are"
        " tested without correction for multiple comparisons.",
        '- **Verdicts** are mechanical: a reported number "agrees" when it lies inside our 95%'
        f" CI; the replan ratio agrees within {RATIO_BAND[0]:g}-{RATIO_BAND[1]:g}x; orderings"
        ' ("Hybrid above Decentralized") compare means, and "above at every count" differs'
        " when Hybrid is clearly below anywhere (paired CI under 0) or above at fewer than half"
        ' the counts; "partly" means some counts or the direction agree but not the rest.',
        '- The paper\'s captions say "500 trials" per point: that is 50 trials x 10 robot'
        " counts per system; each point is 50 trials.",
        "",
        "Tables: `summary.csv`, `comparison.csv`, `collisions.csv`, `claims.csv` in this"
        " directory; per-trial and per-robot data in the results directory (`trials.parquet`,"
        " `robots.parquet`, CSV beside them).",
        "",
    ]
    return "\n".join(out)


def _per_count(summary: pd.DataFrame, comparison: pd.DataFrame) -> list[str]:
    by = {(str(r["mode"]), int(r["n_robots"])): r for _, r in summary.iterrows()}
    comp = {int(r["n_robots"]): r for _, r in comparison.iterrows()}
    ns = sorted({n for _, n in by})
    rows = []
    for n in ns:
        h, d, c = by.get((H, n)), by.get((D, n)), comp.get(n)
        cell = {
            "h": _ci(h, "success_rate") if h is not None else "-",
            "d": _ci(d, "success_rate") if d is not None else "-",
        }
        if c is not None:
            diff = (
                f"{_f(c['d_success_rate'])} [{_f(c['d_success_rate_low'])},"
                f" {_f(c['d_success_rate_high'])}]"
            )
            mc = f"{_p(float(c['mcnemar_p']))} ({int(c['only_a'])} / {int(c['only_b'])})"
        else:
            diff, mc = "-", "-"
        speed = " / ".join(_f(r["speed_mean"], 2) if r is not None else "-" for r in (h, d))
        replans = " / ".join(_f(r["replans_mean"], 2) if r is not None else "-" for r in (h, d))
        trials = " / ".join(str(int(r["trials"])) if r is not None else "-" for r in (h, d))
        rows.append([str(n), trials, cell["h"], cell["d"], diff, mc, speed, replans])
    return _table(
        [
            "Robots",
            "Trials H / D",
            "Success % Hybrid [95% CI]",
            "Success % Decentralized [95% CI]",
            "Difference H - D, points [paired bootstrap 95% CI]",
            "McNemar p (reached: H only / D only)",
            "Speed x100 H / D",
            "Replans H / D",
        ],
        rows,
    )


def _timeout(manifest: dict[str, object]) -> str:
    cfg = manifest.get("config")
    if isinstance(cfg, dict) and "timeout" in cfg:
        return f"{float(cfg['timeout']):g}"
    return "?"


def _join(items: Sequence[object]) -> str:
    return ", ".join(str(i) for i in items) if items else "?"


def _ranges(ns: Sequence[int]) -> str:
    """``[1, 2, 3, 5]`` -> ``"1-3, 5"``."""
    parts: list[str] = []
    start = prev = None
    for n in ns:
        if start is None:
            start = prev = n
        elif prev is not None and n == prev + 1:
            prev = n
        else:
            parts.append(f"{start}-{prev}" if start != prev else f"{start}")
            start = prev = n
    if start is not None:
        parts.append(f"{start}-{prev}" if start != prev else f"{start}")
    return ", ".join(parts)
