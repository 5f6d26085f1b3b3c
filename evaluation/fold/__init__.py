"""FoldNet's evaluation (thesis 7.4): `python evaluate.py task=fold foldnet=CKPT [data_file=FILE]`
-> ``reports/fold/``. `config` (typed settings), `trials` (predict the test trajectories),
`metrics` (eq. 7.8 and its breakdowns, the mean-shape baselines), `report`."""
