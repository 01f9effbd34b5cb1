# The paper's experiments (section 3) as scenarios: scene, robot, the start pose psi_0 and the
# taught poses of the image path psi_1..psi_N. A pose is [tx, ty, tz, rx, ry, rz] (scene frame,
# theta-u in radians) or {eye: [x, y, z], target: [x, y, z]} (a camera looking at target, image
# y axis down). `rotate` turns path images about their optical axis (degrees), for exp4-rotated.
# A diffdrive robot's scenario has the camera's `mount` on its base (REP 103 base_link) and gives
# its base's poses (level, on the floor); the camera's are those times the mounting.
# exp1 and exp2 are for a camera that cannot rotate about its optical axis. Its heading must then
# come from pitching and yawing only, and two routes between the same poses leave it turned about
# the axis by different amounts (the rotations do not commute), so the taught poses keep one
# heading while the path traverses: only the pitch changes along it.
exp1:
  description: "5-DOF camera around a textured object: a 20-image path, approach, climb, traverse"
  scene: object
  kinematics: camera5
  start: {eye: [0.0, 0.0, -2.0], target: [0.0, 0.0, 0.2]}
  path:
    - {eye: [0.0, 0.0, -1.85], target: [0.0, 0.0, 0.2]}
    - {eye: [0.0, 0.0, -1.7], target: [0.0, 0.0, 0.2]}
    - {eye: [0.0, 0.0, -1.55], target: [0.0, 0.0, 0.2]}
    - {eye: [0.0, 0.0, -1.4], target: [0.0, 0.0, 0.2]}
    - {eye: [0.0, 0.0, -1.25], target: [0.0, 0.0, 0.2]}
    - {eye: [0.0, 0.0, -1.1], target: [0.0, 0.0, 0.2]}
    - {eye: [0.0, -0.1, -1.0], target: [0.0, -0.05, 0.2]}
    - {eye: [0.0, -0.2, -0.95], target: [0.0, -0.1, 0.2]}
    - {eye: [0.0, -0.3, -0.9], target: [0.0, -0.12, 0.2]}
    - {eye: [0.0, -0.4, -0.85], target: [0.0, -0.15, 0.2]}
    - {eye: [0.0, -0.5, -0.8], target: [0.0, -0.18, 0.2]}
    - {eye: [0.0, -0.6, -0.75], target: [0.0, -0.2, 0.2]}
    - {eye: [0.0, -0.7, -0.7], target: [0.0, -0.2, 0.2]}
    - {eye: [0.1, -0.7, -0.7], target: [0.1, -0.2, 0.2]}
    - {eye: [0.2, -0.7, -0.7], target: [0.2, -0.2, 0.2]}
    - {eye: [0.3, -0.7, -0.7], target: [0.3, -0.2, 0.2]}
    - {eye: [0.4, -0.7, -0.7], target: [0.4, -0.2, 0.2]}
    - {eye: [0.5, -0.7, -0.7], target: [0.5, -0.2, 0.2]}
    - {eye: [0.6, -0.7, -0.7], target: [0.6, -0.2, 0.2]}
exp2:
  description: "exp1's path from an initial view with the object near the left border"
  scene: object
  kinematics: camera5
  start: {eye: [0.9, 0.0, -2.0], target: [0.9, 0.0, 0.2]}
  path_of: exp1
exp3:
  description: "Planar robot in a corridor; psi_2 and psi_4 lie off the shortest route, to the left"
  scene: corridor
  kinematics: planar
  start: [0.0, 0.0, -0.5, 0.0, 0.0, 0.0]
  path:
    - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    - [-0.35, 0.0, 0.5, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    - [-0.35, 0.0, 1.5, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 2.0, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 2.5, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 3.0, 0.0, 0.0, 0.0]
exp3-diffdrive:
  description: "exp3's corridor with a differential-drive robot: its camera 0.2 m ahead of the axle, 0.3 m up, pitched down 10 degrees"
  scene: corridor
  kinematics: diffdrive
  mount: [0.2, 0.0, 0.3, 0.0, 0.1745, 0.0]  # x y z roll pitch yaw of the camera in base_link
  start: [0.0, 0.3, -0.5, 0.0, 0.0, 0.0]    # the base's poses, on the floor (y = 0.3)
  path:
    - [0.0, 0.3, 0.0, 0.0, 0.0, 0.0]
    - [-0.35, 0.3, 0.5, 0.0, 0.0, 0.0]
    - [0.0, 0.3, 1.0, 0.0, 0.0, 0.0]
    - [-0.35, 0.3, 1.5, 0.0, 0.0, 0.0]
    - [0.0, 0.3, 2.0, 0.0, 0.0, 0.0]
    - [0.0, 0.3, 2.5, 0.0, 0.0, 0.0]
    - [0.0, 0.3, 3.0, 0.0, 0.0, 0.0]
room-diffdrive:
  description: "a differential-drive robot in a room, turning left by 90 degrees; the camera mounted as in exp3-diffdrive"
  scene: room
  kinematics: diffdrive
  mount: [0.2, 0.0, 0.3, 0.0, 0.1745, 0.0]
  start: [0.05, 0.3, -0.25, 0.0, 0.05, 0.0]
  route:
    waypoints:
      - [0.0, 0.3, 0.0, 0.0, 0.0, 0.0]
      - [0.0, 0.3, 1.6, 0.0, 0.0, 0.0]
      - [0.0, 0.3, 1.6, 0.0, -1.5708, 0.0]
      - [-1.1, 0.3, 1.6, 0.0, -1.5708, 0.0]
    spacing: 0.15
    radius: 0.5
exp4:
  description: "6-DOF arm over posters laid out in an L: a straight move is impossible"
  scene: planar
  kinematics: arm6
  verification: homography
  start: [-0.6, -0.4, -0.8, 0.0, 0.0, 0.0]
  path:
    - [-0.2, -0.4, -0.8, 0.0, 0.0, 0.0]
    - [0.2, -0.4, -0.8, 0.0, 0.0, 0.0]
    - [0.6, -0.4, -0.8, 0.0, 0.0, 0.0]
    - [0.6, 0.0, -0.8, 0.0, 0.0, 0.0]
    - [0.6, 0.4, -0.8, 0.0, 0.0, 0.0]
    - [0.6, 0.8, -0.8, 0.0, 0.0, 0.0]
exp4-rotated:
  description: "exp4 with psi_1 and psi_5 turned by 180 degrees about their optical axis"
  path_of: exp4
  rotate: {1: 180, 5: 180}
