# Separable CMA-ES over the folding policy's parameters (models.fold_search.PolicySearchConfig)
defaults:
  - cmaes_schema
  - _self_
