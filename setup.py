"""Distribution ``tendonhand-sim``: simulation of the tendon-proprioceptive underactuated hand."""

from pathlib import Path

from setuptools import setup

HERE = Path(__file__).resolve().parent
REQUIREMENTS = [line.strip() for line in (HERE / "requirements.txt").read_text().splitlines()
                if line.strip() and not line.startswith(("#", "setuptools"))]

setup(
    name="tendonhand-sim",
    version="0.1.0",
    description="PyBullet + Gymnasium simulation of an underactuated hand with tendon-based proprioception",
    python_requires=">=3.11",
    packages=["hand_urdf", "envs", "policies", "firmware_port", "experiments"],
    package_data={"hand_urdf": ["urdf/*.urdf"], "experiments": ["paper_figures.json"]},
    install_requires=REQUIREMENTS,
)
