#!/usr/bin/env python3
"""Writes the crafted SOG inputs of the robustness campaign (tests/robustness/test_hostile_inputs.cpp)
into this folder. Run once; the files are committed. Standard library only."""
import json, os, struct, zipfile, zlib

HERE = os.path.dirname(os.path.abspath(__file__))

def meta(count, degree=0):
    m = {"version": 2, "count": count,
         "means": {"mins": [-1, -1, -1], "maxs": [1, 1, 1], "files": ["means_l.webp", "means_u.webp"]},
         "scales": {"codebook": [-4.0 + i / 64 for i in range(256)], "files": ["scales.webp"]},
         "quats": {"files": ["quats.webp"]},
         "sh0": {"codebook": [-1.0 + i / 128 for i in range(256)], "files": ["sh0.webp"]}}
    return json.dumps(m).encode()

def vp8l(width, height, payload):
    """A WebP (RIFF + VP8L chunk) whose header says width x height; the bitstream is not valid."""
    bits = (width - 1) | ((height - 1) << 14) | (1 << 28)  # alpha used, version 0
    data = b"\x2f" + struct.pack("<I", bits) + bytes(payload)
    if len(data) % 2: data += b"\0"
    chunk = b"VP8L" + struct.pack("<I", len(data)) + data
    return b"RIFF" + struct.pack("<I", 4 + len(chunk)) + b"WEBP" + chunk

def write_zip(name, entries):
    with zipfile.ZipFile(os.path.join(HERE, name), "w", zipfile.ZIP_DEFLATED) as z:
        for n, data in entries:  # a fixed date: the files are the same at every run
            z.writestr(zipfile.ZipInfo(n, date_time=(2026, 1, 1, 0, 0, 0)), data, zipfile.ZIP_DEFLATED)

def patch_claimed_size(name, entry, claim):
    """Rewrites the uncompressed size of `entry` in its local header and the central directory."""
    path = os.path.join(HERE, name)
    b = bytearray(open(path, "rb").read())
    n = entry.encode()
    # (signature, offset of the name's length, offset of the name, offset of the uncompressed size)
    for sig, name_len, name_at, size_at in ((b"PK\x03\x04", 26, 30, 22), (b"PK\x01\x02", 28, 46, 24)):
        at = b.find(sig)
        while at >= 0:
            nlen = struct.unpack_from("<H", b, at + name_len)[0]
            if bytes(b[at + name_at:at + name_at + nlen]) == n: struct.pack_into("<I", b, at + size_at, claim)
            at = b.find(sig, at + 4)
    open(path, "wb").write(bytes(b))

small = vp8l(4, 4, b"\0" * 16)
images = ["means_l.webp", "means_u.webp", "quats.webp", "scales.webp", "sh0.webp"]
# 1. The zip directory claims a 2 GiB meta.json over a few hundred bytes.
write_zip("claims_2gib_meta.sog", [("meta.json", meta(16))] + [(i, small) for i in images])
patch_claimed_size("claims_2gib_meta.sog", "meta.json", (1 << 31) - 1)
# 2. A valid meta.json; the first image's entry claims 2 GiB over a few bytes of deflate.
write_zip("claims_2gib_image.sog", [("meta.json", meta(16))] + [(i, small) for i in images])
patch_claimed_size("claims_2gib_image.sog", "means_l.webp", (1 << 31) - 2)
# 3. Enormous but plausible: 2^28 Gaussians over five 16384^2 images (headers; 40 KB each, which
#    deflate shrinks to a few hundred bytes): gigabytes once decoded.
big = vp8l(16384, 16384, b"\0" * 40000)
write_zip("enormous.sog", [("meta.json", meta(1 << 28))] + [(i, big) for i in images])
