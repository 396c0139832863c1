"""Value types of the planner: the scenario and profiles it reads, the plan it answers, its
errors, its limits and its stop requests. Nothing here computes a plan."""
