"""Sweep files: cells, seeds, chunks, built-ins and clear errors for bad files."""

from __future__ import annotations

from pathlib import Path

import pytest

from omniform.cli.main import main
from omniform.config import load_scenario, scenario_hash
from omniform.experiments.sweep import SweepError, builtin_sweep_names, load_sweep, sweep_from_text


def test_cells_seeds_and_chunks(small_sweep: Path) -> None:
    sw = load_sweep(small_sweep)
    assert sw.name == "small"
    assert len(sw.cells) == 8 and sw.total_episodes == 96
    c3 = sw.cells[3]
    assert c3.params == {
        "controller.gains.c_f": 8,
        "controller.gains.c_alpha": 400,
        "controller.variant": "default",
    }
    assert c3.seed_base == 5 + 3 * 12  # per_cell: offset
    expected = load_scenario(
        "thesis-numerical",
        [
            "robots.start_noise_sd=1.0",
            "sim.t_max=100",
            "controller.gains.c_f=8",
            "controller.gains.c_alpha=400",
            "controller.variant=default",
        ],
    )
    assert c3.scenario_hash == scenario_hash(expected)
    chunks = [ch for ch in sw.chunks() if ch.cell == 3]
    assert [(ch.seed, ch.n) for ch in chunks] == [(41, 5), (46, 5), (51, 2)]


def test_same_seeds_policy() -> None:
    text = "base: thesis-numerical\ngrid: {controller.gains.c_f: [8, 9]}\nepisodes: 3\nseed: {base: 7}\n"
    sw = sweep_from_text(text, label="t.yaml")
    assert [c.seed_base for c in sw.cells] == [7, 7]
    assert len({c.scenario_hash for c in sw.cells}) == 2


@pytest.mark.parametrize("name", ["thesis-table-5-1", "thesis-table-5-2"])
def test_builtin_sweeps_load(name: str) -> None:
    assert name in builtin_sweep_names()
    sw = load_sweep(name)
    assert sw.grid_keys[-1] == "controller.variant"
    assert {c.scenario.controller.variant for c in sw.cells} == {"thesis", "default"}
    assert all(c.scenario.sim.t_max == 300 and c.episodes == 100 for c in sw.cells)
    assert len(sw.cells) == (30 if name.endswith("5-1") else 24)


def _problems(text: str) -> list[tuple[str, str]]:
    with pytest.raises(SweepError) as info:
        sweep_from_text(text, label="bad.yaml")
    assert str(info.value).startswith("invalid sweep bad.yaml")
    return info.value.problems


def test_unknown_top_level_key() -> None:
    probs = _problems("base: thesis-numerical\ngrid: {controller.gains.c_f: [8]}\nepisodes: 3\nsed: 1\n")
    assert ("sed", "unknown key; did you mean 'seed'?") in probs


def test_bad_grid_key_and_set_key() -> None:
    probs = _problems(
        "base: thesis-numerical\nset: {robots.start_noise_sdd: 1}\n"
        "grid: {controller.gains.c_ff: [8, 9]}\nepisodes: 3\n"
    )
    assert ("grid.controller.gains.c_ff", "unknown key; did you mean 'c_f'?") in probs
    assert ("set.robots.start_noise_sdd", "unknown key; did you mean 'start_noise_sd'?") in probs


def test_non_list_grid_value_and_bad_values() -> None:
    probs = _problems("base: thesis-numerical\ngrid: {controller.gains.c_f: 8}\nepisodes: 3\n")
    assert probs == [("grid.controller.gains.c_f", "expected a list, got a number 8")]
    probs = _problems(
        "base: thesis-numerical\ngrid: {controller.gains.c_f: [-1, 2], controller.variant: [thesis, foo]}\n"
        "episodes: 3\n"
    )
    paths = [p for p, _ in probs]
    assert paths == ["grid.controller.gains.c_f", "grid.controller.variant"]
    assert "must be >= 0, got -1 (in cell 0 (c_f=-1, variant=thesis)" in probs[0][1]


def test_other_errors() -> None:
    assert _problems("base: nosuch\nepisodes: 3\n")[0][0] == "base"
    assert _problems("base: thesis-numerical\nepisodes: 0\n") == [("episodes", "must be >= 1, got 0")]
    probs = _problems("base: thesis-numerical\ngrid: {controller.gains.c_f: [8, 8]}\nepisodes: 3\n")
    assert probs == [("grid.controller.gains.c_f[1]", "duplicate value 8")]
    assert _problems("grid: {}\nepisodes: 3\n") == [("base", "required field is missing")]


def test_cli_bad_file_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("base: thesis-numerical\ngrid: {controller.gains.c_ff: [8]}\nepisodes: 3\n", "utf-8")
    assert main(["sweep", str(p), "--store", str(tmp_path / "r.db")]) == 2
    err = capsys.readouterr().err
    assert "error: invalid sweep" in err
    assert "grid.controller.gains.c_ff: unknown key; did you mean 'c_f'?" in err
    assert not (tmp_path / "r.db").exists()
