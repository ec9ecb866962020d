# slip_ros parameters (ROS 2 parameter file).  Defaults: the paper's robot
# (m = 4 kg, k = 12000 N/m, l0 = 0.275 m, CoF = 0.7) starting at 1.0 m/s, 0.35 m.
#
# Everything sits under /** (every node takes the parameters it declares), so that
# `--ros-args -p name:=value` on the command line overrides this file: ROS gives a
# node-specific entry in a file precedence over a -p rule.  The robot parameters are
# shared by sim and planner: the planner refuses a lookup table built for another robot.
/**:
  ros__parameters:
    # robot (sim, planner)
    mass: 4.0             # kg
    stiffness: 12000.0    # N/m
    leg_length: 0.275     # m, rest length l0
    gravity: 9.81         # m/s^2
    cof: 0.7              # toe-ground friction coefficient
    max_thrust: 0.05      # |thrust| limit, fraction of l0 (sim: of /slip/leg_command; planner: of its commands)

    # sim
    speed: 1.0            # m/s, start apex horizontal speed
    height: 0.35          # m, start apex height
    # touchdown_angle: 0.10687   # rad; default: the 1st-order fixed point of the start apex
    real_time_factor: 1.0 # 1 = real time; 0 = as fast as possible, in lockstep with the planner
    state_rate: 200.0     # Hz of sim time (/slip/state, /slip/leg, /slip/ground_force)
    marker_rate: 30.0     # Hz of sim time (/slip/markers)
    command_timeout: 1.0  # s (wall), lockstep wait for a command after each apex
    fallback: mirror      # mirror | hold
    max_strides: 0        # 0 = unlimited
    on_fault: stop        # stop | reset
    # the world (sim; all off by default, each takes effect at /sim/reset; see nodes/sim_world.py)
    terrain: ""           # "" flat | a YAML file (steps: [[x, height], ...], m) | random:AMPLITUDE,BLOCK_LENGTH,SEED[,LENGTH[,START]]
    apex_noise_speed: 0.0 # m/s, std of the noise on /slip/apex's speed (the true apex on /slip/apex_true)
    apex_noise_height: 0.0  # m, std of the noise on /slip/apex's height
    angle_noise: 0.0      # rad, std of the noise on the touchdown angle the sim applies
    noise_seed: 0         # numpy default_rng seed, restarted at each /sim/reset
    # sim and planner: hold the start until the subscribers matched (sim: /slip/apex has this
    # many; planner: /slip/touchdown_angle this many, its other topics one less); the launch sets it
    wait_for_subscribers: 0

    # planner
    table: ""             # "" = the shipped config/paper_robot_table.npz
    behavior: run         # run | jump | clear_obstacle | reverse | shuttle | passive | target | speed | height | hold_energy
    obstacle_height: 0.1  # m, for clear_obstacle
    target_speed: 1.5     # m/s (signed), for target and speed
    target_height: 0.35   # m, for height
    jump_height: 0.0      # m; > 0: jump to a top at this height with the thrust (0 = the paper's jump)
    reverse_speed: 0.0    # m/s; > 0: reverse to this speed with the thrust (0 = the paper's reverse)
    shuttle_speed: 0.0    # m/s; > 0: shuttle at this speed amplitude with the thrust (0 = the paper's)
    max_transition_strides: 30   # the most strides one leg of an energy behaviour may take
    use_terrain: true     # plan above the ground the foot lands on, from /slip/terrain (false: blind)
    blind_policy: table   # run without a known terrain: table | raibert
    raibert_gain: 10.4    # deg per m/s, for blind_policy raibert

    # recorder
    output: ""            # bag directory; "" = ./slip_YYYY_MM_DD-HH_MM_SS (never overwritten)
    compression: zstd     # zstd | none
    chunk_size: 786432    # bytes, MCAP chunk size before compression
    timestamp: header     # log time: header | receive
    clock: sim            # recording clock: sim (/clock) | wall
    discovery_period: 0.5 # s (wall), graph polling for topics not yet subscribed
