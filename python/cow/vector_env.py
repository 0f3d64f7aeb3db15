"""The batched environment: cow.VectorEnv over the engine's world (run/vector_env.hpp)."""

from __future__ import annotations

import json
from collections import namedtuple
from typing import Any, Iterable, Mapping, Optional

import numpy as np

from cow import _core

# The discrete actions, as habitat-lab numbers them.
ACTIONS = ("STOP", "MOVE_FORWARD", "TURN_LEFT", "TURN_RIGHT")

# A space described without gymnasium: shape, numpy dtype and bounds (inclusive).
Space = namedtuple("Space", ["shape", "dtype", "low", "high"])

OBSERVATIONS = ("rgb", "depth", "pose", "goal", "map", "expert_action", "clip")
DEFAULT_OBSERVATIONS = ("rgb", "depth", "pose", "goal")

# The integer fields of an ended episode's info; every other number is metres or a ratio.
COUNT_FIELDS = ("steps", "episode_index", "visited_cells", "retargets", "goal_frontiers",
                "map_resets")

def _override_text(value: Any) -> str:
    """A value as `cow eval --set` reads it: true/false, comma-separated lists."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return ",".join(str(v) for v in value)
    return str(value)


class VectorEnv:
    """``num_envs`` ObjectNav environments stepped together by the engine.

    Arguments are everything ``cow eval`` configures: ``preset`` and the config keys of
    ``--set`` (``set={"camera.hfov_deg": 79, "actuation_noise": "robothor"}``, the same keys and
    messages); ``width``, ``height``, ``max_steps``, ``seed`` and ``threads`` are shorthands for
    ``camera.width``, ``camera.height``, ``max_steps``, ``seed`` and ``threads``. Episodes come
    from the preset's built-in episodes of ``split`` (generated into the cache on first use, as
    ``cow eval`` does) or from a habitat-format ``episodes`` file with its ``houses`` folder.
    ``episode_order="sample"`` draws env i's k-th episode from a stream keyed by (seed, i, k), so
    env i sees the same episodes whatever ``num_envs`` is; ``"sequential"`` hands out the
    dataset in order, each episode keyed as ``cow eval`` keys it (the same results).

    ``task``: ``"explore"`` (CoW's count reward: +reward.explore_new_cell for each 0.125 m cell
    entered for the first time in the episode, reward.explore_step per step) or ``"objectnav"``
    (habitat-lab's shaping: reward.objectnav_success at a successful end, plus the decrease of the
    geodesic distance to the goal, plus reward.objectnav_step per step). An episode ends by STOP
    (``terminated``) or at ``max_steps`` (``truncated``).

    Autoreset is Gymnasium's "next-step" mode (Gymnasium >= 1.0's default): the step an episode
    ends at returns its last observation and its metrics in ``info``; at the env's next step its
    action is ignored, its next episode starts, and the step returns that episode's first
    observation with reward 0, not terminated, not truncated.

    Observations (``observations=``, any of rgb, depth, pose, goal, map, expert_action) are numpy
    views of the engine's buffers, read-only and never copied: ``rgb [B,H,W,3] uint8``, ``depth
    [B,H,W] float32`` (metres, 0 where nothing is hit), ``pose [B,3] float32`` (the agent's
    estimated x, z, yaw), ``goal [B] int32`` (an index into ``goal_texts``), ``map [B,C,C]
    uint8`` (the agent's top-down map: 0 unknown, 1 free, 2 occupied; row = +z, column = +x,
    ``map_cell_m`` cells), ``expert_action [B] int32`` (the engine's frontier-exploration policy's
    next action, with ``policy="fbe"``), ``clip [B,D] float32`` (CLIP's L2-normalized image
    features of the frame from the engine's batched ViT: the CLIP localizer's model, or with the
    oracle ``set={"localizer.weights": FILE}``, the cache's default model when left out). Reward, terminated and truncated are views too. **A view
    is valid until the next step, reset or send**: the engine rewrites it in place; pass
    ``copy=True`` to get copies. A view kept after ``close()`` keeps the engine's buffers alive
    (never freed memory), but is no longer updated. Without ``rgb`` (and ``clip``) among the
    observations the engine renders no colour: depth and instance only, the same depth, a fifth
    less render time.

    ``step`` releases the GIL and runs the tick on the engine's threads; ``send(actions)`` starts
    a step on the env's own thread and returns at once, ``recv()`` waits for it and returns what
    ``step`` would have (EnvPool's async mode): a learner's forward pass can overlap the tick.

    Bad input (an action array of another shape or a non-integer dtype, an action out of 0..3,
    an unknown config key) raises ``ValueError`` (``cow.Error``) naming what was expected.
    """

    def __init__(self, preset: str = "habitat-like", split: str = "val", num_envs: int = 16,
                 task: str = "explore", observations: Iterable[str] = DEFAULT_OBSERVATIONS,
                 width: Optional[int] = None, height: Optional[int] = None,
                 max_steps: Optional[int] = None, seed: int = 0, threads: int = 0,
                 houses: Optional[str] = None, episodes: Optional[str] = None,
                 set: Optional[Mapping[str, Any]] = None, episode_order: str = "sample",
                 policy: str = "fbe", copy: bool = False, furniture_dir: Optional[str] = None):
        if isinstance(observations, str):
            observations = (observations,)
        self.observation_names = tuple(observations)
        for name in self.observation_names:
            if name not in OBSERVATIONS:
                raise ValueError(f"observations: unknown observation '{name}' "
                                 f"(known: {', '.join(OBSERVATIONS)})")
        if policy != "fbe" and "expert_action" in self.observation_names:
            raise ValueError("observations: expert_action needs policy='fbe'")
        overrides = [f"seed={int(seed)}", f"threads={int(threads)}"]
        for key, value in (("camera.width", width), ("camera.height", height),
                           ("max_steps", max_steps)):
            if value is not None:
                overrides.append(f"{key}={int(value)}")
        for key, value in (set or {}).items():
            overrides.append(f"{key}={_override_text(value)}")
        self._core = _core.VectorEnvCore(
            preset, split, int(num_envs), task, str(episodes or ""), str(houses or ""), overrides,
            episode_order, policy, str(furniture_dir or ""), "clip" in self.observation_names,
            "rgb" in self.observation_names)
        self.num_envs = self._core.num_envs
        self.task = task
        self.copy = copy
        self.config = json.loads(self._core.config_json)
        self.goal_texts = list(self._core.goal_texts)
        self.map_cell_m = self._core.map_cell_m
        self._obs = {name: self._core.buffer(name) for name in self.observation_names}
        self._reward = self._core.buffer("reward")
        self._terminated = self._core.buffer("terminated")
        self._truncated = self._core.buffer("truncated")
        self.observation_spaces = self._describe_observations()
        self.action_space = Space((self.num_envs,), np.dtype(np.int32), 0, len(ACTIONS) - 1)
        self._to_gymnasium()

    # Spaces ------------------------------------------------------------------------------
    def _describe_observations(self) -> dict:
        def box(name, low, high):
            a = self._obs[name]
            return Space(tuple(a.shape), a.dtype, low, high)
        bounds = {"rgb": (0, 255), "depth": (0.0, np.inf), "pose": (-np.inf, np.inf),
                  "goal": (0, len(self.goal_texts) - 1), "map": (0, 2),
                  "expert_action": (0, len(ACTIONS) - 1), "clip": (-1.0, 1.0)}
        return {name: box(name, *bounds[name]) for name in self.observation_names}

    def _to_gymnasium(self) -> None:
        """Real gymnasium spaces when gymnasium is importable (it is not a dependency)."""
        try:
            from gymnasium import spaces
        except ImportError:
            return
        self.observation_space = spaces.Dict({
            name: spaces.Box(low=s.low, high=s.high, shape=s.shape, dtype=s.dtype)
            for name, s in self.observation_spaces.items()})
        self.action_space = spaces.MultiDiscrete(np.full(self.num_envs, len(ACTIONS)))

    # Stepping ----------------------------------------------------------------------------
    def _observations(self) -> dict:
        if self.copy:
            return {name: a.copy() for name, a in self._obs.items()}
        return dict(self._obs)

    def _actions(self, actions) -> np.ndarray:
        a = np.asarray(actions)
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions: expected shape ({self.num_envs},) (one per env), "
                             f"got {a.shape}")
        if a.dtype.kind not in "iu":
            raise ValueError(f"actions: expected an integer array, got dtype {a.dtype}")
        if a.size and (a.min() < 0 or a.max() >= len(ACTIONS)):
            bad = int(np.flatnonzero((a < 0) | (a >= len(ACTIONS)))[0])
            names = ", ".join(f"{i} {name}" for i, name in enumerate(ACTIONS))
            raise ValueError(f"actions: env {bad}: {a[bad]} is no action ({names})")
        return np.ascontiguousarray(a, dtype=np.int32)

    def _info(self) -> dict:
        """The metrics of the episodes that ended at this step: the fields of their
        episodes.jsonl lines (``cow eval``'s) plus success (the headline definition),
        episode_index, visited_cells and episode_return, each an array over the envs with its
        ``_key`` mask (Gymnasium's vector convention). A distance with no path is inf."""
        ended = np.flatnonzero(self._terminated | self._truncated)
        if ended.size == 0:
            return {}
        records = {int(i): self._core.ended(int(i)) for i in ended}
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[ended] = True
        info: dict = {}
        for key in records[int(ended[0])]:
            seen = [record[key] for record in records.values()]
            if all(isinstance(v, str) for v in seen):
                values = np.full(self.num_envs, None, dtype=object)
            elif all(isinstance(v, bool) for v in seen):
                values = np.zeros(self.num_envs, dtype=bool)
            elif key in COUNT_FIELDS:
                values = np.zeros(self.num_envs, dtype=np.int64)
            else:  # metres and ratios (the line writes 0.0 as 0), None for no path
                values = np.zeros(self.num_envs, dtype=np.float64)
            for i, record in records.items():
                value = record[key]
                values[i] = np.inf if value is None else value
            info[key] = values
            info["_" + key] = mask.copy()
        return info

    def _result(self):
        reward, terminated, truncated = self._reward, self._terminated, self._truncated
        if self.copy:
            reward, terminated, truncated = reward.copy(), terminated.copy(), truncated.copy()
        return self._observations(), reward, terminated, truncated, self._info()

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        """Starts new episodes in every env; ``seed`` replaces the run seed. -> (obs, info)"""
        del options
        self._core.reset(None if seed is None else int(seed))
        return self._observations(), {}

    def step(self, actions):
        """actions [num_envs] ints -> (obs, reward, terminated, truncated, info)."""
        self._core.step(self._actions(actions))
        return self._result()

    def send(self, actions) -> None:
        """Starts a step and returns at once (the views must not be read until recv)."""
        self._core.send(self._actions(actions))

    def recv(self):
        """Waits for the step send() started -> (obs, reward, terminated, truncated, info)."""
        self._core.recv()
        return self._result()

    def current_episode(self, env: int):
        """(dataset index, episode_id) of the episode env runs now."""
        return self._core.current_episode(int(env))

    def profile(self, reset: bool = False) -> str:
        """The engine's per-system breakdown of the steps so far (a table: calls, wall ms,
        items/s, share of the tick); ``reset`` starts the next one afresh."""
        return self._core.profile(bool(reset))

    def buffer_address(self, name: str) -> int:
        """The engine buffer's address, for checking that a view is not a copy."""
        return self._core.buffer_address(name)

    @property
    def closed(self) -> bool:
        return self._core.closed

    def close(self) -> None:
        """Waits for a step in flight and lets the engine go (views keep its buffers alive)."""
        self._core.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        core = getattr(self, "_core", None)
        if core is not None and not core.closed:
            core.close()
