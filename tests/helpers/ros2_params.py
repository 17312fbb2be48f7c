"""What ``ros2 param describe / get / set`` show of a node, run with the ROS 2 environment's Python.

    python ros2_params.py NODE_NAME

Prints one JSON document: each parameter's type, read-only flag, range ([from, to] or null),
value and description, and the result of setting ``no_frame_timeout_s`` to 0.3 while the node runs.
"""

from __future__ import annotations

import json
import sys

import rclpy
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient


def main() -> int:
    target = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node("trailnav_param_probe")
    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(timeout_sec=30.0):
        print(json.dumps({"error": f"no parameter services of {target}"}))
        return 1

    def done(future):  # type: ignore[no-untyped-def]
        rclpy.spin_until_future_complete(node, future, timeout_sec=30.0)
        return future.result()

    names = list(done(client.list_parameters()).result.names)
    descs = done(client.describe_parameters(names)).descriptors
    values = done(client.get_parameters(names)).values
    out: dict = {"parameters": {}}
    for name, d, v in zip(names, descs, values, strict=True):
        rng = None
        if d.floating_point_range:
            rng = [d.floating_point_range[0].from_value, d.floating_point_range[0].to_value]
        elif d.integer_range:
            rng = [d.integer_range[0].from_value, d.integer_range[0].to_value]
        out["parameters"][name] = {
            "type": int(d.type),
            "read_only": bool(d.read_only),
            "range": rng,
            "value": parameter_value_to_python(v),
            "description": d.description,
        }
    result = done(client.set_parameters([Parameter("no_frame_timeout_s", value=0.3)])).results[0]
    out["set_no_frame_timeout_s"] = {"successful": bool(result.successful), "reason": result.reason}
    print(json.dumps(out))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
