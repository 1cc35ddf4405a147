"""ament_python package suture_planner: the planner, the Raven II bridge and the trial tools."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "suture_planner"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["suture_planner", "suture_planner.*", "raven_bridge",
                                    "raven_bridge.*"]),
    package_data={PACKAGE: ["core/data/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.rviz")
         + glob("config/*.csv") + glob("config/*.xml")),
        (f"share/{PACKAGE}/urdf", glob("urdf/*.urdf")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="suture_planner developers",
    maintainer_email="dev@suture-planner.invalid",
    description="Optimal needle diameter, shape and path for autonomous suturing (Raven II).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "suture-plan = suture_planner.apps.cli:main",
            "suture-catalog = suture_planner.apps.catalog_cli:main",
            "suture-map = suture_planner.apps.map_cli:main",
            "suture-wound = suture_planner.apps.wound_cli:main",
            "suture-phantom = suture_planner.apps.phantom_cli:main",
            "planner_node = suture_planner.ros.planner_node:main",
            "suture_console = suture_planner.apps.console:main",
            "raven_ik_node = raven_bridge.nodes.ik_node:main",
            "mock_raven_node = raven_bridge.nodes.driver_memory:start_driver",
            "suture_bringup = suture_planner.apps.bringup:main",
            "suture_trials = suture_planner.apps.trials.run:main",
            "suture_recorder = suture_planner.apps.trials.recorder_node:main",
            "suture_replay = suture_planner.apps.trials.replay:main",
            "suture_analyze = suture_planner.apps.trials.analyze:main",
        ],
    },
)
