# Slump through an orifice, the angle of repose (Hurley 2015 ch. 5.4.1, Fig. 5.2, Table 5.1):
# a granular slab 60 cm long and 50 cm high drains through a 5 cm orifice at the right end of
# the floor until it comes to rest (kinetic energy density below 1e-5 J/m^3); the repose angle
# is the least-squares slope of the surface over the middle 75 % between the left wall and the
# orifice. Table 5.1: ρ0 = 1550 kg/m^3, μ_l = μ_h = μ_b = tan φ (φ = 30° here; the thesis runs
# φ = 20° to 40°), c = 0, κ = 1e5 Pa, Δx = 1 cm. The thesis's slab is 6 cm deep, periodic;
# here 8 cm (a periodic axis spans at least 8 Δx).
#
# Slow: 26,000 particles for several seconds of flow. Model: the elastic sub-yield option with
# artificial viscosity α = 1 (solvers/sph/src/sub_yield.rs), so the pile can rest below its
# friction angle; `sub_yield: viscous, artificial_viscosity: 0` is the thesis's regularised law,
# whose slopes creep at D_min τ/(μp) instead of resting (`grainflow validate sph`,
# sph_sub_yield_creep_rate) and never meet the rest criterion. `grainflow validate sph` runs a
# smaller slab (30 × 20 cm) and judges rest on the pile only (left of the orifice, above the
# floor: solvers/sph/src/validation.rs, run_repose); this scene's stop_when sees every interior
# particle, the draining ones too. Measured there: the pile's free-surface layer (p = 0, so no
# friction under eq. 5.4) keeps sliding into the orifice, so neither criterion is met in 4 s.
# `boundary_pressure: extrapolated` (Adami 2012) is the option against the bottom layer's
# pressure drop (ch. 5.4.1); not measured in this scene, so the thesis's boundary is kept.
# `density: continuity` (Monaghan 1994, the thesis's ref. 124) keeps surface particles at their
# compressed density and passes check 1, but measured on the 30 × 20 cm slab (φ = 30°, β, with
# `boundary_pressure: extrapolated`, `kernel_gradient: lattice`) the pile still does not rest
# (0.114 J/m^3 at 4 s; a particle that dilated while flowing keeps ρ < ρ0, p = 0), so the
# thesis's Shepard density is kept here too.
name: sph_angle_of_repose
schedule:
  end_time: 10.0         # s
  stop_when: { field: pile.ke_density, at_most: 1.0e-5 }   # J/m^3, the rest criterion
output:
  interval: 0.1          # s
  fields: [pile.particles, pile.pressure, pile.velocity, pile.ke_density, pile.removed, pile.max_height]
actors:
  - name: pile
    kind: sph_granular
    params:
      dx: 0.01                         # m
      box_hi: [0.6, 0.08, 0.6]         # m
      block_hi: [0.6, 0.08, 0.5]       # m
      periodic: [false, true, false]
      rho0: 1550                       # kg/m^3
      kappa: 1.0e5                     # Pa
      mu_l: 0.5774                     # tan 30°
      basal_friction: 0.5774
      dilation: true
      sub_yield: elastic
      artificial_viscosity: 1.0
      orifice: { face: z_lo, lo: [0.55, 0.0, 0.0], hi: [0.6, 0.08, 0.0] }   # m
# No `checks:` block: the embedded-scene test runs every scene with checks to its end, and
# this one takes minutes; its checks are in `grainflow validate sph`.
