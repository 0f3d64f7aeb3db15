#!/usr/bin/env python3
"""The CLIP image and text encoders of bench/clip.cpp in PyTorch, for side-by-side numbers.

ViT-B/32 shapes, random weights, torch.no_grad, 2 threads (--threads). Prints the same JSON-line
fields as bench_clip with "backend": "torch": images/s against batch size in f32 and bf16, and
texts/s.

    /usr/bin/python3 bench/clip_torch.py [--batches 1,16,64,256] [--threads 2] [--seconds 2]
"""

import argparse
import json
import time

import torch
import torch.utils.mkldnn
from torch import nn

WIDTH, LAYERS, HEADS, PATCH, IMAGE = 768, 12, 12, 32, 224
TEXT_WIDTH, TEXT_LAYERS, TEXT_HEADS, CONTEXT, VOCAB = 512, 12, 8, 77, 49408
EMBED = 512
GRID = IMAGE // PATCH
TOKENS = GRID * GRID + 1


class QuickGelu(nn.Module):
    def forward(self, x):
        return x * torch.sigmoid(1.702 * x)


class Block(nn.Module):
    """Attention written out (nn.Linear projections) so that torch.utils.mkldnn can move every
    linear layer onto oneDNN: Debian's torch links the generic reference BLAS."""

    def __init__(self, width, heads):
        super().__init__()
        self.heads = heads
        self.ln_1 = nn.LayerNorm(width)
        self.qkv = nn.Linear(width, 3 * width)
        self.out = nn.Linear(width, width)
        self.ln_2 = nn.LayerNorm(width)
        self.fc1 = nn.Linear(width, 4 * width)
        self.fc2 = nn.Linear(4 * width, width)
        self.gelu = QuickGelu()

    def forward(self, x, mask=None):
        n, t, w = x.shape
        h, d = self.heads, w // self.heads
        qkv = self.qkv(self.ln_1(x).reshape(n * t, w))
        qkv = qkv.reshape(n, t, 3, h, d).permute(2, 0, 3, 1, 4)
        scores = (qkv[0] * d**-0.5) @ qkv[1].transpose(-1, -2)
        if mask is not None:
            scores = scores + mask[:t, :t]
        o = (torch.softmax(scores, dim=-1) @ qkv[2]).transpose(1, 2).reshape(n * t, w)
        x = x + self.out(o).reshape(n, t, w)
        y = self.fc2(self.gelu(self.fc1(self.ln_2(x).reshape(n * t, w))))
        return x + y.reshape(n, t, w)


class Vision(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv1 = nn.Conv2d(3, WIDTH, PATCH, stride=PATCH, bias=False)
        self.class_embedding = nn.Parameter(0.02 * torch.randn(WIDTH))
        self.positional_embedding = nn.Parameter(0.02 * torch.randn(TOKENS, WIDTH))
        self.ln_pre = nn.LayerNorm(WIDTH)
        self.blocks = nn.ModuleList(Block(WIDTH, HEADS) for _ in range(LAYERS))
        self.ln_post = nn.LayerNorm(WIDTH)
        self.proj = nn.Parameter(0.02 * torch.randn(WIDTH, EMBED))

    def forward(self, pixels):
        x = self.conv1(pixels).flatten(2).transpose(1, 2)  # [n, grid*grid, width]
        cls = self.class_embedding.to(x.dtype).expand(x.shape[0], 1, -1)
        x = self.ln_pre(torch.cat([cls, x], dim=1) + self.positional_embedding)
        for block in self.blocks:
            x = block(x)
        f = self.ln_post(x[:, 0]) @ self.proj
        return f / f.norm(dim=-1, keepdim=True)


class Text(nn.Module):
    def __init__(self):
        super().__init__()
        self.token_embedding = nn.Embedding(VOCAB, TEXT_WIDTH)
        self.positional_embedding = nn.Parameter(0.01 * torch.randn(CONTEXT, TEXT_WIDTH))
        self.blocks = nn.ModuleList(Block(TEXT_WIDTH, TEXT_HEADS) for _ in range(TEXT_LAYERS))
        self.ln_final = nn.LayerNorm(TEXT_WIDTH)
        self.proj = nn.Parameter(0.02 * torch.randn(TEXT_WIDTH, EMBED))
        self.register_buffer("mask", torch.full((CONTEXT, CONTEXT), float("-inf")).triu(1))

    def forward(self, tokens):
        x = self.token_embedding(tokens) + self.positional_embedding
        mask = self.mask.to(x.dtype)
        for block in self.blocks:
            x = block(x, mask)
        x = self.ln_final(x[torch.arange(x.shape[0]), tokens.argmax(dim=-1)])
        f = x @ self.proj
        return f / f.norm(dim=-1, keepdim=True)


def image_flops():
    t, w = TOKENS, WIDTH
    patch = 2.0 * GRID * GRID * 3 * PATCH * PATCH * w
    block = 2.0 * t * w * (12 * w) + 4.0 * t * t * w
    return patch + LAYERS * block


def time_per_call(seconds, call):
    calls, t0 = 0, time.perf_counter()
    while True:
        call()
        calls += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return elapsed / calls


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--batches", default="1,16,64,256")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--precision", default="both", choices=["f32", "bf16", "both"])
    parser.add_argument("--no-mkldnn", dest="mkldnn", action="store_false",
                        help="keep torch's own linear layers (the system BLAS)")
    args = parser.parse_args()
    batches = [int(b) for b in args.batches.split(",")]
    torch.set_num_threads(args.threads)
    torch.manual_seed(1)
    flops = image_flops()
    print(json.dumps({"bench": "clip_setup", "backend": "torch", "torch": torch.__version__,
                      "threads": args.threads, "mkldnn": args.mkldnn,
                      "image_gflop": round(flops * 1e-9, 3)}),
          flush=True)
    precisions = ["f32", "bf16"] if args.precision == "both" else [args.precision]
    for name in precisions:
        dtype = torch.bfloat16 if name == "bf16" else torch.float32
        vision, text = Vision().eval().to(dtype), Text().eval().to(dtype)
        if args.mkldnn:
            vision = torch.utils.mkldnn.to_mkldnn(vision, dtype)
            text = torch.utils.mkldnn.to_mkldnn(text, dtype)
        pixels = torch.randn(max(batches), 3, IMAGE, IMAGE).to(dtype)
        with torch.no_grad():
            vision(pixels[:2])  # warm-up
            for batch in batches:
                x = pixels[:batch]
                per_call = time_per_call(args.seconds, lambda: vision(x))
                ips = batch / per_call
                print(json.dumps({"bench": "clip_images", "backend": "torch", "precision": name,
                                  "batch": batch, "images_per_s": round(ips, 2),
                                  "gflops": round(ips * flops * 1e-9, 1)}), flush=True)
            n = 64
            tokens = torch.zeros(n, CONTEXT, dtype=torch.long)
            for t in range(n):
                length = 5 + t % 16
                tokens[t, 0] = 49406
                for i in range(1, length - 1):
                    tokens[t, i] = 320 + (t * 31 + i * 7) % 40000
                tokens[t, length - 1] = 49407
            text(tokens)
            per_call = time_per_call(args.seconds, lambda: text(tokens))
            print(json.dumps({"bench": "clip_text", "backend": "torch", "precision": name,
                              "batch": n, "tokens": "5-20",
                              "texts_per_s": round(n / per_call, 1)}), flush=True)


if __name__ == "__main__":
    main()
