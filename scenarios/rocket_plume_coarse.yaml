# Rocket plume on Martian sand (thesis ch. 6.2.2, Fig. 6.2), coarse: a CO2 jet at 100 m/s
# (5 cm wide slot across the periodic y, exit 0.1 m above the bed) impinges on a sand layer
# 0.256 m thick (23 particles) on an impermeable substrate; domain 0.5 m in x by 0.1 m in y,
# periodic in both; 75 ms. Sand: SPH granular, rho0 = 1600 kg/m^3 (ch. 5 conventions), constant
# mu = 0.8, gravity 3.711 m/s^2. Gas: ideal CO2, isothermal at 210 K, ambient 600 Pa
# (rho = 0.0151 kg/m^3), mu_g = 10 uPa s, filling the pores of the bed at porosity 0.36
# (grain density 2500 kg/m^3), leaving through the top. Drag: Darcy with k = 2e-10 m^2 below
# porosity 0.38, dusty gas (200 um grains, Schiller-Naumann) above, blended over 0.37-0.39.
# Spacing 1/90 m for both phases: the thinnest the periodic y = 0.1 m allows (the neighbour
# search needs three cells across a period). Outputs every 5 ms: crater depth and width, eroded
# mass, gas pressure under the impingement zone (probe 1 cm below the initial surface on the jet
# axis) and at mid-depth, and both particle sets (pictures: grainflow::suites::gas::plume_pictures).
#
# Cost, measured here (2 shared cores, loaded): 5 ms simulated in 663 s wall, 479 windows (the
# sand's stable step, about 1e-5 s, sets them), 1.8 gas sub-steps per window, 39 % of the wall
# time in the exchange (drag coupler). 75 ms therefore takes hours, not the 2 minutes the issue
# asks for; see the issue report. At 5 ms: gas 703 Pa under the impingement zone (686 Pa at
# t = 0, the bed-surface artefact of the porous fill), no crater yet (0.2 mm = fill offset).
name: rocket_plume_coarse
schedule:
  end_time: 0.075        # s
  max_window: 2.0e-4     # s
output:
  interval: 5.0e-3       # s
  fields: [crater.crater_depth, crater.crater_width, crater.eroded_mass, crater.fill_profile, gas.probe_pressure, gas.mass_in, gas.mass_out, drag.min_porosity, sand.particles, gas.particles, gas.pressure]
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.011111111111111112
      box_hi: [0.5, 0.1, 0.35555555555555557]
      periodic: [true, true, false]
      walls: [z_lo]
      outflow: [z_hi]
      pressure: 600.0          # Pa
      temperature: 210.0       # K
      molar_mass: 0.04401      # kg/mol (CO2)
      viscosity: 1.0e-5        # Pa s
      porous: [{ lo: [0, 0, 0], hi: [0.5, 0.1, 0.25555555555555554], porosity: 0.36 }]
      nozzle: { width: 0.05, velocity: 100.0 }
      probes: [[0.25, 0.05, 0.24555555555555555], [0.25, 0.05, 0.13]]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: sand
    kind: sph_granular
    params:
      dx: 0.011111111111111112
      box_hi: [0.5, 0.1, 0.35555555555555557]
      block_hi: [0.5, 0.1, 0.25555555555555554]
      periodic: [true, true, false]
      rho0: 1600.0
      mu_l: 0.8
      dilation: false
      gravity: [0, 0, -3.711]
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 2500.0, permeability: 2.0e-10, gas_viscosity: 1.0e-5, grain_diameter: 2.0e-4, switch_porosity: 0.38, box_hi: [0.5, 0.1, 0.35555555555555557], periodic: [true, true, false] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: sand.particles, grain_mass: sand.mass }
  - name: crater
    kind: crater
    params: { surface: 0.25555555555555554, x_lo: 0.0, x_hi: 0.5, y_len: 0.1, bins: 45, fill_density: 1600.0 }
    inputs: { grains: sand.particles, grain_mass: sand.mass }
