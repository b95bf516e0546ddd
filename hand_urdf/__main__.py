"""Regenerate the committed URDF files: ``python -m hand_urdf``."""

from .urdf_builder import write_all

if __name__ == "__main__":
    for path in write_all():
        print(f"wrote {path}")
