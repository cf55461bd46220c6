"""Take I/O, bpy-free: BVH files (``bvh``), physical units (``units``), which bones are hips
(``naming``), and the steps every take goes through whether it comes from a file or a Blender
armature (``pipeline``: the bones to clean, the unit, the report)."""
