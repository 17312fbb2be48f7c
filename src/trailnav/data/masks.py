"""Plain mask datasets: images plus label PNGs of source class ids and a YAML mapping file.

For RELLIS-3D, RUGD and similar off-road sets. The mapping file says what each source id (or
colour, for colour-coded masks such as RUGD's) becomes::

    # rellis.yaml
    ids:            # source id -> trailnav class (name or id)
      0: ignore     # void
      1: traversable    # dirt
      3: untraversable  # grass
      7: sky
    default: error  # ids not listed: error (default) | ignore | untraversable | ...
    mask_suffix: ""  # mask file = <image stem><mask_suffix>.png

or, for colour masks, ``colors:`` with ``"R,G,B": class`` entries instead of ``ids:``.

Mapping files shipped with trailnav are named without a path: ``camvid`` (CamVid in the SegNet
11-class ids; see ``trailnav/data/mappings/``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from trailnav.config.yamlfile import read_yaml
from trailnav.data.base import FilePairs, Sample, check_pair
from trailnav.data.errors import DatasetError
from trailnav.data.io import image_label_paths, read_label, read_rgb
from trailnav.data.taxonomy import INVALID, apply_lut, class_id
from trailnav.errors import ConfigError

__all__ = ["MaskDataset", "MaskMapping", "load_mapping", "packaged_mappings"]

_PACKAGED = Path(__file__).with_name("mappings")


def packaged_mappings() -> list[str]:
    """Names of the mapping files shipped with trailnav (usable as ``mapping: NAME``)."""
    return sorted(p.stem for p in _PACKAGED.glob("*.yaml"))


@dataclass(frozen=True)
class MaskMapping:
    """Source ids or colours -> trailnav classes.

    Attributes:
        lut: (256,) int16 for id masks (INVALID where unmapped and ``default`` is error).
        colors: packed RGB (r << 16 | g << 8 | b) -> class, for colour masks (else empty).
        default: class of unlisted colours, or None for an error.
        mask_suffix: mask file name = image stem + suffix + ".png".
    """

    lut: npt.NDArray[np.int16]
    colors: dict[int, int]
    default: int | None
    mask_suffix: str = ""

    @property
    def is_color(self) -> bool:
        """Whether masks are colour-coded."""
        return bool(self.colors)


def _parse_mapping(data: Any, where: str) -> MaskMapping:
    if not isinstance(data, dict):
        raise DatasetError(f"{where}: expected a mapping with 'ids:' or 'colors:'")
    unknown = set(data) - {"ids", "colors", "default", "mask_suffix"}
    if unknown:
        raise DatasetError(
            f"{where}: unknown key(s) {sorted(unknown)}; expected ids, colors, default, mask_suffix"
        )
    if ("ids" in data) == ("colors" in data):
        raise DatasetError(f"{where}: give exactly one of 'ids:' (id masks) or 'colors:'")
    default_raw = data.get("default", "error")
    default = None if default_raw == "error" else class_id(default_raw, f"{where}: default: ")
    lut = np.full(256, INVALID if default is None else default, dtype=np.int16)
    colors: dict[int, int] = {}
    if "ids" in data:
        if not isinstance(data["ids"], dict):
            raise DatasetError(f"{where}: 'ids' must map source ids to classes")
        for k, v in data["ids"].items():
            if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k <= 255:
                raise DatasetError(f"{where}: source id {k!r} must be an integer 0-255")
            lut[k] = class_id(v, f"{where}: ids[{k}]: ")
    else:
        if not isinstance(data["colors"], dict):
            raise DatasetError(f"{where}: 'colors' must map 'R,G,B' to classes")
        for k, v in data["colors"].items():
            try:
                r, g, b = (int(c) for c in str(k).replace(" ", "").split(","))
            except ValueError as err:
                raise DatasetError(f"{where}: colour {k!r} must be 'R,G,B'") from err
            colors[(r << 16) | (g << 8) | b] = class_id(v, f"{where}: colors[{k}]: ")
    return MaskMapping(lut, colors, default, str(data.get("mask_suffix", "")))


def load_mapping(mapping: str | Path | Mapping[str, Any]) -> MaskMapping:
    """Read a mapping from a YAML file, a shipped mapping's name, or already-parsed data."""
    if isinstance(mapping, Mapping):
        return _parse_mapping(dict(mapping), "mapping")
    path = Path(mapping)
    # a shipped mapping's name wins over anything but a file of that name (a dataset folder
    # called ``camvid`` in the working directory is no mapping)
    if not path.is_file() and str(mapping) in packaged_mappings():
        path = _PACKAGED / f"{mapping}.yaml"
    if not path.is_file():
        raise DatasetError(
            f"{path}: mapping file not found (shipped mappings: {', '.join(packaged_mappings())})"
        )
    try:
        data = read_yaml(path)
    except ConfigError as err:
        raise DatasetError(str(err)) from err
    return _parse_mapping(data, str(path))


class MaskDataset(FilePairs):
    """Images in one folder, masks (same stem) in another, relabelled by a mapping.

    Args:
        images: image folder.
        masks: mask folder (``<stem><mask_suffix>.png``).
        mapping: YAML file or parsed mapping (see the module docs).
        skip_bad: report and skip bad items instead of raising.
    """

    def __init__(
        self,
        images: str | Path,
        masks: str | Path,
        mapping: str | Path | Mapping[str, Any],
        *,
        skip_bad: bool = False,
    ) -> None:
        super().__init__(skip_bad=skip_bad)
        self.images_dir, self.masks_dir = Path(images), Path(masks)
        self.mapping = load_mapping(mapping)
        suffix = f"{self.mapping.mask_suffix}.png"
        pairs = image_label_paths(self.images_dir, self.masks_dir, suffix)
        self.items = self._labelled(pairs, "mask")
        if not self.items:
            raise DatasetError(f"{self.images_dir}: no images with masks found")

    def load(self, index: int) -> Sample:
        """Read and relabel pair ``index``."""
        img_path, mask_path = self.items[index]
        image = read_rgb(img_path)
        m = self.mapping
        if m.is_color:
            rgb = read_label(mask_path, color=True).astype(np.int32)
            packed = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]  # (H, W)
            values, inverse = np.unique(packed, return_inverse=True)
            mapped = np.array(
                [m.colors.get(int(v), INVALID if m.default is None else m.default) for v in values],
                dtype=np.int16,
            )
            if (mapped == INVALID).any():
                bad = [f"({v >> 16},{(v >> 8) & 255},{v & 255})" for v in values[mapped == INVALID]]
                raise DatasetError(
                    f"{mask_path}: colour(s) {', '.join(bad[:6])} not in the mapping's 'colors'"
                )
            label = mapped[inverse.reshape(packed.shape)].astype(np.uint8)
        else:
            label = apply_lut(
                read_label(mask_path),
                m.lut,
                mask_path,
                "add them to the mapping's 'ids' or set 'default'",
            )
        check_pair(image, label, str(mask_path))
        return Sample(image, label, str(img_path))
