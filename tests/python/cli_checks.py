"""Checks of a command-line refusal shared by the tests of dlrender and dlfit."""

from __future__ import annotations

import subprocess
from pathlib import Path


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
