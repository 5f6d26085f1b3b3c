# The neural folding controller's policy: one hidden layer of 20 tanh units (thesis 6.3)
defaults:
  - fold_policy_schema
  - _self_
