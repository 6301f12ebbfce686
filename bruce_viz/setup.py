from setuptools import find_packages, setup

package_name = "bruce_viz"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="BRUCE walking stack developers",
    description="Seeing the robot: /robot_description, /tf, footstep markers, a Foxglove bridge.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bruce-state-publisher = bruce_viz.state_publisher:main",
            "bruce-foxglove = bruce_viz.foxglove_bridge:main",
            "bruce-foxglove-layout = bruce_viz.layout:main",
        ],
    },
)
