"""Test vectors for HDL test benches: every stage of the reference model as raw and hex files.

For each stage ``NN_name`` two files hold the same values, row-major (row 0 first, left to
right): ``.raw`` little-endian binary (``u8``: one byte per value; ``u32``: four bytes;
``rgb24``: three bytes B, G, R), and ``.hex`` one value per line, fixed width, no prefix, as
Verilog ``$readmemh`` reads it (``u8``: 2 digits; ``u32``: 8; ``rgb24``: 6 digits ``RRGGBB``).
``objects.csv`` lists the objects in canonical order; ``manifest.json`` gives each file's shape
and format and the pipeline parameters. See docs/detector.md.
"""

from __future__ import annotations

import csv
import json
import logging
from dataclasses import asdict
from pathlib import Path

import numpy as np

from zynq.pl.objects import COLUMNS
from zynq.pl.params import (GAUSS_SHIFT, GAUSS_TAPS, GREY_SHIFT, GREY_WEIGHTS_BGR, WEIGHT_BITS,
                            PipelineParams)
from zynq.pl.reference import ReferencePipeline, ReferenceStages

logger = logging.getLogger(__name__)

_DIGITS = {"u8": 2, "u32": 8, "rgb24": 6}


_HEX_DIGITS = np.frombuffer(b"0123456789abcdef", dtype=np.uint8)


def _hex_lines(values: np.ndarray, digits: int) -> bytes:
    """``digits`` lower-case hex digits and a newline per value, vectorised."""
    values = values.astype(np.uint64)
    text = np.empty((values.size, digits + 1), dtype=np.uint8)
    for k in range(digits):
        text[:, k] = _HEX_DIGITS[(values >> np.uint64(4 * (digits - 1 - k))) & np.uint64(15)]
    text[:, digits] = ord("\n")
    return text.tobytes()


def _write_stage(out: Path, name: str, values: np.ndarray, fmt: str) -> dict[str, object]:
    if fmt == "rgb24":
        raw = np.ascontiguousarray(values, dtype=np.uint8).tobytes()
        b, g, r = (values[..., i].astype(np.uint32) for i in range(3))
        flat = ((r << 16) | (g << 8) | b).ravel()
        shape = list(values.shape[:2])
    else:
        dtype = np.dtype("<u4") if fmt == "u32" else np.dtype(np.uint8)
        raw = np.ascontiguousarray(values, dtype=dtype).tobytes()
        flat = values.ravel()
        shape = list(values.shape)
    (out / f"{name}.raw").write_bytes(raw)
    (out / f"{name}.hex").write_bytes(_hex_lines(flat, _DIGITS[fmt]))
    return {"name": name, "shape_rows_cols": shape, "format": fmt}


def write_vectors(frame: np.ndarray, out_dir: str | Path,
                  params: PipelineParams | None = None) -> ReferenceStages:
    """Run the reference model on ``frame`` and write every stage into ``out_dir``."""
    params = params or PipelineParams()
    stages = ReferencePipeline(params).run(frame)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [_write_stage(out, "00_input", frame, "rgb24" if frame.ndim == 3 else "u8")]
    for index, (name, fmt) in enumerate((
            ("grey", "u8"), ("blurred", "u8"), ("block_min", "u8"), ("block_max", "u8"),
            ("block_threshold", "u8"), ("threshold", "u8"), ("binary", "u8"),
            ("labels", "u32")), start=1):
        written.append(_write_stage(out, f"{index:02d}_{name}", getattr(stages, name), fmt))
    with open(out / "objects.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(("index",) + COLUMNS + ("cx", "cy"))
        for i, obj in enumerate(stages.objects()):
            writer.writerow((i, *(int(v) for v in stages.table[i]),
                             f"{obj.cx:.6f}", f"{obj.cy:.6f}"))
    manifest = {
        "width": int(frame.shape[1]), "height": int(frame.shape[0]),
        "params": asdict(params),
        "fixed_point": {"grey_weights_bgr": GREY_WEIGHTS_BGR, "grey_shift": GREY_SHIFT,
                        "gauss_taps": GAUSS_TAPS, "gauss_shift": GAUSS_SHIFT,
                        "weight_bits": WEIGHT_BITS},
        "files": written, "objects": len(stages.table),
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    logger.info("wrote %d stages and %d objects to %s", len(written), len(stages.table), out)
    return stages
