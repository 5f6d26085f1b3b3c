# @package _global_
# The neural folding controller trained on the chain of balls by separable CMA-ES:
#   python train.py experiment=fold_policy state=petrik|ground_truth|foldnet
# state=foldnet also needs data.foldnet_residuals (python -m models.fold_search residuals ...).
defaults:
  - override /data: fold_chain
  - override /model: fold_policy
  - override /trainer: cmaes
state: ground_truth
run_name: fold_policy_${state}
test: false
trainer:
  # ours: start from the policy that imitates the circular path, steps of 0.1 about it. From all-zero
  # parameters with sigma0=1 (trainer.init=zeros trainer.sigma0=1.0) the best policy in 150
  # generations folded worse than the triangular path (docs/fold.md)
  init: circular
  sigma0: 0.1
