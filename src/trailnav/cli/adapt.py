"""``trailnav adapt``: learn a site from one recorded walk (labels from where the robot went)."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from trailnav.cli.arguments import check_output_dir, float_in, nonnegative_int, positive_int

if TYPE_CHECKING:
    from trailnav.camera import Camera

__all__ = ["add_parser", "cmd_adapt"]

EPILOG = """\
examples:
  # walk or drive the robot along the trail once while recording, then labels and a model:
  trailnav adapt --bag walk.mcap --out runs/my_trail --camvid DIR/camvid
  # your own simulator set mixed in instead of the 300 frames adapt makes
  trailnav adapt --bag walk.mcap --out runs/my_trail --sim-photo DIR/sim/photo_train
  # the labels only, to look at them first
  trailnav adapt --bag walk.mcap --out runs/my_trail --labels-only
  # other topic names, a wider robot, a camera mounted on a base 0.12 m above the ground
  trailnav adapt --bag walk.db3 --out runs/my_trail --labels-only \\
      --image-topic /camera/color/image_raw --odom-topic /odometry/filtered \\
      --footprint-width 0.45 --base-height 0.12

The bag (ROS 2 MCAP or sqlite3, or ROS 1) needs images (sensor_msgs/Image or CompressedImage)
and odometry (nav_msgs/Odometry); CameraInfo and /tf_static (base frame -> the images' frame)
give the calibration and mounting, else --config's camera is used (with a warning).

Each kept frame (--rate per second, at most --max-frames) is labelled with the ground the
robot walked over in the next metres (its footprint), grown to the trail's edges over SLIC
superpixels that look more like it than like the ground 1.5-3 m beside the walked path (in
colour and in the segmenter's own features, --feature-ratio), the ground that looks like
that beside ground (and far ground the bundled model calls
untraversable), and sky where the model is sure; the rest is ignore (see docs/models.md).

Then (without --labels-only) the bundled model is fine-tuned on those labels, with the
photographic simulator's frames mixed in (made in OUT/sim through the walk's camera, or
--sim-photo: meadow and forest trails, views from beside the trail and ground with no trail,
so that the model does not forget that ground without a path is not one) and CamVid
(--camvid) where given (the site preset's recipe, for 8 epochs of 300 draws from the bundled
weights: about 7 minutes on 2 cores), keeping the bundled model's own output where the labels
are ignore (--distill-weight), and exported in fp32 and int8 (calibrated on the walk's
frames).

layout: OUT/images/*.png, OUT/labels/*.png (class ids 0 traversable, 1 untraversable, 2 sky,
        255 ignore), OUT/mapping.yaml (the masks dataset kind), OUT/labels_preview/*.jpg,
        OUT/model_fp32.onnx, OUT/model_int8.onnx, OUT/sim/ (the simulator's frames mixed in),
        OUT/train/ (the training run),
        OUT/adapt.json (frames used, label coverage per class, the fine-tune, timings, settings)
"""


def _metres(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected metres, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a positive distance, got {text!r}")
    return v


def add_parser(sub: Any) -> None:
    """Register ``adapt``."""
    p = sub.add_parser(
        "adapt",
        help="labels (and a fine-tuned model) for your site from one recorded walk",
        description="Label the frames of a recorded walk from where the robot went, grown to "
        "the trail's edges by appearance, for fine-tuning the bundled model on your site.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--bag", type=Path, required=True, help="ROS 2 MCAP / sqlite3 or ROS 1 bag")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--labels-only", action="store_true", help="write the labels only (no fine-tune)"
    )
    p.add_argument(
        "--sim-photo",
        type=Path,
        help="a trailnav generate --look photo folder mixed into the fine-tune instead of "
        "the frames --sim-frames makes",
    )
    p.add_argument(
        "--sim-frames",
        type=nonnegative_int,
        default=300,
        metavar="N",
        help="without --sim-photo: the simulator makes N labelled frames in OUT/sim (meadow "
        "and forest trails, 30 %% ground with no trail, train assets, through the walk's "
        "camera) mixed into the fine-tune (default 300, about 25 s; 0: none)",
    )
    p.add_argument(
        "--camvid", type=Path, help="a CamVid root (train/images, train/labels) mixed in (0.5)"
    )
    p.add_argument("--epochs", type=positive_int, default=8, help="fine-tune epochs (default 8)")
    p.add_argument(
        "--samples-per-epoch",
        type=positive_int,
        default=300,
        help="draws per epoch (default 300, of 8 a step)",
    )
    p.add_argument(
        "--distill-weight",
        type=float_in(0.0, 10.0, "a loss weight"),
        default=3.0,
        metavar="W",
        help="where the walk's labels say nothing, keep the bundled model's own output with "
        "this weight (default 3, 0-10; 0: off)",
    )
    p.add_argument("--image-topic", default="/camera/image_raw")
    p.add_argument("--info-topic", default="/camera/camera_info")
    p.add_argument("--odom-topic", default="/odom")
    p.add_argument("--tf-topic", default="/tf_static")
    p.add_argument("--base-frame", default="base_link", help="the odometry's body frame")
    p.add_argument(
        "--base-height", type=float, default=0.0, help="base frame's origin above the ground, m"
    )
    p.add_argument("--config", type=Path, help="navigation YAML (its camera is the fallback)")
    p.add_argument("--rate", type=float, default=2.0, help="frames labelled per second")
    p.add_argument(
        "--max-frames",
        type=positive_int,
        default=400,
        metavar="N",
        help="label at most N frames, spread evenly over a longer walk (default 400: about "
        "4 minutes of labelling on 2 cores)",
    )
    p.add_argument("--label-width", type=positive_int, default=320, help="labelling width, px")
    p.add_argument(
        "--workers",
        type=nonnegative_int,
        default=0,
        help="processes labelling frames side by side (default 0: one per core, at most 8; "
        "the labels are the same with any number)",
    )
    p.add_argument("--footprint-width", type=_metres, default=0.3, help="robot's width, m")
    p.add_argument("--near", type=float, default=0.5, help="footprint starts this far ahead, m")
    p.add_argument("--far", type=_metres, default=5.0, help="and ends this far ahead, m")
    p.add_argument(
        "--max-lateral", type=_metres, default=1.2, help="trail never grows beyond this, m"
    )
    p.add_argument(
        "--feature-ratio",
        type=float_in(0.0, 10.0, "a ratio"),
        default=1.0,
        help="growth also needs the segmenter's features this many times closer to the "
        "footprint's than to the beside ground's (default 1.0; 0: colour alone)",
    )
    p.add_argument(
        "--model", default="", help="ONNX model for sky, far ground and features (bundled)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print adapt.json to stdout")
    p.set_defaults(func=cmd_adapt)


def sim_camera(camera: Camera) -> tuple[float, float, float]:
    """The walk's camera as the simulator renders one: height m, pitch deg, field of view deg."""
    hfov = 2.0 * math.atan(camera.width / (2.0 * camera.fx))
    return camera.height_m, math.degrees(camera.pitch_rad), math.degrees(hfov)


def cmd_adapt(args: argparse.Namespace) -> int:
    """Label the walk, print a summary."""
    from trailnav.adapt.features import labelling_model
    from trailnav.adapt.labels import LabelConfig
    from trailnav.adapt.walk import WalkConfig, label_walk, walk_camera, write_summary
    from trailnav.cli.run import load_navigation_config
    from trailnav.errors import ConfigError
    from trailnav.io.walk import read_walk

    check_output_dir(args.out, "--out")
    if args.labels_only and (args.sim_photo or args.camvid):
        raise ConfigError(
            "--sim-photo and --camvid are mixed into the fine-tune: not with --labels-only"
        )
    nav = load_navigation_config(args.config)
    labels = LabelConfig(
        footprint_width_m=args.footprint_width,
        near_m=args.near,
        far_m=args.far,
        max_lateral_m=args.max_lateral,
        feature_ratio=args.feature_ratio,
    )
    cfg = WalkConfig(
        rate_hz=args.rate,
        max_frames=args.max_frames,
        label_width_px=args.label_width,
        base_height_m=args.base_height,
        labels=labels,
        workers=args.workers,
    )
    walk = read_walk(
        args.bag,
        image_topic=args.image_topic,
        info_topic=args.info_topic,
        odom_topic=args.odom_topic,
        tf_topic=args.tf_topic,
        base_frame=args.base_frame,
    )
    camera, source = walk_camera(walk, nav.camera, args.base_height)
    tune = None
    if not args.labels_only:  # its settings checked before the minutes of labelling
        from trailnav.adapt.finetune import FinetuneConfig, check_folders  # imports torch

        tune = FinetuneConfig(
            epochs=args.epochs,
            samples_per_epoch=args.samples_per_epoch,
            sim_photo=args.sim_photo,
            sim_frames=args.sim_frames,
            camvid=args.camvid,
            distill_weight=args.distill_weight,
            sim_camera=sim_camera(camera),
        )
        check_folders(tune)
    model = labelling_model(args.model, labels.feature_ratio)
    summary = label_walk(
        walk, camera, model, args.out, cfg, camera_source=source, progress=not args.quiet
    )
    extra: dict[str, Any] = {}
    if tune is not None:
        from trailnav.adapt.finetune import finetune_and_export

        extra["finetune"] = finetune_and_export(args.out, tune, progress=not args.quiet)
    write_summary(args.out, summary, extra)
    cov = summary.coverage
    print(
        f"labelled {summary.frames_labelled} of {summary.frames_in_bag} frames in "
        f"{summary.seconds['total_s']:.0f} s: traversable {cov['traversable']:.1%} of the "
        f"pixels (the footprint alone {summary.footprint_coverage:.1%}), untraversable "
        f"{cov['untraversable']:.1%}, sky {cov['sky']:.1%}, ignore {cov['ignore']:.1%}"
    )
    print(f"labels: {args.out / 'labels'}, previews: {args.out / 'labels_preview'}")
    if "finetune" in extra:
        ft = extra["finetune"]
        print(
            f"fine-tuned in {ft['train_s']:.0f} s, exported in {ft['export_s']:.0f} s: "
            f"{ft['model_fp32']}, {ft['model_int8']} (int8 agrees with fp32 on "
            f"{ft['int8_class_agreement']:.1%} of the pixels)"
        )
    if args.json:
        print(json.dumps(asdict(summary)))
    return 0
