# Simple shear of ch. 4.3.1: bidisperse Hertz spheres (diameters (1 +- 0.2) d, d = 1 mm,
# 2500 kg/m^3, mu_p = 0.3, k_t = k_n/2, (k_n/P)^(2/3) = 1e4) between rough walls of frozen
# spheres, periodic in x and z; the top wall holds P = 1 kPa (a servo while compressing, then a
# piston of its own grains' mass under P A), the walls move at +-V/2 with V = I H sqrt(P/rho)/d.
# Built, compressed to P and set to the wall speed at start.
#
# Default: 300 free spheres in a 4 d box (H = 14.6 d), I = 0.1, a small test case. The thesis
# size (h/d >= 20, about 10,000 spheres; a 19 d box compresses to H = 27.86 d with half the grains large):
#   grainflow run dem_simple_shear_3d --set actors[0].params.free=10000 --set actors[0].params.width=19
# Outputs (every 1 ms): `shear` = [I, mu (eq. 4.7), mu (eq. 4.6), mu_n, mu_s, phi, Z,
# Gamma_n/Gamma~, Gamma_s/Gamma~, sigma_yy, sliding fraction] (instantaneous) and `shear_mean`,
# `shear_std` (averages after the transient strain); `grainflow validate dem` runs the sweep
# (the full-size one from its results file, solvers/dem/docs/simple_shear_10k.txt).
name: dem_simple_shear_3d
seed: 43
schedule:
  end_time: 0.1          # s: strain about 7 at I = 0.1 (t_p = d sqrt(rho/P) = 1.58 ms). With eq. 4.6
                         # on the net dissipation (session 4) the ratio was 0.950 at 0.025 s, 0.965 at
                         # 0.05 s and 0.974 at 0.1 s: a short window's average is not yet steady.
  max_window: 1.0e-4     # s: a diagnostics sample per window
output:
  interval: 1.0e-3       # s
  fields: [cell.shear, cell.shear_mean, cell.shear_std, cell.strain, cell.mu_law_over_mu_stress]
actors:
  - name: cell
    kind: dem_shear
    params:
      free: 300
      width: 4.0
      inertial_number: 0.1
      transient_strain: 0.5
checks:
  - name: friction_law_eq4.6_vs_stress_eq4.7
    field: cell.mu_law_over_mu_stress
    reference: 1.0
    tol: 0.05          # the quick cell's tolerance (validation 6: 3 % in the full cell)
    error: relative
