"""Learned explorers: a PPO trainer running the engine's vector env in its loop (``train``),
the network (``network``), its export for the engine's LearnedExplorer (``export``) and the
training curves (``curves``). Needs torch (Debian's python3-torch)."""
