"""policy_eval's policy-level latency (``--action-delay``): each action applied the given number of policy
steps after its decision, the first one acting until then."""
import subprocess
import sys

import numpy as np
import pytest

from policy_node.evaluation import DelayedPolicy, evaluate
from policy_node.policy_store import POLICY_ROOT

pytestmark = pytest.mark.unit


def test_a_delayed_policy_applies_each_decision_the_given_steps_later():
    decisions = iter(np.arange(10.0).reshape(10, 1))
    delayed = DelayedPolicy(lambda obs: next(decisions), 2)
    applied = [float(delayed(None)[0]) for _ in range(10)]
    assert applied == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    same = DelayedPolicy(lambda obs: obs, 0)
    assert [float(same(np.array([v]))[0]) for v in (3.0, 4.0)] == [3.0, 4.0]
    with pytest.raises(ValueError, match="action delay"):
        DelayedPolicy(lambda obs: obs, -1)


def test_evaluate_with_a_delay_acts_differently_and_says_so():
    from stable_baselines3 import PPO

    from policy_node.policy_store import controller_config, read_policy_info

    info = read_policy_info(POLICY_ROOT / "reach" / "JV" / "model.zip")
    model = PPO.load(POLICY_ROOT / "reach" / "JV" / "model.zip", device="cpu")
    kwargs = dict(control_hz=info["control_hz"], grid_points=1, progress=False,
                  controller_config=controller_config(info))
    undelayed = evaluate(model, "reach", "JV", **kwargs)
    delayed = evaluate(model, "reach", "JV", action_delay=3, **kwargs)
    assert undelayed["action_delay"] == 0 and delayed["action_delay"] == 3
    assert delayed["acc_cm_mean"] != undelayed["acc_cm_mean"]


def test_policy_eval_refuses_to_ship_a_delayed_evaluation():
    model = POLICY_ROOT / "reach" / "JV" / "model.zip"
    code = "import sys; from policy_node.cli import eval_main; sys.exit(eval_main(sys.argv[1:]))"
    result = subprocess.run([sys.executable, "-c", code, str(model), "--action-delay", "1", "--ship"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "--action-delay" in result.stderr, result.stderr
