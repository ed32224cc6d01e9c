# Doom levels (ViZDoom's engine and Freedoom WADs, src/esm_lit/doom/): frames from the engine, walls and ground truth
# from the level's lines (docs/conventions.md, "Doom levels"). Fixed splits: freedoom2 MAP01-20 train, MAP21-24 val,
# MAP25-32 test; freedoom1.wad is held out (dataset=vizdoom_heldout). One level: dataset.levels=[freedoom2.wad:MAP01];
# a scenario: [my_way_home.wad]; a user's WAD: [/path/to/level.wad:MAP01].
name: vizdoom
worlds: []
loop_closure_worlds: []
levels: [freedoom2.wad:MAP01, freedoom2.wad:MAP02, freedoom2.wad:MAP03, freedoom2.wad:MAP04, freedoom2.wad:MAP05,
         freedoom2.wad:MAP06, freedoom2.wad:MAP07, freedoom2.wad:MAP08, freedoom2.wad:MAP09, freedoom2.wad:MAP10,
         freedoom2.wad:MAP11, freedoom2.wad:MAP12, freedoom2.wad:MAP13, freedoom2.wad:MAP14, freedoom2.wad:MAP15,
         freedoom2.wad:MAP16, freedoom2.wad:MAP17, freedoom2.wad:MAP18, freedoom2.wad:MAP19, freedoom2.wad:MAP20,
         freedoom2.wad:MAP21, freedoom2.wad:MAP22, freedoom2.wad:MAP23, freedoom2.wad:MAP24,
         freedoom2.wad:MAP25, freedoom2.wad:MAP26, freedoom2.wad:MAP27, freedoom2.wad:MAP28,
         freedoom2.wad:MAP29, freedoom2.wad:MAP30, freedoom2.wad:MAP31, freedoom2.wad:MAP32]
episodes_per_world: 2
steps: 256
sensor:
  hfov_deg: 90.0          # the engine's field of view (4:3 screen)
  camera_height: 1.28     # the player's eye height, 41 map units (unused by the engine; recorded in the meta)
laser:
  height: 1.28            # the ground-truth scan at eye height above the player's floor (doom/laser.py): it looks
  #                         over drops and low steps and is stopped by higher floors, as the camera is
doom:
  render_size: [120, 160] # engine screen [H, W]; frames are resized (cv2.INTER_AREA) to sensor.image_size
  start: null             # null = each level's player start
  min_start_area_m2: 50.0 # a player start in a closet / behind a closed door: use the best deathmatch start
