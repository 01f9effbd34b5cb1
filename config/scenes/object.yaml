# Exp. 1 and 2 (section 3.1): a 3-D object made of textured faces, with points off the faces,
# around which a free-flying camera (5 DOFs) moves.
# Scene frame: the box spans x in [-0.3, 0.3], y in [-0.2, 0.2] (y down: the top face is at
# y = -0.2) and z in [0, 0.4]; a camera with the identity orientation at z < 0 sees its front.
# Faces are one-sided with outward normals, so the box hides its own back faces.
name: object
description: "A textured box with free 3-D points around it (exp1, exp2)"
background: 30
point_size: 0.03
camera: {fx: 500.0, fy: 500.0, cx: 319.5, cy: 239.5, width: 640, height: 480}
planes:
  - name: front
    corners: [[-0.3, -0.2, 0.0], [0.3, -0.2, 0.0], [0.3, 0.2, 0.0], [-0.3, 0.2, 0.0]]
    texture: {photo: astronaut}
    two_sided: false
  - name: top
    corners: [[-0.3, -0.2, 0.4], [0.3, -0.2, 0.4], [0.3, -0.2, 0.0], [-0.3, -0.2, 0.0]]
    texture: {photo: coffee}
    two_sided: false
  - name: right
    corners: [[0.3, -0.2, 0.0], [0.3, -0.2, 0.4], [0.3, 0.2, 0.4], [0.3, 0.2, 0.0]]
    texture: {photo: chelsea}
    two_sided: false
  - name: left
    corners: [[-0.3, -0.2, 0.4], [-0.3, -0.2, 0.0], [-0.3, 0.2, 0.0], [-0.3, 0.2, 0.4]]
    texture: {procedural: blobs, seed: 7, size: 512}
    two_sided: false
  - name: back
    corners: [[0.3, -0.2, 0.4], [-0.3, -0.2, 0.4], [-0.3, 0.2, 0.4], [0.3, 0.2, 0.4]]
    texture: {photo: rocket}
    two_sided: false
  - name: bottom
    corners: [[-0.3, 0.2, 0.0], [0.3, 0.2, 0.0], [0.3, 0.2, 0.4], [-0.3, 0.2, 0.4]]
    texture: {procedural: checker, seed: 3, size: 512}
    two_sided: false
points:
  - [-0.25, -0.15, -0.10]
  - [0.00, -0.12, -0.15]
  - [0.22, -0.10, -0.08]
  - [-0.18, 0.05, -0.12]
  - [0.15, 0.10, -0.18]
  - [-0.05, 0.15, -0.06]
  - [-0.20, -0.30, 0.10]
  - [0.05, -0.35, 0.25]
  - [0.25, -0.28, 0.35]
  - [0.40, -0.10, 0.15]
  - [0.42, 0.12, 0.30]
  - [-0.42, 0.00, 0.20]
# The teach run: exp1's route (approach, climb over the front edge, traverse above the object).
trajectories:
  teach:
    spacing: 0.15
    waypoints:
      - {eye: [0.0, 0.0, -2.0], target: [0.0, 0.0, 0.2]}
      - {eye: [0.0, 0.0, -1.1], target: [0.0, 0.0, 0.2]}
      - {eye: [0.0, -0.7, -0.7], target: [0.0, -0.2, 0.2]}
      - {eye: [0.6, -0.7, -0.7], target: [0.6, -0.2, 0.2]}
