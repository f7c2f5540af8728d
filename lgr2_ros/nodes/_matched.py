"""Whether an endpoint is matched to every peer on its topic, not only seeing them in the graph.

A node appears in the graph (``get_*_info_by_topic``) before DDS has matched our endpoint to
its one; under load the gap is seconds. A volatile message sent in it is lost: an instruction
nobody answers, an event sent once that never arrives.
"""

from __future__ import annotations

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription


def matched_peers(node: Node, endpoint: Publisher | Subscription) -> set[str] | None:
    """The names of the nodes on the other side of ``endpoint``'s topic once it is matched to
    every one of their endpoints there; None while some are only seen."""
    if isinstance(endpoint, Publisher):
        peers, matched = (
            node.get_subscriptions_info_by_topic(endpoint.topic_name),
            endpoint.get_subscription_count(),
        )
    else:
        peers, matched = (
            node.get_publishers_info_by_topic(endpoint.topic_name),
            endpoint.get_publisher_count(),
        )
    return {p.node_name for p in peers} if matched >= len(peers) else None
