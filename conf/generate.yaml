# esm-lit generate [dataset=NAME] out_dir=PATH [workers=N] [key=value ...]
# Schema: src/esm_lit/generation/schema.py (GenerateConfig); presets: conf/dataset/*.yaml.
defaults:
  - generate_schema
  - dataset: quick
  - _self_

out_dir: ???
workers: 1
batch_size: 256
layout: esm          # esm | twod3ds (also write 2D3DS folders under out_dir/twod3ds)
preview: true
progress: true
