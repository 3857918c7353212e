# Darcy's law without an inlet (issue 6, the independent check of verification 2): gas in a
# column periodic in x, y and z, in the pores of a fixed bed of grains filling it (bulk density
# 1600 kg/m^3, grain density 2500: porosity 0.36, k = 2e-10 m^2, mu_g = 1e-5 Pa s), driven by a
# uniform body force per unit mass g_b = 500 m/s^2 on the gas (the gas actor's `gravity`; the
# grains are fixed, so they need none). Force balance per mixture volume (model A): the gas
# feels -eps grad p (zero on average: the column is periodic, the pressure uniform), the body
# force rho_sup g_b = eps rho_i g_b, and the drag K v with K = mu eps^2 / k, so the steady
# superficial velocity is q = eps v = k G / mu with the equivalent pressure gradient
# G = rho_i g_b (rho_i the intrinsic gas density p / c^2): 0.01 m/s here, as in gas_darcy.
# `grainflow validate gas` compares q = eps v (v = P_z / M, the mass-weighted mean gas velocity;
# eps the porosity the drag law used) with k rho_i g_b / mu at every frame from 5 ms (the drag
# stopping time is 5.6e-5 s) within 2 %. This checks the drag coupling alone (the actor, the
# coupler's porosity and K, the closed-form relaxation, the window lag); the pressure coupling
# needs a gradient, which a through-flow (gas_darcy) supplies.
name: gas_darcy_periodic
schedule:
  end_time: 0.02         # s
  max_window: 1.0e-3     # s
  window: fixed
output:
  interval: 1.0e-3       # s
  fields: [gas.momentum, gas.total_mass, gas.pressure, drag.porosity]
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.005
      box_hi: [0.045, 0.045, 0.045]
      periodic: [true, true, true]
      walls: []
      molar_mass: 1.0
      temperature: 300.0
      pressure: 2494.3387854
      gravity: [0.0, 0.0, -500.0]
      porous: [{ lo: [0, 0, 0], hi: [0.045, 0.045, 0.045], porosity: 0.36 }]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: grains
    kind: grain_lattice
    params: { dx: 0.005, lo: [0, 0, 0], hi: [0.045, 0.045, 0.045], bulk_density: 1600.0, motion: fixed, box_hi: [0.045, 0.045, 0.045], periodic: [true, true, true] }
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 2500.0, permeability: 2.0e-10, gas_viscosity: 1.0e-5, box_hi: [0.045, 0.045, 0.045], periodic: [true, true, true] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: grains.particles, grain_mass: grains.mass }
