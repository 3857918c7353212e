# 400 Hertz spheres (radii 0.8-1.2 mm, seeded random loose packing) settling under gravity onto a
# frictional floor in a box periodic in x and z. Small and fast: used by the tests for
# thread-count determinism and by `grainflow run dem_settle_3d` as a first DEM scene.
name: dem_settle_3d
seed: 7
schedule:
  end_time: 0.05         # s
output:
  interval: 0.01         # s
  fields: [grains.particles, grains.kinetic_energy, grains.wall_force, grains.coordination]
actors:
  - name: grains
    kind: dem
    params:
      dimension: 3
      model: hertz
      material: { density: 2500, kn: 1.0e8, gamma_n: 1.0e7, mu: 0.3 }   # kg/m^3, Pa, 1/(m s)
      particles:
        random: { count: 400, radius_min: 0.8e-3, radius_max: 1.2e-3, speed: 0.05 }
      domain: { lo: [0, 0, 0], hi: [0.015, 0.03, 0.015], periodic: [true, false, true] }   # m
      walls:
        - { axis: y, side: lower, mu: 0.3 }
        - { axis: y, side: upper }
      gravity: [0, -9.81, 0]   # m/s^2
