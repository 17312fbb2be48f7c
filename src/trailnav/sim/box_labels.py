"""Box labels from exact label maps, drawn the way a person labels a frame with rectangles.

The synthetic garden datasets (:mod:`~trailnav.sim.dataset`) carry box labels like the paper's
garden set: :func:`trail_boxes` puts axis-aligned rectangles fully inside the trail, covering
5-50 % of the image by default, by :func:`mask_boxes` (greedy: the largest rectangle inside
what is left of a mask, on a coarse grid, until a random coverage target is reached;
:func:`largest_rectangle` finds it), and :func:`negative_boxes` adds the optional boxes on
grass and sky.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE

__all__ = ["largest_rectangle", "mask_boxes", "negative_boxes", "trail_boxes"]


def largest_rectangle(mask: npt.NDArray[np.bool_]) -> tuple[int, int, int, int]:
    """The largest axis-aligned all-True rectangle of a boolean (H, W) mask.

    Returns:
        ``(row0, col0, row1, col1)`` with exclusive ends; ``(0, 0, 0, 0)`` when all False.

    Example:
        >>> m = np.array([[0, 1, 1, 0], [1, 1, 1, 0], [0, 1, 1, 1]], bool)
        >>> largest_rectangle(m)
        (0, 1, 3, 3)
    """
    h, w = mask.shape
    heights = np.zeros(w + 1, np.int64)  # column run lengths ending at the current row
    best, best_rect = 0, (0, 0, 0, 0)
    for r in range(h):
        heights[:w] = np.where(mask[r], heights[:w] + 1, 0)
        if best >= int(heights.max()) * w:
            continue  # cannot beat the best from this row
        hl = heights.tolist()
        stack: list[int] = []
        for c in range(w + 1):
            hc = hl[c]
            start = c
            while stack and hl[stack[-1]] >= hc:
                top = stack.pop()
                left = stack[-1] + 1 if stack else 0
                area = hl[top] * (c - left)
                if area > best:
                    best = area
                    best_rect = (r + 1 - hl[top], left, r + 1, c)
                start = top
            del start
            stack.append(c)
    return best_rect


def mask_boxes(
    mask: npt.NDArray[np.bool_],
    rng: np.random.Generator,
    *,
    min_fraction: float = 0.05,
    max_fraction: float = 0.5,
    max_boxes: int = 4,
    min_box_fraction: float = 0.01,
    cell_px: int = 4,
    margin_px: int = 1,
) -> list[tuple[int, int, int, int]]:
    """Rectangles inside the True pixels of ``mask``, like a person labelling with boxes.

    Greedy: the largest rectangle inside the mask (on a ``cell_px`` grid, at least
    ``margin_px`` inside its edge), then the largest in what is left, ... until the coverage
    reaches a random target in [min(max(min_fraction, 0.1), max_fraction), max_fraction] or
    ``max_boxes`` are drawn; boxes under ``min_box_fraction`` of the image are not drawn. If
    they would cover more than ``max_fraction``, the last box is shrunk about its centre.

    Args:
        mask: (H, W) the pixels boxes may cover.
        rng: draws the coverage target.
        min_fraction, max_fraction: wanted coverage of the image.
        max_boxes: most boxes.
        min_box_fraction: smallest box drawn, as a fraction of the image.
        cell_px: box corners lie on this grid (speed).
        margin_px: distance kept from the mask's edge.

    Returns:
        Boxes ``(x0, y0, x1, y1)`` in integer pixel coordinates (exclusive ends: the box covers
        pixel columns x0..x1-1), disjoint and inside the mask; empty when they would cover
        less than ``min_fraction``.
    """
    h, w = mask.shape
    inside = mask.astype(bool)
    if margin_px > 0:
        k = np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8)
        inside = cv2.erode(inside.view(np.uint8), k, borderType=cv2.BORDER_REPLICATE).astype(bool)
    hc, wc = h // cell_px, w // cell_px
    blocks = inside[: hc * cell_px, : wc * cell_px].reshape(hc, cell_px, wc, cell_px)
    cells = np.asarray(blocks.all(axis=(1, 3)), dtype=bool)  # (hc, wc): cells fully inside
    total = float(h * w)
    target = float(rng.uniform(min(max(min_fraction, 0.1), max_fraction), max_fraction))
    min_box = min_box_fraction * total
    boxes: list[tuple[int, int, int, int]] = []
    covered = 0.0
    while len(boxes) < max_boxes and covered < target:
        r0, c0, r1, c1 = largest_rectangle(cells)
        area = float((r1 - r0) * (c1 - c0) * cell_px * cell_px)
        if area < min_box:
            break
        cells[r0:r1, c0:c1] = False
        box = (c0 * cell_px, r0 * cell_px, c1 * cell_px, r1 * cell_px)
        if covered + area > max_fraction * total:  # shrink about the centre to fit
            f = math.sqrt(max(max_fraction * total - covered, 0.0) / area)
            bw, bh = (box[2] - box[0]) * f, (box[3] - box[1]) * f
            cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
            box = (
                math.ceil(cx - bw / 2),
                math.ceil(cy - bh / 2),
                math.floor(cx + bw / 2),
                math.floor(cy + bh / 2),
            )
            area = float(max(box[2] - box[0], 0) * max(box[3] - box[1], 0))
            if area < min_box:
                break
        boxes.append(box)
        covered += area
    if covered < min_fraction * total:
        return []
    return boxes


def trail_boxes(
    labels: npt.NDArray[np.uint8],
    rng: np.random.Generator,
    *,
    min_fraction: float = 0.05,
    max_fraction: float = 0.5,
    max_boxes: int = 4,
) -> list[tuple[int, int, int, int]]:
    """Path boxes: :func:`mask_boxes` on the traversable pixels of an exact label (H, W).

    Example:
        >>> lab = np.ones((48, 64), np.uint8)
        >>> lab[24:, 16:48] = 0  # a trail in the lower middle
        >>> boxes = trail_boxes(lab, np.random.default_rng(0))
        >>> all(bool((lab[y0:y1, x0:x1] == 0).all()) for x0, y0, x1, y1 in boxes)
        True
    """
    return mask_boxes(
        labels == TRAVERSABLE,
        rng,
        min_fraction=min_fraction,
        max_fraction=max_fraction,
        max_boxes=max_boxes,
    )


def negative_boxes(
    labels: npt.NDArray[np.uint8], rng: np.random.Generator
) -> list[tuple[str, int, int, int, int]]:
    """Optional boxes on grass (``grass``: untraversable) and sky (``sky``), a few % each.

    What a labeller adds in a minute per frame beyond the paper's path boxes: up to two boxes
    on untraversable ground or objects and one on the sky, each at least 1 % of the image.
    """
    out: list[tuple[str, int, int, int, int]] = []
    for name, cls, hi, k in (("grass", UNTRAVERSABLE, 0.25, 2), ("sky", SKY, 0.1, 1)):
        for b in mask_boxes(
            labels == cls, rng, min_fraction=0.01, max_fraction=hi, max_boxes=k, margin_px=2
        ):
            out.append((name, *b))
    return out
