# PGA-MAP-Elites on QDax's halfcheetah_uni: walker2d-uni-pga-me's settings on this task.
base: walker2d-uni-pga-me
env: {name: halfcheetah-uni, episode_length: 250}
