# Column collapse down an inclined plane (Hurley 2015 ch. 5.4.4, Fig. 5.8, Table 5.6): glass
# beads, a column L0 = 20 cm long (x), H0 = 14 cm high, 10 cm wide, behind a containing gate at
# x = 20 cm; gravity is tilted by θ (the plane inclined down toward +x) from t = 0; the column
# settles under self weight for 0.5 s, then the gate is lifted at 2 m/s (ch. 5.4.4: "lifting
# the containing wall ... with velocity 2 m/s"). θ = 10° here; the thesis runs θ = 0, 10, 16,
# 22° (gravity [9.81 sinθ, 0, −9.81 cosθ]: 0° [0, 0, −9.81], 16° [2.7040, 0, −9.4300],
# 22° [3.6749, 0, −9.0957]). Table 5.6: ρ0 = 1550 kg/m^3, μ_l = μ_h = μ_b = 0.435, c = 0,
# κ = 1e5 Pa, Δx = 1 cm, β on (dilation: false for the β = 0 runs). Without sidewalls (this
# file): periodic across (y); with sidewalls: `periodic: [false, false, false]` and walls
# [x_lo, x_hi, y_lo, y_hi, z_lo] (same properties as the base). Profiles h(x) at times after the
# lift: `grainflow validate sph` (check 7).
#
# Model: the elastic sub-yield option with artificial viscosity α = 1, as sph_column_collapse.
name: sph_collapse_incline
schedule:
  end_time: 2.5          # s
  stop_when: { field: column.ke_density, at_most: 1.0e-5 }   # J/m^3, the rest criterion
output:
  interval: 0.05         # s
  fields: [column.particles, column.velocity, column.max_x, column.max_height, column.ke_density]
actors:
  - name: column
    kind: sph_granular
    params:
      dx: 0.01                         # m
      box_hi: [1.2, 0.1, 0.3]          # m
      block_hi: [0.2, 0.1, 0.14]       # m
      periodic: [false, true, false]
      walls: [x_lo, x_hi, z_lo]
      rho0: 1550                       # kg/m^3
      kappa: 1.0e5                     # Pa
      mu_l: 0.435
      basal_friction: 0.435
      dilation: true
      gravity: [1.7035, 0.0, -9.6610]  # m/s^2: θ = 10°
      sub_yield: elastic
      artificial_viscosity: 1.0
      gates: [{ face: x_hi, position: 0.2, velocity: [0.0, 0.0, 2.0], start: 0.5 }]   # m, m/s, s
# No `checks:` block: the embedded-scene test runs every scene with checks to its end, and
# this one takes minutes; its checks are in `grainflow validate sph`.
