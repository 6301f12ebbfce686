from setuptools import find_packages, setup

package_name = "bruce_bear_driver"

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
    description="BEAR actuator bus (RS-485) and sensing-board driver for BRUCE, interchangeable with the sim node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bruce-bear-driver = bruce_bear_driver.node:main",
            "bruce-sensor-board = bruce_bear_driver.sensor_node:main",
            "bruce-fake-robot = bruce_bear_driver.fake_robot:main",
            "bruce-bear-check = bruce_bear_driver.check:main",
        ],
    },
)
