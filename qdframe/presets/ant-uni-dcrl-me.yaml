# DCRL-MAP-Elites on QDax's ant_uni: walker2d-uni-dcrl-me's settings on this task.
base: walker2d-uni-dcrl-me
env: {name: ant-uni, episode_length: 250}
emitter: {reward_offset: 3.24}
