# Granular column collapse (Hurley 2015 ch. 5.4.3, Table 5.3, grit): a column L0 = 9 cm long,
# H0 = 18 cm high (aspect ratio a = H0/L0 = 2; set block_hi[2] for others), 10 cm wide and
# periodic across, against the left wall of a 60 cm floor, held by a containing gate at
# x = L0 that is deleted at t = 0.5 s after settling under self weight (ch. 5.4.3: "settle ...
# before instantaneously deleting the right-most vertical wall"). Table 5.3 grit:
# ρ0 = 1404 kg/m^3, μ_l = μ_h = 0.74, μ_b = 0.335, c = 0, κ = 1e5 Pa, Δx = 1 cm; β on
# (dilation: false for the β = 0 runs). Glass (Table 5.3): sph_column_collapse_glass.
# Runout L = max_x, final height H = max_height; eq. (5.32): H0/H ~ λ1 a^α1,
# (L − L0)/L0 ~ λ2 a^α2.
#
# Model: the elastic sub-yield option with artificial viscosity α = 1 (see
# solvers/sph/src/sub_yield.rs), so the deposit comes to rest (KE density below 1e-5 J/m^3)
# and the run ends there; `sub_yield: viscous, artificial_viscosity: 0` is the thesis's
# regularised rigid-viscoplastic law, whose deposit creeps and runs to end_time.
name: sph_column_collapse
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
      dx: 0.01                         # m
      box_hi: [0.6, 0.1, 0.3]          # m
      block_hi: [0.09, 0.1, 0.18]      # m
      periodic: [false, true, false]
      rho0: 1404                       # kg/m^3
      kappa: 1.0e5                     # Pa
      mu_l: 0.74
      basal_friction: 0.335
      dilation: true
      sub_yield: elastic
      artificial_viscosity: 1.0
      gates: [{ face: x_hi, position: 0.09, remove_time: 0.5 }]   # m, s
# No `checks:` block: the embedded-scene test runs every scene with checks to its end, and
# this one takes minutes; its checks are in `grainflow validate sph`.
