# Steady gas flow through a fixed packed bed (Darcy). A gas (rho = 1 kg/m^3, c = 50 m/s) is pushed
# down at 0.01 m/s by an inlet covering the whole top (its buffer at the pressure of the gas
# next to it: a fan feeding a duct) into a bed of fixed grains (bulk density 1600 kg/m^3, grain
# density 2500: porosity 0.36, k = 2e-10 m^2) 5 cm thick, with 2 cm of free gas above and below
# it, over a pressure outlet. (A bed standing on the outlet does not work: the outlet's
# full-density particles raise the pores' summation density and block the outflow.) In steady
# state the pressure gradient inside the bed is -dp/dz = mu_g q / k with the superficial
# velocity q = (rho_j v_in) / rho_gas: 500 Pa/m here. `grainflow validate gas` fits the probe
# pressures inside the bed every window and compares their mean over 0.1-0.2 s (tol 2 %).
# Measured (session 4, moving outlet buffer): 420 Pa/m, 16 % low. The outlet holds its pressure
# (free gas below the bed within 0.9 Pa of ambient); the in-bed probe mass flux (0.82 of the
# inlet's) gives the slope to +2.7 %, but the probe fluxes below and above the bed disagree with
# it (0.85, ~2.7), so where the inlet flux goes is not settled. Probes 4 and 5 (free gas below
# and above the bed) report the mass flux there. An open issue (see tests/gas_validation.rs).
# Lead's diagnostic (idle machine, mean slope over 0.1-0.2 s, every 10th frame): the ratio to
# Darcy is a constant factor, not a transient — k = 1e-10: 841 vs 1000 Pa/m (0.84), k = 2e-10:
# 430 vs 500 (0.86); at k = 4e-10 the scene breaks down (8 Pa/m). The pressure is steady from
# about 0.05 s (pressure diffusion time L^2 eps mu/(k p) = 0.02 s).
# The factor depends on the inlet: with nozzle.buffer_pressure = prescribed it is 0.72 (361 Pa/m;
# probe fluxes 0.75 / 0.80 / 0.61 of the inlet's below / in / above the bed). At 0.01 m/s the inlet
# buffer moves 2 mm (0.4 dx) in 0.2 s, so no particle crosses the exit plane (mass_in stays 0) and
# the flux the inlet delivers is set by how the buffer pushes the fluid, not by rho_j v_in: the
# next step is an inlet whose delivered flux is controlled (or a faster inlet with a lower k).
# Session 5 (from the particles of the run; `grainflow validate gas` logs these numbers): the
# mass budget closes to round-off; the bed's own superficial flux (momentum density of the gas
# between the outer probes, mean over 0.1-0.2 s) is 0.83 of the inlet's, and the slope is 1.015
# of mu q_bed / k with it (Darcy's law holds locally; the drag alone is right to 0.8 % in
# gas_darcy_periodic). The bed does not get the inlet flux because the flow is not steady:
# particles keep their masses (0.36 m0 in the bed, m0 outside, one lattice), so the pore
# velocity q/eps cannot keep the particle number flux continuous across the bed's surfaces; the
# free gas piles up on the bed (top 5 mm: superficial density 0.41 -> 0.58 from 0.1 to 0.2 s)
# and the band flux swings between 0.2 and 2.4 of the inlet's. The probe fluxes disagree because
# the free gas's layers oscillate at 3-11 x the mean flow, which 1 ms frames do not average.
# Session 6: the pores' gas is carried by equal-mass particles, 1/eps sparser
# (porous_fill: sparse; h = 1.7 dx so that the bed's 7 mm spacing has neighbours enough), the
# gas applies the pore pressure itself (pore_pressure: true: it keeps eps of its own SPH
# pressure force and hands the rest to the grains in the drag impulse; the coupler's is off),
# and the coupling kernel is 1 cm. Measured (loaded machine): 498.9 Pa/m over 0.1-0.2 s
# (+0.14 %), but 481.9 over 0.1-0.3 s (-3.3 %): the slope falls to about 470 after 0.17 s;
# the bed's own flux is 0.90-0.94 of the inlet's. With sparse particles and the coupler's
# pore pressure it was 482 (0.1-0.2 s; the local slope 1.12-1.24 x mu q_bed/k, depending on
# the coupling kernel). At 0.01 m/s the inlet moves 0.4 dx in 0.2 s and the bed's gas under one
# spacing: a sub-spacing creep whose 25 Pa drop the acoustic noise and the lattice's
# rearrangement at the bed's faces disturb. So the inlet now pushes at 0.04 m/s (Darcy 1971
# Pa/m, a 100 Pa drop, 4 % of the ambient; two inlet layers join the fluid by 0.3 s): measured
# 1973.3 Pa/m over 0.1-0.3 s, +0.13 %, PASS. The check averages 0.1-0.3 s
# (tests/gas_validation.rs); the lines above about 0.01 m/s describe the older runs.
# Session 7 (tests/gas_validation.rs `darcy_momentum_budget`, `gas_profiles`, 0.1-0.3 s): the
# exact mass flux, counted from particles crossing a plane between frames (by id), is 0.93,
# 0.83, 1.18, 1.08, 1.09 of rho_j v_in at z = 1, 2, 4.5, 7, 8 cm: the free gas carries the
# inlet's flux (the probes' Shepard fluxes, 1.9 and 2.4, were wrong). The grains' total force is
# 69.5 Pa against mu q H/k = 98.5 Pa: the 1 cm coupling kernel spreads the porosity over +-2 cm
# of each face, and only 31-61 mm of the bed has eps < 0.39 (Darcy 1920 Pa/m per bin there; the
# dusty law outside): an effective Darcy thickness of 3.5 cm. The free-gas probes at 1 and 8 cm
# read 55.9 Pa (0.80 of that force). The check's in-bed slope is not affected.
# Session 7b (options of the gas actor, default off, not used here): `density: continuity`
# gives the same gap (probes 51.7 Pa against a bed force of 67.8 over 0.1-0.19 s, 0.76) and
# the bed force falls to ~27 Pa once inlet layers join after 0.19 s; `pressure_offset: none`
# (full pressure in the pair force) wrecks the flow (bed force -28 to +14 Pa by 0.1 s).
# Session 29: the pass is at these 1 ms coupling windows; at 0.5 / 0.25 ms (`--set
# schedule.max_window=5e-4`) the slope is 2080 / 2159 Pa/m (+5.5 / +9.6 %), the bed carrying
# 0.934 / 0.985 of the inlet's flux: not converged in the window (README, gas 2).
name: gas_darcy
schedule:
  end_time: 0.2          # s
  max_window: 1.0e-3     # s
  window: fixed
output:
  interval: 1.0e-3       # s
  fields: [gas.probe_pressure, gas.probe_mass_flux, gas.mass_in, gas.mass_out, gas.particles, gas.mass, drag.min_porosity]
actors:
  - name: gas
    kind: sph_gas
    params:
      dx: 0.005
      box_hi: [0.045, 0.045, 0.09]
      periodic: [true, true, false]
      walls: []
      outflow: [z_lo]
      molar_mass: 1.0
      temperature: 300.0
      pressure: 2494.3387854
      porous: [{ lo: [0, 0, 0.02], hi: [0.045, 0.045, 0.07], porosity: 0.36 }]
      porous_fill: sparse
      smoothing_length_factor: 1.7
      pore_pressure: true
      nozzle: { width: 0.045, depth: 0.045, velocity: 0.04, density: 1.0, buffer_pressure: extrapolated }
      probes: [[0.0225, 0.0225, 0.035], [0.0225, 0.0225, 0.045], [0.0225, 0.0225, 0.055], [0.0225, 0.0225, 0.01], [0.0225, 0.0225, 0.08]]
    inputs: { drag_coefficient: drag.drag_coefficient, partner_velocity: drag.partner_velocity, partner_density: drag.partner_density, porosity: drag.porosity, force: drag.gas_force }
  - name: grains
    kind: grain_lattice
    params: { dx: 0.005, lo: [0, 0, 0.02], hi: [0.045, 0.045, 0.07], bulk_density: 1600.0, motion: fixed, box_hi: [0.045, 0.045, 0.09], periodic: [true, true, false] }
    inputs: { force: drag.grain_force }
couplers:
  - name: drag
    kind: drag
    params: { grain_density: 2500.0, permeability: 2.0e-10, gas_viscosity: 1.0e-5, smoothing_length: 0.01, pore_pressure: false, box_hi: [0.045, 0.045, 0.09], periodic: [true, true, false] }
    inputs: { gas_particles: gas.particles, gas_density: gas.density, gas_pressure: gas.pressure, gas_mass: gas.mass, gas_drag_impulse: gas.drag_impulse, grains: grains.particles, grain_mass: grains.mass }
