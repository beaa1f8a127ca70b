# Publisher history for loss-free recording (hydro_rig record, ros2 bag record).
#   hydro_rig_node --ros-args --params-file config/rig.yaml --params-file config/recording.yaml
# The node's publishers default to reliable, keep last 10 (issue 3). When the node or the
# recorder stalls for more than 10 ticks (10 ms at 1 kHz; such stalls happen on shared VMs),
# a keep-last-10 writer overwrites samples before the reader has them. A deeper history
# (1000 samples = 1 s at 1 kHz) rides such stalls out; memory cost about 100 kB per topic.
/**:
  ros__parameters:
    qos_overrides:
      /sensors/p_a: {publisher: {depth: 1000}}
      /sensors/p_b: {publisher: {depth: 1000}}
      /sensors/p_prv: {publisher: {depth: 1000}}
      /sensors/q_a: {publisher: {depth: 1000}}
      /sensors/q_b: {publisher: {depth: 1000}}
      /ground_truth/p_a: {publisher: {depth: 1000}}
      /ground_truth/p_b: {publisher: {depth: 1000}}
      /ground_truth/p_prv: {publisher: {depth: 1000}}
      /ground_truth/q_a: {publisher: {depth: 1000}}
      /ground_truth/q_b: {publisher: {depth: 1000}}
      /ground_truth/piston: {publisher: {depth: 1000}}
