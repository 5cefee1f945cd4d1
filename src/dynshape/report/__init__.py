"""The report of a study: ``report.md``, ``summary.json``, the figures; the only matplotlib importers.

Importing this package does not import matplotlib; :func:`write_report` does, when it draws.
"""

from dynshape.report.markdown import DEFAULT_OUT, write_report

__all__ = ["DEFAULT_OUT", "write_report"]
