"""The ports between the pure core and the world: ``Autopilot``, ``Mesh`` and ``Clock``.

Each port is a small protocol (``fmon.ports.protocols``) with one real implementation
(MAVSDK, Zenoh, the wall clock) and an in-memory one for the offline engine and the tests
(docs/architecture.md).
"""
