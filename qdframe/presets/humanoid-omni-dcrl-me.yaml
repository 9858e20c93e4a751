# DCRL-MAP-Elites on QDax's humanoid_omni: walker2d-uni-dcrl-me's settings on this task, with the final x-y position as descriptor.
base: walker2d-uni-dcrl-me
env: {name: humanoid-omni, episode_length: 250}
descriptor: {name: last-position}
emitter: {reward_offset: 0.0}
