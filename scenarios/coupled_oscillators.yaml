# The embedded default scene of `grainflow run`: a stiff and a soft oscillator joined by a spring
# coupler. The stiff one (omega = 100 rad/s) sub-cycles about 100 steps inside every window of the
# soft one (omega = 1 rad/s); the coupler hands each side the spring force and its rate, so the
# partitioned answer converges to the closed-form two-mass solution at second order in the window.
#
# Reference values in `checks` are the closed-form solution (grainflow_oscillator::analytic::two_mass
# with m = [1, 1] kg, k = [1e4, 1] N/m, kc = 1 N/m, x(0) = [0, 1] m, v(0) = 0, t = 2 s); a unit test
# (tests/runtime.rs) recomputes them so they cannot go stale.
name: coupled_oscillators
description: stiff + soft oscillator coupled by a spring; sub-cycling and second-order coupling
seed: 0
schedule:
  end_time: 2.0          # s
  max_window: 0.01       # s; the soft actor's stable step is 0.063 s, so this bounds the window
  window: slowest
output:
  interval: 0.05         # s
actors:
  - name: stiff
    kind: oscillator
    params: { mass: 1.0, stiffness: 1.0e4, x0: 0.0, step_factor: 0.01 }
    inputs: { force: spring.force_on_a, force_rate: spring.force_rate_on_a }
  - name: soft
    kind: oscillator
    params: { mass: 1.0, stiffness: 1.0, x0: 1.0, step_factor: 0.01 }
    inputs: { force: spring.force_on_b, force_rate: spring.force_rate_on_b }
couplers:
  - name: spring
    kind: spring
    params: { stiffness: 1.0 }
    inputs: { a_position: stiff.position, a_velocity: stiff.velocity, b_position: soft.position, b_velocity: soft.velocity }
checks:
  - name: soft_position_at_end
    field: soft.position
    reference: -0.951341324859057   # m, closed form
    tol: 1.0e-3
  - name: stiff_position_at_end
    field: stiff.position
    reference: -1.447382843258177e-4 # m, closed form
    tol: 1.0e-5
