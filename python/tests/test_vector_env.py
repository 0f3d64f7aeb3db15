"""cow.VectorEnv: zero-copy views, Gymnasium semantics, rewards, determinism, bad input."""

import gc
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import cow
from conftest import COW, run_cow

STOP, FORWARD, LEFT, RIGHT = 0, 1, 2, 3
ALL = ("rgb", "depth", "pose", "goal", "map", "expert_action")


def small_env(dataset, num_envs=4, **kwargs):
    episodes, houses = dataset
    kwargs.setdefault("width", 64)
    kwargs.setdefault("height", 48)
    return cow.VectorEnv("robothor-like", num_envs=num_envs, episodes=episodes, houses=houses,
                         **kwargs)


def address(array):
    return array.__array_interface__["data"][0]


def test_observations_are_views_of_the_engine_buffers(robothor_dataset):
    env = small_env(robothor_dataset, observations=ALL)
    obs, info = env.reset()
    assert info == {}
    expected = {"rgb": ((4, 48, 64, 3), np.uint8), "depth": ((4, 48, 64), np.float32),
                "pose": ((4, 3), np.float32), "goal": ((4,), np.int32),
                "map": ((4, 256, 256), np.uint8), "expert_action": ((4,), np.int32)}
    for name, (shape, dtype) in expected.items():
        assert obs[name].shape == shape and obs[name].dtype == dtype, name
        assert address(obs[name]) == env.buffer_address(name), name
        assert not obs[name].flags.writeable, name
    assert obs["rgb"].max() > 0 and obs["depth"].max() > 0
    assert all(0 <= g < len(env.goal_texts) for g in obs["goal"])
    rgb_before, pose_before = obs["rgb"].copy(), obs["pose"].copy()
    obs2, reward, terminated, truncated, _ = env.step(np.full(4, LEFT))
    # The arrays handed out at reset changed in place: they are the engine's buffers.
    assert address(obs2["rgb"]) == address(obs["rgb"])
    assert not np.array_equal(obs["rgb"], rgb_before)
    turned = obs["pose"][:, 2] - pose_before[:, 2]
    turned = (turned + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(turned, math.radians(30), atol=math.radians(2))  # actuation noise
    for name, array in (("reward", reward), ("terminated", terminated),
                        ("truncated", truncated)):
        assert address(array) == env.buffer_address(name), name
    assert terminated.dtype == np.bool_ and not terminated.any() and not truncated.any()
    env.close()


def test_without_the_rgb_observation_no_colour_is_rendered(robothor_dataset):
    # The same episodes and actions with and without rgb: the same depth and poses, and no rgb
    # buffer where it was not asked for.
    coloured = small_env(robothor_dataset, num_envs=2, observations=("rgb", "depth", "pose"))
    plain = small_env(robothor_dataset, num_envs=2, observations=("depth", "pose"))
    obs_a, _ = coloured.reset(seed=5)
    obs_b, _ = plain.reset(seed=5)
    assert "rgb" not in obs_b
    with pytest.raises(ValueError, match="rgb"):
        plain.buffer_address("rgb")
    rng = np.random.default_rng(1)
    for _ in range(8):
        np.testing.assert_array_equal(obs_a["depth"], obs_b["depth"])
        np.testing.assert_array_equal(obs_a["pose"], obs_b["pose"])
        actions = rng.integers(1, 4, size=2)
        obs_a = coloured.step(actions)[0]
        obs_b = plain.step(actions)[0]
    assert obs_b["depth"].max() > 0
    coloured.close()
    plain.close()


def test_copy_true_hands_out_copies(robothor_dataset):
    env = small_env(robothor_dataset, num_envs=2, copy=True)
    obs, _ = env.reset()
    assert address(obs["rgb"]) != env.buffer_address("rgb")
    kept = obs["rgb"].copy()
    env.step([LEFT, LEFT])
    np.testing.assert_array_equal(obs["rgb"], kept)
    env.close()


def test_a_view_outlives_close(robothor_dataset):
    env = small_env(robothor_dataset, num_envs=2)
    obs, _ = env.reset()
    depth = obs["depth"]
    expected = depth.copy()
    env.close()
    assert env.closed
    del env, obs
    gc.collect()
    np.testing.assert_array_equal(depth, expected)  # the buffers live as long as a view does


def test_a_closed_env_refuses_to_step(robothor_dataset):
    env = small_env(robothor_dataset, num_envs=1)
    env.close()
    with pytest.raises(ValueError, match="VectorEnv: is closed"):
        env.step([LEFT])


def rollout(env, steps, seed):
    """Rewards, poses, flags of env 0.. for `steps` random actions; env i's actions come from
    its own generator, so they do not depend on num_envs."""
    generators = [np.random.default_rng(1000 + i) for i in range(env.num_envs)]
    obs, _ = env.reset(seed=seed)
    rewards, poses, ended = [], [], []
    for _ in range(steps):
        actions = np.array([g.choice(4, p=[0.02, 0.68, 0.15, 0.15]) for g in generators])
        obs, reward, terminated, truncated, _ = env.step(actions)
        rewards.append(reward.copy())
        poses.append(obs["pose"].copy())
        ended.append((terminated | truncated).copy())
    return np.array(rewards), np.array(poses), np.array(ended)


def test_same_seed_same_sequences_whatever_the_batch_and_threads(robothor_dataset):
    common = dict(width=32, height=32, max_steps=150, policy="none", observations=("pose",))
    one = small_env(robothor_dataset, num_envs=1, threads=1, **common)
    r1, p1, e1 = rollout(one, 1000, seed=7)
    one.close()
    many = small_env(robothor_dataset, num_envs=64, threads=2, **common)
    r64, p64, e64 = rollout(many, 1000, seed=7)
    many.close()
    assert e1[:, 0].sum() >= 6  # several episodes ended and autoreset on the way
    assert np.count_nonzero(r1[:, 0]) > 100
    np.testing.assert_array_equal(r1[:, 0], r64[:, 0])
    np.testing.assert_array_equal(p1[:, 0], p64[:, 0])
    np.testing.assert_array_equal(e1[:, 0], e64[:, 0])
    # Another seed draws other episodes and noise.
    again = small_env(robothor_dataset, num_envs=1, threads=1, **common)
    r2, p2, _ = rollout(again, 200, seed=8)
    again.close()
    assert not np.array_equal(p2[:, 0], p1[:200, 0])


def test_count_reward_on_a_scripted_path(empty_room):
    episodes, houses = empty_room
    # Hand-counted on 0.125 m cells, the start at the centre of its cell, looking along -z:
    # each 0.25 m move crosses into two new cells; turns enter none; walking back over the same
    # cells enters none.
    script = ([FORWARD] * 4            # to (3, 2.0): 8 new cells
              + [LEFT] * 3             # now facing -x
              + [FORWARD] * 2          # to (2.5, 2.0): 4 new cells
              + [LEFT] * 6             # facing +x
              + [FORWARD] * 2          # back to (3, 2.0): nothing new
              + [FORWARD] * 2)         # on to (3.5, 2.0): 4 new cells
    new_cells = [2] * 4 + [0] * 3 + [2] * 2 + [0] * 6 + [0] * 2 + [2] * 2
    env = cow.VectorEnv("habitat-like", num_envs=1, episodes=episodes, houses=houses, width=32,
                        height=32, max_steps=len(script), policy="none")
    obs, _ = env.reset()
    np.testing.assert_allclose(obs["pose"][0], [3.0, 3.0, 0.0], atol=1e-5)
    rewards = []
    for action in script:
        obs, reward, terminated, truncated, info = env.step([action])
        rewards.append(float(reward[0]))
        if len(rewards) == 4:
            np.testing.assert_allclose(obs["pose"][0, :2], [3.0, 2.0], atol=1e-4)
    expected = [0.1 * n - 0.01 for n in new_cells]
    np.testing.assert_allclose(rewards, expected, atol=1e-6)
    np.testing.assert_allclose(obs["pose"][0, :2], [3.5, 2.0], atol=1e-4)
    # The last step reached max_steps: truncated, with the episode's metrics.
    assert truncated[0] and not terminated[0]
    assert info["_visited_cells"][0] and info["visited_cells"][0] == 1 + sum(new_cells)
    assert info["steps"][0] == len(script)
    assert info["episode_return"][0] == pytest.approx(sum(expected), abs=1e-5)
    assert info["failure_reason"][0] == "step_limit"
    env.close()


def test_explore_reward_values_are_config_keys(empty_room):
    episodes, houses = empty_room
    env = cow.VectorEnv("habitat-like", num_envs=1, episodes=episodes, houses=houses, width=32,
                        height=32, policy="none",
                        set={"reward.explore_new_cell": 1.0, "reward.explore_step": -0.5})
    env.reset()
    _, reward, *_ = env.step([FORWARD])
    assert reward[0] == pytest.approx(2 * 1.0 - 0.5)
    env.close()


def test_autoreset_is_next_step(robothor_dataset):
    env = small_env(robothor_dataset, num_envs=3, max_steps=5, observations=("pose",),
                    policy="none")
    obs, _ = env.reset()
    first = [env.current_episode(i) for i in range(3)]
    # Env 0 stops at once; the others turn until the step limit.
    obs, reward, terminated, truncated, info = env.step([STOP, LEFT, LEFT])
    assert terminated.tolist() == [True, False, False] and not truncated.any()
    assert info["_success"].tolist() == [True, False, False]
    assert info["steps"][0] == 1 and info["stopped"][0]
    assert info["episode_id"][0] == first[0][1]
    stopped_pose = obs["pose"][0].copy()
    # Env 0's next step ignores its action and starts its next episode.
    obs, reward, terminated, truncated, info = env.step([FORWARD, LEFT, LEFT])
    assert reward[0] == 0 and not terminated[0] and not truncated[0]
    assert info == {}
    assert env.current_episode(0) != first[0]
    assert not np.array_equal(obs["pose"][0], stopped_pose)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step([LEFT, LEFT, LEFT])
    assert truncated.tolist() == [False, True, True] and not terminated.any()
    assert info["_steps"].tolist() == [False, True, True]
    assert info["steps"][1] == 5 and info["failure_reason"][1] == "step_limit"
    env.close()


def test_objectnav_info_equals_cow_eval(robothor_dataset, tmp_path):
    """The oracle FBE navigator driven from Python (the engine's expert action passed back)
    gives cow eval's episodes.jsonl, episode by episode."""
    episodes, houses = robothor_dataset
    run = tmp_path / "run"
    run_cow("eval", "--preset", "robothor-like", "--episodes", episodes, "--houses", houses,
            "--batch", "4", "--max-steps", "200", "--no-report", "--out", str(run))
    expected = {}
    for line in (run / "episodes.jsonl").read_text().splitlines():
        record = json.loads(line)
        expected[record["index"]] = record
    env = cow.VectorEnv("robothor-like", num_envs=5, task="objectnav", episodes=episodes,
                        houses=houses, max_steps=200, episode_order="sequential",
                        observations=("expert_action",))
    obs, _ = env.reset()
    got = {}
    summed = np.zeros(env.num_envs)  # each env's rewards since its episode started
    for _ in range(5000):
        obs, reward, terminated, truncated, info = env.step(obs["expert_action"].copy())
        summed += reward
        for i in np.flatnonzero(info.get("_steps", np.zeros(env.num_envs, bool))):
            index = int(info["episode_index"][i])
            assert info["episode_return"][i] == pytest.approx(summed[i], abs=1e-3)
            # habitat-lab's shaping: a success earns reward.objectnav_success at its last step.
            assert (reward[i] > 2.0) == bool(info["success"][i])
            summed[i] = 0
            if index not in got:
                got[index] = {key: info[key][i] for key in info if not key.startswith("_")}
        if len(got) == len(expected):
            break
    env.close()
    assert sorted(got) == sorted(expected)
    successes = 0
    for index, record in expected.items():
        mine = got[index]
        assert mine["episode_id"] == record["episode_id"]
        assert mine["success_cow"] == record["success_cow"], index
        assert mine["success_habitat"] == record["success_habitat"], index
        assert mine["steps"] == record["steps"], index
        assert mine["failure_reason"] == record["failure_reason"], index
        for key in ("spl", "soft_spl", "path_length", "distance_to_goal"):
            want = record[key] if record[key] is not None else math.inf
            assert np.float32(mine[key]) == np.float32(want), (index, key)
        successes += record["success_cow"]
    assert successes >= 3


def test_bad_actions_raise_value_errors(robothor_dataset):
    env = small_env(robothor_dataset, num_envs=4, policy="none")
    env.reset()
    with pytest.raises(ValueError, match=r"expected shape \(4,\)"):
        env.step([LEFT] * 3)
    with pytest.raises(ValueError, match=r"expected shape \(4,\)"):
        env.step(np.zeros((4, 1), dtype=np.int32))
    with pytest.raises(ValueError, match="expected an integer array, got dtype float64"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="env 2: 4 is no action"):
        env.step([0, 1, 4, 2])
    with pytest.raises(ValueError, match="env 0: -1 is no action"):
        env.step([-1, 1, 1, 2])
    # The engine checks too, below the Python layer.
    with pytest.raises(cow.Error, match="env 1: 9 is no action"):
        env._core.step(np.array([0, 9, 0, 0], dtype=np.int32))
    # Still usable after refusing.
    _, reward, *_ = env.step([LEFT] * 4)
    assert reward.shape == (4,)
    env.close()


def test_bad_config_is_the_same_error_as_set(robothor_dataset, tmp_path):
    cli = subprocess.run([str(COW), "eval", "--preset", "robothor-like", "--set",
                          "no_such_key=1", "--out", str(tmp_path / "run")],
                         capture_output=True, text=True)
    assert cli.returncode == 2
    with pytest.raises(ValueError) as error:
        small_env(robothor_dataset, set={"no_such_key": 1})
    assert str(error.value) in cli.stderr
    with pytest.raises(ValueError, match="camera.width=0.: must be between 1 and 8192, got 0"):
        small_env(robothor_dataset, width=0)
    with pytest.raises(ValueError, match="unknown task 'swim'"):
        small_env(robothor_dataset, task="swim")
    with pytest.raises(ValueError, match="unknown observation 'smell'"):
        small_env(robothor_dataset, observations=("smell",))
    with pytest.raises(ValueError, match="num_envs: must be at least 1"):
        small_env(robothor_dataset, num_envs=0)
    with pytest.raises(ValueError, match="unknown preset"):
        cow.VectorEnv("mars-like", num_envs=1)
    with pytest.raises(ValueError, match="no_such.json.gz"):
        cow.VectorEnv("robothor-like", num_envs=1, episodes=str(tmp_path / "no_such.json.gz"))


def test_async_mode_equals_sync(robothor_dataset):
    common = dict(num_envs=6, width=48, height=32, max_steps=40, observations=("rgb", "pose"),
                  policy="none")
    sync_env, async_env = small_env(robothor_dataset, **common), small_env(robothor_dataset,
                                                                            **common)
    sync_env.reset(seed=3)
    async_env.reset(seed=3)
    rng = np.random.default_rng(5)
    for _ in range(120):
        actions = rng.integers(0, 4, size=6)
        a = sync_env.step(actions)
        async_env.send(actions)
        actions[:] = 0  # send copied them
        b = async_env.recv()
        np.testing.assert_array_equal(a[0]["rgb"], b[0]["rgb"])
        np.testing.assert_array_equal(a[0]["pose"], b[0]["pose"])
        np.testing.assert_array_equal(a[1], b[1])
        np.testing.assert_array_equal(a[2], b[2])
        np.testing.assert_array_equal(a[3], b[3])
    with pytest.raises(ValueError, match="no step in flight"):
        async_env.recv()
    async_env.send(np.zeros(6, dtype=np.int32))
    with pytest.raises(ValueError, match="a step is in flight"):
        async_env.step(np.zeros(6, dtype=np.int32))
    with pytest.raises(ValueError, match="a step is in flight"):
        async_env.current_episode(0)
    with pytest.raises(ValueError, match="a step is in flight"):
        async_env.reset()
    async_env.close()  # waits for the step in flight
    sync_env.close()


def test_spaces_describe_the_observations(robothor_dataset):
    env = small_env(robothor_dataset, num_envs=3, observations=("rgb", "depth", "map"))
    spaces = env.observation_spaces
    assert spaces["rgb"] == cow.Space((3, 48, 64, 3), np.dtype(np.uint8), 0, 255)
    assert spaces["depth"].shape == (3, 48, 64) and spaces["depth"].high == np.inf
    assert spaces["map"].high == 2
    obs, _ = env.reset()
    assert set(obs) == {"rgb", "depth", "map"}
    assert env.action_space == cow.Space((3,), np.dtype(np.int32), 0, 3) or hasattr(
        env.action_space, "nvec")
    env.close()


TINY_CLIP = str(Path(__file__).resolve().parents[2] / "tests" / "data" / "clip" /
                "tiny-hf.safetensors")


def test_clip_features_come_from_the_engines_vit(robothor_dataset):
    """CLIP's image features of each frame (a tiny random model: the values mean nothing, the
    plumbing is what is checked; the encoder itself is checked against PyTorch in nn/)."""
    def make(num_envs):
        return small_env(robothor_dataset, num_envs=num_envs, observations=("rgb", "clip"),
                         set={"localizer.weights": TINY_CLIP}, seed=4, policy="none")
    env = make(3)
    obs, _ = env.reset()
    features = obs["clip"]
    assert features.dtype == np.float32 and features.shape[0] == 3 and features.shape[1] >= 16
    assert address(features) == env.buffer_address("clip")
    np.testing.assert_allclose(np.linalg.norm(features, axis=1), 1.0, atol=1e-5)
    before = features.copy()
    assert not np.array_equal(before[0], before[1])  # other frames, other features
    env.step([LEFT, LEFT, LEFT])
    assert not np.array_equal(features, before)  # rewritten in place for the new frames
    after = features.copy()
    env.close()
    # A slot's features do not depend on the batch it was computed in.
    alone = make(1)
    obs, _ = alone.reset()
    np.testing.assert_array_equal(obs["clip"][0], before[0])
    obs, *_ = alone.step([LEFT])
    np.testing.assert_array_equal(obs["clip"][0], after[0])
    alone.close()
    with pytest.raises(ValueError, match="--clip-weights"):
        small_env(robothor_dataset, observations=("clip",),
                  set={"localizer.weights": "/no/such/weights.safetensors"})
