"""Mission execution (the paper's second phase): field reports against the plan (issue 21)."""
