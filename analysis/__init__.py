"""Analysis of results: metrics, figures, HTML reports, committed reference results."""
