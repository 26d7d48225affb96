"""The report of a sweep: figures, tables, and a Markdown comparison with the paper.

``write_report(DIR)`` reads the finished trials of a results directory (or only those of one
plan) and writes to ``DIR/report/`` (or another directory):

    success_rate.png/.svg   Fig. 4 of the paper: success rate (%) vs robot count
    speed.png/.svg          Fig. 5: average speed (cells/step x 100)
    replans.png/.svg        Fig. 6: patience replans per run
    stop_time.png/.svg      seconds held at STOP per robot (systems with a coordinator)
    zone_size.png/.svg      the largest zone of a run, in robots (systems with a coordinator)
    summary.csv             per (system, robot count): means and 95% CIs, contacts by kind,
                            deadlocks, requested replans, zone sizes
    comparison.csv          per pair of systems and robot count: paired differences
                            (bootstrap CI), McNemar's test
    collisions.csv          per (system, robot count): contacts by kind, runs with each
    claims.csv              the paper's reported results beside ours, with verdicts
    report.md               all of it in words, with the figures

Every system of the sweep appears in the figures and tables; the paper's claims compare only
the paper's two systems (``hybrid-paper`` and ``decentralized``). A lifelong sweep
(``experiment --map ... --lifelong``) gets its own figures and tables instead: throughput, task
times, STOP share and contacts against fleet size (:mod:`fleetlight.experiments.lifelong_report`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from fleetlight.experiments.claims import PAPER, check_claims
from fleetlight.experiments.coverage import Coverage, coverage, pairs_present
from fleetlight.experiments.lifelong_report import is_lifelong, write_lifelong_report
from fleetlight.experiments.markdown import render_markdown
from fleetlight.experiments.plan import DECENTRALIZED, HYBRID_PAPER, SweepPlan, System
from fleetlight.experiments.store import ResultStore, atomic_write_text
from fleetlight.experiments.summary import FIGURE_METRICS, compare_pairs, summarise
from fleetlight.experiments.tables import load_tables

__all__ = ["BOOTSTRAP_RESAMPLES", "ReportError", "ReportPaths", "write_report"]

BOOTSTRAP_RESAMPLES = 10_000


class ReportError(ValueError):
    """Nothing to report (no finished trials, or none of the plan's)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ReportPaths:
    out_dir: Path
    markdown: Path
    figures: tuple[Path, ...]
    tables: tuple[Path, ...]
    coverage: Coverage
    """Which trials the report covers, and what is wrong with the design if anything."""


def write_report(
    results_dir: Path,
    out_dir: Path | None = None,
    *,
    plan: SweepPlan | None = None,
    resamples: int = BOOTSTRAP_RESAMPLES,
) -> ReportPaths:
    """Write the figures, tables and ``report.md`` of the sweep in ``results_dir``.

    With ``plan``, the report covers exactly that plan's trials (and says how many others the
    directory holds); without, every trial in the directory, checked against the plans its
    manifest records. Raises StoreError if ``results_dir`` is not a results directory,
    ReportError if it holds no finished trial (of the plan).
    """
    store = ResultStore.existing(results_dir)
    trials, robots = load_tables(store)
    if trials.empty:
        raise ReportError(f"{results_dir} holds no finished trials yet")
    if plan is not None:
        keys = plan.keys()
        inside = trials["key"].isin(keys)
        outside = int((~inside).sum())
        trials = trials[inside].reset_index(drop=True)
        robots = robots[robots["key"].isin(keys)].reset_index(drop=True)
        if trials.empty:
            raise ReportError(f"{results_dir} holds none of the plan's trials yet")
        cov = coverage(trials, planned=keys, outside=outside, scope="the trials of this command")
    else:
        planned = store.planned_keys() or None
        cov = coverage(trials, planned=planned)
    out = out_dir if out_dir is not None else results_dir / "report"
    out.mkdir(parents=True, exist_ok=True)

    if is_lifelong(trials):
        md_path, figs, tabs = write_lifelong_report(
            manifest=store.manifest, trials=trials, coverage=cov, out=out, resamples=resamples
        )
        return ReportPaths(out_dir=out, markdown=md_path, figures=figs, tables=tabs, coverage=cov)

    summary = summarise(trials)
    pairs = [(System.parse(a), System.parse(b)) for a, b in pairs_present(cov.systems)]
    comparison = compare_pairs(trials, robots, pairs, resamples=resamples)
    claims = check_claims(summary, comparison)

    figures = _figures(summary, out)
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
        claims=claims,
        coverage=cov,
        figure_names=[p.stem for p in figures if p.suffix == ".png"],
        resamples=resamples,
    )
    md_path = out / "report.md"
    atomic_write_text(md_path, md)
    return ReportPaths(
        out_dir=out, markdown=md_path, figures=tuple(figures), tables=tuple(tables), coverage=cov
    )


def _figures(summary: pd.DataFrame, out: Path) -> list[Path]:
    from fleetlight.viz.figures import metric_figure, save_figure  # matplotlib: only here

    systems = [str(s) for s in summary["system"].unique()]
    with_coordinator = [s for s in systems if s != DECENTRALIZED.name]
    reference = {
        HYBRID_PAPER.name: [(8, PAPER.success_8_hybrid)],
        DECENTRALIZED.name: [(8, PAPER.success_8_decentralized)],
    }
    paths: list[Path] = []
    for m in FIGURE_METRICS:
        shown = with_coordinator if m.coordinator_only else systems
        if not shown or summary[summary["system"].isin(shown)][f"{m.name}_mean"].isna().all():
            continue  # e.g. zone sizes of a sweep recorded before they existed
        is_rate = m.name == "success_rate"
        fig = metric_figure(
            summary,
            name=m.name,
            label=m.label,
            title=m.title,
            band=m.band,
            bounds=(0.0, 100.0) if is_rate else (0.0, None),
            reference={k: v for k, v in reference.items() if k in shown} if is_rate else None,
            systems=shown,
        )
        paths += save_figure(fig, out / m.name)
    return paths


def _collisions_table(summary: pd.DataFrame) -> pd.DataFrame:
    cols = [
        "system",
        "n_robots",
        "trials",
        "collisions",
        "robot_collisions",
        "obstacle_collisions",
        "trials_with_collision",
        "trials_with_robot_contact",
        "trials_with_obstacle_contact",
    ]
    return summary[[c for c in cols if c in summary]].copy()
