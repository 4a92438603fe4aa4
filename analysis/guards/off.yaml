# Neither ground nor self-collision rows: the controller as it would be without the two
# workarounds added for the wrongly mounted arm.
min_tray_height: null
self_collision: false
