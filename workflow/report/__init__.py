"""Reporting: a study's tables (``hopper analyze``) and its results as one self-contained
HTML page (``hopper report``).

- :mod:`workflow.report.tables`: :func:`~workflow.report.tables.write_tables`, the CSV and
  Markdown tables of a cube;
- :mod:`workflow.report.page`: :func:`build_report`, :func:`write_report`;
- :mod:`workflow.report.markdown`: the Markdown subset of the tables, as HTML.
"""
from .page import FIGURE_CAPTIONS, REPORT_NAME, build_report, write_report

__all__ = ["FIGURE_CAPTIONS", "REPORT_NAME", "build_report", "write_report"]
