# PGA-MAP-Elites on QDax's ant_uni: walker2d-uni-pga-me's settings on this task.
base: walker2d-uni-pga-me
env: {name: ant-uni, episode_length: 250}
