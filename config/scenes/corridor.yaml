# Exp. 3 (section 3.2): a corridor of textured planes (floor, two walls, end wall) in which a
# holonomic robot moves on the floor, driven by v_z and omega_y.
# Scene frame: y down; the floor is y = 0.3 (the camera, at y = 0, is 0.3 m above it), the walls
# are x = -0.75 and x = 0.75 from y = -0.7 to the floor, the corridor runs along +z to the end
# wall at z = 8. Floor and walls come in 3 m segments, each with its own texture.
name: corridor
description: A corridor of textured planes (exp3)
background: 30
camera: {fx: 500.0, fy: 500.0, cx: 319.5, cy: 239.5, width: 640, height: 480}
planes:
- name: floor0
  corners: [[-0.75, 0.3, 2.0], [0.75, 0.3, 2.0], [0.75, 0.3, -1.0], [-0.75, 0.3, -1.0]]
  texture: {procedural: blobs, seed: 10, size: 1024}
- name: left0
  corners: [[-0.75, -0.7, -1.0], [-0.75, -0.7, 2.0], [-0.75, 0.3, 2.0], [-0.75, 0.3, -1.0]]
  texture: {photo: astronaut}
- name: right0
  corners: [[0.75, -0.7, 2.0], [0.75, -0.7, -1.0], [0.75, 0.3, -1.0], [0.75, 0.3, 2.0]]
  texture: {photo: rocket}
- name: floor1
  corners: [[-0.75, 0.3, 5.0], [0.75, 0.3, 5.0], [0.75, 0.3, 2.0], [-0.75, 0.3, 2.0]]
  texture: {procedural: blobs, seed: 11, size: 1024}
- name: left1
  corners: [[-0.75, -0.7, 2.0], [-0.75, -0.7, 5.0], [-0.75, 0.3, 5.0], [-0.75, 0.3, 2.0]]
  texture: {photo: coffee}
- name: right1
  corners: [[0.75, -0.7, 5.0], [0.75, -0.7, 2.0], [0.75, 0.3, 2.0], [0.75, 0.3, 5.0]]
  texture: {procedural: blobs, seed: 21, size: 1024}
- name: floor2
  corners: [[-0.75, 0.3, 8.0], [0.75, 0.3, 8.0], [0.75, 0.3, 5.0], [-0.75, 0.3, 5.0]]
  texture: {procedural: blobs, seed: 12, size: 1024}
- name: left2
  corners: [[-0.75, -0.7, 5.0], [-0.75, -0.7, 8.0], [-0.75, 0.3, 8.0], [-0.75, 0.3, 5.0]]
  texture: {photo: chelsea}
- name: right2
  corners: [[0.75, -0.7, 8.0], [0.75, -0.7, 5.0], [0.75, 0.3, 5.0], [0.75, 0.3, 8.0]]
  texture: {photo: retina}
- name: end
  corners: [[-0.75, -0.7, 8.0], [0.75, -0.7, 8.0], [0.75, 0.3, 8.0], [-0.75, 0.3, 8.0]]
  texture: {photo: hubble_deep_field}
# The teach run: down the corridor along its axis, weaving to the left at z = 0.5 and 1.5.
trajectories:
  teach:
    spacing: 0.25
    waypoints:
      - [0.0, 0.0, -0.5, 0.0, 0.0, 0.0]
      - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      - [-0.35, 0.0, 0.5, 0.0, 0.0, 0.0]
      - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
      - [-0.35, 0.0, 1.5, 0.0, 0.0, 0.0]
      - [0.0, 0.0, 2.0, 0.0, 0.0, 0.0]
      - [0.0, 0.0, 3.0, 0.0, 0.0, 0.0]
