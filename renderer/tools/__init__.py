"""Tools around rendered sequences: diffs and their reports, quality sweeps, previews, tone mapping."""
