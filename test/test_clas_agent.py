"""The CLAS agent at execution (clas.agent) and its weights (clas.export): parts, o_i / o_c assembly, actions, errors."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from clas.agent import AgentError, ClasAgent
from clas.config import LatentModelConfig, scene_config
from clas.envs import MultiPandaLiftEnv
from clas.export import MANIFEST, export
from clas.train import Trainer
from sim_bridge.lift_sim import LiftSim

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Trainer, Path]:
    """A small CLAS run's checkpoint (untrained weights are weights all the same) and its export."""
    root = tmp_path_factory.mktemp("clas_export")
    cfg = scene_config("dual-arm-lift", model=LatentModelConfig(n_agents=2, hidden_dim=16), total_steps=10,
                       warmup_steps=0, batch_size=8, replay_capacity=100, physics_dt=0.001)
    trainer = Trainer(cfg, run_dir=None, tensorboard=False, progress=False)
    (root / "run").mkdir()
    trainer.save(root / "run" / "checkpoint.pt")
    export(root / "run", root / "export")
    return trainer, root / "export"


def test_export_holds_the_execution_parts_only_with_a_manifest(exported):
    _, out = exported
    manifest = json.loads((out / MANIFEST).read_text())
    assert sorted(manifest["files"]) == ["agent_0_decoder.pt", "agent_0_policy.pt", "agent_1_decoder.pt",
                                         "agent_1_policy.pt", "central_policy.pt"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*manifest["files"], MANIFEST])
    for name in manifest["files"]:
        keys = torch.load(out / name, weights_only=True).keys()
        assert all(k.startswith("net.") or k.startswith("head.net.") for k in keys), (name, list(keys))
    assert manifest["config"]["method"] == "clas" and manifest["steps"] == 0 and len(manifest["checkpoint_sha256"]) == 64
    assert "clas.export" in manifest["command"]


def test_each_agent_loads_only_its_own_policy_the_shared_central_policy_and_its_own_decoder(exported):
    _, out = exported
    assert ClasAgent(out, 0).loaded_files == ["agent_0_policy.pt", "central_policy.pt", "agent_0_decoder.pt"]
    assert ClasAgent(out, 1).loaded_files == ["agent_1_policy.pt", "central_policy.pt", "agent_1_decoder.pt"]


def test_agents_acting_apart_give_the_learners_joint_deterministic_action(exported, one_torch_thread):
    trainer, out = exported
    agents = [ClasAgent(out, i) for i in range(2)]
    env = MultiPandaLiftEnv(physics_dt=0.001)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(5):
        joint = trainer.learner.act(torch.from_numpy(np.stack([obs["arm_0"], obs["arm_1"]]))[None],
                                    torch.from_numpy(obs["pot"])[None], sample=False)[0].numpy()
        apart = np.concatenate([a.act(obs[f"arm_{a.agent}"], obs["pot"]) for a in agents])
        np.testing.assert_allclose(apart, joint, atol=1e-6)
        obs, *_ = env.step(rng.uniform(-1, 1, 14).astype(np.float32))


def test_o_i_from_the_joint_state_is_the_environments(exported):
    _, out = exported
    agents = [ClasAgent(out, i) for i in range(2)]
    env = MultiPandaLiftEnv(physics_dt=0.001)
    for seed in (0, 7):
        obs, _ = env.reset(seed=seed)
        for a in agents:
            o = obs[f"arm_{a.agent}"]
            np.testing.assert_allclose(a.agent_observation(o[:7], o[7:14]), o, atol=2e-6)


def test_the_tcp_pose_lags_the_joint_state_by_one_step_as_mujocos_body_poses_do(exported):
    """After a step MuJoCo's body poses are those of the step's start: o_i's pose is FK of the state 1 ms before."""
    _, out = exported
    agent = ClasAgent(out, 1)
    sim = LiftSim(seed=3)
    tau = np.zeros((2, 7))
    tau[1, 0] = 20.0  # turns arm 1 about its base (and drags the pot with it)
    for _ in range(100):
        q_before = sim.q(1)
        sim.step(tau)
    position, quat = sim.tcp_pose(1)
    own = agent.agent_observation(sim.q(1), sim.qd(1), q_before)
    np.testing.assert_allclose(own[14:17], position, atol=1e-6)
    np.testing.assert_allclose(own[17:], quat, atol=1e-6)
    unlagged = agent.agent_observation(sim.q(1), sim.qd(1))
    assert np.abs(unlagged[14:17] - position).max() > 1e-5  # the lag is real: the arm moved in that 1 ms


def test_o_c_is_the_pot_pose_with_w_non_negative(exported):
    _, out = exported
    o_c = ClasAgent.central_observation([0.1, 0.0, 0.2], [-0.5, -0.5, 0.5, 0.5])
    np.testing.assert_allclose(o_c, [0.1, 0.0, 0.2, 0.5, 0.5, -0.5, -0.5], atol=1e-7)
    assert o_c.dtype == np.float32


@pytest.mark.parametrize("call, message", [
    (lambda a: a.agent_observation(np.zeros(6), np.zeros(7)), "7 positions"),
    (lambda a: a.agent_observation(np.full(7, np.nan), np.zeros(7)), "not finite"),
    (lambda a: a.central_observation([0, 0, 0], [1, 0, 0, 0.5]), "unit quaternion"),
    (lambda a: a.central_observation([0, 0], [1, 0, 0, 0]), "3 coordinates"),
    (lambda a: a.central_observation([0, np.inf, 0], [1, 0, 0, 0]), "not finite"),
    (lambda a: a.act(np.zeros(20), np.zeros(7)), "o_i must have 21"),
])
def test_bad_inputs_are_refused_with_the_reason(exported, call, message):
    with pytest.raises(AgentError, match=message):
        call(ClasAgent(exported[1], 0))


def test_a_bad_export_or_agent_index_is_refused_with_the_reason(exported, tmp_path):
    _, out = exported
    with pytest.raises(AgentError, match=r"agent must be an integer in \[0, 2\)"):
        ClasAgent(out, 2)
    with pytest.raises(AgentError, match="not a clas.export directory"):
        ClasAgent(tmp_path, 0)
    tampered = tmp_path / "tampered"
    tampered.mkdir()
    for f in out.iterdir():
        (tampered / f.name).write_bytes(f.read_bytes())
    (tampered / "agent_1_decoder.pt").write_bytes(b"not weights")
    ClasAgent(tampered, 0)  # agent 0 never opens agent 1's decoder
    with pytest.raises(AgentError, match="sha256 differs"):
        ClasAgent(tampered, 1)
