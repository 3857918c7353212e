# Granular column collapse, fine glass beads (Hurley 2015 ch. 5.4.3, Table 5.3): a column
# L0 = 2.5 cm long, H0 = 10 cm high (a = 4; set block_hi[2] for others), 5 cm wide and periodic
# across (a periodic axis spans at least 8 Δx), held by a gate at x = L0 deleted at t = 0.3 s
# after settling. Table 5.3 glass: ρ0 = 1450 kg/m^3, μ_l = μ_h = 0.456, μ_b = 0.263, c = 0,
# κ = 1e5 Pa, Δx = 0.5 cm (the thesis's table prints "cm" for 0.005 m); β on. The same model
# choice as sph_column_collapse (elastic sub-yield, α = 1).
name: sph_column_collapse_glass
schedule:
  end_time: 3.0          # s
  stop_when: { field: column.ke_density, at_most: 1.0e-5 }   # J/m^3, the rest criterion
output:
  interval: 0.05         # s
  fields: [column.particles, column.pressure, column.velocity, column.max_x, column.max_height, column.ke_density]
actors:
  - name: column
    kind: sph_granular
    params:
      dx: 0.005                        # m
      box_hi: [0.4, 0.05, 0.15]        # m
      block_hi: [0.025, 0.05, 0.1]     # m
      periodic: [false, true, false]
      rho0: 1450                       # kg/m^3
      kappa: 1.0e5                     # Pa
      mu_l: 0.456
      basal_friction: 0.263
      dilation: true
      sub_yield: elastic
      artificial_viscosity: 1.0
      gates: [{ face: x_hi, position: 0.025, remove_time: 0.3 }]   # m, s
# No `checks:` block: the embedded-scene test runs every scene with checks to its end, and
# this one takes minutes; its checks are in `grainflow validate sph`.
