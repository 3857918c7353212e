# Rocket plume on Martian sand (thesis ch. 6.2.2, Fig. 6.2), coarse: the default main job
# (`make run`, `grainflow run`). A CO2 jet at 100 m/s (5 cm wide slot across the periodic y, exit
# 0.1 m above the bed) impinges on a sand layer 0.25 m thick on an impermeable substrate; domain
# 0.5 m in x by 0.1 m in y, periodic in both; 75 ms. Sand: SPH granular, rho0 = 1600 kg/m^3
# (ch. 5 conventions), constant mu = 0.8, gravity 3.711 m/s^2. Gas: ideal CO2, isothermal at
# 210 K, ambient 600 Pa (rho = 0.0151 kg/m^3), mu_g = 10 uPa s, filling the pores of the bed at
# porosity 0.36 (grain density 2500 kg/m^3), leaving through the top. Drag: Darcy with
# k = 2e-10 m^2 below porosity 0.38, dusty gas (200 um grains, Schiller-Naumann) above, blended
# over 0.37-0.39.
#
# Decisions for the coarse variant (the default resolution is rocket_plume.yaml):
# - Spacing: gas 1/60 m, sand 1/80 m. The neighbour search needs only the search radius below
#   half a period (numerics::neighbors); the gas radius 2.99 dx = 0.0498 m is just below
#   0.05 m, so 1/60 m is the coarsest gas spacing the periodic y = 0.1 m allows. The sand
#   is at 1/80 m (its own search radius 2.65 dx also only needs to stay below half a period);
#   the drag coupler interpolates each phase with its own spacing.
# - strain_rate_floor = 10 1/s (default 1): below D_min the sand's rate is regularised, and its
#   viscous step (rho h^2 D_min / (8 mu p)) is 3.7e-5 s at D_min = 1 — ten times below its sound
#   step (3.9e-4 s). A 75 ms erosion event does not care about creep slower than D_min:
#   at 10 1/s the viscous and sound steps are equal and the sand takes ~200 steps instead of
#   ~2000. Flow faster than 10 1/s (the crater) is untouched.
# - Window: fixed 2e-4 s. Each coupling window the sand takes about one step and the gas about
#   20 sub-steps (drag integrated inside them against the grains frozen over the window, the
#   reaction handed back as an impulse: momentum is exchanged exactly whatever the window).
#   A jet particle moves 2 cm (1.2 gas dx) in a window.
#
# - Jet: 100 m/s (the thesis) at 10x the ambient density, 0.151 kg/m^3 (6 kPa at the exit, an
#   under-expanded nozzle). The thesis gives only the speed. A jet at the ambient density has a
#   stagnation pressure of 1/2 rho v^2 = 75 Pa, which the bed's weight balances 1.3 cm down
#   (rho g z with 1600 kg/m^3 and 3.711 m/s^2: about one sand particle): measured, no crater
#   forms in 75 ms (depth stays at the 0.2 mm fill offset, eroded mass 0). At 10x the bulb under
#   the impingement zone reaches 2.4-3.1 kPa and a crater opens from ~20 ms, as in Fig. 6.2.
#
# Outputs every 5 ms: crater depth and width, eroded mass, gas pressure under the impingement
# zone (probe 1 cm below the initial surface on the jet axis) and at mid-depth, gas mass in/out/
# held, the conservation residuals, both particle sets; PNG side views of sand and gas at
# 0, 25, 50 and 75 ms (output.pictures, written next to the output file by `grainflow run`).
#
# Measured (2 shared cores, load ~4-8, 2026-12-13): 75 ms in 199 s wall; 375 windows, ~13 gas
# and ~1.5 sand sub-steps per window. Jet at 10x ambient density: probe 1 cm under the
# impingement point 2.4-3.1 kPa from 5 ms on, mid-depth probe 600 -> 1382 Pa by 75 ms (the bulb
# diffusing down); crater depth 12.7 mm at 20 ms, 25 mm at 40 ms, 36 mm and 15 cm wide at
# 75 ms; eroded mass (grains above the surface + cutoff) 0.12 kg by 75 ms.
name: rocket_plume_coarse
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
      dx: 0.016666666666666666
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
      dx: 0.0125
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
    params: { surface: 0.25, x_lo: 0.0, x_hi: 0.5, y_len: 0.1, bins: 40, fill_density: 1600.0 }
    inputs: { grains: sand.particles, grain_mass: sand.mass, gas_total_mass: gas.total_mass, gas_mass_in: gas.mass_in, gas_mass_out: gas.mass_out }
checks:
  # Sand particles are never created or removed in this scene (closed substrate, the box
  # reaches 0.1 m above the bed): the grain mass stays the initial mass to round-off.
  - name: sand_mass_conserved
    field: crater.sand_mass_change
    reference: 1.0e-12
    tol: 0.0
    error: at_most
  # Gas held = initial + injected - removed, relative to all the mass the running sums handled
  # (initial + in + out), to round-off (measured 1.3e-12 of the initial mass alone at 75 ms).
  - name: gas_mass_balance
    field: crater.gas_mass_residual
    reference: 1.0e-12
    tol: 0.0
    error: at_most
  # The jet's stagnation bulb (Fig. 6.2): the pore pressure 1 cm under the impingement point
  # stays above the ambient 600 Pa (the gas-filled bed holds exactly ambient at t = 0).
  # Measured 2.4-3.1 kPa from 5 ms to 75 ms. A weak check (no closed form for the under-
  # expanded jet's bulb); the mid-depth probe's rise cannot be checked in the 5 ms prefix the
  # scene test uses.
  - name: impingement_pressure_above_ambient
    field: gas.probe_pressure[0]
    reference: 600.0
    tol: 0.0
    error: at_least
