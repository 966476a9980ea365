"""Builds both as an ament_python package (colcon) and as a plain pip package with the same executables."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "centauro_payload_walk"

# Every node executable enters through ros/node_entry.py (signal handlers before the heavy imports).
NODE_EXECUTABLES = ("sim_bridge", "stand_commander", "com_estimator", "com_planner", "whole_body_controller",
                    "scenario_driver", "bag_recorder", "node_group", "sim_bridge_with_controller")
EXECUTABLES = {
    **{name: f"centauro_payload_walk.ros.node_entry:{name}" for name in NODE_EXECUTABLES},
    "payload_walk": "centauro_payload_walk.cli.payload_walk:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*", "sim_bridge", "sim_bridge.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/dds", glob("dds/*.xml")),
        (f"share/{PACKAGE}/msg_defs", glob("msg_defs/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/scenarios", glob("scenarios/*.yaml")),
    ],
    install_requires=["setuptools"],
    extras_require={"ray": ["ray==2.61.0"]},  # payload_walk sweep --ray; the pin is requirements-ray.txt's
    zip_safe=True,
    maintainer="centauro_payload_walk developers",
    maintainer_email="dev@centauro-payload-walk.invalid",
    description="Payload-adaptive crawl locomotion for CENTAURO in MuJoCo, ROS 2 Jazzy",
    license="BSD-3-Clause",
    python_requires=">=3.10",
    entry_points={"console_scripts": [f"{name} = {target}" for name, target in EXECUTABLES.items()]},
)
