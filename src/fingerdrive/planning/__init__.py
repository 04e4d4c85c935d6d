"""Planning: a finger stroke to a route the robot can drive (stroke, mapping, waypoints, Bezier path,
arc length, speed profile), composed by :func:`fingerdrive.planning.plan.plan_route`. Pure NumPy."""
