"""``esm-lit reproduce``: the whole paper as one resumable pipeline, and its report."""
