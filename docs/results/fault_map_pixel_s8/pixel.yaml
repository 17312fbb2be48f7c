navigation:
  filter:
    geometry_space: pixel
