# Thesis ch. 2.4: 58 disks (radii uniform in [2.5, 4] mm, seeded random loose packing) in a 4 cm
# wide box with frictionless walls, no gravity, μ = 0.5 between particles, linear contacts
# kn = kt = 67.5 kN/mm, the top wall servo-controlled to 30 kPa; run to equilibrium. In 2D the
# disks are per unit thickness (ch. 3.2.2), so wall forces are in N/m: the top wall must carry
# 30 kPa x 0.04 m = 1200 N/m.
name: dem_oedometer_2d
seed: 2015
schedule:
  end_time: 1.0          # s
output:
  interval: 0.1          # s
  fields: [grains.particles, grains.contacts, grains.wall_force, grains.coordination, grains.kinetic_energy]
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
checks:
  # wall_force holds [Fx, Fy, Fz] per wall in wall order: component 10 is the top wall's Fy.
  - name: top_wall_reaction
    field: grains.wall_force[10]
    reference: 1200.0    # N/m = 30 kPa x 0.04 m
    tol: 5.0e-3
    error: relative
  - name: bottom_wall_reaction
    field: grains.wall_force[7]
    reference: -1200.0   # N/m, the bottom wall pushed down by the grains
    tol: 5.0e-3
    error: relative
