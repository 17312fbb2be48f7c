"""``trailnav eval``: per-class IoU, mIoU and pixel accuracy of a model on a dataset."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from trailnav.cli.arguments import IMAGE_SUFFIXES, check_output_file, positive_int
from trailnav.errors import ConfigError

__all__ = ["add_parser", "cmd_eval", "dataset_from_args"]

EPILOG = """\
examples:
  # a checkpoint on a generated garden set (its full labels: every pixel counts)
  trailnav eval --checkpoint runs/bundled/best.pt --data data/garden_val --json eval.json \\
      --overlay eval.png
  # the exported int8 model on the same frames, but only the box-labelled pixels count
  trailnav eval --model model_int8.onnx --data data/garden_val --labels boxes --json e8.json
  # Cityscapes (or a generated city tree), the val split
  trailnav eval --model model.onnx --data /data/cityscapes --split val --json city.json
  # CamVid's test split through the shipped mapping; the real-photo development set (LabelMe)
  trailnav eval --model model.onnx --data camvid/test --mapping camvid --json camvid.json
  trailnav eval --model model.onnx --data tests/data/real_photos --json real.json
  trailnav eval --data tests/data/real_photos         # the bundled int8 model
  trailnav eval --data tests/data/real_photos --only tests/data/real_photos/report.txt
  # any loader explicitly: COCO boxes, or masks + a mapping file (RELLIS-3D, RUGD, ...)
  trailnav eval --model model.onnx --data site/images --kind coco --annotations site/ann.json
  trailnav eval --model model.onnx --data rellis/img --kind masks --annotations rellis/ids \\
      --mapping rellis.yaml

--kind auto looks at --data: leftImg8bit/ -> cityscapes; images/ + labels/ + mapping.yaml (a
`trailnav generate` garden set) -> masks (full labels; --labels boxes: its box annotations);
images/ + labels/ with --mapping (CamVid: --mapping camvid) -> masks;
annotations/*.xml -> voc; annotations.json -> coco; labels_yolo/ -> yolo; *.json in labels/ or
beside the images -> labelme (LabelMe polygons).

The class IoUs are pooled over every labelled pixel of the set; "mean traversable IoU over
images" averages each image's. On images whose labels show no path, "false trail" is the
share of their labelled ground that the model calls traversable (--json: false_trail, and per
image). In --json a metric that is undefined (a class in neither the labels nor the predictions) is
null. When no image has a labelled pixel, nothing is scored and eval exits with code 1.
"""

KINDS = ("auto", "cityscapes", "voc", "coco", "yolo", "masks", "labelme")


def add_parser(sub: Any) -> None:
    """Register ``eval``."""
    p = sub.add_parser(
        "eval",
        help="per-class IoU, mIoU and pixel accuracy of a checkpoint or ONNX model",
        description="Segment every image of a dataset (any trailnav loader) and compare with "
        "its labels; unlabelled pixels (255, e.g. outside the boxes) do not count.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--checkpoint", type=Path, help="a training checkpoint (.pt), run by torch")
    src.add_argument(
        "--model",
        type=Path,
        help="an exported .onnx model, run by ONNX Runtime (default: the bundled int8 model)",
    )
    p.add_argument("--data", type=Path, required=True, help="dataset folder (see --kind)")
    p.add_argument("--kind", choices=KINDS, default="auto", help="dataset format (default auto)")
    p.add_argument("--annotations", type=Path, help="box annotations / mask folder")
    p.add_argument("--mapping", type=Path, help="masks: the id mapping YAML")
    p.add_argument("--split", help="cityscapes: split folder (default val, else the only one)")
    p.add_argument(
        "--labels",
        choices=("full", "boxes"),
        default="full",
        help="a generated garden set: evaluate on its full labels or its boxes",
    )
    p.add_argument("--limit", type=positive_int, help="evaluate only the first N images")
    p.add_argument(
        "--only",
        type=Path,
        help="evaluate only the images whose file stems this text file lists (one a line, "
        "# comments), e.g. tests/data/real_photos/report.txt",
    )
    p.add_argument("--skip-bad", action="store_true", help="report and skip bad files")
    p.add_argument(
        "--json", type=Path, help="write the metrics as JSON here (null where undefined)"
    )
    p.add_argument(
        "--overlay",
        type=Path,
        help="write a raw | prediction | label grid (.png, .jpg, .bmp, .tif or .webp)",
    )
    p.add_argument("--overlay-count", type=positive_int, default=6, help="rows of the overlay grid")
    p.add_argument("--device", default="cpu", help="torch device for --checkpoint")
    p.add_argument("--threads", type=positive_int, help="ONNX Runtime intra-op threads")
    p.set_defaults(func=cmd_eval)


def _detect(args: argparse.Namespace) -> tuple[str, Path, Path | None, Path | None]:
    """(kind, root, annotations, mapping) for ``--kind auto``."""
    d: Path = args.data
    if not d.is_dir():
        raise ConfigError(f"{d}: dataset folder not found")
    if (d / "leftImg8bit").is_dir():
        return "cityscapes", d, None, None
    images = d / "images" if (d / "images").is_dir() else d
    generated = (d / "mapping.yaml").is_file() and (d / "labels").is_dir()
    if generated and args.labels == "full":
        return "masks", images, d / "labels", d / "mapping.yaml"
    if args.mapping is not None and (d / "labels").is_dir():  # e.g. CamVid with --mapping camvid
        return "masks", images, d / "labels", args.mapping
    if (d / "annotations").is_dir() and any((d / "annotations").glob("*.xml")):
        return "voc", images, d / "annotations", None
    if (d / "annotations.json").is_file():
        return "coco", images, d / "annotations.json", None
    if (d / "labels_yolo").is_dir():
        return "yolo", images, d / "labels_yolo", None
    for ann in (d / "labels", images):
        if ann.is_dir() and any(ann.glob("*.json")):
            return "labelme", images, ann, None
    raise ConfigError(
        f"{d}: cannot tell the dataset format (no leftImg8bit/, labels/ + mapping.yaml, "
        "annotations/*.xml, annotations.json or labels_yolo/); give --kind and --annotations"
    )


def dataset_from_args(args: argparse.Namespace) -> Any:
    """The dataset that ``--data``, ``--kind``, ... describe."""
    from trailnav.training.config import DataSourceConfig
    from trailnav.training.datasets import open_source

    if args.kind == "auto":
        kind, root, ann, mapping = _detect(args)
    else:
        kind, root, ann, mapping = args.kind, args.data, args.annotations, args.mapping
    ann = args.annotations or ann
    mapping = args.mapping or mapping
    split = args.split or "val"
    if kind == "cityscapes" and args.split is None:
        splits = sorted(p.name for p in (root / "leftImg8bit").glob("*") if p.is_dir())
        if "val" not in splits and len(splits) == 1:
            split = splits[0]
    src = DataSourceConfig(
        kind=kind,  # type: ignore[arg-type]
        root=str(root),
        annotations=str(ann) if ann else "",
        mapping=str(mapping) if mapping else "",
        split=split,
        skip_bad=args.skip_bad,
    )
    return open_source(src)


def cmd_eval(args: argparse.Namespace) -> int:
    """Evaluate and print the metrics."""
    from trailnav.segmentation.backends import OnnxSegmenter, Segmenter
    from trailnav.training.evaluate import evaluate

    if args.json is not None:
        check_output_file(args.json, "--json")
    if args.overlay is not None:
        check_output_file(args.overlay, "--overlay", IMAGE_SUFFIXES)
    dataset = dataset_from_args(args)
    seg: Segmenter
    if args.checkpoint is None:
        from trailnav.segmentation.backends import bundled_model_path

        model = args.model if args.model is not None else bundled_model_path("int8")
        seg = OnnxSegmenter(model, num_threads=args.threads)
        what = str(args.model) if args.model is not None else "the bundled int8 model"
    else:
        from trailnav.training.checkpoint import segmenter_from_checkpoint  # imports torch

        seg = segmenter_from_checkpoint(args.checkpoint, device=args.device)
        what = str(args.checkpoint)
    only = None
    if args.only is not None:
        try:
            text = args.only.read_text()
        except OSError as err:
            raise ConfigError(
                f"--only {args.only}: cannot read it ({err.strerror or err})"
            ) from err
        only = [ln.split("#")[0].strip() for ln in text.splitlines()]
        only = [n for n in only if n]
        if not only:
            raise ConfigError(f"--only {args.only}: expected image stems, one a line; none found")
    res = evaluate(
        seg,
        dataset,
        json_path=args.json,
        limit=args.limit,
        only=only,
        overlay_path=args.overlay,
        overlay_count=args.overlay_count,
    )
    m = res.metrics
    if m.pixels == 0:
        print(
            f"trailnav eval: error: {args.data}: none of the {res.images} evaluated images has a "
            "labelled pixel (every label is ignore, 255), so nothing was scored; check the "
            "labels, --kind, --labels and --mapping",
            file=sys.stderr,
        )
        return 1
    print(f"{what} on {res.images} images of {args.data} ({type(dataset).__name__}):")
    for name, iou in zip(m.class_names, m.iou, strict=True):
        shown = f"{iou:.4f}" if math.isfinite(iou) else "n/a (in neither labels nor predictions)"
        print(f"  IoU {name:<14} {shown}  (pooled over the images' pixels)")
    print(f"  mIoU               {m.miou:.4f}")
    trav = res.mean_image_iou(m.class_names[0])
    if trav is not None:
        print(f"  mean traversable IoU over images {trav:.4f}")
    without = [r for r in res.per_image if r.get("false_trail") is not None]
    if without and res.false_trail is not None:
        each = ", ".join(f"{Path(r['name']).name} {100 * r['false_trail']:.0f} %" for r in without)
        print(
            f"  false trail: {100 * res.false_trail:.1f} % of the labelled ground called "
            f"traversable on the {len(without)} image(s) without a path ({each})"
        )
    print(f"  pixel accuracy     {m.pixel_accuracy:.4f}  ({m.pixels} labelled pixels)")
    if dataset.bad:
        print(
            f"  skipped {len(dataset.bad)} bad item(s): " + "; ".join(b.name for b in dataset.bad)
        )
    if args.json:
        print(f"wrote {args.json}")
    if args.overlay:
        print(f"wrote {args.overlay}")
    return 0
