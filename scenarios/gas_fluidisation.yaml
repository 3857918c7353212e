# Fluidisation of a loose bed, mirrored: gravity (1 m/s^2) points up (+z), so the bed (a rigid
# block of grains, bulk density 1600 kg/m^3, porosity 0.36, 5 cm thick, at 4-9 cm) rests against
# a floor above it, and the gas is pushed down through it by an inlet over the whole top of a
# 14 cm column (rho_j = 1 kg/m^3, buffer at the pressure of the gas next to it, ramped from 0 to
# 0.08 m/s over 0.1 s, 2.5 x the Darcy threshold flux q* = k dp*/(mu H) = 0.032 m/s) to a
# pressure outlet at the bottom. The bed leaves its floor when the pressure drop across it
# reaches its weight per area (1 - eps)(rho_grain - rho_g) g H = 80.2 Pa (from the grains' mass);
# `grainflow validate gas` reads the drop at lift-off (gas::fluidisation in src/suites.rs).
#
# Session 31, the design (decisions; docs/VALIDATION_LOG.md, gas 3):
# - The probes sit more than a kernel (2h = 17 mm) from every face: 3 cm above the bed and 2 cm
#   below the inlet (z = 12 cm), 2 cm below the bed and 2 cm above the outlet (z = 2 cm). The
#   10 cm column of sessions 4-30 put its upper probe 7.5 mm above the bed and 2.5 mm below the
#   inlet; there the probes' drop is 0.86-0.90 of the grains' force in every 50 ms block, with or
#   without damping, at 0.5 ms windows. In the 14 cm and 18 cm columns it is 0.99-1.05.
# - The gas carries the Monaghan artificial viscosity, alpha = 1, beta = 0 (the actor's stated
#   option). Without it the taller column's free gas rings (a 2-3 ms acoustic mode excited by the
#   inlet's injection, the grains' force swinging +-25 % frame to frame), and the rigid bed lifts
#   on a peak of that swing: at 0.5 ms windows and a 0.3 s ramp it lifted at 0.74 of its weight
#   (mean force) and fell back 12 times. The viscosity does not move the means (the drop over the
#   force 0.988-1.026 without it, 1.001-1.027 with it, 50 ms blocks), only the ringing; its shear
#   stress in the plug flow is below 0.5 % of the drop (an estimate).
# - Windows of 0.5 ms, converged: 0.25 ms reads the drop the same to 0.4 % and the force to 1.5 %,
#   1 ms gives 1.017 / 0.985 (without the viscosity the 1 ms window lag of session 9 put the drop
#   6-8 % above the force).
# Measured (session 31, one thread, two jobs on two cores): drop at lift-off 80.7 Pa (1.007),
# the grains' force there 79.1 Pa (0.987), lift-off 0.0975 s, 53 frames lifted, none back down.
#
# History (the 10 cm column, the upper probe at 9.75 cm, the lower at 2.5 cm, 1 ms windows, no
# artificial viscosity):
# Session 4: a 4 cm bed, the inlet at 0.04 m/s (1.25 x q*). (Since session 10 `grainflow
# validate gas` reads the drop at lift-off, see the last paragraph; before, it averaged the drop between the probes
# above and below the bed over the frames after the bed had left its floor for good, lift above
# 0.02 dx, and compared that with the weight, tol 5 %.) Measured (session 4, moving
# outlet buffer): plateau 44.7 Pa (-30 %), largest drop while resting 52.4 Pa, lift-off at
# 0.077 s; as in gas_darcy the bed sees less than the inlet flux would give. An open issue.
# Session 6: the bed is 5 cm (4 to 9 cm; weight 80.2 Pa), so that the sparse pores' gas
# (porous_fill: sparse, equal-mass particles, 8 layers of 6.17 mm) fills it at the exact number
# density (a 4 cm bed holds 6.48 layers: rounding left gaps at its faces, and the free gas under
# it read -25 Pa for 50 ms); the gas applies the pore pressure (pore_pressure: true); the lower
# probe is at 2.5 cm. Measured (loaded machine): the drop reaches 71.3 Pa at about 0.06 s, falls
# to 38 Pa when the first inlet layer joins the fluid (0.0625 s), and climbs back to 62.1 Pa by 0.15 s; the
# bed never lifts (weight 80.2 Pa; the inlet's 0.04 m/s would give 100 Pa by Darcy). So the inlet
# now pushes at 0.08 m/s (2.5 x the threshold q* = 0.032 m/s): the bed lifts at 0.037 s and the
# drop's plateau is 64.0 Pa against 80.2 (-20 %), largest resting drop 64.8 Pa: the bed lifts at
# 80 % of its weight as the free-gas probes read it. An open issue.
# Session 7 (tests/gas_validation.rs `fluidisation_momentum_budget`, `gas_profiles`): the gas
# between the probe planes balances its momentum to 0.3 Pa: over 0.04-0.15 s the grains get
# 82.3 Pa (the force-based lift holds the bed at its weight), d(momentum)/dt 0.015 Pa, the
# momentum carried in by crossing particles 0.27 Pa, the gas's weight 0.04 Pa; the probes read
# 63.2 Pa (0.77). The inlet's layers (b) do not make the mean gap; the particles' pressure at the
# probes is not the pressure the pairs transmit: the time-averaged free gas shows steady
# +-10-25 Pa structures (0.5-1 % of 2494 Pa) that no force balances, and reads 20 Pa below the
# bed's top gas. With the bed at 6-11 cm in a 16 cm column and the probes 2.5-3 cm from it and
# from the boundaries the probes read +16 % instead (106.7 Pa against 92.1). Kernel-corrected
# pressure gradients and the (p_a + p_b)/(rho_a rho_b) pair form did not close it (see README).
# In gas_darcy at c = 100 m/s (4 x the ambient pressure) the bed force is the same (71.3 Pa) and
# the probes' drop falls to 0.64 of it (0.80 at c = 50 m/s): the error follows the absolute pressure.
# Session 7b: `density: continuity` (gas actor option, default off, not used here): probes 83.9 Pa
# against a bed force of 116.5 over 0.04-0.09 s (0.72; the force overshoots the weight), then
# the force falls to ~40 Pa once inlet layers join after 0.09 s;
# `pressure_offset: none` wrecks the Darcy scene's flow (see gas_darcy.yaml); the scheme keeps
# the summation density and p - p_amb in the pair force.
# Session 8: without the bed (porous: [], grains 1 kg/m^3) the column holds 2494.5 +- 0.5 Pa in every
# 2.5 mm bin over 0.04-0.12 s: the free gas's structures come from the bed's lattice (7.5 x 7.5 x
# 6.17 mm sites, h/s = 1.13) and its faces. Coupler h = gas h (8.5 mm): 0.70-0.72; a 250 Pa background
# in the pair force: unsteady; particle shifting (experiment, not kept): at most 0.80-0.88; h = 2.0 dx:
# 0.79-0.84 (README, gas 3).
# Session 8b: the gap is the symmetric pressure force inside the bed: with the gas option
# pressure_gradient: corrected only where eps < 0.99 the probes' mean drop equals the bed force (0.99);
# only in the free gas, 0.75-0.78. With corrected + shifting: 0.05 (steady) the probes follow the force
# but the plateau is 95.5 Pa (+19 %) and gas_darcy fails (-11 %), so the scene keeps the defaults.
# Session 9 (new diagnostics: gas ports plane_stress, pressure_force, pressure_impulse; the budget's
# dp_pairs, dp_particles, dp_impulse): most of the gap was the coupling's time discretisation. The
# porosity is frozen at each window start while the gas moves through the bed's faces, so each
# window starts with an equation-of-state pressure jump; the grains receive the window-mean pair
# force (dp_impulse = f_bed to 1-2 Pa), 17-20 % above its value at the window ends that the probes
# and dp_pairs sample. With 0.2 ms windows the gap closes (dp_pairs = f_bed within 0.5 Pa), the
# probes read 0.90-0.94 of the bed force, and the check's plateau is 89.1 Pa (+11 %; the inlet's
# 2.5x threshold flux keeps pushing the lifted bed); the gas option porosity_advection: true gives
# 89.5 Pa at 1 ms. gas_darcy then fails (-10 to -15 %), so this scene keeps its defaults (README, gas 3).
# Session 10: the inlet ramps (nozzle.ramp = 0.1 s: 0 to 0.08 m/s) and the check reads the drop
# at lift-off (a line through the 10 resting frames before it), not the mean after it. Why: a rigid
# bed relaxes to the drop of its weight only in rho_bulk k / mu_g = 32 ms, and a flux past the
# threshold keeps accelerating it (M a / A = 20-33 Pa measured over the lifted frames), so that
# mean (82-105 Pa) is not the weight. At lift-off the bed is not yet accelerating, and the
# grains' force there is the weight: 79.4-79.7 Pa against 80.2 in every scheme run. Measured
# (2 jobs on 2 cores, about 140 s each): default scheme, lift-off 0.0705 s, drop 67.4 Pa
# (0.841 of the weight; fits over 5 / 20 frames 0.847 / 0.829) - FAIL; the gas options
# pressure_gradient: corrected + shifting: 0.05, lift-off 0.0515 s, drop 80.8 Pa (1.007; 1.014 /
# 1.023) - passes, but gas_darcy fails with them (README, gas 3); porosity_advection: true,
# noisy (1.003, fits over 5 / 20 frames 1.101 / 0.844); 0.2 ms windows 0.707 (0.770 / 0.794):
# at lift-off the window lag is not the gap, the symmetric pressure force in the bed is.
# Session 30: at 0.5 ms windows the drop at lift-off is 0.91 of the grains' force at c = 35 and
# 50 m/s alike (T = 150 K with p = 1247 Pa, and this scene), 0.89 at 70 m/s; at 1 ms the window
# lag grows with c (0.92 / 0.85 / 0.83). The remaining ~9 % does not follow the ambient pressure
# (docs/VALIDATION_LOG.md, gas 3). The upper probe here is 7.5 mm above the bed and 2.5 mm below
# the inlet, inside a kernel (2h = 17 mm) of both: in a 14 cm column with the probes 3 cm above
# and 2 cm below the bed the drop at lift-off reads 0.993 of the weight at 0.5 ms (the grains'
# force there 0.940) and 1.058 at 1 ms; in an 18 cm column 0.928 at 1 ms, the bed bouncing at
# 0.5 ms: the reading moves with the geometry by about +-7 %. An open issue.
name: gas_fluidisation
schedule:
  end_time: 0.15         # s
  max_window: 5.0e-4     # s
  window: fixed
output:
  interval: 1.0e-3       # s
  fields: [gas.probe_pressure, grains.lift, grains.total_force, grains.total_mass]
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.005
      box_hi: [0.045, 0.045, 0.14]
      periodic: [true, true, false]
      walls: []
      outflow: [z_lo]
      molar_mass: 1.0
      temperature: 300.0
      pressure: 2494.3387854
      gravity: [0, 0, 1.0]
      porous: [{ lo: [0, 0, 0.04], hi: [0.045, 0.045, 0.09], porosity: 0.36 }]
      porous_fill: sparse
      smoothing_length_factor: 1.7
      pore_pressure: true
      artificial_viscosity: { alpha: 1.0, beta: 0.0 }
      nozzle: { width: 0.045, depth: 0.045, velocity: 0.08, ramp: 0.1, density: 1.0, buffer_pressure: extrapolated }
      probes: [[0.0225, 0.0225, 0.12], [0.0225, 0.0225, 0.02]]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: grains
    kind: grain_lattice
    params: { dx: 0.005, lo: [0, 0, 0.04], hi: [0.045, 0.045, 0.09], bulk_density: 1600.0, motion: rigid_on_floor, gravity: [0, 0, 1.0], box_hi: [0.045, 0.045, 0.14], periodic: [true, true, false] }
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 2500.0, permeability: 2.0e-10, gas_viscosity: 1.0e-5, smoothing_length: 0.01, pore_pressure: false, box_hi: [0.045, 0.045, 0.14], periodic: [true, true, false] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: grains.particles, grain_mass: grains.mass }
