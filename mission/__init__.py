"""SEEK pure core: site files, Dynamic Scene Graph, belief, RSN, planners, controller, metrics."""
