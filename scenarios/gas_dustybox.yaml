# DUSTYBOX (Laibe & Price 2012): a uniform periodic gas moving at 1 m/s through uniform grains at
# rest, coupled by a constant drag coefficient K. The slip decays as exp(-t/t_s),
# t_s = rho_g rho_s / (K (rho_g + rho_s)), and the centre of mass keeps its velocity. Here
# rho_g = rho_s = 1 kg/m^3 and K = 2e5 kg/(m^3 s): t_s = 2.5e-6 s, 100x below the window of
# 2.5e-4 s (the gas takes 4 sub-steps per window). `grainflow validate gas` also runs it with
# K = 200 (t_s 10x above the window) and compares the output with the closed form.
name: gas_dustybox
schedule:
  end_time: 2.5e-3       # s
  max_window: 2.5e-4     # s
  window: fixed
output:
  interval: 2.5e-4       # s
  fields: [gas.momentum, grains.momentum, drag.inflight_momentum, gas.total_mass, grains.total_mass]
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.01
      box_hi: [0.09, 0.09, 0.09]
      periodic: [true, true, true]
      molar_mass: 1.0          # kg/mol: c = 50 m/s
      temperature: 300.0       # K
      pressure: 2494.3387854   # Pa: rho = 1 kg/m^3
      velocity: [1.0, 0.0, 0.0]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: grains
    kind: grain_lattice
    params: { dx: 0.01, lo: [0, 0, 0], hi: [0.09, 0.09, 0.09], bulk_density: 1.0, box_hi: [0.09, 0.09, 0.09], periodic: [true, true, true] }
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 1000.0, constant_coefficient: 2.0e5, box_hi: [0.09, 0.09, 0.09], periodic: [true, true, true] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: grains.particles, grain_mass: grains.mass }
