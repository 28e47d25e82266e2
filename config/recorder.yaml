# Parameters of the recorder node (crane_sim/nodes/recorder.py: RecorderOptions).
# Run: python -m crane_sim.nodes.recorder --ros-args --params-file config/recorder.yaml \
#        -p output:=runs/run1
/**/recorder:
  ros__parameters:
    # Bag folder to create; '' names it rosbag2_YYYY_MM_DD-HH_MM_SS in the working folder.
    output: ''
    # The contract's topics (relative: they follow the node's namespace, e.g. __ns:=/crane1).
    # /tf and /tf_static are absolute, as tf2 has them; they are skipped with a warning where
    # tf2_msgs is missing.
    topics: [joint_states, load/pose, load/odom, load/hook, load/bryant_angles, load/sway,
             load/sway_rate,
             rope/wrench, boom/tip, markers, clock, diagnostics, crane/command, /tf,
             /tf_static, robot_description]
    # The topics of the models that have them (four slings, air drag, the outriggers'
    # stability outputs; docs/model.md).
    include_regex: 'load/(sling_[1-4]/wrench|hook_block|drag)$|crane/(outrigger_[1-4]/wrench|center_of_pressure|load_moment)$'
    exclude_regex: ''
    all_topics: false
    include_hidden: false
    compression: zstd            # zstd, lz4 or none (MCAP chunk compression)
    max_bag_size_bytes: 0        # split at this .mcap size, bytes (0: never)
    max_bag_duration_s: 0.0      # split after this much recorded time per file, s (0: never)
    chunk_size_bytes: 786432     # uncompressed MCAP chunk, bytes (rosbag2's default)
    qos_depth: 1000              # subscription history depth, messages
    discovery_period_s: 0.1      # graph discovery of new topics, s (wall clock)
    flush_period_s: 1.0          # write the open chunk out this often, s: bounds a SIGKILL's loss
    max_take_per_wakeup: 1000    # messages taken per subscription per executor wake-up
    start_paused: false
    # The node whose parameters go into the bag (custom_data crane_sim.parameters), asked
    # through its parameter services; relative names follow the namespace; '' : none.
    parameters_from: crane_dynamics
    # The crane is the clock (docs/interface.md): log times are simulation times.
    use_sim_time: true
