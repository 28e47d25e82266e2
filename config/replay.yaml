# Parameters of the replay node (crane_sim/nodes/replay.py: ReplayOptions).
# Run: python -m crane_sim.nodes.replay --ros-args --params-file config/replay.yaml -p bag:=B
# Remap topics with ROS arguments: --ros-args -r /joint_states:=/replayed/joint_states
/**/replay:
  ros__parameters:
    bag: ''                      # bag folder (or .mcap file) to play; required
    rate: 1.0                    # playback speed factor
    start_offset_s: 0.0          # start this far into the bag, s of bag time
    loop: false
    topics: ['']                 # only these topics (['']: all)
    include_regex: ''
    exclude_regex: ''
    publish_clock: false         # publish /clock from bag time (ros2 bag play --clock)
    clock_rate_hz: 40.0          # /clock messages per second of wall time
    qos_depth: 1000              # publisher history depth, messages
    start_paused: false          # wait for ~/resume
    wait_for_subscribers_s: 0.0  # wait up to this long for each topic to have a subscriber, s
    exit_when_done: true         # shut down once the last message is acknowledged
