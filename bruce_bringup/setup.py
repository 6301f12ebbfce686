from setuptools import find_packages, setup

package_name = "bruce_bringup"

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
    description="Bringing the robot up: launcher, graph profiles, bruce-control, bruce-hold.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bruce-hold = bruce_bringup.hold_node:main",
            "bruce-control = bruce_bringup.control_container:main",
        ],
    },
)
