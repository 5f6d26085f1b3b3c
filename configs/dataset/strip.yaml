# The strip-folding scene (SPEC section 4, thesis 6.4.1). Typed by synth.config.StripConfig,
# whose defaults are these values (a test keeps the two equal). Bounded normals:
# {mean, std, low, high}. Every value is drawn under both presets (domain randomisation is
# the thesis's method for this dataset) and stored per frame under params/.
defaults:
  - strip_schema
  - _self_

name: strip
schema_version: 1
cloth:
  length: {mean: 0.40, std: 0.05, low: 0.30, high: 0.50}     # m, along x
  width: {mean: 0.07, std: 0.015, low: 0.04, high: 0.10}     # m
  mass: {mean: 0.02, std: 0.005, low: 0.012, high: 0.035}    # kg, whole strip
  stiffness: {mean: 170.0, std: 25.0, low: 120.0, high: 220.0}  # springElasticStiffness; < 100 stretched > 3%, 300 exploded
  bending: {mean: 0.5, std: 0.2, low: 0.1, high: 1.2}        # springBendingStiffness
  damping: {mean: 0.1, std: 0.03, low: 0.03, high: 0.2}      # springDampingStiffness
  friction: {mean: 0.5, std: 0.15, low: 0.2, high: 1.0}      # frictionCoeff
  sim_nodes: [25, 3]        # coarse simulation mesh (along, across): 241 nodes were unstable
  visual_nodes: [241, 3]    # skinned visual mesh; its middle row is the 241-point label
  collision_margin: 0.003   # m
  self_collision: true      # without it the folded layers pass through each other
table:
  half_extents: [0.6, 0.45]  # m, around the strip centre
  friction: {mean: 0.6, std: 0.15, low: 0.2, high: 1.0}      # lateralFriction
  hidden_probability: 0.2    # share of renders with the table replaced by the background
fold:
  path_types: [triangular, circular, trapezoidal, polygonal]  # cycled by trajectory index
  place_x_ratio: {mean: 0.12, std: 0.05, low: 0.05, high: 0.3}  # place x / strip length; < 0.05 crushed the fixed end
  place_y: {mean: 0.0, std: 0.01, low: -0.02, high: 0.02}      # m
  place_z: 0.006                                               # m, on the lower layer
  height: {mean: 0.12, std: 0.03, low: 0.06, high: 0.2}        # m (triangular, trapezoidal)
  apex: {mean: 0.5, std: 0.1, low: 0.3, high: 0.7}             # triangular apex position
  alpha: {mean: 1.1, std: 0.15, low: 0.8, high: 1.45}          # rad, trapezoidal lift
  beta: {mean: 1.1, std: 0.15, low: 0.8, high: 1.45}           # rad, trapezoidal lowering
  height_ratio: {mean: 1.0, std: 0.15, low: 0.7, high: 1.3}    # circular, polygonal
  waypoints: {mean: 4.0, std: 1.0, low: 2.0, high: 7.0}        # polygonal (rounded)
  waypoint_jitter: {mean: 0.0, std: 0.08, low: -0.2, high: 0.2}  # x R, radial
camera:
  width: 224
  height: 224
  fov_deg: {mean: 50.0, std: 4.0, low: 40.0, high: 60.0}       # vertical
  distance: {mean: 0.65, std: 0.1, low: 0.5, high: 0.95}       # m from the target
  elevation_deg: {mean: 55.0, std: 15.0, low: 20.0, high: 88.0}
  azimuth_deg: {mean: 0.0, std: 90.0, low: -180.0, high: 180.0}
  target_jitter: {mean: 0.0, std: 0.02, low: -0.05, high: 0.05}  # m, per axis, around the strip centre
  near: 0.05
  far: 10.0
lights:
  count: 3
  distance: {mean: 1.2, std: 0.3, low: 0.5, high: 2.0}         # m from the strip centre
  elevation_deg: {mean: 55.0, std: 15.0, low: 15.0, high: 88.0}
  azimuth_deg: {mean: 0.0, std: 100.0, low: -180.0, high: 180.0}
  intensity: {mean: 0.6, std: 0.2, low: 0.1, high: 1.2}        # at reference_distance
  ambient: {mean: 0.25, std: 0.08, low: 0.05, high: 0.5}
  reference_distance: 1.0
strip_texture:
  checker_probability: 0.5
  square: {mean: 0.03, std: 0.015, low: 0.005, high: 0.08}     # m
  channel: {mean: 0.5, std: 0.25, low: 0.0, high: 1.0}
table_texture:
  checker_probability: 0.5
  square: {mean: 0.05, std: 0.03, low: 0.015, high: 0.15}     # m: the table texture has 256 px over 1.2 m
  channel: {mean: 0.5, std: 0.25, low: 0.0, high: 1.0}
sim:
  dt: 0.0020833333333333333  # 1/480 s: 1/240 exploded with springs stiff enough not to stretch
  steps_per_frame: 8         # 60 frames per simulated second
  frames: 251
  move_frames: 231           # frames 1..231 move along the path; the end then holds
checks:
  max_stretch: 0.03
  fixed_end_tolerance: 0.005
  max_tracking_error: 0.002
  max_coordinate: 2.0
  max_attempts: 10
backgrounds_dir: ${backgrounds_dir}   # the top-level key: python -m synth dataset=strip backgrounds_dir=DIR
