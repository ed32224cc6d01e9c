# esm-lit bench [sections=[sim,train]] [json=PATH] [quick=true]
# Schema: src/esm_lit/bench/__init__.py (BenchConfig); sections: esm_lit.bench.SECTIONS.
defaults:
  - bench_schema
  - _self_
