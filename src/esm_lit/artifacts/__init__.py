"""esm_lit.artifacts: what people look at: tables (CSV + Markdown) and figures (PNG) written atomically and logged."""
