defaults:
  - foldnet_schema
  - _self_
