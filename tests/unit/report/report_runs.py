"""Small runs of each kind of test for the report tests (a module with a unique name, not
conftest, so that ``from report_runs import ...`` cannot pick up another folder's helpers).

Each is a short protocol run through the replay engine: ``repetitive`` on the realistic rig
(rigs/tti-1966.toml: the reader's 0.01-in resolution, the cell's seating and its dynamic part,
so its loops start with negative strain), the others on rigs/ideal.toml (cheap: a recorded
cycle costs about 0.1 s there).
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
TTI = ROOT / "rigs" / "tti-1966.toml"
IDEAL = ROOT / "rigs" / "ideal.toml"
SPECIMEN = 'specimen array=fcc formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5 radius="0.1 in"\n'

PROTOCOLS = {
    "repetitive": (TTI, SPECIMEN + 'seat sigma3="3 psi" air_release=yes\nconfine sigma3="10 psi"\n'
                        'permanent model=power a=0.0006 b=0.15\n'
                        'load deviator="30 psi" cycles=40 read=1,5,10,20,40 record=10,20,40 label="repetitive loading"\n'),
    "stepdown": (IDEAL, SPECIMEN + 'confine sigma3="20 psi"\n'
                        'stepdown from="20 psi" to="10 psi" by="5 psi" deviator="10 psi" cycles=3\n'),
    "t307": (IDEAL, SPECIMEN + 'seat sigma3="3 psi" air_release=yes\n'
                  'sequence label="sequence 1" sigma3="3 psi" deviator="2.7 psi" contact="0.3 psi" cycles=3 record=last:2\n'
                  'sequence label="sequence 2" sigma3="5 psi" deviator="9.0 psi" contact="1.0 psi" cycles=3 record=last:2\n'
                  'sequence label="sequence 3" sigma3="10 psi" deviator="18.0 psi" contact="2.0 psi" cycles=3 record=last:2\n'),
    "factorial": (IDEAL, 'factorial label="tiny fan" array=loose-3d formulation=published test=triaxial '
                         'modulus=5e6,10e6 poisson=0.2 friction=0.2,0.4 sigma3=5,10 to="20 psi" steps=5\n'),
}


def make_run(folder: Path, kind: str, seed: int = 0) -> Path:
    """Run the protocol of ``kind`` into ``folder/<kind>.h5``; returns the run file."""
    from virtual_lab.protocols.engine import run_protocol
    from virtual_lab.protocols.parser import parse_protocol
    from virtual_lab.rig.rigfile import load_rig

    rig, text = PROTOCOLS[kind]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{kind}.protocol"
    path.write_text(text, encoding="utf-8")
    out = folder / f"{kind}.h5"
    run_protocol(parse_protocol(text, str(path)), load_rig(rig), out, seed=seed)
    return out
