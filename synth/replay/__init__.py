"""The worlds the evaluation harnesses replay (not dataset scenes): `garments` (the six
parametric garment categories), `unfold` (a garment folded on a table, observed, unfolded by a
grasp), `iron` (a wrinkled panel on an ironing board under a force-controlled iron). Each is a
`synth.world.ClothWorld` configured by a frozen dataclass."""
