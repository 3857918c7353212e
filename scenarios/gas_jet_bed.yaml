# A small plume: a 100 m/s CO2 jet (Mars ambient, 600 Pa, 210 K) 4 cm wide hits a 6 cm bed of
# grains (rigid block on the substrate, bulk density 1600 kg/m^3, porosity 0.36, k = 2e-10 m^2,
# gravity 3.711 m/s^2). Used by `grainflow validate gas` for the stiff and extreme cases
# (k = 1e-12 m^2, jet 300 m/s, bare substrate, grains at the switch porosity) through --set
# overrides: each must run stably or stop with a diagnostic, never publish a NaN.
name: gas_jet_bed
schedule:
  end_time: 3.0e-3       # s
  max_window: 1.0e-4     # s
  window: fixed
output:
  interval: 5.0e-4       # s
  fields: [gas.probe_pressure, grains.lift, drag.min_porosity, drag.max_drag_coefficient]
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.005
      box_hi: [0.2, 0.045, 0.15]
      periodic: [true, true, false]
      walls: [z_lo]
      outflow: [z_hi]
      porous: [{ lo: [0, 0, 0], hi: [0.2, 0.045, 0.06], porosity: 0.36 }]
      nozzle: { width: 0.04, velocity: 100.0 }
      probes: [[0.1, 0.0225, 0.05], [0.1, 0.0225, 0.065]]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: grains
    kind: grain_lattice
    params: { dx: 0.005, lo: [0, 0, 0], hi: [0.2, 0.045, 0.06], bulk_density: 1600.0, motion: rigid_on_floor, gravity: [0, 0, -3.711], box_hi: [0.2, 0.045, 0.15], periodic: [true, true, false] }
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 2500.0, permeability: 2.0e-10, box_hi: [0.2, 0.045, 0.15], periodic: [true, true, false] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: grains.particles, grain_mass: grains.mass }
