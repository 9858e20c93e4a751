"""Floor 5, running MAP-Elites: the compiled generation, seeds over devices, the host loop and its files.

Above the components (floor 3) and the `Experiment` schema (floor 4), below the
algorithms that call it (floor 6). Inside, the compiled program
(`qdframe.engine.map_elites`) knows nothing of the host steps around it
(checkpoints, loggers, memory, output files, `qdframe.engine.run`).
"""
