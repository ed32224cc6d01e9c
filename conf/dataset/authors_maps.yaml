# As paper, with the authors' code's map geometry: 32x32 over 15.36 m (0.48 m cells) and a longer laser.
defaults:
  - paper
  - _self_
name: authors_maps
maps:
  preset: authors
laser:
  max_range: 12.0
