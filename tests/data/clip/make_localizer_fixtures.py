#!/usr/bin/python3
"""Reference upsampling for the Grad-CAM localizer's relevance maps: torch's bilinear
interpolate (align_corners=False) of random patch grids to the frame's centre square.

Regenerate with Debian's torch:  /usr/bin/python3 tests/data/clip/make_localizer_fixtures.py
Writes localizer-upsample-<g>to<side>.f32 (little-endian float32): the g x g grid, then the
side x side upsampled map, both row-major.
"""
import pathlib

import torch
import torch.nn.functional as F

HERE = pathlib.Path(__file__).resolve().parent


def main():
    generator = torch.Generator().manual_seed(7)
    for g, side in [(4, 64), (7, 224), (7, 480)]:
        grid = torch.rand((1, 1, g, g), generator=generator, dtype=torch.float32)
        up = F.interpolate(grid, size=(side, side), mode="bilinear", align_corners=False)
        data = torch.cat([grid.flatten(), up.flatten()]).numpy().astype("<f4")
        (HERE / f"localizer-upsample-{g}to{side}.f32").write_bytes(data.tobytes())


if __name__ == "__main__":
    main()
