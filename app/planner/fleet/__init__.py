"""The fleet search (Algorithm 1) and the strategies that decide one fleet size."""
