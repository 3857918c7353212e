# Intruder impact into a 2D granular bed (thesis ch. 3.4): 400 polyurethane disks (diameters 2.54
# and 3.175 cm, half each, E = 12 MPa, nu = 0.5, mu = 0.6) settle under gravity in a 0.81 m wide
# box; a 20 cm steel disk (E = 200 GPa, nu = 0.3, 7850 kg/m^3), held above the bed until
# t = 0.9 s, then falls freely and hits the settled surface at 2.4 m/s (ch. 3.4.1: "approximately
# 2.4 m/s"), after 0.2936 m of free fall (v^2 = 2 g h).
#
# Linear contacts per unit thickness with k_n = (pi/4) E* (`config::stiffness_from_modulus`):
# grain-grain E* = E/(2(1-nu^2)) = 8 MPa, k_n = 6.283e6 N/m^2; steel-grain contacts mix by the
# series rule, k_n = 1.2566e7 N/m^2 (steel is 10^4 times stiffer). k_t = k_n. Assumptions the
# thesis does not state: grain density 1200 kg/m^3, restitution 0.5, walls of the grain material
# with mu = 0.6.
#
# Outputs: the intruder's position, velocity and total contact force (its vertical component is
# the Fig. 3.9-like curve) every 0.5 ms over the impact; particles and contacts (the intruder is
# particle `intruder_id` = 400 in both, with its mass in `particle_mass` and its acceleration in
# `particle_acceleration`, as GEM's dynamic formulation needs).
name: dem_impact_2d
seed: 34
schedule:
  end_time: 1.2          # s; impact at about 1.145 s
  max_window: 5.0e-4     # s
  breakpoints: [0.9, 1.1]
output:
  interval: 5.0e-4       # s
  fields: [bed.intruder_position, bed.intruder_velocity, bed.intruder_force, bed.kinetic_energy]
actors:
  - name: bed
    kind: dem
    params:
      dimension: 2
      model: linear
      material: { density: 1200, youngs_modulus: 12.0e6, poisson_ratio: 0.5, restitution: 0.5, mu: 0.6 }
      particles:
        random: { count: 400, radius_min: 0.0127, radius_max: 0.015875, sizes: bidisperse, lo: [0, 0], hi: [0.81, 0.69] }
      domain: { lo: [0, 0], hi: [0.81, 1.22] }   # m
      walls:
        - { axis: x, side: lower, mu: 0.6, material: 0 }
        - { axis: x, side: upper, mu: 0.6, material: 0 }
        - { axis: y, side: lower, mu: 0.6, material: 0 }
      gravity: [0, -9.81]
      max_overlap: 0.3     # radii: the soft grains deform strongly under the 246 kg/m intruder
      intruder:
        radius: 0.1
        position: [0.405, 0.79]   # m; at the release moved down to 0.2936 m above the first grain below
        release_time: 0.9         # s; the bed has settled (kinetic energy 1e-4 J/m)
        impact_speed: 2.4         # m/s
        material: { density: 7850, youngs_modulus: 200.0e9, poisson_ratio: 0.3, restitution: 0.5, mu: 0.6 }
checks:
  - name: intruder_free_fall_velocity
    field: "bed.intruder_velocity[1]"
    at: 1.1
    reference: -1.962      # m/s, -g (1.1 s - 0.9 s): free fall from rest since the release
    tol: 1.0e-9
    error: relative
