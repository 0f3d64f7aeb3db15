"""The PPO trainer: GAE and the loss against hand-computed values, the GRU's masking at episode
starts, config errors, export round trips, resuming after kill -9, and a short training run that
beats the random explorer."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from conftest import BUILD

from cow.learn import export, ppo, train
from cow.learn.network import ExplorerNetwork, preprocess_depth, sample_rows


def _bools(rows):
    return torch.tensor(rows, dtype=torch.bool)


def test_gae_matches_hand_computed_values():
    # gamma = lambda = 0.5; env 0 runs through, env 1 is truncated at step 0 (step 1 is its
    # autoreset step), env 2 terminates at step 1.
    rewards = torch.tensor([[1.0, 1.0, 1.0], [2.0, 0.0, 2.0], [3.0, 3.0, 3.0]])
    values = torch.tensor([[0.5, 0.5, 0.5], [1.0, 4.0, 1.0], [1.5, 1.5, 1.5]])
    next_value = torch.tensor([2.0, 2.0, 2.0])
    terminated = _bools([[0, 0, 0], [0, 0, 1], [0, 0, 0]])
    truncated = _bools([[0, 1, 0], [0, 0, 0], [0, 0, 0]])
    valid = _bools([[1, 1, 1], [1, 0, 1], [1, 1, 0]])
    advantages, returns = ppo.gae(rewards, values, next_value, terminated, truncated, valid,
                                  0.5, 0.5)
    # env 0: deltas 1.0, 1.75, 2.5 chained with gamma * lambda = 0.25.
    # env 1: step 0 bootstraps from the autoreset step's value 4.0 (its final frame) and stops:
    # 1 + 0.5 * 4 - 0.5; step 1 is no transition; step 2 as env 0's.
    # env 2: step 1 terminates (no bootstrap): 2 - 1; step 0 chains it; step 2 is invalid.
    expected = torch.tensor([[1.59375, 2.5, 1.25], [2.375, 0.0, 1.0], [2.5, 2.5, 0.0]])
    assert torch.allclose(advantages, expected, atol=1e-6)
    assert torch.allclose(returns, expected + values, atol=1e-6)


def test_ppo_loss_matches_hand_computed_values():
    # probabilities 1/6, 2/6, 3/6; action 1 was taken with probability 1/2: ratio 2/3, clipped
    # to 0.9 (clip 0.1). Env 0 has advantage +1 (unclipped term 2/3 is smaller), env 1 -1 (the
    # clipped -0.9 is smaller); env 2's step is invalid and its garbage must not count.
    logits = torch.log(torch.tensor([[[1.0, 2.0, 3.0], [1.0, 2.0, 3.0], [9.0, 1.0, 1.0]]]))
    actions = torch.tensor([[1, 1, 0]])
    old = torch.log(torch.tensor([[0.5, 0.5, 0.01]]))
    advantages = torch.tensor([[1.0, -1.0, 100.0]])
    returns = torch.tensor([[3.0, 1.0, 50.0]])
    values = torch.tensor([[1.0, 2.0, -50.0]])
    valid = _bools([[1, 1, 0]])
    terms = ppo.ppo_loss(logits, actions, old, advantages, returns, values, valid, clip=0.1,
                         value_coef=0.5, entropy_coef=0.01)
    policy = (-(2.0 / 3.0) + 0.9) / 2
    value = 0.5 * (4.0 + 1.0) / 2
    p = [1 / 6, 2 / 6, 3 / 6]
    entropy = -sum(x * math.log(x) for x in p)
    assert float(terms.policy) == pytest.approx(policy, abs=1e-6)
    assert float(terms.value) == pytest.approx(value, abs=1e-6)
    assert float(terms.entropy) == pytest.approx(entropy, abs=1e-6)
    assert float(terms.total) == pytest.approx(policy + 0.5 * value - 0.01 * entropy, abs=1e-6)
    assert float(terms.clip_fraction) == pytest.approx(1.0)  # |2/3 - 1| > 0.1 for both


def test_normalized_advantages_ignore_invalid_steps():
    a = torch.tensor([[1.0, 3.0, 1000.0]])
    n = ppo.normalize_advantages(a, _bools([[1, 1, 0]]))
    assert torch.allclose(n, torch.tensor([[-1.0, 1.0, 0.0]]), atol=1e-6)


def _sequence(t, n, seed=0):
    g = torch.Generator().manual_seed(seed)
    depth = torch.rand((t * n, 48, 64), generator=g).numpy() * 6.0
    x = torch.from_numpy(preprocess_depth(depth, 64, 5.0)).reshape(t, n, 1, 64, 64)
    previous = torch.randint(-1, 4, (t, n), generator=g)
    return x, previous


def test_gru_state_is_zeroed_where_an_episode_starts():
    torch.manual_seed(3)
    net = ExplorerNetwork()
    t, n = 8, 3
    x, previous = _sequence(t, n)
    starts = torch.zeros(t, n, dtype=torch.bool)
    starts[0] = True
    starts[5, 1] = True  # env 1's second episode starts at step 5
    hidden = torch.randn(n, net.config["hidden"])
    with torch.no_grad():
        logits, values, _ = net.unroll(x, previous, starts, hidden)
        # The stretches run in one GRU call; step by step must agree.
        h = hidden
        for i in range(t):
            step_logits, step_value, h = net.step(x[i], previous[i], starts[i], h)
            assert torch.allclose(step_logits, logits[i], atol=1e-6)
            assert torch.allclose(step_value, values[i], atol=1e-6)
        # After the start, env 1 is as if its episode began there: earlier frames are forgotten.
        fresh_starts = starts[5:, 1:2].clone()
        alone, _, _ = net.unroll(x[5:, 1:2], previous[5:, 1:2], fresh_starts,
                                 torch.randn(1, net.config["hidden"]))
        assert torch.allclose(alone[:, 0], logits[5:, 1], atol=1e-6)
        changed = x.clone()
        changed[:5, 1] = 0.0
        other, _, _ = net.unroll(changed, previous, starts, hidden)
        assert torch.allclose(other[5:, 1], logits[5:, 1], atol=1e-6)
        assert not torch.allclose(other[:5, 1], logits[:5, 1], atol=1e-3)
        # The previous action is read only within an episode: at a start it is ignored.
        flipped = previous.clone()
        flipped[5, 1] = (previous[5, 1] + 1) % 4
        assert torch.allclose(net.unroll(x, flipped, starts, hidden)[0][5, 1], logits[5, 1],
                              atol=1e-6)


def test_depth_preprocessing_samples_pixel_centres_and_clamps():
    assert list(sample_rows(224, 64)) == [(2 * i + 1) * 224 // 128 for i in range(64)]
    assert list(sample_rows(64, 64)) == list(range(64))
    depth = np.array([[[0.0, 2.5], [7.0, 5.0]]], dtype=np.float32)
    out = preprocess_depth(depth, 2, 5.0)
    assert out.shape == (1, 1, 2, 2)
    assert out[0, 0].tolist() == [[1.0, 0.5], [1.0, 1.0]]  # no hit and beyond 5 m read as 5 m


def test_export_round_trip_and_metadata(tmp_path):
    torch.manual_seed(1)
    net = ExplorerNetwork({"conv": [[8, 8, 4], [16, 4, 2]], "fc": 32, "hidden": 16})
    path = tmp_path / "explorer.safetensors"
    export.export_network(net, path, {"note": "test"})
    tensors, metadata = export.read_safetensors(path)
    assert json.loads(metadata["cow_explorer"]) == net.config
    assert metadata["note"] == "test"
    assert tensors["gru.weight_ih"].shape == (3 * 16, 32 + 4)
    back = export.import_network(path)
    x, previous = _sequence(4, 2)
    starts = torch.zeros(4, 2, dtype=torch.bool)
    starts[0] = True
    with torch.no_grad():
        a = net.unroll(x, previous, starts, torch.zeros(2, 16))[0]
        b = back.unroll(x, previous, starts, torch.zeros(2, 16))[0]
    assert torch.equal(a, b)
    raw = path.read_bytes()
    (path.parent / "cut.safetensors").write_bytes(raw[:len(raw) // 2])
    with pytest.raises(ValueError):
        export.read_safetensors(path.parent / "cut.safetensors")


def test_config_errors_name_the_key(tmp_path):
    with pytest.raises(ValueError, match="ppo: unknown key 'lr2'"):
        train.load_config(None, ["ppo.lr2=1"])
    with pytest.raises(ValueError, match="ppo.minibatches"):
        train.load_config(None, ["ppo.minibatches=32", "env.num_envs=4"])
    with pytest.raises(ValueError, match="network.backbone"):
        train.load_config(None, ["network.backbone=vit"])
    bad = tmp_path / "bad.json"
    bad.write_text('{"ppo": {"gamma": 2}}')
    with pytest.raises(ValueError, match="ppo.gamma"):
        train.load_config(str(bad))
    config = train.load_config(None, ["env.set.camera.hfov_deg=60", "ppo.lr=1e-4"])
    assert config["env"]["set"]["camera.hfov_deg"] == 60
    assert config["ppo"]["lr"] == 1e-4
    defaults = train.default_config()["ppo"]  # the paper's Table 4
    assert (defaults["gamma"], defaults["gae_lambda"], defaults["clip"],
            defaults["value_loss_coef"], defaults["entropy_coef"], defaults["lr"],
            defaults["rollout_steps"]) == (0.99, 0.95, 0.1, 0.5, 0.01, 3e-4, 500)


def _train_command(out, dataset, *extra):
    episodes, houses = dataset
    settings = ["env.preset=robothor-like", "env.split=val", f"env.episodes={episodes}",
                f"env.houses={houses}", "env.num_envs=4", "env.camera_size=48",
                "env.max_steps=20", "env.threads=1", "ppo.rollout_steps=24", "train.updates=4",
                "train.checkpoint_every=1", "train.torch_threads=1",
                "network.input_size=48", 'network.conv=[[8,8,4],[16,4,2]]', "network.fc=32",
                "network.hidden=16"]
    command = [sys.executable, "-m", "cow.learn", "train", "--out", str(out)]
    for s in settings:
        command += ["--set", s]
    return command + list(extra)


def _env():
    return dict(os.environ, PYTHONPATH=str(BUILD / "python"), OMP_NUM_THREADS="1")


TIMING = ("steps_per_s", "env_steps_per_s", "collect_s", "learn_s")


def _log(out):
    lines = [json.loads(l) for l in (out / "log.jsonl").read_text().splitlines() if l]
    return [{k: v for k, v in line.items() if k not in TIMING} for line in lines]


def test_resume_after_kill_equals_an_uninterrupted_run(tmp_path, robothor_dataset):
    whole = tmp_path / "whole"
    subprocess.run(_train_command(whole, robothor_dataset), env=_env(), check=True,
                   capture_output=True)
    cut = tmp_path / "cut"
    process = subprocess.Popen(_train_command(cut, robothor_dataset), env=_env(),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        log = cut / "log.jsonl"
        if (cut / "checkpoint.pt").exists() and log.exists() and \
                len(log.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (cut / "explorer.safetensors").exists(), "the run finished before the kill"
    done = torch.load(cut / "checkpoint.pt")["update"]
    assert 1 <= done < 4
    result = subprocess.run(_train_command(cut, robothor_dataset, "--resume"), env=_env(),
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert f"resumed from {cut / 'checkpoint.pt'} at update {done}" in result.stdout
    a, b = torch.load(whole / "checkpoint.pt"), torch.load(cut / "checkpoint.pt")
    assert a["update"] == b["update"] == 4
    for name, tensor in a["network"].items():
        assert torch.equal(tensor, b["network"][name]), name
    assert all(torch.equal(x, y) for x, y in zip(a["rank_generators"], b["rank_generators"]))
    assert _log(whole) == _log(cut)
    assert (cut / "training.html").read_text().count("<svg") == len(
        __import__("cow.learn.curves").learn.curves.CHARTS)
    # Exporting the last checkpoint gives the file the run wrote at its end, byte for byte.
    exported = tmp_path / "exported.safetensors"
    subprocess.run([sys.executable, "-m", "cow.learn", "export", str(cut / "checkpoint.pt"),
                    str(exported)], env=_env(), check=True)
    assert exported.read_bytes() == (cut / "explorer.safetensors").read_bytes()
    bad_log = tmp_path / "bad.jsonl"
    bad_log.write_text('{"update": 1}\nnot json\n')
    result = subprocess.run([sys.executable, "-m", "cow.learn", "curves", str(bad_log),
                             str(tmp_path / "x.html")], env=_env(), capture_output=True, text=True)
    assert result.returncode == 2 and f"{bad_log}:2: not a JSON line" in result.stderr
    # Resuming with another config is refused (one line, exit 2).
    result = subprocess.run(_train_command(cut, robothor_dataset, "--resume", "--set",
                                           "ppo.lr=0.1"), env=_env(), capture_output=True,
                            text=True)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "config differs" in result.stderr


def test_short_training_beats_the_random_explorer(robothor_dataset):
    """About a minute of PPO on two apartments: the policy covers more than random moves do on
    the same episodes, starts and sampling seed."""
    import cow

    episodes, houses = robothor_dataset
    config = train.load_config(None, [
        "env.preset=robothor-like", "env.split=val", f"env.episodes={episodes}",
        f"env.houses={houses}", "env.num_envs=16", "env.max_steps=125",
        "ppo.rollout_steps=128", "ppo.lr=0.001", "train.updates=16", "train.seed=3"])
    trainer = train.Trainer(config, None, log=lambda *a: None)
    log = trainer.run()
    trainer.close()
    assert [line["update"] for line in log] == list(range(1, 17))
    assert log[-1]["entropy"] < log[0]["entropy"]
    with cow.VectorEnv("robothor-like", split="val", num_envs=12, observations=("depth",),
                       width=64, height=64, max_steps=125, policy="none", seed=11,
                       episodes=episodes, houses=houses, episode_order="sequential") as env:
        learned = train.explorer_coverage(trainer.network, env, 24, seed=5)
        random = train.explorer_coverage(None, env, 24, seed=5)
    assert learned > 1.3 * random, (learned, random)


def test_navigator_trains_on_its_goals(robothor_dataset, tmp_path):
    """A navigator config trains on ObjectNav (task objectnav: STOP among its actions, success
    and SPL in the log) with the episodes' goals as embedding rows; goal_dropout hides whole
    episodes' goals (row 0), never part of one."""
    from cow import _core

    episodes, houses = robothor_dataset
    with pytest.raises(ValueError, match="network.goal_dim: only a network with goals"):
        train.load_config(None, ["network.goal_dim=4"])
    settings = [
        "env.preset=robothor-like", "env.split=val", f"env.episodes={episodes}",
        f"env.houses={houses}", "env.num_envs=4", "env.camera_size=48", "env.max_steps=10",
        "env.threads=1", 'env.set.episode_categories=["Apple","Bowl"]',
        "ppo.rollout_steps=40", "train.updates=2", "network.input_size=48",
        "network.conv=[[8,8,4],[16,4,2]]", "network.fc=32", "network.hidden=16",
        "network.actions=[0,1,2,3]", 'network.goals=["Apple","Bowl"]', "network.goal_dim=4"]
    for dropout in (0.0, 0.5):
        config = train.load_config(None, settings + [f"network.goal_dropout={dropout}"])
        trainer = train.Trainer(config, tmp_path / str(dropout), log=lambda *a: None)
        assert trainer.env.task == "objectnav"
        rollout = trainer.collect()
        rows, starts = rollout["goals"], rollout["starts"]
        assert set(rows.unique().tolist()) <= ({1, 2} if dropout == 0 else {0, 1, 2})
        for env in range(4):  # one row from each start to the next
            begin = 0
            for t in list(np.flatnonzero(starts[:, env].numpy())[1:]) + [rows.shape[0]]:
                assert len(set(rows[begin:t, env].tolist())) == 1, (dropout, env, begin)
                begin = t
        if dropout > 0:
            assert (rows == 0).any() and (rows > 0).any()
        log = trainer.run()
        trainer.close()
        assert all(0.0 <= line["success"] <= 1.0 and 0.0 <= line["spl"] <= 1.0 for line in log)
        engine = _core.ExplorerNetwork(str(tmp_path / str(dropout) / "explorer.safetensors"))
        assert json.loads(engine.config_json)["goals"] == ["Apple", "Bowl"]
        logits, *_ = engine.step(np.ones((1, 48, 48), np.float32), np.array([-1], np.int32),
                                 np.ones(1, bool), np.zeros((1, 16), np.float32),
                                 np.array([2], np.int32))
        assert logits.shape == (1, 4)


def _torchrun(out, dataset, *extra):
    # --redirects 1 --tee 1: Debian's torch 1.13 on Python 3.11 cannot parse the default "0"
    # (the Std flag of value 0 is not iterated), so the worker's stdout is tee'd explicitly.
    command = _train_command(out, dataset, *extra)
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
               "--redirects", "1", "--tee", "1", "--master_port", "29517"] + command[1:]
    result = subprocess.run(command, env=_env(), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]


def test_two_processes_train_together_with_torchrun(tmp_path, robothor_dataset):
    """DD-PPO: torchrun starts two ranks (gloo); each steps its own envs, gradients are averaged
    and the ranks' weights are checked equal after every update; rank 0 writes the log. A run
    resumed from its checkpoint ends as the uninterrupted one: every rank's sampling generator
    is in the checkpoint."""
    out = tmp_path / "ddppo"
    _torchrun(out, robothor_dataset, "--set", "train.updates=3")
    log = _log(out)
    assert [line["update"] for line in log] == [1, 2, 3]
    assert log[-1]["env_steps"] == 3 * 2 * 4 * 24  # two ranks of 4 envs, 24 steps an update
    state = torch.load(out / "checkpoint.pt")
    assert state["world"] == 2 and len(state["rank_generators"]) == 2
    assert not torch.equal(*state["rank_generators"])
    assert (out / "explorer.safetensors").exists()
    cut = tmp_path / "ddppo-cut"
    _torchrun(cut, robothor_dataset, "--set", "train.updates=2")
    _torchrun(cut, robothor_dataset, "--set", "train.updates=3", "--resume")
    resumed = torch.load(cut / "checkpoint.pt")
    for name, tensor in state["network"].items():
        assert torch.equal(tensor, resumed["network"][name]), name
    assert _log(cut) == log
