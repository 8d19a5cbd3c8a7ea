"""Recompress the images under docs/ so that each stays under the size limit of tests/test_docs.py.

    .venv/bin/python tools/compress_images.py [PATH ...]     # default: every PNG and GIF in docs/

Run it after a command that writes figures into docs/ (``spinewalk reproduce --out
docs/reproduction``, ``spinewalk study report --out docs/...``, ``bench/...py --figures docs``).
PNGs are quantized to at most 256 colours and saved with zlib's best compression. GIFs are put on
one shared palette of ``--gif-colors`` colours and, while still above ``--gif-target`` bytes, keep
every second, third, ... frame (the frame duration grows to match, so they play at the same
speed). A file is replaced only where the result is smaller; a PNG already small enough (``--below``
bytes) or a GIF already at its target is left as it is, so a second run changes nothing.
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path

from PIL import Image, ImageSequence

DOCS = Path(__file__).resolve().parents[1] / "docs"


def png_bytes(path: Path) -> bytes:
    """The PNG at ``path`` with at most 256 colours (no dithering: flat plot colours stay flat)."""
    im = Image.open(path)
    if im.mode in ("RGBA", "LA") and im.getchannel("A").getextrema() == (255, 255):
        im = im.convert("RGB")
    if im.mode == "RGBA":
        q = im.quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    else:
        q = im.convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT,
                                       dither=Image.Dither.NONE)
    buf = io.BytesIO()
    q.save(buf, "PNG", optimize=True)
    return buf.getvalue()


def gif_bytes(path: Path, step: int, colors: int) -> bytes:
    """The GIF at ``path`` with every ``step``-th frame on one shared palette."""
    im = Image.open(path)
    duration = im.info.get("duration", 50)
    frames = [f.convert("RGB") for i, f in enumerate(ImageSequence.Iterator(im)) if i % step == 0]
    w, h = frames[0].size
    # One palette for all frames, from a strip of them side by side.
    strip = Image.new("RGB", (w * len(frames[::4]), h))
    for i, f in enumerate(frames[::4]):
        strip.paste(f, (i * w, 0))
    palette = strip.quantize(colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    buf = io.BytesIO()
    out[0].save(buf, "GIF", save_all=True, append_images=out[1:], duration=duration * step,
                loop=im.info.get("loop", 0), optimize=True, disposal=1)
    return buf.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="*", type=Path)
    ap.add_argument("--below", type=int, default=60_000,
                    help="leave images smaller than this many bytes as they are")
    ap.add_argument("--gif-target", type=int, default=300_000)
    ap.add_argument("--gif-colors", type=int, default=64)
    args = ap.parse_args()
    paths = args.paths or sorted([*DOCS.rglob("*.png"), *DOCS.rglob("*.gif")])
    for path in paths:
        before = path.stat().st_size
        if before < (args.gif_target if path.suffix == ".gif" else args.below):
            continue
        if path.suffix == ".gif":
            step = 1
            data = gif_bytes(path, step, args.gif_colors)
            while len(data) > args.gif_target and step < 8:
                step += 1
                data = gif_bytes(path, step, args.gif_colors)
        else:
            data = png_bytes(path)
        if len(data) < before:
            path.write_bytes(data)
            print(f"{path}: {before // 1024} KB -> {len(data) // 1024} KB")
        else:
            print(f"{path}: {before // 1024} KB, kept (recompressed: {len(data) // 1024} KB)")


if __name__ == "__main__":
    main()
