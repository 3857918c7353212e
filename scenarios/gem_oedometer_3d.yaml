# Thesis ch. 6.2.1 (issue 5), validation 1 in 3D: the oedometer of Hurley's XRCT/XRD experiment,
# 77 nearly-spherical quartz grains in a 1.5 mm diameter by 1.5 mm high cell loaded to 70 N (the
# top of the load curve, Fig. 6.1a), made synthetic by 3D DEM and inferred by static GEM with
# friction cones (eq. 3.19).
#
# Choices. Radii uniform in [0.150, 0.179] mm: the thesis gives no size distribution, only the
# count and the cell, so the mean radius (0.164 mm) is the one that fills the 1.5 mm cell with 77
# spheres at a random frictional packing (measured height at 70 N: 1.546 mm, solid fraction
# 0.528) and the ±9 % spread stands for "nearly spherical" grains of similar size. Quartz:
# E = 95 GPa, ν = 0.08, ρ = 2650 kg/m³, Hertz (ch. 4.3.1), μ_p = 0.5; walls frictionless (the DEM
# wall default, hence GEM `mu_wall: 0`); no gravity (the grains weigh 4e-5 N, 6e-7 of the load).
# Load: the servo's area is the cylinder's section π (0.75 mm)² = 1.767 mm², so `stress` is
# 70 N / 1.767 mm² = 39.6 MPa. γ_n = 2.7e11 /(m s) (damping ratio ≈ 0.3
# at 2 % overlap) and global damping 2e4 /s bring the column to rest (KE 4.9e-29 J at 9 ms;
# without γ_n it does not settle: the reaction ends at 70.94 N, 1.3 % off, and the spheres keep
# ~1e-5 J of kinetic energy; global damping acts on translation only).
# GEM infers once, from the 9 ms frame.
#
# Measured (`cargo run --release -- run scenarios/gem_oedometer_3d.yaml`, 2-core shared machine):
# eq. 2.15 error 2.9e-10 (seeds 1..5: 1.4e-10..2.6e-10, default solver settings), top-wall reaction 70.00006 N (relative 8.3e-7),
# (contact counts from the first set-up, same 70 N:) 229 contacts (162 particle-particle, 43 cylinder, 11 bottom, 13 top; 2 rattlers), Z = 4.21,
# strong network (|F| > <|F|>) 40.2 % of contacts (thesis: 40 %), 4.8 s wall for the whole run
# (DEM 99 %; GEM's solve a few ms).
#
# GEM's default settings: the equality-constrained KKT solution (exact here) misses the friction
# cones of the contacts that slid during loading (|f_t| = μ f_n in the DEM) by round-off, 2.8e-9 N
# of max|f|; the direct solution is accepted within `solver.direct_margin` (default 1e-8 max|f|,
# the feasibility criterion of issue 5). With the former bound 1e-10 (the interior-point
# tolerance) three of six seeds fell back to the interior-point method, which in 3D stops about
# sqrt(tol) short of active cones: eq. 2.15 error 8.7e-6.
name: gem_oedometer_3d
seed: 2015
schedule:
  end_time: 0.01         # s: at rest from ~5 ms
  max_window: 1.0e-3     # s: the DEM sub-cycles inside (dt ≈ 1.5e-8 s)
  window: fixed
output:
  interval: 1.0e-3       # s
  fields: [grains.particles, grains.contacts, grains.wall_force, gem.forces, gem.status, measure.error]
actors:
  - name: grains
    kind: dem
    params:
      dimension: 3
      model: hertz
      material: { density: 2650, youngs_modulus: 95.0e9, poisson_ratio: 0.08, mu: 0.5, gamma_n: 2.7e11 }
      particles:
        random: { count: 77, radius_min: 0.150e-3, radius_max: 0.179e-3, lo: [-0.58e-3, -0.58e-3, 0], hi: [0.58e-3, 0.58e-3, 6.0e-3] }   # m: a loose fill of the square inside the cylinder
      domain: { lo: [-0.75e-3, -0.75e-3, 0], hi: [0.75e-3, 0.75e-3, 6.5e-3] }   # m
      walls:
        - { axis: z, cylinder: { centre: [0, 0, 0], radius: 0.75e-3 } }   # 1.5 mm diameter, fixed
        - { axis: z, side: lower }
        - { axis: z, side: upper, position: 6.2e-3, motion: { servo: { stress: 3.9611897e7, gain: 0.0143 } } }   # Pa (70 N on π (0.75 mm)²); m/(N s): at most 1 m/s
      global_damping: 2.0e4   # 1/s
  - name: gem
    kind: gem
    params: { formulation: static, mu_particle: 0.5, mu_wall: 0.0, start: 9.0e-3 }
    inputs:
      contacts: measure.contacts
      particles: measure.particles
      volume: measure.volume
      stress: measure.stress
      mass: measure.mass
couplers:
  - name: measure
    kind: measure
    params: { density: 2650 }   # kg/m^3, as the DEM material
    inputs: { contacts: grains.contacts, particles: grains.particles, inferred: gem.forces }
checks:
  - name: inference_error_at_equilibrium
    field: measure.error
    reference: 1.0e-6    # eq. 2.15, noiseless (validation 1, 3D)
    tol: 0.0
    error: at_most
  - name: top_wall_reaction
    field: grains.wall_force[8]
    reference: 70.0      # N: top wall (wall 2) z force = applied stress x area
    tol: 5.0e-3
    error: relative
