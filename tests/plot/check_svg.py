#!/usr/bin/env python3
"""Checks milltwin's SVG pictures the way a reader sees them.

For each SVG given (or found in a folder given):
  - it is well-formed XML with a width and height;
  - it renders: rsvg-convert turns it into a PNG of that size, and the PNG is not blank
    (a share of its pixels is not white);
  - every axis has a label and at least two ticks, and its ticks are round numbers: on a
    linear axis equally spaced by a step of 1, 2 or 5 x 10^k, each a whole multiple of the
    step; on a logarithmic axis each is 1, 2 or 5 x 10^k; the text of a tick says its value.
  --contains FILE=TEXT checks that the file (by name) holds TEXT.
  --png-dir DIR keeps the rendered PNGs there (a test artefact).
Exit 0 when every check passes; 1 with one line per failure otherwise.
Standard library only (zlib for the PNG), plus the rsvg-convert program.
"""
import argparse
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zlib

SVG = "{http://www.w3.org/2000/svg}"
SUPER = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")


def png_pixels(path):
    """(width, height, share of non-white pixels) of an 8-bit RGB/RGBA PNG."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos, idat, w = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", body[:10])
            if depth != 8 or colour not in (2, 6):
                raise ValueError(f"PNG depth {depth} colour type {colour} not handled")
            bpp = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * bpp
    prev = bytearray(stride)
    ink = 0
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):  # PNG filters (RFC 2083, 6)
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        for x in range(0, stride, bpp):
            if bpp == 4 and line[x + 3] == 0:
                continue
            if line[x] < 235 or line[x + 1] < 235 or line[x + 2] < 235:
                ink += 1
        prev = line
    return w, h, ink / float(w * h)


def label_value(text):
    """The number a tick's text says: '0.05', '16000', '10⁻³', '2×10⁵', '-1.5'."""
    t = text.strip().replace("−", "-")
    m = re.fullmatch(r"(-?)(?:([0-9.]+)×)?10([⁰¹²³⁴⁵⁶⁷⁸⁹⁻]+)", t)
    if m:
        mant = float(m.group(2)) if m.group(2) else 1.0
        return (-mant if m.group(1) else mant) * 10.0 ** int(m.group(3).translate(SUPER))
    return float(t)


def is_125(v):
    """v = m x 10^k, m in {1, 2, 5}."""
    if v <= 0:
        return False
    k = math.floor(math.log10(v) + 1e-9)
    m = v / 10 ** k
    return any(abs(m - c) < 1e-6 * c for c in (1, 2, 5, 10))


def check_ticks(values, where):
    errs = []
    if len(values) < 2:
        return [f"{where}: {len(values)} tick(s), want at least 2"]
    d = [b - a for a, b in zip(values, values[1:])]
    equal = all(abs(x - d[0]) <= 1e-6 * abs(d[0]) for x in d) and d[0] > 0
    if equal:
        step = d[0]
        if not is_125(step):
            errs.append(f"{where}: tick step {step:g} is not 1, 2 or 5 x 10^k (ticks {values})")
        for v in values:
            q = v / step
            if abs(q - round(q)) > 1e-6:
                errs.append(f"{where}: tick {v:.12g} is not a multiple of the step {step:g}")
    else:  # a logarithmic axis
        for v in values:
            if not is_125(v):
                errs.append(f"{where}: tick {v:.12g} is neither on an equal step nor 1, 2, 5 x 10^k (ticks {values})")
        if any(b <= a for a, b in zip(values, values[1:])):
            errs.append(f"{where}: ticks not increasing: {values}")
    return errs


def check_file(path, png_dir, contains):
    errs = []
    name = os.path.basename(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        return [f"{path}: not well-formed XML: {e}"]
    if root.tag != SVG + "svg":
        return [f"{path}: root element is {root.tag}, not svg"]
    w, h = float(root.get("width", 0)), float(root.get("height", 0))
    if not (w > 0 and h > 0):
        errs.append(f"{path}: no width/height")
    text = open(path, encoding="utf-8").read()
    for want in contains.get(name, []):
        if want not in text:
            errs.append(f"{path}: does not contain {want!r}")
    # axes: every group holding ticks is one panel
    panels = 0
    for g in root.iter(SVG + "g"):
        ticks = [t for t in g if t.tag == SVG + "text" and "tick" in (t.get("class") or "").split()]
        if not ticks:
            continue
        panels += 1
        for axis in ("x", "y"):
            ts = [t for t in ticks if axis in t.get("class").split()]
            values = [float(t.get("data-value")) for t in ts]
            where = f"{path}: panel {panels} {axis} axis"
            errs += check_ticks(values, where)
            for t, v in zip(ts, values):
                try:
                    said = label_value(t.text or "")
                except ValueError:
                    errs.append(f"{where}: tick text {t.text!r} is not a number")
                    continue
                if abs(said - v) > 1e-9 * max(abs(v), 1e-300) and not (v == 0 and said == 0):
                    errs.append(f"{where}: tick text {t.text!r} says {said:g}, the tick is at {v:.12g}")
    labels = [t for t in root.iter(SVG + "text") if "axis-label" in (t.get("class") or "")]
    if panels and len(labels) < 2 * panels:
        errs.append(f"{path}: {len(labels)} axis labels for {panels} panels")
    for t in labels:
        if not (t.text or "").strip():
            errs.append(f"{path}: an empty axis label")
        elif "," not in t.text and not t.text.endswith(")"):
            errs.append(f"{path}: axis label {t.text!r} names no unit (', UNIT')")
    # render it
    out = os.path.join(png_dir, os.path.splitext(name)[0] + ".png")
    r = subprocess.run(["rsvg-convert", "-f", "png", "-o", out, path], capture_output=True, text=True)
    if r.returncode != 0:
        errs.append(f"{path}: rsvg-convert failed ({r.returncode}): {r.stderr.strip()}")
        return errs
    pw, ph = struct.unpack(">II", open(out, "rb").read()[16:24])
    if (pw, ph) != (round(w), round(h)):
        errs.append(f"{path}: rendered {pw}x{ph}, the SVG says {w:g}x{h:g}")
    # the ink is counted on a smaller rendering (pure Python decodes slowly)
    small = out[:-4] + ".small.png"
    r = subprocess.run(["rsvg-convert", "-z", "0.4", "-f", "png", "-o", small, path], capture_output=True, text=True)
    if r.returncode != 0:
        errs.append(f"{path}: rsvg-convert -z 0.4 failed ({r.returncode}): {r.stderr.strip()}")
        return errs
    _, _, ink = png_pixels(small)
    os.remove(small)
    if ink < 0.01:
        errs.append(f"{path}: rendered almost blank ({100 * ink:.2f} % of the pixels not white)")
    return errs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--png-dir")
    ap.add_argument("--contains", action="append", default=[], metavar="FILE=TEXT")
    ap.add_argument("--min-files", type=int, default=1)
    a = ap.parse_args()
    if shutil.which("rsvg-convert") is None:
        print("check_svg: rsvg-convert not found (Debian package librsvg2-bin; scripts/deps.sh)", file=sys.stderr)
        return 1
    contains = {}
    for c in a.contains:
        f, _, t = c.partition("=")
        contains.setdefault(f, []).append(t)
    files = []
    for p in a.paths:
        if os.path.isdir(p):
            files += sorted(os.path.join(p, f) for f in os.listdir(p) if f.endswith(".svg"))
        else:
            files.append(p)
    errs = []
    if len(files) < a.min_files:
        errs.append(f"{len(files)} SVG files found in {a.paths}, want at least {a.min_files}")
    for f in contains:
        if not any(os.path.basename(x) == f for x in files):
            errs.append(f"{f}: not among the files checked")
    png_dir = a.png_dir or tempfile.mkdtemp(prefix="check_svg_")
    os.makedirs(png_dir, exist_ok=True)
    for f in files:
        errs += check_file(f, png_dir, contains)
    for e in errs:
        print(e)
    print(f"check_svg: {len(files)} files, {len(errs)} problems; PNGs in {png_dir}")
    return 1 if errs else 0


if __name__ == "__main__":
    sys.exit(main())
