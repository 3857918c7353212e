# Rocket plume on Martian sand (thesis ch. 6.2.2, Fig. 6.2), default resolution (the coarse
# variant, rocket_plume_coarse.yaml, is the default main job). A CO2 jet at 100 m/s (5 cm wide slot across the periodic y, exit
# 0.1 m above the bed) impinges on a sand layer 0.25 m thick on an impermeable substrate; domain
# 0.5 m in x by 0.1 m in y, periodic in both; 75 ms. Sand: SPH granular, rho0 = 1600 kg/m^3
# (ch. 5 conventions), constant mu = 0.8, gravity 3.711 m/s^2. Gas: ideal CO2, isothermal at
# 210 K, ambient 600 Pa (rho = 0.0151 kg/m^3), mu_g = 10 uPa s, filling the pores of the bed at
# porosity 0.36 (grain density 2500 kg/m^3), leaving through the top. Drag: Darcy with
# k = 2e-10 m^2 below porosity 0.38, dusty gas (200 um grains, Schiller-Naumann) above, blended
# over 0.37-0.39.
#
# Decisions (as in rocket_plume_coarse.yaml, which explains them):
# - Spacing: gas 1/100 m, sand 1/120 m (coarse: 1/60 and 1/80). Both lattices end at the bed
#   surface 0.25 m and the box top 0.35 m.
# - Jet: 100 m/s at 10x the ambient density (0.151 kg/m^3): an ambient-density jet's 75 Pa
#   stagnation pressure opens no crater in 75 ms (measured on the coarse scene).
# - strain_rate_floor = 10 1/s (default 1): at 1/120 m the sand's viscous step is 1.6e-5 s at
#   D_min = 1 and 1.6e-4 s at 10, against its sound step 2.6e-4 s; creep slower than 10 1/s does
#   not matter to a 75 ms erosion event.
# - Window: fixed 2e-4 s. Each coupling window the sand takes one or two steps and the gas about
#   20-35 sub-steps (drag integrated inside them against the grains frozen over the window, the
#   reaction handed back as an impulse: momentum is exchanged exactly whatever the window).
#   A jet particle moves 2 cm (2 gas dx) in a window.
#
# Cost, measured (2 cores, idle, 2026-12-22, session 11, `grainflow run rocket_plume`): 75 ms in
# 1664 s wall (27 min 45 s; 3105 s CPU), within the 30-minute budget; 42.6 gas and 3.7 sand
# sub-steps per window, gas 94 % of the wall time, drag coupler 5.3 %. This machine is slower
# than session 3's (788 s there): session 10's code took 112.9 s for the first 4 ms here, the
# session-3 binary 113.7 s beside it; session 11's neighbour search made the gas 1.2x faster.
# Results (jet at 10x ambient density; unchanged by the neighbour search, bit-identical):
# pressure 1 cm under the impingement point 2.1-2.8 kPa from 5 ms, mid-depth probe 600 -> 1010 Pa
# by 75 ms; crater 3.7 mm deep at 15 ms, 14 mm at 30 ms, 19.6 mm at 55 ms, 23.8 mm deep and
# 10.8 cm wide at 75 ms; eroded mass 0.29 kg by 75 ms. (Session 3's code gave 30.7 mm and
# 0.22 kg.) Against the coarse scene (session 10: 34.5 mm, 15 cm, 0.11 kg at 75 ms) the coarse
# run is a picture, not a measurement.
# Outputs every 5 ms: crater depth and width, eroded mass, gas pressure under the impingement
# zone (probe 1 cm below the initial surface on the jet axis) and at mid-depth, gas mass in/out/
# held, the conservation residuals, both particle sets; PNG side views of sand and gas at
# 0, 25, 50 and 75 ms (output.pictures, written next to the output file by `grainflow run`).
name: rocket_plume
schedule:
  end_time: 0.075        # s
  window: fixed
  max_window: 2.0e-4     # s
output:
  interval: 5.0e-3       # s
  fields: [crater.crater_depth, crater.crater_width, crater.eroded_mass, crater.fill_profile, crater.sand_mass_change, crater.gas_mass_residual, gas.probe_pressure, gas.mass_in, gas.mass_out, gas.total_mass, drag.min_porosity, sand.particles, gas.particles, gas.pressure]
  pictures: { painter: plume, times: [0.0, 0.025, 0.05, 0.075] }
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.01
      box_hi: [0.5, 0.1, 0.35]
      periodic: [true, true, false]
      walls: [z_lo]
      outflow: [z_hi]
      pressure: 600.0          # Pa
      temperature: 210.0       # K
      molar_mass: 0.04401      # kg/mol (CO2)
      viscosity: 1.0e-5        # Pa s
      porous: [{ lo: [0, 0, 0], hi: [0.5, 0.1, 0.25], porosity: 0.36 }]
      nozzle: { width: 0.05, velocity: 100.0, density: 0.151 }   # 10x ambient: see the jet decision above
      probes: [[0.25, 0.05, 0.24], [0.25, 0.05, 0.13]]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: sand
    kind: sph_granular
    params:
      dx: 0.008333333333333333
      box_hi: [0.5, 0.1, 0.35]
      block_hi: [0.5, 0.1, 0.25]
      periodic: [true, true, false]
      rho0: 1600.0
      mu_l: 0.8
      dilation: false
      gravity: [0, 0, -3.711]
      strain_rate_floor: 10.0  # 1/s, see the decisions above
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 2500.0, permeability: 2.0e-10, gas_viscosity: 1.0e-5, grain_diameter: 2.0e-4, switch_porosity: 0.38, box_hi: [0.5, 0.1, 0.35], periodic: [true, true, false] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: sand.particles, grain_mass: sand.mass }
  - name: crater
    kind: crater
    params: { surface: 0.25, x_lo: 0.0, x_hi: 0.5, y_len: 0.1, bins: 60, fill_density: 1600.0 }
    inputs: { grains: sand.particles, grain_mass: sand.mass, gas_total_mass: gas.total_mass, gas_mass_in: gas.mass_in, gas_mass_out: gas.mass_out }
