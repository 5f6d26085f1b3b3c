# The hanging scene (thesis 3.3). Every default, unit and type is in
# synth.config.HangingConfig (registered as hanging_schema); this file selects that schema and
# holds only values that differ from its defaults (none today). Override on the command line,
# e.g. dataset.cloth.side.mean=0.5 or preset=randomized.
defaults:
  - hanging_schema
  - _self_
