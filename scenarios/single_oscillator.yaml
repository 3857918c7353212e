# One damped oscillator, nothing else: proves a scene builds only what it names.
# x(t) = e^{-ζωt}(cos ω_d t + ζω/ω_d sin ω_d t) x0 with m = 1 kg, k = 4 N/m, c = 0.4 N s/m.
name: single_oscillator
schedule:
  end_time: 1.0
  max_window: 0.05
output:
  interval: 0.1
  fields: [osc.position]
actors:
  - name: osc
    kind: oscillator
    params: { mass: 1.0, stiffness: 4.0, damping: 0.4, x0: 1.0, step_factor: 0.001 }
checks:
  - name: damped_position_at_1s
    field: osc.position
    reference: -0.2580702634395464   # m, closed form above
    tol: 1.0e-5
