"""CLAS training (clas.sac, clas.replay, clas.train): the warm-up trains only the latent model, the SAC step
trains policies, decoders and critic, and a run resumed after a kill makes the same updates."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from clas.baselines import RawSacLearner
from clas.config import METHODS, LatentModelConfig, scene_config
from clas.replay import ReplayBuffer
from clas.train import CHECKPOINT, Trainer, config_from_dict, main

pytestmark = pytest.mark.unit


@pytest.fixture(autouse=True)
def _torch(one_torch_thread):
    torch.set_flush_denormal(True)


def tiny_config(**changes):
    base = {"model": LatentModelConfig(n_agents=2, hidden_dim=16), "total_steps": 120, "warmup_steps": 40,
            "batch_size": 8, "replay_capacity": 300, "eval_every_steps": 60, "eval_episodes": 1,
            "checkpoint_every_episodes": 2, "max_episode_steps": 20}
    return scene_config("dual-arm-lift", **(base | changes))


def flat_parameters(module: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in module.parameters()])


@pytest.mark.parametrize("method", ["clas", "laser"])
def test_warmup_trains_only_the_latent_model(method):
    trainer = Trainer(tiny_config(method=method), tensorboard=False, progress=False)
    learner = trainer.learner
    policies, critic = flat_parameters(learner.policies), flat_parameters(learner.critic)
    encoder, prior = flat_parameters(learner.model.encoder), flat_parameters(learner.model.prior)
    trainer.train(total_steps=40)  # two 20-step episodes, all of the warm-up
    assert trainer.steps == 40 and learner.sac_updates == 0 and learner.model_updates == 40 - 8 + 1
    assert torch.equal(flat_parameters(learner.policies), policies)
    assert torch.equal(flat_parameters(learner.critic), critic)
    assert not torch.equal(flat_parameters(learner.model.encoder), encoder)
    assert not torch.equal(flat_parameters(learner.model.prior), prior)
    # Warm-up actions are uniform random, not the policies'.
    actions = trainer.replay.action[:40].reshape(40, -1)
    assert actions.min() < -0.8 and actions.max() > 0.8
    decoders = flat_parameters(learner.model.decoders)
    trainer.train(total_steps=60)
    assert learner.sac_updates == 20
    assert not torch.equal(flat_parameters(learner.policies), policies)
    assert not torch.equal(flat_parameters(learner.critic), critic)
    assert not torch.equal(flat_parameters(learner.model.decoders), decoders)


@pytest.mark.parametrize("method", ["clas", "laser"])
def test_actor_loss_reaches_the_decoders(method):
    """§8.3: "the policy updates also affect the decoder": one SAC step with the model untouched moves them
    (LASER's one decoder as CLAS's N)."""
    trainer = Trainer(tiny_config(method=method), tensorboard=False, progress=False)
    trainer.train(total_steps=20)
    learner = trainer.learner
    b = trainer.replay.sample(8)
    decoders, encoder = flat_parameters(learner.model.decoders), flat_parameters(learner.model.encoder)
    learner.update_sac(b.agent_obs, b.central_obs, b.action, b.reward, b.next_agent_obs, b.next_central_obs,
                       b.not_done)
    assert not torch.equal(flat_parameters(learner.model.decoders), decoders)
    assert torch.equal(flat_parameters(learner.model.encoder), encoder)


def test_masked_central_latent_changes_the_actions():
    trainer = Trainer(tiny_config(), tensorboard=False, progress=False)
    obs, _ = trainer.env.reset(seed=0)
    agent, central = trainer._tensors(*trainer._split(obs))
    full = trainer.learner.act(agent, central, sample=False)
    masked = trainer.learner.act(agent, central, sample=False, mask_central=True)
    assert full.shape == masked.shape == (1, 14) and not torch.equal(full, masked)
    assert torch.equal(full, trainer.learner.act(agent, central, sample=False))  # deterministic


def learned_modules(learner) -> tuple[str, ...]:
    if isinstance(learner, RawSacLearner):
        return ("actors", "critics", "critic_targets")
    return ("model", "policies", "critic", "critic_target")


@pytest.mark.parametrize("method", METHODS)
def test_resume_after_a_kill_makes_the_same_updates(tmp_path, method):
    """A run killed after its checkpoint at step 80 (episode 4) and resumed from it ends, at step 120, with the
    very parameters, optimiser states and replay of a run that was never stopped."""
    cfg = tiny_config(method=method)
    straight = Trainer(cfg, tmp_path / "straight", tensorboard=False, progress=False)
    straight.train(total_steps=120)

    killed = Trainer(cfg, tmp_path / "resumed", tensorboard=False, progress=False)
    killed.train(total_steps=80)             # checkpoint written at episode 4 (step 80)
    killed.save = lambda path: None          # the kill: nothing after step 80 reaches the disk
    killed.train(total_steps=100)
    del killed
    state = torch.load(tmp_path / "resumed" / CHECKPOINT, weights_only=False)
    assert state["steps"] == 80 and state["learner"]["sac_updates"] == 40 and state["config"]["method"] == method

    resumed = Trainer(cfg, tmp_path / "resumed", tensorboard=False, progress=False)
    assert resumed.steps == 80 and len(resumed.replay) == 80
    resumed.train(total_steps=120)
    for name in learned_modules(resumed.learner):
        torch.testing.assert_close(flat_parameters(getattr(resumed.learner, name)),
                                   flat_parameters(getattr(straight.learner, name)), rtol=0, atol=0)
    assert torch.equal(resumed.learner.log_alpha, straight.learner.log_alpha)
    a, b = resumed.learner.actor_optimizer.state_dict(), straight.learner.actor_optimizer.state_dict()
    for key in a["state"]:
        torch.testing.assert_close(a["state"][key]["exp_avg"], b["state"][key]["exp_avg"], rtol=0, atol=0)
    np.testing.assert_array_equal(resumed.replay.action[:120], straight.replay.action[:120])
    assert [e["mean_return"] for e in resumed.evaluations] == [e["mean_return"] for e in straight.evaluations]
    with pytest.raises(ValueError, match="another configuration"):
        Trainer(tiny_config(method=method, batch_size=16), tmp_path / "resumed", tensorboard=False, progress=False)


def test_replay_round_trip_and_errors():
    buf = ReplayBuffer(2, 3, 2, 1, capacity=4, seed=0)
    with pytest.raises(ValueError, match="empty"):
        buf.sample(2)
    for k in range(6):  # wraps around
        buf.add(np.full((2, 3), k), np.full(2, k), np.full(2, k), float(k), np.full((2, 3), k + 1),
                np.full(2, k + 1), terminated=k == 5)
    assert len(buf) == 4 and buf.full
    other = ReplayBuffer(2, 3, 2, 1, capacity=4, seed=1)
    other.load_state_dict(buf.state_dict())
    x, y = buf.sample(16), other.sample(16)
    torch.testing.assert_close(x.reward, y.reward)
    assert set(x.reward.tolist()) <= {2.0, 3.0, 4.0, 5.0}
    assert all((r == 5.0) == (nd == 0.0) for r, nd in zip(x.reward.tolist(), x.not_done.tolist(), strict=True))
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(2, 3, 2, 1, capacity=2, seed=0).load_state_dict(buf.state_dict())


def test_cli_runs_and_writes_its_record(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["--scene", "dual-arm-lift", "--preset", "smoke", "--steps", "40", "--warmup", "20",
                 "--episode-steps", "20", "--run-dir", str(run), "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    # Two 20-step episodes; the smoke preset's batch of 128 is not reached, so no update yet.
    assert out["steps"] == 40 and out["model_updates"] == 0 and out["last_eval"]["steps"] == 20
    config = json.loads((run / "config.json").read_text())
    assert config["warmup_steps"] == 20 and config["batch_size"] == 128 and config["model"]["hidden_dim"] == 128
    assert (run / CHECKPOINT).is_file()
    assert list((run / "tb").iterdir())


def test_physics_step_is_a_run_setting_and_reaches_both_environments(tmp_path):
    run = tmp_path / "run"
    assert main(["--scene", "dual-arm-lift", "--preset", "smoke", "--steps", "20", "--warmup", "20",
                 "--episode-steps", "20", "--physics-dt", "0.001", "--run-dir", str(run), "--no-progress"]) == 0
    config = json.loads((run / "config.json").read_text())
    assert config["physics_dt"] == 0.001
    trainer = Trainer(config_from_dict(config), run, tensorboard=False, progress=False)
    for env in (trainer.env, trainer.eval_env):
        assert env.model.opt.timestep == 0.001 and env.substeps == 50  # 50 ms per action at 20 Hz
    with pytest.raises(ValueError, match="physics_dt"):
        tiny_config(physics_dt=0.0)


def test_report_writes_the_record_with_the_masked_ablation(tmp_path):
    from clas.report import record, write
    run = tmp_path / "run"
    Trainer(tiny_config(total_steps=60), run, tensorboard=False, progress=False).train()
    rec = record(run, episodes=1, disturbance=(200.0, 250.0))
    assert rec["steps"] == 60 and rec["sac_updates"] == 20 and len(rec["training_episodes"]) == 3
    assert rec["final_disturbed"]["disturbance"] == (200.0, 250.0) and rec["final"]["disturbance"] is None
    assert rec["final_v_c_masked"]["mask_central"] and not rec["final"]["mask_central"]
    baseline = tmp_path / "baseline"
    Trainer(tiny_config(method="shared_q", total_steps=60), baseline, tensorboard=False, progress=False).train()
    other = record(baseline, episodes=1)
    assert other["final_v_c_masked"] is None
    write([rec, other], tmp_path / "out" / "smoke", "a smoke-scale check")
    for suffix in (".json", ".md", ".png"):
        assert (tmp_path / "out" / f"smoke{suffix}").stat().st_size > 0
    saved = json.loads((tmp_path / "out" / "smoke.json").read_text())
    assert saved["label"] == "a smoke-scale check" and [r["config"]["method"] for r in saved["runs"]] == ["clas", "shared_q"]
    md = (tmp_path / "out" / "smoke.md").read_text()
    assert "| clas | 0 | 60 |" in md and "| shared_q | 0 | 60 |" in md and "U(200, 250) N" in md


def test_best_networks_are_kept_at_the_best_evaluation_and_reported(tmp_path):
    from clas.report import record
    from clas.train import BEST
    run = tmp_path / "run"
    trainer = Trainer(tiny_config(total_steps=120, eval_every_steps=20), run, tensorboard=False, progress=False)
    trainer.train()
    returns = [e["mean_return"] for e in trainer.evaluations]
    best = torch.load(run / BEST, weights_only=False)
    first_best = int(np.argmax(returns))  # the first evaluation with the highest return is the one kept
    assert best["steps"] == trainer.evaluations[first_best]["steps"]
    assert best["evaluation"]["mean_return"] == max(returns)
    # Those networks give that evaluation again (deterministic policies, the same seeds).
    steps = trainer.load_networks(run / BEST)
    assert steps == best["steps"] and trainer.evaluate()["mean_return"] == pytest.approx(max(returns))
    rec = record(run, episodes=1)
    assert rec["best_steps"] == best["steps"] and rec["best"]["mean_return"] == pytest.approx(max(returns))
    other = Trainer(tiny_config(method="single"), tensorboard=False, progress=False)
    with pytest.raises(ValueError, match="another model or method"):
        other.load_networks(run / BEST)
    # The best networks are what an execution export can take.
    from clas.export import CENTRAL_FILE, MANIFEST, export
    manifest = export(run, tmp_path / "exported", checkpoint=BEST)
    assert manifest["checkpoint"] == BEST and manifest["steps"] == best["steps"]
    assert manifest["evaluations"][0]["mean_return"] == max(returns)
    central = torch.load(tmp_path / "exported" / CENTRAL_FILE, weights_only=True)
    assert all(torch.equal(v, best["learner"]["policies"]["central." + k]) for k, v in central.items())
    assert (tmp_path / "exported" / MANIFEST).is_file()


@pytest.mark.parametrize("method", ["single", "full_dec", "shared_q"])
def test_baselines_train_after_a_warmup_that_trains_nothing(method):
    trainer = Trainer(tiny_config(method=method), tensorboard=False, progress=False)
    learner = trainer.learner
    before = {name: flat_parameters(getattr(learner, name)) for name in ("actors", "critics")}
    trainer.train(total_steps=40)
    assert learner.sac_updates == 0 and learner.model_updates == 0
    assert all(torch.equal(flat_parameters(getattr(learner, k)), v) for k, v in before.items())
    trainer.train(total_steps=60)
    assert learner.sac_updates == 20
    assert not any(torch.equal(flat_parameters(getattr(learner, k)), v) for k, v in before.items())
    assert len(learner.actors) == (1 if method == "single" else 2)
    assert len(learner.critics) == (2 if method == "full_dec" else 1)
    obs, _ = trainer.env.reset(seed=0)
    action = learner.act(*trainer._tensors(*trainer._split(obs)), sample=False)
    assert action.shape == (1, 14) and action.abs().max() < 1
    with pytest.raises(ValueError, match="CLAS only"):
        learner.act(*trainer._tensors(*trainer._split(obs)), sample=False, mask_central=True)


@pytest.mark.parametrize("method", ["full_dec", "shared_q"])
def test_decentralised_baseline_actors_see_only_their_own_arm(method):
    """FULL_DEC and SHARED_Q actors get o_i and o_c only; FULL_DEC critics also a_i only."""
    learner = RawSacLearner(tiny_config(method=method))
    obs, central = torch.randn(4, 2, 21), torch.randn(4, 7)
    base = learner.act(obs, central, sample=False)
    changed = obs.clone()
    changed[:, 1] += 3.0
    moved = learner.act(changed, central, sample=False)
    assert torch.equal(moved[:, :7], base[:, :7]) and not torch.equal(moved[:, 7:], base[:, 7:])
    actions = torch.rand(4, 2, 7)
    inputs = learner._critic_inputs(obs, central, actions)
    if method == "full_dec":
        other_actions = actions.clone()
        other_actions[:, 1] = -other_actions[:, 1]
        assert torch.equal(learner._critic_inputs(changed, central, other_actions)[0], inputs[0])
    else:
        assert len(inputs) == 1 and inputs[0].shape == (4, 2 * 21 + 7 + 14)
