# Closed periodic box: gas moving at [1, 0.5, -0.3] m/s over free grains filling the lower 4/9
# of the box (bulk density 1600 kg/m^3, grain density 2500: porosity 0.36, Darcy drag). The gas
# starts at the ambient superficial density everywhere, so it is compressed 1/0.36 times in the
# pores: strong pressure gradients drive the pore-pressure force and the drag. Total momentum
# (gas + grains + drag impulse in flight) must be conserved to round-off at every exchange.
name: gas_momentum
schedule:
  end_time: 5.0e-3       # s
  max_window: 2.5e-4     # s
  window: fixed
output:
  interval: 2.5e-4       # s
  fields: [gas.momentum, grains.momentum, drag.inflight_momentum, gas.kinetic_energy]
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.01
      box_hi: [0.09, 0.09, 0.09]
      periodic: [true, true, true]
      molar_mass: 1.0
      temperature: 300.0
      pressure: 2494.3387854
      velocity: [1.0, 0.5, -0.3]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: grains
    kind: grain_lattice
    params: { dx: 0.01, lo: [0, 0, 0], hi: [0.09, 0.09, 0.04], bulk_density: 1600.0, box_hi: [0.09, 0.09, 0.09], periodic: [true, true, true] }
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 2500.0, box_hi: [0.09, 0.09, 0.09], periodic: [true, true, true] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: grains.particles, grain_mass: grains.mass }
