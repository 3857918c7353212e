# Darcy through a bed that fills the column from the inlet to the outlet (issue 6, session 5; a
# set-up for the next session, used by no check yet). gas_darcy's free gas above and below its
# bed makes the through-flow cross two porosity interfaces, which fixed-mass SPH particles cannot
# do steadily (see its header); here there is none: the inlet and outlet buffers hold the pores'
# gas (particles of 0.36 m0, see the gas actor's module doc), the nozzle pushes at the pore
# speed 0.0277778 m/s (superficial q = 0.01 m/s, mass flux 0.01 kg m^-2 s^-1), and the grains
# continue 2 cm past both faces so that the coupler's porosity is not truncated at them. The
# coupling kernel is h = 1 cm = 2 dx: at the default 1.3 dx the grains' kernel sum at a gas
# particle changes by 0.2 % as the gas lattice slides past the fixed grain lattice (eps
# 0.3600 -> 0.3587 at half a spacing), which raised the bed's pressure by up to 14 Pa (against a
# 25 Pa drop) and broke the flow up after 0.07 s; at 2 dx the change is 1e-4.
# Measured (session 5, loaded machine, `grainflow run scenarios/gas_darcy_bed.yaml`, probes at 1.5/2.5/3.5 cm):
# the gas's momentum density between 1 and 4 cm is 1.000-1.013 of the inlet's mass flux from
# 0.05 s to 0.12 s (the delivered flux is the bed's: no interface), but the slope is 521-553 Pa/m
# against mu q / k = 499 (+4 to +11 %, rising), and the flow breaks up after 0.13 s. Open: the
# +4 % (the coupler's 2 cm kernel reaches every probe from the grains past the faces, whose
# pore-pressure counterpart falls on the fluid next to the faces; the SPH gradient's lattice sum
# 0.996 is amplified 1/eps against the coupler's exact gradient: +1.1 %; the fixed bed's
# in-flight impulse: about +0.6 %) and the late break-up.
name: gas_darcy_bed
schedule:
  end_time: 0.15         # s
  max_window: 1.0e-3     # s
  window: fixed
output:
  interval: 1.0e-3       # s
  fields: [gas.probe_pressure, gas.mass_in, gas.mass_out, gas.particles, gas.mass]
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.005
      box_hi: [0.045, 0.045, 0.05]
      periodic: [true, true, false]
      walls: []
      outflow: [z_lo]
      molar_mass: 1.0
      temperature: 300.0
      pressure: 2494.3387854
      porous: [{ lo: [0, 0, 0], hi: [0.045, 0.045, 0.05], porosity: 0.36 }]
      nozzle: { width: 0.045, depth: 0.045, velocity: 0.0277777778, density: 1.0, buffer_pressure: extrapolated }
      probes: [[0.0225, 0.0225, 0.015], [0.0225, 0.0225, 0.025], [0.0225, 0.0225, 0.035]]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: grains
    kind: grain_lattice
    params: { dx: 0.005, lo: [0, 0, -0.02], hi: [0.045, 0.045, 0.07], bulk_density: 1600.0, motion: fixed, box_hi: [0.045, 0.045, 0.05], periodic: [true, true, false] }
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 2500.0, permeability: 2.0e-10, gas_viscosity: 1.0e-5, smoothing_length: 0.01, box_hi: [0.045, 0.045, 0.05], periodic: [true, true, false] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: grains.particles, grain_mass: grains.mass }
