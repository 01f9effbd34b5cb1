# The five nodes' parameters at their defaults (the defaults live in the code's descriptors:
# `ros2 param describe`, or <node> --help). A params file to start from:
#   ros2 run qvs_nav <node> --ros-args --params-file nodes.yaml

sim_camera_robot:
  ros__parameters:
    scene: planar
    kinematics: arm6
    camera_mount: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    start_pose: [-0.6, -0.4, -0.8, 0.0, 0.0, 0.0]
    body: [0.0, 0.0, 0.0]
    frame_rate: 20.0
    lockstep: false
    lockstep_timeout: 0.5
    command_timeout: 0.2
    max_linear_speed: 1.0
    max_angular_speed: 2.0
    gain: 1.0
    noise_sigma: 0.0
    gain_range: [1.0, 1.0]
    gain_period: 4.0
    blur_px: 0.0
    occluder_share: 0.0
    occluder_start: 0.0
    occluder_duration: 1000000000.0
    drop_share: 0.0
    freeze_start: 1000000000.0
    freeze_duration: 0.0
    bad_share: 0.0
    fault_seed: 2
    command_latency: [0.0, 0.0]
    camera_frame: camera
    encoding: mono8
    scene_frame: scene
memory_server:
  ros__parameters:
    memory: ''
    teach_dir: taught_memory
    teach_shift_px: 30.0
    teach_verification: fundamental
path_planner:
  ros__parameters:
    memory: ''
    k: 5
    max_per_set: 60
    max_per_parallax_set: 120
    seed: 1
    camera_tolerance_px: 2.0
tracker:
  ros__parameters:
    threshold_px: 2.0
    free_margin_px: 40.0
    debug_image: true
    idle_when_ended: true
    camera: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
servo_controller:
  ros__parameters:
    method: qualitative
    kinematics: arm6
    gain: 0.5
    max_linear_speed: 0.2
    max_angular_speed: 0.6
    max_linear_acceleration: 0.0
    max_angular_acceleration: 0.0
    command_frame: camera
    camera_mount: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    base_frame: base_link
    camera_frame: camera_optical_frame
    use_stamped: false
    max_replans: 3
    replan_interval: 0.5
    watchdog_timeout: 0.2
    camera: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
