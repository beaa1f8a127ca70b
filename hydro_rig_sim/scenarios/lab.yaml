# Section V of the paper (the experiment, Figs. 6 and 7), with config/lab.yaml:
# the piston starts at rest at x = L, the PRV setpoint steps to 10 bar; the dynamic PRV
# (droop about 0.3 bar while the flow is drawn) puts the impact near 1.06 s (paper: "until
# t ~ 1.1 sec"); afterwards P_A and P_PRV oscillate at about half the paper scenario's
# frequency and keep oscillating (a limit cycle fed through the PRV).
name: lab
description: Section V - stroke at 10 bar through the dynamic PRV, impact near 1.1 s
duration: 6.0                     # s
initial_state:                    # SI, gauge; omitted fields: x = L, others 0, spool 1
  x: 0.2                          # m, = L: chamber A empty
prv_setpoint:                     # Pa gauge, PRV outlet pressure setpoint
  interpolation: step
  points: [[0.0, 1.0e6]]
bdcv_command:                     # -, spool command in [-1, 1]
  interpolation: step
  points: [[0.0, 1.0]]            # fully open: supply -> A, B -> tank
