"""cow: zero-shot object navigation ("CLIP on Wheels") in a batched C++ engine.

``cow.VectorEnv`` steps hundreds of environments per call inside the engine and hands their
observations to Python as numpy views of the engine's own buffers; ``cow.evaluate`` measures a
Python policy exactly as ``cow eval`` measures a navigator.
"""

from cow._core import Error
from cow.evaluation import evaluate
from cow.vector_env import ACTIONS, Space, VectorEnv

__all__ = ["ACTIONS", "Error", "Space", "VectorEnv", "evaluate"]
