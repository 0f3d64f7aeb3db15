"""cow.evaluate: a Python policy measured exactly as ``cow eval`` measures a navigator."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Optional

from cow import _core
from cow.vector_env import _override_text

EVALUATE_OBSERVATIONS = ("rgb", "depth", "pose", "goal", "map")


def evaluate(policy_fn: Callable[[dict], Any], preset: str = "habitat-like",
             episodes: Optional[str] = None, houses: Optional[str] = None,
             out: str = "runs/eval", observations: Iterable[str] = ("rgb", "depth", "pose",
                                                                     "goal"),
             localizer: str = "oracle", batch: int = 64, threads: int = 0, max_steps: int = 500,
             limit: Optional[int] = None, resume: bool = False, report: bool = True,
             video: int = 0, video_ids: Optional[Iterable[str]] = None,
             set: Optional[Mapping[str, Any]] = None,
             furniture_dir: Optional[str] = None) -> dict:
    """Runs ``policy_fn`` in the explorer's place on an ObjectNav dataset and writes the run
    folder ``out`` as ``cow eval`` does: episodes.jsonl (a line per finished episode, flushed at
    once), summary.json, summary.md, config.json (explorer "python"), run.json, report.html and
    videos, with the same metrics and the same ``resume`` rules. Returns summary.json's content.

    ``policy_fn(obs)`` is called once per tick with the whole batch and returns an integer array
    of ``batch`` actions (0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT); a slot's action is
    executed only where ``obs["active"]`` is true. ``obs`` holds the requested observations (rgb,
    depth, pose, goal, map, as cow.VectorEnv describes them) and ``active`` and
    ``episode_start`` (true on the first call of a slot's episode: reset recurrent state there),
    all ``[batch, ...]`` numpy views of the engine's buffers, valid during the call only: keeping
    one past the call raises ValueError (keep a copy). Bad actions, options or files raise
    ValueError naming what is wrong; an exception from ``policy_fn`` ends the run with the
    episodes already written intact, so ``resume=True`` goes on from them.
    """
    observations = tuple([observations] if isinstance(observations, str) else observations)
    for name in observations:
        if name not in EVALUATE_OBSERVATIONS:
            raise ValueError(f"observations: unknown observation '{name}' "
                             f"(known: {', '.join(EVALUATE_OBSERVATIONS)})")
    overrides = [f"{key}={_override_text(value)}" for key, value in (set or {}).items()]
    _core.evaluate(policy_fn, list(observations), preset, str(episodes or ""),
                   str(houses or ""), str(out), localizer, int(batch), int(threads),
                   int(max_steps), -1 if limit is None else int(limit), bool(resume),
                   bool(report), int(video), ",".join(video_ids or ()), overrides,
                   str(furniture_dir or ""))
    return json.loads((Path(out) / "summary.json").read_text())
