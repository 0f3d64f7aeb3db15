#!/usr/bin/python3
"""Writes the seed inputs of the image and safetensors fuzzers (Python's standard library only).

The house, episode, config and GLB seeds are files the engine itself wrote or reads in its tests
(`cow scenes gen`, tests/data/episodes, a run's config.json, `cow scenes export-glb` of a one-room
house), copied into fuzz/corpus/; so is
image/rgb-8x6.jpg (rgb-8x6.png written by OpenCV's JPEG encoder at quality 95), and every input
a fuzzer once failed on (image/claims-44033x23814.bmp: a BMP header for which OpenCV allocated
3 GB).
"""
import json
import pathlib
import struct
import zlib

CORPUS = pathlib.Path(__file__).resolve().parent / "corpus"


def png(width, height, color_type, pixels, claimed=None):
    """A PNG of 8-bit samples; `claimed` overrides the size its header states."""
    channels = {0: 1, 2: 3, 6: 4}[color_type]

    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data +
                struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    w, h = claimed or (width, height)
    rows = b"".join(b"\x00" + bytes(pixels[y * width * channels:(y + 1) * width * channels])
                    for y in range(height))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, color_type, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


def bmp(width, height, pixels):
    """A 24-bit bottom-up BMP of RGB `pixels` (BMP stores them as BGR)."""
    stride = (width * 3 + 3) & ~3
    rows = b""
    for y in reversed(range(height)):
        rgb = pixels[y * width * 3:(y + 1) * width * 3]
        row = bytes(v for x in range(width) for v in reversed(rgb[3 * x:3 * x + 3]))
        rows += row + b"\x00" * (stride - len(row))
    header = struct.pack("<IiiHHIIiiII", 40, width, height, 1, 24, 0, len(rows), 2835, 2835, 0, 0)
    return b"BM" + struct.pack("<IHHI", 14 + len(header) + len(rows), 0, 0, 14 + len(header)) + header + rows


def safetensors(tensors, metadata):
    """tensors: (name, dtype, shape, raw bytes); data laid out in the order given."""
    header, data = {}, b""
    for name, dtype, shape, raw in tensors:
        header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [len(data), len(data) + len(raw)]}
        data += raw
    if metadata:
        header["__metadata__"] = metadata
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + data


def main():
    gradient = [(x * 37 + y * 11 + c * 90) % 256 for y in range(6) for x in range(8) for c in range(3)]
    images = {
        "rgb-8x6.png": png(8, 6, 2, gradient),
        "gray-5x3.png": png(5, 3, 0, list(range(0, 255, 17))),
        "rgba-2x2.png": png(2, 2, 6, [255, 0, 0, 255, 0, 255, 0, 128, 0, 0, 255, 0, 9, 9, 9, 9]),
        # A header claiming 100000 x 100000 pixels over one row of data: refused, never allocated.
        "claims-100000x100000.png": png(1, 1, 2, [1, 2, 3], claimed=(100000, 100000)),
        "rgb-8x6.bmp": bmp(8, 6, gradient),
        "gray-4x2.pgm": b"P5\n4 2\n255\n" + bytes(range(10, 250, 30)),
    }
    (CORPUS / "image").mkdir(parents=True, exist_ok=True)
    for name, data in images.items():
        (CORPUS / "image" / name).write_bytes(data)

    f32 = struct.pack("<6f", 1, -2, 0.5, 3.25, 1e-3, -0.0)
    f16 = struct.pack("<4H", 0x3C00, 0xC000, 0x7BFF, 0x0001)    # 1, -2, 65504, smallest subnormal
    bf16 = struct.pack("<4H", 0x3F80, 0xBF80, 0x4049, 0x0000)   # 1, -1, 3.140625, 0
    i64 = struct.pack("<3q", 0, 1, 2)
    files = {
        "three-dtypes.safetensors": safetensors(
            [("a.weight", "F32", [2, 3], f32), ("b.half", "F16", [4], f16), ("c.bf16", "BF16", [2, 2], bf16),
             ("position_ids", "I64", [1, 3], i64)], {"format": "pt"}),
        "scalar.safetensors": safetensors([("s", "F32", [], struct.pack("<f", 7))], {}),
        "empty-tensor.safetensors": safetensors([("z", "F32", [0, 4], b"")], {}),
    }
    (CORPUS / "safetensors").mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        (CORPUS / "safetensors" / name).write_bytes(data)


if __name__ == "__main__":
    main()
