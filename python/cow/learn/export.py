"""Writes a trained explorer for the engine: a safetensors file (an 8-byte little-endian header
length, a JSON header naming each tensor's dtype, shape and byte range, the raw data) holding
the network's float32 weights under torch's names, and in ``__metadata__`` the network's config
(``cow_explorer``) plus free-form strings (how it was trained)."""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path
from typing import Mapping, Optional

import numpy as np

from cow.learn.network import ExplorerNetwork


def write_safetensors(path, tensors: Mapping[str, np.ndarray],
                      metadata: Optional[Mapping[str, str]] = None) -> None:
    """float32 tensors, header sorted by name, data 8-byte aligned; written to a temporary file
    renamed into place, so a reader never sees half a file."""
    header = {}
    blobs = []
    offset = 0
    for name in sorted(tensors):
        data = np.ascontiguousarray(tensors[name], dtype="<f4")
        header[name] = {"dtype": "F32", "shape": list(data.shape),
                        "data_offsets": [offset, offset + data.nbytes]}
        blobs.append(data.tobytes())
        offset += data.nbytes
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    path = Path(path)
    temporary = path.with_name(path.name + ".partial")
    with open(temporary, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for blob in blobs:
            f.write(blob)
    os.replace(temporary, path)


def read_safetensors(path) -> tuple:
    """(tensors, metadata) of a file write_safetensors wrote (float32 only)."""
    raw = Path(path).read_bytes()
    if len(raw) < 8:
        raise ValueError(f"{path}: too short for a safetensors file")
    (length,) = struct.unpack("<Q", raw[:8])
    if 8 + length > len(raw):
        raise ValueError(f"{path}: the header runs past the end of the file")
    header = json.loads(raw[8:8 + length])
    metadata = header.pop("__metadata__", {})
    tensors = {}
    base = 8 + length
    for name, entry in header.items():
        begin, end = entry["data_offsets"]
        if entry["dtype"] != "F32" or base + end > len(raw):
            raise ValueError(f"{path}: tensor '{name}' is not float32 data inside the file")
        tensors[name] = np.frombuffer(raw[base + begin:base + end], dtype="<f4").reshape(
            entry["shape"]).copy()
    return tensors, metadata


def export_network(network: ExplorerNetwork, path,
                   metadata: Optional[Mapping[str, str]] = None) -> None:
    """The network's weights and config, plus `metadata` (strings), as the engine reads them."""
    tensors = {name: p.detach().cpu().numpy() for name, p in network.engine_state_dict().items()}
    info = {"cow_explorer": json.dumps(network.config, sort_keys=True)}
    info.update({k: str(v) for k, v in (metadata or {}).items()})
    write_safetensors(path, tensors, info)


def import_network(path) -> ExplorerNetwork:
    """The network an exported file holds (its config from the metadata)."""
    import torch

    tensors, metadata = read_safetensors(path)
    if "cow_explorer" not in metadata:
        raise ValueError(f"{path}: no cow_explorer metadata (not an exported explorer)")
    network = ExplorerNetwork(json.loads(metadata["cow_explorer"]))
    network.load_engine_state_dict({k: torch.from_numpy(v) for k, v in tensors.items()})
    return network
