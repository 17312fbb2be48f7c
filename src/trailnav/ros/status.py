"""What the ROS nodes' shared core publishes through, and the status beside each command.

No ROS import: :class:`Transport` is what a client library (rospy, rclpy) gives
:class:`~trailnav.ros.core.NodeCore`; :func:`status_dict` is the JSON status of every command.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from trailnav.camera import MountPose
from trailnav.navigation.pipeline import PipelineOutput
from trailnav.types import VelocityCommand

__all__ = ["Transport", "as_array", "same_mount", "status_dict"]


class Transport(Protocol):
    """What a ROS client library gives the core."""

    def now(self) -> float:
        """The node's clock (ROS time), seconds."""
        ...

    def ok(self) -> bool:
        """False once the node is shutting down."""
        ...

    def log(self, level: str, message: str) -> None:
        """Log at ``debug``, ``info``, ``warn``, ``error`` or ``fatal``."""
        ...

    def publish(
        self, cmd: VelocityCommand, status: dict[str, Any], detail: tuple[Any, Any] | None
    ) -> None:
        """Publish the command, the status and (``detail``: image, pipeline output) overlay."""
        ...


def status_dict(
    cmd: VelocityCommand,
    processed: int,
    dropped_old: int,
    out: PipelineOutput | None,
    sources: dict[str, Any] | None = None,
    replaced: int = 0,
    received: int = 0,
    lost: int | None = None,
) -> dict[str, Any]:
    """The JSON status published beside every command.

    The counters run from the node's start: frames ``received`` from the transport,
    ``processed``, ``dropped_old`` (stale when picked up), ``replaced`` (by a newer frame
    before the worker picked them up) and, where the transport can tell, ``lost`` (frames the
    middleware saw but never received whole). ``sources`` says where the camera model, its
    mounting and the filter's motion came from.
    """
    status: dict[str, Any] = {
        "stamp": cmd.stamp,
        "status": cmd.status.value,
        "reason": cmd.reason,
        "vx": cmd.vx,
        "vy": cmd.vy,
        "yaw_rate": cmd.yaw_rate,
        "processed": processed,
        "dropped_old": dropped_old,
        "replaced": replaced,
        "received": received,
    }
    if lost is not None:
        status["lost"] = lost
    if out is not None:
        status["segment_ms"] = round(out.segment_ms, 2)
        status["plan_ms"] = round(out.plan_ms, 3)
        if out.planner is not None and out.planner.estimate.valid:
            est = out.planner.estimate
            status["offset_m"] = round(est.lateral_offset_m, 4)
            status["heading_rad"] = round(est.heading_error_rad, 4)
        if out.planner is not None:
            fork = out.planner.fork
            if fork.branches:
                status["fork"] = {
                    "branches": fork.branches,
                    "taken": fork.taken,
                    "asked": fork.choice,
                    "forks_passed": fork.fork_index,
                }
    if sources:
        status.update(sources)
    return status


def as_array(data: Any) -> npt.NDArray[np.uint8]:
    """A message's ``data`` as a flat uint8 array, without a copy where it is a buffer.

    rospy gives ``bytes``, rclpy an ``array.array('B')``: both are viewed in place.
    """
    try:
        return np.frombuffer(data, dtype=np.uint8)
    except (TypeError, ValueError):  # a sequence of ints, not a buffer
        return np.asarray(data, dtype=np.uint8).ravel()


def same_mount(a: MountPose, b: MountPose, tol: float = 1e-4) -> bool:
    """Whether two camera mountings agree (height, pitch, roll, forward offset) within ``tol``."""
    pa = (a.height_m, a.pitch_rad, a.roll_rad, a.forward_m)
    pb = (b.height_m, b.pitch_rad, b.roll_rad, b.forward_m)
    return max(abs(x - y) for x, y in zip(pa, pb, strict=True)) < tol
