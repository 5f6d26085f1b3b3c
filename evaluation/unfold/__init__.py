"""The unfolding replay (thesis 7.2): `python evaluate.py task=unfold ...` -> ``reports/unfold/``.
`config` (typed settings), `trials` (one simulated trial, the resumable run), `metrics`
(tables 7.3, 7.4, coverage from the rows), `report` (tables.md, index.html, figure 7.8)."""
