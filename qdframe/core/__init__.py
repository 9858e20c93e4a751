"""Floor 1, what every floor shares: array types, protocols, spaces, the CVT, config bases, the registry.

Nothing here imports another qdframe floor. Plugins reach these names through
`qdframe.types`, `qdframe.protocols`, `qdframe.spaces` and `qdframe.config`.
"""
