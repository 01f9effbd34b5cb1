"""The geometry of views: cameras, rotations, poses, points, homographies, structure."""
