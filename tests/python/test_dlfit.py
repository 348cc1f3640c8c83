"""End-to-end tests of dlfit: its refusals, a fit of a small synthetic file, and a fit on
dlrender's reference data that must lower the objective on held-out data.

The .dlref files are written here with `struct`, straight from the layout in
docs/alpha_fitting.md, so these tests also check that the documentation describes the files
dlfit reads; the objective at the start is recomputed here from the documented family too.
"""

from __future__ import annotations

import json
import math
import random
import struct
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import cli_checks

REPO_ROOT = Path(__file__).resolve().parents[2]
PARAMETERS = ["estimate", "power", "distance", "cos_receiver", "cos_luminaire", "solid_angle",
              "sun", "floor"]
START = {"estimate": 1.0, "power": 0.0, "distance": 0.0, "cos_receiver": 0.0,
         "cos_luminaire": 0.0, "solid_angle": 0.0, "sun": 0.0, "floor": 0.1}  # dl::AlphaModel{}
UNDEFINED = -1.0
CONTRIBUTES, IS_SUN = 1, 2

# ------------------------------------------------------------------------------------------------
# The .dlref layout (docs/alpha_fitting.md, version 1), little-endian without padding

HEADER = struct.Struct("<8sIIIIQ")   # magic, version, features, lights, settings, samples: 32
RECORD = struct.Struct("<iiiI")      # frame, x, y, reserved: 16
ENTRY = struct.Struct("<I6fIdd")     # flags, features, reserved, m1, m2: 48
assert (HEADER.size, RECORD.size, ENTRY.size) == (32, 16, 48)

# One entry: (flags, [6 features], m1, m2); one record: a list of `lights` entries.
Entry = tuple[int, list[float], float, float]


def dlref_bytes(records: list[list[Entry]], lights: int, samples: int = 64,
                magic: bytes = b"DLREFDAT", settings: int = 0) -> bytes:
    """settings: the header's word of mode and densities, each enumerator + 1; 0 unrecorded."""
    out = bytearray(HEADER.pack(magic, 1, 6, lights, settings, samples))
    for r, record in enumerate(records):
        assert len(record) == lights
        out += RECORD.pack(1, r % 48, r // 48, 0)
        for flags, features, m1, m2 in record:
            out += ENTRY.pack(flags, *features, 0, m1, m2)
    assert len(out) == 32 + len(records) * (16 + lights * 48)
    return bytes(out)


def write_dlref(path: Path, records: list[list[Entry]], lights: int, **kw) -> Path:
    path.write_bytes(dlref_bytes(records, lights, **kw))
    return path


def f32(v: float) -> float:
    """The value as the file stores it."""
    return struct.unpack("<f", struct.pack("<f", v))[0]


def synthetic_records(seed: int, count: int = 200, lights: int = 5) -> list[list[Entry]]:
    """Records of `lights` luminaires (the first the sun in every third record, some that cannot
    contribute, some with m2 = 0), whose moments follow an exponent of the features that the
    start does not have, so that a fit has something to find."""
    rng = random.Random(seed)
    records = []
    for r in range(count):
        record = []
        for i in range(lights):
            sun = i == 0 and r % 3 == 0
            if i > 0 and rng.random() < 0.15:
                record.append((0, [rng.uniform(0, 2) for _ in range(6)], 0.0, 0.0))
                continue
            features = [f32(math.exp(rng.uniform(-2, 2))) for _ in range(6)]
            features[3] = f32(rng.uniform(0.05, 1.0))
            if sun:
                features[2] = features[4] = features[5] = UNDEFINED
            else:
                features[4] = f32(rng.uniform(0.05, 1.0))
            weight = (features[1] ** 0.7) * features[3] * (3.0 if sun else 1.0)
            m2 = 0.0 if rng.random() < 0.1 else rng.uniform(0.5, 2.0) * weight ** 2
            m1 = math.sqrt(m2) * rng.uniform(0.2, 1.0)
            record.append((CONTRIBUTES | (IS_SUN if sun else 0), features, m1, m2))
        records.append(record)
    return records


def family_alphas(record: list[Entry], theta: dict[str, float]) -> list[float]:
    """alpha_i of the family as docs/alpha_fitting.md states it."""
    contributing = [e for e in record if e[0] & CONTRIBUTES]
    means = []
    for k in range(6):
        defined = [e[1][k] for e in contributing if e[1][k] >= 0]
        means.append(sum(defined) / len(defined) if defined else 0.0)
    s = []
    for flags, features, _, _ in record:
        if not flags & CONTRIBUTES:
            s.append(None)
            continue
        value = theta["sun"] if flags & IS_SUN else 0.0
        for k in range(6):
            if features[k] >= 0 and means[k] > 0:
                value += theta[PARAMETERS[k]] * math.log(max(features[k] / means[k], 1e-6))
        s.append(value)
    top = max(v for v in s if v is not None)
    total = sum(math.exp(v - top) for v in s if v is not None)
    floor, n = theta["floor"], len(contributing)
    return [0.0 if v is None else (1 - floor) * math.exp(v - top) / total + floor / n for v in s]


def objective(records: list[list[Entry]], theta: dict[str, float], relative: bool = False,
              spp: int = 16) -> float:
    """The documented objective at --spp ``spp`` (dlfit's default 16): the sum of
    (m2 - (1 - s) m1^2) / alpha, s = min(1, 3 / spp); relative: each record's terms over
    (sum of m1)^2 + 0.01."""
    s = min(1.0, 3.0 / spp)
    total = 0.0
    for record in records:
        alpha = family_alphas(record, theta)
        weight = 1.0
        if relative:
            weight = 1.0 / (sum(e[2] for e in record if e[0] & CONTRIBUTES) ** 2 + 0.01)
        total += weight * sum((e[3] - (1.0 - s) * e[2] ** 2) / a for e, a in zip(record, alpha)
                              if e[0] & CONTRIBUTES and e[3] > 0)
    return total


# ------------------------------------------------------------------------------------------------
# Running dlfit


def run(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout)


def run_many(commands: list[list]) -> list[subprocess.CompletedProcess]:
    with ThreadPoolExecutor(max_workers=4) as pool:
        return list(pool.map(lambda c: run(*c), commands))


def ok(result: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert result.returncode == 0, f"{result.args} failed ({result.returncode}): {result.stderr}"
    return result


def error_line(result: subprocess.CompletedProcess, *names, exit_code: int) -> str:
    return cli_checks.error_line(result, *names, exit_code=exit_code, program="dlfit")


def params_file(path: Path, theta: dict[str, float]) -> Path:
    path.write_text(json.dumps({"parameters": theta}))
    return path


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> tuple[Path, list[list[Entry]]]:
    folder = tmp_path_factory.mktemp("dlfit_valid")
    records = synthetic_records(seed=1)
    return write_dlref(folder / "valid.dlref", records, lights=5), records


# ------------------------------------------------------------------------------------------------
# Command lines: exit status 2, one line naming the flag, checked before any data is read


BAD_COMMAND_LINES = {
    "no-data": (["-o", "{out}"], ["data", "required"]),
    "no-output": (["{data}"], ["-o", "required"]),
    "zero-iterations": (["{data}", "-o", "{out}", "--max-iterations", "0"],
                        ["--max-iterations", "0"]),
    "negative-iterations": (["{data}", "-o", "{out}", "--max-iterations", "-3"],
                            ["--max-iterations", "-3"]),
    "word-iterations": (["{data}", "-o", "{out}", "--max-iterations", "ten"],
                        ["--max-iterations", "ten"]),
    "float-iterations": (["{data}", "-o", "{out}", "--max-iterations", "1e3"],
                         ["--max-iterations", "1e3"]),
    "iterations-without-value": (["{data}", "-o", "{out}", "--max-iterations"],
                                 ["--max-iterations"]),
    "negative-threads": (["{data}", "-o", "{out}", "--threads", "-1"], ["--threads", "-1"]),
    "unknown-flag": (["{data}", "-o", "{out}", "--bogus"], ["--bogus"]),
    # A missing folder is made when params.json is written; one under a device cannot be.
    "output-folder-under-a-device": (["{data}", "-o", "/dev/null/params.json"], ["-o", "is not a folder"]),
    "evaluate-without-file": (["{data}", "--evaluate"], ["--evaluate"]),
    "hold-unknown-parameter": (["{data}", "-o", "{out}", "--hold", "estimate,bogus"],
                               ["--hold", "bogus"]),
    "hold-empty-name": (["{data}", "-o", "{out}", "--hold", "power,"], ["--hold", "''"]),
    "output-is-a-folder": (["{data}", "-o", "{folder}"], ["-o", "folder"]),
    "objective-unknown": (["{data}", "-o", "{out}", "--objective", "rms"], ["--objective", "rms"]),
    "spp-zero": (["{data}", "-o", "{out}", "--spp", "0"], ["--spp", "0"]),
    "spp-word": (["{data}", "-o", "{out}", "--spp", "many"], ["--spp", "many"]),
    "hold-with-evaluate": (["{data}", "--evaluate", "{out}", "--hold", "power"],
                           ["--hold", "--evaluate"]),
}


@pytest.fixture(scope="module")
def bad_command_lines(dlfit, tmp_path_factory) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    """Every case of BAD_COMMAND_LINES, run concurrently, each in a folder of its own. The data
    file does not exist: a command line checked first never gets to it."""
    folders, commands = {}, []
    for case, (args, _) in BAD_COMMAND_LINES.items():
        folder = folders[case] = tmp_path_factory.mktemp(case)
        fill = {"data": folder / "absent.dlref", "out": folder / "params.json",
                "folder": folder}
        commands.append([dlfit, *[a.format(**fill) for a in args]])
    return {case: (result, folders[case])
            for case, result in zip(BAD_COMMAND_LINES, run_many(commands))}


@pytest.mark.parametrize("case", list(BAD_COMMAND_LINES))
def test_bad_command_line(bad_command_lines, case):
    result, folder = bad_command_lines[case]
    error_line(result, *BAD_COMMAND_LINES[case][1], exit_code=2)
    assert list(folder.iterdir()) == []


def test_output_may_not_overwrite_the_data(dlfit, valid, tmp_path):
    data = tmp_path / "data.dlref"
    data.write_bytes(valid[0].read_bytes())
    error_line(run(dlfit, data, "-o", data), "-o", "DATA", exit_code=2)
    assert data.read_bytes() == valid[0].read_bytes()


def test_evaluation_may_not_overwrite_the_parameters(dlfit, valid, tmp_path):
    params = params_file(tmp_path / "params.json", START)
    before = params.read_bytes()
    error_line(run(dlfit, valid[0], "--evaluate", params, "-o", params), "-o", "--evaluate",
               exit_code=2)
    assert params.read_bytes() == before


def test_version_and_help(dlfit):
    assert ok(run(dlfit, "--version")).stdout.strip() == "dlfit 0.1.0"
    help_text = ok(run(dlfit, "--help")).stdout
    for flag in ("-o", "--max-iterations", "--threads", "--evaluate", "--quiet"):
        assert flag in help_text


# ------------------------------------------------------------------------------------------------
# Data: exit status 1, the reader's one line naming the file, no params.json


def _lit_record(m1: float = 0.5, m2: float = 1.0) -> list[Entry]:
    features = [1.0, 2.0, 3.0, 0.5, 0.5, 0.1]
    return [(CONTRIBUTES, features, m1, m2), (CONTRIBUTES, features[::-1], 0.25, 0.5)]


def _bad_files() -> dict[str, tuple[bytes, list[str]]]:
    good = dlref_bytes([_lit_record()] * 3, lights=2)
    return {
        "wrong-magic": (dlref_bytes([_lit_record()], lights=2, magic=b"DLREFDAX"), ["DLREFDAT"]),
        "truncated": (good[:-7], ["truncated"]),
        "header-only-part": (good[:20], ["DLREFDAT"]),
        "nan-moment": (dlref_bytes([_lit_record(), _lit_record(m1=float("nan"))], lights=2),
                       ["record 1", "not finite"]),
        "infinite-moment": (dlref_bytes([_lit_record(m2=float("inf"))], lights=2),
                            ["record 0", "not finite"]),
        "negative-moment": (dlref_bytes([_lit_record(m1=-0.5, m2=1.0)], lights=2),
                            ["record 0", "negative"]),
        "zero-records": (dlref_bytes([], lights=2), ["no records"]),
        "overflowing-objective": (dlref_bytes([[(CONTRIBUTES, [1.0] * 6, 0.0, 1e308),
                                                (CONTRIBUTES, [2.0] * 6, 0.0, 1e308)]], lights=2),
                                  ["objective", "inf"]),
        "all-zero-m2": (dlref_bytes([[(CONTRIBUTES, [1.0] * 6, 0.0, 0.0),
                                      (CONTRIBUTES, [2.0] * 6, 0.0, 0.0)]] * 5, lights=2),
                        ["nothing to fit", "second moment is 0"]),
    }


@pytest.fixture(scope="module")
def bad_data(dlfit, tmp_path_factory) -> dict[str, dict]:
    """Every bad file, fitted and evaluated, all concurrently; each in a folder of its own."""
    cases, commands = {}, []
    start = params_file(tmp_path_factory.mktemp("start") / "start.json", START)
    for case, (content, names) in _bad_files().items():
        folder = tmp_path_factory.mktemp(case)
        data = folder / f"{case}.dlref"
        data.write_bytes(content)
        cases[case] = {"folder": folder, "data": data, "names": names}
        commands += [[dlfit, data, "-o", folder / "params.json"], [dlfit, data, "--evaluate", start]]
    results = run_many(commands)
    for i, case in enumerate(cases.values()):
        case["fit"], case["evaluate"] = results[2 * i], results[2 * i + 1]
    return cases


@pytest.mark.parametrize("case", list(_bad_files()))
def test_bad_data_is_refused(bad_data, case):
    c = bad_data[case]
    line = error_line(c["fit"], *c["names"], exit_code=1)
    if case not in ("zero-records", "all-zero-m2", "overflowing-objective"):
        assert str(c["data"]) in line
    assert sorted(p.name for p in c["folder"].iterdir()) == [c["data"].name], (
        "dlfit left files behind")
    # --evaluate refuses the same data the same way.
    error_line(c["evaluate"], *c["names"], exit_code=1)


def test_missing_file_among_good_ones(dlfit, valid, tmp_path):
    out = tmp_path / "params.json"
    missing = tmp_path / "missing.dlref"
    error_line(run(dlfit, valid[0], missing, "-o", out), missing, exit_code=1)
    assert not out.exists()


def test_bad_parameters_file_for_evaluate(dlfit, valid, tmp_path):
    bad = params_file(tmp_path / "bad.json", {**START, "floor": 0.0})
    error_line(run(dlfit, valid[0], "--evaluate", bad), "--evaluate", bad, "floor", exit_code=1)
    error_line(run(dlfit, valid[0], "--evaluate", tmp_path / "none.json"), "--evaluate",
               exit_code=1)


# ------------------------------------------------------------------------------------------------
# A fit end to end


def test_fit_of_a_synthetic_file(dlfit, valid, tmp_path):
    data, records = valid
    out = tmp_path / "params.json"
    result = ok(run(dlfit, data, "-o", out, "--threads", "1"))
    assert "objective" in result.stderr and result.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.json"]
    params = json.loads(out.read_text())
    assert params["format"] == "directlight-alpha-model" and params["version"] == 1
    assert isinstance(params["family"], str) and "\n" not in params["family"]
    assert set(params["parameters"]) == set(PARAMETERS)
    for key in ("objective_before", "objective_after", "predicted_variance_before",
                "predicted_variance_after", "objective_uniform"):
        assert math.isfinite(params[key]), key
    assert params["objective_after"] <= params["objective_before"]
    assert params["objective_after"] < 0.99 * params["objective_before"], "the fit found nothing"
    assert params["predicted_variance_after"] <= params["predicted_variance_before"]

    # The start and uniform's objective, recomputed from the documented layout and family (in
    # double; the library keeps the logged features in float).
    assert params["objective_before"] == pytest.approx(objective(records, START), rel=1e-6)
    uniform = {**{name: 0.0 for name in PARAMETERS}, "floor": 1.0}
    assert params["objective_uniform"] == pytest.approx(objective(records, uniform), rel=1e-12)
    assert params["objective_after"] == pytest.approx(objective(records, params["parameters"]),
                                                      rel=1e-5)

    terms = sum(1 for r in records for e in r if e[0] & CONTRIBUTES and e[3] > 0)
    d = params["data"]
    assert (d["files"], d["records"], d["terms"], d["bytes"], d["lights"]) == (
        [str(data)], len(records), terms, data.stat().st_size, 5)
    solver = params["solver"]
    for key in ("summary", "termination", "iterations", "seconds", "initial_cost", "final_cost",
                "successful"):
        assert key in solver, key
    assert solver["successful"] is True
    assert isinstance(solver["at_bound"], list)
    assert solver["final_cost"] <= solver["initial_cost"]
    lo = {"floor": 1e-3, "sun": -20.0}
    hi = {"floor": 1.0, "sun": 20.0}
    for name, value in params["parameters"].items():
        assert lo.get(name, -10.0) <= value <= hi.get(name, 10.0), (name, value)

    # --evaluate of the fitted parameters gives the fit's objective; to stdout or to -o.
    evaluation = json.loads(ok(run(dlfit, data, "--evaluate", out)).stdout)
    assert evaluation["objective"] == pytest.approx(params["objective_after"], rel=1e-12)
    assert evaluation["predicted_variance"] == pytest.approx(params["predicted_variance_after"],
                                                             rel=1e-9)
    assert (evaluation["records"], evaluation["terms"]) == (len(records), terms)
    evaluated = tmp_path / "evaluation.json"
    ok(run(dlfit, data, "--evaluate", out, "-o", evaluated, "-q"))
    assert json.loads(evaluated.read_text())["objective"] == evaluation["objective"]


def test_held_parameters_stay_at_their_start(dlfit, valid, tmp_path):
    data, records = valid
    out = tmp_path / "params.json"
    ok(run(dlfit, data, "-o", out, "--hold", "solid_angle,estimate", "-q"))
    params = json.loads(out.read_text())
    assert params["parameters"]["solid_angle"] == START["solid_angle"] == 0.0
    assert params["parameters"]["estimate"] == START["estimate"]
    assert {"solid_angle", "estimate"} <= set(params["solver"]["held_constant"])
    # The others still move, and the fit still does not lose.
    assert params["parameters"]["power"] != START["power"]
    assert params["objective_after"] <= params["objective_before"]


def test_relative_objective(dlfit, valid, tmp_path):
    data, records = valid
    out = tmp_path / "params.json"
    ok(run(dlfit, data, "-o", out, "--objective", "relative", "-q"))
    params = json.loads(out.read_text())
    assert params["objective_weighting"] == "relative"
    assert params["objective_before"] == pytest.approx(objective(records, START, True), rel=1e-6)
    assert params["objective_after"] == pytest.approx(
        objective(records, params["parameters"], True), rel=1e-5)
    assert params["objective_after"] <= params["objective_before"]
    evaluation = json.loads(ok(run(dlfit, data, "--evaluate", out, "--objective", "relative")).stdout)
    assert evaluation["objective_weighting"] == "relative"
    assert evaluation["objective"] == pytest.approx(params["objective_after"], rel=1e-12)
    absolute = json.loads(ok(run(dlfit, data, "--evaluate", out)).stdout)
    assert absolute["objective"] == pytest.approx(objective(records, params["parameters"]), rel=1e-5)


def test_spp_weighs_the_choice(dlfit, valid, tmp_path):
    """--spp N: the objective counts m2 - (1 - min(1, 3/N)) m1^2, in the fit and in --evaluate,
    and says so; --spp 1 (and 2, 3) is the plain second moment."""
    data, records = valid
    objectives = {}
    for spp in (1, 3, 64):
        out = tmp_path / f"params{spp}.json"
        ok(run(dlfit, data, "-o", out, "--spp", spp, "-q"))
        params = json.loads(out.read_text())
        assert params["objective_spp"] == spp
        assert params["objective_before"] == pytest.approx(objective(records, START, spp=spp), rel=1e-6)
        assert params["objective_after"] == pytest.approx(
            objective(records, params["parameters"], spp=spp), rel=1e-5)
        evaluation = json.loads(ok(run(dlfit, data, "--evaluate", out, "--spp", spp)).stdout)
        assert evaluation["objective_spp"] == spp
        assert evaluation["objective"] == pytest.approx(params["objective_after"], rel=1e-12)
        objectives[spp] = params["objective_before"]
    assert objectives[3] == objectives[1]
    assert objectives[64] < objectives[1]


def test_data_of_different_settings_is_refused(dlfit, valid, tmp_path):
    records = valid[1]
    union = write_dlref(tmp_path / "union.dlref", records, 5, settings=0x030302)
    sun = write_dlref(tmp_path / "sun.dlref", records, 5, settings=0x030303)
    unrecorded = write_dlref(tmp_path / "hand.dlref", records, 5)
    error_line(run(dlfit, union, sun, "-o", tmp_path / "p.json"), "sun.dlref", "union.dlref",
               "sun+union", exit_code=1)
    assert not (tmp_path / "p.json").exists()
    # Unrecorded data pools with any; the recorded settings go into params.json.
    ok(run(dlfit, union, unrecorded, "-o", tmp_path / "p.json", "-q"))
    assert json.loads((tmp_path / "p.json").read_text())["data"]["gathered_with"] == {
        "mode": "union", "triangle_sampling": "spherical", "sphere_sampling": "solid-angle"}
    ok(run(dlfit, unrecorded, "-o", tmp_path / "q.json", "-q"))
    assert json.loads((tmp_path / "q.json").read_text())["data"]["gathered_with"] is None


def test_files_of_different_light_counts_pool(dlfit, valid, tmp_path):
    data, records = valid
    other_records = synthetic_records(seed=2, count=50, lights=3)
    other = write_dlref(tmp_path / "three.dlref", other_records, lights=3)
    out = tmp_path / "params.json"
    ok(run(dlfit, data, other, "-o", out, "-q"))
    params = json.loads(out.read_text())
    assert params["data"]["records"] == len(records) + len(other_records)
    assert params["data"]["lights"] == 5
    assert params["objective_before"] == pytest.approx(
        objective(records, START) + objective(other_records, START), rel=1e-6)


def test_quiet_prints_nothing(dlfit, valid, tmp_path):
    result = ok(run(dlfit, valid[0], "-o", tmp_path / "p.json", "-q", "--max-iterations", "3"))
    assert result.stderr == "" and result.stdout == ""
    assert json.loads((tmp_path / "p.json").read_text())["solver"]["iterations"] <= 3


# ------------------------------------------------------------------------------------------------
# dlrender's reference data: the fit must beat its start on held-out data


HELD_OUT_SCENES = ["cornell2", "cornell32", "spheres", "sunroom", "figure10", "cornell-box"]


@pytest.fixture(scope="module")
def held_out(dlrender, dlfit, tmp_path_factory) -> dict[str, dict]:
    """For each scene of the paper (and the Cornell box): reference data at seeds 1 and 2 (48x36,
    1500 pixels), the fit on seed 1, and seed 2's evaluation of the fitted parameters and of the
    start. Each phase runs the scenes' commands concurrently, one thread each."""
    if "--reference-data" not in run(dlrender, "--help").stdout:
        pytest.fail(f"{dlrender} has no --reference-data", pytrace=False)
    folder = tmp_path_factory.mktemp("held_out")
    start = params_file(folder / "start.json", START)
    data = {(scene, seed): folder / f"{scene}.seed{seed}.dlref"
            for scene in HELD_OUT_SCENES for seed in (1, 2)}
    for result in run_many([[dlrender, REPO_ROOT / "scenes" / f"{scene}.json", "--resolution",
                             "48x36", "--reference-pixels", 1500, "--seed", seed,
                             "--reference-data", file, "--threads", 1, "-q"]
                            for (scene, seed), file in data.items()]):
        ok(result)
    fitted = {scene: folder / f"{scene}.params.json" for scene in HELD_OUT_SCENES}
    for result in run_many([[dlfit, data[scene, 1], "-o", fitted[scene], "--threads", 1, "-q",
                             "--family", "features"]
                            for scene in HELD_OUT_SCENES]):
        ok(result)
    evaluations = run_many([[dlfit, data[scene, 2], "--evaluate", params]
                            for scene in HELD_OUT_SCENES for params in (fitted[scene], start)])
    return {scene: {"params": json.loads(fitted[scene].read_text()),
                    "fitted": json.loads(ok(evaluations[2 * i]).stdout),
                    "start": json.loads(ok(evaluations[2 * i + 1]).stdout)}
            for i, scene in enumerate(HELD_OUT_SCENES)}


@pytest.mark.parametrize("scene", HELD_OUT_SCENES)
def test_fit_beats_the_start_on_held_out_data(held_out, scene):
    params, fitted, start = (held_out[scene][k] for k in ("params", "fitted", "start"))
    assert params["objective_after"] < params["objective_before"]
    assert fitted["records"] == start["records"] > 500
    assert fitted["objective"] < start["objective"], (
        f"{scene}: the fit does not carry over to seed 2: {fitted['objective']:.6g} (fitted) vs "
        f"{start['objective']:.6g} (start); parameters {params['parameters']}")
    assert fitted["predicted_variance"] < start["predicted_variance"]
    # solver.at_bound names exactly the free parameters that ended on a bound.
    bounds = {"floor": (1e-3, 1.0), "sun": (-20.0, 20.0)}
    held = set(params["solver"]["held_constant"])
    on_bound = {name for name, v in params["parameters"].items() if name not in held and
                any(abs(v - b) <= 1e-9 * max(1.0, abs(b)) for b in bounds.get(name, (-10.0, 10.0)))}
    assert set(params["solver"]["at_bound"]) == on_bound
