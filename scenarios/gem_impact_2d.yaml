# Thesis ch. 3.4: the intruder impact of scenarios/dem_impact_2d.yaml (400 polyurethane disks,
# a 20 cm steel disk hitting the settled bed at 2.4 m/s at about 1.145 s) feeds the dynamic
# granular element method (eq. 3.18) every 0.5 ms frame from t = 1.1 s. The `measure` coupler
# hands GEM the contact geometry, eq. 2.7 stresses, the DEM masses, exact centre-of-mass
# accelerations and angular-momentum rates (set `acceleration: {finite_difference: {...}}` for
# the ch. 3.3.2 filtered differences of positions), and scores every inference against the DEM
# forces by eq. 2.15 (`measure.error`; `measure.truth_tension` > 0 would mark frames where a
# damped DEM contact is attractive, which GEM's f_n >= 0 cannot recover: the DEM runs with
# `limit_damping: true`, the total normal force clamped at >= 0, so there are none).
#
# Outputs for the thesis' figures: the intruder's vertical force against time, inferred
# (`gem.tracked_force[1]`) and DEM (`bed.intruder_force[1]`, `measure.truth_tracked_force[1]`),
# like Fig. 3.9; the maximum contact force so far against distance from the intruder centre in
# 25 bins of 2 cm, inferred (`gem.max_force_profile`) and DEM (`measure.truth_max_force_profile`),
# like Fig. 3.10. DEM set-up and its assumptions: see scenarios/dem_impact_2d.yaml.
name: gem_impact_2d
seed: 34
schedule:
  end_time: 1.2          # s; impact at about 1.145 s
  max_window: 5.0e-4     # s: one frame per 0.5 ms
  breakpoints: [0.9, 1.1]
output:
  interval: 5.0e-4       # s
  fields: [bed.intruder_force, gem.tracked_force, measure.truth_tracked_force, gem.max_force_profile,
           measure.truth_max_force_profile, measure.error, measure.truth_tension, gem.status]
actors:
  - name: bed
    kind: dem
    params:
      dimension: 2
      model: linear
      limit_damping: true    # no attractive damped contacts: every frame is admissible for GEM
      material: { density: 1200, youngs_modulus: 12.0e6, poisson_ratio: 0.5, restitution: 0.5, mu: 0.6 }
      particles:
        random: { count: 400, radius_min: 0.0127, radius_max: 0.015875, sizes: bidisperse, lo: [0, 0], hi: [0.81, 0.69] }
      domain: { lo: [0, 0], hi: [0.81, 1.22] }   # m
      walls:
        - { axis: x, side: lower, mu: 0.6, material: 0 }
        - { axis: x, side: upper, mu: 0.6, material: 0 }
        - { axis: y, side: lower, mu: 0.6, material: 0 }
      gravity: [0, -9.81]
      max_overlap: 0.3
      intruder:
        radius: 0.1
        position: [0.405, 0.79]
        release_time: 0.9
        impact_speed: 2.4
        material: { density: 7850, youngs_modulus: 200.0e9, poisson_ratio: 0.3, restitution: 0.5, mu: 0.6 }
  - name: gem
    kind: gem
    params:
      formulation: dynamic
      lambda: 0.014          # m: about a grain radius, so both residuals of eq. 3.18 weigh alike
      mu_particle: 0.6
      mu_wall: 0.6
      gravity: [0, -9.81, 0] # m/s^2, as the DEM (accelerations include it)
      start: 1.1             # s: infer from just before the impact
      interval: 5.0e-4       # s: one inference per frame; the stiff DEM sub-cycles in between
      track: { particle: 400, bins: 25, max_distance: 0.5 }   # the intruder (id = count)
    inputs:
      contacts: measure.contacts
      particles: measure.particles
      volume: measure.volume
      stress: measure.stress
      mass: measure.mass
      acceleration: measure.acceleration
      angular_momentum_rate: measure.angular_momentum_rate
couplers:
  - name: measure
    kind: measure
    params:
      density: 1200          # kg/m^3 (unused: masses come from the DEM, intruder included)
      gravity: [0, -9.81, 0]
      track: { particle: 400, bins: 25, max_distance: 0.5 }
    inputs: { contacts: bed.contacts, particles: bed.particles, mass: bed.particle_mass, inferred: gem.forces }
# No `checks:` here (the embedded-scene test would run this 2-minute scene on every `make test`):
# validation 4 on this scene is the ignored test tests/gem_impact.rs
# (`cargo test --release --test gem_impact -- --ignored`); the DEM's own checks are those of
# dem_impact_2d.
