"""Every registered case builds and runs: references inside the strokes, loads where the
case says, a complete run with the built-in PID."""

import numpy as np
import pytest

from rnmujoco.experiments.cases import case_scenarios
from rnmujoco.physics.model import arm_geometry
from rnmujoco.simulation.runner import run_scenario
from rnmujoco.simulation.scenarios import SCENARIOS, is_arm_case


@pytest.mark.parametrize("case", list(SCENARIOS))
def test_every_registered_case_builds_and_runs(params, case):
    geo = arm_geometry()
    scenarios = case_scenarios(case, params, seed=1)
    assert list(scenarios) == (["arm"] if is_arm_case(case) else ["AC", "DE"])
    for key, sc in scenarios.items():
        n = len(sc.t_s)
        assert n > 1000 and np.all(np.diff(sc.t_s) > 0)
        for c in sc.cylinders:
            ref = sc.reference_m[c]
            assert ref.shape == (n,) and np.all(np.isfinite(ref))
            assert 0.0 <= ref.min() and ref.max() <= geo.stroke_m(c)
            if not sc.steps:        # smooth references carry their own velocity
                assert np.allclose(np.gradient(ref, sc.t_s), sc.reference_vel_m_s[c],
                                   atol=1e-3)
        if sc.load_N is not None:
            assert all(np.all(np.isfinite(sc.load_N[c])) for c in sc.cylinders)
        rec = run_scenario(sc, "pid", params, record_terms=False)
        assert rec.complete and len(rec.t_s) == n
