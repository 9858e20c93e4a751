# PGA-MAP-Elites on QDax's humanoid_uni: walker2d-uni-pga-me's settings on this task.
base: walker2d-uni-pga-me
env: {name: humanoid-uni, episode_length: 250}
