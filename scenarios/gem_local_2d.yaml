# Thesis ch. 2.4.3: local inference. The DEM oedometer feeds the granular element method, which
# infers only the forces on the six particles nearest the box centre (contacts with particles
# outside the six are unknowns of the local problem, like walls). Otherwise as
# scenarios/gem_oedometer_2d.yaml: every 0.1 s the `measure` coupler hands GEM the contact
# geometry and eq. 2.7 stresses and scores the inference by eq. 2.15 (thesis: local inference
# recovers the forces exactly when noiseless; measured here 1.5e-12).
name: gem_local_2d
seed: 2015
schedule:
  end_time: 1.0          # s
  max_window: 0.1        # s: one inference per 0.1 s; the DEM sub-cycles inside
  window: fixed
output:
  interval: 0.1          # s
  fields: [grains.particles, grains.contacts, grains.wall_force, gem.forces, gem.status, measure.error]
actors:
  - name: grains
    kind: dem
    params:
      dimension: 2
      model: linear
      material: { density: 2650, kn: 67.5e6, kt: 67.5e6, damping_ratio: 0.3, mu: 0.5 }   # kg/m^3, N/m, N/m
      particles:
        random: { count: 58, radius_min: 2.5e-3, radius_max: 4.0e-3 }
      domain: { lo: [0, 0], hi: [0.04, 0.16] }   # m
      walls:
        - { axis: "x", side: lower }
        - { axis: "x", side: upper }
        - { axis: "y", side: lower }
        - { axis: "y", side: upper, motion: { servo: { stress: 30.0e3 } } }   # Pa
      global_damping: 200.0   # 1/s, quasi-static relaxation
  - name: gem
    kind: gem
    # Contacts with outside particles are unknowns of the local problem (the outside particle has
    # no equations, like a wall) but keep the particle friction `mu_particle`.
    params: { formulation: static, mu_particle: 0.5, mu_wall: 0.0, local: { near: [0.02, 0.08, 0.0], count: 6 } }
    inputs:
      contacts: measure.contacts
      particles: measure.particles
      volume: measure.volume
      stress: measure.stress
      mass: measure.mass
couplers:
  - name: measure
    kind: measure
    params: { density: 2650 }   # kg/m^3, as the DEM material
    inputs: { contacts: grains.contacts, particles: grains.particles, inferred: gem.forces }
checks:
  - name: local_inference_error_at_equilibrium
    field: measure.error
    reference: 1.0e-6    # eq. 2.15, noiseless
    tol: 0.0
    error: at_most
  - name: top_wall_reaction
    field: grains.wall_force[10]
    reference: 1200.0    # N/m = 30 kPa x 0.04 m
    tol: 5.0e-3
    error: relative
