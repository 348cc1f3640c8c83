"""--help of dlrender and dlfit names each option's kind of value (INT, FLOAT, FILE, ...), not
CLI11's TEXT: the tools read every number as text to parse it in plain decimal themselves, so
CLI11 cannot deduce the type and each option states it (issue 13, item 7). And the README's flag
table gives the defaults --help shows."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

# Option -> the value name --help must show for it.
DLRENDER_VALUES = {
    "scene": "FILE", "--output": "FILE", "--spp": "INT", "--seed": "UINT64", "--threads": "INT",
    "--frame": "FLOAT", "--frames": "RANGE", "--fps": "FLOAT", "--resolution": "WxH",
    "--mode": "NAME", "--alpha": "NAME", "--sampler": "NAME", "--tree-leaf-size": "INT",
    "--shadow-rays": "INT", "--sun-rays": "INT", "--triangle-sampling": "NAME", "--sphere-sampling": "NAME",
    "--exposure": "FLOAT", "--ocio-config": "FILE", "--display": "NAME", "--view": "NAME",
    "--variance-out": "FILE", "--reference-data": "FILE", "--reference-pixels": "INT",
    "--reference-samples": "INT", "--stats-json": "FILE",
}
DLFIT_VALUES = {
    "data": "FILE", "--output": "FILE", "--max-iterations": "INT", "--threads": "INT",
    "--evaluate": "FILE", "--hold": "NAMES", "--objective": "NAME", "--family": "NAME",
    "--grid": "INT", "--smoothness": "FLOAT", "--spp": "INT",
}


def value_names(help_text: str) -> dict[str, str]:
    """Each option's value name in CLI11's help: `  --spp INT=16  ...`, `  -o,--output FILE  ...`,
    `  scene FILE REQUIRED  ...`; flags without a value are left out."""
    names = {}
    for line in help_text.split("\nExamples:")[0].splitlines():  # the footer's examples are no options
        match = re.match(r"^  (?:-\w,)?(--[\w-]+|[a-z]+) ([A-Za-z0-9]+)(?:=\S*)?(?: \.\.\.)?(?: REQUIRED)?\b",
                         line)
        if match:
            names[match.group(1)] = match.group(2)
    return names


@pytest.mark.parametrize("tool,expected", [("dlrender", DLRENDER_VALUES), ("dlfit", DLFIT_VALUES)])
def test_help_names_each_value(tool, expected, dlrender, dlfit):
    binary = dlrender if tool == "dlrender" else dlfit
    result = subprocess.run([binary, "--help"], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    names = value_names(result.stdout)
    assert names == expected, f"{tool} --help:\n{result.stdout}"
    assert " TEXT" not in result.stdout, f"{tool} --help still shows TEXT:\n{result.stdout}"


def help_defaults(help_text: str) -> dict[str, str]:
    """Each option's default as --help shows it (`--spp INT=16`)."""
    return dict(re.findall(r"^  (?:-\w,)?(--[\w-]+) [A-Za-z0-9]+=(\S+)", help_text, re.MULTILINE))


def readme_defaults(readme: str) -> dict[str, str]:
    """The README's dlrender flag table: `| `--spp N` | meaning | 16 |` -> {"--spp": "16"}, for
    rows of one flag whose default is one number or one `name`."""
    table = readme.split("## dlrender", 1)[1].split("\n## ", 1)[0]
    found = {}
    for row in table.splitlines():
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        if len(cells) < 3:
            continue
        flag = re.fullmatch(r"`(--[\w-]+)(?: \S+)?`", cells[0])
        default = re.fullmatch(r"`?([\w.+-]+)`?", cells[-1])
        if flag and default:
            found[flag.group(1)] = default.group(1)
    return found


def test_readme_table_gives_the_help_defaults(dlrender):
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    result = subprocess.run([dlrender, "--help"], capture_output=True, text=True, timeout=30)
    shown, written = help_defaults(result.stdout), readme_defaults(readme)
    # Flags whose README default is a word like "off" show none in --help: compared are those
    # with a value default in both.
    both = sorted(set(shown) & set(written))
    assert len(both) >= 10, f"the README's flag table was not found: {written}"
    for flag in both:
        assert shown[flag] == written[flag], (
            f"README says {flag} defaults to {written[flag]}; --help says {shown[flag]}")
