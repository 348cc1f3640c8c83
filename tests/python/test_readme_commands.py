"""The README's shell commands, run as a reader would run them (issue 13, item 7).

Which lines are commands:

* in a ```sh or ```bash block, every line that is not empty and not a comment;
* in a ```console block, only the lines starting with "$ " (the rest is the output shown);
* a line ending in a backslash continues on the next one; a "#" that starts a word starts a
  comment (so "out/anim.####.png" is a file name and "  # 4-6 s" a comment), as in the shell;
* ```text, ```cmake, ```cpp blocks are never run.

Each command runs in a fresh folder of its block (the commands of one block may use each
other's files, in the README's order), holding a copy of scenes/ and share/, with
build/release/tools/dlrender and .venv/bin/dlbatch where the README says they are and dlrender
and dlfit on PATH, all of them the binaries under test ($DLRENDER, $DLFIT; dlbatch from this
checkout's batch/). $OCIO is unset unless the command sets it.

What the README says is scaled down, and only that (SCALE below): every dlrender render at
--resolution 32x24 and at most --spp 4 and --reference-pixels 256, including dlbatch's (after its
'--'); dlbatch fit also with --spp-list 1,2 --ground-truth-spp 16. At full size the commands take
minutes; scaled, the whole module takes well under one.

A command passes when it exits 0, writes no "error:" line and leaves every file its -o,
--variance-out, --reference-data, --stats-json names (a frame pattern: at least one frame).
Commands that need root, the build itself, a fuzz build or a cluster are skipped, each with its
reason (SKIPS); a new kind of command in the README fails here until it runs or has a reason.
"""

from __future__ import annotations

import glob
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
README = REPO_ROOT / "README.md"
TIMEOUT = 120  # per command, a hang bound on a loaded machine; none takes more than a few seconds

SHELL_BLOCKS = {"sh", "bash", "console"}


@dataclass(frozen=True)
class Command:
    line: int  # README line of the command's first line
    block: int  # README line of its block's opening fence
    text: str  # as written, continuations joined

    @property
    def id(self) -> str:
        return f"L{self.line}:{self.text[:60]}"


def readme_commands(text: str) -> list[Command]:
    """Every command of the README's shell blocks, by the convention of the module docstring."""
    commands: list[Command] = []
    fence: str | None = None
    block = 0
    pending: list[str] = []
    start = 0
    for number, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        if fence is None:
            match = re.fullmatch(r"```\s*([\w+-]*)\s*", stripped)
            if match:
                fence, block = match.group(1).lower(), number
            continue
        if stripped.startswith("```"):
            assert not pending, f"README line {start}: a continuation runs into the block's end"
            fence = None
            continue
        if fence not in SHELL_BLOCKS:
            continue
        if not pending:
            if fence == "console":
                if not stripped.startswith("$ "):
                    continue
                stripped = stripped[2:]
            if not stripped or stripped.startswith("#"):
                continue
            start = number
        if stripped.endswith("\\"):
            pending.append(stripped[:-1].strip())
            continue
        pending.append(stripped)
        commands.append(Command(start, block, " ".join(pending)))
        pending = []
    assert fence is None, "README: a code block is never closed"
    return commands


def without_comment(text: str) -> str:
    """`text` up to a "#" that starts a word outside quotes, as the shell reads it (shlex's
    comments would also cut "out/a.####.exr")."""
    quote = None
    for i, char in enumerate(text):
        if quote:
            quote = None if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char == "#" and (i == 0 or text[i - 1].isspace()):
            return text[:i]
    return text


def split(command: Command) -> tuple[dict[str, str], list[str]]:
    """The command's leading VAR=value assignments and its words, comments dropped."""
    words = shlex.split(without_comment(command.text))
    env: dict[str, str] = {}
    while words and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=.*", words[0]):
        name, value = words.pop(0).split("=", 1)
        env[name] = value
    return env, words


# Why a command is not run: the first rule whose test matches it. Every one needs something a
# test of the built tools cannot have or must not do.
SKIPS: list[tuple[str, Callable[[list[str]], bool]]] = [
    ("installs Debian packages as root (apt-get) and builds everything: what CI's own setup does",
     lambda w: "scripts/install-deps.sh" in w),
    ("builds, tests or installs the project itself, which this test runs inside of; CTest's "
     "consumer.install, consumer.find_package and consumer.pkg_config do the install steps with a "
     "temporary prefix", lambda w: w[0] in ("cmake", "ctest", "pkg-config")),
    ("runs libFuzzer for minutes against the fuzz build (cmake --preset fuzz)",
     lambda w: w[0].endswith("scripts/fuzz.sh")),
    ("needs a running Dask scheduler (a farm)", lambda w: "--scheduler" in w),
    ("needs a Slurm or PBS batch system", lambda w: "--slurm" in w or "--pbs" in w),
]


def parts(words: list[str]) -> list[list[str]]:
    """The commands of an `a && b` list, in order."""
    out: list[list[str]] = [[]]
    for word in words:
        if word == "&&":
            out.append([])
        else:
            out[-1].append(word)
    assert all(out), f"an empty command in {shlex.join(words)}"
    return out


def skip_reason(words: list[str]) -> str | None:
    """Why the command (or one of an `&&` list) is not run, or None."""
    for part in parts(words):
        for reason, matches in SKIPS:
            if matches(part):
                return reason
    return None


# --- Scaling, as the README says it is done ---------------------------------------------------
SCALE = {"resolution": "32x24", "spp": 4, "reference-pixels": 256,
         "fit": ["--spp-list", "1,2", "--ground-truth-spp", "16"]}


def _cap(words: list[str], flag: str, most: int) -> list[str]:
    out = list(words)
    for i, word in enumerate(out[:-1]):
        if word == flag and out[i + 1].isdigit():
            out[i + 1] = str(min(int(out[i + 1]), most))
    return out


def scale_dlrender(words: list[str]) -> list[str]:
    """dlrender flags: at most --spp 4 and --reference-pixels 256, --resolution 32x24."""
    out = _cap(_cap(words, "--spp", SCALE["spp"]), "--reference-pixels", SCALE["reference-pixels"])
    if "--resolution" not in out:
        out += ["--resolution", SCALE["resolution"]]
    return out


def scale(words: list[str]) -> list[str]:
    program = Path(words[0]).name
    if program == "dlrender":
        return scale_dlrender(words)
    if program == "dlbatch" and words[1:2] == ["render"]:
        if "--" in words:
            cut = words.index("--")
            return words[: cut + 1] + scale_dlrender(words[cut + 1:])
        return words + ["--"] + scale_dlrender([])
    if program == "dlbatch" and words[1:2] == ["fit"]:
        out = _cap(words, "--reference-pixels", SCALE["reference-pixels"])
        if "--resolution" not in out:
            out += ["--resolution", SCALE["resolution"]]
        if "--reference-pixels" not in out:
            out += ["--reference-pixels", str(SCALE["reference-pixels"])]
        return out + SCALE["fit"]
    return words


OUTPUT_FLAGS = ("-o", "--output", "--variance-out", "--reference-data", "--stats-json")


def outputs(words: list[str]) -> list[str]:
    """The files the command says it writes, before a dlbatch '--' (dlbatch sets dlrender's)."""
    if "--" in words:
        words = words[: words.index("--")]
    return [words[i + 1] for i, w in enumerate(words[:-1]) if w in OUTPUT_FLAGS]


def as_glob(path: str) -> str:
    return re.sub(r"#+|%0?\d*d", "*", path)


# --- The commands, and the folders they run in -----------------------------------------------
COMMANDS = readme_commands(README.read_text())


def _params():
    params = []
    for command in COMMANDS:
        reason = skip_reason(split(command)[1])
        marks = [pytest.mark.skip(reason=reason)] if reason else []
        params.append(pytest.param(command, id=command.id, marks=marks))
    return params


@pytest.fixture(scope="module")
def workspaces(dlrender, dlfit, tmp_path_factory):
    """One folder per README block, made on first use: a copy of scenes/, the tools where the
    README names them."""
    made: dict[int, Path] = {}

    def workspace(block: int) -> Path:
        if block in made:
            return made[block]
        root = made[block] = tmp_path_factory.mktemp(f"readme_block_{block}")
        shutil.copytree(REPO_ROOT / "scenes", root / "scenes")
        shutil.copytree(REPO_ROOT / "share", root / "share")  # the built-in OCIO config
        tools = root / "build" / "release" / "tools"
        tools.mkdir(parents=True)
        (tools / "dlrender").symlink_to(dlrender)
        (tools / "dlfit").symlink_to(dlfit)
        bin_dir = root / ".venv" / "bin"
        bin_dir.mkdir(parents=True)
        (bin_dir / "dlrender").symlink_to(dlrender)
        (bin_dir / "dlfit").symlink_to(dlfit)
        # This checkout's dlbatch, by the Python running the tests (the project's venv).
        pythonpath = os.pathsep.join(filter(None, [str(REPO_ROOT / "batch"),
                                                   os.environ.get("PYTHONPATH")]))
        dlbatch = bin_dir / "dlbatch"
        dlbatch.write_text(f"#!/bin/sh\nPYTHONPATH={shlex.quote(pythonpath)} exec "
                           f"{shlex.quote(sys.executable)} -m dlbatch \"$@\"\n")
        dlbatch.chmod(0o755)
        return root

    return workspace


@pytest.mark.parametrize("command", _params())
def test_readme_command(command: Command, workspaces, dlrender, dlfit):
    assignments, words = split(command)
    cwd = workspaces(command.block)
    env = {k: v for k, v in os.environ.items() if k != "OCIO"}
    env.update(assignments)  # as the shell does, for every command of an && list
    env["PATH"] = f"{cwd / '.venv' / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["DLRENDER"], env["DLFIT"] = str(dlrender), str(dlfit)
    for part in parts(words):
        part = scale(part)
        result = subprocess.run(part, cwd=cwd, env=env, capture_output=True, text=True,
                                timeout=TIMEOUT)
        shown = f"README line {command.line}: {shlex.join(part)}\nstderr:\n{result.stderr[-3000:]}"
        assert result.returncode == 0, f"exit status {result.returncode}; {shown}"
        assert "error:" not in result.stderr, shown
        for output in outputs(part):
            assert glob.glob(str(cwd / as_glob(output))), f"{output} was not written; {shown}"


def test_the_readme_has_commands_of_every_tool():
    """The extraction finds the README's commands: each tool has at least one that runs."""
    run = [split(c)[1] for c in COMMANDS if skip_reason(split(c)[1]) is None]
    for tool in ("dlrender", "dlfit", "dlbatch"):
        assert any(Path(words[0]).name == tool for words in run), f"no {tool} command runs"


def test_the_convention():
    """Continuations, comments, console prompts and non-shell blocks, on a README of its own."""
    text = ("```sh\n"
            "dlrender a.json -o out/a.####.exr  # a comment\n"
            "OCIO=x.ocio dlrender b.json \\\n    --spp 8 -o b.exr\n"
            "\n# a comment line\n"
            "```\n"
            "```console\n$ dlfit r.dlref -o p.json\ndlfit: wrote p.json\n```\n"
            "```text\n$ dlrender bad.json\n```\n")
    commands = readme_commands(text)
    assert [c.text for c in commands] == [
        "dlrender a.json -o out/a.####.exr  # a comment",
        "OCIO=x.ocio dlrender b.json --spp 8 -o b.exr",
        "dlfit r.dlref -o p.json"]
    assert split(commands[0])[1] == ["dlrender", "a.json", "-o", "out/a.####.exr"]
    assert split(commands[1]) == ({"OCIO": "x.ocio"}, ["dlrender", "b.json", "--spp", "8", "-o", "b.exr"])
    assert scale(split(commands[1])[1]) == ["dlrender", "b.json", "--spp", "4", "-o", "b.exr",
                                            "--resolution", "32x24"]
    assert scale(["dlbatch", "render", "s.json", "--", "--spp", "64"]) == [
        "dlbatch", "render", "s.json", "--", "--spp", "4", "--resolution", "32x24"]
    assert outputs(["dlbatch", "render", "s.json", "-o", "r/s.####.exr", "--", "-o", "x"]) == ["r/s.####.exr"]
    assert parts(["mkdir", "out", "&&", "dlrender", "a.json"]) == [["mkdir", "out"], ["dlrender", "a.json"]]
    assert skip_reason(["dlrender", "a.json", "&&", "cmake", "--build", "x"]) is not None
    assert skip_reason(["mkdir", "out", "&&", "dlrender", "a.json"]) is None
