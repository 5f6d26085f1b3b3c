# The hanging scene (SPEC section 1). Typed by synth.config.HangingConfig.
# Bounded normals: {mean, std, low, high}; the thesis preset uses the means only.
defaults:
  - hanging_schema
  - _self_

name: hanging
t_floor: 0.81
cloth:
  vertices: 12
  side: {mean: 0.479, std: 0.04, low: 0.35, high: 0.6}
  mass: {mean: 0.5, std: 0.1, low: 0.2, high: 1.0}
  stiffness: {mean: 60.0, std: 10.0, low: 30.0, high: 90.0}
  bending: {mean: 0.5, std: 0.2, low: 0.05, high: 1.5}
  damping: {mean: 0.1, std: 0.03, low: 0.03, high: 0.3}
  friction: {mean: 0.5, std: 0.1, low: 0.2, high: 1.0}
  collision_margin: 0.006
  self_collision: false
hanger:
  friction: {mean: 1.0, std: 0.2, low: 0.4, high: 1.6}
sim:
  dt: 0.006944444444444444   # 1/144 s: 6 steps per 24 fps frame
