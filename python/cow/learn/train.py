"""PPO training of an explorer inside the engine's loop (DD-PPO when run by torchrun or srun).

Each update resets the vector env with a seed derived from (train.seed, rank, update), collects
``ppo.rollout_steps`` steps of every env with the current policy (GRU state carried through the
rollout and zeroed at episode starts), then runs ``ppo.epochs`` passes of ``ppo.minibatches``
recurrent minibatches (whole env sequences). With several processes (``torchrun
--nproc_per_node N``, or ``srun`` under Slurm) every rank steps its own envs and the gradients
are averaged across ranks (gloo) before each optimizer step, so all ranks hold the same weights.

Because an update starts from a reset, its result depends only on the weights, the optimizer
and the sampling generator: a checkpoint of those three resumes a killed run exactly.

Written to the output folder (by rank 0): ``config.json``, ``log.jsonl`` (a line per update:
steps/s, mean reward, episode coverage, losses), ``checkpoint.pt`` every
``train.checkpoint_every`` updates and at the end, ``explorer.safetensors`` (the policy for
``cow eval --explorer learned:FILE``) and ``training.html`` (the curves).
"""

from __future__ import annotations

import copy
import ctypes
import json
import os
import sys
import time
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np
import torch

from cow.learn import curves, export, ppo
from cow.learn.network import (ExplorerNetwork, goal_rows, is_navigator, network_config,
                               preprocess_depth)

DEFAULTS = Path(__file__).with_name("defaults.json")
CHECKPOINT = "checkpoint.pt"
LOG = "log.jsonl"


# Configuration -----------------------------------------------------------------------------
def default_config() -> dict:
    return json.loads(DEFAULTS.read_text())


# Sections whose keys are not the defaults': the network's (checked by network_config) and the
# engine config keys of env.set (checked by the engine).
_FREE_SECTIONS = ("config.network", "config.env.set")


def _merge(base: dict, overrides: Mapping, where: str) -> None:
    for key, value in overrides.items():
        if key not in base and where not in _FREE_SECTIONS:
            raise ValueError(f"{where}: unknown key '{key}' (known: {', '.join(base)})")
        if isinstance(base.get(key), dict):
            if not isinstance(value, Mapping):
                raise ValueError(f"{where}.{key}: expected an object, got {value!r}")
            _merge(base[key], value, f"{where}.{key}")
        else:
            base[key] = value


def load_config(path: Optional[str] = None, overrides: Sequence[str] = ()) -> dict:
    """defaults.json, then the file at `path` (any subset of its keys), then `section.key=value`
    overrides (values parsed as JSON, else taken as strings; ``env.set.KEY=VALUE`` sets an
    engine config key such as camera.hfov_deg)."""
    config = default_config()
    if path:
        try:
            text = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"{path}: {e}") from None
        if not isinstance(text, dict):
            raise ValueError(f"{path}: expected a JSON object")
        _merge(config, text, "config")
    for item in overrides:
        key, sep, raw = item.partition("=")
        section, dot, name = key.partition(".")
        if not sep or not dot or not name:
            raise ValueError(f"--set {item}: expected section.key=value")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        if section == "env" and name.startswith("set."):
            _merge(config, {"env": {"set": {name[4:]: value}}}, "config")
        else:
            _merge(config, {section: {name: value}}, "config")
    network_config(config["network"])
    _check(config)
    return config


def _check(config: dict) -> None:
    p, t, e = config["ppo"], config["train"], config["env"]
    positive = {"ppo.rollout_steps": p["rollout_steps"], "ppo.epochs": p["epochs"],
                "ppo.minibatches": p["minibatches"], "train.updates": t["updates"],
                "train.checkpoint_every": t["checkpoint_every"], "env.num_envs": e["num_envs"],
                "env.camera_size": e["camera_size"], "env.max_steps": e["max_steps"]}
    for key, value in positive.items():
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{key}: expected a positive integer, got {value!r}")
    if p["minibatches"] > e["num_envs"]:
        raise ValueError(f"ppo.minibatches: {p['minibatches']} is more than env.num_envs "
                         f"({e['num_envs']}): a minibatch holds whole env sequences")
    for key in ("gamma", "gae_lambda"):
        if not 0.0 <= p[key] <= 1.0:
            raise ValueError(f"ppo.{key}: expected a number in [0, 1], got {p[key]!r}")
    for key in ("clip", "lr", "adam_eps", "max_grad_norm"):
        if not p[key] > 0:
            raise ValueError(f"ppo.{key}: expected a positive number, got {p[key]!r}")


# Distributed -------------------------------------------------------------------------------
def _distributed_setup() -> tuple:
    """(rank, world size): torchrun's RANK/WORLD_SIZE, else Slurm's SLURM_PROCID/SLURM_NTASKS
    (MASTER_ADDR and MASTER_PORT must then be set, e.g. to the first node), else one process."""
    import torch.distributed as dist

    if "WORLD_SIZE" in os.environ:
        rank, world = int(os.environ["RANK"]), int(os.environ["WORLD_SIZE"])
    elif "SLURM_NTASKS" in os.environ:
        rank, world = int(os.environ["SLURM_PROCID"]), int(os.environ["SLURM_NTASKS"])
    else:
        return 0, 1
    if world > 1 and not dist.is_initialized():
        os.environ.setdefault("MASTER_ADDR", "127.0.0.1")
        os.environ.setdefault("MASTER_PORT", "29500")
        dist.init_process_group("gloo", rank=rank, world_size=world)
    return rank, world


def _all_reduce_sum(values: torch.Tensor, world: int) -> torch.Tensor:
    if world > 1:
        import torch.distributed as dist
        dist.all_reduce(values)
    return values


def keep_freed_memory() -> None:
    """Lets glibc's malloc keep freed blocks for reuse instead of returning them to the system:
    by default every tensor over its mmap threshold (at most 32 MB) is a fresh mapping whose
    pages fault in on first touch, and a learner's minibatches (64 envs x 128 steps of depth is
    67 MB per layer) then spend most of their time there (5.8x slower updates, measured). The
    setting is process-wide; without glibc this does nothing."""
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return
    m_trim_threshold, m_mmap_threshold = -1, -3  # mallopt's parameter numbers (malloc.h)
    libc.mallopt(m_mmap_threshold, 1 << 30)
    libc.mallopt(m_trim_threshold, (1 << 31) - 1)


def _mix(*numbers: int) -> int:
    """A 63-bit seed from integers (splitmix64 steps), the same on every platform."""
    state = 0x9E3779B97F4A7C15
    for n in numbers:
        state = (state ^ (n & 0xFFFFFFFFFFFFFFFF)) & 0xFFFFFFFFFFFFFFFF
        state = (state + 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
        state = z ^ (z >> 31)
    return state >> 1


# Environment -------------------------------------------------------------------------------
def observation_name(network_config: Mapping) -> str:
    return "depth" if network_config["backbone"] == "depth-cnn" else "clip"


def env_observations(network_config: Mapping) -> tuple:
    names = (observation_name(network_config),)
    return names + ("goal",) if network_config.get("goals") else names


def make_env(config: Mapping, rank: int = 0, **extra):
    """The vector env a config trains on: the engine runs no policy (the learner acts); the
    reward keys go to the engine's own reward system. An explorer trains on the count reward
    (task explore), a navigator on ObjectNav's (task objectnav, the engine's reward.objectnav_*
    keys, settable in env.set)."""
    import cow

    e = config["env"]
    overrides = dict(e["set"])
    network = network_config(config["network"])
    task = "objectnav" if is_navigator(network) else "explore"
    overrides.update({f"reward.{k}": v for k, v in config["reward"].items()})
    return cow.VectorEnv(
        preset=e["preset"], split=e["split"], num_envs=e["num_envs"], task=task,
        observations=env_observations(network), width=e["camera_size"],
        height=e["camera_size"], max_steps=e["max_steps"], seed=_mix(config["train"]["seed"], rank),
        threads=e["threads"], houses=e["houses"], episodes=e["episodes"], set=overrides,
        policy="none", **extra)


def prepare(network: ExplorerNetwork, observation: np.ndarray) -> torch.Tensor:
    c = network.config
    if c["backbone"] == "depth-cnn":
        return torch.from_numpy(preprocess_depth(observation, c["input_size"], c["depth_max_m"]))
    return torch.from_numpy(np.array(observation, dtype=np.float32))


def next_step_flags(valid, engine_action, terminated, truncated):
    """(previous action, episode start, valid) for the step after one that took `engine_action`
    in envs where it was `valid`: the step after an episode's end is the autoreset step (not a
    transition), and the observation it returns starts an episode."""
    previous = torch.where(valid, engine_action, torch.full_like(engine_action, -1))
    return previous, ~valid, ~(terminated | truncated)


def sample_actions(logits: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    return torch.multinomial(torch.softmax(logits, dim=1), 1, generator=generator)[:, 0]


# Training ----------------------------------------------------------------------------------
class Trainer:
    def __init__(self, config: Mapping, out: Optional[str] = None, resume: bool = False,
                 log=print):
        self.config = copy.deepcopy(dict(config))
        self.rank, self.world = _distributed_setup()
        self.out = Path(out) if out else None
        self.log = log if self.rank == 0 else (lambda *a, **k: None)
        t = self.config["train"]
        keep_freed_memory()
        if t["torch_threads"]:
            torch.set_num_threads(int(t["torch_threads"]))
        torch.manual_seed(t["seed"])  # the same initial weights on every rank
        self.network = ExplorerNetwork(self.config["network"])
        self.config["network"] = self.network.config
        p = self.config["ppo"]
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=p["lr"], eps=p["adam_eps"])
        self.generator = torch.Generator().manual_seed(_mix(t["seed"], self.rank, 1))
        self.update = 0
        self.env_steps = 0
        if self.out is not None and self.rank == 0:
            self.out.mkdir(parents=True, exist_ok=True)
        if resume:
            self._resume()
        elif self.out is not None and self.rank == 0:
            (self.out / LOG).write_text("")
        if self.out is not None and self.rank == 0:  # a resumed run's train.updates may differ
            (self.out / "config.json").write_text(json.dumps(self.config, indent=2) + "\n")
        self.env = make_env(self.config, self.rank)
        self.goal_rows = torch.from_numpy(goal_rows(self.network.config, self.env.goal_texts))

    # Checkpoints ---------------------------------------------------------------------------
    def state(self) -> dict:
        return {"config": self.config, "update": self.update, "env_steps": self.env_steps,
                "network": self.network.state_dict(), "optimizer": self.optimizer.state_dict(),
                "world": self.world}

    def save_checkpoint(self) -> None:
        """Called by every rank: each rank's sampling generator goes into rank 0's file."""
        if self.out is None:
            return
        generators = [self.generator.get_state()]
        if self.world > 1:
            import torch.distributed as dist
            generators = [None] * self.world
            dist.all_gather_object(generators, self.generator.get_state())
        if self.rank != 0:
            return
        state = self.state()
        state["rank_generators"] = generators
        partial = self.out / (CHECKPOINT + ".partial")
        torch.save(state, partial)
        os.replace(partial, self.out / CHECKPOINT)

    def _resume(self) -> None:
        path = self.out / CHECKPOINT if self.out else None
        if path is None or not path.exists():
            raise ValueError(f"{path}: no checkpoint to resume from")
        state = torch.load(path)
        if state["world"] != self.world:
            raise ValueError(f"{path}: written by {state['world']} processes, resumed by "
                             f"{self.world}")
        saved = dict(state["config"])
        saved["network"] = network_config(saved["network"])
        saved["train"] = dict(saved["train"], updates=self.config["train"]["updates"])
        if saved != self.config:
            raise ValueError(f"{path}: the checkpoint's config differs from this run's "
                             "(only train.updates may change on --resume)")
        self.network.load_state_dict(state["network"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.generator.set_state(state["rank_generators"][self.rank])
        self.update, self.env_steps = state["update"], state["env_steps"]
        if self.rank == 0:  # the log keeps what the checkpoint covers
            log = self.out / LOG
            lines = log.read_text().splitlines() if log.exists() else []
            kept = [l for l in lines if l.strip() and json.loads(l)["update"] <= self.update]
            log.write_text("".join(l + "\n" for l in kept))
        self.log(f"resumed from {path} at update {self.update} ({self.env_steps} env steps)")

    # Rollout -------------------------------------------------------------------------------
    def collect(self) -> dict:
        """One rollout from a reset; returns its tensors and statistics."""
        p, n = self.config["ppo"], self.env.num_envs
        steps = p["rollout_steps"]
        name = observation_name(self.network.config)
        obs = self.env.reset(seed=_mix(self.config["train"]["seed"], self.rank, self.update,
                                       2))[0]
        first = prepare(self.network, obs[name])
        # Each step's tensors go into lists stacked at the end: an indexed write into a
        # preallocated tensor costs more than the policy's forward pass at small batches.
        keys = ("observations", "previous", "starts", "valid", "actions", "log_probs", "values",
                "rewards", "terminated", "truncated", "goals")
        has_goals = bool(self.network.goal_width)
        dropout = float(self.network.config.get("goal_dropout", 0.0))
        hidden_goal = torch.zeros(n, dtype=torch.bool)  # this episode shows its goal as unknown

        def goal_input(obs, unknown):
            """The envs' goals as embedding rows, row 0 where `unknown`; None without goals."""
            if not has_goals:
                return None
            rows = self.goal_rows[torch.from_numpy(np.array(obs["goal"], np.int64))]
            return torch.where(unknown, torch.zeros_like(rows), rows)
        steps_of = {k: [] for k in keys}
        previous = torch.full((n,), -1, dtype=torch.int64)
        start = torch.ones(n, dtype=torch.bool)
        valid = torch.ones(n, dtype=torch.bool)
        hidden = torch.zeros(n, self.network.config["hidden"])
        ended = {"episodes": 0, "return": 0.0, "cells": 0.0, "success": 0.0, "spl": 0.0}
        env_seconds = 0.0
        x = first
        actions_table = torch.tensor(self.network.config["actions"], dtype=torch.int64)
        with torch.no_grad():
            for _ in range(steps):
                if has_goals and dropout > 0:
                    drawn = torch.rand(n, generator=self.generator) < dropout
                    hidden_goal = torch.where(start, drawn, hidden_goal)
                goal = goal_input(obs, hidden_goal)
                logits, value, hidden = self.network.step(x, previous, start, hidden, goal)
                action = sample_actions(logits, self.generator)
                log_prob = torch.log_softmax(logits, 1).gather(1, action[:, None])[:, 0]
                engine_action = actions_table[action]
                began = time.perf_counter()
                obs, reward, terminated, truncated, info = self.env.step(
                    engine_action.numpy().astype(np.int32))
                env_seconds += time.perf_counter() - began
                terminated = torch.from_numpy(np.array(terminated, dtype=bool))
                truncated = torch.from_numpy(np.array(truncated, dtype=bool))
                for key, v in zip(keys, (x, previous, start, valid, action, log_prob, value,
                                         torch.from_numpy(np.array(reward, dtype=np.float32)),
                                         terminated, truncated, goal)):
                    steps_of[key].append(v)
                for i in np.flatnonzero(info.get("_episode_return", [])):
                    ended["episodes"] += 1
                    ended["return"] += float(info["episode_return"][i])
                    ended["cells"] += float(info["visited_cells"][i])
                    ended["success"] += float(info["success"][i])
                    ended["spl"] += float(info["spl"][i])
                previous, start, valid = next_step_flags(valid, engine_action, terminated,
                                                         truncated)
                x = prepare(self.network, obs[name])
            if not has_goals:
                del steps_of["goals"]
            r = {k: torch.stack(v) for k, v in steps_of.items()}
            # An episode starting here has not drawn its dropout yet: its goal shows.
            r["next_value"] = self.network.step(x, previous, start, hidden,
                                                goal_input(obs, hidden_goal & ~start))[1]
        r["env_seconds"] = env_seconds
        r["ended"] = ended
        return r

    # Learning ------------------------------------------------------------------------------
    def learn(self, r: dict) -> dict:
        p = self.config["ppo"]
        advantages, returns = ppo.gae(r["rewards"], r["values"], r["next_value"],
                                      r["terminated"], r["truncated"], r["valid"], p["gamma"],
                                      p["gae_lambda"])
        advantages = ppo.normalize_advantages(advantages, r["valid"])
        n = r["actions"].shape[1]
        sums = torch.zeros(6, dtype=torch.float64)
        batches = 0
        for _ in range(p["epochs"]):
            order = torch.randperm(n, generator=self.generator)
            for envs in torch.tensor_split(order, p["minibatches"]):
                logits, values, _ = self.network.unroll(
                    r["observations"][:, envs], r["previous"][:, envs], r["starts"][:, envs],
                    torch.zeros(len(envs), self.network.config["hidden"]),
                    r["goals"][:, envs] if "goals" in r else None)
                terms = ppo.ppo_loss(logits, r["actions"][:, envs], r["log_probs"][:, envs],
                                     advantages[:, envs], returns[:, envs], values,
                                     r["valid"][:, envs], p["clip"], p["value_loss_coef"],
                                     p["entropy_coef"])
                self.optimizer.zero_grad()
                terms.total.backward()
                self._average_gradients()
                torch.nn.utils.clip_grad_norm_(self.network.parameters(), p["max_grad_norm"])
                self.optimizer.step()
                sums += torch.tensor([float(terms.total), float(terms.policy), float(terms.value),
                                      float(terms.entropy), float(terms.approx_kl),
                                      float(terms.clip_fraction)], dtype=torch.float64)
                batches += 1
        names = ("loss", "policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction")
        return {k: float(v) / batches for k, v in zip(names, sums)}

    def _average_gradients(self) -> None:
        if self.world == 1:
            return
        import torch.distributed as dist
        for p in self.network.parameters():
            if p.grad is not None:
                dist.all_reduce(p.grad)
                p.grad /= self.world

    def _check_ranks_agree(self) -> None:
        """All ranks must hold the same weights after an update (the averaged gradients, the
        same optimizer); a difference means a rank stepped differently, so training stops."""
        if self.world == 1:
            return
        import torch.distributed as dist
        checksum = torch.tensor([sum(float(p.double().sum()) for p in self.network.parameters())],
                                dtype=torch.float64)
        low, high = checksum.clone(), checksum.clone()
        dist.all_reduce(low, op=dist.ReduceOp.MIN)
        dist.all_reduce(high, op=dist.ReduceOp.MAX)
        if float(low) != float(high):
            raise RuntimeError(f"update {self.update}: the ranks' weights differ "
                               f"(checksums {float(low)!r} .. {float(high)!r})")

    # The loop ------------------------------------------------------------------------------
    def run(self) -> list:
        """Trains until train.updates; returns the log lines of the updates it ran."""
        t = self.config["train"]
        lines = []
        while self.update < t["updates"]:
            began = time.perf_counter()
            rollout = self.collect()
            collected = time.perf_counter()
            losses = self.learn(rollout)
            finished = time.perf_counter()
            self.update += 1
            valid = rollout["valid"]
            ended = rollout["ended"]
            local = torch.tensor([float(valid.sum()), float(rollout["rewards"][valid].sum()),
                                  ended["episodes"], ended["return"], ended["cells"],
                                  valid.numel(), ended["success"], ended["spl"]],
                                 dtype=torch.float64)
            total = _all_reduce_sum(local, self.world)
            self._check_ranks_agree()
            steps = int(total[5])
            self.env_steps += steps
            episodes = max(float(total[2]), 1.0)
            cell_area = self.config["reward"]["explore_cell_m"] ** 2
            line = {"update": self.update, "env_steps": self.env_steps,
                    "steps_per_s": steps / (finished - began),
                    "env_steps_per_s": steps / max(rollout["env_seconds"], 1e-9),
                    "collect_s": collected - began, "learn_s": finished - collected,
                    "mean_reward": float(total[1] / max(float(total[0]), 1.0)),
                    "episodes": int(total[2]), "episode_return": float(total[3]) / episodes,
                    "coverage_cells": float(total[4]) / episodes,
                    "coverage_m2": float(total[4]) / episodes * cell_area, **losses}
            navigator = is_navigator(self.network.config)
            if navigator:  # the headline success and SPL of the episodes that ended
                line["success"] = float(total[6]) / episodes
                line["spl"] = float(total[7]) / episodes
            lines.append(line)
            self.log(f"update {self.update}/{t['updates']}  steps {self.env_steps}  "
                     f"{line['steps_per_s']:.0f} steps/s (env {line['env_steps_per_s']:.0f})  "
                     f"reward {line['mean_reward']:+.4f}  coverage {line['coverage_m2']:.2f} m2  "
                     + (f"success {line['success']:.3f}  " if navigator else "")
                     + f"entropy {line['entropy']:.3f}")
            if self.out is not None and self.rank == 0:
                with open(self.out / LOG, "a") as f:
                    f.write(json.dumps(line, sort_keys=True) + "\n")
            if self.update % t["checkpoint_every"] == 0 or self.update == t["updates"]:
                self.save_checkpoint()
        if self.out is not None and self.rank == 0:
            self.export(self.out / "explorer.safetensors")
            curves.write_page(self.out / LOG, self.out / "training.html", self.config)
        return lines

    def export(self, path) -> None:
        export_state(self.state(), self.network, path)

    def close(self) -> None:
        """Lets the env go; with several ranks, waits for all (rank 0 writes the files last) and
        ends the process group, whose threads must not outlive the interpreter."""
        self.env.close()
        if self.world > 1:
            import torch.distributed as dist
            dist.barrier()
            dist.destroy_process_group()


def export_state(state: Mapping, network: ExplorerNetwork, path) -> None:
    """The policy for the engine, with how it was trained in the file's metadata."""
    export.export_network(network, path, {
        "training": json.dumps({"updates": state["update"], "env_steps": state["env_steps"],
                                "processes": state["world"], "config": state["config"]},
                               sort_keys=True)})


def export_checkpoint(checkpoint, path) -> None:
    try:
        state = torch.load(checkpoint)
    except (OSError, RuntimeError, EOFError) as e:
        raise ValueError(f"{checkpoint}: not a readable checkpoint ({e})") from None
    network = ExplorerNetwork(state["config"]["network"])
    network.load_state_dict(state["network"])
    export_state(state, network, path)


def explorer_coverage(network: ExplorerNetwork, env, episodes: int, seed: int = 0) -> float:
    """Mean cells visited per episode (the engine's explore count) over the first `episodes`
    episodes that end, the policy sampling with a generator seeded by `seed`; `network=None`
    takes uniformly random explorer actions (the random baseline)."""
    generator = torch.Generator().manual_seed(seed)
    n = env.num_envs
    name = env.observation_names[0]
    observation = env.reset(seed=seed)[0][name]
    previous = torch.full((n,), -1, dtype=torch.int64)
    start = torch.ones(n, dtype=torch.bool)
    valid = torch.ones(n, dtype=torch.bool)
    hidden = torch.zeros(n, network.config["hidden"]) if network is not None else None
    cells = []
    with torch.no_grad():
        while len(cells) < episodes:
            if network is None:
                action = torch.randint(0, 3, (n,), generator=generator)
            else:
                logits, _, hidden = network.step(prepare(network, observation), previous, start,
                                                 hidden)
                action = sample_actions(logits, generator)
            engine_action = action + 1
            obs, _, terminated, truncated, info = env.step(engine_action.numpy().astype(np.int32))
            cells += [float(info["visited_cells"][i])
                      for i in np.flatnonzero(info.get("_visited_cells", []))]
            previous, start, valid = next_step_flags(
                valid, engine_action, torch.from_numpy(np.array(terminated, dtype=bool)),
                torch.from_numpy(np.array(truncated, dtype=bool)))
            observation = obs[name]
    return float(np.mean(cells[:episodes]))


def main(argv: Optional[Sequence[str]] = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python3 -m cow.learn train",
                                     description="Train an explorer with PPO in the engine.")
    parser.add_argument("--config", help="a JSON file of settings over defaults.json")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override one setting (repeatable), e.g. --set ppo.lr=1e-4")
    parser.add_argument("--out", required=True, help="the output folder")
    parser.add_argument("--resume", action="store_true",
                        help="continue from OUT/checkpoint.pt (same config; train.updates may "
                             "grow)")
    args = parser.parse_args(argv)
    try:
        config = load_config(args.config, args.set)
        trainer = Trainer(config, args.out, resume=args.resume)
        trainer.run()
        trainer.close()
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0
