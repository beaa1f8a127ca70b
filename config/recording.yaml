# Deeper publisher history for long recordings on busy machines (optional).
#   hydro_rig_node --ros-args --params-file config/rig.yaml --params-file config/recording.yaml
# The node's sample publishers already default to reliable, keep last 1000 (1 s at 1 kHz),
# which rides out reader or node stalls of up to about a second without loss, so
# `hydro_rig record` needs no extra file. This file deepens the history to 5000 samples
# (5 s at 1 kHz) for machines that stall longer; memory cost about 0.5 MB per topic.
/**:
  ros__parameters:
    qos_overrides:
      /sensors/p_a: {publisher: {depth: 5000}}
      /sensors/p_b: {publisher: {depth: 5000}}
      /sensors/p_prv: {publisher: {depth: 5000}}
      /sensors/q_a: {publisher: {depth: 5000}}
      /sensors/q_b: {publisher: {depth: 5000}}
      /ground_truth/p_a: {publisher: {depth: 5000}}
      /ground_truth/p_b: {publisher: {depth: 5000}}
      /ground_truth/p_prv: {publisher: {depth: 5000}}
      /ground_truth/q_a: {publisher: {depth: 5000}}
      /ground_truth/q_b: {publisher: {depth: 5000}}
      /ground_truth/piston: {publisher: {depth: 5000}}
