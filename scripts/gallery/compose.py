"""Compose labelled side-by-side panels from pemlight renders (used by scripts/gallery.sh).

usage: compose.py OUT.png TITLE LABEL=IMAGE.png [LABEL=IMAGE.png ...]
Each image is placed left to right under its label; the title goes on top. IMAGE may be
`ANIMATION.gif#K`: frame K of an animated GIF (a turntable recorded by the viewer).
"""
import sys

from PIL import Image, ImageDraw, ImageFont, ImageSequence


def load(path: str) -> Image.Image:
    if "#" in path:
        path, k = path.rsplit("#", 1)
        frames = ImageSequence.Iterator(Image.open(path))
        return [f.convert("RGB") for f in frames][int(k)]
    return Image.open(path).convert("RGB")


def main() -> None:
    out, title, *pairs = sys.argv[1:]
    panels = []
    for pair in pairs:
        label, path = pair.split("=", 1)
        panels.append((label, load(path)))
    font = ImageFont.load_default(size=16)
    pad, head, title_h = 4, 22, 26
    w = sum(im.width for _, im in panels) + pad * (len(panels) + 1)
    h = max(im.height for _, im in panels) + head + title_h + pad * 2
    canvas = Image.new("RGB", (w, h), (24, 24, 24))
    draw = ImageDraw.Draw(canvas)
    draw.text((pad, pad), title, fill=(235, 235, 235), font=font)
    x = pad
    for label, im in panels:
        draw.text((x, title_h + pad), label, fill=(235, 235, 235), font=font)
        canvas.paste(im, (x, title_h + head + pad))
        x += im.width + pad
    tmp = out + ".partial.png"
    canvas.save(tmp, optimize=True)
    import os

    os.replace(tmp, out)


if __name__ == "__main__":
    main()
