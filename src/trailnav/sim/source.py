"""The simulator as a frame source: ``sim:SEED`` in ``trailnav run``.

Importing this module registers the ``sim`` scheme with :func:`trailnav.io.open_source`.
"""

from __future__ import annotations

from collections.abc import Iterator

from trailnav.io.images import SourceError
from trailnav.io.sources import check_fps, register_source
from trailnav.sim.frames import trail_frames
from trailnav.types import Frame

__all__ = ["SimSource", "open_sim_source"]


class SimSource:
    """Camera frames rendered by the simulator along a seeded garden trail (open loop).

    The camera rides the trail's centreline at ``speed_m_s`` with the trot disturbance, so a
    pipeline can be run on "video" of a known trail without a closed loop (``sim:SEED``).
    """

    def __init__(
        self,
        seed: int,
        length_m: float = 20.0,
        speed_m_s: float = 0.6,
        fps: float = 4.0,
        size: tuple[int, int] = (640, 480),
    ) -> None:
        check_fps(fps, f"sim:{seed}: fps")
        if not (length_m > 0 and speed_m_s > 0):
            raise SourceError(
                f"sim:{seed}: length and speed must be positive, got {length_m}, {speed_m_s}"
            )
        self.seed, self.length_m, self.speed_m_s, self.fps, self.size = (
            seed,
            length_m,
            speed_m_s,
            fps,
            size,
        )
        self.name = f"sim:{seed}"

    def __len__(self) -> int:
        return int(self.length_m / self.speed_m_s * self.fps)

    def __iter__(self) -> Iterator[Frame]:
        frames = trail_frames(
            self.seed, len(self), self.size, speed_m_s=self.speed_m_s, fps=self.fps
        )
        for i, rendered in enumerate(frames):
            assert rendered.image is not None
            yield Frame(rendered.image, rendered.t_s, i)


def open_sim_source(spec: str, fps: float) -> SimSource:
    """``sim:SEED``: the simulator's camera along trail SEED at ``fps`` (the ``sim`` scheme).

    Raises:
        SourceError: SEED is not an integer.
    """
    try:
        seed = int(spec.partition(":")[2])
    except ValueError:
        raise SourceError(f"{spec}: expected sim:SEED with an integer seed") from None
    return SimSource(seed, fps=fps)


register_source("sim", open_sim_source)
