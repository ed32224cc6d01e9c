# TQDM bar while stderr is a terminal; when stderr is a file or a pipe, one plain line per training epoch instead
# (plain: null decides by the terminal, true/false forces it).
progress_bar:
  _target_: esm_lit.run.console.ProgressBar
  refresh_rate: 10
  plain: null
