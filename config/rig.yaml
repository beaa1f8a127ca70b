# hydro_rig_node parameters (ROS 2 parameter file).
#   hydro_rig_node --ros-args --params-file config/rig.yaml
# '/**' applies to every node that loads the file, so it works for any namespace
# (--ros-args -r __ns:=/rig1). Units are SI; the core works in gauge pressure
# (tank P_t = 0), FluidPressure topics are absolute (+ ambient_pressure).
# plant.*: Table I of the paper + documented assumptions (= RigParameters.defaults());
# read-only at run time unless marked live. sensors.*: live-changeable.
# Publisher QoS can be overridden with the standard qos_overrides, e.g.
#   qos_overrides:
#     /sensors/p_a:
#       publisher: {reliability: best_effort, depth: 100}
# Regenerate: python -m hydro_rig_sim.ros.params > config/rig.yaml
/**:
  ros__parameters:
    sample_rate_hz: 1000.0  # tick / sample rate of the emulator and of every sensors/* and ground_truth/* topic [Hz]; 1e9/sample_rate_hz must be a whole number of ns
    ambient_pressure: 101325.0  # ambient (atmospheric) pressure added to the core's gauge pressures on FluidPressure topics, which are absolute [Pa]
    seed: 0  # seed of the sensor noise generators (same seed, same noise) [-]
    publish_ground_truth: true  # publish ground_truth/* (true plant state) besides sensors/* [bool]
    publish_clock: false  # publish /clock: simulation time starting at 0, stamps in simulation time, paced by real_time_factor; false = wall-clock pacing, stamps = node clock at start + k/sample_rate_hz [bool]
    real_time_factor: 1.0  # simulation speed relative to wall clock with publish_clock: 1 = real time, 10 = ten times faster, 0 = as fast as possible; must be 1 without publish_clock [-]
    scenario: ''  # command profile played from start/reset: built-in name ('paper', 'reversal'), a scenario YAML path, or '' for none; a topic command takes over its input [-]
    prv:
      initial_setpoint: 0.0  # PRV outlet pressure setpoint at start/reset without a scenario, gauge [Pa] (P_PRV demand); 0..plant.p_prv_max
    bdcv:
      initial_command: 1.0  # BDCV spool command at start/reset without a scenario [-] (+1: supply->A, B->tank; -1: reversed; 0: closed)
    realtime_priority: 0  # SCHED_FIFO priority of the tick thread (1..99; needs CAP_SYS_NICE or an rtprio limit, else a warning and normal scheduling); 0 = normal scheduling. Ignored when real_time_factor is 0 [-]
    status_period: 0.0  # period of the one-line status log (sim time, x, P_A, P_B [bar gauge], contact, real-time factor) [s]; 0 = off
    plant:
      m: 20.0  # lumped mass of piston and load [kg]; paper symbol m; source: Table I; read-only at run time
      L: 0.2  # stroke length of the cylinder [m]; paper symbol L; source: Table I; read-only at run time
      B_A: 0.0012566370614359172  # piston area, chamber A (bore 40 mm) [m^2]; paper symbol B_A; source: Table I; read-only at run time
      B_B: 0.000765763209312512  # annulus area, chamber B (rod 25 mm) [m^2]; paper symbol B_B; source: Table I; read-only at run time
      A_i: 3.848451000647497e-05  # pipe cross-section, both lines (7 mm bore) [m^2]; paper symbol A_i; source: Table I; read-only at run time
      l_A: 1.0  # pipe length, port A [m]; paper symbol l_A; source: Table I; read-only at run time
      l_B: 2.0  # pipe length, port B [m]; paper symbol l_B; source: Table I; read-only at run time
      c4: 700.0  # viscous friction coefficient, eq. (6) [kg/s]; paper symbol c4; source: Table I; read-only at run time
      c5: 800.0  # Coulomb friction force, eq. (6) (Table I writes kg/s) [N]; paper symbol c5; source: Table I; read-only at run time
      c6: 100000.0  # tanh sharpness of the Coulomb term, eq. (6) [s/m]; paper symbol c6; source: Table I; read-only at run time
      lambda_A: 80409000.0  # Darcy-Weisbach loss factor, line A incl. open BDCV, eq. (4) (Table I writes s/m^5; H in m of head needs s^2/m^5) [s^2/m^5]; paper symbol lambda_A; source: Table I; read-only at run time
      lambda_B: 1655500000.0  # Darcy-Weisbach loss factor, line B incl. open BDCV, eq. (4) [s^2/m^5]; paper symbol lambda_B; source: Table I; read-only at run time
      g: 9.81  # gravitational acceleration [m/s^2]; paper symbol g; source: Table I; read-only at run time
      rho: 880.0  # oil density [kg/m^3]; paper symbol rho; source: Table I; read-only at run time
      P_t: 0.0  # tank pressure (gauge), within [P_v, p_prv_max) [Pa]; paper symbol P_t; source: Table I; read-only at run time
      beta: 0.5  # restitution coefficient at the caps, eq. (7) [-]; paper symbol beta; source: Section III-D; read-only at run time
      E_max: 1800000000.0  # upper bound of the bulk modulus, eq. (3) [Pa]; paper symbol E_max; source: assumed: mineral oil, form of Jelali & Kroll (2003); read-only at run time
      P_max: 28000000.0  # reference (maximum) pressure of eq. (3) [Pa]; paper symbol P_max; source: assumed: 280 bar rating, form of Jelali & Kroll (2003); read-only at run time
      c1: 0.5  # bulk modulus scale, eq. (3) [-]; paper symbol c1; source: assumed, see P_max; read-only at run time
      c2: 90.0  # bulk modulus pressure gain, eq. (3) [-]; paper symbol c2; source: assumed, see P_max; read-only at run time
      c3: 3.0  # bulk modulus offset, eq. (3); log is log10 [-]; paper symbol c3; source: assumed, see P_max; read-only at run time
      alpha: 0.03  # dead length added to both chambers (line volume A_i*l_A/B_A) [m]; paper symbol alpha; source: assumed: port-A line volume expressed as chamber-A length; read-only at run time
      P_v: -100000.0  # cavitation floor (vapour pressure, gauge) [Pa]; source: assumed: about vapour pressure, 1.3 kPa absolute; read-only at run time
      v_rest: 0.001  # rebound speed below which the piston is held at the cap [m/s]; source: numerical: bounce height v^2/2a is then below 1 nm; read-only at run time
      tau_prv: 0.02  # PRV outlet pressure time constant (first-order lag) [s]; source: assumed: direct-operated PRV, no overshoot; live-changeable
      p_prv_max: 6000000.0  # PRV setpoint range upper end (gauge) [Pa]; source: assumed: 60 bar adjustable range; live-changeable
      tau_spool: 0.005  # BDCV spool time constant (first-order lag) [s]; source: assumed: servo-proportional valve class; live-changeable
      spool_closed: 0.001  # spool opening abs(s) below which both BDCV ports are shut [-]; source: assumed: spool overlap, 0.1 % of stroke; live-changeable
      dt: 0.000125  # integration step (W-method, fixed) [s]; source: numerical: see benchmarks/bench_model.py; read-only at run time
    sensors:
      p_a:
        decimation: 1  # sensor p_a: a sample is output when tick_index % decimation == 0; integer >= 1 [ticks]; live-changeable
        noise_sigma: 15250.0  # sensor p_a: standard deviation of the additive white Gaussian noise; >= 0 [Pa, gauge]; live-changeable
        bias: 0.0  # sensor p_a: constant offset added to every sample [Pa, gauge]; live-changeable
        quantization: 93.07861328125  # sensor p_a: ADC step; output is rounded to the nearest multiple (0 = off); >= 0 [Pa, gauge]; live-changeable
        range_min: -100000.0  # sensor p_a: lower saturation limit (-inf = none) [Pa, gauge]; live-changeable
        range_max: 6000000.0  # sensor p_a: upper saturation limit (inf = none); > range_min [Pa, gauge]; live-changeable
        bandwidth_hz: 233.1327683773732  # sensor p_a: -3 dB corner of the first-order low-pass (inf = no filter); > 0 [Hz]; live-changeable
      p_b:
        decimation: 1  # sensor p_b: a sample is output when tick_index % decimation == 0; integer >= 1 [ticks]; live-changeable
        noise_sigma: 15250.0  # sensor p_b: standard deviation of the additive white Gaussian noise; >= 0 [Pa, gauge]; live-changeable
        bias: 0.0  # sensor p_b: constant offset added to every sample [Pa, gauge]; live-changeable
        quantization: 93.07861328125  # sensor p_b: ADC step; output is rounded to the nearest multiple (0 = off); >= 0 [Pa, gauge]; live-changeable
        range_min: -100000.0  # sensor p_b: lower saturation limit (-inf = none) [Pa, gauge]; live-changeable
        range_max: 6000000.0  # sensor p_b: upper saturation limit (inf = none); > range_min [Pa, gauge]; live-changeable
        bandwidth_hz: 233.1327683773732  # sensor p_b: -3 dB corner of the first-order low-pass (inf = no filter); > 0 [Hz]; live-changeable
      p_prv:
        decimation: 1  # sensor p_prv: a sample is output when tick_index % decimation == 0; integer >= 1 [ticks]; live-changeable
        noise_sigma: 15250.0  # sensor p_prv: standard deviation of the additive white Gaussian noise; >= 0 [Pa, gauge]; live-changeable
        bias: 0.0  # sensor p_prv: constant offset added to every sample [Pa, gauge]; live-changeable
        quantization: 93.07861328125  # sensor p_prv: ADC step; output is rounded to the nearest multiple (0 = off); >= 0 [Pa, gauge]; live-changeable
        range_min: -100000.0  # sensor p_prv: lower saturation limit (-inf = none) [Pa, gauge]; live-changeable
        range_max: 6000000.0  # sensor p_prv: upper saturation limit (inf = none); > range_min [Pa, gauge]; live-changeable
        bandwidth_hz: 233.1327683773732  # sensor p_prv: -3 dB corner of the first-order low-pass (inf = no filter); > 0 [Hz]; live-changeable
      q_a:
        decimation: 1  # sensor q_a: a sample is output when tick_index % decimation == 0; integer >= 1 [ticks]; live-changeable
        noise_sigma: 5.0e-06  # sensor q_a: standard deviation of the additive white Gaussian noise; >= 0 [m^3/s]; live-changeable
        bias: 0.0  # sensor q_a: constant offset added to every sample [m^3/s]; live-changeable
        quantization: 3.0517578125e-08  # sensor q_a: ADC step; output is rounded to the nearest multiple (0 = off); >= 0 [m^3/s]; live-changeable
        range_min: -0.001  # sensor q_a: lower saturation limit (-inf = none) [m^3/s]; live-changeable
        range_max: 0.001  # sensor q_a: upper saturation limit (inf = none); > range_min [m^3/s]; live-changeable
        bandwidth_hz: 50.0  # sensor q_a: -3 dB corner of the first-order low-pass (inf = no filter); > 0 [Hz]; live-changeable
      q_b:
        decimation: 1  # sensor q_b: a sample is output when tick_index % decimation == 0; integer >= 1 [ticks]; live-changeable
        noise_sigma: 5.0e-06  # sensor q_b: standard deviation of the additive white Gaussian noise; >= 0 [m^3/s]; live-changeable
        bias: 0.0  # sensor q_b: constant offset added to every sample [m^3/s]; live-changeable
        quantization: 3.0517578125e-08  # sensor q_b: ADC step; output is rounded to the nearest multiple (0 = off); >= 0 [m^3/s]; live-changeable
        range_min: -0.001  # sensor q_b: lower saturation limit (-inf = none) [m^3/s]; live-changeable
        range_max: 0.001  # sensor q_b: upper saturation limit (inf = none); > range_min [m^3/s]; live-changeable
        bandwidth_hz: 50.0  # sensor q_b: -3 dB corner of the first-order low-pass (inf = no filter); > 0 [Hz]; live-changeable
