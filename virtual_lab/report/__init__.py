"""virtual_lab.report: the run report as one self-contained HTML page a person reads.

``write_report(run_or_record, out_dir, units="us", reduction=None)`` writes a folder with
``index.html`` (figures embedded as SVG, tables as HTML, no script, nothing fetched), the tables
for people in the report's unit system (``recorded_cycles.csv``, ``readings.csv``, ...) and the
machine tables of the reduction in SI (``reduction/``).  It reads the run file only, so ``run``,
``reduce --out`` and ``virtual-lab report`` make the same page; the plots are chosen by the test
(:mod:`.content`).  docs/report.md shows what is on the page for each kind of test.

- :func:`write_report` -> :class:`Report` (``.index``, ``.files``, ``.summary_text()``)
- :data:`UNIT_SYSTEMS`, :class:`DisplayUnits` (:mod:`.units`)
- modules: :mod:`.content` (what the report holds), :mod:`.figures` and :mod:`.strip` (plots, drawn
  as SVG by :mod:`.svg`), :mod:`.tables` (HTML, CSV, terminal), :mod:`.page` (the HTML),
  :mod:`.writer` (the folder)
"""

from .units import UNIT_SYSTEMS, DisplayUnits, display_units

#: loaded from :mod:`.writer` on first use (PEP 562): the units alone (``run`` needs them before
#: the run) do not import the writer's pandas
_FROM_WRITER = ("INDEX", "Report", "default_folder", "write_report")


def __getattr__(name):
    if name in _FROM_WRITER:
        from . import writer

        return getattr(writer, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["write_report", "Report", "default_folder", "INDEX", "UNIT_SYSTEMS", "DisplayUnits", "display_units"]
