"""Floor 8, the top: config sources (files, presets, overrides), the ``qdframe`` command and studies."""
