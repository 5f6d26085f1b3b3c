"""The ironing replay (thesis 7.3): `python evaluate.py task=iron ...` -> ``reports/iron/``.
`config` (typed settings), `trials` (perception and ironing trials, the resumable run),
`metrics` (calibration, tables 7.5 and 7.6 from the rows), `report` (tables.md, index.html,
figure 7.10)."""
