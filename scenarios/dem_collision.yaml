# Two equal spheres (r = 1 mm, ρ = 2500 kg/m³) collide head-on at ±0.5 m/s with the linear
# spring-dashpot model, damping ratio ζ = 0.2, no friction or gravity. After the collision the
# kinetic energy is e² times the initial one, with e = exp(-πζ/sqrt(1-ζ²)) = 0.52662:
# KE0 = m v² = 2.6180e-6 J, KE_end = 7.2605e-7 J.
#
# `oblique`: the same spheres with friction (mu = 0.3, restitution 0.8, k_n = k_t = 5.168e5 N/m,
# contact ~10 us) meet at relative normal 1 m/s and tangential 5 m/s, offset so that the line of
# centres is along x at mid-contact; the contact slides throughout. Rigid-body Coulomb limit
# with J = m_eff (1 + e) v_n: each sphere's tangential speed drops by mu J / m, its spin becomes
# mu J r / I (I = 2/5 m r²): KE_end = 2 [m ((e v_n/2)² + (v_t/2 - mu J/m)²)/2 + I w²/2]
# = 5.5660e-5 J (from 6.8068e-5 J).
name: dem_collision
schedule:
  end_time: 1.0e-3       # s; contact lasts about 2.3e-5 s, from about 2e-4 s
output:
  interval: 1.0e-4       # s
  fields: [pair.particles, pair.kinetic_energy, oblique.particles, oblique.kinetic_energy]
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
  - name: oblique
    kind: dem
    params:
      dimension: 3
      model: linear
      material: { density: 2500, kn: 5.167712780049969e5, restitution: 0.8, mu: 0.3 }   # N/m
      particles:
        explicit:
          positions: [[-1.0003870772075865e-3, -1.5031492143578201e-5, 0], [1.0003870772075865e-3, 1.5031492143578201e-5, 0]]   # m
          radii: [1.0e-3, 1.0e-3]                          # m
          velocities: [[0.5, 2.5, 0], [-0.5, -2.5, 0]]    # m/s
      domain: { lo: [-0.01, -0.01, -0.01], hi: [0.01, 0.01, 0.01] }   # m
      dt_fraction: 0.005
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
  - name: oblique_kinetic_energy_after_sliding_impact
    field: oblique.kinetic_energy
    reference: 5.566012064242596e-5    # J, rigid-body Coulomb (gross sliding) limit, see the top
    tol: 1.0e-2
    error: relative
