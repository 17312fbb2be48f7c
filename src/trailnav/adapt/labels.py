"""Labels of one frame from the walk: the footprint, grown to the trail's edges by appearance.

The rules, in order (class ids as everywhere in trailnav: 0 traversable, 1 untraversable,
2 sky, 255 ignore):

1. **Footprint**: ground within ``footprint_width_m / 2`` of the path the body walked later,
   between ``near_m`` and ``far_m`` along it, is traversable.
2. **Seeds**: SLIC superpixels at least ``seed_cover`` covered by the footprint are traversable.
3. **Beside reference**: the ground ``beside_min_m`` to ``beside_max_m`` from the path (up to
   ``beside_ahead_m`` beyond ``far_m`` along it), each superpixel's part of it with at least
   ``beside_min_px`` pixels one sample of what is not trail (the trail is assumed narrower than
   twice ``beside_min_m``).
4. **Growth**: a superpixel next to the traversable region joins it when its appearance (mean
   CIELAB colour and the spread of its lightness, see :func:`appearance_distance`) is within
   ``grow_distance`` of a seed's and at most ``trail_ratio`` times its distance to the beside
   reference (the ``beside_neighbours``-th nearest sample), and all its ground lies within
   ``max_lateral_m`` of the path (below the horizon). A two-class nearest-model test: on a
   trail that looks like the grass, a superpixel as close to the grass as to the footprint
   stays ignore.
5. **Band beside the trail**: a superpixel off the footprint and the grown trail whose distance
   to the beside reference is at most ``beside_ratio`` times its distance to the seeds (and
   that is at least ``band_distance`` from them) is untraversable up to ``beside_max_m`` from
   the path, in frames where the beside reference and the footprint look different at all (the
   median beside sample at least ``separation_distance`` from the seeds). Rules 3 to 5 need
   ``min_beside`` samples; with fewer, growth is by distance alone and there is no band.
6. **Far ground and objects**: pixels the model calls untraversable with confidence >=
   ``model_confidence`` farther than ``far_lateral_m`` from the path (where the path is known,
   or clearly above the horizon) are untraversable.
   Untraversable pixels of rules 5 and 6 keep ``edge_gap_px`` from the trail, and each must
   itself (its 5x5 neighbourhood) be farther than ``grow_distance`` from the seeds' looks.
7. **Sky**: pixels above the horizon the model calls sky with that confidence.

Everything else is ignore. Nothing is labelled untraversable on the footprint.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from skimage.segmentation import slic

from trailnav.adapt.footprint import GroundGrid, path_distances
from trailnav.config import check_fields, check_int, check_positive, check_probability
from trailnav.errors import ConfigError
from trailnav.types import IGNORE

__all__ = ["FrameLabels", "LabelConfig", "appearance_distance", "label_frame"]

F64 = npt.NDArray[np.float64]
U8 = npt.NDArray[np.uint8]
TRAVERSABLE, UNTRAVERSABLE, SKY = 0, 1, 2


@dataclass(frozen=True)
class LabelConfig:
    """How one frame of a walk is labelled (see the module docs for the rules).

    Attributes:
        footprint_width_m: width of the ground the robot's body covers.
        near_m, far_m: the part of the path after the frame that is labelled from the footprint.
        max_lateral_m: grown trail never reaches farther than this from the walked path.
        far_lateral_m: ground farther than this from the path may be untraversable (rule 6).
        beside_min_m, beside_max_m: lateral range of the beside reference (rule 3); the band
            (rule 5) reaches ``beside_max_m``.
        beside_ahead_m: the beside reference reaches this far beyond ``far_m`` along the path.
        beside_min_px: pixels a superpixel needs in the beside range to give a sample.
        beside_neighbours: the distance to the beside reference is to its k-th nearest sample.
        min_beside: samples needed for the two-class tests (rules 4 and 5).
        n_superpixels: SLIC segments per frame (at the labelling size).
        compactness: SLIC compactness (higher: rounder superpixels).
        grow_distance: appearance distance within which a superpixel joins the trail.
        trail_ratio: growth needs the seeds this many times closer than the beside reference.
        beside_ratio: the band needs the beside reference this many times closer than the seeds.
        band_distance: appearance distance from the seeds from which a superpixel may be band.
        separation_distance: the band needs the beside reference this far from the seeds.
        seed_cover: fraction of a superpixel the footprint must cover to make it a seed.
        model_confidence: the bundled model's softmax confidence its labels need.
        edge_gap_px: untraversable labels keep this far from the trail (at the labelling size).
        feature_ratio: growth, given the segmenter's features, also needs the seeds' features
            this many times closer (cosine distance) than the beside reference's; 0 turns
            the feature test off.
    """

    footprint_width_m: float = 0.3
    near_m: float = 0.5
    far_m: float = 5.0
    max_lateral_m: float = 1.2
    far_lateral_m: float = 1.5
    beside_min_m: float = 1.5
    beside_max_m: float = 3.0
    beside_ahead_m: float = 5.0
    beside_min_px: int = 20
    beside_neighbours: int = 3
    min_beside: int = 3
    n_superpixels: int = 400
    compactness: float = 10.0
    grow_distance: float = 9.0
    trail_ratio: float = 0.5
    beside_ratio: float = 0.35
    band_distance: float = 4.0
    separation_distance: float = 8.0
    seed_cover: float = 0.5
    model_confidence: float = 0.9
    edge_gap_px: int = 2
    feature_ratio: float = 1.0

    def __post_init__(self) -> None:
        check_fields(
            self,
            check_positive,
            "footprint_width_m",
            "far_m",
            "max_lateral_m",
            "far_lateral_m",
            "beside_min_m",
            "beside_max_m",
            "trail_ratio",
            "beside_ratio",
            "separation_distance",
            "compactness",
            "grow_distance",
            "band_distance",
        )
        check_fields(self, check_probability, "seed_cover", "model_confidence")
        check_int("n_superpixels", self.n_superpixels, lo=8)
        check_int("beside_neighbours", self.beside_neighbours, lo=1)
        check_int("min_beside", self.min_beside, lo=1)
        check_int("beside_min_px", self.beside_min_px, lo=1)
        check_int("edge_gap_px", self.edge_gap_px, lo=0)
        if not 0.0 <= self.feature_ratio <= 10.0:
            raise ConfigError(f"feature_ratio: {self.feature_ratio!r} must be in [0, 10]")
        if not 0.0 <= self.near_m < self.far_m:
            raise ConfigError(f"near_m: {self.near_m!r} must be >= 0 and below far_m {self.far_m}")


@dataclass(frozen=True)
class FrameLabels:
    """One frame's labels and what made them.

    Attributes:
        labels: (H, W) uint8 class ids (255 ignore).
        footprint: (H, W) bool, the projected footprint alone (rule 1).
        n_seeds, n_grown: superpixels that were seeds / joined by growth.
        offset_m: (H, W) float32 each ground pixel's signed distance from the walked path
            (left positive; NaN off the ground or beyond the path's end).
        along_m: (H, W) float32 the path's arc length from the frame's pose there (NaN
            likewise).
    """

    labels: U8
    footprint: npt.NDArray[np.bool_]
    n_seeds: int
    n_grown: int
    offset_m: npt.NDArray[np.float32]
    along_m: npt.NDArray[np.float32]


def _features(
    image: U8, segments: npt.NDArray[np.intp], n: int, mask: npt.NDArray[np.bool_] | None = None
) -> tuple[F64, npt.NDArray[np.int64]]:
    """(n, 4) per superpixel: mean L, a, b (CIELAB, L 0-100) and the spread of L; pixel counts.

    With ``mask``, each superpixel's statistics are those of its pixels within the mask.
    """
    lab = cv2.cvtColor(image, cv2.COLOR_RGB2LAB).astype(np.float64)
    lab[..., 0] *= 100.0 / 255.0
    lab[..., 1:] -= 128.0
    seg = segments.ravel()
    keep = np.ones(seg.shape, bool) if mask is None else mask.ravel()
    seg = seg[keep]
    values = lab.reshape(-1, 3)[keep]  # (pixels, 3)
    counts = np.bincount(seg, minlength=n)
    count = np.maximum(counts, 1)
    out = np.empty((n, 4))
    for c in range(3):
        out[:, c] = np.bincount(seg, values[:, c], minlength=n) / count
    sq = np.bincount(seg, values[:, 0] ** 2, minlength=n) / count
    out[:, 3] = np.sqrt(np.maximum(sq - out[:, 0] ** 2, 0.0))
    return out, counts


def _pixel_features(image: U8, size_px: int = 5) -> F64:
    """(H, W, 4) per pixel: L, a, b and the spread of L over a ``size_px`` window."""
    lab = cv2.cvtColor(image, cv2.COLOR_RGB2LAB).astype(np.float64)
    lab[..., 0] *= 100.0 / 255.0
    lab[..., 1:] -= 128.0
    mean = cv2.blur(lab, (size_px, size_px))
    sq = cv2.blur(lab[..., 0] ** 2, (size_px, size_px))
    spread = np.sqrt(np.maximum(sq - mean[..., 0] ** 2, 0.0))
    return np.concatenate([mean, spread[..., None]], axis=2)


def _at_size(features: npt.NDArray[np.float32], shape: tuple[int, int]) -> F64:
    """(h, w, C) features of any size resized (bilinear) to ``shape``, as float64."""
    h, w = shape
    f = features
    if f.shape[:2] != (h, w):
        f = np.stack(
            [
                cv2.resize(f[..., c], (w, h), interpolation=cv2.INTER_LINEAR)
                for c in range(f.shape[2])
            ],
            axis=2,
        )
    return np.asarray(f, np.float64)


def _mean_features(
    features: F64,
    segments: npt.NDArray[np.intp],
    n: int,
    mask: npt.NDArray[np.bool_] | None = None,
) -> F64:
    """(n, C) each superpixel's mean of the features, scaled to unit length.

    ``features`` are at the segments' size (:func:`_at_size`). With ``mask``, the mean of
    its pixels within the mask (zero where it has none).
    """
    seg = segments.ravel()
    flat = features.reshape(-1, features.shape[2])
    if mask is not None:
        keep = mask.ravel()
        seg, flat = seg[keep], flat[keep]
    out = np.stack([np.bincount(seg, flat[:, c], minlength=n) for c in range(flat.shape[1])], 1)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return np.asarray(out / np.maximum(norm, 1e-9), np.float64)


def _kth_nearest(distances: F64, k: int) -> F64:
    """Each row's ``k``-th smallest distance (1-based), ``k`` capped at the row's length."""
    j = min(k, distances.shape[1]) - 1
    return np.asarray(np.partition(distances, j, axis=1)[:, j], np.float64)


def appearance_distance(a: F64, b: F64) -> F64:
    """(A, B) distances between superpixel features (A, 4) and (B, 4).

    A CIELAB colour difference with lightness at half weight (shadows and sun patches on one
    trail differ mostly in lightness), plus half the difference of the lightness spread (texture:
    grass is more mottled than a worn trail). A difference of 10 is clearly visible.
    """
    w = np.array([0.5, 1.0, 1.0, 0.5])
    d = (a[:, None, :] - b[None, :, :]) * w  # (A, B, 4)
    return np.asarray(np.sqrt((d**2).sum(axis=2)), dtype=np.float64)


def _adjacency(segments: npt.NDArray[np.intp], n: int) -> list[set[int]]:
    pairs = np.concatenate(
        [
            np.stack([segments[:, :-1].ravel(), segments[:, 1:].ravel()], 1),
            np.stack([segments[:-1].ravel(), segments[1:].ravel()], 1),
        ]
    )
    pairs = np.unique(pairs[pairs[:, 0] != pairs[:, 1]], axis=0)
    adj: list[set[int]] = [set() for _ in range(n)]
    for a, b in pairs:
        adj[a].add(int(b))
        adj[b].add(int(a))
    return adj


def label_frame(
    image: U8,
    grid: GroundGrid,
    path_xy: F64,
    path_arc_m: F64,
    model_classes: U8,
    model_confidence: npt.NDArray[np.float32],
    cfg: LabelConfig,
    features: npt.NDArray[np.float32] | None = None,
) -> FrameLabels:
    """Labels of one frame (see the module docs).

    Args:
        image: (H, W, 3) RGB uint8 at the labelling size.
        grid: the ground point of every pixel at that size.
        path_xy, path_arc_m: the path after the frame in its body frame (:func:`path_ahead`).
        model_classes, model_confidence: (H, W) the bundled model's class map and confidence.
        cfg: the rules' parameters.
        features: (h, w, C) the segmenter's features of the frame, at any size
            (:meth:`ModelFeatures.run <trailnav.adapt.features.ModelFeatures.run>`); None:
            growth by colour alone.
    """
    h, w = image.shape[:2]
    if grid.ground.shape != (h, w) or model_classes.shape != (h, w):
        raise ConfigError(
            f"label_frame: image {image.shape}, ground grid {grid.ground.shape} and model "
            f"output {model_classes.shape} must be the same size"
        )
    lateral = np.full((h, w), np.inf)
    along = np.full((h, w), np.inf)
    g = grid.ground
    lat, alo = path_distances(grid.xy[g], path_xy, path_arc_m, signed=True)
    lateral[g], along[g] = np.abs(lat), alo
    known = g & (along < path_arc_m[-1] - 0.2)  # beside the known path, not past its end
    offset = np.full((h, w), np.nan, np.float32)
    offset[g] = lat
    offset[~known] = np.nan
    along_known = np.where(known, along, np.nan).astype(np.float32)
    footprint = (
        g & (lateral <= cfg.footprint_width_m / 2) & (along >= cfg.near_m) & (along <= cfg.far_m)
    )

    segments = slic(
        image, n_segments=cfg.n_superpixels, compactness=cfg.compactness, start_label=0
    ).astype(np.intp)
    n = int(segments.max()) + 1
    seg = segments.ravel()
    area = np.maximum(np.bincount(seg, minlength=n), 1)
    feats, _ = _features(image, segments, n)
    cover = np.bincount(seg, footprint.ravel().astype(np.float64), minlength=n) / area
    all_ground = np.bincount(seg, g.ravel().astype(np.float64), minlength=n) >= area
    lat_finite = np.where(np.isfinite(lateral), lateral, 1e9).ravel()
    max_lat = np.full(n, -np.inf)
    np.maximum.at(max_lat, seg, lat_finite)
    min_lat = np.full(n, np.inf)
    np.minimum.at(min_lat, seg, lat_finite)

    seeds = np.flatnonzero(cover >= cfg.seed_cover)
    beside_px = (
        known
        & (lateral >= cfg.beside_min_m)
        & (lateral <= cfg.beside_max_m)
        & (along <= cfg.far_m + cfg.beside_ahead_m)
    )
    # The ground beside the walked path, each superpixel's part of it a sample.
    beside_feats, beside_n = _features(image, segments, n, beside_px)
    sampled = beside_n >= cfg.beside_min_px  # superpixels holding a beside sample
    negatives = beside_feats[sampled]
    adj = _adjacency(segments, n)
    trail = np.zeros(n, bool)
    trail[seeds] = True
    d_pos = np.full(n, np.inf)
    d_neg = np.full(n, np.inf)
    if len(seeds):
        d_pos = appearance_distance(feats, feats[seeds]).min(axis=1)
    if len(negatives) >= cfg.min_beside:
        d_neg = _kth_nearest(appearance_distance(feats, negatives), cfg.beside_neighbours)
    can_join = (
        all_ground
        & (max_lat <= cfg.max_lateral_m)
        & (d_pos <= cfg.grow_distance)
        & (d_pos <= cfg.trail_ratio * d_neg)
    )
    if (
        features is not None
        and cfg.feature_ratio > 0
        and len(seeds)
        and len(negatives) >= cfg.min_beside
    ):
        f = _at_size(features, (h, w))
        mean = _mean_features(f, segments, n)
        f_neg = _mean_features(f, segments, n, beside_px)[sampled]
        fd_pos = 1.0 - (mean @ mean[seeds].T).max(axis=1)  # cosine distances
        fd_neg = _kth_nearest(1.0 - mean @ f_neg.T, cfg.beside_neighbours)
        can_join &= fd_pos <= cfg.feature_ratio * fd_neg
    frontier = [int(s) for s in seeds]
    while frontier:
        nxt: list[int] = []
        for s in frontier:
            for nb in adj[s]:
                if not trail[nb] and can_join[nb]:
                    trail[nb] = True
                    nxt.append(int(nb))
        frontier = nxt
    # The band needs the beside ground and the footprint to look different in this frame.
    separated = False
    if len(seeds) and len(negatives) >= cfg.min_beside:
        gap = appearance_distance(negatives, feats[seeds]).min(axis=1)  # (negatives,)
        separated = bool(np.median(gap) >= cfg.separation_distance)
    unlike = separated & (d_neg <= cfg.beside_ratio * d_pos) & (d_pos >= cfg.band_distance)
    band = ~trail & unlike & (cover == 0) & (min_lat > cfg.footprint_width_m / 2)

    labels = np.full((h, w), IGNORE, np.uint8)
    conf_ok = model_confidence >= cfg.model_confidence
    above = grid.above
    far = (known & (lateral > cfg.far_lateral_m)) | above
    trail_px = (trail[segments] & g) | footprint
    band_px = band[segments] & known & (lateral <= cfg.beside_max_m)
    untrav = (far & (model_classes == UNTRAVERSABLE) & conf_ok) | band_px
    # Superpixel edges follow a ragged trail edge only roughly: keep a gap of ignore beside
    # the trail, and only pixels that themselves look unlike the footprint's superpixels.
    k = 2 * cfg.edge_gap_px + 1
    untrav &= ~cv2.dilate(trail_px.astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)
    if len(seeds) and untrav.any():
        ref = feats[seeds[np.linspace(0, len(seeds) - 1, min(len(seeds), 32)).astype(int)]]
        cand = np.flatnonzero(untrav.ravel())
        d = appearance_distance(_pixel_features(image).reshape(-1, 4)[cand], ref).min(axis=1)
        untrav.ravel()[cand[d < cfg.grow_distance]] = False
    labels[untrav] = UNTRAVERSABLE
    labels[above & (model_classes == SKY) & conf_ok] = SKY
    labels[trail_px] = TRAVERSABLE
    return FrameLabels(
        labels, footprint, len(seeds), int(trail.sum()) - len(seeds), offset, along_known
    )
