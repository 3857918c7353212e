# Infinite inclined-plane flow (Hurley 2015 ch. 5.4.2, Table 5.2): a 15 cm deep layer of a
# rate-dependent granular material (μ_l = 0.268, μ_h = 0.577, D* = 20 1/s, basal friction = the
# same rate law) on five layers of boundary particles, periodic along the slope (x, 10 cm) and
# across it (y, 8 cm: a periodic axis spans at least 8 Δx; the thesis's 5 cm is too narrow for
# that). It settles under gravity for 0.2 s, then gravity is rotated by θ = 21° (override with
# `--set actors[0].params.tilt.gravity=[...]`: [9.81 sinθ, 0, -9.81 cosθ]).
#
# Below μ_h the rate law has a steady state: with τ/p = tanθ through the depth the bulk shear
# rate is uniform, ‖D‖ = D* (tanθ − μ_l)/(μ_h − tanθ) = 12.0 1/s at 21° (β off; β raises μ and
# lowers it). `grainflow validate sph` runs the angles 15° to 33° with and without β and fits
# eqs. (5.30) and (5.31).
name: sph_inclined_plane
schedule:
  end_time: 1.2          # s: settle 0.2 s, flow 1 s
output:
  interval: 0.05         # s
  fields: [slope.particles, slope.velocity, slope.strain_rate_norm, slope.pressure, slope.bulk_velocity, slope.kinetic_energy]
actors:
  - name: slope
    kind: sph_granular
    params:
      dx: 0.01                         # m
      box_hi: [0.1, 0.08, 0.3]         # m
      block_hi: [0.1, 0.08, 0.15]      # m
      periodic: [true, true, false]
      walls: [z_lo]
      boundary_layers: 5
      rho0: 1550                       # kg/m^3
      kappa: 1.0e5                     # Pa
      mu_l: 0.268
      mu_h: 0.577
      d_star: 20                       # 1/s
      dilation: false
      tilt: { time: 0.2, gravity: [3.5156, 0.0, -9.1584] }   # s, m/s^2: θ = 21°
# No `checks:` block: the embedded-scene test runs every scene with checks to its end, and
# this one takes minutes; its checks are in `grainflow validate sph`.
