"""A command whose reader goes away stops quietly (issue 13, item 9).

``virtual-lab curve ... | head -1`` used to end with a ``BrokenPipeError`` traceback.  The
process here reads one line and closes the pipe while the command is still printing (2,000
rows, far more than a pipe buffer holds): the command must exit with status 141 (128 +
SIGPIPE, as a program killed by the signal would) and write nothing to stderr.
"""

import subprocess
import sys


def test_curve_into_a_closed_pipe_exits_quietly():
    argv = [sys.executable, "-m", "virtual_lab", "curve", "--array", "loose-3d", "--formulation", "consistent",
            "--test", "triaxial", "--modulus", "10e6", "--poisson", "0.2", "--friction", "0.2", "--sigma3", "30",
            "--to", "10", "--steps", "2000", "--format", "csv"]
    with subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE) as proc:
        first = proc.stdout.readline()
        proc.stdout.close()
        err = proc.stderr.read()
        rc = proc.wait(timeout=120)
    assert first.startswith(b"dsigma1")
    assert err == b"", err.decode()
    assert rc == 141
