#!/usr/bin/python3
"""Writes the reference fixtures for the CLIP tokenizer and image preprocessing tests.

tokens-reference.json: CLIP's tokenization of varied strings, computed here by a second, separate
implementation of the byte-level BPE (Python `regex`, html.unescape) from data/clip/.

preprocess-*: CLIP's image pipeline on synthetic images, computed with PIL (bicubic resize of the
short side, centre crop, scale, normalize). preprocess-cases.json lists the cases; inputs are raw
[H, W, 3] uint8 files, outputs raw little-endian float32 [3, S, S].

Run from anywhere with Debian's python3 (needs python3-regex, python3-pil, python3-numpy):
  /usr/bin/python3 tests/data/clip/make_text_image_fixtures.py
"""

import gzip
import html
import json
import pathlib

import numpy as np
import regex
from PIL import Image

HERE = pathlib.Path(__file__).resolve().parent
DATA = HERE.parents[2] / "data" / "clip"

# --------------------------------------------------------------------------------------------
# Tokenizer


def byte_table():
    """Byte -> printable character; bytes that print as themselves keep their code point."""
    keep = set(range(0x21, 0x7F)) | set(range(0xA1, 0xAD)) | set(range(0xAE, 0x100))
    table, extra = {}, 0
    for b in range(256):
        if b in keep:
            table[b] = chr(b)
        else:
            table[b] = chr(256 + extra)
            extra += 1
    return table


class Bpe:
    def __init__(self, path):
        with gzip.open(path, "rt", encoding="utf-8") as f:
            lines = f.read().split("\n")
        pairs = [tuple(line.split()) for line in lines[1 : 1 + 49152 - 256 - 2]]
        self.byte_chars = byte_table()
        # Vocabulary order is by code point: the bytes that print as themselves, then the rest.
        symbols = sorted(self.byte_chars.values())
        symbols += [s + "</w>" for s in symbols]
        symbols += ["".join(p) for p in pairs]
        symbols += ["<|startoftext|>", "<|endoftext|>"]
        self.ids = {s: i for i, s in enumerate(symbols)}
        self.rank = {p: r for r, p in enumerate(pairs)}
        self.pattern = regex.compile(
            r"<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]"
            r"|[^\s\p{L}\p{N}]+",
            regex.IGNORECASE,
        )

    def word(self, piece):
        if piece in ("<|startoftext|>", "<|endoftext|>"):
            return [self.ids[piece]]
        parts = [self.byte_chars[b] for b in piece.encode("utf-8")]
        parts[-1] += "</w>"
        while len(parts) > 1:
            ranked = [
                (self.rank.get((parts[k], parts[k + 1]), None), k) for k in range(len(parts) - 1)
            ]
            ranked = [r for r in ranked if r[0] is not None]
            if not ranked:
                break
            rank = min(r for r, _ in ranked)
            k0 = min(k for r, k in ranked if r == rank)
            first, second = parts[k0], parts[k0 + 1]
            merged, k = [], 0
            while k < len(parts):
                if k + 1 < len(parts) and parts[k] == first and parts[k + 1] == second:
                    merged.append(first + second)
                    k += 2
                else:
                    merged.append(parts[k])
                    k += 1
            parts = merged
        return [self.ids[p] for p in parts]

    def encode(self, text):
        text = html.unescape(html.unescape(text)).strip()
        text = regex.sub(r"\s+", " ", text).strip().lower()
        out = []
        for piece in self.pattern.findall(text):
            out += self.word(piece)
        return out

    def tokenize(self, text, context=77):
        ids = [49406] + self.encode(text) + [49407]
        if len(ids) > context:
            ids = ids[:context]
            ids[-1] = 49407
        return ids + [0] * (context - len(ids))


def token_cases():
    templates = json.loads((DATA / "openai_imagenet_templates.json").read_text())
    strings = [
        "a photo of a cat.",
        "",
        "   ",
        "a blue stuffed cow",
        "2 chairs",
        "it's a dog's life, isn't it? we're here, they've gone, I'm sure you'll see, he'd go",
        "A Photo Of A TV Monitor",
        "SHOUTING CAPS AND MiXeD cAsE",
        "  extra   whitespace\tand\nnewlines  ",
        "Tom &amp; Jerry",
        "&lt;b&gt;bold&lt;/b&gt; &quot;quoted&quot;",
        "double escaped &amp;amp; and &amp;lt;",
        "numeric &#65;&#66;&#x43; &#233;t&#xE9; &#x1F600;",
        "no semicolon &amp and &copy 2021 &ampfoo; &unknown; & alone",
        "caf\u00e9 cr\u00e8me br\u00fbl\u00e9e",
        "\u00c9COLE \u00dcBER STRA\u00dfE \u00c5NGSTR\u00d6M",
        "\u0141\u00f3d\u017a \u017b\u00f3\u0142w \u0160koda \u010cesk\u00fd",
        "emoji \U0001F600\U0001F42E and \u2764\ufe0f",
        "\u65e5\u672c\u8a9e\u306e\u30c6\u30ad\u30b9\u30c8",
        "punctuation!!! ... ??? --- (parens) [brackets] {braces}",
        "numbers 12345 and 3.14159 and 1,000,000",
        "hyphen-ated words and snake_case and camelCase",
        "mr. o'neil's 'quoted' \"double\"",
        "email@example.com http://www.example.com/path?q=1",
        "tab\tseparated\tvalues",
        "nbsp&nbsp;between",
        "<|startoftext|>special<|endoftext|> tokens",
        "potted plant",
        "a photo of a potted plant in a video game.",
        "television monitor, tv",
        "gym equipment",
        "toilet",
        "unbelievably antidisestablishmentarianism supercalifragilisticexpialidocious",
        "$100 #hashtag @mention 50% a+b=c",
        "\u00bfqu\u00e9 tal? \u00a1hola!",
        "\u0391\u0398\u0397\u039d\u0391 \u041c\u041e\u0421\u041a\u0412\u0410",
        "\u039f\u0394\u03a5\u03a3\u03a3\u0395\u03a5\u03a3 \u03a3\u039f\u03a6\u039f\u03a3.",
        "\u0130stanbul \u01c5ungla \u1e9e \u2126 \u212a",
        "edge refs &#0;&#128;&#x9F;&#x110000;&#xD800;&#1; &# &#x; &amp",
        "\x1c separators \x1f inside\x1e words \x1d",
        "mongolian\u180evowel zero\u200bwidth no\u00adbreak\u3000ideographic\u2003em",
        "\x00\x07 controls \x7f\x85 next line",
        "combining e\u0301 and n\u0303",
        " ".join(["long"] * 100),
        " ".join("word%d" % i for i in range(60)),
    ]
    strings += [t.replace("{}", "potted plant") for t in templates]
    return strings


# --------------------------------------------------------------------------------------------
# Image preprocessing

MEAN = np.array([0.48145466, 0.4578275, 0.40821073], dtype=np.float32)
STD = np.array([0.26862954, 0.26130258, 0.27577711], dtype=np.float32)


def synthetic(width, height, seed):
    """Gradients, a few sharp edges and noise: every resize tap matters."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    r = 255.0 * x / max(width - 1, 1)
    g = 255.0 * y / max(height - 1, 1)
    b = 127.5 + 127.5 * np.sin(x * 0.21) * np.cos(y * 0.17)
    img = np.stack([r, g, b], axis=-1)
    img[(x.astype(int) // 16 + y.astype(int) // 16) % 2 == 0] *= 0.5
    img += rng.normal(0.0, 40.0, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def clip_preprocess(img, size):
    """CLIP's Resize(size, BICUBIC), CenterCrop(size), ToTensor, Normalize, on a PIL image."""
    w, h = img.size
    short, long = (w, h) if w <= h else (h, w)
    if short != size:
        new_long = int(size * long / short)  # torchvision truncates
        new_w, new_h = (size, new_long) if w <= h else (new_long, size)
        img = img.resize((new_w, new_h), Image.BICUBIC)
    w, h = img.size
    top = int(round((h - size) / 2.0))
    left = int(round((w - size) / 2.0))
    img = img.crop((left, top, left + size, top + size))
    x = np.asarray(img, dtype=np.uint8).astype(np.float32) / np.float32(255.0)
    x = (x - MEAN) / STD
    return np.ascontiguousarray(x.transpose(2, 0, 1).astype("<f4"))


def preprocess_cases():
    images = {
        "img224": synthetic(224, 224, 1),
        "img640x480": synthetic(640, 480, 2),
        "img97x131": synthetic(97, 131, 3),
    }
    for name, pixels in images.items():
        (HERE / ("preprocess-%s.rgb" % name)).write_bytes(pixels.tobytes())
    cases = [
        ("224to64", "img224", None, 64),
        ("224to224", "img224", None, 224),
        ("640x480to224", "img640x480", None, 224),
        ("97x131to64", "img97x131", None, 64),
        ("region74to224", "img224", (37, 101, 74, 74), 224),
    ]
    out = []
    for name, image, region, size in cases:
        pixels = images[image]
        img = Image.fromarray(pixels, "RGB")
        if region is not None:
            x, y, w, h = region
            img = img.crop((x, y, x + w, y + h))
        result = clip_preprocess(img, size)
        output = "preprocess-%s.f32" % name
        (HERE / output).write_bytes(result.tobytes())
        out.append(
            {
                "name": name,
                "input": "preprocess-%s.rgb" % image,
                "width": int(pixels.shape[1]),
                "height": int(pixels.shape[0]),
                "region": list(region) if region is not None else None,
                "size": size,
                "output": output,
            }
        )
    (HERE / "preprocess-cases.json").write_text(json.dumps(out, indent=1) + "\n")


def main():
    bpe = Bpe(DATA / "bpe_simple_vocab_16e6.txt.gz")
    cases = [{"text": s, "tokens": bpe.tokenize(s)} for s in token_cases()]
    lines = [json.dumps(c, ensure_ascii=True, separators=(",", ":")) for c in cases]
    (HERE / "tokens-reference.json").write_text("[\n" + ",\n".join(lines) + "\n]\n")
    preprocess_cases()


if __name__ == "__main__":
    main()
