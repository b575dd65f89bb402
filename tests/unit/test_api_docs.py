"""docs/api.md is a notebook that runs: its python blocks are executed in order, in one
namespace, in a fresh working directory (its own asserts check the numbers it shows)."""

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

DOC = Path(__file__).resolve().parents[2] / "docs" / "api.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```", DOC.read_text(encoding="utf-8"), re.S | re.M)


def test_the_guide_has_its_examples():
    assert len(BLOCKS) >= 8
    text = "\n".join(BLOCKS)
    for call in ("vl.Specimen(", ".triaxial(", ".one_dimensional(", ".proportional(", ".path(", "to_pandas()",
                 ".plot(", "Specimen.hypothesis(", "vl.contact(", "vl.Rig.from_file(", "vl.run_protocol(",
                 "vl.read_record(", "vl.reduce("):
        assert call in text, f"docs/api.md shows no {call}"


def test_the_guide_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "docs_api"}
    for number, block in enumerate(BLOCKS, 1):
        try:
            exec(compile(block, f"docs/api.md (python block {number})", "exec"), namespace)
        except Exception as exc:
            exc.add_note(f"in docs/api.md python block {number}")
            raise
    assert (tmp_path / "loose-3d-triaxial.png").stat().st_size > 1000
    assert (tmp_path / "out" / "short.h5").exists()
