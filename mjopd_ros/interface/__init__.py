"""
What both sides of the wire agree on.

:mod:`names` (no rclpy): topic and service names, the stream table, rollout
states, stamps and namespaces; :mod:`qos`: the QoS profiles; :mod:`messages`:
the rclpy message classes of the streams.
"""
