"""``trailnav generate``: simulator datasets in the real formats (VOC/COCO/YOLO, Cityscapes)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from trailnav.cli.arguments import float_in

__all__ = ["add_parser", "cmd_generate"]

EPILOG = """\
examples:
  # garden frames with path boxes (Pascal VOC XML) + full label PNGs for evaluation
  trailnav generate --domain garden --n 2000 --out data/garden --seed 1
  # the same as COCO JSON, 640x480, at walking speeds only
  trailnav generate --domain garden --n 500 --out data/garden_coco --format coco \\
      --width 640 --height 480 --speeds 0.2 0.5
  # a Cityscapes-layout tree (leftImg8bit/ + gtFine/*_labelIds.png) of the city domain
  trailnav generate --domain city --n 1000 --out data/city --seed 2
  # a held-out validation set: another seed, read through its full labels
  trailnav generate --domain garden --n 150 --out data/garden_val --seed 1000
  # meadow and forest trails (narrow worn trails, two-tracks, forks), a fifth of the frames
  # with no trail at all, a third of the trail frames from beside the trail, train assets only
  trailnav generate --domain garden --look photo --n 400 --out data/meadow --seed 3 \\
      --meadow-fraction 1 --negative-fraction 0.2 --off-trail-fraction 0.3 --assets train
  # the same through one robot's camera (0.30 m up, pitched 20 deg down, 69 deg wide)
  trailnav generate --domain garden --look photo --n 300 --out data/meadow_robot --seed 3 \\
      --meadow-fraction 0.5 --negative-fraction 0.3 --off-trail-fraction 0.2 --assets train \\
      --camera 0.30 20 69
  # the same look a model trained on --assets train has never seen
  trailnav generate --domain garden --look photo --n 100 --out data/meadow_heldout \\
      --seed 1003 --meadow-fraction 1 --negative-fraction 0.2 --assets heldout
  # labelled views of the real paths and meadows in the shipped panoramas
  trailnav generate --domain views --n 300 --out data/views --seed 5

layout (garden):  OUT/images/*.png, OUT/annotations/*.xml (voc) | OUT/annotations.json (coco) |
                  OUT/labels_yolo/*.txt + classes.txt (yolo), OUT/labels/*.png (class ids
                  0 traversable, 1 untraversable, 2 sky), OUT/mapping.yaml, OUT/manifest.json
layout (city):    OUT/leftImg8bit/SPLIT/CITY/*_leftImg8bit.png,
                  OUT/gtFine/SPLIT/CITY/*_gtFine_labelIds.png, OUT/manifest.json
layout (views):   OUT/images/*.png, OUT/labels/*.png (class ids), OUT/mapping.yaml,
                  OUT/manifest.json (panorama, heading, pitch, roll and field of view per view)
"""


_fraction = float_in(0.0, 1.0, "a fraction")


def _speed(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a speed in m/s, got {text!r}") from None
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative speed, got {text!r}")
    return v


def add_parser(sub: Any) -> None:
    """Register ``generate``."""
    p = sub.add_parser(
        "generate",
        help="render simulator datasets in real formats (box labels, Cityscapes layout)",
        description="Render frames from random poses along seeded, domain-randomised "
        "procedural trails and write them as real data: garden images with path boxes "
        "(5-50 %% of each image, inside the trail) plus full labels, or a Cityscapes tree "
        "for the city domain. The same seed gives the same files.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--domain",
        choices=("garden", "city", "views"),
        required=True,
        help="which world; views: labelled perspective views cut from the shipped real "
        "panoramas (real paths and meadows; images/ + labels/ + mapping.yaml)",
    )
    p.add_argument(
        "--look",
        choices=("procedural", "photo"),
        default="procedural",
        help="garden: procedural textures, or real ground photographs and panorama skies",
    )
    p.add_argument(
        "--assets",
        choices=("all", "train", "heldout"),
        default="all",
        help="garden photo look and views: the split of the shipped panoramas and ground "
        "photographs, fixed by name (default all; see docs/simulator.md)",
    )
    p.add_argument(
        "--site",
        type=int,
        metavar="N",
        help="garden photo look: every frame shows one place, site N (the same panorama and "
        "ground photographs; the same N as trailnav sim --site), in scenes of its own trails "
        "and camera poses (default: every scene draws its own)",
    )
    p.add_argument(
        "--negative-fraction",
        type=_fraction,
        default=0.0,
        metavar="F",
        help="garden: this fraction of the frames shows ground with no trail at all "
        "(meadows, lawns, forest floors; everything below the horizon untraversable; default 0)",
    )
    p.add_argument(
        "--meadow-fraction",
        type=_fraction,
        default=0.0,
        metavar="F",
        help="garden: this fraction of the trail scenes are meadow and forest trails (worn "
        "trails 0.25-0.6 m wide with grass over the edges, two-tracks, forks; default 0)",
    )
    p.add_argument(
        "--off-trail-fraction",
        type=_fraction,
        default=0.0,
        metavar="F",
        help="garden: this fraction of the trail frames is seen from beside the trail, "
        "yawed 20-70 deg towards it (default 0)",
    )
    p.add_argument(
        "--camera",
        type=float,
        nargs=3,
        metavar=("HEIGHT", "PITCH", "HFOV"),
        help="every frame through this camera: HEIGHT m above the ground, pitched "
        "PITCH deg down, HFOV deg wide (e.g. a robot's own: 0.30 20 69); scenes and poses "
        "are still randomised (default: random cameras, or the robot's with --no-randomize)",
    )
    p.add_argument("--n", type=int, required=True, help="number of frames")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed of everything (default 0)")
    p.add_argument("--width", type=int, default=320, help="image width (default 320)")
    p.add_argument("--height", type=int, default=240, help="image height (default 240)")
    p.add_argument(
        "--speeds",
        type=_speed,
        nargs="+",
        default=[0.2, 1.0],
        help="forward speeds, m/s: each frame draws uniformly between the smallest and the "
        "largest (default 0.2 1.0)",
    )
    p.add_argument(
        "--format", choices=("voc", "coco", "yolo"), default="voc", help="garden box format"
    )
    p.add_argument(
        "--negative-boxes",
        action="store_true",
        help="garden: also box some grass (untraversable) and sky pixels (beyond the paper)",
    )
    p.add_argument("--split", default="train", help="city: Cityscapes split folder")
    p.add_argument("--city", default="sim", help="city: Cityscapes city folder")
    p.add_argument(
        "--frames-per-scene", type=int, default=40, help="frames per random scene (default 40)"
    )
    p.add_argument("--no-randomize", action="store_true", help="default scenes and camera")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_generate)


def cmd_generate(args: argparse.Namespace) -> int:
    """Generate the dataset and print a summary."""
    if args.domain == "views":
        from trailnav.sim.views import write_views

        m = write_views(
            args.out,
            args.n,
            seed=args.seed,
            width_px=args.width,
            height_px=args.height,
            assets=args.assets,
        )
        used = sorted({f["panorama"] for f in m["frames"]})
        print(
            f"wrote {len(m['frames'])} views ({args.width}x{args.height}) of the labelled "
            f"panoramas {', '.join(used)} to {args.out}"
        )
        return 0
    from trailnav.sim.dataset import MANIFEST_NAME, GenerateConfig, generate

    cfg = GenerateConfig(
        domain=args.domain,
        look=args.look,
        n=args.n,
        seed=args.seed,
        width_px=args.width,
        height_px=args.height,
        speeds_m_s=tuple(args.speeds),
        box_format=args.format,
        negative_boxes=args.negative_boxes,
        split=args.split,
        city=args.city,
        frames_per_scene=args.frames_per_scene,
        randomize=not args.no_randomize,
        workers=args.workers,
        assets=args.assets,
        site=args.site,
        negative_fraction=args.negative_fraction,
        meadow_fraction=args.meadow_fraction,
        off_trail_fraction=args.off_trail_fraction,
        camera=None if args.camera is None else tuple(args.camera),
    )
    m = generate(cfg, args.out, progress=not args.quiet)
    frames = m["frames"]
    print(
        f"wrote {len(frames)} {args.domain} frames ({args.width}x{args.height}, "
        f"{len(m['scenes'])} scenes) to {args.out} in {m['elapsed_s']:.1f} s "
        f"({m['frames_per_s']:.1f} frames/s); manifest {args.out / MANIFEST_NAME}"
    )
    trail_frames = [f for f in frames if not f.get("negative")]
    if args.domain == "garden" and trail_frames:
        cover = [f["box_fraction"] for f in trail_frames]
        print(
            f"path boxes cover {min(cover):.0%}-{max(cover):.0%} of each image "
            f"(mean {sum(cover) / len(cover):.0%}); format {args.format}"
        )
    if len(trail_frames) < len(frames):
        print(f"{len(frames) - len(trail_frames)} frames without a trail (no path boxes)")
    return 0
