# Two equal spheres (r = 1 mm, ρ = 2500 kg/m³) collide head-on at ±0.5 m/s with the linear
# spring-dashpot model, damping ratio ζ = 0.2, no friction or gravity. After the collision the
# kinetic energy is e² times the initial one, with e = exp(-πζ/sqrt(1-ζ²)) = 0.52662:
# KE0 = m v² = 2.6180e-6 J, KE_end = 7.2605e-7 J. (Oblique impacts with friction are in
# `grainflow validate dem`.)
name: dem_collision
schedule:
  end_time: 1.0e-3       # s; contact lasts about 2.3e-5 s, from about 2e-4 s
output:
  interval: 1.0e-4       # s
  fields: [pair.particles, pair.kinetic_energy]
actors:
  - name: pair
    kind: dem
    params:
      dimension: 3
      model: linear
      material: { density: 2500, kn: 1.0e5, damping_ratio: 0.2, mu: 0.0 }   # kg/m^3, N/m
      particles:
        explicit:
          positions: [[-1.1e-3, 0, 0], [1.1e-3, 0, 0]]   # m
          radii: [1.0e-3, 1.0e-3]                          # m
          velocities: [[0.5, 0, 0], [-0.5, 0, 0]]         # m/s
      domain: { lo: [-0.01, -0.01, -0.01], hi: [0.01, 0.01, 0.01] }   # m
      dt_fraction: 0.005   # 200 steps per contact: the default 0.05 (20 steps) misses e by 0.7 %
checks:
  - name: kinetic_energy_at_t0
    field: pair.kinetic_energy
    at: 0.0
    reference: 2.6179938779914943e-6   # J, m v²
    tol: 1.0e-12
    error: relative
  - name: kinetic_energy_after_rebound
    field: pair.kinetic_energy
    reference: 7.260462934508599e-7    # J, e² m v² with e = exp(-πζ/sqrt(1-ζ²))
    tol: 1.0e-2
    error: relative
