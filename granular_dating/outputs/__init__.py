"""What a fit leaves: the Result (summary.json, the arviz DataTree) and the figures."""
