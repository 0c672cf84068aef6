"""A corpus of bad input, run through the command line: every case ends with exit status 2 and a
message that names the field or option, within a time limit, and never with a traceback.

Most cases are refused at validation, before anything is allocated or simulated; each runs
in-process under an alarm (``DEADLINE_S``), and a few run as real processes to see what a user sees.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from omniform.cli.main import main
from omniform.config import load_scenario
from omniform.config.limits import MAX_EPISODES, MAX_SEED
from omniform.experiments.store import ResultStore
from omniform.experiments.sweep import sweep_from_text

#: Seconds any one case may take (a loaded 2-core machine validates a scenario in ~40 ms).
DEADLINE_S = 30


class DeadlineError(Exception):
    """A case ran past its deadline."""


@contextlib.contextmanager
def deadline(seconds: float) -> Iterator[None]:
    def expire(signum: int, frame: Any) -> None:
        raise DeadlineError(f"still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def refused(capsys: pytest.CaptureFixture[str], argv: list[str], *needles: str) -> str:
    """Run ``omniform ARGV``; assert exit 2, an ``error:`` message containing every needle, no traceback."""
    with deadline(DEADLINE_S):
        code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "error:" in err and "Traceback" not in err, err
    for n in needles:
        assert n in err, err
    return err


# --------------------------------------------------------------------------------------------
# Scenario values: every bound, at several magnitudes


def _cases(key: str, values: list[Any], *extra: str, field: str | None = None) -> list[tuple[list[str], str]]:
    return [([*extra, f"{key}={v}"], field or key) for v in values]


LIDAR, DWA, MUJOCO, PLAN = (
    "sensing.mode=lidar",
    "controller.type=dwa",
    "backend=mujoco",
    "planning.enabled=true",
)
BOUNDS: list[tuple[list[str], str]] = [
    *_cases("sim.dt", ["1e-6", "1e-9", "1e-12", "1e-300"]),
    *_cases("sim.t_max", ["2e5", "1e8", "1e12", "1e300"]),
    *_cases("sim.episodes", [MAX_EPISODES + 1, 10**9, 10**18]),
    *_cases("sim.seed", [MAX_SEED + 1, 2**64, 10**30]),
    *_cases("robots.max_start_redraws", [100_001, 10**9]),
    # thesis-numerical steps at 1 ms: at most 1000 scans/s; at a 10 ms step at most 100
    *_cases("sensing.lidar.rate_hz", ["1000.5", "1e4", "1e9", "1e300"], LIDAR),
    *_cases("sensing.lidar.rate_hz", ["100.5", "1e3"], LIDAR, "sim.dt=0.01"),
    *_cases("sensing.lidar.noise_sd_rel", ["1.5", "1e6", "1e300"]),
    *_cases("sensing.lidar.beams", [100_001, 10**9]),
    *_cases("sensing.lidar.noise_seed", [MAX_SEED + 1]),
    *_cases("sensing.perception.max_obstacles", [100_001, 10**9]),
    *_cases("controller.dwa.samples", ["[1000,1000,1000]", "[100,100,100]", "[1000000000,1,1]"], DWA),
    *_cases("controller.dwa.horizon", [10**5, 10**8, 10**12], DWA),
    *_cases("controller.dwa.costmap_resolution", ["1e-3", "1e-6", "1e-300"], DWA),
    *_cases("controller.dwa.obstacle_memory", ["1e3", "1e9"], DWA),
    *_cases("controller.dwa.period", ["301", "1e308"], DWA),
    *_cases("planning.resolution", ["1e-3", "1e-6", "1e-300"], PLAN),
    *_cases("planning.bounds", ["[[1,1],[10,14]]", "[[-5,-5],[3,3]]"], PLAN),
    *_cases("mujoco.timestep", ["1e-6", "1e-7", "1e-12"], MUJOCO),
    *_cases("mujoco.video_size", ["[4112,480]", "[160000,160000]"], MUJOCO),
    *_cases("mujoco.body_mass", ["1e-20", "1e-300"], MUJOCO),
    *_cases("goal.tolerance", ["20", "1e6", "1e300"]),
    # robot 0's place at the goal is the goal + (1, -1.5): at (4, 7) or (1, 4), inside the circles
    *_cases("goal.position", ["[3,8.5]", "[0,5.5]"]),
    *_cases("sim.dt", ["0.06", "0.5", "1", "10"], "controller.variant=thesis"),
    *_cases(
        "controller.gains.c_f",
        ["3", "100"],
        "controller.variant=thesis",
        LIDAR,
        "sensing.perception.broadcast_motion=false",
        field="sensing.lidar.rate_hz",
    ),
    *_cases(
        "world.random_obstacles",
        [
            "{count: 100000, radius: 0.5, area: [[0, 0], [5, 5]]}",
            "{count: 10, radius: 0.5, area: [[20, 20], [25, 25]], max_attempts: 1000000000}",
            "{count: 1000, radius: 0.5, area: [[20, 20], [25, 25]]}",
        ],
    ),
]


@pytest.mark.parametrize(("sets", "field"), BOUNDS, ids=[" ".join(s) for s, _ in BOUNDS])
def test_a_value_beyond_a_bound_is_refused_by_name(
    capsys: pytest.CaptureFixture[str], sets: list[str], field: str
) -> None:
    argv = ["run", "thesis-numerical", "-q"]
    for s in sets:
        argv += ["--set", s]
    err = refused(capsys, argv, "invalid scenario", f"\n{field}")
    assert len(err) < 2000  # one line per problem, each short


def _numeric_leaves() -> list[str]:
    out: list[str] = []

    def walk(node: Any, path: str) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{path}.{k}" if path else k)
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, f"{path}[{i}]")
        elif isinstance(node, (int, float)) and not isinstance(node, bool):
            out.append(path)

    walk(load_scenario("thesis-numerical").model_dump(mode="json"), "")
    return out


#: values no number accepts (numbers are strict and finite)
JUNK = ["nan", "-.inf", "abc", "{a: 1}"]
LEAVES = [(leaf, JUNK[(2 * k + j) % len(JUNK)]) for k, leaf in enumerate(_numeric_leaves()) for j in (0, 1)]


@pytest.mark.parametrize(("leaf", "junk"), LEAVES, ids=[f"{a}={b}" for a, b in LEAVES])
def test_junk_in_any_number_is_refused_by_its_path(
    capsys: pytest.CaptureFixture[str], leaf: str, junk: str
) -> None:
    refused(capsys, ["run", "thesis-numerical", "-q", "--set", f"{leaf}={junk}"], f"\n{leaf}: ")


# --------------------------------------------------------------------------------------------
# YAML files


def _bomb(where: str) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, 9)]
    return "\n".join(lines) + f"\n{where}: *a8\n"


YAML_FILES: dict[str, bytes] = {
    "deep-flow-100000": ("[" * 100_000 + "]" * 100_000).encode(),
    "deep-flow-150": ("description: " + "[" * 150 + "]" * 150).encode(),
    "deep-map-500": ("{a: " * 500 + "1" + "}" * 500).encode(),
    "deep-block-300": "".join(" " * i + "a:\n" for i in range(300)).encode(),
    "bomb-description": _bomb("description").encode(),
    "bomb-robots": _bomb("robots").encode(),
    "bomb-world": _bomb("world").encode(),
    "recursive": b"robots: &r {start: *r}\n",
    "duplicate": b"robots: {start: [[0, 0], [1, 0]]}\nrobots: {}\n",
    "tabs": b"robots:\n\tstart: [[0, 0]]\n",
    "not-utf8": b"name: \xff\xfe\x00bad\n",
    "nul": b"name: a\x00b\n",
    "two-documents": b"name: a\n---\nname: b\n",
    "a-list": b"- 1\n- 2\n",
    "a-scalar": b"hello\n",
    "empty": b"",
    "comments-only": b"# nothing\n",
    "unclosed": b"robots: {start: [[0, 0], [1, 0]\n",
}


@pytest.mark.parametrize("name", sorted(YAML_FILES))
def test_a_bad_yaml_file_is_refused(capsys: pytest.CaptureFixture[str], tmp_path: Path, name: str) -> None:
    f = tmp_path / f"{name}.yaml"
    f.write_bytes(YAML_FILES[name])
    refused(capsys, ["run", str(f), "-q"], "invalid scenario")


@pytest.mark.parametrize(
    "value",
    ["&a [*a]", "[" * 200 + "]" * 200, "{a: 1, a: 2}", "[1, 2", "&a [x,x,x,x,x,x,x,x,x,x]"],
)
def test_a_bad_yaml_value_in_set_is_refused(capsys: pytest.CaptureFixture[str], value: str) -> None:
    refused(capsys, ["run", "thesis-numerical", "-q", "--set", f"description={value}"], "description")


# --------------------------------------------------------------------------------------------
# Command line options


OPTIONS: list[tuple[list[str], str]] = [
    (["run", "thesis-numerical", "-n", "0"], "--episodes"),
    (["run", "thesis-numerical", "-n", "-5"], "--episodes"),
    (["run", "thesis-numerical", "-n", "1000000000"], "--episodes"),
    (["run", "thesis-numerical", "--seed", "-1"], "--seed"),
    (["run", "thesis-numerical", "--seed", str(2**70)], "--seed"),
    (["run", "thesis-numerical", "--log-episodes", "-1", "--out", "x"], "--log-episodes"),
    (["run", "no-such-scenario"], "not a built-in scenario"),
    (["run", "thesis-numerical", "--set", "sim.nope=1"], "sim.nope"),
    (["run", "thesis-numerical", "--set", "novalue"], "--set"),
    (["sweep"], "a sweep"),
    (["sweep", "thesis-table-5-1", "--workers", "0"], "--workers"),
    (["sweep", "no-such-sweep", "--dry-run"], "no such file"),
    (["tune", "thesis-numerical", "-t", "0"], "--trials"),
    (["tune", "thesis-numerical", "-t", "1", "-n", "0"], "--episodes"),
    (["tune", "thesis-numerical", "-t", "1", "--param", "c_f"], "--param"),
    (["tune", "thesis-numerical", "-t", "1", "--param", "c_f=5:1"], "--param"),
    (["tune", "thesis-numerical", "-t", "1", "--param", "c_ff=1:2"], "did you mean 'c_f'"),
    (["tune", "thesis-numerical", "-t", "1", "--param", "c_f=0:1:log"], "--param"),
    (["tune", "thesis-numerical", "-t", "1", "--param", "c_f=nan:1"], "--param"),
]


@pytest.mark.parametrize(("argv", "needle"), OPTIONS, ids=[" ".join(a) for a, _ in OPTIONS])
def test_a_bad_option_is_refused_by_name(
    capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    refused(capsys, argv, needle)


# --------------------------------------------------------------------------------------------
# Results stores and Optuna storages

TINY = """\
name: tiny
base: thesis-numerical
set: {sim.t_max: 5}
grid:
  controller.gains.c_f: [8, 10]
episodes: 40
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A sweep file, a real store, and every kind of file that is no store."""
    d = tmp_path_factory.mktemp("stores")
    sweep = d / "tiny.yaml"
    sweep.write_text(TINY)
    good = d / "good.db"
    spec = sweep_from_text(TINY, str(sweep))
    with ResultStore(good, "a") as store:
        store.register_sweep(spec)
        store.insert_rows("tiny", spec.cells[0], [{"seed": s, "success": True} for s in range(40)])
    data = good.read_bytes()
    out = {"sweep": sweep, "good": good}
    (d / "dir.db").mkdir()
    out["directory"] = d / "dir.db"
    out["text"] = d / "text.db"
    out["text"].write_text("hello\n")
    out["random"] = d / "random.db"
    out["random"].write_bytes(os.urandom(3000))
    out["empty"] = d / "empty.db"
    out["empty"].touch()
    out["foreign"] = d / "foreign.db"
    with sqlite3.connect(out["foreign"]) as con:
        con.execute("CREATE TABLE t (x)")
    for cut in (100, 4096, 5000, 12000):
        out[f"truncated-{cut}"] = d / f"cut{cut}.db"
        out[f"truncated-{cut}"].write_bytes(data[:cut])
    out["garbled"] = d / "garbled.db"
    out["garbled"].write_bytes(data[:100] + b"\xab" * 4000 + data[4100:])
    out["under-a-file"] = out["text"] / "x.db"
    out["missing"] = d / "missing.db"
    return out


REPORT = [
    "directory",
    "text",
    "random",
    "empty",
    "foreign",
    "truncated-100",
    "truncated-4096",
    "truncated-5000",
    "truncated-12000",
    "garbled",
    "missing",
]
SWEEP = [
    "directory",
    "text",
    "random",
    "foreign",
    "truncated-4096",
    "truncated-12000",
    "garbled",
    "under-a-file",
]


@pytest.mark.parametrize("kind", REPORT)
def test_report_refuses_what_is_no_store(
    capsys: pytest.CaptureFixture[str], files: dict[str, Path], kind: str, tmp_path: Path
) -> None:
    path = files[kind]
    before = path.read_bytes() if path.is_file() else None
    refused(
        capsys, ["report", str(path), "--out", str(tmp_path / "r"), "--no-plots"], f"results store {path}"
    )
    assert not (tmp_path / "r").exists()
    if before is not None:
        assert path.read_bytes() == before  # no tables added, nothing switched


@pytest.mark.parametrize("kind", SWEEP)
def test_sweep_refuses_what_is_no_store(
    capsys: pytest.CaptureFixture[str], files: dict[str, Path], kind: str
) -> None:
    path = files[kind]
    before = path.read_bytes() if path.is_file() else None
    refused(capsys, ["sweep", str(files["sweep"]), "--store", str(path), "-j", "1"], f"--store {path}")
    if before is not None:
        assert path.read_bytes() == before


def test_report_reads_a_good_store(
    capsys: pytest.CaptureFixture[str], files: dict[str, Path], tmp_path: Path
) -> None:
    before = files["good"].read_bytes()
    with deadline(DEADLINE_S):
        assert main(["report", str(files["good"]), "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    assert "tiny" in capsys.readouterr().out
    assert files["good"].read_bytes() == before


STORAGES = [
    "notaurl",
    "foo://x",
    "postgresql://u@h/db",
    "mysql+pymysql://u@h/db",
    "sqlite:///{text}",
    "sqlite:///{text}/x.db",
    "sqlite:///{dir}",
    "sqlite:///{random}",
]


@pytest.mark.parametrize("url", STORAGES)
def test_tune_refuses_a_bad_storage_by_name(
    capsys: pytest.CaptureFixture[str], files: dict[str, Path], url: str
) -> None:
    url = url.format(text=files["text"], dir=files["directory"], random=files["random"])
    refused(
        capsys, ["tune", "thesis-numerical", "-t", "1", "-n", "1", "--storage", url], f"--storage {url!r}"
    )


# --------------------------------------------------------------------------------------------
# Sweep files

SWEEP_FILES: dict[str, tuple[str, str]] = {
    "grid-6e9": (
        "base: thesis-numerical\nepisodes: 1\ngrid:\n"
        + "".join(
            f"  controller.gains.c_{k}: [{', '.join(str(v) for v in range(10))}]\n"
            for k in ("f", "p", "i", "d", "alpha", "zeta")
        )
        + "  sim.seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]\n"
        + "  sim.log_every: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n"
        + "  goal.speed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n"
        + "  robots.radius: [0, 0.01, 0.02, 0.03, 0.04, 0.05]\n",
        "grid",
    ),
    "episodes-1e12": ("base: thesis-numerical\nepisodes: 1000000000000\n", "episodes"),
    "episodes-float": ("base: thesis-numerical\nepisodes: 1e12\n", "episodes"),
    "chunk-0": ("base: thesis-numerical\nepisodes: 5\nchunk: 0\n", "chunk"),
    "chunk-huge": ("base: thesis-numerical\nepisodes: 5\nchunk: 100000000000\n", "chunk"),
    "seed-huge": ("base: thesis-numerical\nepisodes: 5\nseed: {base: 100000000000000000000}\n", "seed.base"),
    "seed-negative": ("base: thesis-numerical\nepisodes: 5\nseed: {base: -1}\n", "seed.base"),
    "empty-grid-list": ("base: thesis-numerical\nepisodes: 5\ngrid: {sim.seed: []}\n", "grid"),
    "bad-grid-value": ("base: thesis-numerical\nepisodes: 5\ngrid: {sim.dt: [1e-9]}\n", "sim.dt"),
    "grid-unknown-key": ("base: thesis-numerical\nepisodes: 5\ngrid: {sim.nope: [1, 2]}\n", "sim.nope"),
    "bomb": (_bomb("description") + "base: thesis-numerical\nepisodes: 5\n", "aliases"),
}


@pytest.mark.parametrize("name", sorted(SWEEP_FILES))
def test_a_bad_sweep_file_is_refused(capsys: pytest.CaptureFixture[str], tmp_path: Path, name: str) -> None:
    text, needle = SWEEP_FILES[name]
    f = tmp_path / "s.yaml"
    f.write_text(text)
    refused(capsys, ["sweep", str(f), "--dry-run"], needle)


def test_ten_million_chunks_are_counted_not_made(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    f = tmp_path / "big.yaml"
    f.write_text(
        "base: thesis-numerical\nepisodes: 10000000\nchunk: 1\ngrid: {controller.gains.c_f: [8, 9]}\n"
    )
    with deadline(DEADLINE_S):
        assert main(["sweep", str(f), "--dry-run"]) == 0
    assert "2 cells x 10000000 episodes, 20000000 chunks" in capsys.readouterr().out


# --------------------------------------------------------------------------------------------
# What other libraries raise past their translations: exit 2 for input errors, a traceback for bugs


def _raise(exc: BaseException) -> Any:
    def run_batch(*args: Any, **kwargs: Any) -> Any:
        raise exc

    return run_batch


def _foreign() -> list[tuple[BaseException, str]]:
    import mujoco
    import sqlalchemy.exc
    import yaml

    return [
        (MemoryError(), "not enough memory"),
        (RecursionError(), "nested too deeply"),
        (sqlite3.OperationalError("disk I/O error"), "SQLite failed (disk I/O error)"),
        (sqlalchemy.exc.OperationalError("SELECT 1", {}, Exception("gone")), "check --storage"),
        (yaml.YAMLError("bad"), "malformed YAML"),
        (mujoco.FatalError("mj_stackAlloc: out of memory"), "MuJoCo failed"),
    ]


@pytest.mark.parametrize("index", range(6))
def test_a_foreign_exception_is_an_input_error(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, index: int
) -> None:
    exc, needle = _foreign()[index]
    monkeypatch.setattr("omniform.api.run_batch", _raise(exc))  # where the CLI's run calls it
    refused(capsys, ["run", "thesis-numerical", "-q"], needle)


def test_a_bug_keeps_its_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("omniform.api.run_batch", _raise(ZeroDivisionError("bug")))
    with pytest.raises(ZeroDivisionError):
        main(["run", "thesis-numerical", "-q"])


def test_a_run_that_cannot_fit_in_memory_is_refused_before_it_starts(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("omniform.simulation.budget.available_bytes", lambda: 50_000_000)
    refused(
        capsys,
        ["run", "thesis-numerical", "-q", "-n", "1000000"],
        "needs about 2.8",
        "episode results 2.8 GB",
        "fewer --episodes",
    )


# --------------------------------------------------------------------------------------------
# Not silently accepted: what runs but may not mean what it says is warned about


def test_a_run_with_a_doubtful_scenario_warns_on_stderr_and_in_the_summary(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import json

    argv = ["run", "thesis-numerical", "--json", "-q", "--set", "goal.position=[4,7]", "--set", "sim.t_max=2"]
    # unlike the validation cases this one runs: on a fresh checkout that compiles the kernel
    # (minutes on a loaded 2-core machine); the deadline is for a hang, not for speed
    with deadline(20 * DEADLINE_S):
        assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert any(
        w.startswith("goal.position: the goal (4, 7) lies inside world.obstacles[0]") for w in out["warnings"]
    )


def test_a_lidar_run_whose_scans_matched_nothing_says_so() -> None:
    from types import SimpleNamespace

    from omniform.api import scan_warnings

    def ep(samples: int, missed: int, false: int) -> Any:
        extras = {"neighbour_samples": samples, "missed_neighbours": missed, "false_neighbours": false}
        return SimpleNamespace(extras=extras)

    # thesis-numerical with 1 beam: 170 of 184 samples missed; with noise 1: 1290 false of 1760
    (line,) = scan_warnings(SimpleNamespace(results=[ep(184, 170, 0)]))
    assert "matched only 8 % of the neighbour samples (170 missed, 0 false of 184)" in line
    (line,) = scan_warnings(SimpleNamespace(results=[ep(1760, 356, 1290)]))
    assert "matched only 6 %" in line
    assert scan_warnings(SimpleNamespace(results=[ep(1320, 0, 0), ep(1320, 300, 10)])) == []
    assert scan_warnings(SimpleNamespace(results=[SimpleNamespace(extras={})])) == []  # ideal sensing


# --------------------------------------------------------------------------------------------
# As a user sees it: a real process


PROCESS_CASES = [
    (["run", "thesis-numerical", "--set", "sim.dt=1e-9"], "sim.dt"),
    (["tune", "thesis-numerical", "-t", "1", "--storage", "notaurl"], "--storage"),
    (["run", "{bomb}"], "aliases expand"),
]


@pytest.mark.parametrize(("argv", "needle"), PROCESS_CASES, ids=[a[0] + "-" + n for a, n in PROCESS_CASES])
def test_a_process_exits_2_without_a_traceback(
    files: dict[str, Path], tmp_path: Path, argv: list[str], needle: str
) -> None:
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(_bomb("description"))
    argv = [a.format(text=files["text"], bomb=bomb) for a in argv]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.run(
        [sys.executable, "-m", "omniform.cli.main", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and needle in proc.stderr
