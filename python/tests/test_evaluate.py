"""cow.evaluate: a Python policy in cow eval's place writes cow eval's run folder."""

import json
import subprocess

import numpy as np
import pytest

import cow
from conftest import COW

STOP, FORWARD, LEFT, RIGHT = 0, 1, 2, 3
# A scripted navigator: its action depends only on the step within the episode.
SCRIPT = [FORWARD, FORWARD, LEFT, FORWARD, RIGHT, FORWARD, FORWARD, LEFT, LEFT, FORWARD] * 3
SCRIPT_STOP = SCRIPT + [STOP]


class Scripted:
    """Plays SCRIPT_STOP in every slot, restarting it at each episode start."""

    def __init__(self):
        self.t = None
        self.calls = 0
        self.starts = 0

    def __call__(self, obs):
        if self.t is None:
            self.t = np.zeros(len(obs["active"]), dtype=np.int64)
        self.calls += 1
        self.t[obs["episode_start"]] = 0
        self.starts += int(obs["episode_start"].sum())
        assert obs["rgb"].shape[1:] == (48, 64, 3) and obs["pose"].shape[1] == 3
        actions = np.array([SCRIPT_STOP[min(t, len(SCRIPT_STOP) - 1)] for t in self.t])
        self.t += 1
        return actions


def jsonl(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def run(dataset, out, policy, **kwargs):
    episodes, houses = dataset
    kwargs.setdefault("batch", 4)
    kwargs.setdefault("report", False)
    return cow.evaluate(policy, preset="robothor-like", episodes=episodes, houses=houses,
                        out=str(out), set={"camera.width": 64, "camera.height": 48}, **kwargs)


def test_writes_cow_evals_run_folder_with_the_vector_envs_metrics(robothor_dataset, tmp_path):
    policy = Scripted()
    summary = run(robothor_dataset, tmp_path / "run", policy, report=True)
    folder = tmp_path / "run"
    for name in ("episodes.jsonl", "summary.json", "summary.md", "config.json", "run.json",
                 "report.html"):
        assert (folder / name).is_file(), name
    config = json.loads((folder / "config.json").read_text())
    assert config["explorer"] == "python" and config["camera"]["width"] == 64
    lines = jsonl(folder / "episodes.jsonl")
    assert len(lines) == 12 and summary["episodes"] == 12
    assert policy.starts == 12
    assert all(line["steps"] == len(SCRIPT_STOP) and line["stopped"] for line in lines)
    # The same script through cow.VectorEnv (cow eval's episode keys): the same metrics.
    episodes, houses = robothor_dataset
    env = cow.VectorEnv("robothor-like", num_envs=3, task="objectnav", episodes=episodes,
                        houses=houses, width=64, height=48, episode_order="sequential",
                        policy="none", observations=("pose",))
    env.reset()
    t = np.zeros(3, dtype=np.int64)
    got = {}
    while len(got) < 12:
        _, _, terminated, truncated, info = env.step(
            np.array([SCRIPT_STOP[min(max(k, 0), len(SCRIPT_STOP) - 1)] for k in t]))
        t += 1
        for i in np.flatnonzero(terminated | truncated):
            got.setdefault(int(info["episode_index"][i]), {k: info[k][i] for k in info})
            t[i] = -1  # the next step starts the next episode and ignores its action
    env.close()
    for line in lines:
        mine = got[line["index"]]
        assert mine["episode_id"] == line["episode_id"]
        assert mine["steps"] == line["steps"]
        assert mine["success_cow"] == line["success_cow"]
        for key in ("spl", "soft_spl", "path_length"):
            assert np.float32(mine[key]) == np.float32(line[key]), (line["index"], key)


def test_resume_goes_on_where_the_last_run_stopped(robothor_dataset, tmp_path):
    first = Scripted()
    run(robothor_dataset, tmp_path / "run", first, limit=5)
    assert len(jsonl(tmp_path / "run" / "episodes.jsonl")) == 5
    with pytest.raises(ValueError, match="already holds results: pass --resume"):
        run(robothor_dataset, tmp_path / "run", Scripted())
    second = Scripted()
    summary = run(robothor_dataset, tmp_path / "run", second, resume=True)
    assert second.starts == 7 and summary["episodes"] == 12
    lines = jsonl(tmp_path / "run" / "episodes.jsonl")
    assert sorted(line["index"] for line in lines) == list(range(12))
    # cow eval does not continue a Python policy's results, and another config is refused.
    cli = subprocess.run([str(COW), "eval", "--preset", "robothor-like", "--episodes",
                          robothor_dataset[0], "--houses", robothor_dataset[1], "--set",
                          "camera.width=64", "--set", "camera.height=48", "--out",
                          str(tmp_path / "run"), "--resume", "--no-report"],
                         capture_output=True, text=True)
    assert cli.returncode == 2 and "explorer \"python\" -> \"fbe\"" in cli.stderr, cli.stderr
    with pytest.raises(ValueError, match="max_steps 500 -> 300"):
        run(robothor_dataset, tmp_path / "run", Scripted(), resume=True, max_steps=300)


def test_bad_policies_are_value_errors_and_leave_results_intact(robothor_dataset, tmp_path):
    with pytest.raises(ValueError, match="must return 4 actions .* got a list of shape \\(3,\\)"):
        run(robothor_dataset, tmp_path / "a", lambda obs: [1, 1, 1])
    with pytest.raises(ValueError, match="must return integer actions, got dtype float64"):
        run(robothor_dataset, tmp_path / "b", lambda obs: np.zeros(4))
    with pytest.raises(ValueError, match="slot 0: 7 is no action"):
        run(robothor_dataset, tmp_path / "c", lambda obs: np.full(4, 7))
    kept = []

    def keeps(obs):
        kept.append(obs["rgb"])
        return np.full(4, LEFT)

    with pytest.raises(ValueError, match="kept obs\\['rgb'\\] past its call"):
        run(robothor_dataset, tmp_path / "d", keeps)
    with pytest.raises(ValueError, match="unknown observation 'smell'"):
        run(robothor_dataset, tmp_path / "e", Scripted(), observations=("smell",))

    # A policy that fails midway: the episodes it finished stay, and a resumed run completes.
    class FailsLater(Scripted):
        def __call__(self, obs):
            if self.calls == 80:
                raise RuntimeError("the model crashed")
            return super().__call__(obs)

    with pytest.raises(RuntimeError, match="the model crashed"):
        run(robothor_dataset, tmp_path / "f", FailsLater())
    done = jsonl(tmp_path / "f" / "episodes.jsonl")
    assert 0 < len(done) < 12
    summary = run(robothor_dataset, tmp_path / "f", Scripted(), resume=True)
    assert summary["episodes"] == 12
