"""Scenario profiles and the built-in scenarios."""
import numpy as np
import pytest

from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.scenarios import BUILT_IN, Profile, load_scenario


def test_step_profile_holds_each_value_until_the_next_point():
    p = Profile((0.5, 1.0), (2.0, 7.0), "step")
    assert [p(t) for t in (0.0, 0.5, 0.99, 1.0, 5.0)] == [2.0, 2.0, 2.0, 7.0, 7.0]


def test_linear_profile_interpolates_and_holds_the_ends():
    p = Profile((1.0, 2.0, 4.0), (0.0, 10.0, 6.0), "linear")
    times = np.array([0.0, 1.0, 1.25, 2.0, 3.0, 4.0, 9.0])
    expected = np.interp(times, p.times, p.values)
    assert np.allclose(p(times), expected, rtol=0, atol=1e-12)
    assert [p(float(t)) for t in times] == list(p(times))       # scalar and batch identical


@pytest.mark.parametrize("name", BUILT_IN)
def test_built_in_scenarios_load_and_fit_the_default_rig(name):
    sc = load_scenario(name)
    params = RigParameters.defaults()
    state = sc.initial_state(params)
    assert 0.0 <= state.x <= params.L and sc.duration > 0
    p_set, u = sc.commands(np.linspace(0, sc.duration, 50))
    assert np.all((p_set >= 0) & (p_set <= params.p_prv_max)) and np.all(np.abs(u) <= 1)


def test_paper_scenario_is_section_iv():
    sc = load_scenario("paper")
    params = RigParameters.defaults()
    assert sc.initial_state(params).x == params.L            # chamber A empty, at rest
    assert sc.prv_setpoint(0.0) == 1.1e6 and sc.bdcv_command(0.0) == 1.0
