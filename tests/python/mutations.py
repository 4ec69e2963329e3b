"""Seeded mutations of a file's bytes, shared by the mutation tests and the
atheris harnesses: truncation, dropped and duplicated lines, flipped bytes,
absurd counts and numbers, and (for gplvm_ik files) wrong magic, versions
and payload edits behind a recomputed checksum."""

from __future__ import annotations

import re
import struct

import numpy as np

ABSURD = ["-1", "0", "1e308", "-1e308", "inf", "nan", "99999999999", "1e-320", "-0", "3.5", "abc", ""]


def fnv1a64(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def text_mutations(text: str, rng: np.random.Generator, n: int):
    """n mutated versions of a text file (BVH)."""
    lines = text.splitlines(keepends=True)
    numbers = [m.span() for m in re.finditer(r"-?\d+(\.\d+)?(e-?\d+)?", text)]
    out = []
    for _ in range(n):
        kind = rng.integers(7)
        if kind == 0:  # truncation
            out.append(text[: rng.integers(len(text))])
        elif kind == 1:  # dropped lines
            keep = rng.random(len(lines)) > rng.uniform(0.01, 0.2)
            out.append("".join(line for line, k in zip(lines, keep) if k))
        elif kind == 2:  # duplicated lines
            i = rng.integers(len(lines))
            out.append("".join(lines[:i + 1] + [lines[i]] * int(rng.integers(1, 4)) + lines[i + 1:]))
        elif kind == 3:  # flipped bytes
            b = bytearray(text.encode())
            for i in rng.integers(len(b), size=int(rng.integers(1, 8))):
                b[i] ^= 1 << int(rng.integers(8))
            out.append(b.decode("utf-8", errors="replace"))
        elif kind == 4:  # an absurd number somewhere
            a, e = numbers[rng.integers(len(numbers))]
            out.append(text[:a] + ABSURD[rng.integers(len(ABSURD))] + text[e:])
        elif kind == 5:  # absurd frame count or frame time
            key = "Frames:" if rng.random() < 0.5 else "Frame Time:"
            out.append(re.sub(rf"{key}\s*\S+", f"{key} {ABSURD[rng.integers(len(ABSURD))]}", text))
        else:  # shuffled keywords
            words = ["ROOT", "JOINT", "End Site", "OFFSET", "CHANNELS", "{", "}", "MOTION", "HIERARCHY"]
            i = rng.integers(len(lines))
            out.append("".join(lines[:i] + [words[rng.integers(len(words))] + "\n"] + lines[i:]))
    return out


def binary_mutations(data: bytes, rng: np.random.Generator, n: int):
    """n mutated versions of a gplvm_ik file (magic, version, kind, size,
    payload, checksum): most keep a valid checksum so the record parser is
    reached."""
    head, payload = data[:24], data[24:-8]
    out = []
    for _ in range(n):
        kind = rng.integers(6)
        if kind == 0:
            out.append(data[: rng.integers(len(data))])
        elif kind == 1:  # wrong magic
            b = bytearray(data)
            b[rng.integers(8)] ^= 0xFF
            out.append(bytes(b))
        elif kind == 2:  # wrong version
            out.append(data[:8] + struct.pack("<I", int(rng.integers(2, 1000))) + data[12:])
        else:  # payload edits behind a valid checksum
            p = bytearray(payload)
            if kind == 3:  # flipped bytes
                for i in rng.integers(len(p), size=int(rng.integers(1, 6))):
                    p[i] ^= 1 << int(rng.integers(8))
            elif kind == 4:  # an absurd 8-byte field (a count or a double)
                i = int(rng.integers(0, max(1, len(p) - 8)))
                v = [2 ** 63 - 1, 2 ** 40, 0, 1, 2 ** 64 - 1]
                doubles = [float("nan"), float("inf"), -1.0, 1e308, 0.0]
                if rng.random() < 0.5:
                    p[i:i + 8] = struct.pack("<Q", v[rng.integers(len(v))])
                else:
                    p[i:i + 8] = struct.pack("<d", doubles[rng.integers(len(doubles))])
            else:  # truncated or extended payload
                p = p[: rng.integers(len(p))] if rng.random() < 0.5 else p + bytes(rng.integers(256, size=16))
            p = bytes(p)
            out.append(head[:16] + struct.pack("<Q", len(p)) + p + struct.pack("<Q", fnv1a64(p)))
    return out
