"""dlbatch's command line: ``dlbatch render SCENE --frames 1-240 -o renders/shot.####.exr`` and
``dlbatch fit SCENE --frames 1-24x4 -o params.json``."""

from __future__ import annotations

import argparse
import errno
import os
import re
import shutil
import signal
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import AbstractContextManager, ExitStack, contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from dlbatch.chunk import MAX_FRAME_WIDTH, has_placeholder, placeholder_width
from dlbatch.frames import FrameRangeError, parse_frames

if TYPE_CHECKING:
    from dlbatch.cluster import Cluster, JobQueueOptions

# dlrender flags dlbatch sets itself, and the dlbatch option to use instead.
_MANAGED_FLAGS = {
    "-o": "-o", "--output": "-o", "--frames": "--frames", "--frame": "--frames",
    "--stats-json": "(none: dlbatch writes one per chunk in the log folder)",
    "--skip-existing": "--skip-existing", "--threads": "--threads",
    "-q": "(none: dlbatch reads dlrender's per-frame lines)",
    "--quiet": "(none: dlbatch reads dlrender's per-frame lines)",
}
# ... and those dlbatch fit sets itself on top of them.
_FIT_MANAGED_FLAGS = {
    **_MANAGED_FLAGS,
    "--spp": "--spp-list and --ground-truth-spp", "--seed": "--seed",
    "--mode": "--mode and --baseline",
    "--alpha": "--baseline (dlbatch fit compares a baseline with --alpha fitted:PARAMS)",
    "--resolution": "--resolution", "--reference-data": "--workdir",
    "--reference-pixels": "--reference-pixels", "--reference-samples": "--reference-samples",
    "--variance-out": "(none: the ground truth's is in the work folder)",
    "--skip-existing": "(none: dlbatch fit renders everything afresh)",
}
# dlbatch fit --baseline: an alpha strategy at dlbatch fit's --mode (the default, tree, is
# dlrender's default alpha: the fit's own start), or "default", dlrender with neither --mode nor
# --alpha (what a user gets without the fit: per-light on up to 32 luminaires, sun+union with a
# sun).
_BASELINES = ("default", "tree", "estimate", "power", "uniform", "center")
_IMAGE_EXTENSIONS = {".exr", ".png", ".jpg", ".jpeg", ".tif", ".tiff"}
_MAX_SPP = 1 << 24  # dlrender's --spp limit
_CONNECT_TIMEOUT = 10.0  # seconds to reach a --scheduler

EPILOG = """\
Everything after '--' goes to every dlrender run, e.g. -- --spp 64 --resolution 960x540.

Cluster (one of):
  (default)          an embedded LocalCluster: --workers processes on this machine, dlrender's
                     --threads splitting the cores between them
  --scheduler ADDR   the workers of a running Dask scheduler (a farm); start them with
                     'dask worker ADDR --nthreads 1' or '--resources dlrender=1'
  --slurm, --pbs     --jobs batch jobs of --cores/--memory/--walltime on --queue, started by
                     dask-jobqueue; --print-job-script shows the job script and submits nothing

The output and log folders must be the same paths on every worker (shared storage), and so
must the scene and dlrender (--dlrender, $DLRENDER, PATH, beside dlbatch's Python, or the
checkout's build trees).

Exit status: 0 when every frame exists at the end and reads back whole, 1 when some do not
(listed) or the scheduler cannot be reached, 2 for a command-line error (dlbatch's: a bad flag,
frame range, scene or output folder; or dlrender's for the flags after '--'), 130 when
interrupted (Ctrl-C).

Examples:
  dlbatch render scenes/cornell2_anim.json --frames 1-24 -o renders/shot.####.exr
  dlbatch render shot.json --frames 1-240 -o renders/shot.####.exr --chunk 8 --retries 3 \\
      --skip-existing --timeout 1800 -- --spp 256
  dlbatch render shot.json --frames 1-240 -o /farm/renders/shot.####.exr \\
      --scheduler tcp://farm-head:8786
  dlbatch render shot.json --frames 1-240 -o /scratch/shot.####.exr --slurm --queue render \\
      --cores 32 --memory 64GiB --walltime 04:00:00 --jobs 10
"""


FIT_EPILOG = """\
Everything after '--' goes to every dlrender run, e.g. -- --shadow-rays 2 --triangle-sampling area.

The phases (1 and 3 on the cluster, with the same options as dlbatch render):
  1. reference data: dlrender --reference-data WORKDIR/reference/ref.####.dlref of --frames,
     at --seed
  2. the fit: dlfit --family FAMILY --spp S on those files, writing -o (on this machine); S is
     the largest of --spp-list, or 1 with -- --sampler independent
  3. validation: per frame of --validation-frames, a per-light ground truth at
     --ground-truth-spp (seed + 1), held-out reference data (seed + 2) and, for each spp of
     --spp-list, the baseline (--mode MODE --alpha NAME, by default tree, dlrender's default
     alpha; --baseline default: dlrender's defaults, neither --mode nor --alpha) and
     --mode MODE --alpha fitted:PARAMS at each
     of --validation-seeds seeds (seed + 2, seed + 3, ...: held out from the fit's data)
  4. the report: dlfit --evaluate --spp S of the fitted and the start parameters (the light
     tree for the visibility family, the estimate strategy for the features) on the held-out
     data; MSE, relMSE and the median pixel error against the ground truth per spp and
     method, time per frame, the ratios fitted over the baseline at equal spp and at equal
     time (below 1: fitted has less error) with standard errors from the seeds, a conclusion
     whose first line is the verdict (--report), and a plot (--plot)

Exit status: 0 when every phase did all its frames, 1 when frames failed (the report lists the
validation's), dlfit failed or its held-out evaluation did, 2 for a command-line error, 130
when interrupted.

Examples:
  dlbatch fit scenes/cornell32.json --frames 1-4 -o fits/cornell32.json
  dlbatch fit scenes/cornell32.json --frames 1 -o fits/features.json --family features \
      --baseline estimate
  dlbatch fit shot.json --frames 1-240x10 -o /farm/fits/shot.json --resolution 960x540 \\
      --spp-list 1,4,16 --ground-truth-spp 4096 --scheduler tcp://farm-head:8786
"""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one "dlbatch: error:" line, exit status 2 (--help has the
    usage)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"dlbatch: error: {one_line(message)}\n")


class UsageError(Exception):
    """A command line dlbatch refuses; the message is printed as one line, exit status 2."""


class Failure(Exception):
    """A job that could not be done (a cluster out of reach, dlfit failing); the message is
    printed as one line, exit status 1."""


def _whole_number(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(
            f"{value} is negative" if minimum == 0 else f"{value} is not at least {minimum}")
    return value


def _positive_int(text: str) -> int:
    return _whole_number(text, 1)


def _count(text: str) -> int:
    return _whole_number(text, 0)


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text} is not a positive number of seconds")
    return value


def _spp(text: str) -> int:
    value = _positive_int(text)
    if value > _MAX_SPP:
        raise argparse.ArgumentTypeError(f"{value} is more than {_MAX_SPP} (dlrender's limit)")
    return value


def _seed(text: str) -> int:
    value = _count(text)
    if value >= 1 << 64:
        raise argparse.ArgumentTypeError(f"{value} is not below 2^64")
    return value


def _resolution(text: str) -> str:
    m = re.fullmatch(r"(\d+)x(\d+)", text)
    if not m or not all(1 <= int(n) <= 16384 for n in m.groups()):
        raise argparse.ArgumentTypeError(f"'{text}' is not WxH with each 1 to 16384")
    return text


def parse_spp_list(text: str) -> list[int]:
    """``1,2,4,8,16`` as sorted sample counts; a malformed, empty or repeated one is refused."""
    counts: list[int] = []
    for part in text.split(","):
        try:
            counts.append(_spp(part.strip()))
        except argparse.ArgumentTypeError as e:
            raise UsageError(f"--spp-list: '{text}': {e}") from None
    if len(set(counts)) != len(counts):
        raise UsageError(f"--spp-list: '{text}' names a sample count twice")
    return sorted(counts)


def _add_job_options(parser: argparse.ArgumentParser, render: bool) -> None:
    job = parser.add_argument_group("job")
    job.add_argument("--chunk", type=_positive_int, default=4, metavar="N",
                     help="frames per dlrender run (default 4)")
    job.add_argument("--retries", type=_count, default=2, metavar="R",
                     help="tries after the first for a chunk that fails or whose worker dies "
                          "(default 2)")
    if render:
        job.add_argument("--skip-existing", action="store_true",
                         help="skip frames on disk that read back whole and are what this "
                              "run writes (their dl: metadata, pixel type and size against a "
                              "1x1 dlrender of the same flags); re-render the others, saying "
                              "why (retries always skip this way)")
    job.add_argument("--timeout", type=_seconds, metavar="S",
                     help="kill a dlrender run (one try of a chunk) after S seconds")
    job.add_argument("--log-dir", metavar="DIR",
                     help="log folder (default: "
                          + ("logs/ beside the output" if render else "WORKDIR/logs")
                          + "); each job writes a folder of its own in it")
    job.add_argument("--dlrender", metavar="PATH",
                     help="the dlrender binary (default: $DLRENDER, else dlrender on PATH, "
                          "beside dlbatch's Python, or in the checkout's build trees)")
    job.add_argument("--threads", type=_count, metavar="N",
                     help="dlrender --threads (default: local cores / workers; the farm "
                          "machine's cores with --scheduler; --cores with --slurm/--pbs)")
    job.add_argument("-q", "--quiet", action="store_true",
                     help="no progress, only errors and the summary")


def _add_cluster_options(parser: argparse.ArgumentParser) -> None:
    cluster = parser.add_argument_group("cluster")
    where = cluster.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDR",
                       help="use a running Dask scheduler, e.g. tcp://farm-head:8786")
    where.add_argument("--slurm", action="store_true", help="start workers as SLURM jobs")
    where.add_argument("--pbs", action="store_true", help="start workers as PBS jobs")
    cluster.add_argument("--workers", type=_positive_int, metavar="N",
                         help="LocalCluster worker processes (default: one per 4 cores, at "
                              "least 2, at most the cores)")
    cluster.add_argument("--dashboard", metavar="ADDR",
                         help="LocalCluster dashboard address, e.g. :8787 (default: none)")
    cluster.add_argument("--connect-timeout", type=_seconds, metavar="S",
                         help=f"give up on a --scheduler not reached in S seconds (default "
                              f"{_CONNECT_TIMEOUT:g})")

    batch = parser.add_argument_group("--slurm / --pbs (dask-jobqueue)")
    batch.add_argument("--queue", help="queue or partition")
    batch.add_argument("--account", help="account or project to charge")
    batch.add_argument("--cores", type=_positive_int, help="cores per job")
    batch.add_argument("--memory", help="memory per job, e.g. 16GiB (16GB means 16e9 bytes, "
                                        "which SLURM gets as --mem=15G)")
    batch.add_argument("--walltime", help="wall time per job, e.g. 04:00:00")
    batch.add_argument("--jobs", type=_positive_int, default=1, metavar="N",
                       help="jobs to submit (default 1)")
    batch.add_argument("--interface", help="network interface of the scheduler and workers, "
                                           "e.g. ib0")
    batch.add_argument("--job-extra", action="append", default=[], metavar="DIRECTIVE",
                       help="another #SBATCH/#PBS directive, e.g. --job-extra=--exclusive "
                            "(repeatable)")
    batch.add_argument("--print-job-script", action="store_true",
                       help="print the job script and exit without submitting")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="dlbatch", description="Renders libdirectlight frame ranges on a Dask cluster.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    render = commands.add_parser(
        "render", help="render a frame range with dlrender on Dask workers",
        description="Splits the frames into chunks and renders each chunk with one dlrender "
                    "process on a Dask worker, retrying chunks that fail.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    render.add_argument("scene", help="scene file, as dlrender reads it")
    render.add_argument("--frames", required=True, help="frame range: 1-240, 1-240x4, 1,5,10-20")
    render.add_argument("-o", "--output", required=True,
                        help="output pattern with #### or %%04d, e.g. renders/shot.####.exr")
    _add_job_options(render, render=True)
    _add_cluster_options(render)

    fit = commands.add_parser(
        "fit", help="fit alpha to a scene's reference data with dlfit, and validate the fit",
        description="Renders the reference data of the frames on Dask workers, fits the "
                    "'fitted' alpha strategy's parameters to it with dlfit, and measures the "
                    "fit against a baseline (by default dlrender's default alpha, tree, in the "
                    "same mode) on held-out renders, at equal spp and at equal time.",
        epilog=FIT_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    fit.add_argument("scene", help="scene file, as dlrender reads it")
    fit.add_argument("--frames", required=True,
                     help="frames of the reference data: 1-240, 1-240x4, 1,5,10-20")
    fit.add_argument("-o", "--output", required=True, metavar="PARAMS.json",
                     help="the parameters dlfit writes, for dlrender --alpha fitted:PARAMS.json")
    data = fit.add_argument_group("reference data and fit")
    data.add_argument("--workdir", metavar="DIR",
                      help="folder of the reference data, validation renders and logs "
                           "(default: PARAMS.json.work beside -o)")
    data.add_argument("--reference-pixels", type=_positive_int, default=4096, metavar="N",
                      help="dlrender --reference-pixels: shading points per frame (default 4096)")
    data.add_argument("--reference-samples", type=_positive_int, default=64, metavar="S",
                      help="dlrender --reference-samples: samples per luminaire and point "
                           "(default 64)")
    data.add_argument("--seed", type=_seed, default=0, metavar="S",
                      help="seed of the reference data; the ground truth uses S+1, the "
                           "validation renders S+2 onwards (default 0)")
    data.add_argument("--mode", choices=["union", "sun+union"], default="union",
                      help="the estimator alpha is fitted for: of the reference data, the "
                           "fitted renders and a --baseline other than default (default "
                           "union)")
    data.add_argument("--resolution", type=_resolution, metavar="WxH",
                      help="image size of every render (default: the scene's)")
    data.add_argument("--dlfit", metavar="PATH",
                      help="the dlfit binary (default: dlfit on PATH, else beside dlrender)")
    data.add_argument("--max-iterations", type=_positive_int, metavar="N",
                      help="dlfit --max-iterations (default: dlfit's)")
    data.add_argument("--family", choices=("auto", "visibility", "features"), default="auto",
                      help="dlfit --family: visibility, the light tree times a visibility "
                           "learned per grid cell (O(log N)); features, the six-feature "
                           "softmax (O(N)); auto, visibility where the data allows (default "
                           "auto)")
    data.add_argument("--objective", choices=("absolute", "relative"), default="absolute",
                      help="dlfit --objective: absolute variance (image MSE) or relative to each "
                           "point's brightness (relMSE); the held-out evaluation uses the same "
                           "(default absolute)")
    check = fit.add_argument_group("validation")
    check.add_argument("--with-emitted", action="store_true",
                       help="compare images with the luminaires seen directly (default: the "
                            "reflected direct light alone, dlrender --no-emitted, since a lamp's "
                            "edge is camera-jitter noise that no alpha changes)")
    check.add_argument("--baseline", choices=_BASELINES, default="tree",
                       help="what fitted is compared with: an alpha strategy, rendered with "
                            "--mode MODE --alpha NAME; or default, dlrender with neither --mode "
                            "nor --alpha (its --mode auto: per-light on up to 32 luminaires, "
                            "sun+union with a sun; what a user gets without the fit) "
                            "(default tree, dlrender's default alpha and the fit's start)")
    check.add_argument("--validation-frames", metavar="RANGE",
                       help="frames to validate on (default: --frames)")
    check.add_argument("--spp-list", default="1,2,4,8,16", metavar="N,N,...",
                       help="samples per pixel of the compared renders (default 1,2,4,8,16)")
    check.add_argument("--validation-seeds", type=_positive_int, default=3, metavar="N",
                       help="seeds each compared render is repeated at, for the ratios' error "
                            "bars (default 3)")
    check.add_argument("--ground-truth-spp", type=_spp, default=1024, metavar="N",
                       help="samples per pixel of the per-light ground truth (default 1024)")
    check.add_argument("--report", metavar="FILE.json",
                       help="the report (default: -o with the suffix .report.json)")
    check.add_argument("--plot", metavar="FILE.png",
                       help="MSE and median pixel error against spp, the ratios with error "
                            "bars, MSE against time (default: -o with the suffix .report.png)")
    _add_job_options(fit, render=False)
    _add_cluster_options(fit)
    return parser


def split_extra(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """dlbatch's arguments and, after the first '--', dlrender's (argparse in Python 3.11 does
    not hand a subcommand's '--' through reliably)."""
    argv = list(argv)
    if "--" in argv:
        i = argv.index("--")
        return argv[:i], argv[i + 1:]
    return argv, []


def _check_extra(extra: list[str], managed: dict[str, str]) -> None:
    for arg in extra:
        flag = arg.split("=", 1)[0]
        if flag in managed:
            raise UsageError(f"dlrender flag {flag} after '--' is set by dlbatch; use "
                             f"{managed[flag]}")


# The build folders of the checkout this package runs from (an editable install from batch/),
# so that the README's commands work from a fresh checkout once it is built.
_CHECKOUT = Path(__file__).resolve().parents[2]
_BUILD_TREES = ("build/release", "build/debug")


def _executable(path: str) -> bool:
    return os.path.isfile(path) and os.access(path, os.X_OK)


def _find_binary(path: str | None, name: str, beside: str | None = None) -> str:
    """The first of: ``path`` (--NAME: a file, or a name on PATH); $NAME in capitals (DLRENDER,
    DLFIT); ``name`` on PATH; beside ``beside`` (dlfit beside the dlrender in use) and beside
    the Python running dlbatch (an installed prefix); the checkout's build trees."""
    if path is not None:
        found = shutil.which(path) if os.sep not in path else path
        if not found or not _executable(found):
            raise UsageError(f"--{name}: {path} is not an executable file")
        return os.path.abspath(found)
    variable = name.upper()
    if os.environ.get(variable):
        if not _executable(os.environ[variable]):
            raise UsageError(f"${variable}: {os.environ[variable]} is not an executable file")
        return os.path.abspath(os.environ[variable])
    found = shutil.which(name)
    folders = [os.path.dirname(beside)] if beside is not None else []
    folders.append(os.path.dirname(sys.executable))
    folders += [str(_CHECKOUT / tree / "tools") for tree in _BUILD_TREES]
    for folder in folders:
        if found:
            break
        candidate = os.path.join(folder, name)
        if _executable(candidate):
            found = candidate
    if not found:
        raise UsageError(f"{name} is not on PATH, in ${variable}, beside dlbatch nor in "
                         f"{_CHECKOUT}/build/*/tools; build it or give --{name} PATH")
    return os.path.abspath(found)


def _job_name(output: str) -> str:
    name = Path(output).name
    name = re.sub(r"#+|%0?\d*d", "", name[: -len(Path(name).suffix) or None])
    return name.strip("._- ") or "job"


def _check_scene(scene: str) -> None:
    """The scene must be a regular file dlbatch can read (stat, not open: a FIFO would block)."""
    try:
        mode = os.stat(scene).st_mode
    except OSError as e:
        if e.errno == errno.ENOENT:
            raise UsageError(f"scene {scene} does not exist") from None
        raise UsageError(f"scene {scene}: {e.strerror}") from None
    if stat.S_ISDIR(mode):
        raise UsageError(f"scene {scene} is a directory, not a scene file")
    if not stat.S_ISREG(mode):
        raise UsageError(f"scene {scene} is not a regular file")
    if not os.access(scene, os.R_OK):
        raise UsageError(f"scene {scene} cannot be read (permission denied)")


def _make_folders(folders: list[tuple[str, Path]]) -> None:
    """Creates each folder (with its parents) and checks that a file can be created in it, by
    creating and removing one: access() says yes to root even on /proc. When one cannot be
    made, the folders made before it go again, and the UsageError names its flag."""
    made: list[Path] = []
    try:
        for flag, folder in folders:
            try:
                if folder.exists() and not folder.is_dir():
                    raise UsageError(f"{flag}: {folder} is not a folder")
                top = next((p for p in reversed([folder, *folder.parents]) if not p.exists()),
                           None)
            except OSError as e:  # e.g. a name too long
                raise UsageError(f"{flag}: {folder}: {e.strerror}") from None
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise UsageError(f"{flag}: cannot create the folder {folder}: "
                                 f"{e.strerror}") from None
            if top is not None:
                made.append(top)
            try:
                fd, probe = tempfile.mkstemp(dir=folder, prefix=".dlbatch-probe-")
            except OSError as e:
                raise UsageError(f"{flag}: cannot write in the folder {folder}: "
                                 f"{e.strerror}") from None
            os.close(fd)
            os.unlink(probe)
    except UsageError:
        for top in reversed(made):
            shutil.rmtree(top, ignore_errors=True)  # made just now, holding only folders
        raise


def _parse_frames(flag: str, spec: str) -> list[int]:
    try:
        return parse_frames(spec)
    except FrameRangeError as e:
        raise UsageError(f"{flag}: {e}") from None


def _validate_cluster(args: argparse.Namespace) -> None:
    jobqueue = args.slurm or args.pbs
    if args.workers is not None and (args.scheduler or jobqueue):
        raise UsageError("--workers is for the LocalCluster (with --slurm/--pbs: --jobs)")
    if args.dashboard is not None and (args.scheduler or jobqueue):
        raise UsageError("--dashboard is for the LocalCluster")
    if args.connect_timeout is not None and not args.scheduler:
        raise UsageError("--connect-timeout: only with --scheduler")
    given = [f"--{name.replace('_', '-')}" for name in
             ("queue", "account", "cores", "memory", "walltime", "interface", "job_extra",
              "print_job_script") if getattr(args, name)]
    if given and not jobqueue:
        raise UsageError(f"{', '.join(given)}: only with --slurm or --pbs")
    if jobqueue:
        import dask
        import dask_jobqueue  # noqa: F401  (loads the jobqueue.* configuration)

        system = "slurm" if args.slurm else "pbs"
        lacking = [f"--{name}" for name in ("cores", "memory") if getattr(args, name) is None
                   and dask.config.get(f"jobqueue.{system}.{name}", None) is None]
        if lacking:
            raise UsageError(f"--{system} needs {' and '.join(lacking)} per job (or "
                             f"jobqueue.{system}.cores/memory in the Dask configuration)")


def _validate(args: argparse.Namespace, extra: list[str]) -> list[int]:
    frames = _parse_frames("--frames", args.frames)
    if len(frames) > 1 and not has_placeholder(args.output):
        raise UsageError(f"-o: '{args.output}' has no frame number (#### or %04d) for the "
                         f"{len(frames)} frames of --frames {args.frames}")
    if Path(args.output).suffix.lower() not in _IMAGE_EXTENSIONS:
        raise UsageError(f"-o: {args.output}: unknown image extension (expected .exr, .png, "
                         ".jpg or .tif)")
    if (placeholder_width(args.output) or 0) > MAX_FRAME_WIDTH:
        raise UsageError(f"-o: {args.output}: the frame number is padded to more than "
                         f"{MAX_FRAME_WIDTH} digits")
    _check_scene(args.scene)
    _check_extra(extra, _MANAGED_FLAGS)
    _validate_cluster(args)
    return frames


def _open_cluster(args: argparse.Namespace, log_root: Path) -> AbstractContextManager[Cluster]:
    from dlbatch import cluster

    if args.scheduler:
        return cluster.scheduler_cluster(
            args.scheduler, args.threads,
            _CONNECT_TIMEOUT if args.connect_timeout is None else args.connect_timeout)
    if args.slurm or args.pbs:
        return cluster.jobqueue_cluster(_jobqueue_options(args, log_root), args.retries)
    return cluster.local_cluster(
        cluster.LocalOptions(workers=args.workers, threads=args.threads,
                             dashboard=args.dashboard), args.retries)


def _jobqueue_options(args: argparse.Namespace, log_root: Path) -> JobQueueOptions:
    from dlbatch.cluster import JobQueueOptions

    return JobQueueOptions(system="slurm" if args.slurm else "pbs", queue=args.queue,
                           account=args.account, cores=args.cores, memory=args.memory,
                           walltime=args.walltime, jobs=args.jobs, interface=args.interface,
                           job_extra=args.job_extra, threads=args.threads,
                           log_directory=str(log_root / "jobs"))


def _print_job_script(args: argparse.Namespace, log_root: Path) -> int:
    from dlbatch.cluster import make_jobqueue_cluster

    try:
        batch = make_jobqueue_cluster(_jobqueue_options(args, log_root), args.retries)
    except ValueError as e:  # dask-jobqueue's word on missing cores/memory
        raise UsageError(str(e)) from None
    try:
        print(batch.job_script())
    finally:
        batch.close()
    return 0


@contextmanager
def _connected(args: argparse.Namespace, log_root: Path) -> Iterator[Cluster]:
    """The cluster of the command line, connected, and closed at the end."""
    with ExitStack() as stack:
        try:
            cluster = stack.enter_context(_open_cluster(args, log_root))
        except ValueError as e:  # e.g. dask-jobqueue without cores or memory
            raise UsageError(str(e)) from None
        except OSError as e:  # a scheduler that cannot be reached
            raise Failure(f"cannot start or reach the cluster: {e}") from None
        yield cluster


def _run_name(output: str) -> str:
    return f"{_job_name(output)}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"


def render(args: argparse.Namespace, extra: list[str]) -> int:
    frames = _validate(args, extra)
    output = os.path.abspath(args.output)
    log_root = Path(os.path.abspath(args.log_dir)) if args.log_dir else Path(output).parent / "logs"
    if args.print_job_script:
        return _print_job_script(args, log_root)

    dlrender = _find_binary(args.dlrender, "dlrender")
    from dlbatch.job import Job, Progress, run_job, summary_lines

    log_dir = log_root / _run_name(output)
    _make_folders([("-o", Path(output).parent), ("--log-dir", log_dir)])
    started = time.monotonic()
    with _connected(args, log_root) as cluster:
        if not args.quiet:
            print(f"dlbatch: {len(frames)} frames ({args.frames}) in chunks of {args.chunk} on "
                  f"{cluster.description}, started in {time.monotonic() - started:.1f} s; "
                  f"logs in {log_dir}", file=sys.stderr, flush=True)
        job = Job(scene=os.path.abspath(args.scene), frames=frames, output=output,
                  log_dir=str(log_dir), dlrender=dlrender, chunk_size=args.chunk,
                  retries=args.retries, skip_existing=args.skip_existing, timeout=args.timeout,
                  threads=cluster.threads, extra=extra)
        progress = Progress(len(frames), -(-len(frames) // args.chunk), quiet=args.quiet)
        report = run_job(cluster.client, job, progress, resource=cluster.resource)
    for line in summary_lines(report):
        print(line, file=sys.stderr)
    if report.refused:
        return 2
    return 1 if report.missing else 0


def fit(args: argparse.Namespace, extra: list[str]) -> int:
    from dlbatch.fit import FitError, FitSettings, run_fit

    frames = _parse_frames("--frames", args.frames)
    validation_frames = (frames if args.validation_frames is None
                         else _parse_frames("--validation-frames", args.validation_frames))
    spp_list = parse_spp_list(args.spp_list)
    if Path(args.output).suffix.lower() != ".json" or has_placeholder(args.output):
        raise UsageError(f"-o: {args.output}: expected the parameters' .json file, one for all "
                         "the frames")
    if os.path.isdir(args.output):
        raise UsageError(f"-o: {args.output} is a folder")
    _check_scene(args.scene)
    for flag, value, suffix in (("--report", args.report, ".json"),
                                ("--plot", args.plot, ".png")):
        if value is not None and Path(value).suffix.lower() != suffix:
            raise UsageError(f"{flag}: {value}: expected a {suffix} file")
    _check_extra(extra, _FIT_MANAGED_FLAGS)
    _validate_cluster(args)

    output = Path(os.path.abspath(args.output))
    workdir = Path(os.path.abspath(args.workdir)) if args.workdir else \
        output.with_name(output.name + ".work")
    log_root = Path(os.path.abspath(args.log_dir)) if args.log_dir else workdir / "logs"
    if args.print_job_script:
        return _print_job_script(args, log_root)
    dlrender = _find_binary(args.dlrender, "dlrender")
    dlfit = _find_binary(args.dlfit, "dlfit", beside=dlrender)

    settings = FitSettings(
        scene=os.path.abspath(args.scene), frames=frames, validation_frames=validation_frames,
        params=str(output), workdir=str(workdir),
        report=os.path.abspath(args.report) if args.report else
        str(output.with_suffix(".report.json")),
        plot=os.path.abspath(args.plot) if args.plot else str(output.with_suffix(".report.png")),
        log_dir=str(log_root / _run_name(str(output))), dlrender=dlrender, dlfit=dlfit,
        reference_pixels=args.reference_pixels, reference_samples=args.reference_samples,
        seed=args.seed, mode=args.mode, resolution=args.resolution, spp_list=spp_list,
        validation_seeds=args.validation_seeds,
        ground_truth_spp=args.ground_truth_spp, max_iterations=args.max_iterations,
        objective=args.objective, family=args.family, baseline=args.baseline,
        emitted=args.with_emitted,
        chunk_size=args.chunk, retries=args.retries, timeout=args.timeout, extra=extra,
        quiet=args.quiet)
    _make_folders([("-o", output.parent), ("--workdir", workdir),
                   ("--log-dir", Path(settings.log_dir))])
    started = time.monotonic()
    with _connected(args, log_root) as cluster:
        if not args.quiet:
            print(f"dlbatch: fit: {cluster.description}, started in "
                  f"{time.monotonic() - started:.1f} s; work folder {workdir}, logs in "
                  f"{settings.log_dir}", file=sys.stderr, flush=True)
        try:
            return run_fit(cluster, settings)
        except FitError as e:
            raise Failure(str(e)) from None


def _catch_ctrl_c() -> None:
    """Ctrl-C (SIGINT) raises KeyboardInterrupt, however dlbatch was started. Python installs
    that handler only when SIGINT is at its default on start-up; a SIGINT ignored by whoever
    started dlbatch is inherited as ignored (a shell without job control, a script, runs
    `cmd &` with SIGINT and SIGQUIT ignored), and then neither a Ctrl-C nor `kill -INT` would
    stop dlbatch, its cluster and its dlrender processes. An ignored SIGINT is taken as a
    side effect of how dlbatch was started, not as a wish: `nohup` ignores SIGHUP only, and a
    job that must not be stopped by SIGINT can be started with `setsid`, away from the
    terminal. A handler set by a program that calls main() itself is kept."""
    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, signal.SIG_DFL):
        signal.signal(signal.SIGINT, signal.default_int_handler)


def one_line(message: object, longest: int = 240) -> str:
    """An error message as one readable line: control characters escaped (a newline in a path
    would split it) and every run of more than `longest` characters without a space (a pasted
    50 MB path, say) cut to that with "...", so that the reason after it stays in view."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(message))
    return re.sub(r"\S{%d,}" % (longest + 1), lambda m: m.group(0)[:longest] + "...", text)


def main(argv: Sequence[str] | None = None) -> int:
    _catch_ctrl_c()
    try:
        own, extra = split_extra(sys.argv[1:] if argv is None else argv)
        args = build_parser().parse_args(own)
        if args.command == "render":
            return render(args, extra)
        if args.command == "fit":
            return fit(args, extra)
        raise AssertionError(args.command)
    except UsageError as e:
        print(f"dlbatch: error: {one_line(e)}", file=sys.stderr)
        return 2
    except Failure as e:
        print(f"dlbatch: error: {one_line(e)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("dlbatch: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001  (never a traceback: one line, as for the others)
        why = " ".join(str(e).split()) or "no message"
        print(f"dlbatch: error: {type(e).__name__}: {one_line(why[:300])}", file=sys.stderr)
        return 1
