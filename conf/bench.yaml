# esm-lit bench [sections=[sim,train]] [json=PATH] [quick=true]
# Schema: src/esm_lit/bench/__init__.py (BenchConfig); sections: esm_lit.bench.SECTIONS.
defaults:
  - bench_schema
  - _self_
long_steps: null  # steps of the inference section's long stream (null: 100,000; quick=true: 5,000)
