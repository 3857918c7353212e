# A gas-filled bed at rest under ambient pressure (the bed / free-gas interface of the plume
# scene, ch. 6.2.2): Mars CO2 at 600 Pa and 210 K fills a box periodic in x and y over an
# impermeable substrate (wall at z = 0) and below a pressure outlet at the top; a fixed bed of
# grains (bulk density 1600 kg/m^3, grain density 2500: porosity 0.36) fills the lower half,
# its pores filled with gas at the ambient intrinsic density. Nothing drives a flow, so the gas
# must hold the ambient pressure everywhere, across the bed surface included (hydrostatics is
# off: no gravity). `grainflow validate gas` reads the probe pressures (inside the bed, at its
# surface, above it) at every window and checks the largest deviation from 600 Pa.
name: gas_bed_rest
schedule:
  end_time: 0.02         # s
  max_window: 1.0e-3     # s
  window: fixed
output:
  interval: 1.0e-3       # s
  fields: [gas.probe_pressure, gas.kinetic_energy, drag.min_porosity]
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.005
      box_hi: [0.045, 0.045, 0.08]
      periodic: [true, true, false]
      walls: [z_lo]
      outflow: [z_hi]
      porous: [{ lo: [0, 0, 0], hi: [0.045, 0.045, 0.04], porosity: 0.36 }]
      probes: [[0.0225, 0.0225, 0.0125], [0.0225, 0.0225, 0.0325], [0.0225, 0.0225, 0.0375], [0.0225, 0.0225, 0.04], [0.0225, 0.0225, 0.0425], [0.0225, 0.0225, 0.0475], [0.0225, 0.0225, 0.06]]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: grains
    kind: grain_lattice
    params: { dx: 0.005, lo: [0, 0, 0], hi: [0.045, 0.045, 0.04], bulk_density: 1600.0, motion: fixed, box_hi: [0.045, 0.045, 0.08], periodic: [true, true, false] }
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 2500.0, permeability: 2.0e-10, gas_viscosity: 1.0e-5, box_hi: [0.045, 0.045, 0.08], periodic: [true, true, false] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: grains.particles, grain_mass: grains.mass }
