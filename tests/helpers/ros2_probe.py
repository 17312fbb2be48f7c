"""A ROS 2 camera and listener for the node's tests, run with the ROS 2 environment's Python.

    python ros2_probe.py PLAN_JSON

PLAN: {"image_topic", "cmd_topic", "status_topic", "branch_topic", "phases": [{"scene": "left" |
"right" | "bad" | "gradient" | "none" | "npy", "npy": PATH (the frame of "npy"), "branch": TEXT
(published once on branch_topic as the phase starts), "seconds": S, "hz": H, "width": W,
"height": H, "until_processed": N, "camera_info": {"topic", "k": [9 floats], "width",
"height"}, "stamp_ahead_s": S, "odom": {"topic", "vx", "vy", "wz"}}]}.
Publishes synthetic frames whose colours a 1x1-convolution test model reads as classes (red:
trail, green: grass, blue: sky), with a CameraInfo (image size, ``k``) and an Odometry beside
each frame where the phase names them (frames stamped ``stamp_ahead_s`` ahead of the clock
where it says so), listens to the commands and the status, and prints one
JSON document with everything it sent and received (monotonic times) on stdout.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from scenes import camera_noise, gradient, scene
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String


def main() -> int:
    plan = json.loads(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("trailnav_probe")
    sensor = QoSProfile(
        depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
    )
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Image, plan["image_topic"], sensor)
    extra: dict = {}  # topic -> publisher of the phases' CameraInfo and Odometry
    for phase in plan["phases"]:
        for key, typ in (("camera_info", CameraInfo), ("odom", Odometry)):
            if key in phase and phase[key]["topic"] not in extra:
                extra[phase[key]["topic"]] = node.create_publisher(typ, phase[key]["topic"], sensor)
    branch = None
    if plan.get("branch_topic"):
        branch = node.create_publisher(String, plan["branch_topic"], 10)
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

    rng = np.random.default_rng(0)

    def processed() -> int:
        return sum("segment_ms" in s for _, s in record["status"])

    for phase in plan["phases"]:
        kind, hz = phase["scene"], float(phase.get("hz", 10.0))
        w, h = int(phase.get("width", 160)), int(phase.get("height", 120))
        img = scene(kind, w, h) if kind in ("left", "right", "bad") else None
        if kind == "gradient":
            img = gradient(w, h)
        if kind == "npy":
            img = np.load(phase["npy"])
            h, w = img.shape[:2]
        if "branch" in phase and branch is not None:
            deadline = time.monotonic() + 10.0
            while branch.get_subscription_count() == 0 and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            branch.publish(String(data=phase["branch"]))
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
                ahead = Duration(seconds=float(phase.get("stamp_ahead_s", 0.0)))
                m.header.stamp = (node.get_clock().now() + ahead).to_msg()
                m.height, m.width = h, w
                m.encoding = "yuv422" if kind == "bad" else "rgb8"
                m.step = w * 3
                m.data = camera_noise(img, rng).tobytes()
                if "camera_info" in phase:
                    info = CameraInfo()
                    info.header = m.header
                    info.width = int(phase["camera_info"].get("width", w))
                    info.height = int(phase["camera_info"].get("height", h))
                    info.k = [float(v) for v in phase["camera_info"]["k"]]
                    extra[phase["camera_info"]["topic"]].publish(info)
                if "odom" in phase:
                    od = Odometry()
                    od.header.stamp = m.header.stamp
                    od.twist.twist.linear.x = float(phase["odom"]["vx"])
                    od.twist.twist.linear.y = float(phase["odom"]["vy"])
                    od.twist.twist.angular.z = float(phase["odom"]["wz"])
                    extra[phase["odom"]["topic"]].publish(od)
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
