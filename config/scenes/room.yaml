# A room for a ground robot with a turn (the room-diffdrive scenario): 3.6 m wide (x from -2.4
# to 1.2), 4.5 m deep (z from -1 to 3.5), walls in 1.5 m panels from the floor (y = 0.3) up to
# y = -1.2, a textured floor. Scene frame: y down; the robot's base is on the floor, its camera
# 0.3 m above it (y = 0). The far wall faces the robot as it drives along +z; after its left turn
# it faces the left wall (x = -2.4).
name: room
description: A room with posters on three walls and a textured floor, for a ground robot turning left
  (room-diffdrive)
background: 30
camera: {fx: 500.0, fy: 500.0, cx: 319.5, cy: 239.5, width: 640, height: 480}
planes:
- name: far0
  corners:
  - [-2.4, -1.2, 3.5]
  - [-1.2, -1.2, 3.5]
  - [-1.2, 0.3, 3.5]
  - [-2.4, 0.3, 3.5]
  texture: {photo: coffee}
- name: far1
  corners:
  - [-1.2, -1.2, 3.5]
  - [0.0, -1.2, 3.5]
  - [0.0, 0.3, 3.5]
  - [-1.2, 0.3, 3.5]
  texture: {photo: chelsea}
- name: far2
  corners:
  - [0.0, -1.2, 3.5]
  - [1.1999999999999997, -1.2, 3.5]
  - [1.1999999999999997, 0.3, 3.5]
  - [0.0, 0.3, 3.5]
  texture: {procedural: blobs, seed: 43, size: 512}
- name: left0
  corners:
  - [-2.4, -1.2, 0.5]
  - [-2.4, -1.2, -1.0]
  - [-2.4, 0.3, -1.0]
  - [-2.4, 0.3, 0.5]
  texture: {photo: motorcycle_left}
- name: left1
  corners:
  - [-2.4, -1.2, 2.0]
  - [-2.4, -1.2, 0.5]
  - [-2.4, 0.3, 0.5]
  - [-2.4, 0.3, 2.0]
  texture: {photo: retina}
- name: left2
  corners:
  - [-2.4, -1.2, 3.5]
  - [-2.4, -1.2, 2.0]
  - [-2.4, 0.3, 2.0]
  - [-2.4, 0.3, 3.5]
  texture: {procedural: blobs, seed: 46, size: 512}
- name: right0
  corners:
  - [1.2, -1.2, -1.0]
  - [1.2, -1.2, 0.5]
  - [1.2, 0.3, 0.5]
  - [1.2, 0.3, -1.0]
  texture: {photo: astronaut}
- name: right1
  corners:
  - [1.2, -1.2, 0.5]
  - [1.2, -1.2, 2.0]
  - [1.2, 0.3, 2.0]
  - [1.2, 0.3, 0.5]
  texture: {photo: coffee}
- name: right2
  corners:
  - [1.2, -1.2, 2.0]
  - [1.2, -1.2, 3.5]
  - [1.2, 0.3, 3.5]
  - [1.2, 0.3, 2.0]
  texture: {procedural: blobs, seed: 49, size: 512}
- name: floor0
  corners:
  - [-2.4, 0.3, 1.25]
  - [1.2, 0.3, 1.25]
  - [1.2, 0.3, -1.0]
  - [-2.4, 0.3, -1.0]
  texture: {procedural: blobs, seed: 60, size: 1024}
- name: floor1
  corners:
  - [-2.4, 0.3, 3.5]
  - [1.2, 0.3, 3.5]
  - [1.2, 0.3, 1.25]
  - [-2.4, 0.3, 1.25]
  texture: {procedural: blobs, seed: 61, size: 1024}
