"""``dlbatch fit``: reference data on the cluster, the fit with dlfit, and its validation.

1. Reference data: ``dlrender --reference-data WORKDIR/reference/ref.####.dlref`` of every
   frame, on the cluster (docs/alpha_fitting.md describes the file).
2. The fit: ``dlfit --family FAMILY --spp S`` on those files, here, writing the parameters to
   -o (S: ``objective_spp``, the spp the fit is for).
3. Validation, on the cluster, with seeds the reference data did not use: a per-light ground
   truth of each frame with its variance image, held-out reference data of each frame at the
   validation seed, and for every spp and each of ``validation_seeds`` seeds the baseline
   (dlrender's default, or ``--mode MODE --alpha NAME``) and ``--mode MODE --alpha
   fitted:PARAMS``, each with its render time.
4. The report (fit_report.py): ``dlfit --evaluate`` of the fitted and of the start parameters
   on the held-out data (the fit's own prediction, on data it was not fitted to); MSE, relMSE
   and the median pixel error against the ground truth, time per frame, their equal-spp and
   equal-time ratios (fitted over the baseline, with standard errors from the seeds) and a
   conclusion whose first line is the verdict, as JSON and as a plot.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dlbatch import fit_report
from dlbatch.chunk import expand_pattern
from dlbatch.cluster import Cluster, machine_cores
from dlbatch.frames import format_frames
from dlbatch.image_compare import ImageCompareError, compare_frame
from dlbatch.job import Job, Progress, Report, run_jobs, summary_lines

METHODS = ("baseline", "fitted")
_SEED_RANGE = 1 << 64


class FitError(Exception):
    """A phase that could not be done (reference frames missing, dlfit failing); one line."""


@dataclass(frozen=True)
class FitSettings:
    """What ``dlbatch fit`` was asked for; paths absolute, as the workers see them."""

    scene: str
    frames: list[int]  # of the reference data
    validation_frames: list[int]
    params: str  # -o: dlfit's parameters
    workdir: str  # reference data and validation renders
    report: str
    plot: str
    log_dir: str  # this run's log folder
    dlrender: str
    dlfit: str
    reference_pixels: int = 4096
    reference_samples: int = 64
    seed: int = 0  # the reference data's; the ground truth uses seed + 1, validation seed + 2 on
    mode: str = "union"
    resolution: str | None = None
    spp_list: list[int] = field(default_factory=lambda: [1, 2, 4, 8, 16])
    # Each compared render is repeated at this many seeds: the spread of the ratios over them is
    # the report's error bar.
    validation_seeds: int = 3
    ground_truth_spp: int = 1024
    max_iterations: int | None = None
    objective: str = "absolute"  # dlfit --objective, for the fit and the held-out evaluation
    family: str = "auto"  # dlfit --family
    # What the fitted renders are compared with: an alpha strategy at --mode ``mode`` (tree:
    # dlrender's default alpha, the fit's start), or "default", dlrender with neither --mode nor
    # --alpha (what a user gets without the fit).
    baseline: str = "tree"
    # Validation images with luminaires seen directly (dlrender without --no-emitted). Off by
    # default: a lamp's edge in a pixel is camera-jitter noise, the same for every alpha, that
    # would swamp what alpha changes in the image MSE.
    emitted: bool = False
    chunk_size: int = 4
    retries: int = 2
    timeout: float | None = None
    extra: list[str] = field(default_factory=list)  # flags for every dlrender run
    quiet: bool = False

    @property
    def ground_truth_seed(self) -> int:
        return (self.seed + 1) % _SEED_RANGE

    @property
    def validation_seed(self) -> int:
        return (self.seed + 2) % _SEED_RANGE

    @property
    def sampler(self) -> str | None:
        """The last --sampler of the dlrender flags after '--', in either spelling; None if
        they name none."""
        sampler = None
        for i, arg in enumerate(self.extra):
            if arg == "--sampler" and i + 1 < len(self.extra):
                sampler = self.extra[i + 1]
            elif arg.startswith("--sampler="):
                sampler = arg.split("=", 1)[1]
        return sampler

    @property
    def objective_spp(self) -> int:
        """dlfit --spp, for the fit and the held-out evaluation: dlrender's Sobol sampler
        stratifies the luminaire choice over a pixel's samples, which dlfit weighs for this
        many; the largest spp compared, since the fit is for the renders that take longest.
        1 when the dlrender flags after '--' ask for --sampler independent (no strata)."""
        return 1 if self.sampler == "independent" else max(self.spp_list)

    def method_flags(self, method: str) -> list[str]:
        """The dlrender flags that make a validation render ``method``'s: none for the default
        baseline, --mode and --alpha for the others."""
        if method == "fitted":
            return ["--mode", self.mode, "--alpha", f"fitted:{self.params}"]
        return [] if self.baseline == "default" else ["--mode", self.mode, "--alpha",
                                                      self.baseline]

    def render_seed(self, index: int) -> int:
        """The seed of the compared renders' repeat ``index``; the first is the held-out
        reference data's."""
        return (self.validation_seed + index) % _SEED_RANGE

    def reference_pattern(self) -> str:
        return str(Path(self.workdir) / "reference" / "ref.####.dlref")

    def heldout_pattern(self) -> str:
        return str(Path(self.workdir) / "heldout" / "ref.####.dlref")

    @property
    def start_params(self) -> str:
        """The fit's starting point as a parameters file, for dlfit --evaluate."""
        return str(Path(self.workdir) / "start.params.json")

    def truth_pattern(self) -> str:
        return str(Path(self.workdir) / "validation" / "truth.####.exr")

    def variance_pattern(self) -> str:
        return str(Path(self.workdir) / "validation" / "truth.variance.####.exr")

    def render_pattern(self, method: str, spp: int, index: int) -> str:
        return str(Path(self.workdir) / "validation"
                   / f"{method}.spp{spp:04d}.seed{index}.####.exr")


def _say(settings: FitSettings, line: str) -> None:
    if not settings.quiet:
        print(f"dlbatch: fit: {line}", file=sys.stderr, flush=True)


def _error(line: str) -> None:
    print(f"dlbatch: error: {line}", file=sys.stderr, flush=True)


def _frames(frames: list[int]) -> str:
    return f"{len(frames)} frame{'s' if len(frames) != 1 else ''} ({format_frames(frames)})"


def _megabytes(size: int) -> str:
    return f"{size / 1e6:.2f} MB" if size < 1e9 else f"{size / 1e9:.2f} GB"


# ------------------------------------------------------------------------------------------------
# The jobs


def _job(settings: FitSettings, cluster: Cluster, name: str, frames: list[int], output: str,
         extra: list[str], log_dir: str, output_flag: str = "-o") -> Job:
    common = ["--resolution", settings.resolution] if settings.resolution else []
    return Job(scene=settings.scene, frames=frames, output=output, log_dir=log_dir,
               dlrender=settings.dlrender, chunk_size=settings.chunk_size,
               retries=settings.retries, timeout=settings.timeout, threads=cluster.threads,
               extra=common + extra + settings.extra, name=name, output_flag=output_flag)


def reference_job(settings: FitSettings, cluster: Cluster) -> Job:
    return _job(settings, cluster, "reference", settings.frames, settings.reference_pattern(),
                ["--reference-pixels", str(settings.reference_pixels),
                 "--reference-samples", str(settings.reference_samples),
                 "--seed", str(settings.seed), "--mode", settings.mode],
                str(Path(settings.log_dir) / "reference"), output_flag="--reference-data")


def validation_jobs(settings: FitSettings,
                    cluster: Cluster) -> tuple[Job, Job, dict[tuple[str, int, int], Job]]:
    """The ground truth's job, the held-out reference data's (the validation frames at the
    validation seed, for dlfit --evaluate), and one job per method, spp and seed. The ground
    truth goes first and the largest spp next (the longest chunks first leave the shortest
    tail); at each spp and seed the two methods go one after the other, so they share the
    cluster's load alike."""
    log_dir = str(Path(settings.log_dir) / "validation")
    frames = settings.validation_frames
    emitted = [] if settings.emitted else ["--no-emitted"]
    truth = _job(settings, cluster, "truth", frames, settings.truth_pattern(),
                 # Independent samples unless the user names a sampler: its --variance-out is
                 # then exactly its noise (Sobol's strata would make that an upper bound),
                 # which the report subtracts.
                 [*emitted, "--mode", "per-light",
                  *(["--sampler", "independent"] if settings.sampler is None else []),
                  "--spp", str(settings.ground_truth_spp),
                  "--seed", str(settings.ground_truth_seed),
                  "--variance-out", settings.variance_pattern()], log_dir)
    heldout = _job(settings, cluster, "heldout", frames, settings.heldout_pattern(),
                   ["--reference-pixels", str(settings.reference_pixels),
                    "--reference-samples", str(settings.reference_samples),
                    "--seed", str(settings.validation_seed), "--mode", settings.mode],
                   log_dir, output_flag="--reference-data")
    renders: dict[tuple[str, int, int], Job] = {}
    for spp in sorted(settings.spp_list, reverse=True):
        for index in range(settings.validation_seeds):
            for method in METHODS:
                renders[method, spp, index] = _job(
                    settings, cluster, f"{method}-{spp}spp-seed{index}", frames,
                    settings.render_pattern(method, spp, index),
                    [*emitted, *settings.method_flags(method), "--spp", str(spp),
                     "--seed", str(settings.render_seed(index))], log_dir)
    return truth, heldout, renders


_TRY = re.compile(r"\.try(\d+)\.stats\.json$")


def frame_seconds(job: Job, key: str = "render_seconds") -> dict[int, float]:
    """dlrender's own time of each frame of ``job`` from its --stats-json files (``key``:
    "reference_seconds" for reference data); a frame rendered again by a retry counts the
    retry's time."""
    seconds: dict[int, float] = {}
    tries = []
    for path in Path(job.log_dir).glob(f"{job.name}.chunk*.try*.stats.json"):
        if m := _TRY.search(path.name):
            tries.append((int(m.group(1)), path.name, path))
    for _, _, path in sorted(tries):
        try:
            stats = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        for entry in stats if isinstance(stats, list) else []:
            try:
                seconds[int(float(entry["frame"]))] = float(entry[key])
            except (KeyError, TypeError, ValueError):
                continue
    return seconds


def _failures(job: Job, report: Report) -> list[dict[str, Any]]:
    """The frames of ``job`` missing at the end, with each chunk's reason and log."""
    failed = []
    missing = set(report.missing)
    for chunk in report.chunks:
        frames = [f for f in chunk.frames if f in missing]
        if frames:
            failed.append({"render": job.name, "frames": frames, "frames_spec":
                           format_frames(frames), "error": chunk.error or "not rendered",
                           "log": chunk.log})
    return failed


def _run_phase(settings: FitSettings, cluster: Cluster, jobs: list[Job]) -> list[Report]:
    chunks = sum(-(-len(job.frames) // job.chunk_size) for job in jobs)
    progress = Progress(sum(len(job.frames) for job in jobs), chunks, quiet=settings.quiet)
    reports = run_jobs(cluster.client, jobs, progress, resource=cluster.resource)
    summary = {"jobs": [{"name": job.name, **report.to_json()}
                        for job, report in zip(jobs, reports)]}
    (Path(jobs[0].log_dir) / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return reports


# ------------------------------------------------------------------------------------------------
# The fit


def _last_error(text: str) -> str:
    """The last line of ``text`` that says "error", else its last line."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    errors = [line for line in lines if "error" in line.lower()]
    return (errors or lines or ["no output"])[-1]


# The keys of a visibility object (docs/alpha_fitting.md, "params.json"); dlrender checks their
# values, dlbatch the log weights it rewrites for the start (write_start_params).
VISIBILITY_KEYS = ("cells", "min", "max", "lanes", "tree_leaf_size", "log_weights")


def load_params(path: str) -> dict[str, Any]:
    """dlfit's params.json, checked for what the report and dlrender need: an object with
    either ``parameters`` (the features family), all finite numbers, or ``visibility`` (tree x
    visibility) with every key and finite ``log_weights``; never both, which dlrender
    refuses."""
    try:
        params = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise FitError(f"dlfit wrote no readable parameters to {path}: {e}") from None
    if not isinstance(params, dict):
        raise FitError(f"{path}: not a JSON object")
    if "parameters" in params and "visibility" in params:
        raise FitError(f"{path}: both a 'parameters' and a 'visibility' object")
    if "visibility" in params:
        _check_visibility(path, params["visibility"])
        return params
    parameters = params.get("parameters")
    if not isinstance(parameters, dict) or not parameters:
        raise FitError(f"{path}: no 'parameters' or 'visibility' object")
    for name, value in parameters.items():
        if not _finite(value):
            raise FitError(f"{path}: parameters.{name} is {value!r}, not a finite number")
    return params


def _check_visibility(path: str, visibility: Any) -> None:
    if not isinstance(visibility, dict):
        raise FitError(f"{path}: 'visibility' is {visibility!r}, not an object")
    for key in VISIBILITY_KEYS:
        if key not in visibility:
            raise FitError(f"{path}: visibility.{key} is missing")
    weights = visibility["log_weights"]
    if not isinstance(weights, list) or not weights:
        raise FitError(f"{path}: visibility.log_weights is {weights!r}, not a non-empty list")
    for i, value in enumerate(weights):
        if not _finite(value):
            raise FitError(f"{path}: visibility.log_weights[{i}] is {value!r}, not a finite "
                           f"number")


def _run_dlfit(settings: FitSettings, arguments: list[str], log_name: str,
               what: str) -> float:
    """Runs dlfit with ``arguments``, its output to ``log_name`` in the run's log folder;
    returns its wall time. Raises FitError naming ``what`` failed, dlfit's last error line and
    the log."""
    command = [settings.dlfit, *arguments]
    log_path = Path(settings.log_dir) / log_name
    started = time.monotonic()
    try:
        result = subprocess.run(command, stdin=subprocess.DEVNULL, capture_output=True,
                                text=True, errors="replace")
    except OSError as e:
        raise FitError(f"--dlfit: cannot run {settings.dlfit}: {e.strerror or e}") from None
    seconds = time.monotonic() - started
    log_path.write_text(f"dlbatch: {' '.join(command)}\n{result.stdout}{result.stderr}"
                        f"dlbatch: dlfit exited with status {result.returncode} "
                        f"(ran {seconds:.3f} s)\n")
    if result.returncode != 0:
        raise FitError(f"{what} failed (exit status {result.returncode}): "
                       f"{_last_error(result.stderr or result.stdout)} (log: {log_path})")
    return seconds


def run_dlfit(settings: FitSettings, files: list[str]) -> tuple[dict[str, Any], float]:
    """Runs dlfit on ``files`` and moves its parameters to -o; returns them and dlfit's wall
    time. dlfit writes to a temporary file beside -o, so a failed fit leaves -o as it was.
    dlfit's output goes to dlfit.log in the run's log folder."""
    params = Path(settings.params)
    temporary = params.with_name(f".{params.stem}.tmp-{os.getpid()}{params.suffix}")
    arguments = [*files, "-o", str(temporary), "--objective", settings.objective,
                 "--spp", str(settings.objective_spp), "--family", settings.family]
    if settings.max_iterations is not None:
        arguments += ["--max-iterations", str(settings.max_iterations)]
    try:
        seconds = _run_dlfit(settings, arguments, "dlfit.log", "dlfit")
        fitted = load_params(str(temporary))
        os.replace(temporary, params)
    finally:
        temporary.unlink(missing_ok=True)
    return fitted, seconds


# The features family's starting point (docs/alpha_fitting.md): the estimate strategy up to
# the features' clamp. Every other parameter of the family is 0 there.
START = {"estimate": 1.0, "floor": 0.1}


def start_params(fitted: dict[str, Any]) -> dict[str, Any]:
    """The fit's starting point in fitted's format and family: for tree x visibility its grid
    with every log weight 0 (exactly the light tree: dlrender renders it as --alpha tree); for
    the features, fitted's parameter names, every parameter 0 but START's."""
    start = {"format": fitted.get("format"), "version": fitted.get("version")}
    if fit_report.family_of(fitted) == "visibility":
        grid = fitted["visibility"]
        start["visibility"] = {**grid, "log_weights": [0.0] * len(grid["log_weights"])}
    else:
        start["parameters"] = {name: START.get(name, 0.0) for name in fitted["parameters"]}
    return start


def write_start_params(settings: FitSettings, fitted: dict[str, Any]) -> str:
    """Writes the fit's starting point (start_params) as a parameters file beside the work."""
    start = start_params(fitted)
    path = Path(settings.start_params)
    path.write_text(json.dumps(start, indent=2) + "\n")
    return str(path)


def evaluate(settings: FitSettings, params: str, files: list[str],
             label: str) -> tuple[dict[str, Any], float]:
    """``dlfit FILES --evaluate PARAMS``: its evaluation (objective, predicted_variance,
    records) and wall time. The evaluation goes to evaluate.LABEL.json in the held-out folder,
    dlfit's output to dlfit-evaluate-LABEL.log in the run's log folder."""
    out = Path(settings.heldout_pattern()).parent / f"evaluate.{label}.json"
    seconds = _run_dlfit(settings, [*files, "--evaluate", params, "-o", str(out),
                                    "--objective", settings.objective,
                                    "--spp", str(settings.objective_spp)],
                         f"dlfit-evaluate-{label}.log", f"dlfit --evaluate {label}")
    try:
        evaluation = json.loads(out.read_text())
    except (OSError, ValueError) as e:
        raise FitError(f"dlfit --evaluate wrote no readable evaluation to {out}: {e}") from None
    value = evaluation.get("predicted_variance") if isinstance(evaluation, dict) else None
    if not _finite(value):
        raise FitError(f"{out}: predicted_variance is {value!r}, not a finite number")
    return evaluation, seconds


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def heldout_prediction(settings: FitSettings, fitted: dict[str, Any], job: Job,
                       missing: set[int]) -> dict[str, Any]:
    """dlfit's predicted variance of the start and of the fitted parameters on the held-out
    reference data of the frames ``job`` rendered; on failure the figures are None and
    ``error`` says why."""
    frames = [f for f in job.frames if f not in missing]
    files = [expand_pattern(job.output, f) for f in frames]
    result: dict[str, Any] = {
        "frames": frames, "seed": settings.validation_seed, "files": len(files),
        "bytes": sum(os.path.getsize(f) for f in files),
        "seconds": sum(frame_seconds(job, "reference_seconds").values()),
        "start_params": settings.start_params, "records": None,
        "objective_start": None, "objective_fitted": None,
        "predicted_variance_start": None, "predicted_variance_fitted": None,
        "evaluate_seconds": None, "error": None}
    if not files:
        result["error"] = "no held-out reference data: every frame of it failed"
        return result
    start = write_start_params(settings, fitted)
    # Two small runs side by side: most of each is dlfit's start-up.
    with ThreadPoolExecutor(max_workers=2) as pool:
        runs = {label: pool.submit(evaluate, settings, params, files, label)
                for label, params in (("start", start), ("fitted", settings.params))}
    try:
        seconds = 0.0
        for label, run in runs.items():
            evaluation, took = run.result()
            seconds = max(seconds, took)
            result[f"objective_{label}"] = evaluation.get("objective")
            result[f"predicted_variance_{label}"] = evaluation["predicted_variance"]
            result["records"] = evaluation.get("records")
        result["evaluate_seconds"] = seconds
    except FitError as e:
        result["error"] = str(e)
    return result


# ------------------------------------------------------------------------------------------------
# Measuring the validation renders


def measure(settings: FitSettings, truth: Job, renders: dict[tuple[str, int, int], Job],
            missing: dict[str, set[int]]) -> fit_report.Measurements:
    """Each frame's errors of every render against its ground truth (each image read once;
    frames in parallel), what the ground truth's own noise adds
    to them, and every render time."""
    keys = list(renders)

    def one(frame: int) -> tuple[int, Any]:
        present = [k for k in keys if frame not in missing[renders[k].name]]
        # A retry skips a ground truth whose image is complete: its variance may be missing.
        variance = expand_pattern(settings.variance_pattern(), frame)
        errors = compare_frame(expand_pattern(settings.truth_pattern(), frame),
                               [expand_pattern(renders[k].output, frame) for k in present],
                               variance=variance if os.path.isfile(variance) else None)
        return frame, (errors.truth_noise, dict(zip(present, errors.renders)))

    frames = [f for f in settings.validation_frames if f not in missing[truth.name]]
    with ThreadPoolExecutor(max_workers=machine_cores()) as pool:
        try:
            results = dict(pool.map(one, frames))
        except ImageCompareError as e:
            raise FitError(f"cannot measure the validation renders: {e}") from None
    times = {k: frame_seconds(job) for k, job in renders.items()}
    return fit_report.Measurements(
        truth_noise={f: noise for f, (noise, _) in results.items()},
        truth_seconds=frame_seconds(truth),
        errors={k: {f: errs[k] for f, (_, errs) in results.items() if k in errs} for k in keys},
        seconds=times)


# ------------------------------------------------------------------------------------------------
# The whole of it


def run_fit(cluster: Cluster, settings: FitSettings) -> int:
    """Runs the four phases; returns the exit status (0: everything done, 1: validation frames
    or the held-out prediction failed, listed in the report, 2: dlrender refused its command
    line). Raises FitError when a phase cannot be done at all."""
    started = time.monotonic()
    for folder in ("reference", "heldout", "validation"):
        (Path(settings.workdir) / folder).mkdir(parents=True, exist_ok=True)

    # 1. Reference data.
    job = reference_job(settings, cluster)
    _say(settings, f"[1/4] reference data: {_frames(settings.frames)}, "
                   f"{settings.reference_pixels} pixels x "
                   f"{settings.reference_samples} samples per luminaire, seed {settings.seed}, "
                   f"into {Path(job.output).parent}")
    (report,) = _run_phase(settings, cluster, [job])
    if report.refused or report.missing:
        for line in summary_lines(report)[1:]:
            print(line, file=sys.stderr)
        if report.refused:
            return 2
        raise FitError(f"no fit: the reference data of {len(report.missing)} of "
                       f"{len(settings.frames)} frames is missing")
    files = [expand_pattern(job.output, f) for f in settings.frames]
    data_bytes = sum(os.path.getsize(f) for f in files)
    reference = {"files": len(files), "bytes": data_bytes, "wall_seconds": report.wall_seconds,
                 "seconds": sum(frame_seconds(job, "reference_seconds").values())}
    _say(settings, f"reference data: {len(files)} file{'s' if len(files) != 1 else ''}, "
                   f"{_megabytes(data_bytes)}, "
                   f"{report.wall_seconds:.1f} s")

    # 2. The fit.
    _say(settings, f"[2/4] dlfit --family {settings.family} --spp {settings.objective_spp} on "
                   f"{len(files)} files ({_megabytes(data_bytes)})")
    params, fit_seconds = run_dlfit(settings, files)
    before, after = params.get("objective_before"), params.get("objective_after")
    change = ""
    if isinstance(before, (int, float)) and isinstance(after, (int, float)) and before > 0:
        change = f": objective {before:.4g} -> {after:.4g} ({after / before - 1:+.1%})"
    _say(settings, f"fitted {fit_report.family_of(params)} in {fit_seconds:.1f} s{change}; wrote "
                   f"{settings.params}")

    # 3. Validation renders and held-out reference data.
    truth, heldout, renders = validation_jobs(settings, cluster)
    baseline = fit_report.baseline_phrase(settings.baseline, settings.method_flags("baseline"))
    jobs = [truth, heldout, *renders.values()]
    _say(settings, f"[3/4] validation: {_frames(settings.validation_frames)} x (a per-light "
                   f"ground truth at {settings.ground_truth_spp} spp + held-out reference data "
                   f"+ {baseline} and fitted at spp {','.join(map(str, settings.spp_list))} "
                   f"x {settings.validation_seeds} seeds), seeds {settings.validation_seed} "
                   f"onwards")
    reports = _run_phase(settings, cluster, jobs)
    if any(r.refused for r in reports):
        for r in reports:
            for line in summary_lines(r)[1:]:
                print(line, file=sys.stderr)
        return 2
    failed = [f for j, r in zip(jobs, reports) for f in _failures(j, r)]
    for f in failed:
        _error(f"validation {f['render']} frames {f['frames_spec']}: {f['error']}"
               + (f" (log: {f['log']})" if f["log"] else ""))
    _say(settings, f"validation renders: {sum(r.rendered for r in reports)} of "
                   f"{sum(r.frames for r in reports)} done, {reports[0].wall_seconds:.1f} s")

    # 4. The held-out prediction and the report.
    missing = {j.name: set(r.missing) for j, r in zip(jobs, reports)}
    prediction = heldout_prediction(settings, params, heldout, missing[heldout.name])
    if prediction["error"]:
        _error(f"held-out prediction: {prediction['error']}")
    else:
        _say(settings, f"held-out prediction ({prediction['records']} records of "
                       f"{_frames(prediction['frames'])}): predicted variance "
                       f"{prediction['predicted_variance_start']:.4g} at the start, "
                       f"{prediction['predicted_variance_fitted']:.4g} fitted")
    measurements = measure(settings, truth, renders, missing)
    result = fit_report.build_report(settings, params, fit_seconds, reference, prediction,
                                     measurements, failed, time.monotonic() - started)
    fit_report.write_json(result, settings.report)
    fit_report.write_plot(result, settings.plot)
    for entry in result["validation"]:
        _say(settings, fit_report.spp_line(entry))
    _say(settings, f"[4/4] wrote {settings.report} and {settings.plot}")
    for line in result["conclusion"].splitlines():  # the verdict first
        print(f"dlbatch: fit: {line}", file=sys.stderr, flush=True)
    return 1 if failed or prediction["error"] else 0
