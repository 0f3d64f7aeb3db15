"""Fixtures of the Python tests: the built module on sys.path, the `cow` command, and small
datasets made with it (generated once per build into <build>/test-python-data, under a lock so
that parallel test files share them)."""

import fcntl
import gzip
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BUILD = Path(os.environ.get("COW_BUILD_DIR", Path(__file__).resolve().parents[2] / "build"))
sys.path.insert(0, str(BUILD / "python"))
COW = Path(os.environ.get("COW_BINARY", BUILD / "tools" / "cow"))
DATA = BUILD / "test-python-data"


def run_cow(*args: str) -> subprocess.CompletedProcess:
    result = subprocess.run([str(COW), *args], capture_output=True, text=True)
    assert result.returncode == 0, f"cow {' '.join(args)} failed:\n{result.stderr}"
    return result


def _generated(name: str, make) -> Path:
    """DATA/name, made by make(dir) once; later callers (and other processes) reuse it."""
    DATA.mkdir(parents=True, exist_ok=True)
    done = DATA / name / ".done"
    with open(DATA / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            target = DATA / name
            subprocess.run(["rm", "-rf", str(target)], check=True)
            target.mkdir()
            make(target)
            done.write_text("ok\n")
    return DATA / name


def _robothor_dataset(target: Path) -> None:
    run_cow("scenes", "gen", "--preset", "robothor-like", "--split", "val", "--count", "2",
            "--out", str(target / "houses"))
    run_cow("episodes", "gen", "--preset", "robothor-like", "--split", "val", "--houses",
            str(target / "houses"), "--per-house", "6", "--out", str(target / "episodes.json.gz"))


@pytest.fixture(scope="session")
def robothor_dataset():
    """Two generated robothor-like val apartments, 6 episodes each: (episodes, houses)."""
    d = _generated("robothor", _robothor_dataset)
    return str(d / "episodes.json.gz"), str(d / "houses")


def _wall(instance, a, b, rooms):
    return {"instance": instance, "a": a, "b": b, "thickness": 0.1, "height": 2.6,
            "rooms": rooms, "doors": []}


# An empty 6 m x 6 m room with a plant in one corner: free floor around its centre (3, 3).
EMPTY_ROOM = {
    "version": 1, "preset": "habitat-like", "split": "val", "index": 0, "seed": 0,
    "ceiling_height": 2.6,
    "rooms": [{"type": "living", "polygon": [[0.0, 6.0], [6.0, 6.0], [6.0, 0.0], [0.0, 0.0]],
               "floor_texture": "eTeks#oldWoodenFloor", "wall_texture": "eTeks#roughcast",
               "floor_instance": 1, "ceiling_instance": 2}],
    "walls": [_wall(3, [-0.05, 0.0], [6.05, 0.0], [0, -1]),
              _wall(4, [-0.05, 6.0], [6.05, 6.0], [-1, 0]),
              _wall(5, [0.0, -0.05], [0.0, 6.05], [-1, 0]),
              _wall(6, [6.0, -0.05], [6.0, 6.05], [0, -1])],
    "items": [{"instance": 7, "item_id": "Blend Swap CC-BY#white_lily", "category": "plant",
               "role": "floor_plant", "room": 0, "position": [5.6, 0.0, 5.6], "yaw": 0.0,
               "size": [0.371, 0.6, 0.312], "support": 0}],
    "submeshes": [],
}


def _empty_room(target: Path) -> None:
    houses = target / "houses"
    houses.mkdir()
    (houses / "empty_room.json").write_text(json.dumps(EMPTY_ROOM))
    sampled = target / "sampled.json.gz"
    run_cow("episodes", "gen", "--preset", "habitat-like", "--split", "val", "--houses",
            str(houses), "--per-house", "1", "--out", str(sampled))
    with gzip.open(sampled, "rt") as f:
        dataset = json.load(f)
    # The start moved to the room's centre, looking along -z (yaw 0: the identity rotation).
    episode = dataset["episodes"][0]
    episode["start_position"] = [3.0, episode["start_position"][1], 3.0]
    episode["start_rotation"] = [0.0, 0.0, 0.0, 1.0]
    with gzip.open(target / "episodes.json.gz", "wt") as f:
        json.dump(dataset, f)


@pytest.fixture(scope="session")
def empty_room():
    """One episode in EMPTY_ROOM starting at its centre with yaw 0: (episodes, houses)."""
    d = _generated("empty_room", _empty_room)
    return str(d / "episodes.json.gz"), str(d / "houses")
