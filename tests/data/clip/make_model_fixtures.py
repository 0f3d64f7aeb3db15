#!/usr/bin/env python3
"""Writes the tiny CLIP fixtures in tests/data/clip/ that the nn tests load.

Regenerate (needs PyTorch; the files are committed, so this is only for changing them):

    python3 tests/data/clip/make_model_fixtures.py [output_dir]

Two small random CLIP models with the real architecture (pre-LN ViT and text transformer,
QuickGELU, causal text mask, features at the end token, L2-normalized projections), one stored
in the Hugging Face CLIPModel layout and one in the OpenCLIP layout:

  tiny-hf.safetensors, tiny-openclip.safetensors    F32 weights
  tiny-hf-f16.safetensors                           tiny-hf's weights stored as F16
  tiny-openclip-bf16.safetensors                    tiny-openclip's weights stored as BF16
  tiny-<layout>-reference.safetensors               inputs and torch's float32 outputs:
      pixels [3, 3, 64, 64], tokens [4, 77] (ids as exact floats), image_features [3, 64],
      text_features [4, 64], logits_per_image [3, 4], attention [3, 2, 17, 17] (last vision
      block), gradcam_text [3, 64], gradcam_score [3], gradcam_relevance [3, 16]

Attention is written by hand (not nn.MultiheadAttention) so that the last block's probabilities
can be kept for Grad-CAM; the OpenCLIP model is checked against nn.MultiheadAttention below.
"""

import json
import math
import os
import struct
import sys

import torch
from torch import nn

VISION_WIDTH, VISION_LAYERS, VISION_HEADS = 128, 2, 2
PATCH, IMAGE = 16, 64
GRID = IMAGE // PATCH
VISION_TOKENS = GRID * GRID + 1
TEXT_WIDTH, TEXT_LAYERS, TEXT_HEADS = 64, 2, 1
CONTEXT, VOCAB = 77, 49408
EMBED = 64
START_TOKEN, END_TOKEN = 49406, 49407
# Only these token rows are random; the rest of the [49408, 64] table is zero so that the
# committed files compress well. The reference tokens only use ids below this.
RANDOM_TOKEN_ROWS = 4096


def quick_gelu(x):
    return x * torch.sigmoid(1.702 * x)


def attention(q, k, v, heads, mask):
    """q, k, v: [B, T, W]. Returns the output [B, T, W] and the probabilities [B, H, T, T]."""
    b, t, w = q.shape
    d = w // heads

    def split(x):
        return x.reshape(b, t, heads, d).transpose(1, 2)

    scores = split(q) @ split(k).transpose(-1, -2) / math.sqrt(d)
    if mask is not None:
        scores = scores + mask
    probs = torch.softmax(scores, dim=-1)
    out = (probs @ split(v)).transpose(1, 2).reshape(b, t, w)
    return out, probs


def causal_mask(t):
    return torch.full((t, t), float("-inf")).triu(1)


# --- Hugging Face CLIPModel layout ---------------------------------------------------------


class HfAttention(nn.Module):
    def __init__(self, width, heads):
        super().__init__()
        self.heads = heads
        self.q_proj = nn.Linear(width, width)
        self.k_proj = nn.Linear(width, width)
        self.v_proj = nn.Linear(width, width)
        self.out_proj = nn.Linear(width, width)
        self.probs = None

    def forward(self, x, mask):
        out, self.probs = attention(self.q_proj(x), self.k_proj(x), self.v_proj(x), self.heads,
                                    mask)
        return self.out_proj(out)


class HfMlp(nn.Module):
    def __init__(self, width):
        super().__init__()
        self.fc1 = nn.Linear(width, 4 * width)
        self.fc2 = nn.Linear(4 * width, width)

    def forward(self, x):
        return self.fc2(quick_gelu(self.fc1(x)))


class HfLayer(nn.Module):
    def __init__(self, width, heads):
        super().__init__()
        self.layer_norm1 = nn.LayerNorm(width)
        self.self_attn = HfAttention(width, heads)
        self.layer_norm2 = nn.LayerNorm(width)
        self.mlp = HfMlp(width)

    def forward(self, x, mask=None):
        x = x + self.self_attn(self.layer_norm1(x), mask)
        return x + self.mlp(self.layer_norm2(x))


class HfEncoder(nn.Module):
    def __init__(self, width, layers, heads):
        super().__init__()
        self.layers = nn.ModuleList([HfLayer(width, heads) for _ in range(layers)])


class HfVisionEmbeddings(nn.Module):
    def __init__(self):
        super().__init__()
        self.patch_embedding = nn.Conv2d(3, VISION_WIDTH, PATCH, stride=PATCH, bias=False)
        self.class_embedding = nn.Parameter(torch.empty(VISION_WIDTH))
        self.position_embedding = nn.Embedding(VISION_TOKENS, VISION_WIDTH)


class HfVisionModel(nn.Module):
    def __init__(self):
        super().__init__()
        self.embeddings = HfVisionEmbeddings()
        self.pre_layrnorm = nn.LayerNorm(VISION_WIDTH)  # sic, as Hugging Face names it
        self.encoder = HfEncoder(VISION_WIDTH, VISION_LAYERS, VISION_HEADS)
        self.post_layernorm = nn.LayerNorm(VISION_WIDTH)


class HfTextEmbeddings(nn.Module):
    def __init__(self):
        super().__init__()
        self.token_embedding = nn.Embedding(VOCAB, TEXT_WIDTH)
        self.position_embedding = nn.Embedding(CONTEXT, TEXT_WIDTH)


class HfTextModel(nn.Module):
    def __init__(self):
        super().__init__()
        self.embeddings = HfTextEmbeddings()
        self.encoder = HfEncoder(TEXT_WIDTH, TEXT_LAYERS, TEXT_HEADS)
        self.final_layer_norm = nn.LayerNorm(TEXT_WIDTH)


class HfClip(nn.Module):
    def __init__(self):
        super().__init__()
        self.vision_model = HfVisionModel()
        self.text_model = HfTextModel()
        self.visual_projection = nn.Linear(VISION_WIDTH, EMBED, bias=False)
        self.text_projection = nn.Linear(TEXT_WIDTH, EMBED, bias=False)
        self.logit_scale = nn.Parameter(torch.tensor(math.log(100.0)))

    def last_vision_attention(self):
        return self.vision_model.encoder.layers[-1].self_attn.probs

    def encode_image(self, pixels):
        v = self.vision_model
        x = v.embeddings.patch_embedding(pixels).flatten(2).transpose(1, 2)  # [B, 16, W]
        cls = v.embeddings.class_embedding.expand(x.shape[0], 1, -1)
        x = torch.cat([cls, x], dim=1) + v.embeddings.position_embedding.weight
        x = v.pre_layrnorm(x)
        for layer in v.encoder.layers:
            x = layer(x)
        return self.visual_projection(v.post_layernorm(x[:, 0]))

    def encode_text(self, tokens):
        t = self.text_model
        x = t.embeddings.token_embedding(tokens) + t.embeddings.position_embedding.weight
        mask = causal_mask(tokens.shape[1])
        for layer in t.encoder.layers:
            x = layer(x, mask)
        x = t.final_layer_norm(x)
        x = x[torch.arange(x.shape[0]), tokens.argmax(dim=-1)]
        return self.text_projection(x)

    def weights(self):
        tensors = {k: v.detach() for k, v in self.state_dict().items()}
        # Hugging Face checkpoints carry these int64 buffers; the loader must skip them.
        tensors["vision_model.embeddings.position_ids"] = torch.arange(VISION_TOKENS)[None]
        tensors["text_model.embeddings.position_ids"] = torch.arange(CONTEXT)[None]
        return tensors


# --- OpenCLIP / OpenAI layout ----------------------------------------------------------------


class OcAttention(nn.Module):
    def __init__(self, width, heads):
        super().__init__()
        self.heads = heads
        self.in_proj_weight = nn.Parameter(torch.empty(3 * width, width))
        self.in_proj_bias = nn.Parameter(torch.empty(3 * width))
        self.out_proj = nn.Linear(width, width)
        self.probs = None
        self.use_torch_mha = False  # for the cross-check against nn.MultiheadAttention

    def forward(self, x, mask):
        if self.use_torch_mha:
            width = x.shape[-1]
            mha = nn.MultiheadAttention(width, self.heads, batch_first=True)
            with torch.no_grad():
                mha.in_proj_weight.copy_(self.in_proj_weight)
                mha.in_proj_bias.copy_(self.in_proj_bias)
                mha.out_proj.weight.copy_(self.out_proj.weight)
                mha.out_proj.bias.copy_(self.out_proj.bias)
            return mha(x, x, x, need_weights=False, attn_mask=mask)[0]
        q, k, v = nn.functional.linear(x, self.in_proj_weight, self.in_proj_bias).chunk(3, dim=-1)
        out, self.probs = attention(q, k, v, self.heads, mask)
        return self.out_proj(out)


class OcMlp(nn.Module):
    def __init__(self, width):
        super().__init__()
        self.c_fc = nn.Linear(width, 4 * width)
        self.c_proj = nn.Linear(4 * width, width)

    def forward(self, x):
        return self.c_proj(quick_gelu(self.c_fc(x)))


class OcBlock(nn.Module):
    def __init__(self, width, heads):
        super().__init__()
        self.ln_1 = nn.LayerNorm(width)
        self.attn = OcAttention(width, heads)
        self.ln_2 = nn.LayerNorm(width)
        self.mlp = OcMlp(width)

    def forward(self, x, mask=None):
        x = x + self.attn(self.ln_1(x), mask)
        return x + self.mlp(self.ln_2(x))


class OcTransformer(nn.Module):
    def __init__(self, width, layers, heads):
        super().__init__()
        self.resblocks = nn.ModuleList([OcBlock(width, heads) for _ in range(layers)])


class OcVisual(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv1 = nn.Conv2d(3, VISION_WIDTH, PATCH, stride=PATCH, bias=False)
        self.class_embedding = nn.Parameter(torch.empty(VISION_WIDTH))
        self.positional_embedding = nn.Parameter(torch.empty(VISION_TOKENS, VISION_WIDTH))
        self.ln_pre = nn.LayerNorm(VISION_WIDTH)
        self.transformer = OcTransformer(VISION_WIDTH, VISION_LAYERS, VISION_HEADS)
        self.ln_post = nn.LayerNorm(VISION_WIDTH)
        self.proj = nn.Parameter(torch.empty(VISION_WIDTH, EMBED))  # x @ proj


class OcClip(nn.Module):
    def __init__(self):
        super().__init__()
        self.visual = OcVisual()
        self.token_embedding = nn.Embedding(VOCAB, TEXT_WIDTH)
        self.positional_embedding = nn.Parameter(torch.empty(CONTEXT, TEXT_WIDTH))
        self.transformer = OcTransformer(TEXT_WIDTH, TEXT_LAYERS, TEXT_HEADS)
        self.ln_final = nn.LayerNorm(TEXT_WIDTH)
        self.text_projection = nn.Parameter(torch.empty(TEXT_WIDTH, EMBED))  # x @ proj
        self.logit_scale = nn.Parameter(torch.tensor(math.log(100.0)))

    def last_vision_attention(self):
        return self.visual.transformer.resblocks[-1].attn.probs

    def encode_image(self, pixels):
        v = self.visual
        x = v.conv1(pixels).flatten(2).transpose(1, 2)
        cls = v.class_embedding.expand(x.shape[0], 1, -1)
        x = torch.cat([cls, x], dim=1) + v.positional_embedding
        x = v.ln_pre(x)
        for block in v.transformer.resblocks:
            x = block(x)
        return v.ln_post(x[:, 0]) @ v.proj

    def encode_text(self, tokens):
        x = self.token_embedding(tokens) + self.positional_embedding
        mask = causal_mask(tokens.shape[1])
        for block in self.transformer.resblocks:
            x = block(x, mask)
        x = self.ln_final(x)
        return x[torch.arange(x.shape[0]), tokens.argmax(dim=-1)] @ self.text_projection

    def set_torch_mha(self, on):
        for m in self.modules():
            if isinstance(m, OcAttention):
                m.use_torch_mha = on

    def weights(self):
        return {k: v.detach() for k, v in self.state_dict().items()}


# --- Random weights, inputs, references ------------------------------------------------------


def randomize(model, generator):
    """Weights large enough that attention is far from uniform and every tensor matters."""

    def normal_(p, std, mean=0.0):
        with torch.no_grad():
            p.copy_(torch.randn(p.shape, generator=generator) * std + mean)

    for name, p in model.named_parameters():
        if name == "logit_scale":
            continue
        if "token_embedding" in name:
            normal_(p, 0.5)
            with torch.no_grad():
                p[RANDOM_TOKEN_ROWS:START_TOKEN] = 0  # zero rows compress (see above)
        elif "class_embedding" in name or "positional_embedding" in name or (
                "position_embedding" in name):
            normal_(p, 0.3)
        elif "patch_embedding" in name or "conv1" in name:
            normal_(p, 1.0 / math.sqrt(3 * PATCH * PATCH))
        elif "norm" in name or "ln_" in name or "layrnorm" in name:
            normal_(p, 0.1, 1.0 if name.endswith("weight") else 0.0)
        elif name.endswith("bias"):
            normal_(p, 0.05)
        elif p.dim() == 2:
            fan_in = p.shape[0] if name in ("visual.proj", "text_projection") else p.shape[1]
            # q and k a little larger so the attention probabilities are peaked.
            gain = 2.0 if ("q_proj" in name or "k_proj" in name or "in_proj" in name) else 1.0
            normal_(p, gain / math.sqrt(fan_in))
        else:
            raise RuntimeError(f"no init for {name}")


def make_inputs(generator):
    pixels = torch.randn((3, 3, IMAGE, IMAGE), generator=generator)
    tokens = torch.zeros((4, CONTEXT), dtype=torch.int64)
    for row, length in enumerate([7, 2, 20, CONTEXT]):  # with start and end; the last is full
        ids = torch.randint(1, RANDOM_TOKEN_ROWS, (length - 2,), generator=generator)
        tokens[row, 0] = START_TOKEN
        tokens[row, 1:length - 1] = ids
        tokens[row, length - 1] = END_TOKEN
    return pixels, tokens


def normalize(x):
    return x / x.norm(dim=-1, keepdim=True)


def reference(model, pixels, tokens):
    with torch.no_grad():
        text_features = normalize(model.encode_text(tokens))
        image_features = normalize(model.encode_image(pixels))
        attn = model.last_vision_attention().clone()
        logits = model.logit_scale.exp() * image_features @ text_features.T

    # Grad-CAM of the last vision block: score_i = 100 <img_i, txt_i>, each image's score
    # depends on its own attention only, so one backward of the sum gives every gradient.
    gradcam_text = text_features[torch.arange(pixels.shape[0]) % tokens.shape[0]]
    features = normalize(model.encode_image(pixels))
    probs = model.last_vision_attention()
    probs.retain_grad()
    scores = 100.0 * (features * gradcam_text).sum(dim=-1)
    scores.sum().backward()
    cam = (probs.grad * probs).clamp(min=0).mean(dim=1)  # [n, T, T]
    relevance = torch.eye(VISION_TOKENS) + cam
    model.zero_grad()

    assert torch.allclose(probs.detach(), attn, atol=1e-6)
    return {
        "pixels": pixels,
        "tokens": tokens.float(),
        "image_features": image_features,
        "text_features": text_features,
        "logits_per_image": logits,
        "attention": attn,
        "gradcam_text": gradcam_text,
        "gradcam_score": scores.detach(),
        "gradcam_relevance": relevance[:, 0, 1:].detach(),
    }


# --- safetensors, written by hand (the safetensors package is not needed) ---------------------

DTYPES = {torch.float32: "F32", torch.float16: "F16", torch.bfloat16: "BF16", torch.int64: "I64"}


def tensor_bytes(t):
    t = t.contiguous()
    if t.dtype == torch.bfloat16:  # numpy has no bfloat16: reinterpret the bits
        t = t.view(torch.int16)
    return t.numpy().tobytes()  # little-endian on every machine we run on


def write_safetensors(path, tensors, float_dtype=torch.float32):
    header, blobs, offset = {}, [], 0
    for name in sorted(tensors):
        t = tensors[name].detach()
        if t.is_floating_point():
            t = t.to(float_dtype)
        data = tensor_bytes(t)
        header[name] = {"dtype": DTYPES[t.dtype], "shape": list(t.shape),
                        "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    header["__metadata__"] = {"format": "pt"}
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for data in blobs:
            f.write(data)
    print(f"wrote {path} ({os.path.getsize(path) / 1e6:.1f} MB)")


def check_against_torch_mha(model, pixels, tokens):
    with torch.no_grad():
        img, txt = model.encode_image(pixels), model.encode_text(tokens)
        model.set_torch_mha(True)
        img_mha, txt_mha = model.encode_image(pixels), model.encode_text(tokens)
        model.set_torch_mha(False)
    assert torch.allclose(img, img_mha, atol=1e-5), (img - img_mha).abs().max()
    assert torch.allclose(txt, txt_mha, atol=1e-5), (txt - txt_mha).abs().max()


def main():
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    torch.set_num_threads(1)
    for layout, cls, seed, low_dtype, low_name in [
        ("hf", HfClip, 1001, torch.float16, "f16"),
        ("openclip", OcClip, 2002, torch.bfloat16, "bf16"),
    ]:
        generator = torch.Generator().manual_seed(seed)
        model = cls()
        randomize(model, generator)
        pixels, tokens = make_inputs(generator)
        if cls is OcClip:
            check_against_torch_mha(model, pixels, tokens)
        ref = reference(model, pixels, tokens)
        probs = ref["attention"]
        entropy = -(probs * probs.clamp(min=1e-30).log()).sum(-1).mean()
        print(f"{layout}: mean attention entropy {entropy:.2f} (uniform {math.log(17):.2f}), "
              f"logits range [{ref['logits_per_image'].min():.1f}, "
              f"{ref['logits_per_image'].max():.1f}]")
        weights = model.weights()
        write_safetensors(os.path.join(out_dir, f"tiny-{layout}.safetensors"), weights)
        write_safetensors(os.path.join(out_dir, f"tiny-{layout}-{low_name}.safetensors"), weights,
                          low_dtype)
        write_safetensors(os.path.join(out_dir, f"tiny-{layout}-reference.safetensors"), ref)


if __name__ == "__main__":
    main()
