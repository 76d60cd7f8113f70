# Parameters (all under /** so that -p overrides win) for a 6x3 run of the three nodes (SPEC §4).
#   ros2 run ssrl_ros learner --ros-args --params-file config/6x3.yaml -p rule:=SSin
/**:
  ros__parameters:
    kind: "6x3"
    seed: 0
    run: 0
    phase_preset: adjacent
    # target_publisher
    trials: 20000
    reward_timeout_s: 1.0
    max_rate_hz: 0.0
    wait_for_subscribers: true
    min_subscribers: 1
    progress_period_s: 0.5
    # learner
    rule: SSin
    hidden_units: 0
    lambda: 2.0
    eta_w: 0.5
    eta_sigma: 0.5
    eta_hidden: 0.5
    discount: 0.5
    c_sigma: 1.0
    diagnostics_every: 100
    diagnostics_period_s: 1.0
    checkpoint_path: ""
    checkpoint_every: 0
    reward_wait_s: 0.5
    # reward
    match_timeout_s: 2.0
    history: 1000
