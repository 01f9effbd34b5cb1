# Exp. 4 (section 3.3): posters stuck on one plane, seen by a camera on a 6-DOF arm.
# The posters form an L, so a straight move from the start of the bar to the foot of the L
# would cross the empty (untextured) corner: the path has to go round it.
# Scene frame: the posters lie in z = 0; a camera with the identity orientation looks at them
# along +z from z < 0 (x right, y down, as in the image).
name: planar
description: "Posters on one plane, arranged in an L (exp4)"
background: 30
camera: {fx: 500.0, fy: 500.0, cx: 319.5, cy: 239.5, width: 640, height: 480}
planes:
  - name: astronaut
    corners: [[-0.8, -0.6, 0.0], [-0.4, -0.6, 0.0], [-0.4, -0.2, 0.0], [-0.8, -0.2, 0.0]]
    texture: {photo: astronaut}
  - name: coffee
    corners: [[-0.4, -0.6, 0.0], [0.0, -0.6, 0.0], [0.0, -0.2, 0.0], [-0.4, -0.2, 0.0]]
    texture: {photo: coffee}
  - name: chelsea
    corners: [[0.0, -0.6, 0.0], [0.4, -0.6, 0.0], [0.4, -0.2, 0.0], [0.0, -0.2, 0.0]]
    texture: {photo: chelsea}
  - name: rocket
    corners: [[0.4, -0.6, 0.0], [0.8, -0.6, 0.0], [0.8, -0.2, 0.0], [0.4, -0.2, 0.0]]
    texture: {photo: rocket}
  - name: motorcycle
    corners: [[0.4, -0.2, 0.0], [0.8, -0.2, 0.0], [0.8, 0.2, 0.0], [0.4, 0.2, 0.0]]
    texture: {photo: motorcycle_left}
  - name: blobs
    corners: [[0.4, 0.2, 0.0], [0.8, 0.2, 0.0], [0.8, 0.6, 0.0], [0.4, 0.6, 0.0]]
    texture: {procedural: blobs, seed: 4, size: 512}
  - name: hubble
    corners: [[0.4, 0.6, 0.0], [0.8, 0.6, 0.0], [0.8, 1.0, 0.0], [0.4, 1.0, 0.0]]
    texture: {photo: hubble_deep_field}
# The teach run: the arm sweeps the bar of the L, then its foot, at the path's height.
trajectories:
  teach:
    spacing: 0.25
    verification: homography
    waypoints:
      - [-0.6, -0.4, -0.8, 0.0, 0.0, 0.0]
      - [0.6, -0.4, -0.8, 0.0, 0.0, 0.0]
      - [0.6, 0.8, -0.8, 0.0, 0.0, 0.0]
