# CamVid in the SegNet 11-class labelling (the SegNet tutorial's CamVid: label PNGs of ids 0-11,
# same stem as the image) -> trailnav's classes. Use as `mapping: camvid` in a training YAML.
ids:
  0: sky            # Sky
  1: untraversable  # Building
  2: untraversable  # Pole
  3: traversable    # Road
  4: traversable    # Pavement (sidewalk)
  5: untraversable  # Tree (vegetation)
  6: untraversable  # SignSymbol
  7: untraversable  # Fence
  8: untraversable  # Car
  9: untraversable  # Pedestrian
  10: untraversable # Bicyclist
  11: ignore        # Unlabelled
default: error
