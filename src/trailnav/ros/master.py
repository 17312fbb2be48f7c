"""The ROS 1 node's view of the master and of rospy's publisher connections (no rospy import).

:func:`master_pid` asks the master at a URI for its process id over XML-RPC, with a socket
timeout (a master that restarts answers with another one); :func:`sent_counts` and
:func:`written` read rospy's connection statistics, so that the node waits until its final
zero Twist is out before it exits.
"""

from __future__ import annotations

import xmlrpc.client
from typing import Any

__all__ = ["master_pid", "sent_counts", "written"]


class _TimeoutTransport(xmlrpc.client.Transport):
    """XML-RPC over HTTP with a socket timeout (an unreachable master must not hang a check)."""

    def make_connection(self, host: Any) -> Any:
        conn = super().make_connection(host)
        conn.timeout = 2.0
        return conn


def master_pid(uri: str, caller_id: str) -> int | None:
    """The process id of the ROS master at ``uri``; None when it does not answer."""
    try:
        proxy = xmlrpc.client.ServerProxy(uri, transport=_TimeoutTransport())
        reply: Any = proxy.getPid(caller_id)
        code, _msg, pid = reply
    except (OSError, xmlrpc.client.Error, ValueError, TypeError):
        return None
    return int(pid) if code == 1 else None


def _connections(pub: Any) -> list[Any]:
    """The live connections of ``pub`` (rospy internals: none where they are not there)."""
    impl = getattr(pub, "impl", None)
    return [c for c in list(getattr(impl, "connections", ())) if not getattr(c, "done", True)]


def sent_counts(pub: Any) -> dict[Any, int]:
    """Messages written so far to each live connection of ``pub`` ({}: no statistics, no wait)."""
    try:
        return {c.id: int(c.stat_num_msg) for c in _connections(pub)}
    except (AttributeError, TypeError, ValueError):
        return {}


def written(pub: Any, before: dict[Any, int]) -> bool:
    """Whether each live connection in ``before`` wrote since, queues nothing and is idle.

    rospy's queued connections write on their own thread, which takes the queue before it
    sends and counts the message after: an empty queue alone does not mean the last message is
    out. The writer waits on the connection's condition when it has sent everything. A closed
    connection counts as done.
    """
    for c in _connections(pub):
        if c.id not in before:
            continue
        if c.stat_num_msg <= before[c.id] or getattr(c, "_queue", None):
            return False
        cond = getattr(c, "_cond_data_available", None)
        if cond is not None and not getattr(cond, "_waiters", True):
            return False  # still sending
    return True
