"""Render asmc's `render/jobs.jsonl` into a YOLO-format synthetic dataset with Blender (bpy)."""

__version__ = "0.1.0"
