defaults:
  - strip_schema
  - _self_

path: data/strip.h5
seed: ${seed}
