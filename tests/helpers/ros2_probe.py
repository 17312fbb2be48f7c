"""A ROS 2 camera and listener for the node's tests, run with the ROS 2 environment's Python.

    python ros2_probe.py PLAN_JSON

PLAN: {"image_topic", "cmd_topic", "status_topic", "phases": [{"scene": "left" | "right" |
"bad" | "none", "seconds": S, "hz": H, "width": W, "height": H, "until_processed": N}]}.
Publishes synthetic frames whose colours a 1x1-convolution test model reads as classes (red:
trail, green: grass, blue: sky), listens to the commands and the status, and prints one JSON
document with everything it sent and received (monotonic times) on stdout.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from std_msgs.msg import String


def scene(kind: str, width: int, height: int) -> np.ndarray:
    """Blue sky above the horizon, green grass, a red trail bending ``kind`` (left / right)."""
    img = np.zeros((height, width, 3), np.uint8)
    img[:, :, 1] = 255
    horizon = height // 3
    img[:horizon] = (0, 0, 255)
    rows = np.arange(horizon, height)
    t = (height - rows) / (height - horizon)  # 0 at the bottom, 1 at the horizon
    shift = (-1 if kind == "left" else 1) * 0.45 * width * t**1.5
    centre = width / 2 + shift
    half = (0.25 * width) * (1 - 0.8 * t)
    cols = np.arange(width)
    for r, c, h in zip(rows, centre, half, strict=True):
        img[r, (cols > c - h) & (cols < c + h)] = (255, 0, 0)
    return img


def main() -> int:
    plan = json.loads(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("trailnav_probe")
    sensor = QoSProfile(
        depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
    )
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Image, plan["image_topic"], sensor)
    record: dict = {"twists": [], "status": [], "sent": []}
    node.create_subscription(
        Twist,
        plan["cmd_topic"],
        lambda m: record["twists"].append([time.monotonic(), m.linear.x, m.linear.y, m.angular.z]),
        reliable,
    )
    node.create_subscription(
        String,
        plan["status_topic"],
        lambda m: record["status"].append([time.monotonic(), json.loads(m.data)]),
        reliable,
    )
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    record["connected"] = pub.get_subscription_count() > 0

    def processed() -> int:
        return sum("segment_ms" in s for _, s in record["status"])

    for phase in plan["phases"]:
        kind, hz = phase["scene"], float(phase.get("hz", 10.0))
        w, h = int(phase.get("width", 160)), int(phase.get("height", 120))
        img = scene(kind, w, h) if kind in ("left", "right", "bad") else None
        start = time.monotonic()
        target = processed() + int(phase.get("until_processed", 0))
        record.setdefault("phases", []).append([kind, start])
        next_t = start
        while time.monotonic() - start < float(phase["seconds"]):
            if phase.get("until_processed") and processed() >= target:
                break
            now = time.monotonic()
            if img is not None and now >= next_t:
                m = Image()
                m.header.stamp = node.get_clock().now().to_msg()
                m.height, m.width = h, w
                m.encoding = "yuv422" if kind == "bad" else "rgb8"
                m.step = w * 3
                m.data = img.tobytes()
                pub.publish(m)
                record["sent"].append([now, kind])
                next_t += 1.0 / hz
            rclpy.spin_once(node, timeout_sec=0.002)
        print(f"phase done: {kind}, processed {processed()}", file=sys.stderr, flush=True)
    end = time.monotonic() + float(plan.get("linger_s", 0.3))
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    print(json.dumps(record))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
