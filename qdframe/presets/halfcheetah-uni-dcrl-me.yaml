# DCRL-MAP-Elites on QDax's halfcheetah_uni: walker2d-uni-dcrl-me's settings on this task.
base: walker2d-uni-dcrl-me
env: {name: halfcheetah-uni, episode_length: 250}
emitter: {reward_offset: 9.231}
