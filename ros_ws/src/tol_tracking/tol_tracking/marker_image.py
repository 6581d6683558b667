"""Print-ready PNG of an ArUco marker: ``ros2 run tol_tracking aruco_marker ID --size M``.

    ros2 run tol_tracking aruco_marker 0 --size 0.15 --out reference.png
    ros2 run tol_tracking aruco_marker 1 --size 0.065 --out core.png

The black square is ``--size`` metres a side when printed at 100 % ("actual size"): the PNG
carries its resolution (pHYs), about ``--dpi``, adjusted so the square is a whole number of
pixels per cell. Around it a white margin of ``--margin`` cells (the detector needs one);
the marker is upright as written: its x axis points to the image's right-hand edge, its y
axis to the top edge. Measure the printed black square: the tracker's sizes must be right.
"""

from __future__ import annotations

import argparse
import struct
import sys
import zlib
from pathlib import Path

import cv2
import numpy as np

from tol_tracking.aruco import DICTIONARIES, dictionary_size

INCH = 0.0254


def marker_png(marker_id: int, size_m: float, dictionary: str = "DICT_4X4_50",
               dpi: float = 300.0, margin_cells: float = 1.0) -> tuple[bytes, dict]:
    """The PNG bytes and what they hold (pixels per cell, resolution, image size)."""
    aruco = cv2.aruco.getPredefinedDictionary(DICTIONARIES[dictionary])
    cells = aruco.markerSize + 2
    ppc = max(1, round(size_m / INCH * dpi / cells))
    image = cv2.aruco.generateImageMarker(aruco, marker_id, cells * ppc)
    margin = round(margin_cells * ppc)
    image = cv2.copyMakeBorder(image, margin, margin, margin, margin, cv2.BORDER_CONSTANT,
                               value=255)
    ok, encoded = cv2.imencode(".png", image)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    per_metre = cells * ppc / size_m
    png = _with_resolution(encoded.tobytes(), per_metre)
    return png, {"cells": cells, "pixels_per_cell": ppc, "dpi": per_metre * INCH,
                 "pixels": image.shape[0]}


def _with_resolution(png: bytes, pixels_per_metre: float) -> bytes:
    """``png`` with a pHYs chunk (its print resolution) right after the IHDR chunk."""
    ppm = int(round(pixels_per_metre))
    body = b"pHYs" + struct.pack(">IIB", ppm, ppm, 1)
    chunk = struct.pack(">I", 9) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    end_of_ihdr = 8 + 4 + 4 + 13 + 4
    return png[:end_of_ihdr] + chunk + png[end_of_ihdr:]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="aruco_marker", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("id", type=int, help="marker id (the tracker: core 1, reference 0)")
    parser.add_argument("--size", type=float, required=True,
                        help="side of the black square in metres (core 0.065, reference 0.15)")
    parser.add_argument("--dictionary", default="DICT_4X4_50")
    parser.add_argument("--dpi", type=float, default=300.0, help="about (default 300)")
    parser.add_argument("--margin", type=float, default=1.0, help="white margin, in cells")
    parser.add_argument("--out", default=None, help="PNG file (default marker<ID>.png)")
    args = parser.parse_args(argv)
    if args.dictionary not in DICTIONARIES:
        parser.error(f"--dictionary: must be one of cv2.aruco's DICT_*, got {args.dictionary!r}")
    count = dictionary_size(args.dictionary)
    if not 0 <= args.id < count:
        parser.error(f"id: must be 0 to {count - 1} in {args.dictionary}, got {args.id}")
    if not (np.isfinite(args.size) and args.size > 0):
        parser.error(f"--size: must be > 0 metres, got {args.size}")
    if not (np.isfinite(args.dpi) and args.dpi > 0) or not args.margin >= 0:
        parser.error("--dpi must be > 0 and --margin >= 0")
    png, info = marker_png(args.id, args.size, args.dictionary, args.dpi, args.margin)
    out = Path(args.out or f"marker{args.id}.png")
    out.write_bytes(png)
    print(f"{out}: {args.dictionary} marker {args.id}, black square {args.size * 1000:g} mm "
          f"({info['cells']} x {info['cells']} cells of {info['pixels_per_cell']} px, "
          f"{info['dpi']:.1f} dpi) with a {args.margin:g}-cell white margin; print at 100 % "
          f"(actual size) and measure the square", file=sys.stderr)


if __name__ == "__main__":
    main()
