"""Recording -> summary.json, timeseries.npz/.csv, figures/*.png, report.md.

Reproduces the paper's Figs 6-21 and checks Theorem 1's invariants for one run.
"""

from __future__ import annotations

from pathlib import Path

from .recording import Recording, load_npz, save_npz, write_timeseries_csv
from .summary import SCHEMA, summarize, write_summary


def write_all(rec: Recording, out_dir: str | Path, extra_sections=None,
              extra_summary: dict | None = None,
              title: str = "swarmctl run report") -> dict:
    """Write summary.json, timeseries.npz, timeseries.csv, figures/*.png and report.md
    (headed ``title``) into ``out_dir``; returns the summary dict. ``extra_summary``: more
    top-level keys of summary.json that the recording does not hold (e.g. a run's pacing)."""
    from .figures import write_figures  # matplotlib imported only when figures are drawn
    from .report_md import write_report

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(rec)
    if extra_summary:
        from .summary import json_safe
        summary.update(json_safe(extra_summary))
    write_summary(rec, out / "summary.json", summary)
    rec.save_npz(out / "timeseries.npz")
    write_timeseries_csv(rec, out / "timeseries.csv")
    figs = write_figures(rec, out / "figures", summary["connectivity"]["lost_edges"])
    write_report(rec, summary, figs, out, extra_sections, title)
    return summary


__all__ = ["Recording", "summarize", "write_all", "write_summary", "save_npz", "load_npz",
           "write_timeseries_csv", "SCHEMA"]
