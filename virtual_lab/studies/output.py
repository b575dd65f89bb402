"""Study output folders: everything is written to a temporary sibling folder and moved
into place only when the whole study has succeeded — a failed study leaves no partial
result files behind.

What in a study's output is not determined by its inputs (timings, the date, the host, the
executor) goes to one file, :data:`TIMINGS` (``timings.md``), and nowhere else: two runs of a
study with the same inputs and seed give byte-identical files except that one (and the files a
study declares as timing results, listed in it: speed-error measures time), so they compare with
``diff -r -x timings.md A B``.
"""

from __future__ import annotations

import os
import platform
import shutil
import socket
import tempfile
import time
from pathlib import Path

#: the one file of a study folder that is not determined by the study's inputs
TIMINGS = "timings.md"


class StudyOutput:
    """``with StudyOutput(dir) as out: out.path("table.csv")`` …; files appear in ``dir``
    only when the block ends without an exception."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.tmp: Path | None = None
        self.files: list[str] = []

    def __enter__(self):
        self.folder.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(dir=self.folder.parent, prefix=f".{self.folder.name}.tmp-"))
        return self

    def path(self, name: str) -> Path:
        self.files.append(name)
        return self.tmp / name

    def write_text(self, name: str, text: str) -> Path:
        p = self.path(name)
        p.write_text(text, encoding="utf-8")
        return p

    def write_csv(self, name: str, df) -> Path:
        p = self.path(name)
        df.to_csv(p, index=False)
        return p

    def savefig(self, name: str, fig) -> Path:
        p = self.path(name)
        fig.savefig(p, format="png", dpi=110)  # matplotlib's PNG metadata holds no date
        return p

    def write_timings(self, executor: str, lines=(), varies=()) -> Path:
        """Write :data:`TIMINGS`: the date, host, Python, executor and the study's ``lines``
        (timings); ``varies`` names the other files that depend on timings (none but
        speed-error's)."""
        others = ", ".join(varies) if varies else "none"
        head = ["# When, where and how fast this study ran (not determined by its inputs)", "",
                f"This is the one file of the folder that changes between two runs with the same inputs and seed; "
                f"other files that depend on timings: {others}. Compare two runs with "
                f"`diff -r -x {TIMINGS} A B`.", "",
                f"* date: {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}",
                f"* host: {socket.gethostname()} ({platform.platform()}, {os.cpu_count()} cores)",
                f"* python: {platform.python_version()}",
                f"* executor: {executor}", ""]
        return self.write_text(TIMINGS, "\n".join(head + list(lines)) + "\n")

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is None:
                self.folder.mkdir(parents=True, exist_ok=True)
                for name in self.files:
                    src = self.tmp / name
                    if src.exists():
                        os.replace(src, self.folder / name)
        finally:
            shutil.rmtree(self.tmp, ignore_errors=True)
        return False


def markdown_table(df, floatfmt="{:.4g}") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for _, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            cells.append(floatfmt.format(v) if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
