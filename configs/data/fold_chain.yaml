# The folding policy's training world: the chain of balls, strips drawn by the strip scene's
# randomisation (models.fold_search.ChainWorldConfig holds every default, unit and type).
defaults:
  - fold_chain_schema
  - _self_
