"""Fixtures of the agent's fault files (test_fault_injection_agent.py,
test_faults_agent.py): the agent's log and its ticks without a bad one."""
import pytest
from test_fault_injection_agent import (controller_state, good_input,
                                        make_agent, values)

import skge_mm.agents.skge_agent as agent_module


@pytest.fixture
def logs(log_capture):
    return log_capture(agent_module)


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """Controls and controller state after two good ticks (no bad one)."""
    agent = make_agent(tmp_path_factory.mktemp('reference'))
    first = values(agent.run_step(good_input(), 0.05))
    second = values(agent.run_step(good_input(), 0.15))
    assert first[0] > 0.05 and first[1] > 0.2 and first[2] == 0.0
    return first, second, controller_state(agent)
