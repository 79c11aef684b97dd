"""The route library every floor above may use: the collision model of a map (no-fly zones
with their margin, the geofence), ray casting, routes and the exact visibility-graph planner.

Pure geometry: shared by the paths service (every planner), the vehicle (its failsafe route
home) and the benchmarks; it imports only schemas.
"""
