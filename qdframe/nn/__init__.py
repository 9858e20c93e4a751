"""Floor 2, the learners' numerics: linear layers, the shared optimizer step, the replay buffer.

Imports only `qdframe.core`; used by the components that learn (TD3, AURORA, MLP policies).
"""
