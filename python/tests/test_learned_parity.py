"""The engine's learned explorer network (cow._core.ExplorerNetwork, the one the tick runs) against
the torch reference (cow.learn.network) on the file cow.learn.export writes, and its bad files."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

import cow
from cow import _core
from cow.learn.export import export_network, write_safetensors
from cow.learn.network import ExplorerNetwork, preprocess_depth
from conftest import COW

STEPS, SLOTS = 20, 3
RESTART = (1, 10)  # (slot, step): an episode starts there mid-sequence
TOLERANCE = 1e-5


def make_network(config=None, seed=0):
    """A seeded network with non-zero biases, and an actor scaled so its logits are not ~0."""
    torch.manual_seed(seed)
    net = ExplorerNetwork(config)
    with torch.no_grad():
        for name, p in net.named_parameters():
            if "bias" in name:
                p.normal_(0.0, 0.1)
        net.actor.weight.mul_(100.0)
    return net.eval()


def recorded_depth(robothor_dataset):
    """STEPS frames of SLOTS envs at 80 x 60 under random moves, and the actions taken."""
    episodes, houses = robothor_dataset
    env = cow.VectorEnv("robothor-like", num_envs=SLOTS, episodes=episodes, houses=houses,
                        width=80, height=60, observations=("depth",), policy="none", copy=True)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(5)
    frames, actions = [], []
    for _ in range(STEPS):
        frames.append(np.array(obs["depth"], dtype=np.float32))
        action = rng.integers(1, 4, size=SLOTS).astype(np.int32)
        actions.append(action)
        obs, *_ = env.step(action)
    env.close()
    return np.stack(frames), np.stack(actions)


def sequence_inputs(actions):
    """Per step: the previous action (-1 at the start) and the episode-start flags."""
    previous = np.full((STEPS, SLOTS), -1, dtype=np.int32)
    previous[1:] = actions[:-1]
    start = np.zeros((STEPS, SLOTS), dtype=bool)
    start[0] = True
    start[RESTART[1], RESTART[0]] = True
    return previous, start


def compare(net, engine, observations, previous, start, torch_input, goal_rows=None):
    hidden_engine = np.zeros((SLOTS, engine.hidden_size), dtype=np.float32)
    hidden_torch = torch.zeros(SLOTS, engine.hidden_size)
    actions = len(net.config["actions"])
    worst = 0.0
    for t in range(len(observations)):
        goal = None if goal_rows is None else goal_rows[t]
        logits, value, hidden_engine = engine.step(observations[t], previous[t], start[t],
                                                   hidden_engine, goal)
        assert logits.shape == (SLOTS, actions) and value.shape == (SLOTS,)
        assert logits.dtype == np.float32 and hidden_engine.dtype == np.float32
        with torch.no_grad():
            ref_logits, ref_value, hidden_torch = net.step(
                torch_input(observations[t]), torch.from_numpy(previous[t]).long(),
                torch.from_numpy(start[t]), hidden_torch,
                None if goal is None else torch.from_numpy(goal).long())
        for got, want in ((logits, ref_logits), (value, ref_value),
                          (hidden_engine, hidden_torch)):
            np.testing.assert_allclose(got, want.numpy(), rtol=0, atol=TOLERANCE,
                                       err_msg=f"step {t}")
            worst = max(worst, float(np.abs(got - want.numpy()).max()))
    return worst


def test_depth_cnn_matches_torch(robothor_dataset, tmp_path):
    net = make_network()
    path = tmp_path / "explorer.safetensors"
    export_network(net, path, metadata={"trained": "not at all"})
    engine = _core.ExplorerNetwork(str(path))
    assert json.loads(engine.config_json) == net.config
    assert engine.hidden_size == net.config["hidden"]
    frames, actions = recorded_depth(robothor_dataset)
    assert frames.max() > 0
    previous, start = sequence_inputs(actions)
    c = net.config

    def torch_input(depth):
        return torch.from_numpy(preprocess_depth(depth, c["input_size"], c["depth_max_m"]))

    compare(net, engine, frames, previous, start, torch_input)


def test_depth_cnn_other_shapes_match_torch(tmp_path):
    # Two convolutions on a 40 x 40 input from 33 x 57 frames with out-of-range values.
    config = {"input_size": 40, "conv": [[8, 5, 3], [4, 3, 2]], "fc": 32, "hidden": 16,
              "depth_max_m": 3.0}
    net = make_network(config, seed=1)
    path = tmp_path / "small.safetensors"
    export_network(net, path)
    engine = _core.ExplorerNetwork(str(path))
    rng = np.random.default_rng(2)
    frames = rng.uniform(-1.0, 6.0, size=(STEPS, SLOTS, 33, 57)).astype(np.float32)
    actions = rng.integers(0, 4, size=(STEPS, SLOTS)).astype(np.int32)
    previous, start = sequence_inputs(actions)
    compare(net, engine, frames, previous, start,
            lambda d: torch.from_numpy(preprocess_depth(d, 40, 3.0)))


def test_clip_backbone_matches_torch(tmp_path):
    net = make_network({"backbone": "clip", "clip_dim": 64, "fc": 48, "hidden": 32}, seed=2)
    path = tmp_path / "clip.safetensors"
    export_network(net, path)
    engine = _core.ExplorerNetwork(str(path))
    rng = np.random.default_rng(3)
    features = rng.normal(size=(STEPS, SLOTS, 64)).astype(np.float32)
    features /= np.linalg.norm(features, axis=2, keepdims=True)
    actions = rng.integers(1, 4, size=(STEPS, SLOTS)).astype(np.int32)
    previous, start = sequence_inputs(actions)
    compare(net, engine, features, previous, start, torch.from_numpy)
    with pytest.raises(ValueError, match=r"CLIP features \[N, 64\]"):
        engine.step(features[0][:, :10], previous[0], start[0], np.zeros((SLOTS, 32), np.float32))


NAVIGATOR = {"actions": [0, 1, 2, 3], "goals": ["Apple", "Mug"], "goal_dim": 8,
             "input_size": 32, "conv": [[8, 4, 2], [8, 3, 2]], "fc": 24, "hidden": 16}


def test_navigator_matches_torch(tmp_path):
    """A navigator (goal embedding, STOP among the actions): every slot's goal row, held-out
    row 0 included, changes its logits as torch's do."""
    net = make_network({**NAVIGATOR, "goal_dropout": 0.1}, seed=4)
    with torch.no_grad():
        net.goal_embedding.weight.mul_(3.0)
    path = tmp_path / "navigator.safetensors"
    export_network(net, path)
    engine = _core.ExplorerNetwork(str(path))
    assert json.loads(engine.config_json) == net.config
    rng = np.random.default_rng(4)
    frames = rng.uniform(0.0, 5.0, size=(STEPS, SLOTS, 30, 40)).astype(np.float32)
    actions = rng.integers(0, 4, size=(STEPS, SLOTS)).astype(np.int32)
    previous, start = sequence_inputs(actions)
    goal_rows = np.tile(np.arange(SLOTS, dtype=np.int32) % 3, (STEPS, 1))
    torch_input = lambda d: torch.from_numpy(preprocess_depth(d, 32, 5.0))  # noqa: E731
    compare(net, engine, frames, previous, start, torch_input, goal_rows)
    # The goal is an input: other rows give other logits.
    hidden = np.zeros((SLOTS, 16), np.float32)
    by_goal = [engine.step(frames[0], previous[0], start[0], hidden,
                           np.full(SLOTS, row, np.int32))[0] for row in range(3)]
    assert np.abs(by_goal[0] - by_goal[1]).max() > 1e-3
    assert np.abs(by_goal[1] - by_goal[2]).max() > 1e-3
    with pytest.raises(ValueError, match="goal_row: slot 0: 3 is not a row of the 3-row"):
        engine.step(frames[0], previous[0], start[0], hidden, np.full(SLOTS, 3, np.int32))


def stop_for_apple(tmp_path):
    """A navigator that stops at once when its goal is Apple and never for any other goal
    (row 0, a goal it was not trained on): the goal drives the GRU's n gate, the actor reads
    the state."""
    net = ExplorerNetwork({**NAVIGATOR, "goals": ["Apple"], "goal_dim": 1})
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        hidden = net.config["hidden"]
        # weight_ih rows: r, z, n gates; columns: fc features, the goal, the one-hot.
        net.gru.weight_ih_l0[2 * hidden, net.config["fc"]] = 10.0
        net.goal_embedding.weight[1, 0] = 1.0
        net.actor.weight[0, 0] = 100.0  # STOP: about +30 for Apple, -20 for the rest
        net.actor.bias[0] = -20.0
        net.actor.bias[1] = 5.0  # MOVE_FORWARD otherwise
    path = tmp_path / "stop-for-apple.safetensors"
    export_network(net, path)
    return path


def test_eval_runs_a_navigator_to_its_stop(robothor_dataset, tmp_path):
    """cow eval with a navigator: the network acts from the first step (no exploit), its goal
    input is the episode's, and its STOP ends the episode; episode_categories keeps the goals
    asked for."""
    episodes, houses = robothor_dataset
    path = stop_for_apple(tmp_path)
    runs = {}
    for name, extra in (("all", []), ("held-out", ["--set", "episode_categories=Apple,Mug"])):
        out = tmp_path / name
        result = subprocess.run(
            [str(COW), "eval", "--preset", "robothor-like", "--episodes", episodes, "--houses",
             houses, "--max-steps", "12", "--no-report", "--out", str(out), "--explorer",
             f"learned:{path}", "--set", "camera.width=80", "--set", "camera.height=60", *extra],
            capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        runs[name] = [json.loads(l) for l in (out / "episodes.jsonl").read_text().splitlines()]
    categories = [r["category"] for r in runs["all"]]
    assert len(runs["all"]) == 12 and "Apple" in categories and len(set(categories)) > 2
    for r in runs["all"]:
        assert r["steps"] == (1 if r["category"] == "Apple" else 12), r
        assert r["stopped"] == (r["category"] == "Apple"), r
    # The dataset holds no Mug: the two Apple episodes remain, in dataset order.
    assert [r["category"] for r in runs["held-out"]] == ["Apple", "Apple"]
    assert [r["episode_id"] for r in runs["held-out"]] == [
        r["episode_id"] for r in runs["all"] if r["category"] == "Apple"]
    result = subprocess.run(
        [str(COW), "explore-bench", "--preset", "robothor-like", "--houses", houses,
         "--starts", "1", "--steps", "5", "--explorer", f"learned:{path}"],
        capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip() == (f"cow: {path}: is a navigator (STOP is among its actions): "
                                     "explore-bench measures explorers; run it with cow eval")
    result = subprocess.run(
        [str(COW), "eval", "--preset", "robothor-like", "--episodes", episodes, "--houses",
         houses, "--no-report", "--out", str(tmp_path / "bad"), "--set",
         "episode_categories=Apple,Sofa"], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip() == ("cow: episode_categories: 'Sofa' is not one of the run's "
                                     "categories"), result.stderr


def test_bad_inputs_raise_value_error(tmp_path):
    path = tmp_path / "explorer.safetensors"
    export_network(make_network({"fc": 16, "hidden": 8}), path)
    engine = _core.ExplorerNetwork(str(path))
    depth = np.ones((2, 30, 40), np.float32)
    previous = np.full(2, -1, np.int32)
    start = np.ones(2, bool)
    hidden = np.zeros((2, 8), np.float32)
    with pytest.raises(ValueError, match=r"hidden: expected shape \(2, 8\)"):
        engine.step(depth, previous, start, np.zeros((2, 9), np.float32))
    with pytest.raises(ValueError, match=r"observation: expected depth \[N, H, W\]"):
        engine.step(depth[0], previous, start, hidden)
    with pytest.raises(ValueError, match=r"previous_action: expected shape \(2,\)"):
        engine.step(depth, previous[:1], start, hidden)
    with pytest.raises(ValueError, match="is not an action"):
        engine.step(depth, np.array([4, 0], np.int32), start, hidden)
    logits, value, new_hidden = engine.step(depth, previous, start, hidden)
    assert np.isfinite(logits).all() and np.isfinite(value).all() and new_hidden.shape == (2, 8)


def truncated_file(tmp_path):
    good = tmp_path / "good.safetensors"
    export_network(make_network({"fc": 16, "hidden": 8}), good)
    bad = tmp_path / "truncated.safetensors"
    bad.write_bytes(good.read_bytes()[:-100])
    return bad


def wrong_shape_file(tmp_path):
    net = make_network({"fc": 16, "hidden": 8})
    tensors = {k: v.detach().numpy() for k, v in net.engine_state_dict().items()}
    tensors["fc.weight"] = tensors["fc.weight"][:, :-1]
    bad = tmp_path / "wrong_shape.safetensors"
    write_safetensors(bad, tensors, {"cow_explorer": json.dumps(net.config)})
    return bad


def test_bad_files_raise_value_error(tmp_path):
    with pytest.raises(ValueError, match="truncated.safetensors"):
        _core.ExplorerNetwork(str(truncated_file(tmp_path)))
    with pytest.raises(ValueError, match=r"tensor 'fc.weight': expected shape \[16, 512\], "
                                         r"found \[16, 511\]"):
        _core.ExplorerNetwork(str(wrong_shape_file(tmp_path)))
    with pytest.raises(ValueError, match="file not found"):
        _core.ExplorerNetwork(str(tmp_path / "missing.safetensors"))


@pytest.mark.parametrize("command", ["eval", "explore-bench"])
def test_commands_refuse_a_bad_network_file(robothor_dataset, tmp_path, command):
    episodes, houses = robothor_dataset
    for bad in (truncated_file(tmp_path), wrong_shape_file(tmp_path)):
        if command == "eval":
            args = ["eval", "--preset", "robothor-like", "--episodes", episodes, "--houses",
                    houses, "--limit", "1", "--max-steps", "5", "--no-report", "--out",
                    str(tmp_path / "run")]
        else:
            args = ["explore-bench", "--preset", "robothor-like", "--houses", houses,
                    "--starts", "1", "--steps", "5"]
        result = subprocess.run([str(COW), *args, "--explorer", f"learned:{bad}"],
                                capture_output=True, text=True)
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and str(bad) in lines[0], result.stderr
        assert not (tmp_path / "run").exists()


def test_commands_run_a_network(robothor_dataset, tmp_path):
    episodes, houses = robothor_dataset
    path = tmp_path / "explorer.safetensors"
    export_network(make_network(), path)
    result = subprocess.run(
        [str(COW), "eval", "--preset", "robothor-like", "--episodes", episodes, "--houses",
         houses, "--limit", "2", "--max-steps", "15", "--no-report", "--out",
         str(tmp_path / "run"), "--explorer", f"learned:{path}", "--set", "camera.width=80",
         "--set", "camera.height=60"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["explorer"] == f"learned:{path}"
    lines = (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 2
    result = subprocess.run(
        [str(COW), "explore-bench", "--preset", "robothor-like", "--houses", houses, "--starts",
         "1", "--steps", "10", "--explorer", f"learned:{path}"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert f"explorer learned:{path}" in result.stdout


TINY_CLIP = Path(__file__).resolve().parents[2] / "tests" / "data" / "clip" / "tiny-hf.safetensors"


def seeing_and_blind_runs(robothor_dataset, tmp_path, localizer="oracle", extra=()):
    """cow eval with a clip-backbone explorer ("seeing", twice) and the same network with its
    feature layer zeroed ("blind"), on the tiny random CLIP model (64 features) of
    localizer.weights -> {name: episode lines}; the networks are left in tmp_path/NAME.safetensors."""
    episodes, houses = robothor_dataset
    config = {"backbone": "clip", "clip_dim": 64, "fc": 48, "hidden": 32}
    net, blind = make_network(config, seed=3), make_network(config, seed=3)
    with torch.no_grad():
        # The features are L2-normalized (about 0.1 each): scaled up, they sway the logits, which
        # are kept in a range where the sampled action depends on them.
        net.fc.weight.mul_(30.0)
        net.actor.weight.mul_(0.3)
        blind.load_state_dict(net.state_dict())
        blind.fc.weight.zero_()
    runs = {}
    for name, network in (("seeing", net), ("again", net), ("blind", blind)):
        path = tmp_path / f"{name}.safetensors"
        export_network(network, path)
        out = tmp_path / f"{localizer}-{name}"
        result = subprocess.run(
            [str(COW), "eval", "--preset", "robothor-like", "--episodes", episodes, "--houses",
             houses, "--limit", "3", "--max-steps", "40", "--no-report", "--out", str(out),
             "--explorer", f"learned:{path}", "--localizer", localizer, "--set",
             f"localizer.weights={TINY_CLIP}", "--set", "camera.width=80", "--set",
             "camera.height=60", *extra], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        runs[name] = [json.loads(l) for l in (out / "episodes.jsonl").read_text().splitlines()]
        for r in runs[name]:
            r.pop("seconds", None)
    return runs


@pytest.mark.parametrize("localizer", ["clip-lang", "clip-gradcam", "clip-patch"])
def test_clip_localizers_feed_the_explorer(robothor_dataset, tmp_path, localizer):
    """With a CLIP localizer the explorer's features come from the localizer's own pass
    (clip-lang, clip-gradcam) or from one more pass of its model (clip-patch): either way they
    reach the network (seeing differs from blind) and repeat. The localizer never fires here, so
    the explorer acts throughout."""
    never = ["--set", "localizer.lang_threshold=1", "--set", "localizer.patch_threshold=1",
             "--set", "localizer.gradcam_threshold=1000"]
    runs = seeing_and_blind_runs(robothor_dataset, tmp_path, localizer, never)
    assert len(runs["seeing"]) == 3
    assert all(r["steps"] == 40 for r in runs["seeing"])
    assert runs["seeing"] == runs["again"]
    assert runs["seeing"] != runs["blind"]


def test_eval_feeds_a_clip_backbone_the_frames_features(robothor_dataset, tmp_path):
    """cow eval computes every frame's CLIP features for a clip-backbone explorer (from the
    oracle run's localizer.weights here). The same network with its feature layer zeroed ignores
    them; the two runs must differ, and each must repeat."""
    episodes, houses = robothor_dataset
    runs = seeing_and_blind_runs(robothor_dataset, tmp_path)
    assert len(runs["seeing"]) == 3
    assert runs["seeing"] == runs["again"]
    assert runs["seeing"] != runs["blind"]
    # cow explore-bench takes the features' model from --clip-weights.
    tables = {}
    for name in ("seeing", "again", "blind"):
        result = subprocess.run(
            [str(COW), "explore-bench", "--preset", "robothor-like", "--houses", houses,
             "--starts", "2", "--steps", "40", "--explorer",
             f"learned:{tmp_path / (name if name != 'again' else 'seeing')}.safetensors",
             "--clip-weights", str(TINY_CLIP)], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        tables[name] = result.stdout.split("\n", 1)[1]  # past the title naming the file
    assert "| mean |" in tables["seeing"]
    assert tables["seeing"] == tables["again"]
    assert tables["seeing"] != tables["blind"]
    # Without weights the run stops before writing anything, naming what is missing.
    result = subprocess.run(
        [str(COW), "eval", "--preset", "robothor-like", "--episodes", episodes, "--houses",
         houses, "--limit", "1", "--no-report", "--out", str(tmp_path / "none"), "--explorer",
         f"learned:{tmp_path / 'seeing.safetensors'}", "--set",
         f"localizer.weights={tmp_path / 'missing.safetensors'}"], capture_output=True, text=True)
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "missing.safetensors" in result.stderr
    assert not (tmp_path / "none").exists()


SHIPPED = Path(__file__).resolve().parents[2] / "data" / "explorers"


def _explore_mean(preset, houses, explorer):
    """explore-bench's mean visited cells (with the failure check), 2 starts per house."""
    result = subprocess.run(
        [str(COW), "explore-bench", "--preset", preset, "--houses", houses, "--starts", "2",
         "--steps", "120", "--explorer", explorer], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    mean = next(l for l in result.stdout.splitlines() if l.startswith("| mean |"))
    return float(mean.split("|")[2])


@pytest.mark.parametrize("name", ["hab-learn", "robo-learn"])
def test_shipped_explorers_load_and_cover_more_than_random(robothor_dataset, name):
    """The trained explorers in data/explorers/ (their training logs beside them) run in the
    engine and explore unseen apartments better than random moves do."""
    path = SHIPPED / f"{name}.safetensors"
    network = _core.ExplorerNetwork(str(path))
    config = json.loads(network.config_json)
    assert config["backbone"] == "depth-cnn" and network.hidden_size == config["hidden"]
    log = (SHIPPED / f"{name}.log.jsonl").read_text().splitlines()
    assert json.loads(log[-1])["update"] == len(log)
    _, houses = robothor_dataset
    learned = _explore_mean("robothor-like", houses, f"learned:{path}")
    random = _explore_mean("robothor-like", houses, "random")
    assert learned > 1.2 * random, (learned, random)
