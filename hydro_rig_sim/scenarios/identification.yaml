# System identification: (1) with the BDCV fully open and the piston held at the cap x = 0,
# a logarithmic chirp on the PRV setpoint (8 +/- 2 bar, 0.5 -> 40 Hz in 6 s) excites the
# supply line and chamber A; (2) the BDCV reverses (at 20 bar) to bring
# the piston back to x = L; (3) a maximum-length PRBS on the BDCV around the half-open point
# (spool 0.3 / 0.7, 127 bits of 10 ms) modulates the stroke back toward x = 0 at 11 bar.
name: identification
description: PRV chirp with the BDCV open, then a PRBS on the BDCV around half open
duration: 10.0
initial_state: {x: 0.0, p_a: 8.0e5, p_prv: 8.0e5}   # at the cap, chamber A at the chirp offset
prv_setpoint:
  points: [[0.0, 8.0e5], [6.0, 2.0e6], [8.0, 1.1e6]]  # base: holds outside the segments
  segments:
    - {type: chirp, start: 0.0, duration: 6.0, f0: 0.5, f1: 40.0, sweep: logarithmic,
       amplitude: 2.0e5, offset: 8.0e5}
bdcv_command:
  points: [[0.0, 1.0], [6.0, -1.0], [8.0, 0.5]]     # open, reverse to x = L, half open
  segments:
    - {type: prbs, start: 8.0, duration: 1.27, levels: [0.3, 0.7], bit_period: 0.01,
       register_length: 7, seed: 1}
