# PGA-MAP-Elites on QDax's hopper_uni: walker2d-uni-pga-me's settings on this task.
base: walker2d-uni-pga-me
env: {name: hopper-uni, episode_length: 250}
