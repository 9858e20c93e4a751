# DCRL-MAP-Elites on QDax's humanoid_uni: walker2d-uni-dcrl-me's settings on this task.
base: walker2d-uni-dcrl-me
env: {name: humanoid-uni, episode_length: 250}
emitter: {reward_offset: 0.0}
