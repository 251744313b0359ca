"""Table 5.1's pretraining: the two pretraining algos use no task reward and train what they should,
a sac_ae run starts from the pretrained encoder and SRL model (and resumes only with the same ones),
and the cure_t51 study on a local Ray. Tiny preset (5 agent steps an episode, 20 env steps)."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from cure import t51, train
from cure.config import TINY
from cure.learner import Learner
from cure.replay import CURIOUS, RANDOM
from cure.train import MODEL, Trainer, read_pretrained_srl

pytestmark = [pytest.mark.component, pytest.mark.usefixtures("one_torch_thread")]

TASK = "reacher_easy"


def _params(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def _changed(before: dict, module: torch.nn.Module) -> bool:
    return any(not torch.equal(before[k], v) for k, v in module.state_dict().items())


def test_random_srl_acts_at_random_and_trains_the_encoder_and_srl_model_alone():
    trainer = Trainer(TINY.replace(algo="random_srl"), run_dir=None, progress=False)
    task = trainer.learner.task
    before = {name: _params(m) for name, m in (("actor", task.actor), ("q", task.q), ("encoder", trainer.learner.encoder),
                                                ("srl", trainer.learner.srl))}
    alpha = task.log_alpha.item()
    evaluations = trainer.train(max_episodes=3)
    assert trainer.learner.curious is None
    assert (trainer.replay.actor[:len(trainer.replay)] == RANDOM).all()
    assert trainer.learner.updates == trainer.agent_steps == 15
    assert not _changed(before["actor"], task.actor) and not _changed(before["q"], task.q)
    assert task.log_alpha.item() == alpha
    assert _changed(before["encoder"], trainer.learner.encoder) and _changed(before["srl"], trainer.learner.srl)
    # No task policy to evaluate: the evaluation is the SRL loss of the newest frames under the current model.
    assert evaluations and all(set(e) == {"env_steps", "srl_loss"} for e in evaluations)
    assert np.isfinite(evaluations[-1]["srl_loss"]) and evaluations[-1]["srl_loss"] > 0


def _curious_srl_run(reward_offset: float) -> Trainer:
    trainer = Trainer(TINY.replace(algo="curious_srl", p_curious=0.2), run_dir=None, progress=False)
    step = trainer.env.step

    def shifted(action):
        obs, reward, done = step(action)
        return obs, reward + reward_offset, done
    trainer.env.step = shifted
    trainer.train(max_episodes=3)
    return trainer


def test_curious_srl_lets_the_curious_agent_alone_act_and_uses_no_task_reward():
    plain, shifted = _curious_srl_run(0.0), _curious_srl_run(100.0)
    actors = plain.replay.actor[:len(plain.replay)]
    assert (actors[:TINY.init_random_samples] == RANDOM).all()
    assert (actors[TINY.init_random_samples:] == CURIOUS).all()  # p_c is not drawn: the curious policy alone
    fresh = Trainer(TINY.replace(algo="curious_srl"), run_dir=None, progress=False)
    assert not _changed(_params(fresh.learner.task.actor), plain.learner.task.actor)
    assert not _changed(_params(fresh.learner.task.q), plain.learner.task.q)
    assert _changed(_params(fresh.learner.curious.q), plain.learner.curious.q)
    # A task reward 100 higher at every step changes nothing that was learned.
    for name in ("encoder", "srl"):
        assert not _changed(_params(getattr(shifted.learner, name)), getattr(plain.learner, name)), name
    assert not _changed(_params(shifted.learner.curious.q), plain.learner.curious.q)
    assert not _changed(_params(shifted.learner.curious.actor), plain.learner.curious.actor)


def _pretrain(run, algo: str = "random_srl", seed: int = 0) -> None:
    assert train.main(["--algo", algo, "--task", TASK, "--preset", "tiny", "--seed", str(seed), "--steps", "40",
                       "--threads", "1", "--no-progress", "--run-dir", str(run)]) == 0


def test_a_sac_ae_run_starts_from_the_pretrained_encoder_and_srl_model(tmp_path):
    _pretrain(tmp_path / "pre")
    state, sha = read_pretrained_srl(tmp_path / "pre" / MODEL)
    config = TINY.replace(algo="sac_ae", init_srl_sha256=sha)
    started = Trainer(config, tmp_path / "run", tensorboard=False, progress=False, init_srl=state).learner
    vanilla = Trainer(TINY.replace(algo="sac_ae"), run_dir=None, progress=False).learner
    for key, value in state["encoder"].items():
        assert torch.equal(started.encoder.state_dict()[key], value)
        assert torch.equal(started.target_encoder.state_dict()[key], value)
        assert not torch.equal(vanilla.encoder.state_dict()[key], value)
    for key, value in state["srl"].items():
        assert torch.equal(started.srl.state_dict()[key], value)
    # Everything else is a fresh run's of the same seed.
    assert not _changed(_params(vanilla.task.actor), started.task.actor)
    assert not _changed(_params(vanilla.task.q), started.task.q)
    assert json.loads((tmp_path / "run" / "config.json").read_text())["init_srl_sha256"] == sha
    with pytest.raises(ValueError, match="needs its pretrained SRL weights"):
        Trainer(config, run_dir=None, progress=False)


def test_init_srl_refuses_weights_that_do_not_fit_and_a_resume_with_other_weights(tmp_path, capsys):
    _pretrain(tmp_path / "a", seed=0)
    _pretrain(tmp_path / "b", seed=1)
    other = Learner(TINY.replace(num_filters=4), (9, 16, 16), 2)
    torch.save(other.srl_state(), tmp_path / "narrow.pt")
    torch.save({"weights": 1}, tmp_path / "nothing.pt")
    (tmp_path / "text.pt").write_text("not a torch file")
    args = ["--algo", "sac_ae", "--task", TASK, "--preset", "tiny", "--threads", "1", "--no-progress",
            "--checkpoint-every", "1"]
    for bad, message in (("narrow.pt", "do not fit"), ("nothing.pt", "holds no encoder"), ("text.pt", "not a readable")):
        with pytest.raises(SystemExit):
            train.main([*args, "--steps", "20", "--init-srl", str(tmp_path / bad), "--run-dir", str(tmp_path / bad[:-3])])
        assert message in capsys.readouterr().err
    run = tmp_path / "run"
    assert train.main([*args, "--steps", "20", "--init-srl", str(tmp_path / "a" / MODEL), "--run-dir", str(run)]) == 0
    (run / MODEL).unlink()  # as if killed after its checkpoint: it would resume from checkpoint.pt
    with pytest.raises(SystemExit):
        train.main([*args, "--steps", "40", "--init-srl", str(tmp_path / "b" / MODEL), "--run-dir", str(run)])
    assert "another configuration" in capsys.readouterr().err
    assert train.main([*args, "--steps", "40", "--init-srl", str(tmp_path / "a" / MODEL), "--run-dir", str(run)]) == 0
    assert json.loads((run / "train.json").read_text())["resumed_from"] == 20


def test_the_table_5_1_study_on_ray_pretrains_then_starts_sac_ae_from_each_pretraining(tmp_path):
    runs, seed_dir = tmp_path / "runs", tmp_path / "runs" / TASK / "seed0"
    study = ["--task", TASK, "--preset", "tiny", "--seeds", "0", "--pretrain-steps", "40", "--steps", "60",
             "--eval-every", "20", "--runs", str(runs)]
    # Nothing trained yet: nothing to compare.
    assert t51.main([*study, "--no-train", "--out", str(tmp_path / "none")]) == 1
    assert t51.main([*study, "--num-cpus", "2", "--out", str(tmp_path / "t")]) == 0
    table = json.loads((tmp_path / "t.json").read_text())
    assert table["common_budget"] == 60 and table["compared_seeds"] == [0]
    assert set(table["summary"]) == set(t51.METHODS)
    assert all(r["finished"] for r in table["runs"].values())
    for method, source in t51.METHODS.items():
        config = json.loads((seed_dir / method / "config.json").read_text())
        assert config["algo"] == "sac_ae"
        if source is None:
            assert config["init_srl_sha256"] == "" and not (seed_dir / method / t51.INIT_SRL).exists()
            continue
        placed, sha = read_pretrained_srl(seed_dir / method / t51.INIT_SRL)
        assert config["init_srl_sha256"] == sha
        final, _ = read_pretrained_srl(seed_dir / source / MODEL)
        assert all(torch.equal(placed["encoder"][k], v) for k, v in final["encoder"].items())
        assert table["runs"][f"{source}/seed0"]["final_srl_loss"] > 0
    for name, algo in t51.PRETRAINING.items():
        assert json.loads((seed_dir / name / "config.json").read_text())["algo"] == algo
    # Again: every run is done, the same table comes from the runs' records.
    assert t51.main([*study, "--no-train", "--out", str(tmp_path / "again")]) == 0
    assert json.loads((tmp_path / "again.json").read_text())["summary"] == table["summary"]
    for suffix in (".md", ".csv", ".png"):
        assert (tmp_path / "t").with_suffix(suffix).is_file()
