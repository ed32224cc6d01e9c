# The held-out Doom set: every level of freedoom1.wad, all in the test split. Never used to train, tune or choose
# anything (src/esm_lit/doom/splits.py refuses them in train/val and beside other levels); evaluate on it once,
# after every setting is fixed, and report it beside the freedoom2 test levels.
defaults:
  - vizdoom
  - _self_
name: vizdoom_heldout
levels: [freedoom1.wad:E1M1, freedoom1.wad:E1M2, freedoom1.wad:E1M3, freedoom1.wad:E1M4, freedoom1.wad:E1M5,
         freedoom1.wad:E1M6, freedoom1.wad:E1M7, freedoom1.wad:E1M8, freedoom1.wad:E1M9,
         freedoom1.wad:E2M1, freedoom1.wad:E2M2, freedoom1.wad:E2M3, freedoom1.wad:E2M4, freedoom1.wad:E2M5,
         freedoom1.wad:E2M6, freedoom1.wad:E2M7, freedoom1.wad:E2M8, freedoom1.wad:E2M9,
         freedoom1.wad:E3M1, freedoom1.wad:E3M2, freedoom1.wad:E3M3, freedoom1.wad:E3M4, freedoom1.wad:E3M5,
         freedoom1.wad:E3M6, freedoom1.wad:E3M7, freedoom1.wad:E3M8, freedoom1.wad:E3M9,
         freedoom1.wad:E4M1, freedoom1.wad:E4M2, freedoom1.wad:E4M3, freedoom1.wad:E4M4, freedoom1.wad:E4M5,
         freedoom1.wad:E4M6, freedoom1.wad:E4M7, freedoom1.wad:E4M8, freedoom1.wad:E4M9]
