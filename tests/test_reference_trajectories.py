"""Every built-in scenario in every engine drives exactly as it did before the one-law-one-loop
redesign (issue #8): trajectories and outcomes equal to those stored at commit 561e51e
(``tests/reference/capture.py``), bit for bit. A case whose law was changed on purpose since is
listed in ``CHANGED`` with the reason, and compared to its own tolerance.

The fused-kernel cases run their whole stored horizon (25 s) and compare the outcomes too; the
stepped-engine cases (lidar, DWA, MuJoCo) run the first ``PREFIX`` seconds and compare that part of
the stored trajectories (a shorter horizon changes nothing before it), to keep the suite short."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tests.reference.capture import run_case
from tests.reference.cases import CASES, Case, with_horizon

DATA = Path(__file__).resolve().parent / "reference" / "data"
CHANGED: dict[str, tuple[float, str]] = {
    # issue 15: start noise 0.3 m, 3·√2·0.3 > acquire_gate, so the teammates are identified by their
    # broadcast motion instead of the start prediction (a law change on purpose), and since
    # 2026-12-24 the robots that see no neighbour yet drift along their formation rays (the
    # identification manoeuvre, sensing.perception.identify_speed); data regenerated with
    # tests/reference/capture.py at each change, compared exactly
    "thesis-numerical-lidar-noise": (0.0, "issue 15: identification by motion and manoeuvre"),
    # the DWA with planning on: its planning grid lies around the scenario's nominal start, not
    # around every start of the batch (an episode no longer depends on its batch, 2026-12-24); the
    # planned paths' cells moved, the runs with them (up to 0.36 m in the first 6 s); data
    # regenerated with tests/reference/capture.py, compared exactly
    "exp3-corridor-dwa": (0.0, "DWA planning grid from the nominal start"),
    "dense-dwa": (0.0, "DWA planning grid from the nominal start"),
    # and (2026-12-25) the DWA's map of sensed points: each cell the box of its points, the path
    # judged at its own points (planning.grid.cspace_from_points, GlobalPlanner.needs_replan); its
    # plans differ within the first half second (up to 0.40 m in 25 s); data regenerated with
    # tests/reference/capture.py, compared exactly
    "exp3-corridor-dwa-lidar": (0.0, "DWA planning grid from the nominal start; the sensed map's boxes"),
}
# every lidar case: the perception's circle fits take one square root and one division per return
# instead of hypot and two divisions (2026-12-25, 1.3x faster perception); the fitted centres move
# in the last bits and the runs with them. Data regenerated with tests/reference/capture.py,
# compared exactly
_LIDAR_FITS = "perception fits with one square root per return"
# and (2026-12-25, later) every surface of a cluster gives its closest point, and between scans a
# closest point moves as its supporting half-plane (perception.obstacles: a robot in the corner
# of a wall and a disc, or sliding along a wall, touched it); data regenerated, compared exactly
_LIDAR_SURFACES = "a closest point per surface, moved as a half-plane between scans"
for _case in CASES:
    if any(o == "sensing.mode=lidar" for o in _case.overrides):
        _was = CHANGED.get(_case.name, (0.0, ""))[1]
        _now = f"{_LIDAR_FITS}; {_LIDAR_SURFACES}"
        CHANGED[_case.name] = (0.0, f"{_was}; {_now}" if _was else _now)
PREFIX = 6.0  # s of the stepped-engine cases that are compared


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_trajectories_equal_the_stored_reference(case: Case) -> None:
    ref = np.load(DATA / f"{case.name}.npz")
    whole = case.engine == "kernel"
    got = run_case(case if whole else with_horizon(case, PREFIX))
    tol, _why = CHANGED.get(case.name, (0.0, ""))
    for key in ref.files:
        if key == "results":
            if tol == 0.0 and whole:
                assert json.loads(str(got[key])) == json.loads(str(ref[key]))
            continue
        a, b = got[key], ref[key]
        if not whole:
            assert len(a) <= len(b), key
            b = b[: len(a)]
        assert a.shape == b.shape, key
        if tol == 0.0:
            np.testing.assert_array_equal(a, b, err_msg=key)
        else:
            np.testing.assert_allclose(a, b, rtol=0, atol=tol, err_msg=key)
