"""The hanging evaluation (thesis 7.1, 3.2): `python evaluate.py task=hang ...` ->
``reports/hang/``. `config` (typed settings), `metrics` (HangNet on the test split: tables 7.1,
7.2, figures 7.2-7.4), `trials` (the release choice replayed in the simulator), `report`."""
