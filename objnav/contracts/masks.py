"""Instance masks on the wire: COCO-style uncompressed run-length encoding, row-major.

A mask covers the whole frame it was detected in. Its pixels are read in **row-major** order
(row 0 left to right, then row 1, ...: the order of ``array.ravel()`` in numpy; COCO's own RLE
is column-major, the only difference). ``counts`` alternate runs of background and foreground
pixels, **starting with background** (a first count of 0 when pixel (0, 0) is foreground), and
sum to ``height * width``; objnav's encoder always ends with a background run (0 when the last
pixel is foreground), decoders accept either ending. Example: a 2 x 3 frame whose pixels (0, 2)
and (1, 0) are the object is ``{"size_hw_px": [2, 3], "counts": [2, 2, 2]}``
(pixels 2 and 3 in row-major order).

Only the shape of the fields is checked here; whether a mask fits its frame (size, counts that
sum to the frame, at least one pixel) is checked where masks enter (the mapper's
``POST .../detections``, :func:`objnav.masks.mask_problem`), with an error code naming the problem.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

MAX_MASK_SIDE_PX = 4096
"""Largest side of a mask (the largest camera side the contracts accept)."""
MAX_MASK_RUNS = 100_000
"""Most counts of one mask: an outline of about 50,000 row segments; a 640 x 480 instance of
ground truth needs 2 per row it covers (measured: docs/detector.md)."""
MAX_RUN_PX = MAX_MASK_SIDE_PX * MAX_MASK_SIDE_PX

RunLength = Annotated[int, Field(ge=0, le=MAX_RUN_PX)]


class MaskRLE(BaseModel):
    """An instance mask: uncompressed RLE over the frame's pixels in row-major order."""

    model_config = ConfigDict(frozen=True)

    size_hw_px: tuple[
        Annotated[int, Field(ge=1, le=MAX_MASK_SIDE_PX)], Annotated[int, Field(ge=1, le=MAX_MASK_SIDE_PX)]
    ] = Field(description="Height and width of the frame the mask covers (pixels).")
    counts: list[RunLength] = Field(
        min_length=1,
        max_length=MAX_MASK_RUNS,
        description="Alternating run lengths, background first, row-major; they sum to height x width.",
    )
