"""Running the tools and checking their refusals, shared by the tests of dlrender, dlfit and
dlbatch."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest


def error_line(result: subprocess.CompletedProcess, *names, exit_code: int | None = 2,
               program: str = "dlrender") -> str:
    """Asserts a refusal: the exit status (any non-zero one if None), exactly one line on stderr
    starting "PROGRAM: error: " and naming every one of `names`, nothing on stdout."""
    if exit_code is None:
        assert result.returncode != 0, f"exit status 0; stderr: {result.stderr!r}"
    else:
        assert result.returncode == exit_code, (
            f"exit status {result.returncode}, expected {exit_code}; stderr: {result.stderr!r}")
    lines = result.stderr.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {lines!r}"
    assert lines[0].startswith(f"{program}: error: "), lines[0]
    for name in names:
        assert str(name) in lines[0], f"the error does not name {str(name)!r}: {lines[0]!r}"
    assert result.stdout == "", f"unexpected stdout: {result.stdout!r}"
    return lines[0]


def files_in(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def run_dlbatch(*args, timeout: float = 90) -> subprocess.CompletedProcess:
    """Runs dlbatch to the end; on a timeout kills its whole session and fails."""
    process = subprocess.Popen([sys.executable, "-m", "dlbatch", *map(str, args)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        stdout, stderr = process.communicate()
        pytest.fail(f"dlbatch {args} still running after {timeout} s:\n{stderr}")
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)
