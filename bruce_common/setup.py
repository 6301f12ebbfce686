from setuptools import find_packages, setup

package_name = "bruce_common"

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
    description="What every BRUCE package shares and that is not the robot: typed parameters, the ROS runtime, "
                "environment defaults, QP backends, compiled small math",
    license="Apache-2.0",
)
