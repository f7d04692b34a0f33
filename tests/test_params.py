"""The parameter object refuses bad values with a message naming field, value and rule."""
import math

import pytest

from swarmdelay import ConfigError, ParameterError, SwarmParams


def test_defaults_are_the_papers_swarm():
    p = SwarmParams()
    assert (p.n_agents, p.a, p.tau, p.c_r) == (150, 2.0, 1.75, 0.0)
    assert p.delay_steps == 175 and p.sharp and p.integrator == "heun"
    assert p.a_eff == pytest.approx(2.0 * 149 / 150)


@pytest.mark.parametrize("field,value,fragment", [
    ("tau", -0.5, "tau=-0.5"),
    ("eps", -0.1, "eps=-0.1"),
    ("n_agents", 1, "n_agents=1"),
    ("n_agents", 2.5, "n_agents=2.5"),
    ("dt", 0.0, "dt=0.0"),
    ("dt", -0.01, "dt=-0.01"),
    ("a", math.nan, "a=nan"),
    ("eps", math.inf, "eps=inf"),
    ("k", 0.0, "k=0.0"),
    ("l_r", 0.0, "l_r=0.0"),
    ("kappa", -1.0, "kappa=-1.0"),
    ("t_end", 0.001, "t_end=0.001"),
    ("integrator", "leapfrog", "integrator='leapfrog'"),
    ("initial", "square", "initial='square'"),
    ("repulsion_scaling", "per_m", "repulsion_scaling='per_m'"),
    ("seed", -3, "seed=-3"),
    ("a", "two", "a='two'"),
    ("init_noise", -1e-3, "init_noise=-0.001"),
])
def test_bad_values_name_field_and_value(field, value, fragment):
    with pytest.raises(ParameterError) as err:
        SwarmParams(**{field: value})
    assert err.value.field == field
    assert fragment in str(err.value)


def test_tau_must_be_whole_number_of_steps():
    with pytest.raises(ParameterError, match=r"tau=1.755.*whole number of steps dt=0.01"):
        SwarmParams(tau=1.755)
    assert SwarmParams(tau=1.75, dt=0.005).delay_steps == 350
    assert SwarmParams(tau=0.3, dt=0.1).delay_steps == 3  # 0.3/0.1 is 2.9999999999999996


def test_per_agent_kappa_needs_n_values():
    assert SwarmParams(n_agents=3, kappa=[1.0, 0.5, 2.0]).kappa == (1.0, 0.5, 2.0)
    with pytest.raises(ParameterError, match="n_agents=3 values"):
        SwarmParams(n_agents=3, kappa=[1.0, 0.5])


def test_file_initial_needs_a_path():
    with pytest.raises(ParameterError, match="init_file"):
        SwarmParams(initial="file")


def test_from_mapping_rejects_unknown_keys_and_accepts_sharp():
    p = SwarmParams.from_mapping({"eps": 0.5, "k": "sharp"})
    assert p.eps == 0.5 and p.k is None
    with pytest.raises(ConfigError, match="unknown key.*'epsilon'"):
        SwarmParams.from_mapping({"epsilon": 0.5})
    with pytest.raises(ParameterError, match="k='soft'"):
        SwarmParams.from_mapping({"k": "soft"})


def test_frozen_and_replace_validates():
    p = SwarmParams()
    with pytest.raises(Exception):
        p.eps = 1.0  # type: ignore[misc]
    assert p.replace(eps=0.5).eps == 0.5
    with pytest.raises(ParameterError):
        p.replace(dt=-1.0)
    assert SwarmParams.from_mapping(p.to_dict()) == p
