"""The learned explorer's network: a backbone, a GRU and linear actor and critic heads.

The engine runs the same network in its tick (systems/policy/learned.hpp) from the file
``export`` writes; both follow the definitions here, which are the reference:

- backbone ``depth-cnn``: the depth image sampled to ``input_size`` x ``input_size``
  (:func:`preprocess_depth`), then three convolutions with ReLU (``conv``: [out, kernel,
  stride] each, no padding), flattened channel-major, a linear layer ``fc`` and ReLU;
- backbone ``clip``: the engine's CLIP image features (``clip_dim``), a linear layer ``fc`` and
  ReLU (the ViT itself stays frozen, so nothing of it is exported);
- the features joined with the previous action one-hot (4 values, all 0 at an episode's
  start), a GRU cell (``hidden``; torch's gate order r, z, n) whose state is zeroed at an
  episode's start;
- with ``goals`` (a navigator, EmbCLIP's layout): the episode's goal as a learned embedding
  (``goal_dim``) joined between the features and the one-hot; row 0 stands for any goal not
  in ``goals`` (a held-out category), row i + 1 for ``goals[i]``;
- ``actor``: logits over ``actions`` (the engine's action numbers: an explorer's are
  MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, as an explorer never stops; a navigator's start with
  STOP and train on ``task="objectnav"``); ``critic``: the state's value.
"""

from __future__ import annotations

import copy
from typing import Mapping, Optional

import numpy as np
import torch
from torch import nn

ENV_ACTIONS = 4  # STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT: the previous-action one-hot
EXPLORER_ACTIONS = (1, 2, 3)  # the actor's outputs, as engine actions
NAVIGATOR_ACTIONS = (0, 1, 2, 3)  # a navigator's: STOP ends the episode

DEFAULT_NETWORK = {
    "backbone": "depth-cnn",
    "input_size": 64,
    "depth_max_m": 5.0,
    "conv": [[16, 8, 4], [32, 4, 2], [32, 3, 1]],
    "fc": 128,
    "hidden": 128,
    "clip_dim": 512,
    "actions": list(EXPLORER_ACTIONS),
}
BACKBONES = ("depth-cnn", "clip")
# Keys only a navigator's config holds (absent from an explorer's, whose config stays as it was):
# the goal texts it embeds, the embedding's width, and the chance that a training episode shows
# its goal as unknown (row 0), which teaches the network what to do for a held-out goal.
GOAL_DEFAULTS = {"goals": [], "goal_dim": 32, "goal_dropout": 0.0}


def network_config(overrides: Optional[Mapping] = None) -> dict:
    """DEFAULT_NETWORK with `overrides`, checked: unknown keys and bad values are ValueErrors."""
    config = copy.deepcopy(DEFAULT_NETWORK)
    overrides = dict(overrides or {})
    if "goals" in overrides:
        config.update(copy.deepcopy(GOAL_DEFAULTS))
    for key, value in overrides.items():
        if key not in config and key not in GOAL_DEFAULTS:
            known = ", ".join([*config, *(k for k in GOAL_DEFAULTS if k not in config)])
            raise ValueError(f"network: unknown key '{key}' (known: {known})")
        if key in GOAL_DEFAULTS and key not in config:
            raise ValueError(f"network.{key}: only a network with goals has it")
        config[key] = value
    if config["backbone"] not in BACKBONES:
        raise ValueError(f"network.backbone: '{config['backbone']}' is not one of "
                         f"{', '.join(BACKBONES)}")
    for key in ("input_size", "fc", "hidden", "clip_dim"):
        if not isinstance(config[key], int) or config[key] < 1:
            raise ValueError(f"network.{key}: expected a positive integer, got {config[key]!r}")
    if not float(config["depth_max_m"]) > 0:
        raise ValueError("network.depth_max_m: expected a positive number of metres")
    if list(config["actions"]) not in (list(EXPLORER_ACTIONS), list(NAVIGATOR_ACTIONS)):
        raise ValueError("network.actions: an explorer's actions are [1, 2, 3], a navigator's "
                         f"[0, 1, 2, 3]; got {config['actions']!r}")
    config["actions"] = list(config["actions"])
    if "goals" in config:
        goals = config["goals"]
        if (not isinstance(goals, list) or not all(isinstance(g, str) and g for g in goals)
                or len(set(goals)) != len(goals)):
            raise ValueError(f"network.goals: expected distinct goal texts, got {goals!r}")
        if not isinstance(config["goal_dim"], int) or config["goal_dim"] < 1:
            raise ValueError("network.goal_dim: expected a positive integer, got "
                             f"{config['goal_dim']!r}")
        if not 0.0 <= float(config["goal_dropout"]) < 1.0:
            raise ValueError("network.goal_dropout: expected a probability below 1, got "
                             f"{config['goal_dropout']!r}")
    size = config["input_size"]
    for layer in config["conv"]:
        if len(layer) != 3 or min(layer) < 1:
            raise ValueError(f"network.conv: expected [out, kernel, stride] layers, got {layer}")
        size = (size - layer[1]) // layer[2] + 1
        if size < 1:
            raise ValueError(f"network.conv: input_size {config['input_size']} is too small "
                             "for the convolutions")
    return config


def conv_output_side(config: Mapping) -> int:
    size = config["input_size"]
    for _, kernel, stride in config["conv"]:
        size = (size - kernel) // stride + 1
    return size


def is_navigator(config: Mapping) -> bool:
    """A navigator stops (and trains on ObjectNav); an explorer hands over to CoW's exploit."""
    return config["actions"][0] == 0


def goal_rows(config: Mapping, goal_texts) -> np.ndarray:
    """For each of an env's goal texts, the network's embedding row: i + 1 for goals[i], 0 for
    a goal the network was not trained on."""
    goals = list(config.get("goals", []))
    return np.array([goals.index(t) + 1 if t in goals else 0 for t in goal_texts], dtype=np.int64)


def sample_rows(source: int, target: int) -> np.ndarray:
    """The source row (or column) each of `target` output rows takes: the one holding its
    centre, (2 i + 1) * source // (2 target)."""
    return (2 * np.arange(target) + 1) * source // (2 * target)


def preprocess_depth(depth: np.ndarray, size: int, max_m: float) -> np.ndarray:
    """depth [B, H, W] metres (0: nothing hit) -> [B, 1, size, size] float32 in (0, 1]: sampled
    at the output pixels' centres, no hit or beyond max_m read as max_m, divided by max_m."""
    depth = np.asarray(depth, dtype=np.float32)
    rows = sample_rows(depth.shape[1], size)
    cols = sample_rows(depth.shape[2], size)
    sampled = depth[:, rows][:, :, cols]
    limit = np.float32(max_m)
    sampled = np.where((sampled > 0) & (sampled <= limit), sampled, limit)
    return (sampled / limit).astype(np.float32)[:, None]


class ExplorerNetwork(nn.Module):
    def __init__(self, config: Optional[Mapping] = None):
        super().__init__()
        self.config = network_config(config)
        c = self.config
        if c["backbone"] == "depth-cnn":
            channels = 1
            for i, (out, kernel, stride) in enumerate(c["conv"]):
                self.add_module(f"conv{i + 1}", nn.Conv2d(channels, out, kernel, stride))
                channels = out
            features = channels * conv_output_side(c) ** 2
        else:
            features = c["clip_dim"]
        self.fc = nn.Linear(features, c["fc"])
        self.goal_width = c["goal_dim"] if c.get("goals") else 0
        self.gru = nn.GRU(c["fc"] + self.goal_width + ENV_ACTIONS, c["hidden"])
        self.actor = nn.Linear(c["hidden"], len(c["actions"]))
        self.critic = nn.Linear(c["hidden"], 1)
        if self.goal_width:  # registered last: an explorer's initial weights stay as they were
            self.goal_embedding = nn.Embedding(len(c["goals"]) + 1, self.goal_width)
        # Orthogonal initialization as in common PPO practice (ReLU layers sqrt(2)); the actor's
        # small gain starts the policy near uniform.
        gains = {"actor": 0.01, "critic": 1.0, "gru": 1.0}
        for name, p in self.named_parameters():
            if "bias" in name:
                nn.init.zeros_(p)
            else:
                nn.init.orthogonal_(p, gain=gains.get(name.split(".")[0], np.sqrt(2)))

    def convolutions(self):
        return [getattr(self, f"conv{i + 1}") for i in range(len(self.config["conv"]))]

    def encode(self, observation: torch.Tensor) -> torch.Tensor:
        """[N, 1, S, S] preprocessed depth or [N, clip_dim] features -> [N, fc]."""
        x = observation
        if self.config["backbone"] == "depth-cnn":
            for conv in self.convolutions():
                x = torch.relu(conv(x))
            x = x.flatten(1)
        return torch.relu(self.fc(x))

    def recur(self, features, previous_action, episode_start, hidden, goal=None):
        """features [T, N, fc], previous_action [T, N], episode_start [T, N], hidden [N, H],
        goal [T, N] embedding rows (a network with goals) -> (logits [T, N, A], values [T, N],
        hidden): the GRU over T steps, its state zeroed wherever an episode starts. It runs in
        one call over each stretch with no start in it (the common case: all envs start
        together), step by step only across starts."""
        start = episode_start.bool()
        one_hot = torch.zeros(*features.shape[:2], ENV_ACTIONS, dtype=features.dtype)
        valid = (previous_action >= 0) & ~start
        one_hot[valid] = nn.functional.one_hot(previous_action[valid].long(),
                                               ENV_ACTIONS).to(features.dtype)
        parts = [features]
        if self.goal_width:
            if goal is None:
                raise ValueError("a network with goals needs the episodes' goals")
            parts.append(self.goal_embedding(goal.long()))
        x = torch.cat([*parts, one_hot], dim=2)
        bounds = [0] + [t for t in range(1, x.shape[0]) if start[t].any()] + [x.shape[0]]
        outputs = []
        h = hidden[None]
        for begin, end in zip(bounds[:-1], bounds[1:]):
            h = h * (~start[begin]).to(h.dtype)[None, :, None]
            out, h = self.gru(x[begin:end], h)
            outputs.append(out)
        out = torch.cat(outputs)
        return self.actor(out), self.critic(out).squeeze(2), h[0]

    def step(self, observation: torch.Tensor, previous_action: torch.Tensor,
             episode_start: torch.Tensor, hidden: torch.Tensor, goal=None):
        """One tick for N slots: previous_action [N] int (-1: none), episode_start [N] bool,
        hidden [N, hidden], goal [N] embedding rows -> (logits [N, actions], value [N], new
        hidden)."""
        features = self.encode(observation)[None]
        logits, value, hidden = self.recur(features, previous_action[None], episode_start[None],
                                           hidden, None if goal is None else goal[None])
        return logits[0], value[0], hidden

    def unroll(self, observations, previous_actions, episode_starts, hidden, goals=None):
        """T steps of N envs: observations [T, N, ...] through the encoder at once, then the
        GRU -> (logits [T, N, A], values [T, N], hidden)."""
        t, n = previous_actions.shape
        features = self.encode(observations.reshape(t * n, *observations.shape[2:]))
        return self.recur(features.reshape(t, n, -1), previous_actions, episode_starts, hidden,
                          goals)

    def engine_state_dict(self) -> dict:
        """The weights under the engine's names (the GRU's as torch.nn.GRUCell names them)."""
        return {name.replace("_l0", ""): p for name, p in self.state_dict().items()}

    def load_engine_state_dict(self, tensors) -> None:
        names = {name.replace("_l0", ""): name for name in self.state_dict()}
        missing = sorted(set(names) - set(tensors))
        if missing:
            raise ValueError(f"missing tensors: {', '.join(missing)}")
        self.load_state_dict({names[k]: v for k, v in tensors.items() if k in names})
