# Section IV of the paper: the piston starts at rest at x = L (chamber A empty),
# the PRV setpoint steps to 11 bar; P_PRV rises with the PRV lag (no oscillation),
# the piston strokes to x = 0 and hits the cap at 0.921 s (paper: about 0.92 s),
# then P_A and Q_A oscillate and decay slowly (Figs. 3 and 4).
# 11.0 bar gauge is the level that puts the impact at 0.92 s with the default
# parameters (steady stroke speed 0.232 m/s, see README).
name: paper
description: Section IV - stroke at 11 bar supply, impact at the cap at about 0.92 s
duration: 3.0                     # s
initial_state:                    # SI, gauge; omitted fields: x = L, others 0, spool 1
  x: 0.2                          # m, = L: chamber A empty
prv_setpoint:                     # Pa gauge, PRV outlet pressure setpoint
  interpolation: step             # step: each value holds until the next point
  points: [[0.0, 1.1e6]]
bdcv_command:                     # -, spool command in [-1, 1]
  interpolation: step
  points: [[0.0, 1.0]]            # fully open: supply -> A, B -> tank
