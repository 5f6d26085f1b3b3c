# The strip-folding scene (thesis 6.4.1). Every default, unit and type is in
# synth.config.StripConfig (registered as strip_schema); this file selects that schema and
# holds only values that differ from its defaults.
defaults:
  - strip_schema
  - _self_

backgrounds_dir: ${backgrounds_dir}   # the top-level key: python -m synth dataset=strip backgrounds_dir=DIR
