# The hanging scene (SPEC section 1). Typed by synth.config.HangingConfig, whose defaults
# are these values (a test keeps the two equal). Bounded normals: {mean, std, low, high};
# the thesis preset uses the means only; preset=randomized draws them.
defaults:
  - hanging_schema
  - _self_

name: hanging
schema_version: 1
t_floor: 0.81
cloth:
  vertices: 12                                             # 12 x 12 grid, as the original
  side: {mean: 0.479, std: 0.04, low: 0.35, high: 0.6}     # m
  mass: {mean: 0.5, std: 0.1, low: 0.2, high: 1.0}         # kg, whole cloth
  stiffness: {mean: 60.0, std: 10.0, low: 30.0, high: 90.0}  # springElasticStiffness, N/m
  bending: {mean: 0.5, std: 0.2, low: 0.05, high: 1.5}     # springBendingStiffness
  damping: {mean: 0.05, std: 0.015, low: 0.02, high: 0.15}  # springDampingStiffness
  friction: {mean: 0.5, std: 0.1, low: 0.2, high: 1.0}     # frictionCoeff (x the body's lateralFriction)
  collision_margin: 0.006                                  # m (PyBullet's default 0.02 floats the cloth)
  self_collision: false                                    # true: one fresh process per example
hanger:
  bar_top: 1.0
  profile: 0.04
  span_y: [-0.54, 0.50]
  span_x: [-0.27, 0.25]
  friction: {mean: 0.25, std: 0.08, low: 0.05, high: 0.6}  # lateralFriction; calibrated, see README
  x: {mean: 0.0, std: 0.01, low: -0.03, high: 0.03}
  y: {mean: 0.0, std: 0.01, low: -0.03, high: 0.03}
  z: {mean: 0.0, std: 0.01, low: -0.03, high: 0.03}
  yaw: {mean: 0.0, std: 0.02, low: -0.06, high: 0.06}
camera:
  width: 320
  height: 240
  fx: 288.6
  fy: 288.6
  cx: 160.0
  cy: 120.0
  near: 0.1
  far: 100.0
  position: [0.864, 1.036, 0.873]     # m, world
  euler_xyz: [1.793, 0.005, 2.331]    # rad, Blender XYZ Euler
  dx: {mean: 0.0, std: 0.02, low: -0.05, high: 0.05}
  dy: {mean: 0.0, std: 0.02, low: -0.05, high: 0.05}
  dz: {mean: 0.0, std: 0.02, low: -0.05, high: 0.05}
  droll: {mean: 0.0, std: 0.01, low: -0.03, high: 0.03}
  dpitch: {mean: 0.0, std: 0.01, low: -0.03, high: 0.03}
  dyaw: {mean: 0.0, std: 0.01, low: -0.03, high: 0.03}
sensor:
  noise_scale: {mean: 1.0, std: 0.3, low: 0.3, high: 2.0}
  grazing_deg: {mean: 78.0, std: 3.0, low: 70.0, high: 85.0}
  edge_dropout: {mean: 0.5, std: 0.15, low: 0.1, high: 0.9}
  edge_jump: 0.05
sim:
  dt: 0.006944444444444444      # 1/144 s: 6 steps per 24 fps frame
  substeps: 1
  settle_speed: 0.05            # m/s
  settle_check_every: 0.05      # s
  settle_min_time: 0.5
  settle_max_time: 4.0
  fps: 24.0
  num_samples: 51
grasp:
  mean: [0.0, 0.0, 1.5]
  std: [0.01, 0.4, 0.2]
checks:
  max_coordinate: 5.0
  floor_tolerance: 0.03
  bar_tolerance: 0.01
  max_attempts: 20
